add_library(fracdem_kernels
  forces_scalar.cpp
  integrate_scalar.cpp
)
add_library(fracdem::kernels ALIAS fracdem_kernels)
target_include_directories(fracdem_kernels PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fracdem_kernels PUBLIC xsimd TBB::tbb PRIVATE fracdem_warnings)
