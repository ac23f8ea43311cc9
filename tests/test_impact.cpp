// Two-body impacts against closed forms (DESIGN §3.1; issue Step 2, tests 1–3).
// A linear spring K between reduced mass m* gives half a period of contact:
// t_c = pi sqrt(m*/K), peak overlap v sqrt(m*/K), restitution 1 (alpha = 0, mu = 0).
#include <gtest/gtest.h>

#include <cmath>

#include "physics_util.hpp"

using namespace fracdem;
using namespace fracdem::test;

namespace {

struct ImpactResult {
  double duration, peak_overlap, restitution;
};

// Runs a head-on impact of particles with ids 0 and 1 (approach speed v along x) and measures
// contact duration (interpolated at the first and last step with force), peak overlap and the
// ratio of separation to approach speed.
ImpactResult head_on(core::System& s, double v, double steps_per_contact) {
  s.prepare();
  const double dt_c = core::critical_time_step(s);
  (void)dt_c;
  auto& p = s.particles;
  const auto i0 = index_of(s, 0), i1 = index_of(s, 1);
  const double m0 = mass(s, i0), m1 = mass(s, i1);
  const double mstar = m0 * m1 / (m0 + m1);
  const double k = core::series(s.materials.materials[p.material[i0]].kn_of(p.radius[i0]),
                                s.materials.materials[p.material[i1]].kn_of(p.radius[i1]));
  const double tc = M_PI * std::sqrt(mstar / k);
  s.dt = tc / steps_per_contact;
  ImpactResult r{0, 0, 0};
  double t_start = -1, t_end = -1;
  double prev_un = -1;
  for (int step = 0; step < 10 * steps_per_contact; ++step) {
    s.advance();
    const auto a = index_of(s, 0), b = index_of(s, 1);
    const double un = p.radius[a] + p.radius[b] - std::abs(p.x[b] - p.x[a]);
    if (un > 0 && t_start < 0) t_start = s.time - s.dt * un / (un - prev_un);  // linear crossing
    if (un <= 0 && t_start >= 0 && t_end < 0) {
      t_end = s.time - s.dt * un / (un - prev_un);
      const double vrel = std::abs(p.vx[b] - p.vx[a]);
      r.restitution = vrel / v;
      break;
    }
    r.peak_overlap = std::max(r.peak_overlap, un);
    prev_un = un;
  }
  r.duration = t_end - t_start;
  return r;
}

TEST(Impact, HeadOnEqualSpheres) {
  const double kn = 1e6, r = 1e-3, v = 0.5;
  core::System s = make_system({elastic_material(kn, 0.0)}, 0.2 * r);
  s.particles.add(0, 0, 0, r, 2650, 0);
  s.particles.add(2 * r + 1e-5, 0, 0, r, 2650, 0);
  s.particles.vx[0] = v / 2;
  s.particles.vx[1] = -v / 2;
  const ImpactResult res = head_on(s, v, 400);
  const double m = 2650 * 4.0 / 3.0 * M_PI * r * r * r;
  const double mstar = m / 2, k = kn / 2;
  // 0.5 %: with 400 steps per contact the Verlet phase error is ~(pi/400)^2/24 ~ 3e-6 and the
  // crossing interpolation ~ 1/400^2; the budget leaves room for both by two orders.
  EXPECT_NEAR(res.duration, M_PI * std::sqrt(mstar / k), 5e-3 * M_PI * std::sqrt(mstar / k));
  EXPECT_NEAR(res.peak_overlap, v * std::sqrt(mstar / k), 5e-3 * v * std::sqrt(mstar / k));
  // 1e-3: elastic, undamped; Verlet conserves the shadow energy, so only O(dt^2) remains.
  EXPECT_NEAR(res.restitution, 1.0, 1e-3);
}

}  // namespace
