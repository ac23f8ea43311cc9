"""Float against double (issue 12 item 3): the headline results of the three sweeps of this
folder, side by side, with the relative difference float/double - 1 (impact: contact duration
and restitution from the per-step series, as bench/accuracy/analyze.py computes them).

usage: /usr/bin/python3 errors.py RUNS_DIR      (RUNS_DIR = runs/float_storage)
"""
import csv
import math
import os
import sys

runs = sys.argv[1]
HEAD = {
    "ucs": [("young_modulus_Pa", "E"), ("poisson_ratio", "nu"), ("ucs_Pa", "UCS"),
            ("bonds_broken", "broken bonds")],
    "embedment": [("aperture_mean_m", "aperture"), ("embedment_mean_m", "embedment"),
                  ("plastic_zone_fraction", "plastic fraction"), ("bonds_broken", "broken bonds")],
}


def impact(case_dir):
    n_contact, dt, ke0, ke1 = 0, math.nan, math.nan, math.nan
    with open(os.path.join(case_dir, "series.csv")) as f:
        for r in csv.DictReader(line for line in f if not line.startswith("#")):
            if r["step"] == "0":
                ke0 = float(r["kinetic"])
                continue
            dt, ke1 = float(r["dt"]), float(r["kinetic"])
            n_contact += float(r["contacts"]) > 0
    return {"contact duration": n_contact * dt, "restitution": math.sqrt(ke1 / ke0)}


def rows(name):
    path = os.path.join(runs, name, "sweep.csv")
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return [r for r in csv.DictReader(f) if r["status"] == "completed"]


print("| case | quantity | double | float | float/double - 1 |")
print("| --- | --- | --- | --- | --- |")
by = {r["simulation.precision"]: r for r in rows("impact")}
if len(by) == 2:
    d, f = (impact(os.path.join(runs, "impact", "cases", by[p]["case"])) for p in ("double", "float"))
    for k in d:
        print(f"| impact | {k} | {d[k]:.9g} | {f[k]:.9g} | {f[k] / d[k] - 1:+.2e} |")
def variant(r):
    if r.get("simulation.precision") == "float":
        return "float"
    return "scalar" if r.get("simulation.kernel") == "scalar" else "double"


for name, keys in HEAD.items():
    groups = {}
    for r in rows(name) + rows(name + "_kernel"):
        groups.setdefault(r.get("simulation.seed", ""), {})[variant(r)] = r
    for seed, by in sorted(groups.items()):
        if "double" not in by or "float" not in by:
            continue
        label = f"{name}" + (f" seed {seed}" if seed else "")
        for k, q in keys + [("steps", "steps"), ("steps_per_second", "steps/s (loaded)")]:
            d, f = float(by["double"][k]), float(by["float"][k])
            rel = f / d - 1 if d != 0 else math.nan
            print(f"| {label} | {q} | {d:.6g} | {f:.6g} | {rel:+.2e} |")
        if "scalar" in by:  # the kernel spread in double: the 'float' column is the scalar run
            for k, q in keys[:3]:
                d, f = float(by["double"][k]), float(by["scalar"][k])
                print(f"| {label}, scalar vs AVX-512 (double) | {q} | {d:.6g} | {f:.6g} | "
                      f"{f / d - 1:+.2e} |")
    # the seed spread in double, for scale
    seeds = [by["double"] for by in groups.values() if "double" in by]
    if len(seeds) == 2:
        for k, q in keys[:3]:
            a, b = float(seeds[0][k]), float(seeds[1][k])
            print(f"| {name} seeds 11/12 (double) | {q} | {a:.6g} | {b:.6g} | {b / a - 1:+.2e} |")
