// Two-body impacts against closed forms (DESIGN §3.1; issue Step 2, tests 1–3).
// A linear spring K between reduced mass m* gives half a period of contact:
// t_c = pi sqrt(m*/K), peak overlap v sqrt(m*/K), restitution 1 (alpha = 0, mu = 0).
#include <gtest/gtest.h>

#include <cmath>

#include "physics_util.hpp"

using namespace fracdem;
using namespace fracdem::test;

namespace {

void report(const char* what, double measured, double expected) {
  std::printf("[measured] %s: %.6e vs %.6e, rel. error %.2e\n", what, measured, expected,
              std::abs(measured - expected) / std::abs(expected));
}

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
  report("equal spheres contact duration", res.duration, M_PI * std::sqrt(mstar / k));
  report("equal spheres peak overlap", res.peak_overlap, v * std::sqrt(mstar / k));
  report("equal spheres restitution", res.restitution, 1.0);
  // 0.5 %: with 400 steps per contact the Verlet phase error is ~(pi/400)^2/24 ~ 3e-6 and the
  // crossing interpolation ~ 1/400^2; the budget leaves room for both by two orders.
  EXPECT_NEAR(res.duration, M_PI * std::sqrt(mstar / k), 5e-3 * M_PI * std::sqrt(mstar / k));
  EXPECT_NEAR(res.peak_overlap, v * std::sqrt(mstar / k), 5e-3 * v * std::sqrt(mstar / k));
  // 1e-3: elastic, undamped; Verlet conserves the shadow energy, so only O(dt^2) remains.
  EXPECT_NEAR(res.restitution, 1.0, 1e-3);
}

}  // namespace

