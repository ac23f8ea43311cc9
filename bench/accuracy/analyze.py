#!/usr/bin/python3
"""Accuracy against run time (issue 13, items 1 and 3): reads the sweeps run by
bench/accuracy/run and writes bench/results/accuracy.csv, accuracy.md, accuracy_spread.csv and
figures/pareto_<case>.png.

Every headline answer of a variant is compared with the case's reference run (study
"reference": the scalar kernel, double, the finest step, as issue 13 defines it): relative error
|x - x_ref| / |x_ref|. The same run on the auto kernel (AVX-512 on an AVX-512 CPU; study
"reference_avx512", or a "reference" row of an older sweep run on another kernel) is a row of its
own: its error is the kernel's effect on the reference itself. Run time is the CPU time of the run
(cpu_times.csv from cpu_monitor.py; user + system of all its threads): on a shared machine the
wall clock measures the share of the CPU a run got, not the code. The wall clock is listed too.

usage: analyze.py RUNS_DIR RESULTS_DIR [PRIOR_RESULTS_DIR]

With PRIOR_RESULTS_DIR (a results folder written by this script), a case whose grid sweeps are
all missing from RUNS_DIR (run folders not kept) takes its rows from PRIOR/accuracy.csv, which
stores every headline value, step count and CPU time, and its spread rows (which do not depend on
the reference) from PRIOR/accuracy_spread.csv; its errors and front are taken afresh against the
reference found (e.g. a new reference sweep in RUNS_DIR). Such rows are marked "prior" in the
source column.
"""
import csv
import math
import os
import sys

RUNS = os.path.abspath(sys.argv[1])
RESULTS = os.path.abspath(sys.argv[2])
PRIOR = os.path.abspath(sys.argv[3]) if len(sys.argv) > 3 else None

# case -> (sweep folders, headline columns with their labels, study/value of the shipped point);
# "reference_sweeps": sweeps that hold only the scalar reference (listed apart from the grid's, so
# that a grid re-derived from a prior results folder still finds its new reference)
CASES = {
    "impact": {
        "sweeps": ["impact"],
        "reference_sweeps": [],
        "headlines": [("contact_duration_s", "contact duration"), ("restitution", "restitution")],
        "default": ("dt", "50 ns"),
        "spread": [],
    },
    "ucs": {
        "sweeps": ["ucs", "ucs_threads", "ucs_features"],
        "reference_sweeps": ["ucs_reference_scalar"],
        "headlines": [("young_modulus_Pa", "E"), ("poisson_ratio", "nu"), ("ucs_Pa", "UCS")],
        "default": ("seed", "11"),  # the profile's own seed: the profile as shipped
        # while the scalar reference (ucs_reference_scalar.toml) has not completed
        "fallback_reference": [("reference_avx512",
                                '0.02; [0, 0, "-0.05 m/s"]; 400000; 4000000')],
        "spread": [("young_modulus_Pa", "E"), ("poisson_ratio", "nu"), ("ucs_Pa", "UCS"),
                   ("bonds_broken", "broken bonds")],
    },
    "embedment": {
        "sweeps": ["embedment_reference", "embedment", "embedment_threads"],
        "reference_sweeps": ["embedment_reference_scalar"],
        "headlines": [("aperture_mean_m", "aperture"), ("embedment_mean_m", "embedment"),
                      ("plastic_zone_fraction", "plastic fraction")],
        "default": ("seed", "5"),
        # while the scalar 0.02 reference (embedment_reference_scalar.toml, ~37 CPU-min) has not
        # completed, the AVX-512 one and then the finest completed safety lever stand in, labelled
        # provisional in every output
        "fallback_reference": [("reference_avx512", "0.02; 4000000"), ("safety_finest", "0.05"),
                               ("safety_fine", "0.2"), ("safety", "0.4")],
        "spread": [("aperture_mean_m", "aperture"), ("embedment_mean_m", "embedment"),
                   ("plastic_zone_fraction", "plastic fraction"), ("bonds_broken", "broken bonds")],
    },
}
TARGET = 0.005  # the example target: 0.5 %
HEADLINES_ALL = []  # every case's headline and spread columns, once each
for _spec in CASES.values():
    for _k, _ in _spec["headlines"] + _spec["spread"]:
        if _k not in HEADLINES_ALL:
            HEADLINES_ALL.append(_k)


