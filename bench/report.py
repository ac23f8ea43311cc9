"""Prints fracdem's benchmark table: each benchmark's rate and its ratio to the scalar reference
measured in the same run (same family and thread count), plus float-over-double and
2-thread-over-1-thread ratios. Also the ratio helpers bench/compare uses.

usage: /usr/bin/python3 bench/report.py bench/results/latest.json
"""
import json
import re
import sys

RATE_KEYS = ("contacts/s", "bonds/s", "particle-steps/s", "particles/s")


def rates(path):
    """name -> (counter name, rate) for every benchmark with a rate counter."""
    with open(path) as f:
        data = json.load(f)
    # With --benchmark_repetitions the medians stand for the benchmark: these machines are
    # shared, and one repetition can run at half speed.
    benches = data.get("benchmarks", [])
    medians = [b for b in benches if b.get("aggregate_name") == "median"]
    out = {}
    for b in medians or [b for b in benches if b.get("run_type", "iteration") == "iteration"]:
        name = b.get("run_name", b["name"]) if medians else b["name"]
        for key in RATE_KEYS:
            if key in b:
                out[name] = (key, float(b[key]))
                break
    return out, data.get("context", {})


def reference_of(name):
    """The benchmark a ratio is taken against, or None."""
    m = re.match(r"^(contacts|bonds|step/\w+)/([\w-]+)/threads:(\d+)$", name)
    if m:
        family, kernel, threads = m.groups()
        if kernel == "scalar":
            return None
        return f"{family}/scalar/threads:{threads}"
    m = re.match(r"^contacts-features/(\w+)/(.+)$", name)
    if m:
        return f"contacts-features/{m.group(1)}/friction+plasticity+periodic"
    if name.startswith("neighbors/") and name != "neighbors/shuffled":
        return "neighbors/shuffled"
    return None


def ratios(r):
    """name -> rate / reference rate, for every benchmark whose reference ran."""
    out = {}
    for name, (_, rate) in r.items():
        ref = reference_of(name)
        if ref and ref in r and r[ref][1] > 0:
            out[name] = rate / r[ref][1]
    return out


def main(path):
    r, ctx = rates(path)
    q = ratios(r)
    print(f"host: {ctx.get('host_name', '?')}, {ctx.get('num_cpus', '?')} CPUs @ "
          f"{ctx.get('mhz_per_cpu', '?')} MHz, {ctx.get('date', '')}")
    print(f"{'benchmark':48s} {'rate':>14s}  {'counter':16s} {'vs reference':>12s}")
    for name, (key, rate) in r.items():
        ratio = f"{q[name]:.2f}x" if name in q else ""
        print(f"{name:48s} {rate / 1e6:11.2f} M/s  {key:16s} {ratio:>12s}")
    extra = []
    for name, (_, rate) in r.items():
        m = re.match(r"^(contacts|bonds)/([\w]+)-f32/threads:(\d+)$", name)
        if m:
            ref = f"{m.group(1)}/{m.group(2)}/threads:{m.group(3)}"
            if ref in r:
                extra.append(f"float over double, {name}: {rate / r[ref][1]:.2f}x")
        m = re.match(r"^(.*)/threads:2$", name)
        if m and f"{m.group(1)}/threads:1" in r:
            extra.append(f"2 threads over 1, {m.group(1)}: {rate / r[m.group(1) + '/threads:1'][1]:.2f}x")
    for line in extra:
        print(line)


if __name__ == "__main__":
    main(sys.argv[1])
