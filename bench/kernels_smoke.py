"""Smoke test of the step benchmarks' fixed window and of step-threads (ctest
fracdem_bench.kernels_smoke): an 8^3 scene for a few steps. Checks what the counters must be,
not timings: each step benchmark runs the same trajectory at 1 and 2 threads (same rebuild count
and contact density), the fused variant covers the same steps, and the lockstep two-thread
benchmark keeps its two copies equal; then report.py prints the wall-clock ratio.

usage: /usr/bin/python3 bench/kernels_smoke.py BENCH_KERNELS_EXE WORK_DIR
"""
import json
import os
import re
import subprocess
import sys

exe, work = sys.argv[1], sys.argv[2]
here = os.path.dirname(os.path.abspath(__file__))
os.makedirs(work, exist_ok=True)
out = os.path.join(work, "kernels_smoke.json")
env = dict(os.environ, FRACDEM_BENCH_SIDE="8", FRACDEM_BENCH_STEPS="20", FRACDEM_BENCH_WARMUP="3")
subprocess.run([exe, r"--benchmark_filter=^step(-fused|-threads)?/(granular|bonded)/(scalar|avx512)/",
                f"--benchmark_out={out}", "--benchmark_out_format=json"], env=env, check=True,
               stdout=subprocess.DEVNULL)
with open(out) as f:
    runs = {re.sub(r"/iterations:\d+$", "", b["name"]): b for b in json.load(f)["benchmarks"]}
failed = []


def check(cond, what):
    if not cond:
        failed.append(what)


kernels = [k for k in ("scalar", "avx512") if f"step/granular/{k}/threads:1" in runs]
check("scalar" in kernels, f"no scalar step benchmarks in {sorted(runs)}")
for k in kernels:
    for scene in ("granular", "bonded"):
        one, two = runs[f"step/{scene}/{k}/threads:1"], runs[f"step/{scene}/{k}/threads:2"]
        fused = runs[f"step-fused/{scene}/{k}/threads:1"]
        check(one["iterations"] == 20 and two["iterations"] == 20,
              f"{scene}/{k}: {one['iterations']} and {two['iterations']} steps, expected 20")
        check(fused["iterations"] == 2, f"{scene}/{k} fused: {fused['iterations']} calls of 10")
        # One trajectory: the same rebuilds and loaded contacts at 1 and 2 threads.
        for c in ("rebuilds_per_step", "contacts_per_particle", "sliding_per_particle"):
            check(one[c] == two[c], f"{scene}/{k} {c}: {one[c]} at 1 thread, {two[c]} at 2")
        lock = runs[f"step-threads/{scene}/{k}"]
        check(lock["iterations"] == 2, f"step-threads/{scene}/{k}: {lock['iterations']} chunks")
        check(lock["same_state"] == 1, f"step-threads/{scene}/{k}: copies differ")
        check(lock["two_over_one"] > 0 and lock["rate_1_thread"] > 0 and lock["rate_2_threads"] > 0,
              f"step-threads/{scene}/{k}: {lock}")
report = subprocess.run(["/usr/bin/python3", os.path.join(here, "report.py"), out], check=True,
                        capture_output=True, text=True).stdout
check("2 threads over 1, wall clock, step-threads/granular/scalar" in report,
      "report.py prints no wall-clock two-thread ratio")
if failed:
    print("\n".join(failed))
    sys.exit(1)
print(f"ok: {len(runs)} benchmarks, kernels {kernels}")
