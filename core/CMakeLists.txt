add_library(fracdem_core
  bonds.cpp
  case_file.cpp
  cell_grid.cpp
  gather_index.cpp
  materials.cpp
  neighbor_search.cpp
  pairs.cpp
  particles.cpp
  stage_runner.cpp
  system.cpp
  units.cpp
  walls.cpp
)
add_library(fracdem::core ALIAS fracdem_core)
target_include_directories(fracdem_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fracdem_core PUBLIC fracdem::kernels Eigen3::Eigen TBB::tbb PRIVATE tomlplusplus::tomlplusplus fracdem_warnings)
