// The fixed-order gather (DESIGN §6): each particle sums the per-item outputs of its CSR
// entries in entry order, f -= f_k for side 0 (i), f += f_k for side 1 (j), t += the torque at
// the entry's code. Written once for scalars and SIMD batches: the SIMD variant runs W
// particles side by side, one entry of each per iteration (masked gathers, lanes with fewer
// entries masked out), so every particle still adds its terms in the scalar order and the
// result is bitwise the scalar one. Cost per entry: 7 loads, 6 adds, no branch on the side.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <span>
#include <type_traits>
#include <xsimd/xsimd.hpp>

#include "kernels/lanes.hpp"
#include "kernels/views.hpp"

namespace fracdem::kernels {
inline namespace FRACDEM_ISA {

// One particle, scalar: the reference order of additions.
inline void gather_one(std::span<const std::uint32_t> start, std::span<const std::uint32_t> entry,
                       const ItemOut& items, const ParticleForces& out, bool accumulate,
                       std::size_t q) {
  double f0 = 0, f1 = 0, f2 = 0, t0 = 0, t1 = 0, t2 = 0;
  for (std::uint32_t e = start[q]; e < start[q + 1]; ++e) {
    const std::uint32_t code = entry[e], k = code >> 1;
    const double sign = static_cast<double>(static_cast<int>(code & 1u) * 2 - 1);  // exact ±1
    f0 += sign * items.fx[k];
    f1 += sign * items.fy[k];
    f2 += sign * items.fz[k];
    t0 += items.tx[code];
    t1 += items.ty[code];
    t2 += items.tz[code];
  }
  if (accumulate) {
    f0 += out.fx[q], f1 += out.fy[q], f2 += out.fz[q];
    t0 += out.tx[q], t1 += out.ty[q], t2 += out.tz[q];
  }
  out.fx[q] = f0, out.fy[q] = f1, out.fz[q] = f2;
  out.tx[q] = t0, out.ty[q] = t1, out.tz[q] = t2;
}

// Masked gathers and lane tests for the two SIMD instruction sets (64-bit index lanes).
// Partial specialisations, so that only the translation unit compiled for an instruction set
// instantiates its intrinsics.
template <class A, class = void>
struct GatherOps;

template <class A>
struct GatherOps<A, std::enable_if_t<std::is_same_v<A, xsimd::avx512f>>> {
  using D = __m512d;
  using I = __m512i;
  using M = __mmask8;
  static I index(const std::uint32_t* p) { return load_index<A>(p); }
  static M less(I a, I b) { return _mm512_cmplt_epi64_mask(a, b); }
  static I codes(const std::uint32_t* base, I idx, M m) {
    return _mm512_cvtepu32_epi64(
        _mm512_mask_i64gather_epi32(_mm256_setzero_si256(), m, idx, base, 4));
  }
  static D take(const double* base, I idx, M m) {
    return _mm512_mask_i64gather_pd(_mm512_setzero_pd(), m, idx, base, 8);
  }
  static I half(I c) { return _mm512_srli_epi64(c, 1); }
  static M odd(I c) { return _mm512_test_epi64_mask(c, _mm512_set1_epi64(1)); }
  // v on odd lanes, -v (sign bit flipped, exactly -1 * v) on the others; acc + that on m.
  static D add_signed(D acc, M m, M side, D v) {
    const D neg = _mm512_castsi512_pd(
        _mm512_xor_si512(_mm512_castpd_si512(v), _mm512_set1_epi64(INT64_MIN)));
    return _mm512_mask_add_pd(acc, m, acc, _mm512_mask_blend_pd(side, neg, v));
  }
  static D add(D acc, M m, D v) { return _mm512_mask_add_pd(acc, m, acc, v); }
  static I plus(I a, std::int64_t e) { return _mm512_add_epi64(a, _mm512_set1_epi64(e)); }
};

template <class A>
struct GatherOps<A, std::enable_if_t<std::is_same_v<A, xsimd::avx2>>> {
  using D = __m256d;
  using I = __m256i;
  using M = __m256i;
  static I index(const std::uint32_t* p) { return load_index<A>(p); }
  static M less(I a, I b) { return _mm256_cmpgt_epi64(b, a); }
  static I codes(const std::uint32_t* base, I idx, M m) {
    // The 32-bit gather takes a 32-bit lane mask: the low halves of the 64-bit one.
    const __m128i m32 = _mm256_castsi256_si128(
        _mm256_permutevar8x32_epi32(m, _mm256_setr_epi32(0, 2, 4, 6, 0, 0, 0, 0)));
    return _mm256_cvtepu32_epi64(_mm256_mask_i64gather_epi32(
        _mm_setzero_si128(), reinterpret_cast<const int*>(base), idx, m32, 4));
  }
  static D take(const double* base, I idx, M m) {
    return _mm256_mask_i64gather_pd(_mm256_setzero_pd(), base, idx, _mm256_castsi256_pd(m), 8);
  }
  static I half(I c) { return _mm256_srli_epi64(c, 1); }
  static M odd(I c) {
    const I one = _mm256_set1_epi64x(1);
    return _mm256_cmpeq_epi64(_mm256_and_si256(c, one), one);
  }
  static D add_signed(D acc, M m, M side, D v) {
    const D neg = _mm256_xor_pd(v, _mm256_set1_pd(-0.0));
    return add(acc, m, _mm256_blendv_pd(neg, v, _mm256_castsi256_pd(side)));
  }
  static D add(D acc, M m, D v) {
    return _mm256_blendv_pd(acc, _mm256_add_pd(acc, v), _mm256_castsi256_pd(m));
  }
  static I plus(I a, std::int64_t e) { return _mm256_add_epi64(a, _mm256_set1_epi64x(e)); }
};

// Particles [begin, end). B = double: the scalar reference; B = xsimd::batch<double, A>: W
// particles at a time, the remainder through gather_one.
template <class B>
void gather_block(std::span<const std::uint32_t> start, std::span<const std::uint32_t> entry,
                  const ItemOut& items, const ParticleForces& out, bool accumulate,
                  std::size_t begin, std::size_t end) {
  std::size_t q = begin;
  if constexpr (Lanes<B>::W > 1) {
    using A = typename B::arch_type;
    using Op = GatherOps<A>;
    constexpr std::size_t W = Lanes<B>::W;
    const double* fcol[3] = {items.fx.data(), items.fy.data(), items.fz.data()};
    const double* tcol[3] = {items.tx.data(), items.ty.data(), items.tz.data()};
    double* fout[3] = {out.fx.data(), out.fy.data(), out.fz.data()};
    double* tout[3] = {out.tx.data(), out.ty.data(), out.tz.data()};
    for (; q + W <= end; q += W) {
      const typename Op::I first = Op::index(start.data() + q), last = Op::index(start.data() + q + 1);
      std::uint32_t most = 0;
      for (std::size_t l = 0; l < W; ++l) most = std::max(most, start[q + l + 1] - start[q + l]);
      typename Op::D f[3], t[3];
      for (int c = 0; c < 3; ++c) f[c] = t[c] = B(0);
      for (std::uint32_t e = 0; e < most; ++e) {
        const typename Op::I at = Op::plus(first, e);
        const typename Op::M m = Op::less(at, last);
        const typename Op::I code = Op::codes(entry.data(), at, m), k = Op::half(code);
        const typename Op::M side = Op::odd(code);
        for (int c = 0; c < 3; ++c) f[c] = Op::add_signed(f[c], m, side, Op::take(fcol[c], k, m));
        for (int c = 0; c < 3; ++c) t[c] = Op::add(t[c], m, Op::take(tcol[c], code, m));
      }
      for (int c = 0; c < 3; ++c) {
        B fc(f[c]), tc(t[c]);
        if (accumulate) {
          fc = fc + B::load_unaligned(fout[c] + q);
          tc = tc + B::load_unaligned(tout[c] + q);
        }
        fc.store_unaligned(fout[c] + q);
        tc.store_unaligned(tout[c] + q);
      }
    }
  }
  for (; q < end; ++q) gather_one(start, entry, items, out, accumulate, q);
}

}  // namespace FRACDEM_ISA
}  // namespace fracdem::kernels
