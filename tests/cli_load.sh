#!/usr/bin/env bash
# CLI tests of the fracture cell's loading path (issue 11 items 2 and 6, apps/tests_load.cmake).
# Usage: cli_load.sh FRACDEM DATA DIR MODE
#   check    `fracdem check` lists the stages a closure_stress list expands into, one per level
#   bad      a closure-stress list that does not increase: exit 1, file, line, key and what was
#            expected; no run folder is made
#   default  `fracdem run` without a case runs profiles/embedment.toml (its --help default)
#   resume   a run resumed from a checkpoint taken past the first level reports the same levels
#            (every measure, bit for bit) as the uninterrupted run, and the same top-level ones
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
    # Checkpoints every 2000 steps; the last one before the end lies in one of the last levels,
    # past stage 1 (the seat), at whose end the reference faces were taken.
    "$fracdem" run "$case_file" --out "$dir/full" --set checkpoint.interval=2000 \
      >"$dir/full.out" 2>"$dir/full.err" || fail "uninterrupted run: exit $? $(cat "$dir/full.err")"
    grep -q "fracture cell per level" "$dir/full.out" || fail "no level table: $(cat "$dir/full.out")"
    cp=$(find "$dir/full" -name 'checkpoint_0*.h5' | sort | tail -n 1)
    [ -n "$cp" ] || fail "no periodic checkpoint"
    "$fracdem" run "$case_file" --out "$dir/resumed" --resume "$cp" --set checkpoint.interval=2000 \
      >"$dir/resumed.out" 2>"$dir/resumed.err" || fail "resumed run: exit $? $(cat "$dir/resumed.err")"
    /usr/bin/python3 - "$dir/full/summary.json" "$dir/resumed/summary.json" "$cp" <<'EOF'
import json, math, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
assert len(a["levels"]) == 5, a["levels"]
# The levels before the checkpoint's stage come back from it, the later ones are measured
# after the resume against the restored reference: all equal the uninterrupted run's, bit for bit.
if a["levels"] != b["levels"]:
    for k, (x, y) in enumerate(zip(a["levels"], b["levels"])):
        for key in x:
            if x[key] != y.get(key):
                print(f"level {k} {key}: {x[key]} uninterrupted, {y.get(key)} resumed", file=sys.stderr)
    sys.exit(f"levels differ (resumed from {sys.argv[3]}; {len(b['levels'])} levels)")
for key in ("aperture_initial_m", "aperture_mean_m", "embedment_mean_m", "embedment_max_m",
            "plastic_zone_count", "plastic_zone_depth_max_m", "conductivity_m3"):
    if a[key] != b[key] or a[key] is None or (isinstance(a[key], float) and math.isnan(a[key])):
        sys.exit(f"{key}: {a[key]} uninterrupted, {b[key]} resumed")
EOF
    ;;
  *) fail "unknown mode $mode" ;;
esac
echo "ok: $mode"
