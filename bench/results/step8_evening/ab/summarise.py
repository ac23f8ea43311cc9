#!/usr/bin/python3
"""Medians per benchmark of each ab/ process (OLD = main 0d093fb, NEW = this commit) and the
median of the per-pair ratios NEW/OLD (pairs in run order: 1-2, 3-4, 5-6).
   usage: summarise.py [DIR]   (default: this folder; ab2/ is read with ../ab/summarise.py ab2)"""
import glob, json, os, statistics, sys
here = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
runs = []
for f in sorted(glob.glob(os.path.join(here, "*.json")), key=lambda p: int(os.path.basename(p).split(".")[0])):
    tag = os.path.basename(f).split(".")[1]
    d = json.load(open(f))
    runs.append((tag, {b["run_name"]: b["particle-steps/s"] / 1e6 for b in d["benchmarks"]
                       if b.get("aggregate_name") == "median"}))
names = sorted(runs[0][1])
pairs = [(runs[k], runs[k + 1]) for k in range(0, len(runs) - 1, 2)]
print("| step | old (M particle-steps/s) | new | new / old, per pair | median |")
print("| --- | --- | --- | --- | --- |")
for n in names:
    old = [r[n] for t, r in runs if t == "old"]
    new = [r[n] for t, r in runs if t == "new"]
    ratios = []
    for a, b in pairs:
        o, w = (a, b) if a[0] == "old" else (b, a)
        ratios.append(w[1][n] / o[1][n])
    print(f"| `{n}` | {', '.join(f'{x:.2f}' for x in old)} | {', '.join(f'{x:.2f}' for x in new)} | "
          f"{', '.join(f'{x:.2f}' for x in ratios)} | {statistics.median(ratios):.2f} |")
