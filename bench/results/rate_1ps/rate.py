#!/usr/bin/python3
"""Halving the shipped strain rate of profiles/ucs_oil_shale.toml (issue 10, item 4), paired by seed.

Reads the summary.json copies in this folder, named s<SEED>_<RATE>ps.summary.json (RATE 1 or 0p5),
each one `fracdem run profiles/ucs_oil_shale.toml --threads 2 [--set simulation.seed=SEED]
[--set 'stage.1.walls.top.velocity=[0,0,"-0.05 m/s"]']` (1 /s is the profile as shipped), and
prints the Markdown table of the README ("Rate and Δt"): per seed E, nu, UCS, the largest
unbalanced-force ratio before the peak and steps at both rates, the paired changes, their means.
"""
import glob
import json
import os
import re

HERE = os.path.dirname(os.path.abspath(__file__))
runs = {}
for p in glob.glob(os.path.join(HERE, "s*_*ps.summary.json")):
    m = re.match(r"s(\d+)_(1|0p5)ps\.summary\.json", os.path.basename(p))
    with open(p) as f:
        runs.setdefault(int(m.group(1)), {})[m.group(2)] = json.load(f)


def fig(d):
    return (f"{d['young_modulus_Pa'] / 1e9:.2f} GPa / {d['poisson_ratio']:.3f} / "
            f"{d['ucs_Pa'] / 1e6:.2f} MPa / {d['max_unbalanced_ratio_pre_peak']:.4f} "
            f"({d['steps']:,} steps)".replace(",", " "))


print("| seed | 1 /s (shipped): E / ν / UCS / unbalanced ratio before the peak | 0.5 /s: the same "
      "| ΔE | Δν | ΔUCS |")
print("| --- | --- | --- | --- | --- | --- |")
dE, dN, dU = [], [], []
for seed in sorted(runs):
    r = runs[seed]
    if "1" not in r or "0p5" not in r:
        continue
    a, b = r["1"], r["0p5"]
    e = b["young_modulus_Pa"] / a["young_modulus_Pa"] - 1
    n = b["poisson_ratio"] / a["poisson_ratio"] - 1
    u = b["ucs_Pa"] / a["ucs_Pa"] - 1
    dE.append(e), dN.append(n), dU.append(u)
    print(f"| {seed} | {fig(a)} | {fig(b)} | {100 * e:+.2f} % | {100 * n:+.2f} % | "
          f"{100 * u:+.2f} % |")
if dE:
    k = len(dE)
    print(f"| mean ({k} seeds) | | | {100 * sum(dE) / k:+.2f} % | {100 * sum(dN) / k:+.2f} % | "
          f"**{100 * sum(dU) / k:+.2f} %** |")
