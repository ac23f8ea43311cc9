#!/usr/bin/python3
"""Draws the figures of a fracdem run.

Usage: /usr/bin/python3 apps/fracdem_plot.py runs/<case> [--out DIR] [--specimen]

Reads <run>/result.h5 (written by fracdem::io::ResultWriter) and <run>/summary.json and writes
into the run directory (or --out):

  every run        energy.png       energy budget: work done on the system, stored and
                                    dissipated energy, and the balance residual
                   walls.png        wall stress, force and displacement (one colour per wall)
                   bonds.png        intact bonds, broken bonds by mode, contacts and sliding
                   convergence.png  unbalanced force ratio, kinetic energy and time step
  specimen test    stress_strain.png  deviator stress against axial and lateral strain
                                    (a disc: platen force) with the crack count
  fracture cell    closure.png      aperture, embedment, plastic zone and conductivity against
                                    closure stress, one point per level (unload branch dashed)
                   aperture_map.png aperture over the fracture face, pre-load and last level
                   cell_section.png side view: a section of the cell with every grain cut by
                                    the plane drawn to scale, shale / proppant / plastic, and
                                    the broken bonds near the plane

So 4 figures for a run with walls (3 without), 5 for a specimen test, 7 for a fracture cell
(aperture_map.png and cell_section.png need result.h5's /fracture, written by the run since
issue 11; cell_section.png also the frame fields radius and plastic). --specimen writes
stress_strain.png alone (fracdem run does so at the end of a specimen run). Needs Debian's
python3-h5py and python3-matplotlib, hence the system Python.
"""

import argparse
import json
import os
import sys
import tomllib

import matplotlib

matplotlib.use("Agg")  # no display on a compute node
import h5py  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Patch  # noqa: E402

# Colour-blind-safe colours (Okabe & Ito) with a line style and a marker each, so that every
# line of a panel differs in colour, in dash and in marker, also when printed in grey.
STYLES = [
    ("#0072B2", "-", "o"),
    ("#D55E00", "--", "s"),
    ("#009E73", "-.", "^"),
    ("#CC79A7", ":", "D"),
    ("#E69F00", "-", "v"),
    ("#56B4E9", "--", "P"),
    ("#000000", "-.", "X"),
]
DPI = 120
MM = 1e3  # m -> mm
# 1 mD ft = 9.869233e-16 m^2 x 0.3048 m, the unit conductivity is quoted in.
MD_FT = 9.869233e-16 * 0.3048


