// Scalar reference kernels: the loops of forces_impl.hpp / integrate_impl.hpp on plain
// double and float, compiled for the baseline instruction set.
#define FRACDEM_ISA isa_baseline
#include "kernels/kernel_table_impl.hpp"

namespace fracdem::kernels {
KernelTable kernel_table_scalar() { return make_kernel_table<double, float>(); }
}  // namespace fracdem::kernels
