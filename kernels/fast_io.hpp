// Loads and stores of whole batches for the kernel loops' fast path (full batches only):
// particle columns through hardware gathers, per-item columns with vector loads and stores.
// Double batches use the columns as they are. Float batches gather and difference positions in
// double, two double halves per float batch, and convert (DESIGN §6: positions differenced in
// double, the rest in float); their results are widened back to the double columns.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <xsimd/xsimd.hpp>

#include "kernels/lanes.hpp"
#include "kernels/views.hpp"

namespace fracdem::kernels {
inline namespace FRACDEM_ISA {

template <class B>
struct FastIo;

template <class A>
struct FastIo<xsimd::batch<double, A>> {
  using B = xsimd::batch<double, A>;
  using I = xsimd::batch<std::int64_t, A>;
  I ii, jj;
  std::size_t k0;
  FastIo(std::span<const std::uint32_t> i, std::span<const std::uint32_t> j, std::size_t k)
      : ii(load_index<A>(i.data() + k)), jj(load_index<A>(j.data() + k)), k0(k) {}
  // xsimd 8.1's batch::gather passes the element type as a second explicit template argument,
  // which rules out the architecture's own double gather and falls back to a lane loop; name
  // the architecture kernel directly.
  B pi(std::span<const double> c) const { return xsimd::kernel::gather<A>(c.data(), ii, A{}); }
  B pj(std::span<const double> c) const { return xsimd::kernel::gather<A>(c.data(), jj, A{}); }
  B diff(std::span<const double> c) const { return pj(c) - pi(c); }
  B diff(std::span<const double> c, std::span<const std::int8_t> shift, double len) const {
    return diff(c) + load_i8_as_double<A>(shift.data() + k0) * B(len);
  }
  B item(std::span<const double> c) const { return B::load_unaligned(c.data() + k0); }
  B item(const StateSpan& c) const { return item(c.d); }  // double state
  B flag(std::span<const std::uint8_t> c) const { return load_u8_as_double<A>(c.data() + k0); }
  static void store_at(const B& v, std::span<double> c, std::size_t k) {
    stream_store<A>(v, c.data() + k);
  }
  static void store_at(const B& v, const StateSpan& c, std::size_t k) { store_at(v, c.d, k); }
  // c[2(k + l)] = a_l, c[2(k + l) + 1] = b_l.
  static void store_ends_at(const B& a, const B& b, std::span<double> c, std::size_t k) {
    store_interleaved<A>(a, b, c.data() + 2 * k);
  }
};

template <class A>
struct FastIo<xsimd::batch<float, A>> {
  using B = xsimd::batch<float, A>;
  using D = xsimd::batch<double, A>;
  using I = xsimd::batch<std::int64_t, A>;
  static constexpr std::size_t H = D::size;  // lanes per double half
  I ii[2], jj[2];
  std::size_t k0;
  FastIo(std::span<const std::uint32_t> i, std::span<const std::uint32_t> j, std::size_t k)
      : ii{load_index<A>(i.data() + k), load_index<A>(i.data() + k + H)},
        jj{load_index<A>(j.data() + k), load_index<A>(j.data() + k + H)},
        k0(k) {}

  static B pack(const D& lo, const D& hi) {
    if constexpr (std::is_same_v<A, xsimd::avx512f>)
      return _mm512_castpd_ps(
          _mm512_insertf64x4(_mm512_castps_pd(_mm512_castps256_ps512(_mm512_cvtpd_ps(lo))),
                             _mm256_castps_pd(_mm512_cvtpd_ps(hi)), 1));
    else
      return _mm256_set_m128(_mm256_cvtpd_ps(hi), _mm256_cvtpd_ps(lo));
  }
  static D low(const B& v) {
    if constexpr (std::is_same_v<A, xsimd::avx512f>)
      return _mm512_cvtps_pd(_mm512_castps512_ps256(v));
    else
      return _mm256_cvtps_pd(_mm256_castps256_ps128(v));
  }
  static D high(const B& v) {
    if constexpr (std::is_same_v<A, xsimd::avx512f>)
      return _mm512_cvtps_pd(_mm256_castpd_ps(_mm512_extractf64x4_pd(_mm512_castps_pd(v), 1)));
    else
      return _mm256_cvtps_pd(_mm256_extractf128_ps(v, 1));
  }
  static D gather(std::span<const double> c, const I& idx) {
    return xsimd::kernel::gather<A>(c.data(), idx, A{});
  }
  B pi(std::span<const double> c) const { return pack(gather(c, ii[0]), gather(c, ii[1])); }
  B pj(std::span<const double> c) const { return pack(gather(c, jj[0]), gather(c, jj[1])); }
  B diff(std::span<const double> c) const {
    return pack(gather(c, jj[0]) - gather(c, ii[0]), gather(c, jj[1]) - gather(c, ii[1]));
  }
  B diff(std::span<const double> c, std::span<const std::int8_t> shift, double len) const {
    const D l(len);
    return pack(
        gather(c, jj[0]) - gather(c, ii[0]) + load_i8_as_double<A>(shift.data() + k0) * l,
        gather(c, jj[1]) - gather(c, ii[1]) + load_i8_as_double<A>(shift.data() + k0 + H) * l);
  }
  B item(std::span<const double> c) const {
    return pack(D::load_unaligned(c.data() + k0), D::load_unaligned(c.data() + k0 + H));
  }
  // Float state is stored as float: one load, one store per batch.
  B item(const StateSpan& c) const { return B::load_unaligned(c.f.data() + k0); }
  B flag(std::span<const std::uint8_t> c) const {
    return pack(load_u8_as_double<A>(c.data() + k0), load_u8_as_double<A>(c.data() + k0 + H));
  }
  static void store_at(const B& v, std::span<double> c, std::size_t k) {
    stream_store<A>(low(v), c.data() + k);
    stream_store<A>(high(v), c.data() + k + H);
  }
  static void store_at(const B& v, const StateSpan& c, std::size_t k) {
    stream_store<A>(v, c.f.data() + k);
  }
  static void store_ends_at(const B& a, const B& b, std::span<double> c, std::size_t k) {
    store_interleaved<A>(low(a), low(b), c.data() + 2 * k);
    store_interleaved<A>(high(a), high(b), c.data() + 2 * k + 2 * H);
  }
};

}  // namespace FRACDEM_ISA
}  // namespace fracdem::kernels
