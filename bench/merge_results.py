"""Merges Google Benchmark JSON files into one: context of the first, all benchmarks."""
import json
import sys

out, *parts = sys.argv[1:]
merged = None
for path in parts:
    with open(path) as f:
        data = json.load(f)
    if merged is None:
        merged = data
    else:
        merged["benchmarks"].extend(data["benchmarks"])
with open(out + ".tmp", "w") as f:
    json.dump(merged or {"benchmarks": []}, f, indent=1)
import os
os.replace(out + ".tmp", out)
