// Velocity-Verlet half-kick, drift and local damping loops (DESIGN §3.5, §3.6), written once
// for scalars (B = double) and SIMD batches. Particles are contiguous, columns 64-byte aligned
// and padded, so blocks run whole batches over [begin, end) with end a multiple of W within
// the padded size; padding entries are flagged not free and stay inert. Every loop is a
// template on Rotation: without it (a scene that stores no spin or torque columns) only the
// three translational degrees of freedom are read and moved.
// Cost per particle: kick ~20 flops, damping ~24, drift 6 (about half the kick and damping
// without rotation).
#pragma once

#include <cstddef>
#include <cstdint>

#include "core/model/particles.hpp"
#include "kernels/integrate_scalar.hpp"
#include "kernels/lanes.hpp"

namespace fracdem::kernels {
inline namespace FRACDEM_ISA {

inline constexpr std::uint32_t k_not_free =
    core::k_fixed | core::k_prescribed_velocity | core::k_padding;

// Degrees of freedom per particle: v (then w with Rotation), in the order f, t of the views.
template <bool Rotation>
inline constexpr int k_dofs = Rotation ? 6 : 3;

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
// One batch of particles [k, k + W); the removed part goes to `d` when it has columns.
template <class B, bool Rotation>
FRACDEM_INLINE void damp_batch(const DynamicsView& s, cspan damping, const double g[3],
                               const DampingView& d, std::size_t k) {
  using L = Lanes<B>;
  constexpr std::size_t W = L::W;
  alignas(64) double a_buf[W];
  const bool keep = !d.fx.empty();
  const bool gravity = g[0] != 0.0 || g[1] != 0.0 || g[2] != 0.0;
  const B gb[3] = {B(g[0]), B(g[1]), B(g[2])}, zero(0), one(1);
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
  for (int c = 0; c < k_dofs<Rotation>; ++c) {
    const B fc = L::load(f[c].data() + k);
    const B total = c < 3 && gravity ? fc + mass * gb[c] : fc;
    const B dc = damping_part(a, total, L::load(v[c].data() + k));
    L::store(fc + dc, f[c].data() + k);
    if (keep) L::store(dc, out[c].data() + k);
  }
}

// Work of gravity and of the damping forces over a half-kick, summed per lane.
template <class B>
struct KickSums {
  B gravity = B(0), damping = B(0);
  KickWork total() const {
    alignas(64) double acc[2][Lanes<B>::W];
    Lanes<B>::store(gravity, acc[0]);
    Lanes<B>::store(damping, acc[1]);
    KickWork w;
    for (std::size_t l = 0; l < Lanes<B>::W; ++l) {
      w.gravity += acc[0][l];
      w.damping += acc[1][l];
    }
    return w;
  }
};

// v += h (F/m + g), w += h T/I for the free particles of one batch. With track_energy, adds
// the work of gravity and of the damping forces in `d` over this half-kick (exact for a
// half-kick: h F . (v_before + v_after)/2).
template <class B, bool Rotation>
FRACDEM_INLINE void kick_batch(const DynamicsView& s, double h, const double g[3],
                               const DampingView& d, bool track_energy, std::size_t k,
                               KickSums<B>& sums) {
  using L = Lanes<B>;
  const B hb(h), zero(0);
  const B gb[3] = {B(g[0]), B(g[1]), B(g[2])};
  const bool with_damping = track_energy && !d.fx.empty();
  const B free = clear_lanes<B>(s.flags.data() + k, k_not_free);
  const B im = L::load(s.inv_mass.data() + k);
  B ii = zero;
  if constexpr (Rotation) ii = L::load(s.inv_inertia.data() + k);
  mspan v[6] = {s.vx, s.vy, s.vz, s.wx, s.wy, s.wz};
  mspan f[6] = {s.fx, s.fy, s.fz, s.tx, s.ty, s.tz};
  mspan dv[6] = {d.fx, d.fy, d.fz, d.tx, d.ty, d.tz};
  for (int c = 0; c < k_dofs<Rotation>; ++c) {
    const B v0 = L::load(v[c].data() + k);
    const B acc = c < 3 ? L::load(f[c].data() + k) * im + gb[c] : L::load(f[c].data() + k) * ii;
    const B v1 = select(free > zero, v0 + hb * acc, v0);
    L::store(v1, v[c].data() + k);
    if (!track_energy) continue;
    const B mean = B(0.5) * (v0 + v1);
    // Work of gravity m g . v h and of the damping force d . v h over this half-kick.
    if (c < 3) sums.gravity = sums.gravity + select(free > zero, hb / im * gb[c] * mean, zero);
    if (with_damping)
      sums.damping =
          sums.damping - select(free > zero, hb * L::load(dv[c].data() + k) * mean, zero);
  }
}

// x += dt v for every particle of one batch that is not fixed.
template <class B>
FRACDEM_INLINE void drift_batch(mspan x, mspan y, mspan z, cspan vx, cspan vy, cspan vz,
                                std::span<const std::uint32_t> flags, double dt, std::size_t k) {
  using L = Lanes<B>;
  const B step = clear_lanes<B>(flags.data() + k, core::k_fixed | core::k_padding) * B(dt);
  L::store(L::load(x.data() + k) + step * L::load(vx.data() + k), x.data() + k);
  L::store(L::load(y.data() + k) + step * L::load(vy.data() + k), y.data() + k);
  L::store(L::load(z.data() + k) + step * L::load(vz.data() + k), z.data() + k);
}

// Non-zero when a particle of [k, k + W) below n moved more than sqrt(limit2) from (x0, y0, z0),
// the positions of the last neighbour build (NaN counts as moved: the rebuild reports it).
template <class B>
FRACDEM_INLINE std::size_t count_moved(const DriftView& m, std::size_t k) {
  using L = Lanes<B>;
  constexpr std::size_t W = L::W;
  if (k >= m.n) return 0;
  if (k + W <= m.n) {
    const B dx = L::load(m.x.data() + k) - L::load(m.x0.data() + k);
    const B dy = L::load(m.y.data() + k) - L::load(m.y0.data() + k);
    const B dz = L::load(m.z.data() + k) - L::load(m.z0.data() + k);
    const B d2 = dx * dx + dy * dy + dz * dz;
    if constexpr (W == 1)
      return d2 <= m.limit2 ? 0 : 1;
    else
      return xsimd::all(d2 <= B(m.limit2)) ? 0 : 1;  // one for the batch: a rebuild is due
  }
  std::size_t moved = 0;
  for (std::size_t q = k; q < m.n; ++q) {
    const double dx = m.x[q] - m.x0[q], dy = m.y[q] - m.y0[q], dz = m.z[q] - m.z0[q];
    moved += !(dx * dx + dy * dy + dz * dz <= m.limit2);
  }
  return moved;
}

template <class B, bool Rotation>
void damp_block(const DynamicsView& s, cspan damping, const double g[3], const DampingView& d,
                std::size_t begin, std::size_t end) {
  for (std::size_t k = begin; k < end; k += Lanes<B>::W)
    damp_batch<B, Rotation>(s, damping, g, d, k);
}

template <class B, bool Rotation>
KickWork kick_block(const DynamicsView& s, double h, const double g[3], const DampingView& d,
                    bool track_energy, std::size_t begin, std::size_t end) {
  KickSums<B> sums;
  for (std::size_t k = begin; k < end; k += Lanes<B>::W)
    kick_batch<B, Rotation>(s, h, g, d, track_energy, k, sums);
  return sums.total();
}

// The second half of a step in one pass: damping on the new forces, then the half-kick.
template <class B, bool Rotation>
KickWork damp_kick_block(const DynamicsView& s, cspan damping, const double g[3],
                         const DampingView& d, double h, bool track_energy, std::size_t begin,
                         std::size_t end) {
  KickSums<B> sums;
  for (std::size_t k = begin; k < end; k += Lanes<B>::W) {
    damp_batch<B, Rotation>(s, damping, g, d, k);
    kick_batch<B, Rotation>(s, h, g, d, track_energy, k, sums);
  }
  return sums.total();
}

// The first half of a step in one pass: half-kick, drift, and the neighbour-skin test.
template <class B, bool Rotation>
KickWork kick_drift_block(const DynamicsView& s, double h, const double g[3], const DampingView& d,
                          bool track_energy, const DriftView& m, std::size_t begin,
                          std::size_t end) {
  KickSums<B> sums;
  std::size_t moved = 0;
  const bool check = !m.x0.empty();
  for (std::size_t k = begin; k < end; k += Lanes<B>::W) {
    kick_batch<B, Rotation>(s, h, g, d, track_energy, k, sums);
    drift_batch<B>(m.x, m.y, m.z, s.vx, s.vy, s.vz, s.flags, m.dt, k);
    if (check) moved += count_moved<B>(m, k);
  }
  KickWork w = sums.total();
  w.moved = moved;
  return w;
}

// The end of one step and the start of the next in one pass over the particles (System::
// advance with steps > 1): damping on the new forces (with `damp`), the half-kick, then the
// next step's half-kick, drift and skin test. Per particle the same operations in the same
// order as damp_kick_block (kick_block) followed by kick_drift_block, so the same bits, with
// the velocities, forces and masses read once instead of twice.
template <class B, bool Rotation>
FusedWork damp_kick_kick_drift_block(const DynamicsView& s, cspan damping, bool damp,
                                     const double g[3], const DampingView& d, double h,
                                     bool track_energy, const DriftView& m, std::size_t begin,
                                     std::size_t end) {
  KickSums<B> first, second;
  std::size_t moved = 0;
  const bool check = !m.x0.empty();
  for (std::size_t k = begin; k < end; k += Lanes<B>::W) {
    if (damp) damp_batch<B, Rotation>(s, damping, g, d, k);
    kick_batch<B, Rotation>(s, h, g, d, track_energy, k, first);
    kick_batch<B, Rotation>(s, h, g, d, track_energy, k, second);
    drift_batch<B>(m.x, m.y, m.z, s.vx, s.vy, s.vz, s.flags, m.dt, k);
    if (check) moved += count_moved<B>(m, k);
  }
  FusedWork w{first.total(), second.total()};
  w.start.moved = moved;
  return w;
}

}  // namespace FRACDEM_ISA
}  // namespace fracdem::kernels
