# Benchmark smoke test (issue 12 items 4-5): the scaling benchmark's smallest scene for a few
# steps and its report, counters checked (seconds). Included from apps/CMakeLists.txt inside
# if(BUILD_TESTING).
add_test(NAME fracdem_bench.scaling_smoke
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/bench/smoke_test.py
                 $<TARGET_FILE:fracdem_bench_scaling> ${CMAKE_CURRENT_BINARY_DIR}/bench_smoke)
set_tests_properties(fracdem_bench.scaling_smoke PROPERTIES TIMEOUT 60)
# The step benchmarks' fixed window (every kernel and thread count steps one trajectory) and the
# lockstep two-thread benchmark, on an 8^3 scene (seconds).
add_test(NAME fracdem_bench.kernels_smoke
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/bench/kernels_smoke.py
                 $<TARGET_FILE:fracdem_bench_kernels> ${CMAKE_CURRENT_BINARY_DIR}/bench_smoke)
set_tests_properties(fracdem_bench.kernels_smoke PROPERTIES TIMEOUT 120)
