"""Merges Google Benchmark JSON files into one: context of the first, all benchmarks. A program
whose benchmarks the filter all left out writes an empty file, which is skipped."""
import json
import os
import sys

out, *parts = sys.argv[1:]
merged = None
for path in parts:
    if os.path.getsize(path) == 0:
        continue
    with open(path) as f:
        data = json.load(f)
    if merged is None:
        merged = data
    else:
        merged["benchmarks"].extend(data["benchmarks"])
with open(out + ".tmp", "w") as f:
    json.dump(merged or {"benchmarks": []}, f, indent=1)
os.replace(out + ".tmp", out)
