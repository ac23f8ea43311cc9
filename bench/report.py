"""Prints fracdem's benchmark table: each benchmark's rate and its ratio to the scalar reference
measured in the same run (same family and thread count), plus float-over-double and
2-thread-over-1-thread ratios, and the contact kernel against this machine's streaming
bandwidth. Also the ratio helpers bench/compare uses.

Rates are medians over the repetitions. A ratio is the median of per-repetition ratios: with
--benchmark_enable_random_interleaving every repetition round runs each benchmark once, so
the two rates of a ratio come from the same minutes of a shared machine whose speed drifts.

usage: /usr/bin/python3 bench/report.py bench/results/latest.json
"""
import json
import re
import statistics
import sys

RATE_KEYS = ("contacts/s", "bonds/s", "particle-steps/s", "particles/s", "bytes/s")
ISSUE_STREAM_BOUND = 300e6  # pair updates/s per core the issue quotes (120 B at 36 GB/s)


class Rate:
    """One benchmark: its rate counter, per-repetition rates and other counters."""

    def __init__(self, key):
        self.key = key
        self.by_rep = {}
        self.counters = {}

    @property
    def rate(self):
        return statistics.median(self.by_rep.values())


def rates(path):
    """name -> Rate for every benchmark with a rate counter; and the run's context."""
    with open(path) as f:
        data = json.load(f)
    out = {}
    for b in data.get("benchmarks", []):
        if b.get("run_type", "iteration") != "iteration":
            continue  # aggregates are recomputed here from the repetitions
        key = next((k for k in RATE_KEYS if k in b), None)
        if key is None:
            continue
        name = b.get("run_name", b["name"])
        r = out.setdefault(name, Rate(key))
        r.by_rep[b.get("repetition_index", len(r.by_rep))] = float(b[key])
        r.counters = b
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


def ratio(a, b):
    """Median over the repetitions both ran of a's rate over b's."""
    common = sorted(set(a.by_rep) & set(b.by_rep))
    if not common:
        return a.rate / b.rate
    return statistics.median(a.by_rep[k] / b.by_rep[k] for k in common)


def ratios(r):
    """name -> rate / reference rate, for every benchmark whose reference ran."""
    out = {}
    for name, rate in r.items():
        ref = reference_of(name)
        if ref and ref in r and r[ref].rate > 0:
            out[name] = ratio(rate, r[ref])
    return out


def main(path):
    r, ctx = rates(path)
    q = ratios(r)
    reps = max((len(v.by_rep) for v in r.values()), default=0)
    print(f"host: {ctx.get('host_name', '?')}, {ctx.get('num_cpus', '?')} CPUs @ "
          f"{ctx.get('mhz_per_cpu', '?')} MHz, {ctx.get('date', '')}; "
          f"medians of {reps} repetition(s)")
    print(f"{'benchmark':48s} {'rate':>14s}  {'counter':16s} {'vs reference':>12s}")
    for name, v in r.items():
        shown = f"{q[name]:.2f}x" if name in q else ""
        unit = "G" if v.key == "bytes/s" else "M"
        scale = 1e9 if v.key == "bytes/s" else 1e6
        print(f"{name:48s} {v.rate / scale:11.2f} {unit}/s  {v.key:16s} {shown:>12s}")
    for name, v in r.items():
        m = re.match(r"^(contacts|bonds)/([\w]+)-f32/threads:(\d+)$", name)
        if m:
            ref = f"{m.group(1)}/{m.group(2)}/threads:{m.group(3)}"
            if ref in r:
                print(f"float over double, {name}: {ratio(v, r[ref]):.2f}x")
        m = re.match(r"^(.*)/threads:2$", name)
        if m and f"{m.group(1)}/threads:1" in r:
            print(f"2 threads over 1, {m.group(1)}: {ratio(v, r[m.group(1) + '/threads:1']):.2f}x")
    stream = r.get("memory/stream/threads:1")
    for name, v in r.items():
        if not re.match(r"^contacts/[\w-]+/threads:1$", name) or "f32" in name:
            continue
        per_pair = v.counters.get("bytes_per_pair")
        if stream and per_pair:
            bound = stream.rate / per_pair
            print(f"{name}: {v.rate / 1e6:.1f} M pairs/s = {v.rate / bound:.0%} of this machine's "
                  f"streaming bound ({bound / 1e6:.0f} M/s at {stream.rate / 1e9:.1f} GB/s, "
                  f"{per_pair:.0f} B/pair), {v.rate / ISSUE_STREAM_BOUND:.0%} of the issue's "
                  f"300 M/s")


if __name__ == "__main__":
    main(sys.argv[1])
