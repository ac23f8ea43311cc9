#!/usr/bin/python3
"""Medians per benchmark of each binary over the rounds of ab/ (run), the per-round ratios
GATHER/OLD and NEW/OLD, NEW over LAMMPS (per round; the LAMMPS run of the same round) and the
two-thread over one-thread ratio of NEW (per round).
   usage: summarise.py [DIR]   (default: ab/ next to this file)"""
import glob, json, os, re, statistics, sys
here = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "ab")
rates = {}  # (round, tag) -> {name: M/s}
for f in glob.glob(os.path.join(here, "*.json")):
    r, tag = os.path.basename(f).split(".")[:2]
    d = json.load(open(f))
    rates[(int(r), tag)] = {b["run_name"]: b["particle-steps/s"] / 1e6 for b in d["benchmarks"]
                            if b.get("aggregate_name") == "median"}
lammps = {}
for f in glob.glob(os.path.join(here, "*.lammps.txt")):
    m = re.search(r"([0-9.]+) M particle-steps/s", open(f).read())
    if m: lammps[int(os.path.basename(f).split(".")[0])] = float(m.group(1))
rounds = sorted({r for r, _ in rates})
med = statistics.median
fmt = lambda xs: ", ".join(f"{x:.2f}" for x in xs)
print(f"LAMMPS gran/hooke/history, M particle-steps/s per round: {fmt([lammps[r] for r in rounds if r in lammps])}\n")
print("| step | old 825c7a8 | gather | new | gather / old | new / old | new / LAMMPS |")
print("| --- | --- | --- | --- | --- | --- | --- |")
names = sorted(rates[(rounds[0], "new")])
for n in names:
    col = {t: [rates[(r, t)][n] for r in rounds if (r, t) in rates] for t in ("old", "gather", "new")}
    go = [rates[(r, "gather")][n] / rates[(r, "old")][n] for r in rounds]
    no = [rates[(r, "new")][n] / rates[(r, "old")][n] for r in rounds]
    lm = ([rates[(r, "new")][n] / lammps[r] for r in rounds if r in lammps]
          if n.startswith("step/granular") and n.endswith("threads:1") else [])
    print(f"| `{n}` | {fmt(col['old'])} | {fmt(col['gather'])} | {fmt(col['new'])} | "
          f"{med(go):.2f} ({fmt(go)}) | {med(no):.2f} ({fmt(no)}) | "
          + (f"{med(lm):.2f} ({fmt(lm)})" if lm else "") + " |")
print("\nTwo threads over one, per round:")
for n in names:
    if not n.endswith("threads:2"): continue
    one = n.replace("threads:2", "threads:1")
    for t in ("old", "new"):
        xs = [rates[(r, t)][n] / rates[(r, t)][one] for r in rounds]
        print(f"- `{n.rsplit('/', 1)[0]}` {t}: {med(xs):.2f} ({fmt(xs)})")
