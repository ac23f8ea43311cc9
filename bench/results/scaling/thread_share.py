#!/usr/bin/python3
"""Reads `perf report --sort pid,sym --stdio` and prints, per thread, the share of samples in
work and in waiting (TBB scheduler, yields, idle), then the serial share estimate
(main - worker) / (main + worker) of the work samples. The calling thread is the one with the
most work; scene building before the timed loop runs on it alone and is excluded by symbol
(make_scene, install_bonds, critical_time_step, ParticleStore::add/resize_padded, the RNG)."""
import re, sys
from collections import defaultdict

WAIT = re.compile(r"tbb::detail::r1::|sched_yield|__sched_yield|do_sched_yield|pvm_irq_enable|"
                  r"futex|syscall|entry_SYSCALL|schedule|__x64_sys|pause|yield")
SETUP = re.compile(r"make_scene|install_bonds|critical_time_step|ParticleStore::add|resize_padded|"
                   r"mersenne|generate_canonical|uniform_real|side_norm2|pair_springs|"
                   r"fracdem::core::System::prepare")
work, wait = defaultdict(float), defaultdict(float)
for line in open(sys.argv[1]):
    m = re.match(r"\s+([\d.]+)%\s+(\d+):\S+\s+\[.\]\s+(.*)|\s+([\d.]+)%\s+(\d+):\S+\s+\[k\]\s+(.*)",
                 line)
    if not m:
        continue
    pct, tid, sym = (m.group(1), m.group(2), m.group(3)) if m.group(1) else (m.group(4), m.group(5), m.group(6))
    pct = float(pct)
    if SETUP.search(sym):
        continue
    (wait if WAIT.search(sym) else work)[tid] += pct
tids = sorted(work, key=lambda t: -work[t])
for t in tids:
    print(f"thread {t}: work {work[t]:6.2f} %  waiting {wait[t]:6.2f} %")
if len(tids) >= 2:
    m, w = work[tids[0]], sum(work[t] for t in tids[1:])
    print(f"serial share of the work (main - worker) / (main + worker): {(m - w) / (m + w):.3f}")
    print(f"bound on 2 threads / 1 thread from it: {2 / (1 + (m - w) / (m + w)):.2f}")
