// AVX-512 kernels (8 doubles, 16 floats per batch); this file alone is compiled with -mavx512f.
#define FRACDEM_ISA isa_avx512
#include "kernels/kernel_table_impl.hpp"

namespace fracdem::kernels {
KernelTable kernel_table_avx512() {
  return make_kernel_table<xsimd::batch<double, xsimd::avx512f>,
                           xsimd::batch<float, xsimd::avx512f>>();
}
}  // namespace fracdem::kernels