def style(k, n_points):
    colour, dash, marker = STYLES[k % len(STYLES)]
    # About ten markers per line: enough to tell lines apart, few enough to keep them thin.
    return dict(color=colour, ls=dash, marker=marker, markevery=max(1, n_points // 10), ms=4,
                lw=1.3)


def read_run(path):
    with h5py.File(path, "r") as f:
        if "series" not in f:
            raise SystemExit(f"{path} has no /series group: not a fracdem result file")
        series = {name: np.asarray(ds[()], dtype=float) for name, ds in f["series"].items()}
        cracks = {}
        if "cracks" in f:
            cracks = {k: np.asarray(f["cracks"][k][()]) for k in ("time", "position", "mode")}
        case = {}
        if "case" in f:
            text = f["case"][()]
            try:
                case = tomllib.loads(text.decode() if isinstance(text, bytes) else str(text))
            except (tomllib.TOMLDecodeError, UnicodeDecodeError):
                case = {}  # only the stage thresholds come from it
    if "time" not in series:
        raise SystemExit(f"{path}: /series has no 'time' to plot against")
    n = series["time"].size
    for name, values in series.items():
        if values.shape != (n,):
            raise SystemExit(f"{path}: series '{name}' has {values.size} values, time has {n}")
    return series, cracks, case


def read_summary(run_dir):
    path = os.path.join(run_dir, "summary.json")
    if not os.path.isfile(path):
        return {}
    with open(path) as f:
        return json.load(f)


def time_axis(series):
    """Time in the unit that keeps the tick labels short."""
    t = series["time"]
    span = float(np.nanmax(t)) if t.size else 0.0
    for scale, unit in ((1.0, "s"), (1e3, "ms"), (1e6, "us")):
        if span * scale >= 1.0 or unit == "us":
            return t * scale, f"time [{unit}]"
    return t, "time [s]"


def mark_stages(ax, t, series, summary, label=False):
    """Dotted lines where a stage starts; on the top panel, the stage names."""
    if "stage" not in series or t.size == 0:
        return
    stage = series["stage"]
    names = [s.get("name", "") for s in summary.get("stages", [])]
    starts = [0] + [k for k in range(1, stage.size) if stage[k] != stage[k - 1]]
    for k in starts:
        if k > 0:
            ax.axvline(t[k], color="0.55", lw=0.8, ls=":", zorder=0)
        # The first stage starts at the left edge, where the legends sit: the later stages'
        # names, each on its start line, tell the stages apart.
        if label and k > 0:
            i = int(stage[k])
            name = names[i] if i < len(names) else f"stage {i + 1}"
            # Inside the axes along the stage line, clear of the title above.
            ax.annotate(name, (t[k], 0.98), xycoords=("data", "axes fraction"), xytext=(2, 0),
                        textcoords="offset points", fontsize="x-small", color="0.35",
                        rotation=90, ha="left", va="top")


def save(fig, out_dir, name):
    path = os.path.join(out_dir, name)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def nonzero(v):
    return v.size > 0 and np.any(np.abs(v[np.isfinite(v)]) > 0)


def lines_panel(ax, t, entries, ylabel, scale=1.0):
    """entries: (label, values). Lines that are zero throughout are left out and named."""
    drawn, zero = 0, []
    for label, v in entries:
        if not nonzero(v):
            zero.append(label)
            continue
        ax.plot(t, v * scale, label=label, **style(drawn, t.size))
        drawn += 1
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if drawn:
        ax.legend(fontsize="x-small", loc="best", framealpha=0.85)
    if zero:
        ax.text(0.99, 0.02, "zero throughout: " + ", ".join(zero), transform=ax.transAxes,
                ha="right", va="bottom", fontsize="x-small", color="0.4")
    return drawn


def plot_energy(series, summary, out_dir):
    keys = [k for k in series if k.startswith("energy_")]
    if not keys:
        return None
    t, tlabel = time_axis(series)
    e = {k[len("energy_"):]: series[k] for k in keys}
    get = lambda name: e.get(name, np.zeros_like(t))  # noqa: E731
    work = [("gravity", get("work_gravity")), ("walls", get("work_walls")),
            ("boundary", get("work_boundary"))]
    stored = [("kinetic", get("kinetic")), ("elastic contact", get("elastic_contact")),
              ("elastic bond", get("elastic_bond")), ("elastic wall", get("elastic_wall"))]
    lost = [("damping", get("damping")), ("friction", get("friction")),
            ("plastic", get("plastic")), ("bond break", get("bond_break"))]
    w_in = sum(v for _, v in work)
    s_tot = sum(v for _, v in stored)
    d_tot = sum(v for _, v in lost)
    # Energy conservation from the first row on: what came in since equals what is stored and
    # lost since. The first row's stored energy (a packing's contact energy) is its own start.
    residual = (w_in - w_in[0]) - (s_tot - s_tot[0]) - (d_tot - d_tot[0])
    # A scale for the energies so that the axis labels stay short.
    top = max(np.nanmax(np.abs(v)) for v in (w_in, s_tot, d_tot, residual)) if t.size else 0.0
    scale, unit = (1.0, "J")
    for sc, un in ((1e3, "mJ"), (1e6, "uJ"), (1e9, "nJ")):
        if top * sc < 1e3 and top * sc >= 1.0:
            scale, unit = sc, un
            break
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.2), sharex=True)
    lines_panel(axes[0, 0], t, work, f"work done on the system [{unit}]", scale)
    axes[0, 0].set_title("work in", fontsize="medium")
    lines_panel(axes[0, 1], t, stored, f"stored energy [{unit}]", scale)
    axes[0, 1].set_title("stored (kinetic + elastic)", fontsize="medium")
    lines_panel(axes[1, 0], t, lost, f"dissipated energy [{unit}]", scale)
    axes[1, 0].set_title("dissipated", fontsize="medium")
    ax = axes[1, 1]
    ax.plot(t, (w_in - w_in[0]) * scale, label="work in", **style(0, t.size))
    ax.plot(t, ((s_tot - s_tot[0]) + (d_tot - d_tot[0])) * scale, label="stored + dissipated",
            **style(1, t.size))
    ax.plot(t, residual * scale, label="residual (work in - stored - dissipated)",
            **style(2, t.size))
    ax.set_ylabel(f"energy since start [{unit}]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="x-small", loc="best", framealpha=0.85)
    ref = np.nanmax(np.abs(w_in - w_in[0])) if t.size else 0.0
    rel = abs(residual[-1]) / ref if ref > 0 else float("nan")
    share = f"{rel:.2%}" if rel >= 1e-3 else f"{rel:.1e}"
    ax.set_title(f"balance: final residual {share} of the work in" if np.isfinite(rel)
                 else "balance", fontsize="medium")
    for k, a in enumerate(axes.flat):
        mark_stages(a, t, series, summary, label=k < 2)
    for a in axes[1]:
        a.set_xlabel(tlabel)
    fig.suptitle(f"{summary.get('case', '')} energy budget".strip(), fontsize="large")
    fig.tight_layout()
    return save(fig, out_dir, "energy.png")


def wall_names(series):
    names = []
    for k in series:
        if k.startswith("wall_") and k.endswith("_stress"):
            names.append(k[len("wall_"):-len("_stress")])
    return names


def plot_walls(series, summary, out_dir):
    names = wall_names(series)
    if not names:
        return None
    t, tlabel = time_axis(series)
    fig, axes = plt.subplots(3, 1, figsize=(9, 8.4), sharex=True)
    n = t.size
    for k, w in enumerate(names):
        axes[0].plot(t, series[f"wall_{w}_stress"] / 1e6, label=w, **style(k, n))
    axes[0].set_ylabel("wall stress [MPa]")
    # Force and displacement: the components that move, one colour per wall and one dash per
    # component (x, y, z), so that walls and components are told apart.
    dashes = {"x": ":", "y": "-.", "z": "-"}
    fmax = max((np.nanmax(np.abs(v)) for k, v in series.items()
                if k.startswith("wall_") and "_force_" in k and v.size), default=0.0)
    force = ("force", 1e-3, "kN") if fmax >= 1e4 else ("force", 1.0, "N")
    for row, (what, scale, unit) in ((1, force), (2, ("disp", MM, "mm"))):
        for k, w in enumerate(names):
            colour, _, marker = STYLES[k % len(STYLES)]
            for c in "xyz":
                v = series.get(f"wall_{w}_{what}_{c}")
                if v is None or not nonzero(v):
                    continue
                axes[row].plot(t, v * scale, color=colour, ls=dashes[c], marker=marker,
                               markevery=max(1, n // 10), ms=4, lw=1.3, label=f"{w} {c}")
        axes[row].set_ylabel(f"wall {'force' if what == 'force' else 'displacement'} "
                             f"[{unit}]")
    for a in axes:
        a.grid(True, alpha=0.3)
        if a.get_lines():
            a.legend(fontsize="x-small", loc="best", framealpha=0.85, ncol=2)
    for k, a in enumerate(axes):
        mark_stages(a, t, series, summary, label=k == 0)
    axes[-1].set_xlabel(tlabel)
    fig.suptitle(f"{summary.get('case', '')} walls".strip(), fontsize="large")
    fig.tight_layout()
    return save(fig, out_dir, "walls.png")


MODES = {1: "tensile", 2: "shear", 3: "ductile"}
NOT_AT_REST = "#C0282D"


def plot_bonds(series, cracks, summary, out_dir):
    if "bonds" not in series:
        return None
    t, tlabel = time_axis(series)
    tscale = t[-1] / series["time"][-1] if t.size and series["time"][-1] > 0 else 1.0
    n = t.size
    fig, axes = plt.subplots(3, 1, figsize=(9, 8.4), sharex=True)
    axes[0].plot(t, series["bonds"], label="intact bonds", **style(0, n))
    axes[0].set_ylabel("intact bonds")
    ax = axes[1]
    ax.plot(t, series.get("bonds_broken", np.zeros(n)), label="broken (all modes)",
            **style(0, n))
    # The crack list holds each break's time and mode: cumulative counts per mode.
    if cracks and cracks["time"].size:
        ct, mode = cracks["time"], cracks["mode"]
        for k, (code, label) in enumerate(MODES.items(), start=1):
            when = np.sort(ct[mode == code])
            if when.size == 0:
                continue
            x = np.concatenate(([0.0], when, [series["time"][-1]])) * tscale
            y = np.concatenate(([0], np.arange(1, when.size + 1), [when.size]))
            st = style(k, max(n, 10))
            st.pop("markevery")
            ax.step(x, y, where="post", label=label, markevery=max(1, x.size // 10), **st)
    ax.set_ylabel("broken bonds")
    lines_panel(axes[2], t, [("contacts", series.get("contacts", np.zeros(n))),
                             ("sliding contacts", series.get("sliding", np.zeros(n)))],
                "contacts")
    for a in axes[:2]:
        a.grid(True, alpha=0.3)
        a.legend(fontsize="x-small", loc="best", framealpha=0.85)
    for k, a in enumerate(axes):
        mark_stages(a, t, series, summary, label=k == 0)
    axes[-1].set_xlabel(tlabel)
    c = summary.get("cracks", {})
    title = f"{summary.get('case', '')} bonds".strip()
    if c:
        title += ": " + ", ".join(f"{c.get(m, 0)} {m}" for m in MODES.values()) + " breaks"
    fig.suptitle(title, fontsize="large")
    fig.tight_layout()
    return save(fig, out_dir, "bonds.png")


def plot_convergence(series, case, summary, out_dir):
    if "unbalanced_ratio" not in series and "energy_kinetic" not in series:
        return None
    t, tlabel = time_axis(series)
    n = t.size
    # A constant time step gets a word in the title, not a flat panel.
    dt = series.get("dt")
    dt_const = dt is not None and dt.size > 0 and np.nanmax(dt) == np.nanmin(dt)
    rows = [k for k in ("unbalanced_ratio", "energy_kinetic", "dt") if k in series
            and not (k == "dt" and dt_const)]
    fig, axes = plt.subplots(len(rows), 1, figsize=(9, 2.6 * len(rows) + 0.8), sharex=True,
                             squeeze=False)
    axes = axes[:, 0]
    labels = {"unbalanced_ratio": "unbalanced force ratio", "energy_kinetic": "kinetic energy [J]",
              "dt": "time step [ns]"}
    for k, (a, key) in enumerate(zip(axes, rows)):
        v = series[key] * (1e9 if key == "dt" else 1.0)
        if key != "dt" and np.any(v > 0):
            v = np.where(v > 0, v, np.nan)  # a zero (the first row at rest) has no log
            a.set_yscale("log")
        a.plot(t, v, **style(k, n))
        a.set_ylabel(labels[key])
        a.grid(True, alpha=0.3, which="both")
        mark_stages(a, t, series, summary, label=k == 0)
    # The quasi-static criterion each stage ends on, where the case set one.
    if rows[0] == "unbalanced_ratio" and "stage" in series:
        stages = case.get("stage", [])
        for i, st in enumerate(stages):
            r = st.get("quasi_static_ratio") if st.get("quasi_static") else None
            sel = series["stage"] == i
            if r and np.any(sel):
                axes[0].hlines(r, t[sel][0], t[sel][-1], colors="#D55E00", linestyles="--",
                               lw=1.0, label="quasi-static ratio" if i == 0 else None)
        if axes[0].get_legend_handles_labels()[0]:
            axes[0].legend(fontsize="x-small")
    axes[-1].set_xlabel(tlabel)
    title = f"{summary.get('case', '')} convergence".strip()
    if dt_const:
        title += f" (time step {dt[0]:.4g} s throughout)"
    fig.suptitle(title, fontsize="large")
    fig.tight_layout()
    return save(fig, out_dir, "convergence.png")


def plot_specimen(series, summary, out_dir):
    """Stress-strain figure of a specimen test; None when the run has no specimen curve."""
    if "axial_strain" not in series or "deviator_stress" not in series:
        return None
    axial = 100.0 * series["axial_strain"]
    fig, ax = plt.subplots(figsize=(7.2, 4.8))
    disc = "tensile_strength_Pa" in summary
    if disc:
        ax.plot(axial, series["platen_force"] / 1e3, lw=1.4, color=STYLES[0][0],
                label="platen force")
        ax.set_ylabel("platen force [kN]")
        bts = summary.get("tensile_strength_Pa")
        title = f"Brazilian test: BTS = {bts / 1e6:.3g} MPa" if bts is not None else "Brazilian test"
        ax.set_xlabel("axial strain (platen gap) [%]")
    else:
        stress = series["deviator_stress"] / 1e6
        # Compression positive: the lateral extension is drawn at negative strain, the usual
        # picture of a UCS test with the two branches either side of the stress axis.
        lateral = -100.0 * series["lateral_strain"]
        ax.plot(axial, stress, lw=1.4, color=STYLES[0][0], label="axial strain")
        ax.plot(lateral, stress, lw=1.4, color=STYLES[2][0], ls="-.",
                label="lateral strain (particles)")
        ax.axvline(0.0, color="0.6", lw=0.8)
        ax.set_xlabel("strain [%] (compression positive)")
        ax.set_ylabel("deviator stress [MPa]")
        parts = []
        for key, label, scale, unit in (("young_modulus_Pa", "E", 1e9, "GPa"),
                                        ("poisson_ratio", "nu", 1.0, ""),
                                        ("ucs_Pa", "UCS", 1e6, "MPa")):
            if summary.get(key) is not None:
                parts.append(f"{label} = {summary[key] / scale:.3g} {unit}".strip())
        title = "Compression test" + (": " + ", ".join(parts) if parts else "")
    ax.grid(True, alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(axial, series["cracks"], lw=1.0, color=STYLES[1][0], ls="--",
             label="cracks (axial strain)")
    ax2.set_ylabel("broken bonds")
    lines = [ln for ln in ax.get_lines() + ax2.get_lines() if not ln.get_label().startswith("_")]
    ax.legend(lines, [ln.get_label() for ln in lines], fontsize="small", loc="upper left")
    ax.set_title(title, fontsize="medium")
    fig.tight_layout()
    return save(fig, out_dir, "stress_strain.png")


# ------------------------------------------------------------------ fracture cell


def plot_closure(summary, out_dir):
    """Aperture, embedment, plastic zone and conductivity at each closure level."""
    levels = summary.get("levels") or []
    if not levels:
        return None
    num = lambda lv, k: float(lv[k]) if lv.get(k) is not None else np.nan  # noqa: E731
    sigma = np.array([num(lv, "closure_stress_Pa") for lv in levels]) / 1e6
    # A level below the one before it is on the unload branch (drawn dashed, open markers);
    # the branch starts at the peak level so that the two lines join.
    unload = np.array([k > 0 and sigma[k] < sigma[k - 1] for k in range(sigma.size)])
    branches = [("loading", np.flatnonzero(~unload), True)]
    if unload.any():
        first = int(np.flatnonzero(unload)[0])
        branches.append(("unloading", np.r_[first - 1, np.flatnonzero(unload)], False))

    def draw(ax, key, scale, label, k):
        v = np.array([num(lv, key) for lv in levels]) * scale
        colour, dash, marker = STYLES[k % len(STYLES)]
        for name, idx, filled in branches:
            ax.plot(sigma[idx], v[idx], color=colour, ls=dash if filled else ":",
                    marker=marker if filled else "o", mfc=colour if filled else "white",
                    ms=6, lw=1.5, label=f"{label}" + ("" if filled else " (unloading)"))
        return v

    fig, axes = plt.subplots(4, 1, figsize=(7.4, 10.5), sharex=True)
    ax = axes[0]
    mean = draw(ax, "aperture_mean_m", MM, "mean aperture", 0)
    lo = np.array([num(lv, "aperture_min_m") for lv in levels]) * MM
    hi = np.array([num(lv, "aperture_max_m") for lv in levels]) * MM
    # Whiskers, not a band: the spread over the face is often larger than the change with
    # stress, and a band would flatten the trend of the mean.
    ax.errorbar(sigma, mean, yerr=[mean - lo, hi - mean], fmt="none", ecolor=STYLES[0][0],
                elinewidth=0.9, capsize=4, alpha=0.6, label="min - max over the face")
    a0 = num(levels[0], "aperture_initial_m") * MM
    if np.isfinite(a0):
        ax.axhline(a0, color="0.4", ls="--", lw=1.0, label=f"pre-load {a0:.3g} mm")
    ax.set_ylabel("aperture [mm]")
    ax = axes[1]
    draw(ax, "embedment_mean_m", 1e6, "mean", 1)
    draw(ax, "embedment_max_m", 1e6, "max", 3)
    ax.set_ylabel("embedment [um]")
    ax = axes[2]
    draw(ax, "plastic_zone_fraction", 100.0, "yielded shale grains", 2)
    ax.set_ylabel("plastic zone [% of shale]")
    ax2 = ax.twinx()
    depth = np.array([num(lv, "plastic_zone_depth_max_m") for lv in levels]) * 1e6
    ax2.plot(sigma, depth, color=STYLES[4][0], ls="--", marker="v", ms=5, lw=1.2,
             label="max depth below the face")
    ax2.set_ylabel("max depth [um]")
    frac = np.array([num(lv, "plastic_zone_fraction") for lv in levels])
    if not np.any(frac > 0):
        ax.text(0.5, 0.5, "no shale grain yielded at any level", transform=ax.transAxes,
                ha="center", va="center", fontsize="small", color="0.35")
    ax = axes[3]
    draw(ax, "conductivity_m3", 1.0 / MD_FT, "conductivity k w", 5)
    ax.set_ylabel("conductivity [mD ft]")
    ax.set_xlabel("closure stress [MPa]")
    for a in axes:
        a.grid(True, alpha=0.3)
    for a in axes[:2]:
        a.legend(fontsize="x-small", loc="best", framealpha=0.85)
    h1, l1 = axes[2].get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    axes[2].legend(h1 + h2, l1 + l2, fontsize="x-small", loc="upper left", framealpha=0.85)
    axes[3].legend(fontsize="x-small", loc="best", framealpha=0.85)
    # A level that ended on its step bound, not at rest, is marked: its numbers are not final.
    moving = [k for k, lv in enumerate(levels) if lv.get("quasi_static") in (0, False)]
    for k in moving:
        for a in axes:
            a.axvline(sigma[k], color=NOT_AT_REST, lw=0.9, alpha=0.6, zorder=0)
    title = f"{summary.get('case', '')}: fracture cell under closure stress".strip(": ")
    if moving:
        title += f"\n(red lines: {len(moving)} level(s) not quasi-static at their end)"
    fig.suptitle(title, fontsize="medium")
    fig.tight_layout()
    return save(fig, out_dir, "closure.png")


def read_fracture(path):
    """/fracture of a fracture-cell run: roles and aperture maps (None when absent)."""
    with h5py.File(path, "r") as f:
        if "fracture" not in f:
            return None
        g = f["fracture"]
        out = {"roles": np.asarray(g["role_by_id"][()]) if "role_by_id" in g else None,
               "maps": {}}
        for name in g:
            if isinstance(g[name], h5py.Group):
                m = g[name]
                out["maps"][name] = {
                    "width": np.asarray(m["width"][()], dtype=float),
                    "extent": [float(m.attrs[k]) for k in ("x0", "x1", "y0", "y1")],
                    "closure": float(m.attrs["closure_stress_Pa"]),
                }
        frames = sorted(f["frames"]) if "frames" in f else []
        out["frame"] = None
        if frames:
            fr = f["frames"][frames[-1]]
            out["frame"] = {k: np.asarray(fr[k][()]) for k in fr}
            out["frame_time"] = float(fr.attrs["time"])
    return out


def plot_aperture_map(fracture, out_dir):
    """The aperture over the face at the last level and, beside it, how much it closed since
    the pre-load reference, each on its own colour scale: the change between levels is often
    ten times the spread over the face, so one shared scale would show two flat maps."""
    maps = fracture["maps"]
    if not maps:
        return None
    levels = sorted((k for k in maps if k.startswith("level_")), key=lambda k: int(k[6:]))
    last = levels[-1] if levels else "reference"
    if last not in maps:
        return None
    w = maps[last]["width"] * MM
    panels = [(w, "viridis", "aperture [mm]",
               ("pre-load (seated)" if last == "reference" else
                f"aperture at the last level ({last.replace('_', ' ')})")
               + f", closure {maps[last]['closure'] / 1e6:.1f} MPa")]
    if last != "reference" and "reference" in maps:
        loss = (maps["reference"]["width"] - maps[last]["width"]) * 1e6
        panels.append((loss, "magma_r", "closure of the aperture [um]",
                       f"closed since pre-load ({maps['reference']['closure'] / 1e6:.1f} MPa)"))
    fig, axes = plt.subplots(1, len(panels), figsize=(5.6 * len(panels), 5.0), squeeze=False)
    x0, x1, y0, y1 = (v * MM for v in maps[last]["extent"])
    empty = False
    for a, (v, cmap_name, unit, label) in zip(axes[0], panels):
        cmap = plt.get_cmap(cmap_name).copy()
        cmap.set_bad("0.8")  # a bin without grains of both blocks
        empty |= bool(np.isnan(v).any())
        im = a.imshow(np.ma.masked_invalid(v), origin="lower", extent=(x0, x1, y0, y1),
                      cmap=cmap, interpolation="nearest")
        ok = v[np.isfinite(v)]
        fmt = ".3f" if "mm" in unit else ".1f"
        stats = (f"mean {ok.mean():{fmt}}, min {ok.min():{fmt}}, max {ok.max():{fmt}}"
                 if ok.size else "no bin with both faces")
        a.set_title(f"{label}\n{stats}", fontsize="small")
        a.set_xlabel("x [mm]")
        a.set_ylabel("y [mm]")
        fig.colorbar(im, ax=a, label=unit, shrink=0.85, pad=0.03)
    fig.suptitle("Aperture over the fracture face" +
                 (" (grey: a bin without grains of both blocks)" if empty else ""),
                 fontsize="medium")
    fig.tight_layout()
    path = os.path.join(out_dir, "aperture_map.png")
    fig.savefig(path, dpi=DPI, bbox_inches="tight", pad_inches=0.15)
    plt.close(fig)
    return path


# Shale grey (the lower block a shade darker), proppant sand yellow, yielded shale dark red:
# apart in hue and in lightness, so also in grey print.
ROLE_COLOURS = {"lower": "#8C8C8C", "upper": "#BDBDBD", "proppant": "#F2C14E",
                "plastic": "#B2182B", "other": "#56B4E9"}


def plot_section(fracture, cracks, summary, out_dir):
    """Section of the cell through the plane y = mid-cell: every grain the plane cuts is drawn
    as its circle of intersection (to scale), so the picture is a true cut, free of the overlaps
    a projected slab would show."""
    fr = fracture.get("frame")
    roles_by_id = fracture.get("roles")
    if fr is None or roles_by_id is None or "radius" not in fr:
        return None
    pos, r = fr["position"], fr["radius"]
    ids = fr["id"] if "id" in fr else np.arange(r.size)
    role = np.where(ids < roles_by_id.size, roles_by_id[np.minimum(ids, roles_by_id.size - 1)], 0)
    plastic = fr["plastic"].astype(bool) if "plastic" in fr else np.zeros(r.size, bool)
    maps = fracture["maps"]
    any_map = next(iter(maps.values()), None)
    if any_map:
        x0, x1, y0, y1 = any_map["extent"]
    else:
        x0, x1, y0, y1 = pos[:, 0].min(), pos[:, 0].max(), pos[:, 1].min(), pos[:, 1].max()
    yc = 0.5 * (y0 + y1)
    d = pos[:, 1] - yc
    cut = np.abs(d) < r
    rc = np.sqrt(np.maximum(r[cut] ** 2 - d[cut] ** 2, 0.0))
    # The cell is periodic in x: a grain is drawn at its wrapped place.
    xw = x0 + np.mod(pos[cut, 0] - x0, x1 - x0)
    zc = pos[cut, 2]
    rl, pl = role[cut], plastic[cut]
    names = {0: "other", 1: "lower", 2: "upper", 3: "proppant"}
    colours = [ROLE_COLOURS["plastic"] if (p and n in (1, 2)) else ROLE_COLOURS[names[int(n)]]
               for n, p in zip(rl, pl)]
    width_mm = (x1 - x0) * MM
    height_mm = (zc.max() + rc.max() - (zc.min() - rc.max())) * MM if zc.size else 1.0
    fig_w = 8.0
    fig, ax = plt.subplots(figsize=(fig_w, min(12.0, fig_w * height_mm / width_mm)))
    patches = [Circle((x * MM, z * MM), rr * MM) for x, z, rr in zip(xw, zc, rc)]
    ax.add_collection(PatchCollection(patches, facecolors=colours, edgecolors="0.25",
                                      linewidths=0.3))
    # Broken bonds near the plane (within the largest grain radius of it), by mode.
    handles = [Patch(fc=ROLE_COLOURS["lower"], ec="0.25", label="shale, lower block"),
               Patch(fc=ROLE_COLOURS["upper"], ec="0.25", label="shale, upper block"),
               Patch(fc=ROLE_COLOURS["proppant"], ec="0.25", label="proppant"),
               Patch(fc=ROLE_COLOURS["plastic"], ec="0.25", label="shale, yielded (plastic)")]
    n_near = 0
    if cracks and cracks["time"].size:
        cp, mode = cracks["position"], cracks["mode"]
        near = np.abs(cp[:, 1] - yc) < r.max()
        marks = {1: ("x", "#000000"), 2: ("+", "#0072B2"), 3: ("*", "#7B3294")}
        for code, (m, c) in marks.items():
            sel = near & (mode == code)
            if not sel.any():
                continue
            n_near += int(sel.sum())
            xs = x0 + np.mod(cp[sel, 0] - x0, x1 - x0)
            ax.scatter(xs * MM, cp[sel, 2] * MM, marker=m, c=c, s=28, lw=1.2, zorder=3)
            handles.append(Line2D([], [], ls="", marker=m, color=c, ms=7, mew=1.2,
                                  label=f"broken bond, {MODES[code]} ({int(sel.sum())})"))
    ax.set_xlim(x0 * MM, x1 * MM)
    if zc.size:
        ax.set_ylim((zc.min() - rc.max()) * MM, (zc.max() + rc.max()) * MM)
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("z [mm]")
    ax.legend(handles=handles, fontsize="small", loc="upper center", ncol=3,
              bbox_to_anchor=(0.5, -0.09 * 8.0 / fig.get_size_inches()[1]), frameon=False)
    levels = summary.get("levels") or []
    sigma = f", closure {levels[-1]['closure_stress_Pa'] / 1e6:.1f} MPa" if levels else ""
    ax.set_title(f"Section y = {yc * MM:.2f} mm at the end of the run{sigma}\n"
                 f"(grains cut by the plane drawn to scale; broken bonds within "
                 f"{r.max() * MM:.2f} mm of it)", fontsize="small")
    # The legend sits below the axes: the saved area is fitted to everything drawn.
    path = os.path.join(out_dir, "cell_section.png")
    fig.savefig(path, dpi=DPI, bbox_inches="tight", pad_inches=0.15)
    plt.close(fig)
    return path


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="run directory holding result.h5")
    parser.add_argument("--out", help="directory for the PNG files (default: the run directory)")
    parser.add_argument("--specimen", action="store_true",
                        help="write only the specimen test's stress_strain.png")
    args = parser.parse_args(argv)

    result = os.path.join(args.run, "result.h5")
    if not os.path.isfile(result):
        hint = " (result.h5.tmp exists: the run did not finish)" if os.path.isfile(
            result + ".tmp") else ""
        raise SystemExit(f"no {result}{hint}")
    out_dir = args.out or args.run
    os.makedirs(out_dir, exist_ok=True)

    series, cracks, case = read_run(result)
    summary = read_summary(args.run)
    if args.specimen:
        path = plot_specimen(series, summary, out_dir)
        if path is None:
            raise SystemExit(f"{result}: no specimen curve (axial_strain, deviator_stress)")
        print(f"wrote {path}")
        return 0
    written = [plot_energy(series, summary, out_dir), plot_walls(series, summary, out_dir),
               plot_bonds(series, cracks, summary, out_dir),
               plot_convergence(series, case, summary, out_dir), plot_specimen(series, summary, out_dir),
               plot_closure(summary, out_dir)]
    fracture = read_fracture(result)
    if fracture is not None:
        written += [plot_aperture_map(fracture, out_dir),
                    plot_section(fracture, cracks, summary, out_dir)]
    written = [w for w in written if w]
    print(f"wrote {len(written)} figures to {out_dir}: "
          + ", ".join(os.path.basename(w) for w in written))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
