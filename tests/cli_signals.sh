#!/usr/bin/env bash
# Signals stop a run cleanly (issue 9 item 7). Usage: cli_signals.sh FRACDEM CASE DIR MODE
#   term  SIGTERM during stage 1: exit 143, status "interrupted: SIGTERM" in summary.json,
#         series.csv and result.h5 /summary, a checkpoint that resumes to the final state of an
#         uninterrupted run bit for bit (h5diff)
#   int   SIGINT: exit 130 and the status;  hup  SIGHUP: exit 129 and the status
#   twice SIGINT then SIGTERM at once: the second ends the process on the spot (no summary.json)
set -euo pipefail
set -m  # job control: a background job keeps SIGINT (a script's jobs otherwise ignore it)
fracdem=$1 case=$2 dir=$3 mode=$4
rm -rf "$dir"
mkdir -p "$dir"
sets=(--set output.progress_interval=0.05)
fail() { echo "FAIL: $*" >&2; exit 1; }

# Starts a run, waits for its first progress line (it is stepping), sends the signals.
interrupt() {
  local name=$1
  shift
  "$fracdem" run "$case" --out "$dir/$name" "${sets[@]}" >"$dir/$name.out" 2>"$dir/$name.err" &
  local pid=$! i
  for i in $(seq 600); do
    grep -q '^\[1/' "$dir/$name.out" 2>/dev/null && break
    sleep 0.1
  done
  grep -q '^\[1/' "$dir/$name.out" || fail "no progress line after 60 s"
  for sig in "$@"; do kill -s "$sig" "$pid"; done
  set +e
  wait "$pid"
  rc=$?
  set -e
}

expect_status() {  # folder, signal name, exit status
  local d=$dir/$1
  [ "$rc" -eq "$3" ] || fail "exit status $rc, expected $3; stderr: $(cat "$d.err")"
  grep -q "\"status\": \"interrupted: $2\"" "$d/summary.json" || fail "summary.json: $(grep status "$d/summary.json")"
  [ "$(tail -n 1 "$d/series.csv")" = "# status: interrupted: $2" ] || fail "series.csv ends with: $(tail -n 1 "$d/series.csv")"
  h5dump -a /summary/status "$d/result.h5" | grep -q "interrupted: $2" || fail "result.h5 /summary/status"
  [ -f "$d/checkpoint_final.h5" ] || fail "no checkpoint_final.h5"
  grep -q "interrupted: $2 at step" "$d.err" || fail "no message on stderr: $(cat "$d.err")"
}

case $mode in
  term)
    interrupt stopped TERM
    expect_status stopped SIGTERM 143
    "$fracdem" run "$case" --out "$dir/resumed" "${sets[@]}" --resume "$dir/stopped/checkpoint_final.h5" \
      >"$dir/resumed.out" 2>"$dir/resumed.err" || fail "resume failed: $(cat "$dir/resumed.err")"
    grep -q '"status": "completed"' "$dir/resumed/summary.json" || fail "resumed run not completed"
    "$fracdem" run "$case" --out "$dir/full" "${sets[@]}" >/dev/null 2>"$dir/full.err" || fail "full run failed"
    h5diff "$dir/full/checkpoint_final.h5" "$dir/resumed/checkpoint_final.h5" ||
      fail "the resumed run ends in another state than the uninterrupted one"
    ;;
  int)
    interrupt stopped INT
    expect_status stopped SIGINT 130
    ;;
  hup)
    interrupt stopped HUP
    expect_status stopped SIGHUP 129
    ;;
  twice)
    interrupt stopped INT TERM
    [ "$rc" -eq 130 ] || [ "$rc" -eq 143 ] || fail "exit status $rc, expected death by a signal"
    grep -q "signal received" "$dir/stopped.err" || fail "the first signal was not handled"
    [ ! -e "$dir/stopped/summary.json" ] || fail "the second signal did not stop the run at once"
    ;;
  *) fail "unknown mode $mode" ;;
esac
echo "ok: $mode"
