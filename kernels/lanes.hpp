// Lane access for the kernel loops: the same loop body runs on one scalar (W = 1) or on an
// xsimd batch (W lanes), staging gathered values through aligned buffers.
#pragma once

#include <cstddef>
#include <xsimd/xsimd.hpp>

#include "kernels/vec3.hpp"

namespace fracdem::kernels {
inline namespace FRACDEM_ISA {

template <class B>
struct Lanes {
  using Real = B;
  static constexpr std::size_t W = 1;
  static B load(const Real* p) { return *p; }
  static void store(const B& v, Real* p) { *p = v; }
};

template <class T, class A>
struct Lanes<xsimd::batch<T, A>> {
  using Real = T;
  static constexpr std::size_t W = xsimd::batch<T, A>::size;
  static xsimd::batch<T, A> load(const Real* p) { return xsimd::batch<T, A>::load_aligned(p); }
  static void store(const xsimd::batch<T, A>& v, Real* p) { v.store_aligned(p); }
};

}  // namespace FRACDEM_ISA
}  // namespace fracdem::kernels
