#!/usr/bin/python3
"""Summarises an ab_run folder: per size, scene and binary the ns per particle-step (CPU time) of
each process, their median, cost relative to 100k of the same binary, NEW/REF per pair, and the
scene counters (rebuilds per step, loaded contacts per particle, heap bytes per particle)."""
import glob, json, os, statistics, sys

d = sys.argv[1]
rows = {}
for f in sorted(glob.glob(os.path.join(d, "*.json"))):
    scene, n, tag = os.path.basename(f).split(".")[0].split("_")
    n = int(n)
    try:
        benchmarks = json.load(open(f))["benchmarks"]
    except (json.JSONDecodeError, KeyError):  # a run still writing, or one that failed
        continue
    for b in benchmarks:
        if not b["name"].startswith("step/"):
            continue
        rows.setdefault((scene, n, tag), []).append(b)
out = []
for scene in ("granular", "bonded"):
    for tag in ("ref", "new"):
        for n in sorted({k[1] for k in rows if k[0] == scene}):
            bs = rows.get((scene, n, tag), [])
            if bs:
                ns = [1e9 * b["s_per_particle_step"] for b in bs]
                out.append((scene, tag, n, bs[0]["particles"], ns, statistics.median(ns), bs))
for scene, tag, n, np_, ns, med, bs in out:
    base = next((m for s, t, nn, _, _, m, _ in out if s == scene and t == tag and nn == 100000), None)
    c = lambda k: statistics.median(b.get(k, float("nan")) for b in bs)
    print(f"{scene:8s} {tag} n={int(np_):8d} ns/ps={' '.join(f'{x:6.1f}' for x in ns)} median={med:6.1f} "
          f"vs100k={med / base if base else float('nan'):5.2f} rebuilds/step={c('rebuilds_per_step'):.3f} "
          f"contacts/p={c('contacts_per_particle'):.3f} heapB/p={c('bytes_per_particle'):.1f}")
print()
for scene in ("granular", "bonded"):
    for n in sorted({k[1] for k in rows if k[0] == scene}):
        r = [1e9 * b["s_per_particle_step"] for b in rows.get((scene, n, "ref"), [])]
        w = [1e9 * b["s_per_particle_step"] for b in rows.get((scene, n, "new"), [])]
        if r and w:
            print(f"{scene:8s} n={n:8d} new/ref speed = {statistics.median(r) / statistics.median(w):.3f} "
                  f"(ref {statistics.median(r):.1f} ns, new {statistics.median(w):.1f} ns)")
