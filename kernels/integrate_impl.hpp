// Velocity-Verlet half-kick, drift and local damping loops (DESIGN §3.5, §3.6), written once
// for scalars (B = double) and SIMD batches. Particles are contiguous, columns 64-byte aligned
// and padded, so blocks run whole batches over [begin, end) with end a multiple of W within
// the padded size; padding entries are flagged not free and stay inert.
// Cost per particle: kick ~20 flops, damping ~24, drift 6.
#pragma once

#include <cstddef>
#include <cstdint>

#include "core/particles.hpp"
#include "kernels/integrate_scalar.hpp"
#include "kernels/lanes.hpp"

namespace fracdem::kernels {
inline namespace FRACDEM_ISA {

inline constexpr std::uint32_t k_not_free =
    core::k_fixed | core::k_prescribed_velocity | core::k_padding;

// -alpha |f| sign(v): the damping part of one degree of freedom.
template <class B>
inline B damping_part(const B& alpha, const B& f, const B& v) {
  using std::abs;
  const B zero(0);
  const B m = alpha * abs(f);
  return select(v > zero, -m, select(v < zero, m, zero));
}

// Local damping acts on the total unbalanced force (DESIGN §3.5), gravity included: a grain
// resting under gravity on its contacts then feels no damping, one falling freely is damped.
template <class B>
void damp_block(const DynamicsView& s, cspan damping, const double g[3], const DampingView& d,
                std::size_t begin, std::size_t end) {
  using L = Lanes<B>;
  constexpr std::size_t W = L::W;
  alignas(64) double a_buf[W];
  const bool keep = !d.fx.empty();
  const bool gravity = g[0] != 0.0 || g[1] != 0.0 || g[2] != 0.0;
  const B gb[3] = {B(g[0]), B(g[1]), B(g[2])}, zero(0), one(1);
  for (std::size_t k = begin; k < end; k += W) {
    for (std::size_t l = 0; l < W; ++l)
      a_buf[l] = (s.flags[k + l] & k_not_free) ? 0.0 : damping[s.material[k + l]];
    const B a = L::load(a_buf);
    mspan f[6] = {s.fx, s.fy, s.fz, s.tx, s.ty, s.tz};
    cspan v[6] = {s.vx, s.vy, s.vz, s.wx, s.wy, s.wz};
    mspan out[6] = {d.fx, d.fy, d.fz, d.tx, d.ty, d.tz};
    B mass = zero;
    if (gravity) {
      const B im = L::load(s.inv_mass.data() + k);
      mass = select(im > zero, one / im, zero);  // padding and walls carry no weight
    }
    for (int c = 0; c < 6; ++c) {
      const B fc = L::load(f[c].data() + k);
      const B total = c < 3 && gravity ? fc + mass * gb[c] : fc;
      const B dc = damping_part(a, total, L::load(v[c].data() + k));
      L::store(fc + dc, f[c].data() + k);
      if (keep) L::store(dc, out[c].data() + k);
    }
  }
}

// v += h (F/m + g), w += h T/I for free particles. With track_energy, returns the work of
// gravity and of the damping forces in `d` over this half-kick (exact for a half-kick:
// h F . (v_before + v_after)/2).
template <class B>
KickWork kick_block(const DynamicsView& s, double h, const double g[3], const DampingView& d,
                    bool track_energy, std::size_t begin, std::size_t end) {
  using L = Lanes<B>;
  constexpr std::size_t W = L::W;
  const B hb(h), zero(0);
  const B gb[3] = {B(g[0]), B(g[1]), B(g[2])};
  const bool with_damping = track_energy && !d.fx.empty();
  B w_gravity(0), w_damping(0);
  for (std::size_t k = begin; k < end; k += W) {
    const B free = clear_lanes<B>(s.flags.data() + k, k_not_free);
    const B im = L::load(s.inv_mass.data() + k), ii = L::load(s.inv_inertia.data() + k);
    mspan v[6] = {s.vx, s.vy, s.vz, s.wx, s.wy, s.wz};
    mspan f[6] = {s.fx, s.fy, s.fz, s.tx, s.ty, s.tz};
    mspan dv[6] = {d.fx, d.fy, d.fz, d.tx, d.ty, d.tz};
    for (int c = 0; c < 6; ++c) {
      const B v0 = L::load(v[c].data() + k);
      const B acc = c < 3 ? L::load(f[c].data() + k) * im + gb[c] : L::load(f[c].data() + k) * ii;
      const B v1 = select(free > zero, v0 + hb * acc, v0);
      L::store(v1, v[c].data() + k);
      if (!track_energy) continue;
      const B mean = B(0.5) * (v0 + v1);
      // Work of gravity m g . v h and of the damping force d . v h over this half-kick.
      if (c < 3) w_gravity = w_gravity + select(free > zero, hb / im * gb[c] * mean, zero);
      if (with_damping)
        w_damping = w_damping - select(free > zero, hb * L::load(dv[c].data() + k) * mean, zero);
    }
  }
  alignas(64) double acc[2][W];
  L::store(w_gravity, acc[0]);
  L::store(w_damping, acc[1]);
  KickWork w;
  for (std::size_t l = 0; l < W; ++l) {
    w.gravity += acc[0][l];
    w.damping += acc[1][l];
  }
  return w;
}

// x += dt v for every particle that is not fixed.
template <class B>
void drift_block(mspan x, mspan y, mspan z, cspan vx, cspan vy, cspan vz,
                 std::span<const std::uint32_t> flags, double dt, std::size_t begin,
                 std::size_t end) {
  using L = Lanes<B>;
  constexpr std::size_t W = L::W;
  const B dtb(dt);
  for (std::size_t k = begin; k < end; k += W) {
    const B step = clear_lanes<B>(flags.data() + k, core::k_fixed | core::k_padding) * dtb;
    L::store(L::load(x.data() + k) + step * L::load(vx.data() + k), x.data() + k);
    L::store(L::load(y.data() + k) + step * L::load(vy.data() + k), y.data() + k);
    L::store(L::load(z.data() + k) + step * L::load(vz.data() + k), z.data() + k);
  }
}

}  // namespace FRACDEM_ISA
}  // namespace fracdem::kernels
