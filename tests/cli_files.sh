#!/usr/bin/env bash
# The output folder of `fracdem run` (issue 9, items 3, 5 and 8): one run per folder, stale locks,
# planted symlinks, earlier runs' files, a read-only folder.
# Usage: cli_files.sh MODE FRACDEM PROFILES WORK; MODE is two_runs, stale_lock, symlinks,
# old_outputs or read_only. Exit 77: the check cannot be made here (ctest: skipped).
set -u
mode=$1 fracdem=$2 profiles=$3 work=$4
impact=$profiles/impact.toml

fail() {
  echo "FAIL ($mode): $*" >&2
  exit 1
}

# Runs fracdem with the given arguments; sets rc, out and err.
run() {
  out=$("$fracdem" "$@" 2>"$work/stderr")
  rc=$?
  err=$(cat "$work/stderr")
}

expect_completed() {
  [ -f "$1/summary.json" ] || fail "no summary.json in $1: $err"
  grep -q '"status": "completed"' "$1/summary.json" || fail "$1/summary.json is not completed"
  [ -f "$1/result.h5" ] && [ -f "$1/result.xmf" ] || fail "result files missing in $1"
  [ -e "$1/.fracdem.lock" ] && fail "$1/.fracdem.lock left behind"
  return 0
}

rm -rf "$work"
mkdir -p "$work" || fail "cannot create $work"

case $mode in
two_runs)
  # The first run is stopped (SIGSTOP) while it holds the folder, so that the second one meets it
  # whatever the machine's speed; it must be refused, naming the first's PID, and touch nothing.
  dir=$work/run
  "$fracdem" run "$profiles/default.toml" --out "$dir" >"$work/first.out" 2>"$work/first.err" &
  first=$!
  trap 'kill -CONT $first 2>/dev/null; kill $first 2>/dev/null' EXIT
  for _ in $(seq 1 3000); do
    grep -qs "^pid $first\$" "$dir/.fracdem.lock" && [ -e "$dir/result.h5.tmp" ] && break
    kill -0 $first 2>/dev/null || fail "the first run ended before it could be met: $(cat "$work/first.err")"
    sleep 0.01
  done
  kill -STOP $first || fail "cannot stop the first run"
  grep -qs "^pid $first\$" "$dir/.fracdem.lock" || fail "the first run never wrote its lock file"
  run run "$impact" --out "$dir"
  [ $rc = 5 ] || fail "second run: status $rc, expected 5: $err"
  grep -q "in use by another run (PID $first" <<<"$err" || fail "the refusal does not name PID $first: $err"
  [ -e "$dir/result.h5.tmp" ] || fail "the second run removed the first one's result.h5.tmp"
  cmp -s "$dir/case.toml" "$profiles/default.toml" || fail "the second run replaced case.toml"
  kill -CONT $first
  wait $first
  first_rc=$?
  trap - EXIT
  [ $first_rc = 0 ] || fail "the first run ended with status $first_rc: $(cat "$work/first.err")"
  expect_completed "$dir"
  grep -q '"case": "default"' "$dir/summary.json" || fail "summary.json is not the first run's"
  ;;
stale_lock)
  # What a run killed with -9 leaves: a lock file nobody holds.
  dir=$work/run
  mkdir -p "$dir"
  printf 'pid 999999999\nstarted 2026-01-01T00:00:00Z\nhost elsewhere\n' >"$dir/.fracdem.lock"
  run run "$impact" --out "$dir"
  [ $rc = 0 ] || fail "status $rc: $err"
  grep -q "took over the stale lock of PID 999999999" <<<"$out" || fail "no note of the stale lock: $out"
  expect_completed "$dir"
  ;;
