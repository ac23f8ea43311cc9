// Velocity-Verlet half-kick, drift and local damping (DESIGN §3.5, §3.6).
// Fixed particles skip everything; prescribed-velocity particles only drift.
// Cost per particle: kick ~20 flops, damping ~18 flops, drift 6 flops.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "kernels/views.hpp"

namespace fracdem::kernels {

// Spans over the padded particle columns. wx..wz, tx..tz are empty in a scene without
// rotation (SceneFeatures::rotation), and the kernels chosen for it do not read them.
struct DynamicsView {
  mspan vx, vy, vz, wx, wy, wz;
  mspan fx, fy, fz, tx, ty, tz;
  cspan inv_mass, inv_inertia;
  std::span<const std::uint32_t> flags, material;
};

// Damping forces of the last damp_scalar call, per degree of freedom; kept so that the kick
// can book the energy they remove.
struct DampingView {
  mspan fx, fy, fz, tx, ty, tz;
};

struct KickWork {
  double gravity = 0;     // work done by gravity
  double damping = 0;     // energy removed by local damping (>= 0)
  std::size_t moved = 0;  // kick_drift: non-zero when a particle moved past the skin
};

// What one pass over the end of a step and the start of the next books: the end's half-kick
// (with damping) and the next start's half-kick, drift and skin test.
struct FusedWork {
  KickWork end, start;
};

// The drift of kick_drift and its neighbour-skin test: positions, and those of the last
// neighbour build (x0..z0 for the n real particles; empty: no test).
struct DriftView {
  mspan x, y, z;
  cspan x0, y0, z0;
  double dt = 0, limit2 = 0;  // time step; squared displacement that needs a rebuild
  std::size_t n = 0;
};

// F_k <- F_k - alpha |F_k + m g_k| sign(v_k) per degree of freedom (the total unbalanced
// force, gravity included), alpha = damping[material]; the removed part is written to `d`
// (when d is non-empty). The rotational degrees of freedom too when s.tx is non-empty.
void damp_scalar(const DynamicsView& s, cspan damping, const double g[3], const DampingView& d);

}  // namespace fracdem::kernels