def machine():
    """CPU model, vCPU count and AVX-512 of the machine the analysis runs on (the runs' own)."""
    model, avx512, family = "unknown CPU", False, ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name") and model == "unknown CPU":
                    model = line.split(":", 1)[1].strip()
                if line.startswith("cpu family") and line.split(":", 1)[1].strip() == "26":
                    family = " (Zen 5)"  # AMD family 1Ah
                if line.startswith("flags") and " avx512f" in line:
                    avx512 = True
    except OSError:
        pass
    if not model.startswith("AMD"):
        family = ""
    return f"{model}{family}, {os.cpu_count()} vCPUs, AVX-512 {'yes' if avx512 else 'no'}"


def fnum(s):
    try:
        return float(s)
    except (TypeError, ValueError):
        return math.nan


def run_key(path):
    return "/".join(os.path.normpath(path).split(os.sep)[-3:])


def read_cpu():
    """CPU seconds per run folder from every monitor's record (one cpu_times_SWEEP.csv per sweep,
    cpu_times.csv of an older run script): the monitors watch disjoint folders, so the parts of a
    folder found in several files (a case resumed by another invocation) add up. Keyed by the
    folder's last three parts (SWEEP/cases/CASE), so that a runs folder moved elsewhere keeps its
    record."""
    cpu = {}
    for name in sorted(os.listdir(RUNS)):
        if not (name.startswith("cpu_times") and name.endswith(".csv")):
            continue
        with open(os.path.join(RUNS, name)) as f:
            for r in csv.DictReader(f):
                d = run_key(r["out_dir"])
                cpu[d] = cpu.get(d, 0.0) + float(r["cpu_seconds"])
    return cpu


def impact_headlines(case_dir):
    """Contact duration (steps with an active contact x dt, one series row per step) and the
    restitution sqrt(KE_end / KE_start) (equal spheres, head-on, no rotation)."""
    path = os.path.join(case_dir, "series.csv")
    n_contact, dt, ke0, ke1 = 0, math.nan, math.nan, math.nan
    with open(path) as f:
        rows = csv.DictReader(line for line in f if not line.startswith("#"))
        for r in rows:
            if r["step"] == "0":
                ke0 = float(r["kinetic"])
                continue
            dt = float(r["dt"])
            ke1 = float(r["kinetic"])
            if float(r["contacts"]) > 0:
                n_contact += 1
    return {"contact_duration_s": n_contact * dt, "restitution": math.sqrt(ke1 / ke0)}


def swept_value(row, keys):
    vals = []
    for k in keys:  # a zip over several keys with one value (the 4 stages' speeds) says it once
        if row.get(k, "") != "" and row[k] not in vals:
            vals.append(row[k])
    return "; ".join(vals) if vals else "(base)"


def reference_study(study, swept):
    """The scalar run is the reference; a "reference" row of another kernel (the auto kernel of an
    older sweep: AVX-512 on the grid's CPU) is the AVX-512 reference, a row of its own."""
    if study == "reference" and swept.get("simulation.kernel", "auto") != "scalar":
        return "reference_avx512"
    return study


