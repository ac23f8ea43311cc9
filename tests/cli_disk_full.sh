#!/usr/bin/env bash
# A disk that fills during a run: for each size, a fresh tmpfs of that size holds the output
# folder and `fracdem run` must stop with status 5 and the errno text (no crash, no "internal
# error"), leave no file that looks complete (no summary.json, no result.h5 without its /summary,
# no result.xmf without result.h5, no temporary) and release its lock. At least one of the sizes
# must hit MOMENT (a regex on stderr: the write that found the disk full), so each test pins the
# moment it is about. Without permission to mount, the per-file size limit (ulimit -f, SIGXFSZ
# ignored so that write() fails with EFBIG) stands in for the full disk, with FSIZES (KiB).
# Usage: cli_disk_full.sh FRACDEM CASE WORK MOMENT SIZES FSIZES [fracdem run options...]
#        (SIZES, FSIZES: comma lists; FRACDEM_TEST_NO_MOUNT=1 forces the ulimit variant)
set -u
fracdem=$1 case_file=$2 work=$3 moment=$4 sizes=$5 fsizes=$6
shift 6

fail() {
  echo "FAIL: $*" >&2
  exit 1
}

rm -rf "$work"
mkdir -p "$work" || fail "cannot create $work"
probe="$work/probe"
mkdir -p "$probe"
use_mount=0
if [ "${FRACDEM_TEST_NO_MOUNT:-0}" != 1 ] && mount -t tmpfs -o size=64k tmpfs "$probe" 2>/dev/null; then
  umount "$probe"
  use_mount=1
fi
mounted=""
cleanup() { [ -n "$mounted" ] && umount "$mounted" 2>/dev/null; }
trap cleanup EXIT

if [ $use_mount = 1 ]; then list=$sizes; else list=$fsizes; fi
hit=0
IFS=, read -r -a each <<<"$list"
for size in "${each[@]}"; do
  dir="$work/disk_$size"
  mkdir -p "$dir"
  if [ $use_mount = 1 ]; then
    mount -t tmpfs -o "size=$size" tmpfs "$dir" || fail "cannot mount a tmpfs of $size"
    mounted=$dir
    (exec "$fracdem" run "$case_file" --out "$dir/run" "$@") >"$work/out_$size" 2>"$work/err_$size"
    rc=$?
  else
    (
      trap '' XFSZ
      ulimit -f "${size%k}"
      exec "$fracdem" run "$case_file" --out "$dir/run" "$@"
    ) >"$work/out_$size" 2>"$work/err_$size"
    rc=$?
  fi
  err=$(cat "$work/err_$size")
  what="size $size (status $rc): $err"
  [ $rc = 5 ] || fail "expected status 5 at $what"
  grep -q "Segmentation\|internal error" <<<"$err" && fail "crash or internal error at $what"
  grep -Eq "^fracdem: error: .*(No space left on device|File too large)" <<<"$err" ||
    fail "no errno text at $what"
  run="$dir/run"
  [ -e "$run/summary.json" ] && fail "summary.json written by a run that failed, $what"
  if [ -e "$run/result.h5" ]; then
    h5ls "$run/result.h5/summary" >/dev/null 2>&1 || fail "result.h5 without its /summary, $what"
  fi
  if [ -e "$run/result.xmf" ] && [ ! -e "$run/result.h5" ]; then
    fail "result.xmf without result.h5, $what"
  fi
  leftovers=$(find "$run" -name '*.tmp')
  [ -z "$leftovers" ] || fail "temporaries left: $leftovers, $what"
  [ -e "$run/.fracdem.lock" ] && fail "the lock file is still there, $what"
  grep -Eq "$moment" <<<"$err" && hit=1
  echo "size $size: status $rc, $(head -c 160 <<<"$err")"
  if [ $use_mount = 1 ]; then
    umount "$dir"
    mounted=""
  fi
done
[ $hit = 1 ] || fail "no size hit the moment '$moment'"
rm -rf "$work"
echo "ok"
