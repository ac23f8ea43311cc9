#!/usr/bin/python3
"""Full-size UCS evidence (issue 13 item 1): reads the NAME.summary.json and NAME.time.txt copies
written by run.sh in this folder and writes accuracy_fullsize.md: per run the steps, CPU time, E,
nu, UCS, broken bonds, and the relative differences of the shipped run (safety 0.8, auto kernel)
from the finest-step run and from the others. The 2-thread run of the same profile and seed in
../rate_1ps/s11_1ps.summary.json (an earlier commit) is listed for the thread/commit check.

usage: table.py   (no arguments; prints the Markdown and writes accuracy_fullsize.md)
"""
import json
import os

HERE = os.path.dirname(os.path.abspath(__file__))
RUNS = [  # name, label
    ("safety0.8", "shipped: safety 0.8, auto kernel (AVX-512)"),
    ("safety0.4", "safety 0.4, auto kernel"),
    ("safety0.2", "safety 0.2, auto kernel"),
    ("safety0.8_scalar", "safety 0.8, scalar kernel"),
]
HEAD = [("young_modulus_Pa", "E", 1e9, "GPa", 3), ("poisson_ratio", "ν", 1, "", 4),
        ("ucs_Pa", "UCS", 1e6, "MPa", 2)]


def load(name):
    p = os.path.join(HERE, name + ".summary.json")
    if not os.path.exists(p):
        return None
    with open(p) as f:
        d = json.load(f)
    if d.get("status") != "completed":
        return None
    t = os.path.join(HERE, name + ".time.txt")
    if os.path.exists(t):
        with open(t) as f:
            u, s, w = (float(x) for x in f.read().split()[:3])
        d["cpu_s"], d["wall_s"] = u + s, w
    return d


def val(d, k, scale, unit, digits):
    return f"{d[k] / scale:.{digits}f}{' ' + unit if unit else ''}"


def sp(n):
    return f"{n:,}".replace(",", " ")


def rel(a, b, k):
    return 100 * (a[k] / b[k] - 1)


MACHINE = ("Machine: AMD EPYC (Zen 5) VM, AVX-512, 2 vCPUs shared with two other helpers' "
           "builds and runs (CPU times are from a loaded machine; step counts are exact).")
runs = {n: load(n) for n, _ in RUNS}
lines = ["| run | steps | CPU s (1 thread) | E | ν | UCS | broken bonds |",
         "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
for n, label in RUNS:
    d = runs[n]
    if d is None:
        lines.append(f"| {label} | not finished at this commit | | | | | |")
        continue
    lines.append(f"| {label} | {sp(d['steps'])} | {d.get('cpu_s', float('nan')):.0f} | " +
                 " | ".join(val(d, k, s, u, g) for k, _, s, u, g in HEAD) +
                 f" | {sp(d['bonds_broken'])} |")
with open(os.path.join(HERE, "..", "rate_1ps", "s11_1ps.summary.json")) as f:
    two = json.load(f)
lines.append(f"| earlier commit, 2 threads (../rate_1ps/s11_1ps) | {sp(two['steps'])} | – | " +
             " | ".join(val(two, k, s, u, g) for k, _, s, u, g in HEAD) +
             f" | {sp(two['bonds_broken'])} |")
lines.append("")
ship = runs["safety0.8"]
finest = next((runs[n] for n in ("safety0.2", "safety0.4") if runs[n]), None)
finest_name = next((n for n in ("safety0.2", "safety0.4") if runs[n]), None)
if ship:
    lines.append("| shipped run (safety 0.8, AVX-512) against | ΔE | Δν | ΔUCS "
                 "| Δ broken bonds |")
    lines.append("| --- | ---: | ---: | ---: | ---: |")
    for n, label in RUNS[1:]:
        d = runs[n]
        if d is None:
            continue
        tag = " (the finest step)" if n == finest_name else ""
        lines.append(f"| {label}{tag} | " +
                     " | ".join(f"{rel(ship, d, k):+.3f} %" for k, *_ in HEAD) +
                     f" | {rel(ship, d, 'bonds_broken'):+.2f} % |")
    lines.append("| earlier commit, 2 threads | " +
                 " | ".join(f"{rel(ship, two, k):+.3f} %" for k, *_ in HEAD) +
                 f" | {rel(ship, two, 'bonds_broken'):+.2f} % |")
    equal = all(ship[k] == two[k] for k in ("young_modulus_Pa", "poisson_ratio", "ucs_Pa",
                                             "bonds_broken", "steps"))
    lines.append("")
    lines.append("1-thread run of this commit and 2-thread run of the earlier commit: "
                 + ("E, ν, UCS, broken bonds and steps bitwise equal." if equal else
                    "NOT equal (see the row above)."))
head = [
    "# Full-size UCS: Δt and kernel at the shipped settings (issue 13 item 1)", "",
    "`profiles/ucs_oil_shale.toml` as shipped (20 across, 17 290 grains, seed 11, strain rate "
    "1 /s), one thread, niced: `bench/results/accuracy_fullsize/run.sh build/release "
    "/work/runs/ref13/fullsize` then `table.py` (this file). Each run is `fracdem run "
    "profiles/ucs_oil_shale.toml --threads 1` with `--set simulation.safety=S` (and "
    "`--set stage.seat.steps=40000`, a bound the quasi-static seating does not reach) or "
    "`--kernel scalar`; CPU = user + system by /usr/bin/time (`NAME.time.txt`: user, system, "
    "wall s); `NAME.summary.json` are the runs' own summaries. " + MACHINE, ""]
text = "\n".join(head + lines) + "\n"
with open(os.path.join(HERE, "accuracy_fullsize.md"), "w") as f:
    f.write(text)
print(text)
