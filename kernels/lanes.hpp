// Lane access for the kernel loops: the same loop body runs on one scalar (W = 1) or on an
// xsimd batch (W lanes), staging gathered values through aligned buffers.
#pragma once

#include <immintrin.h>

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>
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

// Widening loads straight into registers. Building an index batch through memory (eight
// 4-byte stores, one 64-byte load) defeats store-to-load forwarding and stalls for ~20 cycles
// per batch; these convert in registers instead. Defined for the two x86 instruction sets the
// kernels are compiled for; only the matching translation unit instantiates each.
template <class A>
inline xsimd::batch<std::int64_t, A> load_index(const std::uint32_t* p) {
  if constexpr (std::is_same_v<A, xsimd::avx512f>)
    return _mm512_cvtepu32_epi64(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)));
  else
    return _mm256_cvtepu32_epi64(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
}

template <class A>
inline xsimd::batch<double, A> load_i8_as_double(const std::int8_t* p) {
  if constexpr (std::is_same_v<A, xsimd::avx512f>)
    return _mm512_cvtepi32_pd(
        _mm256_cvtepi8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p))));
  else
    return _mm256_cvtepi32_pd(
        _mm_cvtepi8_epi32(_mm_cvtsi32_si128(*reinterpret_cast<const int*>(p))));
}

template <class A>
inline xsimd::batch<double, A> load_u8_as_double(const std::uint8_t* p) {
  if constexpr (std::is_same_v<A, xsimd::avx512f>)
    return _mm512_cvtepi32_pd(
        _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p))));
  else
    return _mm256_cvtepi32_pd(
        _mm_cvtepu8_epi32(_mm_cvtsi32_si128(*reinterpret_cast<const int*>(p))));
}

// Stores a batch of doubles that this pass will not read again: the force kernels' item
// outputs and updated histories, written once per step and read by the next pass or the next
// step, long after they left the cache. Non-temporal where the address is aligned, so that a
// line is written without first being read in (measured: the contact kernel ~35 % faster on
// the 100k-sphere scene); a kernel that streams issues an sfence before it returns, so other
// threads see the data.
// Only whole-line (AVX-512) stores stream: AVX2's half-line stores leave partly written lines
// in the few write-combining buffers, which then flush as partial writes (measured: the AVX2
// bond kernel 4x slower).
template <class A>
inline void stream_store(const xsimd::batch<double, A>& v, double* p) {
  if constexpr (std::is_same_v<A, xsimd::avx512f>) {
    if (reinterpret_cast<std::uintptr_t>(p) % 64 == 0) return _mm512_stream_pd(p, v);
  }
  v.store_unaligned(p);
}

// The same for a float batch (16 floats: one line on AVX-512; AVX2's half lines are stored).
template <class A>
inline void stream_store(const xsimd::batch<float, A>& v, float* p) {
  if constexpr (std::is_same_v<A, xsimd::avx512f>) {
    if (reinterpret_cast<std::uintptr_t>(p) % 64 == 0) return _mm512_stream_ps(p, v);
  }
  v.store_unaligned(p);
}

// p[2l] = a_l, p[2l + 1] = b_l for the W lanes (two streamed stores). xsimd 8.1's zip_lo /
// zip_hi interleave within 128-bit lanes only, so the permutes are written out.
template <class A>
inline void store_interleaved(const xsimd::batch<double, A>& a, const xsimd::batch<double, A>& b,
                              double* p) {
  if constexpr (std::is_same_v<A, xsimd::avx512f>) {
    const __m512i lo = _mm512_setr_epi64(0, 8, 1, 9, 2, 10, 3, 11);
    const __m512i hi = _mm512_setr_epi64(4, 12, 5, 13, 6, 14, 7, 15);
    stream_store<A>(_mm512_permutex2var_pd(a, lo, b), p);
    stream_store<A>(_mm512_permutex2var_pd(a, hi, b), p + 8);
  } else {
    const __m256d u = _mm256_unpacklo_pd(a, b), v = _mm256_unpackhi_pd(a, b);  // a0 b0 a2 b2
    stream_store<A>(_mm256_permute2f128_pd(u, v, 0x20), p);
    stream_store<A>(_mm256_permute2f128_pd(u, v, 0x31), p + 4);
  }
}

// 1 where (flags & bits) == 0, else 0, for the particles [k, k + W).
template <class B>
inline B clear_lanes(const std::uint32_t* flags, std::uint32_t bits) {
  if constexpr (Lanes<B>::W == 1) {
    return (flags[0] & bits) ? B(0) : B(1);
  } else if constexpr (std::is_same_v<typename B::arch_type, xsimd::avx512f>) {
    const __m256i f = _mm256_and_si256(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(flags)),
                                       _mm256_set1_epi32(static_cast<int>(bits)));
    // cmpeq gives -1 where clear; converted and negated that is 1.0.
    return -B(_mm512_cvtepi32_pd(_mm256_cmpeq_epi32(f, _mm256_setzero_si256())));
  } else {
    const __m128i f = _mm_and_si128(_mm_loadu_si128(reinterpret_cast<const __m128i*>(flags)),
                                    _mm_set1_epi32(static_cast<int>(bits)));
    return -B(_mm256_cvtepi32_pd(_mm_cmpeq_epi32(f, _mm_setzero_si128())));
  }
}

}  // namespace FRACDEM_ISA
}  // namespace fracdem::kernels