def load_prior(name, spec):
    """The rows of a case from PRIOR/accuracy.csv (values, steps and times as stored; errors are
    taken afresh), but those of the reference sweeps, which are read from RUNS_DIR."""
    rows = []
    path = os.path.join(PRIOR, "accuracy.csv")
    if not os.path.exists(path):
        return rows
    with open(path) as f:
        for r in csv.DictReader(f):
            if r["case"] != name or r.get("source", "prior") in spec["reference_sweeps"]:
                continue
            swept = {}
            parts = r["value"].split("; ")
            if r["study"] in ("seed", "kernel_seed"):  # the only studies read by key below
                swept["simulation.seed"] = parts[0]
                if r["study"] == "kernel_seed":
                    swept["simulation.kernel"] = parts[1]
            if r["study"] == "reference":
                # an older file's reference rows: impact names its kernel (scalar) first, the
                # grids' ran on the auto kernel
                swept["simulation.kernel"] = parts[0] if name == "impact" else "auto"
            row = {
                "case": name,
                "study": reference_study(r["study"], swept),
                "value": r["value"],
                "swept": swept,
                "run": r["run"],
                "status": r["status"],
                "threads": int(r["threads"]),
                "steps": fnum(r["steps"]),
                "particles": fnum(r["particles"]),
                "wall_clock_seconds": fnum(r["wall_clock_seconds"]),
                "cpu_seconds": fnum(r["cpu_seconds"]),
                "source": "prior",
            }
            for k in HEADLINES_ALL:
                row[k] = fnum(r.get(k))
            # the errors as stored (taken from the unrounded values): kept while the reference
            # is a prior row too (the stored values have 10 digits, too few for errors of 1e-5)
            row["prior_err"] = {k: fnum(v) for k, v in r.items() if k.startswith("err_")}
            rows.append(row)
    print(f"analyze: {name}: {len(rows)} rows from {path}", file=sys.stderr)
    return rows


def load_case(name, spec, cpu):
    rows = []
    have = [sw for sw in spec["sweeps"] if os.path.exists(os.path.join(RUNS, sw, "sweep.csv"))]
    prior = load_prior(name, spec) if PRIOR else []
    if not have:
        rows = prior
    # a case of a kept sweep that did not complete there (its folder copied before it ended) but
    # did in the prior results: the prior row
    done_before = {(r["study"], r["run"]): r for r in prior if r["status"] == "completed"}
    for sw in spec["reference_sweeps"] + (spec["sweeps"] if have or not PRIOR else []):
        path = os.path.join(RUNS, sw, "sweep.csv")
        if not os.path.exists(path):
            print(f"analyze: {path} missing, skipped", file=sys.stderr)
            continue
        with open(path) as f:
            reader = csv.DictReader(f)
            cols = reader.fieldnames
            swept = cols[2:cols.index("status")]
            for r in reader:
                case_dir = os.path.normpath(os.path.join(RUNS, sw, "cases", r["case"]))
                row_swept = {k: r[k] for k in swept if r.get(k, "") != ""}
                row = {
                    "case": name,
                    "study": reference_study(r["study"], row_swept),
                    "value": ("2 threads" if sw.endswith("_threads") else
                              "track_energy false" if sw.endswith("_features") else
                              swept_value(r, swept)),
                    "swept": row_swept,
                    "run": r["case"],
                    "status": r["status"],
                    "threads": 2 if sw.endswith("_threads") else 1,
                    "steps": fnum(r.get("steps")),
                    "particles": fnum(r.get("particles")),
                    "wall_clock_seconds": fnum(r.get("wall_clock_seconds")),
                    "cpu_seconds": cpu.get(run_key(case_dir), math.nan),
                    "source": sw,
                }
                if r["status"] == "completed":
                    if name == "impact":
                        row.update(impact_headlines(case_dir))
                    else:
                        for k, _ in spec["headlines"] + spec["spread"]:
                            row[k] = fnum(r.get(k))
                elif (row["study"], row["run"]) in done_before:
                    row = done_before[(row["study"], row["run"])]
                rows.append(row)
    return sorted(rows, key=lambda r: r["study"] != "reference")  # the reference first


def relative(a, b):
    if math.isnan(a) or math.isnan(b) or b == 0:
        return math.nan
    return abs(a - b) / abs(b)


def pareto(points):
    """Indices of the points no other point beats in both time and error."""
    front = []
    for i, (t, e) in enumerate(points):
        if math.isnan(t) or math.isnan(e):
            continue
        dominated = any(
            (t2 <= t and e2 <= e) and (t2 < t or e2 < e)
            for j, (t2, e2) in enumerate(points) if j != i and not (math.isnan(t2) or math.isnan(e2)))
        if not dominated:
            front.append(i)
    return front


def spread(values):
    """(max - min) / |mean| of a list of numbers."""
    v = [x for x in values if not math.isnan(x)]
    if len(v) < 2:
        return math.nan
    m = sum(v) / len(v)
    return (max(v) - min(v)) / abs(m) if m else math.nan


