#!/bin/bash
# CLI tests of `fracdem plot` (apps/tests_plots.cmake). Usage: cli_plots.sh FRACDEM CASE RUN MODE
#   run        runs CASE into RUN (the fixture of the other modes), which removes the figures of
#              an earlier run there
#   figures    fracdem plot RUN writes the 7 figures of a fracture cell, nothing else, none blank
#   plain      the same on a copy of RUN without its fracture data and summary: the 4 figures
#              of any run
#   no_pvbatch --paraview without pvbatch on PATH: exit 5 naming what to install, nothing drawn
#   paraview   --paraview writes paraview.png, not blank
set -u
fracdem=$1 case_file=$2 run=$3 mode=$4
fail() { echo "FAIL: $*" >&2; exit 1; }
py=/usr/bin/python3

# Not blank: the grey levels of the image vary (std > 0.05 on 0..1) and over 2 % of its pixels
# differ from the corner (background) colour. A blank or one-colour image has std 0 and 0 %; a
# figure with axes, text and a few lines on white passes both by an order of magnitude.
not_blank() {
  "$py" - "$@" <<'PY' || exit 1
import sys
import matplotlib.image as mpimg
import numpy as np
for path in sys.argv[1:]:
    img = mpimg.imread(path)[..., :3].astype(float)
    grey = img.mean(axis=2)
    differ = np.any(np.abs(img - img[0, 0]) > 0.02, axis=2).mean()
    if grey.std() <= 0.05 or differ <= 0.02:
        sys.exit(f"FAIL: {path} looks blank (grey std {grey.std():.4f}, "
                 f"{100 * differ:.2f} % of pixels differ from the background)")
    print(f"{path}: grey std {grey.std():.3f}, {100 * differ:.1f} % non-background")
PY
}

expect_only() {  # DIR NAME...: exactly these PNG files in DIR
  local dir=$1; shift
  for f in "$@"; do [ -s "$dir/$f" ] || fail "$dir/$f missing"; done
  local n; n=$(find "$dir" -maxdepth 1 -name '*.png' | wc -l)
  [ "$n" -eq $# ] || fail "$n PNG files in $dir, expected $# ($*): $(ls "$dir"/*.png)"
  # The one-PNG-per-series output of before (energies.png and one file per series) is gone.
  for old in energies.png energy_kinetic.png wall_top_stress.png unbalanced_ratio.png \
             aperture_mean_m.png time.png step.png; do
    [ -e "$dir/$old" ] && fail "$dir/$old written (one PNG per series)"
  done
  not_blank "${@/#/$dir/}"
}

case $mode in
run)
  # An earlier run's figures in the folder are removed by the run (they are not its own).
  rm -rf "$run" && mkdir -p "$run" || fail "cannot make $run"
  figures="energy.png walls.png bonds.png convergence.png stress_strain.png closure.png
           aperture_map.png cell_section.png paraview.png"
  for f in $figures; do echo old >"$run/$f"; done
  "$fracdem" run "$case_file" --out "$run" --threads 1 >/dev/null || fail "fracdem run exited $?"
  for f in $figures; do [ -e "$run/$f" ] && fail "the earlier run's $f is still there"; done
  ;;
figures)
  # The run stored what the fracture figures draw: the roles (one per particle: 1 lower, 2 upper,
  # 3 proppant, all present) and an aperture map at the reference and at each of the 2 levels,
  # on the bins of [measure] (8 x 8 by default) over the 2 mm cell, with finite widths.
  "$py" - "$run/result.h5" <<'PY' || fail "result.h5 /fracture"
import sys, h5py, numpy as np
with h5py.File(sys.argv[1], "r") as f:
    g = f["fracture"]
    roles = g["role_by_id"][()]
    n = f["frames"][sorted(f["frames"])[-1]]["radius"].size
    assert roles.size == n and set(np.unique(roles)) == {1, 2, 3}, (roles.size, n)
    assert sorted(k for k in g if k != "role_by_id") == ["level_1", "level_2", "reference"]
    for k in ("reference", "level_1", "level_2"):
        m = g[k]
        assert m["width"].shape == (8, 8) and np.isfinite(m["width"][()]).mean() > 0.5, k
        assert abs(m.attrs["x1"] - m.attrs["x0"] - 2e-3) < 1e-12, k
PY
  rm -f "$run"/*.png
  "$fracdem" plot "$run" || fail "fracdem plot exited $?"
  expect_only "$run" energy.png walls.png bonds.png convergence.png closure.png \
    aperture_map.png cell_section.png
  ;;
plain)
  plain=$run.plain
  rm -rf "$plain" && mkdir -p "$plain" || fail "cannot make $plain"
  # The run without /fracture and without summary.json's levels is any run to the script.
  "$py" - "$run/result.h5" "$plain/result.h5" <<'PY' || fail "cannot copy result.h5"
import sys, h5py
with h5py.File(sys.argv[1], "r") as a, h5py.File(sys.argv[2], "w") as b:
    for k in a:
        if k != "fracture":
            a.copy(k, b)
PY
  "$fracdem" plot "$plain" || fail "fracdem plot exited $?"
  expect_only "$plain" energy.png walls.png bonds.png convergence.png
  ;;
no_pvbatch)
  rm -f "$run/paraview.png" "$run"/*.png
  err=$(env PATH=/nonexistent "$fracdem" plot "$run" --paraview 2>&1 >/dev/null)
  rc=$?
  [ $rc -eq 5 ] || fail "exit $rc, expected 5: $err"
  [[ $err == *"needs pvbatch"*"apt-get install paraview python3-paraview xvfb"* ]] || fail "message: $err"
  [ -e "$run/paraview.png" ] && fail "paraview.png written"
  [ -e "$run/energy.png" ] && fail "figures drawn before the refusal"
  ;;
paraview)
  rm -f "$run/paraview.png"
  "$fracdem" plot "$run" --paraview || fail "fracdem plot --paraview exited $?"
  not_blank "$run/paraview.png"
  ;;
*) fail "unknown mode $mode" ;;
esac
echo "ok: $mode"
