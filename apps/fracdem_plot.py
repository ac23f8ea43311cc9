#!/usr/bin/python3
"""Plots every time series of a fracdem run against time.

Usage: /usr/bin/python3 apps/fracdem_plot.py runs/<case> [--out DIR] [--specimen]

Reads <run>/result.h5 (written by fracdem::io::ResultWriter) and writes one PNG per series,
<name>.png, into the run directory (or --out), plus energies.png with every energy_* series on
one set of axes, so that the energy balance can be judged at a glance. A specimen test (UCS,
triaxial, Brazilian) also gets stress_strain.png: deviator stress against axial and lateral
strain with the crack count on a second axis (for a disc: platen force against axial strain);
--specimen writes that figure alone (fracdem run does so at the end of a specimen run). Needs
Debian's python3-h5py and python3-matplotlib, hence the system Python.
"""

import argparse
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")  # no display on a compute node
import h5py  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_series(path):
    with h5py.File(path, "r") as f:
        if "series" not in f:
            raise SystemExit(f"{path} has no /series group: not a fracdem result file")
        series = {name: np.asarray(ds[()], dtype=float) for name, ds in f["series"].items()}
    if "time" not in series:
        raise SystemExit(f"{path}: /series has no 'time' to plot against")
    return series


def plot_one(time, values, name, out_dir):
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.plot(time, values, lw=1.2)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(name)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    path = os.path.join(out_dir, f"{name}.png")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_energies(time, series, out_dir):
    energies = {k: v for k, v in series.items() if k.startswith("energy_")}
    if not energies:
        return None
    fig, ax = plt.subplots(figsize=(7.2, 4.5))
    for name, values in sorted(energies.items()):
        ax.plot(time, values, lw=1.2, label=name[len("energy_"):])
    ax.set_xlabel("time [s]")
    ax.set_ylabel("energy [J]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    path = os.path.join(out_dir, "energies.png")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_specimen(series, run_dir, out_dir):
    """Stress-strain figure of a specimen test; None when the run has no specimen curve."""
    if "axial_strain" not in series or "deviator_stress" not in series:
        return None
    summary = {}
    path = os.path.join(run_dir, "summary.json")
    if os.path.isfile(path):
        with open(path) as f:
            summary = json.load(f)
    axial = 100.0 * series["axial_strain"]
    fig, ax = plt.subplots(figsize=(7.2, 4.8))
    disc = "tensile_strength_Pa" in summary
    if disc:
        ax.plot(axial, series["platen_force"] / 1e3, lw=1.4, color="C0", label="platen force")
        ax.set_ylabel("platen force [kN]")
        bts = summary.get("tensile_strength_Pa")
        title = f"Brazilian test: BTS = {bts / 1e6:.3g} MPa" if bts is not None else "Brazilian test"
        ax.set_xlabel("axial strain (platen gap) [%]")
    else:
        stress = series["deviator_stress"] / 1e6
        # Compression positive: the lateral extension is drawn at negative strain, the usual
        # picture of a UCS test with the two branches either side of the stress axis.
        lateral = -100.0 * series["lateral_strain"]
        ax.plot(axial, stress, lw=1.4, color="C0", label="axial strain")
        ax.plot(lateral, stress, lw=1.4, color="C2", label="lateral strain (particles)")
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
    ax2.plot(axial, series["cracks"], lw=1.0, color="C3", ls="--", label="cracks (axial strain)")
    ax2.set_ylabel("broken bonds")
    lines = [ln for ln in ax.get_lines() + ax2.get_lines() if not ln.get_label().startswith("_")]
    ax.legend(lines, [ln.get_label() for ln in lines], fontsize="small", loc="upper left")
    ax.set_title(title, fontsize="medium")
    fig.tight_layout()
    path = os.path.join(out_dir, "stress_strain.png")
    fig.savefig(path, dpi=120)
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

    series = read_series(result)
    time = series["time"]
    written = []
    if args.specimen:
        path = plot_specimen(series, args.run, out_dir)
        if path is None:
            raise SystemExit(f"{result}: no specimen curve (axial_strain, deviator_stress)")
        print(f"wrote {path}")
        return 0
    for name, values in series.items():
        if name == "time":
            continue
        if values.shape != time.shape:
            raise SystemExit(f"{result}: series '{name}' has {values.size} values, "
                             f"time has {time.size}")
        written.append(plot_one(time, values, name, out_dir))
    for extra in (plot_energies(time, series, out_dir), plot_specimen(series, args.run, out_dir)):
        if extra:
            written.append(extra)
    print(f"wrote {len(written)} plots to {out_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
