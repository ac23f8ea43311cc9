// AVX2 kernels (4 doubles, 8 floats per batch); this file alone is compiled with -mavx2.
#define FRACDEM_ISA isa_avx2
#include "kernels/kernel_table_impl.hpp"

namespace fracdem::kernels {
KernelTable kernel_table_avx2() {
  return make_kernel_table<xsimd::batch<double, xsimd::avx2>, xsimd::batch<float, xsimd::avx2>>();
}
}  // namespace fracdem::kernels