def pct(x, digits=2):
    return "–" if math.isnan(x) else f"{100 * x:.{digits}f} %"


def is_other_seed(name, r):
    """A run of another packing (the seed-spread runs): no speed lever, left out of the front."""
    seed = r["swept"].get("simulation.seed")
    base = {"ucs": "11", "embedment": "5"}.get(name)
    return seed is not None and seed != base


def analyse(name, spec, rows, noise_max):
    heads = spec["headlines"]
    ref = next((r for r in rows if r["study"] == "reference" and r["status"] == "completed"), None)
    for study, value in ([] if ref else spec.get("fallback_reference", [])):
        ref = next((r for r in rows if (r["study"], r["value"]) == (study, value)
                    and r["status"] == "completed"), None)
        if ref:
            ref["provisional_reference"] = True
            break
    dflt = next((r for r in rows if (r["study"], r["value"]) == spec["default"]
                 and r["status"] == "completed"), None)
    same_prior = ref is not None and ref.get("source") == "prior"
    for r in rows:
        for k, _ in heads:
            r["err_" + k] = (r["prior_err"].get("err_" + k, math.nan)
                             if same_prior and r.get("source") == "prior" else
                             relative(r.get(k, math.nan), ref[k]) if ref else math.nan)
        errs = [r["err_" + k] for k, _ in heads]
        r["max_error"] = math.nan if any(math.isnan(e) for e in errs) else max(errs)
        r["cpu_speedup_vs_default"] = (dflt["cpu_seconds"] / r["cpu_seconds"]
                                       if dflt and r["cpu_seconds"] > 0 else math.nan)
        # the cost of a step apart from the number of steps (a quasi-static stage ends at a
        # step that a lever moves: the reorder interval, the kernel)
        r["cpu_us_per_step"] = (1e6 * r["cpu_seconds"] / r["steps"]
                                if r["steps"] > 0 else math.nan)
        r["default"] = r is dflt
        # the run the errors are taken against ("provisional": a stand-in for the reference)
        r["is_reference"] = ("provisional" if r is ref and r.get("provisional_reference") else
                             r is ref)
    # one point per distinct run (studies share runs); other packings are no lever
    uniq = {}
    for r in rows:
        if r["status"] == "completed" and not is_other_seed(name, r):
            uniq.setdefault(r["run"], r)
    runs = list(uniq.values())
    pts = [(r["cpu_seconds"], r["max_error"]) for r in runs]
    front = {runs[i]["run"] for i in pareto(pts)}
    # Within noise: no other run is faster and better by more than the kernel spread (the
    # chaotic noise floor: errors below it are not resolved by one run per setting).
    near = set()
    for r in runs:
        t, e = r["cpu_seconds"], r["max_error"]
        if math.isnan(t) or math.isnan(e):
            continue
        if not any(t2 < t and e2 < e - noise_max for t2, e2 in pts
                   if not (math.isnan(t2) or math.isnan(e2))):
            near.add(r["run"])
    for r in rows:
        r["on_front"] = r["run"] in front
        r["on_front_within_noise"] = r["run"] in near
        r["lever"] = not is_other_seed(name, r)
    return ref, dflt, runs


def prior_spreads(name):
    """The spread rows of a case from PRIOR/accuracy_spread.csv (a case re-derived from there has
    no broken-bond counts; the spreads do not depend on the reference)."""
    out = []
    with open(os.path.join(PRIOR, "accuracy_spread.csv")) as f:
        for r in csv.DictReader(f):
            if r["case"] == name:
                out.append((name, r["headline"], fnum(r["kernel_spread"]),
                            [fnum(x) for x in r["kernel_spreads_per_seed"].split()],
                            fnum(r["seed_spread"]),
                            [fnum(x) for x in r["seed_spreads_per_kernel"].split()]))
    return out


