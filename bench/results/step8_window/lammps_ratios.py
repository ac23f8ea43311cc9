"""fracdem over LAMMPS per round of a lammps_side_by_side folder, and the medians.
usage: /usr/bin/python3 lammps_ratios.py OUTDIR"""
import glob, json, os, re, statistics as st, sys

out = sys.argv[1]
rows = {}
for p in sorted(glob.glob(f"{out}/*.json")):
    r, k = os.path.basename(p).split(".")[:2]
    lmp = re.search(r"([\d.]+) M particle-steps/s", open(f"{out}/{r}.{k}.lammps.txt").read())
    for b in json.load(open(p))["benchmarks"]:
        name = re.sub(r"/iterations:\d+", "", b["name"])
        rate = b["particle-steps/s"] / 1e6
        rows.setdefault(name, []).append((int(r), rate, float(lmp.group(1))))
for name, v in rows.items():
    v.sort()
    q = [a / l for _, a, l in v]
    print(f"{name}: fracdem {' '.join(f'{a:.2f}' for _, a, _ in v)} M/s; "
          f"LAMMPS {' '.join(f'{l:.2f}' for _, _, l in v)} M/s")
    print(f"  over LAMMPS per round {' '.join(f'{x:.3f}' for x in q)}; "
          f"median {st.median(q):.3f} ({min(q):.3f}-{max(q):.3f})")
