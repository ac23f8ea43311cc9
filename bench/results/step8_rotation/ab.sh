#!/bin/bash
# Interleaved A/B (issue Step 8 item 2): main's code with the frictionless benchmark added
# (commit cf81613, OLD) against this branch (NEW), R rounds, one binary after the other.
# Then the heap bytes per particle of bench_scaling (97 336 spheres) for both.
set -u
NEW=${NEW:-/work/wt-lean/build/release/bench}
OLD=${OLD:-/tmp/lean_base}
OUT=${OUT:-bench/results/step8_rotation}; mkdir -p $OUT
F='^step/(granular-frictionless/(avx512|scalar)|granular/avx512)/threads:1$'
for r in 1 2 3 4 5; do
  for which in old new; do
    dir=$OLD; [ $which = new ] && dir=$NEW
    nice -n 10 $dir/fracdem_bench_kernels --benchmark_filter="$F" --benchmark_min_time=1 \
      --benchmark_format=json > $OUT/${which}_$r.json 2> $OUT/${which}_$r.err
  done
done
for which in old new; do
  dir=$OLD; [ $which = new ] && dir=$NEW
  FRACDEM_BENCH_SIZES=100000 FRACDEM_BENCH_STEPS=20 nice -n 10 $dir/fracdem_bench_scaling \
    --benchmark_filter='^step/granular(-frictionless)?/avx512/threads:1/n:100000$' \
    --benchmark_min_time=0.01 --benchmark_format=json > $OUT/heap_${which}.json 2> $OUT/heap_${which}.err
done
echo finished
