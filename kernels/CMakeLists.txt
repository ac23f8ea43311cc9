add_library(fracdem_kernels
  dispatch.cpp
  forces_scalar.cpp
  integrate_scalar.cpp
  kernels_scalar.cpp
  kernels_avx2.cpp
  kernels_avx512.cpp
)
add_library(fracdem::kernels ALIAS fracdem_kernels)
target_include_directories(fracdem_kernels PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fracdem_kernels PUBLIC xsimd TBB::tbb PRIVATE fracdem_warnings)
# Each instruction set in its own translation unit, so one binary runs on any x86-64 and
# picks its kernels at run time. No FMA contraction anywhere: SIMD and scalar then round
# alike and agree to the last bit wherever they do the same operations.
target_compile_options(fracdem_kernels PRIVATE -ffp-contract=off)
set_source_files_properties(kernels_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
set_source_files_properties(kernels_avx512.cpp PROPERTIES
  COMPILE_OPTIONS "-mavx512f;-mavx512dq;-mavx512vl;-mavx512bw;-mavx2;-mfma;-Wno-maybe-uninitialized")
# (GCC 12 warns about the undefined pass-through operand inside its own AVX-512 sqrt intrinsic.)
