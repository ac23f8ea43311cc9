#!/usr/bin/python3
"""Records the CPU time (user + system, all threads) of every `fracdem run ... --out DIR` process
whose DIR lies under ROOT, polling /proc every 0.1 s, into ROOT/cpu_times.csv (out dir, CPU
seconds, wall seconds seen). On a shared machine the wall clock of a run measures the scheduler
share it got, not the code; the CPU time does not depend on the other load (to the last poll:
under 0.1 s of CPU lost at the end of a run). A case interrupted and resumed from its checkpoint
is several processes on one folder: its CPU time is their sum (the rows of an earlier monitor
are kept as the folder's earlier parts). Stops when STOPFILE exists.
With OUTCSV and SUBDIRs (bench/accuracy/run --only): only the runs under ROOT/SUBDIR..., into
OUTCSV, so that two invocations on disjoint sweeps, side by side, keep separate records
(analyze.py adds up every ROOT/cpu_times*.csv).
usage: cpu_monitor.py ROOT STOPFILE [OUTCSV SUBDIR...]"""
import os
import sys
import time

root = os.path.abspath(sys.argv[1])
stop = sys.argv[2]
tick = os.sysconf("SC_CLK_TCK")
seen = {}  # (pid, start time) -> [out_dir, cpu_seconds, first_seen, last_seen]
out_csv = os.path.abspath(sys.argv[3]) if len(sys.argv) > 3 else os.path.join(root, "cpu_times.csv")
subdirs = [os.path.join(root, d) + os.sep for d in sys.argv[4:]] or [root + os.sep]


earlier = {}  # folder -> (cpu, wall) recorded before this monitor started (earlier parts)
if os.path.exists(out_csv):
    with open(out_csv) as f:
        next(f, None)
        for line in f:
            d, c, w = line.rstrip("\n").rsplit(",", 2)
            earlier[d] = (float(c), float(w))


def flush():
    rows = dict(earlier)
    for d, c, t0, t1 in sorted(seen.values(), key=lambda r: r[2]):
        c0, w0 = rows.get(d, (0.0, 0.0))
        rows[d] = (c0 + c, w0 + t1 - t0)  # the parts of a resumed case add up
    tmp = out_csv + ".tmp"
    with open(tmp, "w") as f:
        f.write("out_dir,cpu_seconds,wall_seconds_seen\n")
        for d, (c, w) in sorted(rows.items()):
            f.write(f"{d},{c:.3f},{w:.3f}\n")
    os.replace(tmp, out_csv)


last_flush = 0.0
while not os.path.exists(stop):
    now = time.time()
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                argv = f.read().split(b"\0")
            if len(argv) < 2 or argv[1] != b"run" or b"--out" not in argv:
                continue
            d = os.path.abspath(os.fsdecode(argv[argv.index(b"--out") + 1]))
            if not any(d.startswith(p) for p in subdirs):
                continue
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            cpu = (int(fields[11]) + int(fields[12])) / tick
            start = int(fields[19])  # with the pid: one process (pids are reused)
        except (OSError, ValueError, IndexError):
            continue
        rec = seen.setdefault((int(pid), start), [d, 0.0, now, now])
        rec[1] = max(rec[1], cpu)
        rec[3] = now
    if now - last_flush > 5:
        flush()
        last_flush = now
    time.sleep(0.1)
flush()
