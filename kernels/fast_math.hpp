// Quotients and roots as the force laws use them (STYLE.md 1: one law source for every type).
// Scalars (the reference), float batches and AVX2 batches use the exact IEEE operations. Double
// AVX-512 batches use the hardware 14-bit estimates (vrcp14pd, vrsqrt14pd) refined by two
// Newton–Raphson steps with FMA: the relative error falls from 2^-14 to ~2^-56, within ~2 ulp
// of the exact result, at a fraction of the divider's cost — a 512-bit vdivpd or vsqrtpd issues
// about once per 16 cycles on this machine, which made divisions and roots half of the
// AVX-512 contact kernel's time. The difference to the scalar twin stays far inside the
// 1e-12 (of the largest value) that tests/test_simd.cpp asserts.
//
// Domain: the estimates of 0 and inf are inf and 0, so the refined reciprocal of 0 and the root
// of inf come out NaN where IEEE gives inf; the laws only divide by such values in lanes that a
// select() discards (a zero spring sum, a zero shear force), or in states that are already
// non-finite. root(0) is 0 exactly, as sqrt.
#pragma once

#include <immintrin.h>

#include <cmath>
#include <type_traits>
#include <xsimd/xsimd.hpp>

// The laws return several batches by value; left out of line they go through the stack. The
// bond kernel, which also runs its pair's contact law, outgrew GCC's inlining limits and left
// these helpers out of line (perf, 2026-12-25: 13 % of its step in gather_kinematics alone).
#ifndef FRACDEM_INLINE
#define FRACDEM_INLINE inline __attribute__((always_inline))
#endif

namespace fracdem::kernels {
inline namespace FRACDEM_ISA {
template <class T>
FRACDEM_INLINE T recip(const T& x) {
  return T(1) / x;
}
template <class T>
FRACDEM_INLINE T divide(const T& a, const T& b) {
  return a / b;
}
template <class T>
FRACDEM_INLINE T root(const T& x) {
  using std::sqrt;
  return sqrt(x);
}
// d = |v| and 1 / d from d2 = |v|^2, the pair the laws need for the unit normal.
template <class T>
struct RootPair {
  T d, inv_d;
};
template <class T>
FRACDEM_INLINE RootPair<T> root_and_inverse(const T& d2) {
  const T d = root(d2);
  return {d, T(1) / d};
}

template <class A>
using Avx512Double = std::enable_if_t<std::is_same_v<A, xsimd::avx512f>, xsimd::batch<double, A>>;

template <class A>
FRACDEM_INLINE Avx512Double<A> recip(const xsimd::batch<double, A>& x) {
  const __m512d one = _mm512_set1_pd(1.0);
  __m512d y = _mm512_rcp14_pd(x);
  for (int step = 0; step < 2; ++step) y = _mm512_fmadd_pd(y, _mm512_fnmadd_pd(x, y, one), y);
  return y;
}
template <class A>
FRACDEM_INLINE Avx512Double<A> divide(const xsimd::batch<double, A>& a,
                                      const xsimd::batch<double, A>& b) {
  return a * recip(b);
}
// 1 / sqrt(x) refined: y += y (1 - x y^2) / 2, twice.
template <class A>
FRACDEM_INLINE xsimd::batch<double, A> inv_root_avx512(const xsimd::batch<double, A>& x) {
  const __m512d one = _mm512_set1_pd(1.0), half = _mm512_set1_pd(0.5);
  __m512d y = _mm512_rsqrt14_pd(x);
  for (int step = 0; step < 2; ++step) {
    const __m512d r = _mm512_fnmadd_pd(_mm512_mul_pd(x, y), y, one);
    y = _mm512_fmadd_pd(_mm512_mul_pd(half, y), r, y);
  }
  return y;
}
template <class A>
FRACDEM_INLINE Avx512Double<A> root(const xsimd::batch<double, A>& x) {
  const xsimd::batch<double, A> zero(0.0);
  return xsimd::select(x > zero, x * inv_root_avx512(x), x);
}
template <class A>
FRACDEM_INLINE RootPair<Avx512Double<A>> root_and_inverse(const xsimd::batch<double, A>& d2) {
  const xsimd::batch<double, A> inv = inv_root_avx512(d2);
  return {d2 * inv, inv};
}

}  // namespace FRACDEM_ISA
}  // namespace fracdem::kernels
