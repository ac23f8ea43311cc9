include(GoogleTest)

add_executable(fracdem_tests
  test_morton.cpp
  test_particles.cpp
  test_neighbors.cpp
  test_history.cpp
  test_impact.cpp
  test_bonds.cpp
  test_timestep.cpp
  test_dynamics.cpp
  test_output.cpp
  test_case_file.cpp
  test_simd.cpp
  test_run_folder.cpp
  test_guards.cpp
  test_energy_ledger.cpp
  test_measure.cpp
  test_specimen.cpp
  test_checkpoint.cpp
  test_sweep.cpp
  test_sweep_levels.cpp
  test_hertz_embedment.cpp
  test_yield_flag.cpp
  test_measure_fracture.cpp
  test_fracture_cell.cpp
  test_calibrate.cpp
  test_loading_path.cpp
  test_stability.cpp
  test_rotation_columns.cpp
  test_carried_pairs.cpp
)
target_link_libraries(fracdem_tests PRIVATE fracdem::core GTest::gtest_main fracdem_warnings)
target_compile_definitions(fracdem_tests PRIVATE FRACDEM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(fracdem_tests DISCOVERY_TIMEOUT 60)
add_subdirectory(fuzz)
