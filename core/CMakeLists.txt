add_library(fracdem_core
  io/case_file.cpp
  io/checkpoint.cpp
  io/h5_util.cpp
  io/output_h5.cpp
  io/run_folder.cpp
  io/text.cpp
  io/units.cpp
  measure/measure.cpp
  measure/measure_fracture.cpp
  model/aligned.cpp
  model/bonds.cpp
  model/materials.cpp
  model/pairs.cpp
  model/particles.cpp
  model/walls.cpp
  scenes/scene_builder.cpp
  step/cell_grid.cpp
  step/force_blocks.cpp
  step/neighbor_search.cpp
  step/stage_runner.cpp
  step/system.cpp
  step/yield_flag.cpp
  studies/calibrate.cpp
  studies/sweep.cpp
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
