"""Prints fracdem's benchmark table: each benchmark's rate and its ratio to the scalar reference
measured in the same run (same family and thread count), plus float-over-double and
2-thread-over-1-thread ratios, and the contact kernel against this machine's streaming
bandwidth. Also the ratio helpers bench/compare uses.

Rates are medians over the repetitions. A ratio is the median of per-repetition ratios: with
--benchmark_enable_random_interleaving every repetition round runs each benchmark once, so
the two rates of a ratio come from the same minutes of a shared machine whose speed drifts.

Also: LAMMPS side by side (fracdem's step over `lammps/granular/threads:1` of the same rounds,
and the bonded step over the issue's LAMMPS BPM figure, quoted), the scaling table of the
`step/.../n:<count>` benchmarks, and each step benchmark's roofline position (bench/dataflow.py
holds the bytes and flops per stage). --write adds these to the JSON file under
"fracdem_summary".

usage: /usr/bin/python3 bench/report.py [--write] bench/results/latest.json
"""
import json
import os
import re
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import dataflow  # noqa: E402

RATE_KEYS = ("contacts/s", "bonds/s", "particle-steps/s", "particles/s", "pairs/s", "bytes/s",
             "flops/s")
ISSUE_STREAM_BOUND = 300e6  # pair updates/s per core the issue quotes (120 B at 36 GB/s)
# LAMMPS BPM (bpm/rotational, 100k spheres, 330k bonds), per core, as issue 12 quotes it (LAMMPS
# 29 Aug 2024 -O3 -march=native on this machine kind); Debian's LAMMPS has no BPM to run here.
LAMMPS_BPM_QUOTED = (1.14e6, 1.31e6)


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
        # Options such as Iterations() or UseManualTime() append to the name; the stable name
        # is without them.
        name = re.sub(r"/(iterations:\d+|repetitions:\d+|min_time:[\d.]+|manual_time|real_time|"
                      r"process_time)", "", b.get("run_name", b["name"]))
        r = out.setdefault(name, Rate(key))
        r.by_rep[b.get("repetition_index", len(r.by_rep))] = float(b[key])
        r.counters = b
    return out, data.get("context", {})


def lockstep(path):
    """name -> per-repetition two_over_one of the step-threads/ benchmarks: wall time at 1 thread
    over wall time at 2 threads on one trajectory, stepped in alternating chunks."""
    with open(path) as f:
        data = json.load(f)
    out = {}
    for b in data.get("benchmarks", []):
        if b.get("run_type", "iteration") == "iteration" and "two_over_one" in b:
            name = re.sub(r"/iterations:\d+", "", b.get("run_name", b["name"]))
            out.setdefault(name, []).append(float(b["two_over_one"]))
    return out


def reference_of(name):
    """The benchmark a ratio is taken against, or None."""
    m = re.match(r"^(contacts|bonds|step/[\w-]+)/([\w-]+)/threads:(\d+)(/n:\d+)?$", name)
    if m:
        family, kernel, threads, size = m.groups()
        if kernel == "scalar":
            return None
        return f"{family}/scalar/threads:{threads}{size or ''}"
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


def main(path, write=False):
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
            print(f"2 threads over 1, {m.group(1)}: {ratio(v, r[m.group(1) + '/threads:1']):.2f}x"
                  " (per second of the calling thread's CPU time)")
    wall = lockstep(path)
    for name, v in wall.items():
        print(f"2 threads over 1, wall clock, {name}: {statistics.median(v):.2f}x (median of "
              f"{len(v)}, {min(v):.2f}-{max(v):.2f})")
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
    summary = {"ratios_vs_reference": q}
    summary["two_over_one_wall"] = {k: statistics.median(v) for k, v in wall.items()}
    summary["side_by_side"] = side_by_side(r)
    summary["scaling"] = scaling(r)
    summary["roofline"] = roofline(r)
    if write:
        with open(path) as f:
            data = json.load(f)
        data["fracdem_summary"] = summary
        with open(path + ".tmp", "w") as f:
            json.dump(data, f, indent=1)
        os.replace(path + ".tmp", path)


def side_by_side(r):
    """fracdem's step over LAMMPS on the same granular scene (median of per-round ratios), and the
    bonded step over the quoted BPM figure; printed and returned."""
    out = {}
    lmp = r.get("lammps/granular/threads:1")
    if lmp:
        c = lmp.counters
        print(f"\nLAMMPS side by side: {c.get('label', '')}, {c['particles']:.0f} spheres, "
              f"{lmp.rate / 1e6:.2f} M particle-steps/s (median of {len(lmp.by_rep)}), "
              f"{c['rebuilds_per_step'] * 1000:.1f} rebuilds per 1000 steps, "
              f"{c['pairs_per_particle']:.2f} neighbours per sphere, dt {c['dt']:.3g} s")
        out["lammps_granular"] = {"rate": lmp.rate, "by_round": lmp.by_rep,
                                  "rebuilds_per_step": c["rebuilds_per_step"]}
        for name, v in r.items():
            m = re.match(r"^step/granular/([\w-]+)/threads:1/n:\d+$", name)
            if m and v.counters.get("particles") == c["particles"]:
                q = ratio(v, lmp)
                print(f"  {name:44s} {v.rate / 1e6:7.2f} M/s = {q:.2f}x LAMMPS "
                      f"(median of per-round ratios; {v.counters['rebuilds_per_step'] * 1000:.1f} "
                      f"rebuilds per 1000 steps, dt {v.counters['dt']:.3g} s)")
                out[f"{name} / lammps"] = q
    lo, hi = LAMMPS_BPM_QUOTED
    for name, v in r.items():
        if re.match(r"^step/bonded/[\w-]+/threads:1(/n:100000)?$", name):
            print(f"  {name:44s} {v.rate / 1e6:7.2f} M/s = {v.rate / hi:.2f}-{v.rate / lo:.2f}x "
                  f"the quoted LAMMPS BPM {lo / 1e6:.2f}-{hi / 1e6:.2f} M/s (not run here)")
            out[f"{name} / lammps_bpm_quoted"] = [v.rate / hi, v.rate / lo]
    return out