symlinks)
  # Every temporary name (and the final names, and the lock file) planted as a symlink to a file
  # outside the folder: the run must complete and every target must keep its content.
  dir=$work/run outside=$work/outside
  mkdir -p "$dir" "$outside"
  names="summary.json.tmp series.csv.tmp case.toml.tmp result.h5.tmp result.xmf.tmp
         checkpoint_final.h5.tmp checkpoint_0000002000.h5.tmp summary.json result.h5 .fracdem.lock"
  for n in $names; do
    echo "precious $n" >"$outside/$n"
    ln -s "$outside/$n" "$dir/$n"
  done
  run run "$impact" --out "$dir" --set checkpoint.interval=2000
  [ $rc = 0 ] || fail "status $rc: $err"
  for n in $names; do
    [ "$(cat "$outside/$n")" = "precious $n" ] || fail "$outside/$n was written through the link $n"
  done
  for f in summary.json series.csv case.toml result.h5 result.xmf checkpoint_final.h5 \
    checkpoint_0000002000.h5; do
    [ -f "$dir/$f" ] && [ ! -L "$dir/$f" ] || fail "$f is not a regular file of the run"
  done
  expect_completed "$dir"
  ;;
old_outputs)
  # A fresh run removes what an earlier run (another case) left; a resumed run keeps the
  # checkpoint it resumes from.
  dir=$work/run
  run run "$impact" --out "$dir" --set checkpoint.interval=2000
  [ $rc = 0 ] || fail "first run: status $rc: $err"
  [ -f "$dir/checkpoint_0000004000.h5" ] || fail "the first run left no checkpoint_0000004000.h5"
  touch "$dir/energies.png" "$dir/time.png" "$dir/notes.png" "$dir/notes.txt"
  run run "$impact" --out "$dir" --set 'simulation.name="other"' --set checkpoint.at_end=false
  [ $rc = 0 ] || fail "second run: status $rc: $err"
  left=$(cd "$dir" && ls checkpoint_* 2>/dev/null)
  [ -z "$left" ] || fail "an earlier case's checkpoints are still there: $left"
  for f in energies.png time.png; do [ -e "$dir/$f" ] && fail "the earlier run's plot $f is still there"; done
  for f in notes.png notes.txt; do [ -e "$dir/$f" ] || fail "$f (not a fracdem output) was removed"; done
  grep -q '"case": "other"' "$dir/summary.json" || fail "summary.json is not the second run's"
  grep -q "^removed " <<<"$out" || fail "the run does not say what it removed: $out"
  expect_completed "$dir"

  resumed=$work/resumed
  run run "$impact" --out "$resumed" --set checkpoint.interval=2000
  [ $rc = 0 ] || fail "run to resume: status $rc: $err"
  run run "$impact" --out "$resumed" --set checkpoint.interval=2000 \
    --resume "$resumed/checkpoint_0000004000.h5"
  [ $rc = 0 ] || fail "resumed run: status $rc: $err"
  [ -f "$resumed/checkpoint_0000004000.h5" ] || fail "the checkpoint resumed from was removed"
  [ -f "$resumed/checkpoint_0000006000.h5" ] || fail "the resumed run wrote no checkpoint_0000006000.h5"
  expect_completed "$resumed"
  ;;
read_only)
  # Root passes permission checks, so for root the folder is a read-only mount.
  ro=$work/ro
  mkdir -p "$ro"
  if [ "$(id -u)" = 0 ]; then
    mount -t tmpfs -o ro,size=64k tmpfs "$ro" 2>/dev/null || { echo "cannot mount: skipped"; exit 77; }
    trap 'umount "$ro"' EXIT
    reason="Read-only file system"
  else
    chmod 555 "$ro"
    trap 'chmod 755 "$ro"' EXIT
    reason="Permission denied"
  fi
  run run "$impact" --out "$ro"
  [ $rc = 5 ] || fail "status $rc for a read-only folder, expected 5: $err"
  grep -Fq "'$ro/.fracdem.lock': $reason" <<<"$err" || fail "the message lacks the path and '$reason': $err"
  run run "$impact" --out "$ro/sub"
  [ $rc = 5 ] || fail "status $rc for a folder in a read-only one, expected 5: $err"
  grep -Fq "'$ro/sub'" <<<"$err" && grep -Fq "$reason" <<<"$err" ||
    fail "the message lacks the path and '$reason': $err"
  ;;
*) fail "unknown mode" ;;
esac
echo "ok"
