# Benchmark smoke test (issue 12 items 4-5): the scaling benchmark's smallest scene for a few
# steps and its report, counters checked (seconds). Included from apps/CMakeLists.txt inside
# if(BUILD_TESTING).
add_test(NAME fracdem_bench.scaling_smoke
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/bench/smoke_test.py
                 $<TARGET_FILE:fracdem_bench_scaling> ${CMAKE_CURRENT_BINARY_DIR}/bench_smoke)
set_tests_properties(fracdem_bench.scaling_smoke PROPERTIES TIMEOUT 60)
