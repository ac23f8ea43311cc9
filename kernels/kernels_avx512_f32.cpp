// AVX-512 float force kernels (16 floats per batch, two batches per step of the loop), for
// kernel_table_avx512() in kernels_avx512.cpp; compiled with the same flags.
#define FRACDEM_ISA isa_avx512
#include "kernels/kernel_table_impl.hpp"

namespace fracdem::kernels {
void fill_avx512_f32(KernelTable& t) { fill_f32<Dual<xsimd::batch<float, xsimd::avx512f>>>(t); }
}  // namespace fracdem::kernels
