// Loads and stores of whole batches for the kernel loops' fast path (full batches only):
// particle columns through hardware gathers, per-item columns with vector loads and stores.
// Double batches use the columns as they are. Float batches gather and difference positions in
// double, two double halves per float batch, and convert (DESIGN §6: positions differenced in
// double, the rest in float); their results are widened back to the double columns.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <type_traits>
#include <xsimd/xsimd.hpp>

#include "kernels/lanes.hpp"
#include "kernels/views.hpp"

namespace fracdem::kernels {
inline namespace FRACDEM_ISA {

// SortedI: the list is sorted by i (the contact pair list). On AVX-512 a batch whose i ends lie
// close together (near_ok) may then load them through SortedEnds (below), for the whole batch
// (the Near = true loads); contact_block decides what the other batches take. Both ways load
// the same values.
template <class B, bool SortedI = false>
struct FastIo;

struct NoEnds {};

// The i ends of a batch from a list sorted by i (~3 pairs a particle): in nearly every batch its
// 8 ends lie within 8 consecutive particles, and then one contiguous load and a lane permute
// give what the hardware gather would, in two instructions instead of one that costs ~16
// cycles of throughput (8-wide vgatherqpd on Zen 5, measured in L1 with any index pattern).
// Batches whose ends spread wider, or whose window would pass the columns' end, are not near.
// AVX-512 only: on AVX2 (4-wide gathers, a permute through 32-bit lanes) it measured slower.
// The bond list, sorted by its lower end with bonds that keep their orientation, took its lower
// ends this way and selected per lane: no faster on either (README Step 8).
#if defined(__AVX512F__)
struct SortedEnds {
  std::size_t base = 0;
  __m512i rel;  // lane l takes window element rel_l
  bool local = false;
  SortedEnds() = default;
  SortedEnds(__m512i idx, std::uint32_t first) : base(first) {
    rel = _mm512_sub_epi64(idx, _mm512_set1_epi64(static_cast<long long>(first)));
    local = _mm512_cmplt_epu64_mask(rel, _mm512_set1_epi64(8)) == 0xff;
  }
  // Whether the window fits columns of n elements and holds every end.
  bool ok(std::size_t n) const { return local && base + 8 <= n; }
  __m512d load(std::span<const double> c) const {
    return _mm512_permutexvar_pd(rel, _mm512_loadu_pd(c.data() + base));
  }
};
#else
struct SortedEnds {};                                           // AVX-512 units only
#endif

// The i ends of one double batch of items: near (SortedEnds) or gathered.
template <class A, bool SortedI>
struct NearEnds {
  using D = xsimd::batch<double, A>;
  using I = xsimd::batch<std::int64_t, A>;
#if defined(__AVX512F__)
  static constexpr bool k_near = SortedI && std::is_same_v<A, xsimd::avx512f>;
#else
  static constexpr bool k_near = SortedI && std::is_void_v<A>;  // false, but dependent
#endif
  [[no_unique_address]] std::conditional_t<k_near, SortedEnds, NoEnds> near;
  NearEnds(const I& ii, const std::uint32_t* i) {
    if constexpr (k_near) near = SortedEnds(ii, i[0]);
  }
  bool ok(std::size_t n) const {
    if constexpr (k_near)
      return near.ok(n);
    else
      return false;
  }
  template <bool Near>
  D get(std::span<const double> c, const I& ii) const {
    if constexpr (Near && k_near)
      return near.load(c);
    else
      return gather(c, ii);
  }
  // xsimd 8.1's batch::gather passes the element type as a second explicit template argument,
  // which rules out the architecture's own double gather and falls back to a lane loop; name
  // the architecture kernel directly.
  static D gather(std::span<const double> c, const I& idx) {
    return xsimd::kernel::gather<A>(c.data(), idx, A{});
  }
};

template <class A, bool SortedI>
struct FastIo<xsimd::batch<double, A>, SortedI> {
  using B = xsimd::batch<double, A>;
  using I = xsimd::batch<std::int64_t, A>;
  I ii, jj;
  std::size_t k0;
  NearEnds<A, SortedI> near;
  static constexpr bool k_near = NearEnds<A, SortedI>::k_near;
  FastIo(std::span<const std::uint32_t> i, std::span<const std::uint32_t> j, std::size_t k)
      : ii(load_index<A>(i.data() + k)),
        jj(load_index<A>(j.data() + k)),
        k0(k),
        near(ii, i.data() + k) {}
  // Whether the batch may take the Near loads from particle columns of n elements.
  bool near_ok(std::size_t n) const { return near.ok(n); }
  template <bool Near = false>
  B pi(std::span<const double> c) const {
    return near.template get<Near>(c, ii);
  }
  B pj(std::span<const double> c) const { return NearEnds<A, SortedI>::gather(c, jj); }
  template <bool Near = false>
  B diff(std::span<const double> c) const {
    return pj(c) - pi<Near>(c);
  }
  template <bool Near = false>
  B diff(std::span<const double> c, std::span<const std::int8_t> shift, double len) const {
    return diff<Near>(c) + load_i8_as_double<A>(shift.data() + k0) * B(len);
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

template <class A, bool SortedI>
struct FastIo<xsimd::batch<float, A>, SortedI> {
  using B = xsimd::batch<float, A>;
  using D = xsimd::batch<double, A>;
  using I = xsimd::batch<std::int64_t, A>;
  static constexpr std::size_t H = D::size;  // lanes per double half
  I ii[2], jj[2];
  std::size_t k0;
  NearEnds<A, SortedI> near[2];  // the two double halves
  static constexpr bool k_near = NearEnds<A, SortedI>::k_near;
  FastIo(std::span<const std::uint32_t> i, std::span<const std::uint32_t> j, std::size_t k)
      : ii{load_index<A>(i.data() + k), load_index<A>(i.data() + k + H)},
        jj{load_index<A>(j.data() + k), load_index<A>(j.data() + k + H)},
        k0(k),
        near{{ii[0], i.data() + k}, {ii[1], i.data() + k + H}} {}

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
    return NearEnds<A, SortedI>::gather(c, idx);
  }
  bool near_ok(std::size_t n) const { return near[0].ok(n) && near[1].ok(n); }
  // Double half h of the i and j ends.
  template <bool Near>
  D half_i(std::span<const double> c, int h) const {
    return near[h].template get<Near>(c, ii[h]);
  }
  D half_j(std::span<const double> c, int h) const { return gather(c, jj[h]); }
  template <bool Near = false>
  B pi(std::span<const double> c) const {
    return pack(half_i<Near>(c, 0), half_i<Near>(c, 1));
  }
  B pj(std::span<const double> c) const { return pack(half_j(c, 0), half_j(c, 1)); }
  template <bool Near = false>
  B diff(std::span<const double> c) const {
    return pack(half_j(c, 0) - half_i<Near>(c, 0), half_j(c, 1) - half_i<Near>(c, 1));
  }
  template <bool Near = false>
  B diff(std::span<const double> c, std::span<const std::int8_t> shift, double len) const {
    const D l(len);
    return pack(
        half_j(c, 0) - half_i<Near>(c, 0) + load_i8_as_double<A>(shift.data() + k0) * l,
        half_j(c, 1) - half_i<Near>(c, 1) + load_i8_as_double<A>(shift.data() + k0 + H) * l);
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
