add_executable(fracdem_bench_neighbors bench_neighbors.cpp)
target_link_libraries(fracdem_bench_neighbors PRIVATE fracdem::core benchmark::benchmark fracdem_warnings)

add_executable(fracdem_bench_kernels bench_kernels.cpp)
target_link_libraries(fracdem_bench_kernels PRIVATE fracdem::core benchmark::benchmark fracdem_warnings)

add_executable(fracdem_bench_scaling bench_scaling.cpp)
target_link_libraries(fracdem_bench_scaling PRIVATE fracdem::core benchmark::benchmark fracdem_warnings)
add_subdirectory(stability)
