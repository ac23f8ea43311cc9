#include "kernels/integrate_scalar.hpp"

#include <cmath>

#include "core/particles.hpp"

namespace fracdem::kernels {

namespace {
constexpr std::uint32_t k_not_free = core::k_fixed | core::k_prescribed_velocity | core::k_padding;

inline double damping_part(double alpha, double f, double v) {
  return v > 0 ? -alpha * std::abs(f) : v < 0 ? alpha * std::abs(f) : 0.0;
}
}  // namespace

void damp_scalar(const DynamicsView& s, cspan damping, const DampingView& d) {
  const std::size_t n = s.flags.size();
  const bool keep = !d.fx.empty();
  for (std::size_t k = 0; k < n; ++k) {
    const double a = (s.flags[k] & k_not_free) ? 0.0 : damping[s.material[k]];
    const double dfx = damping_part(a, s.fx[k], s.vx[k]), dfy = damping_part(a, s.fy[k], s.vy[k]),
                 dfz = damping_part(a, s.fz[k], s.vz[k]), dtx = damping_part(a, s.tx[k], s.wx[k]),
                 dty = damping_part(a, s.ty[k], s.wy[k]), dtz = damping_part(a, s.tz[k], s.wz[k]);
    s.fx[k] += dfx;
    s.fy[k] += dfy;
    s.fz[k] += dfz;
    s.tx[k] += dtx;
    s.ty[k] += dty;
    s.tz[k] += dtz;
    if (keep) {
      d.fx[k] = dfx;
      d.fy[k] = dfy;
      d.fz[k] = dfz;
      d.tx[k] = dtx;
      d.ty[k] = dty;
      d.tz[k] = dtz;
    }
  }
}

KickWork kick_scalar(const DynamicsView& s, double h, const double g[3], const DampingView& d,
                     bool track_energy) {
  KickWork w;
  const std::size_t n = s.flags.size();
  const bool with_damping = track_energy && !d.fx.empty();
  for (std::size_t k = 0; k < n; ++k) {
    if (s.flags[k] & k_not_free) continue;
    const double im = s.inv_mass[k], ii = s.inv_inertia[k];
    const double v0[6] = {s.vx[k], s.vy[k], s.vz[k], s.wx[k], s.wy[k], s.wz[k]};
    s.vx[k] += h * (s.fx[k] * im + g[0]);
    s.vy[k] += h * (s.fy[k] * im + g[1]);
    s.vz[k] += h * (s.fz[k] * im + g[2]);
    s.wx[k] += h * s.tx[k] * ii;
    s.wy[k] += h * s.ty[k] * ii;
    s.wz[k] += h * s.tz[k] * ii;
    if (!track_energy) continue;
    const double ax = 0.5 * (v0[0] + s.vx[k]), ay = 0.5 * (v0[1] + s.vy[k]),
                 az = 0.5 * (v0[2] + s.vz[k]);
    w.gravity += h / im * (g[0] * ax + g[1] * ay + g[2] * az);
    if (with_damping) {
      const double bx = 0.5 * (v0[3] + s.wx[k]), by = 0.5 * (v0[4] + s.wy[k]),
                   bz = 0.5 * (v0[5] + s.wz[k]);
      w.damping -= h * (d.fx[k] * ax + d.fy[k] * ay + d.fz[k] * az + d.tx[k] * bx + d.ty[k] * by +
                        d.tz[k] * bz);
    }
  }
  return w;
}

void drift_scalar(mspan x, mspan y, mspan z, cspan vx, cspan vy, cspan vz,
                  std::span<const std::uint32_t> flags, double dt) {
  const std::size_t n = flags.size();
  for (std::size_t k = 0; k < n; ++k) {
    if (flags[k] & (core::k_fixed | core::k_padding)) continue;
    x[k] += dt * vx[k];
    y[k] += dt * vy[k];
    z[k] += dt * vz[k];
  }
}

}  // namespace fracdem::kernels