def scaling(r):
    """Cost per particle-step against the particle count, per scene and kernel."""
    groups = {}
    for name, v in r.items():
        m = re.match(r"^(step/[\w-]+/[\w-]+/threads:\d+)/n:(\d+)$", name)
        if m:
            groups.setdefault(m.group(1), []).append((int(m.group(2)), v))
    out = {}
    if groups:
        print(f"\n{'scaling':40s} {'particles':>9s} {'M p-s/s':>8s} {'ns/p-s':>7s} "
              f"{'vs 100k':>7s} {'rebuild/1k':>10s} {'pairs/p':>7s} {'B/particle':>10s}")
    for g, rows in groups.items():
        rows.sort(key=lambda t: t[0])
        ref = next((v for n, v in rows if n == 100000), None)
        out[g] = {}
        for n, v in rows:
            c = v.counters
            rel = ratio(ref, v) if ref else float("nan")  # cost(n) / cost(100k)
            print(f"{g + '/n:' + str(n):40s} {c['particles']:9.0f} {v.rate / 1e6:8.2f} "
                  f"{1e9 / v.rate:7.1f} {rel:7.2f} {c['rebuilds_per_step'] * 1000:10.1f} "
                  f"{c['pairs_per_particle']:7.2f} {c['bytes_per_particle']:10.0f}")
            out[g][n] = {"particles": c["particles"], "rate": v.rate, "ns_per_particle_step":
                         1e9 / v.rate, "cost_vs_100k": rel, "rebuilds_per_step":
                         c["rebuilds_per_step"], "bytes_per_particle": c["bytes_per_particle"]}
        big = [1e9 / v.rate for n, v in rows if n >= 100000]
        if len(big) > 1:
            spread = max(big) / min(big) - 1
            print(f"  {g}: cost per particle-step from 100k up varies by {spread:.0%} "
                  f"(target: flat within 20 %)")
            out[g]["spread_100k_up"] = spread
    return out


def roofline(r):
    """Each step benchmark against min(STREAM / bytes, peak / flops) per particle-step."""
    out = {}
    peak = {isa: r[f"compute/fma/{isa}/threads:1"].rate for isa in ("avx512", "avx2")
            if f"compute/fma/{isa}/threads:1" in r}
    if not peak:
        return out
    lanes = {"avx512": 8, "avx2": 4}
    widest = max(peak, key=lambda k: lanes[k])
    scalar_peak = peak[widest] / lanes[widest]  # the same FMA ports, one lane
    print(f"\nroofline: bytes and flops per particle-step from bench/dataflow.py; peak "
          + ", ".join(f"{k} {v / 1e9:.1f} GFLOP/s" for k, v in peak.items())
          + f", scalar {scalar_peak / 1e9:.1f} (one lane)")
    print("(above 100 %: the scene's state fits in cache, the STREAM figure bounds DRAM traffic)")
    print(f"{'benchmark':44s} {'B/p-s':>6s} {'fl/p-s':>6s} {'GB/s':>5s} {'bound':>11s} "
          f"{'rate':>6s} {'of bound':>8s}")
    for name, v in r.items():
        m = re.match(r"^step/(granular|bonded|granular-frictionless)/([\w-]+)/threads:(\d+)(/n:\d+)?$",
                     name)
        if not m or "pairs_per_particle" not in v.counters:
            continue
        scene, kernel, threads = m.group(1), m.group(2), int(m.group(3))
        stream = r.get(f"memory/stream/threads:{threads}")
        if not stream:
            continue
        # The -f32 kernels run on float state columns (precision = "float").
        b, f = dataflow.per_particle_step(scene, v.counters["pairs_per_particle"],
                                          v.counters.get("bonds_per_particle", 0.0),
                                          "float" if kernel.endswith("-f32") else "double")
        p = (peak.get(kernel.removesuffix("-f32"), scalar_peak) if kernel != "scalar"
             else scalar_peak) * threads
        mem_bound, flop_bound = stream.rate / b, p / f
        bound = min(mem_bound, flop_bound)
        which = "memory" if mem_bound <= flop_bound else "flops"
        print(f"{name:44s} {b:6.0f} {f:6.0f} {stream.rate / 1e9:5.1f} {bound / 1e6:6.1f} M/s "
              f"{which[:3]} {v.rate / 1e6:6.2f} {v.rate / bound:8.0%}")
        out[name] = {"bytes_per_particle_step": b, "flops_per_particle_step": f,
                     "stream_bytes_per_s": stream.rate, "peak_flops_per_s": p,
                     "memory_bound": mem_bound, "flop_bound": flop_bound, "rate": v.rate,
                     "fraction_of_bound": v.rate / bound, "limited_by": which}
    return out


if __name__ == "__main__":
    args = sys.argv[1:]
    main(args[-1], write="--write" in args)
