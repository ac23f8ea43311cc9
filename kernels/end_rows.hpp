// What one batch of items adds at its ends, lane by lane, as rows of eight doubles: the i-end
// row {-f, m_i, 0, 0} and the j-end row {f, m_j, 0, 0} of every lane. The SIMD scatter
// (forces_impl.hpp) adds a row to a particle's sums with one 8-wide add instead of six scalar
// ones. On AVX-512 the rows come from an 8 x 8 transpose in registers (float batches widened
// to double first, exactly); elsewhere lane by lane through memory. Either way every value is
// the lane's own, negated or widened exactly, so the sums are those of the scalar twin.
#pragma once

#include <immintrin.h>

#include <cstddef>
#include <new>
#include <type_traits>
#include <xsimd/xsimd.hpp>

#include "kernels/dual.hpp"
#include "kernels/lanes.hpp"
#include "kernels/vec3.hpp"

namespace fracdem::kernels {
inline namespace FRACDEM_ISA {

// The sums of the particles a SIMD block owns, 8 doubles a particle (force, moment, two
// unused), one buffer per thread and instruction set, grown to the largest block it served.
inline double* block_rows(std::size_t particles) {
  struct Buffer {
    double* p = nullptr;
    std::size_t n = 0;
    ~Buffer() { ::operator delete[](p, std::align_val_t{64}); }
  };
  static thread_local Buffer buf;
  if (buf.n < particles) {
    ::operator delete[](buf.p, std::align_val_t{64});
    buf.p = static_cast<double*>(
        ::operator new[](particles * 8 * sizeof(double), std::align_val_t{64}));
    buf.n = particles;
  }
  return buf.p;
}

// o[l] lane c = r[c] lane l: the 8 x 8 transpose (a template so that only the AVX-512 unit
// compiles it).
template <class = void>
inline void transpose8(const __m512d (&r)[8], __m512d (&o)[8]) {
  __m512d t[8], u[8];
  for (int k = 0; k < 4; ++k) {
    t[2 * k] = _mm512_unpacklo_pd(r[2 * k], r[2 * k + 1]);
    t[2 * k + 1] = _mm512_unpackhi_pd(r[2 * k], r[2 * k + 1]);
  }
  // 128-bit pairs: u0 holds lanes 0 and 4, u1 lanes 2 and 6, u2 lanes 1 and 5, u3 lanes 3 and 7
  // of rows 0-3; u4 .. u7 the same of rows 4-7.
  for (int q = 0; q < 2; ++q) {
    for (int p = 0; p < 2; ++p) {
      const int m = 4 * q + p;  // t[m] with t[m + 2]
      u[4 * q + 2 * p] = _mm512_shuffle_f64x2(t[m], t[m + 2], 0x88);
      u[4 * q + 2 * p + 1] = _mm512_shuffle_f64x2(t[m], t[m + 2], 0xDD);
    }
  }
  // Output lanes l and l + 4 come from the pair that holds them.
  constexpr int from[4] = {0, 2, 1, 3};
  for (int l = 0; l < 4; ++l) {
    o[l] = _mm512_shuffle_f64x2(u[from[l]], u[from[l] + 4], 0x88);
    o[l + 4] = _mm512_shuffle_f64x2(u[from[l]], u[from[l] + 4], 0xDD);
  }
}

// Rows [8 l, 8 l + 8) of `out` = lane l of (r0 .. r5, 0, 0), for the 8 lanes of the r.
template <class = void>
inline void transpose_rows(__m512d r0, __m512d r1, __m512d r2, __m512d r3, __m512d r4, __m512d r5,
                           double* out) {
  const __m512d zero = _mm512_setzero_pd();
  const __m512d r[8] = {r0, r1, r2, r3, r4, r5, zero, zero};
  __m512d o[8];
  transpose8(r, o);
  for (int l = 0; l < 8; ++l) _mm512_store_pd(out + 8 * l, o[l]);
}

// A batch as 8-lane double halves, in lane order.
template <class B>
struct DoubleHalves {
  static constexpr bool k_avx512 = false;
};
template <class A>
struct DoubleHalves<xsimd::batch<double, A>> {
  static constexpr bool k_avx512 = std::is_same_v<A, xsimd::avx512f>;
  static constexpr std::size_t n = 1;
  static __m512d get(const xsimd::batch<double, A>& v, std::size_t) { return v; }
};
template <class A>
struct DoubleHalves<xsimd::batch<float, A>> {
  static constexpr bool k_avx512 = std::is_same_v<A, xsimd::avx512f>;
  static constexpr std::size_t n = 2;
  static __m512d get(const xsimd::batch<float, A>& v, std::size_t h) {
    using F = FastIo<xsimd::batch<float, A>>;  // its exact float-to-double halves
    return h == 0 ? F::low(v) : F::high(v);
  }
};
template <class B>
struct DoubleHalves<Dual<B>> {
  static constexpr bool k_avx512 = DoubleHalves<B>::k_avx512;
  static constexpr std::size_t n = 2 * DoubleHalves<B>::n;
  static __m512d get(const Dual<B>& v, std::size_t h) {
    constexpr std::size_t m = DoubleHalves<B>::n;
    return h < m ? DoubleHalves<B>::get(v.a, h) : DoubleHalves<B>::get(v.b, h - m);
  }
};

// s[0..8) = a[0..8) + b[0..8): one 8-wide add on AVX-512 (the same IEEE adds as eight scalar
// ones). Rows are 64-byte aligned.
template <class B>
FRACDEM_INLINE void add_row_to(double* s, const double* a, const double* b) {
  if constexpr (DoubleHalves<B>::k_avx512) {
    _mm512_store_pd(s, _mm512_add_pd(_mm512_load_pd(a), _mm512_load_pd(b)));
  } else {
    for (int c = 0; c < 8; ++c) s[c] = a[c] + b[c];
  }
}

// ri[8 l ..] = {-f, mi, 0, 0} and rj[8 l ..] = {f, mj, 0, 0} of every lane l of the batch.
template <class B>
FRACDEM_INLINE void end_rows(const Vec3<B>& f, const Vec3<B>& mi, const Vec3<B>& mj, double* ri,
                             double* rj) {
  using L = Lanes<B>;
  using H = DoubleHalves<B>;
  if constexpr (H::k_avx512) {
    const __m512d sign = _mm512_set1_pd(-0.0);
    for (std::size_t h = 0; h < H::n; ++h) {
      const __m512d fx = H::get(f.x, h), fy = H::get(f.y, h), fz = H::get(f.z, h);
      transpose_rows(_mm512_xor_pd(fx, sign), _mm512_xor_pd(fy, sign), _mm512_xor_pd(fz, sign),
                     H::get(mi.x, h), H::get(mi.y, h), H::get(mi.z, h), ri + 64 * h);
      transpose_rows(fx, fy, fz, H::get(mj.x, h), H::get(mj.y, h), H::get(mj.z, h), rj + 64 * h);
    }
  } else {
    using Real = typename L::Real;
    alignas(64) Real b[9][L::W];
    const B* v[9] = {&f.x, &f.y, &f.z, &mi.x, &mi.y, &mi.z, &mj.x, &mj.y, &mj.z};
    for (int c = 0; c < 9; ++c) L::store(*v[c], b[c]);
    for (std::size_t l = 0; l < L::W; ++l) {
      double* a = ri + 8 * l;
      double* c = rj + 8 * l;
      for (int k = 0; k < 3; ++k) {
        a[k] = -static_cast<double>(b[k][l]);
        c[k] = static_cast<double>(b[k][l]);
        a[3 + k] = static_cast<double>(b[3 + k][l]);
        c[3 + k] = static_cast<double>(b[6 + k][l]);
      }
      a[6] = a[7] = c[6] = c[7] = 0;
    }
  }
}

}  // namespace FRACDEM_ISA
}  // namespace fracdem::kernels
