#!/bin/bash
# Interleaved rounds: old binary (per-pair outputs + CSR gather) and new (force blocks), same minutes.
new=/work/wt-pipeline/build/release/bench/fracdem_bench_kernels
old=/tmp/pipeline_bench_old
out=/tmp/pipeline_bench_out; mkdir -p $out
fo='^(step/(granular|bonded)/(scalar|avx512)/threads:(1|2)|contacts/(scalar|avx512)/threads:1|bonds/(scalar|avx512)/threads:1|memory/stream/threads:1)$'
fn='^(step/(granular|bonded)/(scalar|avx512)/threads:(1|2)|step-fused/(granular|bonded)/(scalar|avx512)/threads:1|contacts/(scalar|avx512)/threads:1|contacts-fulllist/(scalar|avx512)/threads:1|bonds/(scalar|avx512)/threads:1|memory/stream/threads:1)$'
for r in 1 2; do
  $old --benchmark_filter="$fo" --benchmark_min_time=0.3 --benchmark_format=json > $out/old_$r.json 2>/dev/null
  $new --benchmark_filter="$fn" --benchmark_min_time=0.3 --benchmark_format=json > $out/new_$r.json 2>/dev/null
done
