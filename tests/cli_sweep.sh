#!/usr/bin/env bash
# `fracdem sweep` end to end (issue 11 item 5). Usage: cli_sweep.sh FRACDEM DATA_DIR DIR MODE
#   grid   a 2x2 sweep with --jobs 2 completes and writes sweep.json/csv/md and the trend plots;
#          a second call runs nothing ("4 skipped", the case files untouched)
#   term   SIGTERM to a running sweep of 3 cases, 2 at a time: forwarded to the 2 running ones,
#          which write checkpoints, the third does not start; exit 143; the next call resumes
#          the 2 from their checkpoints, runs the third and completes
#   int    the same with SIGINT (Ctrl-C), exit 130
#   failed a case stopped by a runtime guard does not stop the others; the sweep names it and
#          exits 3; a second call reruns only that case
#   slurm  --emit slurm runs nothing; two tasks run by bash with SLURM_ARRAY_TASK_ID; --collect
#          names the two missing cases (exit 3); the other tasks, then --collect (exit 0) give
#          the table of a local sweep (wall-clock columns aside)
#   other  a folder of another sweep is refused (exit 1) and left as it was; a second sweep into
#          a folder a running sweep holds is refused (exit 5, naming its PID)
set -euo pipefail
fracdem=$1 data=$2 dir=$3 mode=$4
rm -rf "$dir"
mkdir -p "$dir"
fail() { echo "FAIL: $*" >&2; exit 1; }

# The tables without the columns that differ between two runs of the same case (wall clock).
table() {
  /usr/bin/python3 - "$1" <<'PY'
import csv, sys
rows = list(csv.reader(open(sys.argv[1], newline="")))
drop = {i for i, c in enumerate(rows[0]) if c in ("wall_clock_seconds", "steps_per_second")}
for r in rows:
    print(",".join(c for i, c in enumerate(r) if i not in drop))
PY
}

