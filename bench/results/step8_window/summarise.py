"""Per-round rates and ratios of a bench/results/step8_window/run folder.
usage: /usr/bin/python3 summarise.py OUTDIR"""
import glob, json, os, re, statistics as st, sys

out = sys.argv[1]
rounds = sorted({int(os.path.basename(p).split(".")[0]) for p in glob.glob(f"{out}/*.json")})
tags = sorted({os.path.basename(p).split(".")[1] for p in glob.glob(f"{out}/*.json")})
rows = {}
for r in rounds:
    lmp = open(f"{out}/{r}.lammps.txt").read()
    m = re.search(r"([\d.]+) M particle-steps/s", lmp)
    rows.setdefault("lammps", []).append(float(m.group(1)) if m else float("nan"))
    for t in tags:
        for b in json.load(open(f"{out}/{r}.{t}.json"))["benchmarks"]:
            name = re.sub(r"/iterations:\d+", "", b["name"])
            rows.setdefault(f"{t} {name}", []).append(b["particle-steps/s"] / 1e6)
            rows.setdefault(f"{t} {name} rebuilds", []).append(b["rebuilds_per_step"])
fmt = lambda v: " ".join(f"{x:6.3f}" for x in v)
print("rates, M particle-steps/s, per round; then medians")
for k, v in rows.items():
    if not k.endswith("rebuilds"):
        print(f"{k:48s} {fmt(v)}   median {st.median(v):6.3f}")
print("\nratios per round (median)")
for t in tags:
    for s in ("granular", "bonded"):
        for isa in ("avx512", "scalar"):
            a, b = rows.get(f"{t} step/{s}/{isa}/threads:1"), rows.get(f"{t} step/{s}/{isa}/threads:2")
            if a and b:
                q = [y / x for x, y in zip(a, b)]
                print(f"{t} {s} {isa} 2 threads over 1: {fmt(q)}   median {st.median(q):.3f}")
    for isa in ("avx512", "scalar"):
        a = rows.get(f"{t} step/granular/{isa}/threads:1")
        if a:
            q = [x / l for x, l in zip(a, rows["lammps"])]
            print(f"{t} granular {isa} 1 thread over LAMMPS: {fmt(q)}   median {st.median(q):.3f}")
if "old" in tags and len(tags) == 2:
    other = next(t for t in tags if t != "old")
    for k in [k for k in rows if k.startswith("old ") and not k.endswith("rebuilds")]:
        k2 = other + k[3:]
        if k2 in rows:
            q = [b / a for a, b in zip(rows[k], rows[k2])]
            print(f"{other} over old, {k[4:]}: {fmt(q)}   median {st.median(q):.3f}")
