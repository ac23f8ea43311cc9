#!/usr/bin/env bash
# CLI tests of the fracture cell's loading path (issue 11 items 2 and 6, apps/tests_load.cmake).
# Usage: cli_load.sh FRACDEM DATA DIR MODE
#   check    `fracdem check` lists the stages a closure_stress list expands into, one per level
#   bad      a closure-stress list that does not increase: exit 1, file, line, key and what was
#            expected; no run folder is made
#   default  `fracdem run` without a case runs profiles/embedment.toml (its --help default)
#   resume   runs resumed from checkpoints in the seat, at a stage's last step and in a late
#            level report the same levels (every measure, bit for bit) as the uninterrupted run
set -euo pipefail
fracdem=$1 data=$2 dir=$3 mode=$4
case_file="$data/loading_path.toml"
fail() { echo "FAIL: $*" >&2; exit 1; }
rm -rf "$dir" && mkdir -p "$dir"

case "$mode" in
  check)
    "$fracdem" check "$case_file" >"$dir/out" 2>"$dir/err" || fail "check: exit $? $(cat "$dir/err")"
    for want in "stage 1 +seat +top -> 1 MPa; ends quasi-static or 200000 steps" \
                "stage 2 +10 MPa +top -> 10 MPa; ends quasi-static or 200000 steps" \
                "stage 4 +40 MPa +top -> 40 MPa" \
                "stage 5 +unload 20 MPa +top -> 20 MPa" \
                "stage 6 +unload 10 MPa +top -> 10 MPa; ends quasi-static or 200000 steps" \
                "stages +6,"; do
      grep -Eq "^$want" "$dir/out" || fail "no line '$want' in: $(cat "$dir/out")"
    done
    ;;
  bad)
    # The third element is refused, at the list's line.
    sed 's/^closure_stress = \["10 MPa", "20 MPa", "40 MPa"\]/closure_stress = ["10 MPa", "40 MPa", "20 MPa"]/' \
      "$case_file" >"$dir/bad.toml"
    line=$(grep -n '^closure_stress' "$dir/bad.toml" | cut -d: -f1)
    rc=0
    "$fracdem" run "$dir/bad.toml" --out "$dir/run" >"$dir/out" 2>"$dir/err" || rc=$?
    [ "$rc" -eq 1 ] || fail "exit $rc, expected 1: $(cat "$dir/err")"
    grep -q "bad.toml:$line:[0-9]*: \[\[stage\]\] #2: key 'closure_stress' = '20 MPa': expected element 3 to be greater than the level before it, 40 MPa" "$dir/err" ||
      fail "message: $(cat "$dir/err")"
    [ ! -e "$dir/run" ] || fail "the refused run made $dir/run"
    # A negative level, through --set on the entry as written.
    rc=0
    "$fracdem" run "$case_file" --out "$dir/run" --set 'stage.1.closure_stress=["10 MPa", "-5 MPa"]' \
      >"$dir/out" 2>"$dir/err" || rc=$?
    [ "$rc" -eq 1 ] || fail "negative: exit $rc"
    grep -q "key 'closure_stress' = '-5 MPa': expected element 2 to be a value >= 0 Pa" "$dir/err" ||
      fail "negative: $(cat "$dir/err")"
    [ ! -e "$dir/run" ] || fail "the refused run made $dir/run"
    ;;
  default)
    "$fracdem" run --help >"$dir/out" 2>&1 || fail "run --help: exit $?"
    grep -q "profiles/embedment.toml" "$dir/out" || fail "default case: $(cat "$dir/out")"
    ;;
  resume)
    # Three resumes against the uninterrupted run: from a checkpoint inside the seat (stage 1,
    # before the reference faces exist), from one at the very step the second stage ended
    # (written by that resumed run: [checkpoint] may change on a resume), and from the last
    # periodic one inside a later level. Each must report the levels of the uninterrupted run,
    # every measure bit for bit (the continuation is bitwise).
    "$fracdem" run "$case_file" --out "$dir/full" --set checkpoint.interval=2000 \
      >"$dir/full.out" 2>"$dir/full.err" || fail "uninterrupted run: exit $? $(cat "$dir/full.err")"
    grep -q "fracture cell per level" "$dir/full.out" || fail "no level table: $(cat "$dir/full.out")"
    read -r seat_end second_end total < <(/usr/bin/python3 -c '
import json, sys
s = json.load(open(sys.argv[1]))["stages"]
print(s[0]["steps"], s[0]["steps"] + s[1]["steps"], sum(x["steps"] for x in s))' "$dir/full/summary.json")
    step_of() { basename "$1" .h5 | sed 's/checkpoint_0*//'; }
    in_seat="" late=""
    for cp in $(find "$dir/full" -name 'checkpoint_0*.h5' | sort); do
      n=$(step_of "$cp")
      [ "$n" -lt "$seat_end" ] && in_seat=$cp
      [ "$n" -gt "$second_end" ] && [ "$n" -lt "$total" ] && late=$cp
    done
    [ -n "$in_seat" ] && [ -n "$late" ] || fail "no checkpoints in the seat and a late level"
    "$fracdem" run "$case_file" --out "$dir/from_seat" --resume "$in_seat" \
      --set checkpoint.interval="$second_end" >"$dir/seat.out" 2>"$dir/seat.err" ||
      fail "resume from $in_seat: exit $? $(cat "$dir/seat.err")"
    at_end=$(printf '%s/from_seat/checkpoint_%010d.h5' "$dir" "$second_end")
    [ -f "$at_end" ] || fail "no checkpoint at the end of stage 2 (step $second_end)"
    "$fracdem" run "$case_file" --out "$dir/from_end" --resume "$at_end" \
      >"$dir/end.out" 2>"$dir/end.err" || fail "resume from $at_end: exit $? $(cat "$dir/end.err")"
    grep -q "^stage 3 '20 MPa' ended" "$dir/end.out" ||
      fail "the resume from a stage's end did not start the next stage: $(cat "$dir/end.out")"
    "$fracdem" run "$case_file" --out "$dir/from_late" --resume "$late" \
      >"$dir/late.out" 2>"$dir/late.err" || fail "resume from $late: exit $? $(cat "$dir/late.err")"
    for run in from_seat from_end from_late; do
      /usr/bin/python3 - "$dir/full/summary.json" "$dir/$run/summary.json" "$run" <<'EOF'
import json, math, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
assert len(a["levels"]) == 5, a["levels"]
# The levels before the checkpoint's stage come back from it, the later ones are measured
# after the resume against the restored reference.
if a["levels"] != b["levels"]:
    for k, (x, y) in enumerate(zip(a["levels"], b["levels"])):
        for key in x:
            if x[key] != y.get(key):
                print(f"level {k} {key}: {x[key]} uninterrupted, {y.get(key)} resumed", file=sys.stderr)
    sys.exit(f"{sys.argv[3]}: levels differ ({len(b['levels'])} levels)")
for key in ("aperture_initial_m", "aperture_mean_m", "embedment_mean_m", "embedment_max_m",
            "plastic_zone_count", "plastic_zone_depth_max_m", "conductivity_m3"):
    if a[key] != b[key] or a[key] is None or (isinstance(a[key], float) and math.isnan(a[key])):
        sys.exit(f"{sys.argv[3]}: {key}: {a[key]} uninterrupted, {b[key]} resumed")
EOF
    done
    ;;
  *) fail "unknown mode $mode" ;;
esac
echo "ok: $mode"