def spreads(name, spec, rows):
    """Kernel spread (same seed, the kernels run on it) against seed spread (same kernel, three
    seeds), per headline."""
    if any(r.get("source") == "prior" and r["study"] in ("seed", "kernel_seed") for r in rows):
        return prior_spreads(name)
    out = []
    ok = [r for r in rows if r["status"] == "completed"]
    if name in ("ucs", "embedment"):
        # the kernel x seed grid names scalar (and avx2 for UCS); the seed study's runs are the
        # auto kernel (avx512 on an AVX-512 CPU)
        by = {}
        for r in ok:
            if r["study"] == "kernel_seed":
                by[(r["swept"]["simulation.seed"], r["swept"]["simulation.kernel"])] = r
            elif r["study"] == "seed":
                by[(r["swept"]["simulation.seed"], "auto")] = r
        seeds = sorted({s for s, _ in by})
        kerns = sorted({k for _, k in by})
        for k, label in spec["spread"]:
            ks = [spread([by[(s, q)][k] for q in kerns if (s, q) in by]) for s in seeds]
            ss = [spread([by[(s, q)][k] for s in seeds if (s, q) in by]) for q in kerns]
            ks = [x for x in ks if not math.isnan(x)]
            ss = [x for x in ss if not math.isnan(x)]
            out.append((name, label, max(ks) if ks else math.nan, ks, max(ss) if ss else math.nan,
                        ss))
    return out


