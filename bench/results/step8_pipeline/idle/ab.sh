#!/bin/bash
# old vs new pipeline, interleaved rounds, quiet machine
cd /work/main
f='^step/(granular|bonded)/(scalar|avx512)/threads:(1|2)$'
for r in 1 2 3; do
  /tmp/bench_old --benchmark_filter="$f" --benchmark_format=json > /tmp/ab_old_$r.json 2>/dev/null
  build/release/bench/fracdem_bench_kernels --benchmark_filter="$f" --benchmark_format=json > /tmp/ab_new_$r.json 2>/dev/null
  if command -v lmp >/dev/null; then bench/lammps/run --raw > /tmp/ab_lmp_$r.txt 2>&1; fi
done
echo done > /tmp/ab_done
