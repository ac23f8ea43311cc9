# The stability stress runs (bench/stability/run); shares its scenes with tests/test_stability.cpp.
add_executable(fracdem_stability stability.cpp)
target_link_libraries(fracdem_stability PRIVATE fracdem::core TBB::tbb fracdem_warnings)
target_compile_definitions(fracdem_stability PRIVATE FRACDEM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
