add_library(fracdem_core
  bonds.cpp
  calibrate.cpp
  case_file.cpp
  cell_grid.cpp
  checkpoint.cpp
  gather_index.cpp
  h5_util.cpp
  materials.cpp
  measure.cpp
  measure_fracture.cpp
  neighbor_search.cpp
  output_h5.cpp
  run_folder.cpp
  pairs.cpp
  particles.cpp
  scene_builder.cpp
  stage_runner.cpp
  sweep.cpp
  text.cpp
  system.cpp
  units.cpp
  walls.cpp
  yield_flag.cpp
)
add_library(fracdem::core ALIAS fracdem_core)
target_include_directories(fracdem_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fracdem_core PUBLIC fracdem::kernels Eigen3::Eigen TBB::tbb PRIVATE tomlplusplus::tomlplusplus fracdem_warnings)
# Public: tests and tools read the result files with the HDF5 C API too.
if(TARGET HDF5::HDF5)
  target_link_libraries(fracdem_core PUBLIC HDF5::HDF5)
else()
  target_include_directories(fracdem_core SYSTEM PUBLIC ${HDF5_C_INCLUDE_DIRS})
  target_link_libraries(fracdem_core PUBLIC ${HDF5_C_LIBRARIES})
endif()
