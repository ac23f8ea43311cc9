"""Summary of ab.sh: per-round rates (M particle-steps/s, Google Benchmark CPU time) of the old
and new binaries, the median of the per-round ratios new/old, and the heap bytes per particle.
usage: /usr/bin/python3 bench/results/step8_rotation/summary.py [folder]"""
import json
import os
import statistics
import sys

d = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))


def rates(path):
    with open(path) as f:
        return {b["name"]: b["particle-steps/s"] for b in json.load(f)["benchmarks"]}


rounds = sorted({int(n.split("_")[1].split(".")[0]) for n in os.listdir(d)
                 if n.startswith("new_") and n.endswith(".json")})
old = [rates(os.path.join(d, f"old_{r}.json")) for r in rounds]
new = [rates(os.path.join(d, f"new_{r}.json")) for r in rounds]
print("| benchmark | old (M/s) | new (M/s) | new / old per round | median |")
print("| --- | --- | --- | --- | --- |")
for name in old[0]:
    o = [x[name] / 1e6 for x in old]
    n = [x[name] / 1e6 for x in new]
    q = [b / a for a, b in zip(o, n)]
    print(f"| `{name}` | {', '.join(f'{v:.2f}' for v in o)} | {', '.join(f'{v:.2f}' for v in n)} "
          f"| {', '.join(f'{v:.2f}' for v in q)} | {statistics.median(q):.2f} |")
print()
print("| bench_scaling, 97 336 spheres | old heap B/particle | new | old particle columns | new |")
print("| --- | --- | --- | --- | --- |")
with open(os.path.join(d, "heap_old.json")) as f:
    ho = {b["name"]: b for b in json.load(f)["benchmarks"]}
with open(os.path.join(d, "heap_new.json")) as f:
    hn = {b["name"]: b for b in json.load(f)["benchmarks"]}
for name in ho:
    a, b = ho[name], hn[name]
    print(f"| `{name}` | {a['bytes_per_particle']:.1f} | {b['bytes_per_particle']:.1f} | "
          f"{a['particle_bytes_per_particle']:.1f} | {b['particle_bytes_per_particle']:.1f} |")
