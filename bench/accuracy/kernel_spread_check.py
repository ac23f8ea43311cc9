#!/usr/bin/python3
"""Same answers on every CPU (issue 13 item 3), the test-suite check: a tiny UCS specimen
(resolution 4, ~140 grains, strain rate 10 /s) run with every kernel this CPU has at seed 11 and
with the scalar kernel at seeds 11, 12, 13. Kernels differ only in rounding (AVX-512 refines its
quotients differently), which the damped run amplifies; a new seed is a new packing. So the
kernel spread of each headline answer must stay well below its seed spread:
  E, nu (before the peak, nearly elastic: little amplification): kernel spread < seed spread / 10
  UCS, broken bonds (at and past the peak: cascading breaks amplify): < seed spread / 2
Measured (Xeon VM, AVX-512): kernel spread E 0.08 %, nu 0.08 %, UCS 0.2 %, broken bonds 1.4 %
against seed spreads of 46 %, 49 %, 42 %, 84 % (margins 60-600x over the required 2-10x), so a
failure means a kernel computes another physics, not a rounding difference. It catches only
gross kernel errors (E off by more than ~4 %, UCS by ~20 %): the tiny specimen's seed spread is
wide; bench/accuracy (./fracdem bench accuracy) measures both spreads on larger specimens. Spread = (max - min)
/ mean. Without AVX2/AVX-512 only the seed part runs and the check is vacuous (said on stdout).
usage: kernel_spread_check.py FRACDEM PROFILE OUT_DIR"""
import json
import os
import subprocess
import sys

exe, profile, out = sys.argv[1:4]
os.makedirs(out, exist_ok=True)
info = subprocess.run([exe, "info"], capture_output=True, text=True, check=True).stdout
kline = next((l for l in info.splitlines() if l.startswith("kernels")), "")
kernels = ["scalar"] + [k for k in ("avx2", "avx512") if k in kline.split("(")[0]]
small = ["--set", "generate.0.resolution=4", "--set",
         'stage.load.walls.top.velocity=[0,0,"-1 m/s"]', "--threads", "1"]


def run(kernel, seed):
    d = os.path.join(out, f"{kernel}-{seed}")
    r = subprocess.run([exe, "run", profile, "--out", d, "--kernel", kernel, "--set",
                        f"simulation.seed={seed}"] + small, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"kernel_spread_check: {kernel} seed {seed} exited {r.returncode}: {r.stderr}")
    with open(os.path.join(d, "summary.json")) as f:
        return json.load(f)


def spread(v):
    m = sum(v) / len(v)
    return (max(v) - min(v)) / abs(m)


by_kernel = [run(k, 11) for k in kernels]
by_seed = [by_kernel[0]] + [run("scalar", s) for s in (12, 13)]
checks = [("young_modulus_Pa", 10), ("poisson_ratio", 10), ("ucs_Pa", 2), ("bonds_broken", 2)]
failed = False
print(f"kernels {', '.join(kernels)} at seed 11; scalar at seeds 11, 12, 13")
for key, factor in checks:
    ks = spread([s[key] for s in by_kernel])
    ss = spread([s[key] for s in by_seed])
    ok = ks < ss / factor
    failed |= not ok
    print(f"{key:18s} kernel spread {100 * ks:8.3f} %  seed spread {100 * ss:8.3f} %  "
          f"required kernel < seed / {factor}: {'ok' if ok else 'FAILED'}")
if len(kernels) == 1:
    print("only the scalar kernel on this CPU: the kernel spread is 0 by construction")
sys.exit(1 if failed else 0)
