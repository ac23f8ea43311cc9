add_library(fracdem_kernels
  dispatch.cpp
  forces_scalar.cpp
  integrate_scalar.cpp
  kernels_scalar.cpp
  kernels_avx2.cpp
  kernels_avx512.cpp
  kernels_avx512_f32.cpp
)
add_library(fracdem::kernels ALIAS fracdem_kernels)
target_include_directories(fracdem_kernels PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fracdem_kernels PUBLIC xsimd TBB::tbb PRIVATE fracdem_warnings)
# Each instruction set in its own translation unit, so one binary runs on any x86-64 and
# picks its kernels at run time. No FMA contraction in the scalar reference and the AVX2
# twin: they round alike and agree to the last bit (tests/test_simd.cpp shows it). The
# AVX-512 unit is the fast variant: it contracts into FMA and uses refined reciprocal and
# root estimates (kernels/fast_math.hpp), within ~2 ulp per operation of the reference.
# The gather has no products to contract and stays bitwise equal in every unit.
# -fno-math-errno: std::sqrt compiles to the bare instruction, without the test and the
# library call that would set errno for a negative argument (the result is the same IEEE
# root; the laws never read errno).
target_compile_options(fracdem_kernels PRIVATE -ffp-contract=off -fno-math-errno)
set_source_files_properties(kernels_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
set_source_files_properties(kernels_avx512.cpp kernels_avx512_f32.cpp PROPERTIES
  COMPILE_OPTIONS "-mavx512f;-mavx512dq;-mavx512vl;-mavx512bw;-mavx2;-mfma;-ffp-contract=fast;-Wno-maybe-uninitialized;-Wno-uninitialized")
# (GCC 12 warns about the undefined pass-through operands inside its own AVX-512 sqrt, rcp14
# and gather intrinsics.)
