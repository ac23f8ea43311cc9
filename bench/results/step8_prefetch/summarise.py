#!/usr/bin/python3
"""Medians per benchmark of each binary over the rounds of a run/ output folder, the per-round
ratios of every binary over the first ("old"), the last binary over LAMMPS (same round) and
two threads over one (per round).
   usage: summarise.py DIR [TAG...]   (default tags: old gather new, those present)"""
import glob, json, os, re, statistics, sys
here = sys.argv[1]
rates = {}  # (round, tag) -> {name: M/s}
for f in glob.glob(os.path.join(here, "*.json")):
    r, tag = os.path.basename(f).split(".")[:2]
    d = json.load(open(f))
    rates[(int(r), tag)] = {b["run_name"]: b["particle-steps/s"] / 1e6 for b in d["benchmarks"]
                            if b.get("aggregate_name") == "median"}
present = {t for _, t in rates}
tags = [t for t in (sys.argv[2:] or ["old", "gather", "new"]) if t in present]
base, last = tags[0], tags[-1]
lammps = {}
for f in glob.glob(os.path.join(here, "*.lammps.txt")):
    m = re.search(r"([0-9.]+) M particle-steps/s", open(f).read())
    if m:
        lammps[int(os.path.basename(f).split(".")[0])] = float(m.group(1))
rounds = sorted({r for r, _ in rates})
med = statistics.median
fmt = lambda xs: ", ".join(f"{x:.2f}" for x in xs)
print("LAMMPS gran/hooke/history, M particle-steps/s per round: "
      f"{fmt([lammps[r] for r in rounds if r in lammps])}\n")
print("| step | " + " | ".join(tags) + " | "
      + " | ".join(f"{t} / {base}" for t in tags[1:]) + f" | {last} / LAMMPS |")
print("| --- |" + " --- |" * (2 * len(tags)))
for n in sorted(rates[(rounds[0], last)]):
    cells = [fmt([rates[(r, t)][n] for r in rounds]) for t in tags]
    for t in tags[1:]:
        xs = [rates[(r, t)][n] / rates[(r, base)][n] for r in rounds]
        cells.append(f"{med(xs):.2f} ({fmt(xs)})")
    lm = ([rates[(r, last)][n] / lammps[r] for r in rounds if r in lammps]
          if n.startswith("step/granular") and n.endswith("threads:1") else [])
    cells.append(f"{med(lm):.2f} ({fmt(lm)})" if lm else "")
    print(f"| `{n}` | " + " | ".join(cells) + " |")
print("\nTwo threads over one, per round:")
for n in sorted(rates[(rounds[0], last)]):
    if n.endswith("threads:2"):
        one = n.replace("threads:2", "threads:1")
        for t in tags:
            xs = [rates[(r, t)][n] / rates[(r, t)][one] for r in rounds]
            print(f"- `{n.rsplit('/', 1)[0]}` {t}: {med(xs):.2f} ({fmt(xs)})")