namespace {

core::Wall floor_wall(double kn, double ks, double mu) {
  core::Wall w;
  w.name = "floor";
  w.point = {0, 0, 0};
  w.normal = {0, 0, 1};
  w.kn = kn;
  w.ks = ks;
  w.friction = mu;
  return w;
}

TEST(Impact, UnequalSpheresAndMaterials) {
  const double r0 = 1e-3, r1 = 0.4e-3, v = 0.3;
  core::System s =
      make_system({elastic_material(2e6, 0.0), elastic_material(5e5, 0.0, 0.0, 4000)}, 0.2 * r1);
  s.particles.add(0, 0, 0, r0, 2650, 0);
  s.particles.add(r0 + r1 + 1e-6, 0, 0, r1, 4000, 1);
  s.particles.vx[1] = -v;
  const double m0 = 2650 * 4.0 / 3.0 * M_PI * std::pow(r0, 3);
  const double m1 = 4000 * 4.0 / 3.0 * M_PI * std::pow(r1, 3);
  const double mstar = m0 * m1 / (m0 + m1), k = 2e6 * 5e5 / 2.5e6;
  const ImpactResult res = head_on(s, v, 400);
  report("unequal spheres contact duration", res.duration, M_PI * std::sqrt(mstar / k));
  report("unequal spheres peak overlap", res.peak_overlap, v * std::sqrt(mstar / k));
  report("unequal spheres restitution", res.restitution, 1.0);
  // Same budget as the equal-sphere case: the closed form holds for any m*, K.
  EXPECT_NEAR(res.duration, M_PI * std::sqrt(mstar / k), 5e-3 * M_PI * std::sqrt(mstar / k));
  EXPECT_NEAR(res.peak_overlap, v * std::sqrt(mstar / k), 5e-3 * v * std::sqrt(mstar / k));
  EXPECT_NEAR(res.restitution, 1.0, 1e-3);
}

TEST(Impact, SphereOnWall) {
  const double r = 1e-3, v = 0.4, kp = 1e6, kw = 4e6;
  core::System s = make_system({elastic_material(kp, 0.0)}, 0.2 * r);
  s.walls.push_back(floor_wall(kw, 0.0, 0.0));
  s.particles.add(0, 0, r + 1e-6, r, 2650, 0);
  s.particles.vz[0] = -v;
  s.prepare();
  const double m = mass(s, 0), k = kw * kp / (kw + kp);
  const double tc = M_PI * std::sqrt(m / k);
  s.dt = tc / 400;
  auto& p = s.particles;
  double t_start = -1, t_end = -1, peak = 0, prev = r - p.z[0];
  for (int step = 0; step < 4000 && t_end < 0; ++step) {
    s.advance();
    const double un = r - p.z[0];
    if (un > 0 && t_start < 0) t_start = s.time - s.dt * un / (un - prev);
    if (un <= 0 && t_start >= 0) t_end = s.time - s.dt * un / (un - prev);
    peak = std::max(peak, un);
    prev = un;
  }
  report("sphere-wall contact duration", t_end - t_start, tc);
  report("sphere-wall peak overlap", peak, v * std::sqrt(m / k));
  report("sphere-wall restitution", p.vz[0] / v, 1.0);
  // The wall is an infinite mass: m* = m, K = k_wall k_particle / (k_wall + k_particle).
  EXPECT_NEAR(t_end - t_start, tc, 5e-3 * tc);
  EXPECT_NEAR(peak, v * std::sqrt(m / k), 5e-3 * v * std::sqrt(m / k));
  EXPECT_NEAR(p.vz[0] / v, 1.0, 1e-3);
}

TEST(Impact, ObliqueSlidingOnFrictionalWall) {
  // Impulse theory for a solid sphere sliding throughout the impact (Chung & Ooi benchmark):
  // dv_t = mu (1 + e) v_n, dw = 5 mu (1 + e) v_n / (2 R), e = 1 here. Sliding throughout needs
  // v_t / v_n > 7/2 mu (1 + e) = 1.4 for mu = 0.2; we use 3.
  const double r = 1e-3, vn = 0.2, vt = 0.6, mu = 0.2, k = 1e6;
  core::System s = make_system({elastic_material(k, k, mu)}, 0.2 * r);
  s.walls.push_back(floor_wall(core::k_inf, core::k_inf, mu));
  s.particles.add(0, 0, r + 1e-6, r, 2650, 0);
  s.particles.vx[0] = vt;
  s.particles.vz[0] = -vn;
  s.prepare();
  s.dt = M_PI * std::sqrt(mass(s, 0) / k) / 400;
  auto& p = s.particles;
  for (int step = 0; step < 4000; ++step) {
    s.advance();
    if (p.z[0] > r + 2e-6) break;
  }
  const double dvt = vt - p.vx[0];
  const double dw = p.wy[0];
  report("oblique impact tangential velocity change", dvt, mu * 2 * vn);
  report("oblique impact spin", dw, 5 * mu * 2 * vn / (2 * r));
  // 2 %: the lever arm is R - U_n/2 rather than R (peak U_n/R ~ 4e-3 here), and the normal
  // impulse has the Verlet phase error; both are far below 2 %.
  EXPECT_NEAR(dvt, mu * 2 * vn, 0.02 * mu * 2 * vn);
  EXPECT_NEAR(dw, 5 * mu * 2 * vn / (2 * r), 0.02 * 5 * mu * 2 * vn / (2 * r));
  EXPECT_NEAR(p.vz[0], vn, 1e-3 * vn);
}

// A sphere resting on a frictional plane inclined at theta (gravity tilted instead of the
// wall), started at its static overlap. Returns the mean acceleration down the slope over T.
double incline_acceleration(double theta, double mu, bool lock_rotation) {
  const double r = 1e-3, k = 1e5, g = 9.81;
  core::System s = make_system({elastic_material(k, k, mu)}, 0.2 * r);
  s.walls.push_back(floor_wall(core::k_inf, core::k_inf, mu));
  const double m = 2650 * 4.0 / 3.0 * M_PI * r * r * r;
  s.particles.add(0, 0, r - m * g * std::cos(theta) / k, r, 2650, 0);
  if (lock_rotation) s.particles.inv_inertia[0] = 0.0;
  s.gravity = {g * std::sin(theta), 0.0, -g * std::cos(theta)};
  s.prepare();
  s.dt = 0.05 * std::sqrt(m / k);
  const double t_total = 0.03;
  const int steps = static_cast<int>(t_total / s.dt);
  for (int step = 0; step < steps; ++step) s.advance();
  return 2.0 * s.particles.x[0] / (s.time * s.time);
}

TEST(Incline, RollsWithoutSlipAtFiveSeventhsGSinTheta) {
  const double theta = 20 * M_PI / 180, mu = 0.5;  // mu >= 2/7 tan(theta) = 0.104
  const double a = incline_acceleration(theta, mu, false);
  report("incline rolling acceleration", a, 5.0 / 7.0 * 9.81 * std::sin(theta));
  // 1 %: the tangential spring's stick oscillation moves the sphere by ~mu m g / k_s ~ 1e-10 m
  // against a travel of ~1.5 mm; the residual is the start-up of that spring.
  EXPECT_NEAR(a, 5.0 / 7.0 * 9.81 * std::sin(theta), 0.01 * 5.0 / 7.0 * 9.81 * std::sin(theta));
}

TEST(Incline, SlidesWhenFrictionIsBelowTwoSeventhsTanTheta) {
  const double theta = 30 * M_PI / 180, mu = 0.1;  // 2/7 tan(theta) = 0.165
  const double a = incline_acceleration(theta, mu, false);
  const double expect = 9.81 * (std::sin(theta) - mu * std::cos(theta));
  report("incline sliding acceleration", a, expect);
  EXPECT_NEAR(a, expect, 0.01 * expect);
}

TEST(Incline, LockedRotationSticksBelowFrictionAngle) {
  const double theta = 20 * M_PI / 180, mu = 0.5;  // tan(theta) = 0.36 < mu
  const double a = incline_acceleration(theta, mu, true);
  // Sticking: the only motion is the elastic stretch of the shear spring, m g sin(theta) / k_s,
  // so the apparent acceleration must stay below 1 % of g sin(theta).
  EXPECT_LT(std::abs(a), 0.01 * 9.81 * std::sin(theta));
  // And with friction below tan(theta) it slides at g (sin - mu cos).
  const double a_slide = incline_acceleration(theta, 0.2, true);
  const double expect = 9.81 * (std::sin(theta) - 0.2 * std::cos(theta));
  report("incline locked-rotation sliding acceleration", a_slide, expect);
  std::printf("[measured] incline locked-rotation sticking: a / (g sin theta) = %.2e\n",
              a / (9.81 * std::sin(theta)));
  EXPECT_NEAR(a_slide, expect, 0.01 * expect);
}

}  // namespace