case $mode in
  grid)
    out=$dir/grid
    "$fracdem" sweep "$data/sweep_grid.toml" --out "$out" --jobs 2 --threads 1 >"$dir/1.out" 2>"$dir/1.err" ||
      fail "sweep failed: $(cat "$dir/1.err")"
    grep -q "4 cases: 4 run, 0 skipped" "$dir/1.out" || fail "first call: $(tail -n 5 "$dir/1.out")"
    for f in sweep.json sweep.csv sweep.md trend_grid_material.grain.kn.png trend_grid_generate.0.velocity.png; do
      [ -s "$out/$f" ] || fail "no $f"
    done
    [ "$(ls "$out"/*.tmp 2>/dev/null | wc -l)" -eq 0 ] || fail "temporaries left"
    [ "$(grep -c ',completed,' "$out/sweep.csv")" -eq 4 ] || fail "sweep.csv: $(cat "$out/sweep.csv")"
    [ "$(grep -c '| completed |' "$out/sweep.md")" -eq 4 ] || fail "sweep.md: $(cat "$out/sweep.md")"
    head -n 1 "$out/sweep.csv" | grep -q '^study,case,material.grain.kn,generate.0.velocity,status,.*energy.kinetic' ||
      fail "sweep.csv header: $(head -n 1 "$out/sweep.csv")"
    # Two at a time: the second case started before the first ended.
    s2=$(grep -n ': started' "$dir/1.out" | sed -n 2p | cut -d: -f1)
    c1=$(grep -n ': completed after' "$dir/1.out" | head -n 1 | cut -d: -f1)
    [ "$s2" -lt "$c1" ] || fail "not 2 jobs: $(cat "$dir/1.out")"
    touch -d '2000-01-01' "$out"/cases/*/summary.json
    stamps=$(stat -c %Y "$out"/cases/*/summary.json | md5sum)
    "$fracdem" sweep --no-plots "$data/sweep_grid.toml" --out "$out" --jobs 2 >"$dir/2.out" 2>"$dir/2.err" ||
      fail "second call failed: $(cat "$dir/2.err")"
    grep -q "4 cases: 0 run, 4 skipped" "$dir/2.out" || fail "second call: $(cat "$dir/2.out")"
    [ "$(stat -c %Y "$out"/cases/*/summary.json | md5sum)" = "$stamps" ] || fail "a finished case was rewritten"
    ;;
  term | int)
    sig=${mode^^}
    want=$([ "$sig" = TERM ] && echo 143 || echo 130)
    out=$dir/slow
    set -m  # the sweep in its own process group, as from a terminal
    "$fracdem" sweep --no-plots "$data/sweep_slow.toml" --out "$out" --jobs 2 --threads 1 >"$dir/1.out" 2>"$dir/1.err" &
    pid=$!
    # Both cases are stepping (a progress line in each log) before the signal.
    for i in $(seq 600); do
      [ "$(grep -l '^\[1/' "$out"/cases/*/sweep.log 2>/dev/null | wc -l)" -eq 2 ] && break
      sleep 0.1
    done
    [ "$(grep -l '^\[1/' "$out"/cases/*/sweep.log 2>/dev/null | wc -l)" -eq 2 ] || fail "the cases never stepped"
    kill -s "$sig" "$pid"
    rc=0
    wait "$pid" || rc=$?
    [ "$rc" -eq "$want" ] || fail "exit $rc, expected $want: $(cat "$dir/1.out" "$dir/1.err")"
    grep -q "SIG$sig: stopping the 2 running cases" "$dir/1.out" || fail "no stop message: $(cat "$dir/1.out")"
    [ "$(ls "$out"/cases/*/checkpoint_final.h5 | wc -l)" -eq 2 ] || fail "not every case wrote a checkpoint"
    [ "$(grep -c "interrupted: SIG$sig" "$out/sweep.csv")" -eq 2 ] || fail "sweep.csv: $(cat "$out/sweep.csv")"
    [ "$(grep -c ",missing" "$out/sweep.csv")" -eq 1 ] || fail "the third case started: $(cat "$out/sweep.csv")"
    grep -q "run the same command again to resume" "$dir/1.err" || fail "stderr: $(cat "$dir/1.err")"
    "$fracdem" sweep --no-plots "$data/sweep_slow.toml" --out "$out" --jobs 2 --threads 1 >"$dir/2.out" 2>"$dir/2.err" ||
      fail "resumed sweep failed: $(cat "$dir/2.out" "$dir/2.err")"
    [ "$(grep -c 'resumes from checkpoint_final.h5' "$dir/2.out")" -eq 2 ] || fail "not resumed: $(cat "$dir/2.out")"
    grep -q "case 3/3 kn-4e6N-m-[0-9a-f]*: started" "$dir/2.out" || fail "$(cat "$dir/2.out")"
    grep -q "3 cases: 3 run, 0 skipped" "$dir/2.out" || fail "$(cat "$dir/2.out")"
    [ "$(grep -c ',completed,' "$out/sweep.csv")" -eq 3 ] || fail "sweep.csv: $(cat "$out/sweep.csv")"
    # The resumed case ran its whole 100 ms (2 million steps at 50 ns).
    grep -q '"simulated_time": 0.100000' "$out"/cases/kn-5e5*/summary.json || fail "$(cat "$out"/cases/kn-5e5*/summary.json)"
    ;;
  failed)
    out=$dir/unstable
    rc=0
    "$fracdem" sweep --no-plots "$data/sweep_unstable.toml" --out "$out" --jobs 1 >"$dir/1.out" 2>"$dir/1.err" || rc=$?
    [ "$rc" -eq 3 ] || fail "exit $rc, expected 3: $(cat "$dir/1.err")"
    grep -q "2 cases: 2 run, 0 skipped (completed earlier), 1 failed" "$dir/1.out" || fail "$(cat "$dir/1.out")"
    grep -q "1 of 2 cases not completed" "$dir/1.err" || fail "$(cat "$dir/1.err")"
    grep -q "  dt-1e-4s-[0-9a-f]*: stopped: stage 'impact'" "$dir/1.err" || fail "$(cat "$dir/1.err")"
    grep -q ',"stopped: stage' "$out/sweep.csv" || fail "sweep.csv: $(cat "$out/sweep.csv")"
    [ "$(grep -c ',completed,' "$out/sweep.csv")" -eq 1 ] || fail "sweep.csv: $(cat "$out/sweep.csv")"
    grep -q "run stopped: stage 'impact'" "$out"/cases/dt-1e-4s-*/sweep.log || fail "the case's log lacks the reason"
    rc=0
    "$fracdem" sweep --no-plots "$data/sweep_unstable.toml" --out "$out" >"$dir/2.out" 2>"$dir/2.err" || rc=$?
    [ "$rc" -eq 3 ] || fail "second call: exit $rc"
    grep -q "2 cases: 1 run, 1 skipped" "$dir/2.out" || fail "$(cat "$dir/2.out")"
    ;;
  slurm)
    out=$dir/array
    "$fracdem" sweep --no-plots "$data/sweep_grid.toml" --out "$out" --emit slurm >"$dir/emit.out" 2>&1 || fail "emit: $(cat "$dir/emit.out")"
    grep -q '^#SBATCH --array=0-3$' "$out/sweep.slurm" || fail "no array line"
    [ "$(wc -l <"$out/cases.txt")" -eq 5 ] || fail "cases.txt: $(cat "$out/cases.txt")"
    [ "$(find "$out/cases" -name summary.json | wc -l)" -eq 0 ] || fail "--emit ran a case"
    for t in 0 2; do
      SLURM_ARRAY_TASK_ID=$t bash "$out/sweep.slurm" >"$dir/task$t.out" 2>&1 || fail "task $t: $(cat "$dir/task$t.out")"
    done
    rc=0
    "$fracdem" sweep --no-plots "$data/sweep_grid.toml" --out "$out" --collect >"$dir/c1.out" 2>"$dir/c1.err" || rc=$?
    [ "$rc" -eq 3 ] || fail "collect on a partial sweep: exit $rc"
    grep -q "2 of 4 cases not completed" "$dir/c1.err" || fail "$(cat "$dir/c1.err")"
    for t in 1 3; do
      name=$(awk -v t=$t '$1 == t {print $2}' "$out/cases.txt")
      grep -q "  $name: missing" "$dir/c1.err" || fail "task $t's case $name not named: $(cat "$dir/c1.err")"
    done
    [ "$(grep -c ',completed,' "$out/sweep.csv")" -eq 2 ] || fail "partial sweep.csv: $(cat "$out/sweep.csv")"
    for t in 1 3 0; do
      SLURM_ARRAY_TASK_ID=$t bash "$out/sweep.slurm" >"$dir/task$t.out" 2>&1 || fail "task $t: $(cat "$dir/task$t.out")"
    done
    grep -q "completed earlier, skipped" "$dir/task0.out" || fail "task 0 reran: $(cat "$dir/task0.out")"
    rc=0
    SLURM_ARRAY_TASK_ID=4 bash "$out/sweep.slurm" >"$dir/task4.out" 2>&1 || rc=$?
    [ "$rc" -eq 1 ] && grep -q "no task 4" "$dir/task4.out" || fail "task 4: exit $rc, $(cat "$dir/task4.out")"
    "$fracdem" sweep "$data/sweep_grid.toml" --out "$out" --collect >"$dir/c2.out" 2>"$dir/c2.err" ||
      fail "collect: $(cat "$dir/c2.err")"
    grep -q "completed   all 4 cases" "$dir/c2.out" || fail "$(cat "$dir/c2.out")"
    [ -s "$out/trend_grid_material.grain.kn.png" ] || fail "--collect drew no plots"
    "$fracdem" sweep --no-plots "$data/sweep_grid.toml" --out "$dir/local" --jobs 2 >/dev/null 2>&1 || fail "local sweep"
    diff <(table "$out/sweep.csv") <(table "$dir/local/sweep.csv") || fail "the collected table differs from the local one"
    ;;
  other)
    out=$dir/taken
    "$fracdem" sweep --no-plots "$data/sweep_grid.toml" --out "$out" --emit slurm >/dev/null 2>&1 || fail "emit"
    before=$(ls -lR --time-style=full-iso "$out" | md5sum)
    for args in "--emit slurm" "" "--collect"; do
      rc=0
      # shellcheck disable=SC2086
      "$fracdem" sweep --no-plots "$data/sweep_slow.toml" --out "$out" $args >"$dir/o.out" 2>"$dir/o.err" || rc=$?
      [ "$rc" -eq 1 ] || fail "another sweep's folder ($args): exit $rc"
      grep -q "sweep.json: the folder holds another sweep ('grid' from .*sweep_grid.toml): the base case .* and the studies, keys or values differ" "$dir/o.err" ||
        fail "message: $(cat "$dir/o.err")"
    done
    [ "$(ls -lR --time-style=full-iso "$out" | md5sum)" = "$before" ] || fail "the refused call changed the folder"
    "$fracdem" sweep --no-plots "$data/sweep_slow.toml" --out "$dir/busy" >"$dir/b1.out" 2>&1 &
    pid=$!
    for i in $(seq 300); do grep -q ': started' "$dir/b1.out" && break; sleep 0.1; done
    rc=0
    "$fracdem" sweep --no-plots "$data/sweep_slow.toml" --out "$dir/busy" >"$dir/b2.out" 2>"$dir/b2.err" || rc=$?
    kill -TERM "$pid"
    wait "$pid" || true
    [ "$rc" -eq 5 ] || fail "a second sweep into a busy folder: exit $rc"
    grep -q "PID $pid" "$dir/b2.err" || fail "the holder is not named: $(cat "$dir/b2.err")"
    ;;
  *) fail "unknown mode $mode" ;;
esac
echo "ok: $mode"
