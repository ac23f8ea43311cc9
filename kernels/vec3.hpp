// A minimal 3-vector over any number type T (double, float, or an xsimd batch), so that one
// force law serves the scalar reference and the SIMD kernels (STYLE.md 1). Data-dependent
// branches are written as select(mask, a, b): xsimd provides it for batches, the shims below
// for scalars.
//
// Everything in the kernel headers lives in the inline namespace FRACDEM_ISA, which each
// instruction-set translation unit sets to its own name before including them: the laws
// instantiated for double in an AVX-512 unit then never stand in for the baseline ones at
// link time (one definition per instruction set).
#pragma once

#include <cmath>
#include <limits>
#include <type_traits>

#ifndef FRACDEM_ISA
#define FRACDEM_ISA isa_baseline
#endif

#include "kernels/fast_math.hpp"

namespace fracdem::kernels {
inline namespace FRACDEM_ISA {

template <class T>
struct Vec3 {
  T x, y, z;
};

template <class T>
inline Vec3<T> operator+(const Vec3<T>& a, const Vec3<T>& b) {
  return {a.x + b.x, a.y + b.y, a.z + b.z};
}
template <class T>
inline Vec3<T> operator-(const Vec3<T>& a, const Vec3<T>& b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
template <class T>
inline Vec3<T> operator-(const Vec3<T>& a) {
  return {-a.x, -a.y, -a.z};
}
template <class T>
inline Vec3<T> operator*(const T& s, const Vec3<T>& a) {
  return {s * a.x, s * a.y, s * a.z};
}
template <class T>
inline T dot(const Vec3<T>& a, const Vec3<T>& b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}
template <class T>
inline Vec3<T> cross(const Vec3<T>& a, const Vec3<T>& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
template <class T>
inline T norm2(const Vec3<T>& a) {
  return dot(a, a);
}

inline double select(bool c, double a, double b) { return c ? a : b; }
inline float select(bool c, float a, float b) { return c ? a : b; }

template <class T>
inline Vec3<T> select(const decltype(T() > T())& c, const Vec3<T>& a, const Vec3<T>& b) {
  return {select(c, a.x, b.x), select(c, a.y, b.y), select(c, a.z, b.z)};
}

template <class T, class = void>
struct real_of {
  using type = T;
};
template <class T>
struct real_of<T, std::void_t<typename T::value_type>> {
  using type = typename T::value_type;
};

// The factor √(m_old2 / m_new2) that gives a vector carried into a new plane its old magnitude
// back, 1 when the remnant's |.|² is zero or subnormal. A subnormal divisor must not reach
// divide(): the AVX-512 refined reciprocal (fast_math.hpp) of a subnormal overflows and its Newton
// step makes NaN where IEEE division is finite. A bond's bending moment decayed to ~1e-154 N m (a
// bonded two-grain fragment flying free after the peak, local damping on) turned NaN there.
template <class T>
FRACDEM_INLINE T restore_magnitude(const T& m_old2, const T& m_new2) {
  using R = typename real_of<T>::type;
  return select(m_new2 > T(std::numeric_limits<R>::min()), root(divide(m_old2, m_new2)), T(1));
}

// Mask type of T (bool for scalars, batch_bool for batches) and its logical and.
template <class T>
using Mask = decltype(T() > T());
template <class M>
inline M mask_and(const M& a, const M& b) {
  return M(a & b);
}

template <class T>
inline T max0(const T& a) {
  return select(a > T(0), a, T(0));
}

}  // namespace FRACDEM_ISA
}  // namespace fracdem::kernels