def plot(name, spec, rows, runs, ref, dflt, noise):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    heads = spec["headlines"]
    panels = heads + [("max_error", "largest of the headline errors")]
    ncol = 2
    nrow = (len(panels) + 1) // 2
    fig, axes = plt.subplots(nrow, ncol, figsize=(13, 5.2 * nrow), squeeze=False)
    axes = [list(a for row in axes for a in row)]
    for ax in axes[0][len(panels):]:
        ax.axis("off")
    studies = sorted({r["study"] for r in rows})
    cmap = plt.get_cmap("tab10")
    color = {s: cmap(i % 10) for i, s in enumerate(studies)}
    nonzero = [r[k if k == "max_error" else "err_" + k] for r in runs for k, _ in panels]
    nonzero = [e for e in nonzero if not math.isnan(e) and e > 0]
    floor = 0.3 * min(nonzero) if nonzero else 1e-7  # the reference (error 0) is drawn there
    for ax, (k, label) in zip(axes[0], panels):
        key = k if k == "max_error" else "err_" + k
        pts = [(r["cpu_seconds"], max(r[key], floor), r) for r in runs
               if not (math.isnan(r["cpu_seconds"]) or math.isnan(r[key]))]
        for t, e, r in pts:
            studies_of_run = [x["study"] for x in rows if x["run"] == r["run"]]
            s = studies_of_run[0]
            is_d = dflt is not None and r["run"] == dflt["run"]
            is_r = ref is not None and r["run"] == ref["run"]
            marker = "*" if is_d else ("s" if is_r else "o")
            ax.scatter(t, e, color=color[s], marker=marker, s=140 if marker == "*" else 36,
                       zorder=3, edgecolor="k" if marker != "o" else "none")
            val = r["value"].replace('[0, 0, "', "").replace('"]', "").replace(" m/s", "m/s")
            tag = ("default" if is_d else "reference" if is_r else
                   "reference (AVX-512)" if s == "reference_avx512" else f"{s} {val}")
            ax.annotate(tag, (t, e), fontsize=7, xytext=(3, 3), textcoords="offset points")
        fr = sorted(pareto([(t, e) for t, e, _ in pts]))
        fp = sorted((pts[i][0], pts[i][1]) for i in fr)
        if fp:
            xs, ys = [fp[0][0]], [fp[0][1]]
            for t, e in fp[1:]:
                xs += [t, t]
                ys += [ys[-1], e]
            ax.plot(xs, ys, "k-", lw=0.8, zorder=2, label="Pareto front")
        ax.axhline(TARGET, color="r", ls=":", lw=1, label="0.5 % target")
        if k in noise and not math.isnan(noise[k][0]):
            ax.axhline(noise[k][0], color="g", ls="--", lw=1, label="kernel spread")
            if not math.isnan(noise[k][1]):
                ax.axhline(noise[k][1], color="m", ls="-.", lw=1, label="seed spread")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("run time, CPU s")
        ax.set_ylabel("relative error against the reference")
        ax.set_title(label, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    handles = [plt.Line2D([], [], color=color[s], marker="o", ls="", label=s) for s in studies]
    h2, l2 = axes[0][0].get_legend_handles_labels()
    axes[0][len(panels) - 1].legend(handles=handles + h2, fontsize=8, loc="best")
    prov = (f"PROVISIONAL reference {ref['study']} {ref['value']}; "
            if ref.get("provisional_reference") else "")
    fig.suptitle(f"{name}: run time against error ({prov}the reference, error 0, drawn at "
                 f"{floor:.1g}; "
                 f"star = shipped default, square = reference)\n{machine()}, shared",
                 fontsize=10)
    fig.tight_layout()
    os.makedirs(os.path.join(RESULTS, "figures"), exist_ok=True)
    out = os.path.join(RESULTS, "figures", f"pareto_{name}.png")
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def fmt_val(k, x):
    if math.isnan(x):
        return "–"
    if k.endswith("_m"):
        return f"{x * 1e6:.2f} µm"
    if k.endswith("_s"):
        return f"{x * 1e6:.4f} µs"
    if k.endswith("_Pa"):
        return f"{x / 1e6:.2f} MPa" if k == "ucs_Pa" else f"{x / 1e9:.3f} GPa"
    return f"{x:.5g}"


def main():
    cpu = read_cpu()
    all_rows, md, spread_rows = [], [], []
    md.append("# Accuracy against run time (issue 13)\n")
    md.append("Written by `bench/accuracy/analyze.py` from the sweeps of `./fracdem bench accuracy`. "
              "Run time: CPU seconds of the run (all threads); error: relative to the case's "
              "reference run. `front`: on the Pareto front of run time against the largest "
              "headline error. Every lever is a change from the profile as shipped (the "
              "`default` row: the profile's own seed). Machine: " + machine() + ", shared with "
              "other jobs (hence CPU time, not wall time).\n")
    for name, spec in CASES.items():
        rows = load_case(name, spec, cpu)
        if not rows:
            continue
        sp = spreads(name, spec, rows)
        spread_rows += sp
        noise = {}
        for _, label, ks, _, ss, _ in sp:
            for k, l2 in spec["headlines"]:
                if l2 == label:
                    noise[k] = (ks, ss)
        noise_max = max([v[0] for v in noise.values() if not math.isnan(v[0])] or [0.0])
        ref, dflt, runs = analyse(name, spec, rows, noise_max)
        if ref:
            png = plot(name, spec, rows, runs, ref, dflt, noise)
            print(f"analyze: wrote {png}")
        all_rows += rows
        heads = spec["headlines"]
        md.append(f"\n## {name}\n")
        if ref and ref.get("provisional_reference"):
            md.append("Reference: **PROVISIONAL**, the " + ref["study"] + " lever " + ref["value"] +
                      " (the scalar safety-0.02 reference had not completed; rerun the analysis "
                      "when it has): " + ", ".join(
                f"{l} {fmt_val(k, ref[k])}" for k, l in heads) +
                f"; {ref['cpu_seconds']:.1f} CPU s.\n")
        elif ref:
            md.append("Reference (" + ref["value"] + "): " + ", ".join(
                f"{l} {fmt_val(k, ref[k])}" for k, l in heads) +
                f"; {ref['steps']:.0f} steps, {ref['cpu_seconds']:.1f} CPU s.\n")
        ref512 = next((r for r in rows if r["study"] == "reference_avx512"
                       and r["status"] == "completed" and r is not ref), None)
        if ref and ref512:
            md.append("The same reference on the auto kernel (AVX-512 here; study "
                      "reference_avx512): " +
                      ", ".join(f"{l} {fmt_val(k, ref512[k])} ({pct(ref512['err_' + k], 3)} from "
                                f"the scalar one)" for k, l in heads) +
                      f"; {ref512['steps']:.0f} steps, {ref512['cpu_seconds']:.1f} CPU s "
                      "(the kernel's effect on the reference itself).\n")
        if any(r.get("source") == "prior" for r in rows):
            md.append("Rows re-derived from an earlier results folder (their run folders were not "
                      "kept): values, steps and CPU times as stored there, errors taken afresh; "
                      "the spreads as stored.\n")
        if dflt:
            md.append("Shipped default: " + ", ".join(
                f"{l} {fmt_val(k, dflt[k])} ({pct(dflt['err_' + k])})" for k, l in heads) +
                f"; {dflt['cpu_seconds']:.1f} CPU s" +
                (", on the Pareto front." if dflt["on_front"] else
                 (", on the Pareto front within the noise (kernel spread "
                  f"{pct(noise_max)})." if dflt["on_front_within_noise"] else
                  ", NOT on the Pareto front.")) + "\n")
        md.append("| lever | value | CPU s | wall s | speed-up vs default | steps | CPU µs/step | " +
                  " | ".join(f"err {l}" for _, l in heads) + " | max err | front |")
        md.append("| --- | --- | ---: | ---: | ---: | ---: | ---: | " + " | ".join("---:" for _ in heads) +
                  " | ---: | --- |")
        md_front = lambda r: ("yes" if r["on_front"] else
                              ("within noise" if r["on_front_within_noise"] else ""))
        for r in rows:
            if r["status"] != "completed":
                md.append(f"| {r['study']} | {r['value']} | – | – | – | – | – | " +
                          " | ".join("–" for _ in heads) + f" | {r['status']} | |")
                continue
            tag = " (default)" if r["default"] else ""
            md.append(
                f"| {r['study']}{tag} | {r['value']} | {r['cpu_seconds']:.2f} | "
                f"{r['wall_clock_seconds']:.1f} | {r['cpu_speedup_vs_default']:.2f} | "
                f"{r['steps']:.0f} | {r['cpu_us_per_step']:.1f} | " +
                " | ".join(pct(r["err_" + k], 3) for k, _ in heads) +
                f" | {pct(r['max_error'], 3)} | "
                f"{md_front(r) if r['lever'] else 'other packing: seed spread'} |")
        if sp:
            md.append("\nKernel spread (same seed; the kernel_seed study's kernels and auto = "
                      "avx512 here) against seed spread (same kernel, 3 seeds), (max - min) / mean:\n")
            md.append("| headline | kernel spread | seed spread | kernel < seed |")
            md.append("| --- | ---: | ---: | --- |")
            for _, label, ks, ksl, ss, ssl in sp:
                md.append(f"| {label} | {pct(ks)} (" + ", ".join(pct(x) for x in ksl) + ") | "
                          f"{pct(ss)} (" + ", ".join(pct(x) for x in ssl) + ") | "
                          f"{'–' if math.isnan(ks) or math.isnan(ss) else 'yes' if ks < ss else 'NO'} |")
    cols = ["case", "study", "value", "run", "source", "status", "default", "is_reference", "lever",
            "on_front", "on_front_within_noise", "threads",
            "particles", "steps", "cpu_seconds", "wall_clock_seconds", "cpu_speedup_vs_default",
            "cpu_us_per_step"]
    heads_all = []
    for spec in CASES.values():
        for k, _ in spec["headlines"]:
            if k not in heads_all:
                heads_all.append(k)
    cols += heads_all + ["err_" + k for k in heads_all] + ["max_error"]
    os.makedirs(RESULTS, exist_ok=True)
    with open(os.path.join(RESULTS, "accuracy.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in all_rows:
            w.writerow(["" if (isinstance(r.get(c), float) and math.isnan(r.get(c))) else
                        (f"{r[c]:.10g}" if isinstance(r.get(c), float) else r.get(c, ""))
                        for c in cols])
    with open(os.path.join(RESULTS, "accuracy_spread.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["case", "headline", "kernel_spread", "seed_spread", "kernel_spreads_per_seed",
                    "seed_spreads_per_kernel"])
        for name, label, ks, ksl, ss, ssl in spread_rows:
            w.writerow([name, label, f"{ks:.6g}", f"{ss:.6g}", " ".join(f"{x:.6g}" for x in ksl),
                        " ".join(f"{x:.6g}" for x in ssl)])
    with open(os.path.join(RESULTS, "accuracy.md"), "w") as f:
        f.write("\n".join(md) + "\n")
    print(f"analyze: wrote {RESULTS}/accuracy.csv, accuracy.md, accuracy_spread.csv")


main()
