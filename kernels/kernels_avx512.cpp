// AVX-512 kernels (8 doubles, 16 floats per batch); this file alone is compiled with -mavx512f.
// The double force kernels run two batches per step of the loop (dual.hpp); the float ones
// are compiled in kernels_avx512_f32.cpp, apart, because in one unit the compiler's inlining
// budget runs out and both variants come out slower.
#define FRACDEM_ISA isa_avx512
#include "kernels/kernel_table_impl.hpp"

namespace fracdem::kernels {
void fill_avx512_f32(KernelTable& t);  // kernels_avx512_f32.cpp

KernelTable kernel_table_avx512() {
  KernelTable t;
  using D = xsimd::batch<double, xsimd::avx512f>;
  fill_f64<D, Dual<D>>(t);
  fill_avx512_f32(t);
  return t;
}
}  // namespace fracdem::kernels
