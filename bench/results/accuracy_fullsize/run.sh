#!/usr/bin/env bash
# Full-size UCS evidence for the accuracy grid (issue 13 item 1): the shipped
# profiles/ucs_oil_shale.toml (20 across, 17 290 grains, seed 11 as shipped, strain rate 1 /s) at
# the shipped safety 0.8, at 0.4 and 0.2 (the finest that fits: a 0.02 reference here would be
# ~2.2 CPU-h on AVX-512, ~5.5 h scalar), and at 0.8 on the scalar kernel; one thread each, niced,
# one after the other. CPU time (user + system) by /usr/bin/time into OUT/NAME/time.txt.
# Resumable: a run whose summary.json says completed is skipped.
# usage: bench/results/accuracy_fullsize/run.sh BUILD_DIR OUT_DIR   (then table.py)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../../.." && pwd)"
exe="$1/apps/fracdem"
out="${2:?usage: run.sh BUILD_DIR OUT_DIR}"
mkdir -p "$out"
one() {  # name, then the options of fracdem run
  local name="$1"
  shift
  if grep -qs '"status": "completed"' "$out/$name/summary.json"; then
    echo "$name: completed, skipped"
    return
  fi
  rm -rf "${out:?}/$name"
  echo "$name: $(date -u +%H:%M:%S) started"
  nice -n 10 /usr/bin/time -f "%U %S %e" -o "$out/$name.time" \
    "$exe" run "$root/profiles/ucs_oil_shale.toml" --out "$out/$name" --threads 1 "$@" \
    > "$out/$name.log" 2>&1
  mv "$out/$name.time" "$out/$name/time.txt"
  cp "$out/$name/summary.json" "$here/$name.summary.json"
  cp "$out/$name/time.txt" "$here/$name.time.txt"
  echo "$name: $(date -u +%H:%M:%S) done, user/system/wall s: $(cat "$out/$name/time.txt")"
}
# the seating stage's bound of 10 000 steps raised for the finer steps (a quasi-static stage ends
# when the specimen is at rest: ~1 500 steps at 0.8, so ~6 000 at 0.2); the load stage's
# 400 000 covers 4x the shipped 48 000
one safety0.8
one safety0.4 --set simulation.safety=0.4 --set stage.seat.steps=40000
one safety0.8_scalar --kernel scalar
one safety0.2 --set simulation.safety=0.2 --set stage.seat.steps=40000
