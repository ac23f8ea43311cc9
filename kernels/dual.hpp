// Two SIMD batches that a force law treats as one number type, so that every operation is
// issued for both halves back to back. The contact and bond laws are long dependency chains
// (distance, normal, relative velocity, rotated history, cap, torques) with roots and
// quotients on the way: one batch at a time leaves most of the core waiting on latency, and
// the loop body is too long for the out-of-order window to reach the next batch. Two
// independent chains interleaved fill those gaps. Lane l of a Dual is lane l of `a` for
// l < W and lane l - W of `b` otherwise: items k0 .. k0 + 2W - 1 in order.
#pragma once

#include <cstddef>
#include <span>
#include <type_traits>

#include "kernels/fast_io.hpp"
#include "kernels/lanes.hpp"
#include "kernels/vec3.hpp"

namespace fracdem::kernels {
inline namespace FRACDEM_ISA {

template <class M>
struct DualMask {
  M a, b;
};
template <class M>
inline DualMask<M> operator&(const DualMask<M>& x, const DualMask<M>& y) {
  return {M(x.a & y.a), M(x.b & y.b)};
}
template <class M>
inline DualMask<M> operator!(const DualMask<M>& x) {
  return {M(!x.a), M(!x.b)};
}

template <class B>
struct Dual {
  using value_type = typename B::value_type;
  B a, b;
  Dual() = default;
  Dual(const B& x, const B& y) : a(x), b(y) {}
  template <class S, class = std::enable_if_t<std::is_arithmetic_v<S>>>
  Dual(S s) : a(typename B::value_type(s)), b(typename B::value_type(s)) {}  // NOLINT
};

#define FRACDEM_DUAL_BINARY(op)                             \
  template <class B>                                        \
  Dual<B> operator op(const Dual<B>& x, const Dual<B>& y) { \
    return {x.a op y.a, x.b op y.b};                        \
  }
FRACDEM_DUAL_BINARY(+)
FRACDEM_DUAL_BINARY(-)
FRACDEM_DUAL_BINARY(*)
FRACDEM_DUAL_BINARY(/)
#undef FRACDEM_DUAL_BINARY

#define FRACDEM_DUAL_COMPARE(op)                                   \
  template <class B>                                               \
  inline auto operator op(const Dual<B>& x, const Dual<B>& y) {    \
    return DualMask<decltype(x.a op y.a)>{x.a op y.a, x.b op y.b}; \
  }
FRACDEM_DUAL_COMPARE(<)
FRACDEM_DUAL_COMPARE(>)
FRACDEM_DUAL_COMPARE(<=)
FRACDEM_DUAL_COMPARE(>=)
#undef FRACDEM_DUAL_COMPARE

template <class B>
inline Dual<B> operator-(const Dual<B>& x) {
  return {-x.a, -x.b};
}
template <class B, class M>
inline Dual<B> select(const DualMask<M>& c, const Dual<B>& x, const Dual<B>& y) {
  using xsimd::select;
  return {select(c.a, x.a, y.a), select(c.b, x.b, y.b)};
}
template <class B>
inline Dual<B> abs(const Dual<B>& x) {
  using xsimd::abs;
  return {abs(x.a), abs(x.b)};
}
// The quotients and roots of fast_math.hpp, half by half (refined estimates on AVX-512).
template <class B>
FRACDEM_INLINE Dual<B> recip(const Dual<B>& x) {
  return {recip(x.a), recip(x.b)};
}
template <class B>
FRACDEM_INLINE Dual<B> divide(const Dual<B>& x, const Dual<B>& y) {
  return {divide(x.a, y.a), divide(x.b, y.b)};
}
template <class B>
FRACDEM_INLINE Dual<B> root(const Dual<B>& x) {
  return {root(x.a), root(x.b)};
}
template <class B>
FRACDEM_INLINE RootPair<Dual<B>> root_and_inverse(const Dual<B>& d2) {
  const auto a = root_and_inverse(d2.a), b = root_and_inverse(d2.b);
  return {{a.d, b.d}, {a.inv_d, b.inv_d}};
}

template <class B>
struct Lanes<Dual<B>> {
  using Real = typename Lanes<B>::Real;
  static constexpr std::size_t H = Lanes<B>::W;
  static constexpr std::size_t W = 2 * H;
  static Dual<B> load(const Real* p) { return {Lanes<B>::load(p), Lanes<B>::load(p + H)}; }
  static void store(const Dual<B>& v, Real* p) {
    Lanes<B>::store(v.a, p);
    Lanes<B>::store(v.b, p + H);
  }
};

template <class B, bool SortedI>
struct FastIo<Dual<B>, SortedI> {
  static constexpr std::size_t H = Lanes<B>::W;
  FastIo<B, SortedI> lo, hi;
  static constexpr bool k_near = FastIo<B, SortedI>::k_near;
  FastIo(std::span<const std::uint32_t> i, std::span<const std::uint32_t> j, std::size_t k)
      : lo(i, j, k), hi(i, j, k + H) {}
  bool near_ok(std::size_t n) const { return lo.near_ok(n) && hi.near_ok(n); }
  template <bool Near = false>
  Dual<B> pi(std::span<const double> c) const {
    return {lo.template pi<Near>(c), hi.template pi<Near>(c)};
  }
  Dual<B> pj(std::span<const double> c) const { return {lo.pj(c), hi.pj(c)}; }
  template <bool Near = false>
  Dual<B> diff(std::span<const double> c) const {
    return {lo.template diff<Near>(c), hi.template diff<Near>(c)};
  }
  template <bool Near = false>
  Dual<B> diff(std::span<const double> c, std::span<const std::int8_t> shift, double len) const {
    return {lo.template diff<Near>(c, shift, len), hi.template diff<Near>(c, shift, len)};
  }
  Dual<B> item(std::span<const double> c) const { return {lo.item(c), hi.item(c)}; }
  Dual<B> item(const StateSpan& c) const { return {lo.item(c), hi.item(c)}; }
  Dual<B> flag(std::span<const std::uint8_t> c) const { return {lo.flag(c), hi.flag(c)}; }
  static void store_at(const Dual<B>& v, std::span<double> c, std::size_t k) {
    FastIo<B>::store_at(v.a, c, k);
    FastIo<B>::store_at(v.b, c, k + H);
  }
  static void store_at(const Dual<B>& v, const StateSpan& c, std::size_t k) {
    FastIo<B>::store_at(v.a, c, k);
    FastIo<B>::store_at(v.b, c, k + H);
  }
  static void store_ends_at(const Dual<B>& x, const Dual<B>& y, std::span<double> c,
                            std::size_t k) {
    FastIo<B>::store_ends_at(x.a, y.a, c, k);
    FastIo<B>::store_ends_at(x.b, y.b, c, k + H);
  }
};

}  // namespace FRACDEM_ISA
}  // namespace fracdem::kernels
