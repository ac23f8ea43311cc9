"""Smoke test of the scaling benchmark and its report (ctest fracdem_bench.scaling_smoke): the
smallest scene (10^3 spheres) for a few steps, each scene and kernel once, then report.py
--write on the result. Checks what the counters must be on that lattice, not timings.

usage: /usr/bin/python3 bench/smoke_test.py BENCH_SCALING_EXE WORK_DIR
"""
import json
import os
import subprocess
import sys

exe, work = sys.argv[1], sys.argv[2]
here = os.path.dirname(os.path.abspath(__file__))
os.makedirs(work, exist_ok=True)
out = os.path.join(work, "scaling_smoke.json")
env = dict(os.environ, FRACDEM_BENCH_SIZES="1000", FRACDEM_BENCH_STEPS="20")
env.pop("FRACDEM_BENCH_LAMMPS", None)
subprocess.run([exe, "--benchmark_filter=^(step/|compute/)", "--benchmark_min_time=0.01",
                f"--benchmark_out={out}", "--benchmark_out_format=json"], env=env, check=True,
               stdout=subprocess.DEVNULL)
with open(out) as f:
    data = json.load(f)
steps = [b for b in data["benchmarks"] if b["name"].startswith("step/")]
names = sorted(b["name"] for b in steps)
# granular and bonded, scalar and the widest kernel, double and float state; granular
# frictionless, the widest kernel in double
assert len(names) == 9 and all(n.endswith("/threads:1/n:1000") for n in names), names
failed = []


def check(cond, what):
    if not cond:
        failed.append(what)


for b in steps:
    n, bonded = b["name"], b["name"].startswith("step/bonded/")
    check(b["steps"] == 20 * b["iterations"], f"{n}: {b['steps']} steps, {b['iterations']} its")
    check(b["particles"] == 1000, f"{n}: {b['particles']} particles, expected 10^3")
    rate, cost = b["particle-steps/s"], b["s_per_particle_step"]
    check(rate > 0 and abs(rate * cost - 1) < 1e-6, f"{n}: rate {rate} and cost {cost} disagree")
    # Side 10, periodic x/y: 1000 + 1000 + 900 lattice neighbours, each within the 2 % gap
    # tolerance (bonds) and within 2R + skin (pairs); the next shell is at 1.41 x spacing, so
    # no more pairs than that, and fewer only where the free z faces have relaxed apart.
    if bonded:
        check(b["bonds_per_particle"] == 2.9, f"{n}: {b['bonds_per_particle']} bonds/particle")
    check(1.5 < b["pairs_per_particle"] <= 2.9, f"{n}: {b['pairs_per_particle']} pairs/particle")
    # 18 double and 3 uint32 particle columns, padded (12 double without the spin and torque
    # columns); the whole state holds more than them.
    columns = 12 if "frictionless" in n else 18
    check(b["particle_bytes_per_particle"] >= columns * 8 + 3 * 4,
          f"{n}: {b['particle_bytes_per_particle']} particle column bytes")
    check(b["bytes_per_particle"] > b["particle_bytes_per_particle"] +
          b["bond_bytes_per_particle"], f"{n}: heap bytes {b['bytes_per_particle']} below columns")
    check((b["bond_bytes_per_particle"] > 0) == bonded, f"{n}: bond bytes {b}")
    check(b["dt"] > 0, f"{n}: dt {b['dt']}")
# Float state (precision "float"): the contact history and bond state take half the bytes
# (float capacity grows as double's in elements; the bond list keeps i, j, ids, model, rbar).
by_name = {b["name"]: b for b in steps}
for n, b in by_name.items():
    if "-f32/" not in n:
        continue
    d = by_name[n.replace("-f32/", "/")]
    check(b["history_bytes_per_particle"] <= 0.5 * d["history_bytes_per_particle"] + 1e-9 and
          b["history_bytes_per_particle"] > 0, f"{n}: history bytes {b['history_bytes_per_particle']}"
          f" against {d['history_bytes_per_particle']} in double")
    check(b["bond_bytes_per_particle"] < d["bond_bytes_per_particle"] or
          d["bond_bytes_per_particle"] == 0, f"{n}: bond bytes {b['bond_bytes_per_particle']}")
    check(b["bytes_per_particle"] < d["bytes_per_particle"], f"{n}: heap bytes not smaller")
# Without friction or spins (issue Step 8 item 2) the scene stores no spin and torque columns
# (48 B per padded particle) and no rotational damping scratch (24 B): the same lattice in double.
for n, b in by_name.items():
    if "frictionless" not in n:
        continue
    g = by_name[n.replace("granular-frictionless", "granular")]
    drop = g["particle_bytes_per_particle"] - b["particle_bytes_per_particle"]
    check(48 <= drop < 48 * 1.02, f"{n}: particle columns {drop} B/particle fewer, expected 48")
    check(g["bytes_per_particle"] - b["bytes_per_particle"] >= 72,
          f"{n}: heap {b['bytes_per_particle']} against {g['bytes_per_particle']} with friction")
subprocess.run(["/usr/bin/python3", os.path.join(here, "report.py"), "--write", out], check=True,
               stdout=subprocess.DEVNULL)
with open(out) as f:
    summary = json.load(f)["fracdem_summary"]
check(set(summary["scaling"]) == {n.rsplit("/n:", 1)[0] for n in names},
      f"scaling groups {list(summary['scaling'])}")
if failed:
    print("\n".join(failed))
    sys.exit(1)
print(f"ok: {len(names)} step benchmarks")
