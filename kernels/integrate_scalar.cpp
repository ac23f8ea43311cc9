// The scalar twins of the integration kernels: integrate_impl.hpp's loops on plain double.
#include "kernels/integrate_scalar.hpp"

#include "kernels/integrate_impl.hpp"

namespace fracdem::kernels {

void damp_scalar(const DynamicsView& s, cspan damping, const double g[3], const DampingView& d) {
  damp_block<double>(s, damping, g, d, 0, s.flags.size());
}

KickWork kick_scalar(const DynamicsView& s, double h, const double g[3], const DampingView& d,
                     bool track_energy) {
  return kick_block<double>(s, h, g, d, track_energy, 0, s.flags.size());
}

void drift_scalar(mspan x, mspan y, mspan z, cspan vx, cspan vy, cspan vz,
                  std::span<const std::uint32_t> flags, double dt) {
  drift_block<double>(x, y, z, vx, vy, vz, flags, dt, 0, flags.size());
}

}  // namespace fracdem::kernels
