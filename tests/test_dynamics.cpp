// Local damping, energy conservation and balance, servo walls and periodic images
// (DESIGN §3.5–3.8; issue Step 2, tests 9–12).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "core/step/stage_runner.hpp"
#include "kernels/integrate_scalar.hpp"
#include "physics_util.hpp"
#include "test_util.hpp"

using namespace fracdem;
using namespace fracdem::test;

namespace {

TEST(Damping, OneStepMatchesTheFormulaByHand) {
  // F_k <- F_k - alpha |F_k| sign(v_k), per degree of freedom.
  std::vector<double> v{1.0, -2.0, 0.0}, w{0.5, 0.0, -0.1};
  std::vector<double> f{3.0, 5.0, -7.0}, t{-2.0, 1.0, 4.0};
  std::vector<double> vx{v[0]}, vy{v[1]}, vz{v[2]}, wx{w[0]}, wy{w[1]}, wz{w[2]};
  std::vector<double> fx{f[0]}, fy{f[1]}, fz{f[2]}, tx{t[0]}, ty{t[1]}, tz{t[2]};
  std::vector<double> im{1.0}, ii{1.0}, alpha{0.3};
  std::vector<std::uint32_t> flags{0}, mat{0};
  std::vector<double> d[6] = {{0}, {0}, {0}, {0}, {0}, {0}};
  kernels::DynamicsView s{vx, vy, vz, wx, wy, wz, fx, fy, fz, tx, ty, tz, im, ii, flags, mat};
  const double no_gravity[3] = {0, 0, 0};
  kernels::damp_scalar(s, alpha, no_gravity, {d[0], d[1], d[2], d[3], d[4], d[5]});
  EXPECT_DOUBLE_EQ(fx[0], 3.0 - 0.3 * 3.0);   // v > 0
  EXPECT_DOUBLE_EQ(fy[0], 5.0 + 0.3 * 5.0);   // v < 0
  EXPECT_DOUBLE_EQ(fz[0], -7.0);              // v = 0: no damping
  EXPECT_DOUBLE_EQ(tx[0], -2.0 - 0.3 * 2.0);  // w > 0
  EXPECT_DOUBLE_EQ(ty[0], 1.0);
  EXPECT_DOUBLE_EQ(tz[0], 4.0 + 0.3 * 4.0);
  EXPECT_DOUBLE_EQ(d[0][0], -0.9);
  EXPECT_DOUBLE_EQ(d[5][0], 1.2);
}

TEST(Damping, ActsOnTheTotalForceIncludingGravity) {
  // DESIGN §3.5: the unbalanced force is contacts + gravity. A grain whose contacts carry its
  // weight (f = -m g) feels no damping; a grain falling freely (f = 0) is damped by alpha m g.
  const double m = 2.0, g = -9.81, alpha = 0.4;
  std::vector<double> vx{0.0, 0.0}, vy{0.0, 0.0}, vz{-0.1, -0.1}, w0{0.0, 0.0};
  std::vector<double> wx = w0, wy = w0, wz = w0, tx = w0, ty = w0, tz = w0;
  std::vector<double> fx = w0, fy = w0, fz{-m * g, 0.0};
  std::vector<double> im{1 / m, 1 / m}, ii{1.0, 1.0}, a{alpha};
  std::vector<std::uint32_t> flags{0, 0}, mat{0, 0};
  std::vector<double> d[6] = {w0, w0, w0, w0, w0, w0};
  kernels::DynamicsView s{vx, vy, vz, wx, wy, wz, fx, fy, fz, tx, ty, tz, im, ii, flags, mat};
  const double gravity[3] = {0, 0, g};
  kernels::damp_scalar(s, a, gravity, {d[0], d[1], d[2], d[3], d[4], d[5]});
  EXPECT_DOUBLE_EQ(d[2][0], 0.0);                      // supported: total force zero
  EXPECT_DOUBLE_EQ(d[2][1], alpha * m * std::abs(g));  // falling (v < 0): damping pushes up
  EXPECT_DOUBLE_EQ(fz[1], alpha * m * std::abs(g));
}

TEST(Damping, OscillatorLosesTheFractionThePredictionGives) {
  // A sphere on a spring (a wall contact, pre-compressed so that it never separates), no
  // gravity. Moving toward equilibrium the damping removes alpha of the spring force, moving
  // away it adds alpha: each half cycle the amplitude ratio is (1 - alpha)/(1 + alpha)... in
  // energy, so amplitude A' = A sqrt((1 - alpha)/(1 + alpha)) about the equilibrium.
  const double r = 1e-3, k = 1e6, alpha = 0.1;
  core::Material m = elastic_material(k, 0.0);
  m.damping = alpha;
  core::System s = make_system({m}, 0.2 * r);
  core::Wall floor;
  floor.normal = {0, 0, 1};
  s.walls.push_back(floor);
  core::Wall roof;
  roof.point = {0, 0, 2 * r - 2e-5};
  roof.normal = {0, 0, -1};
  s.walls.push_back(roof);
  // Between two walls each overlapping by 1e-5 at the centre: equilibrium at z = r - 1e-5.
  const double z_eq = r - 1e-5, amp = 4e-6;
  s.particles.add(0, 0, z_eq + amp, r, 2650, 0);
  s.prepare();
  const double omega = std::sqrt(2 * k / mass(s, 0));
  s.dt = 2 * M_PI / omega / 2000;
  std::vector<double> peaks;
  double prev = s.particles.z[0] - z_eq, prev2 = prev;
  for (int step = 0; step < 20000 && peaks.size() < 6; ++step) {
    s.advance();
    const double u = s.particles.z[0] - z_eq;
    if (step > 1 && std::abs(prev) >= std::abs(u) && std::abs(prev) >= std::abs(prev2))
      peaks.push_back(std::abs(prev));
    prev2 = prev;
    prev = u;
  }
  ASSERT_GE(peaks.size(), 4u);
  const double predicted = std::sqrt((1 - alpha) / (1 + alpha));
  std::printf("[measured] damped oscillator half-cycle amplitude ratio %.6f vs %.6f\n",
              peaks[1] / peaks[0], predicted);
  for (std::size_t k2 = 1; k2 < peaks.size(); ++k2) {
    // 0.5 %: peaks are sampled at 2000 steps per period (phase error ~1e-6) and the sign of
    // the half-step velocity lags the true one by half a step at each turning point.
    EXPECT_NEAR(peaks[k2] / peaks[k2 - 1], predicted, 5e-3 * predicted) << "half cycle " << k2;
  }
}

// A periodic-x/y granular sample between frictionless fixed walls at z, random velocities.
core::System granular_box(std::size_t n, double mu, double alpha, double sigma_y,
                          std::uint64_t seed) {
  const double r = 0.5e-3;
  core::Material m = elastic_material(1e5, mu > 0 ? 8e4 : 0.0, mu);
  m.damping = alpha;
  m.yield_stress = sigma_y;
  m.hardening = 0.2;
  core::System s = make_system({m}, 0.2 * r);
  const double edge = box_edge(n, r, r, 0.35);
  s.domain.lo = {0, 0, 0};
  s.domain.hi = {edge, edge, edge};
  s.domain.periodic_x = s.domain.periodic_y = true;
  core::Wall bottom, top;
  bottom.normal = {0, 0, 1};
  top.point = {0, 0, edge};
  top.normal = {0, 0, -1};
  s.walls = {bottom, top};
  // Particles on a jittered cubic lattice, none overlapping, with random velocities.
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  const int per_side = static_cast<int>(std::ceil(std::cbrt(double(n))));
  const double a = edge / per_side;
  for (std::size_t k = 0; k < n; ++k) {
    const int ix = k % per_side, iy = k / per_side % per_side, iz = k / (per_side * per_side);
    const double j = 0.5 * (a - 2 * r) * 0.9;
    s.particles.add((ix + 0.5) * a + j * u(rng), (iy + 0.5) * a + j * u(rng),
                    (iz + 0.5) * a + j * u(rng), r, 2650, 0);
    s.particles.vx[k] = 0.05 * u(rng);
    s.particles.vy[k] = 0.05 * u(rng);
    s.particles.vz[k] = 0.05 * u(rng);
    s.particles.wz[k] = 20 * u(rng);
  }
  return s;
}

// Largest relative departure of the total energy from its start over `steps` steps of an
// undamped, frictionless, elastic gas of 1000 spheres at dt = factor * dt_crit, on the
// given kernel ("scalar": the reference; "auto": the fastest this CPU runs).
double energy_drift(double factor, int steps, const char* kernel = "scalar") {
  core::System s = granular_box(1000, 0.0, 0.0, core::k_inf, 3);
  s.kernel_request = kernel;
  s.prepare();
  s.dt = factor * core::critical_time_step(s);
  s.update_energy();
  const double e0 = s.energy.total();
  double worst = 0.0;
  std::size_t contacts_seen = 0;
  for (int step = 0; step < steps; ++step) {
    s.advance();
    contacts_seen += s.counters.contacts;
    if (step % 1000 == 999) {
      s.update_energy();
      worst = std::max(worst, std::abs(s.energy.total() - e0) / e0);
    }
  }
  EXPECT_GT(contacts_seen, 100000u) << "the assembly must collide, or the test shows nothing";
  std::printf("[measured] energy drift at %.2f dt_crit over %d steps, %s kernel: %.3e\n", factor,
              steps, s.kernel_set.name.c_str(), worst);
  return worst;
}

// Velocity Verlet leaves each collision with an energy error O((omega dt)^2) of random sign,
// so the total random-walks with the number of collisions. Measured on the scalar reference:
// 1.27e-4 at 0.1 dt_crit, 1.37e-5 at 0.05 dt_crit (the dt^2 scaling shows it is the
// integrator, not a leak).
TEST(Energy, ConservedByElasticFrictionlessAssembly) {
  // 2e-4 at 0.1 dt_crit: 1.6x the reference's measured random walk, whose size is set by dt^2
  // and the collision count (~1e4 collisions here); a leak or a sign error gives 1e-2 or more.
  EXPECT_LT(energy_drift(0.1, 100000), 2e-4);
}

TEST(Energy, ConservedByTheFastKernelsToo) {
  // The AVX-512 kernels round differently (FMA, refined quotients), and the gas is chaotic:
  // the same random walk takes another path. Measured 1.6e-4 and 2.1e-4 on two variants of
  // the AVX-512 kernels, 1.27e-4 on the reference; 4e-4 bounds that spread with a margin and
  // is still 25x below what a leak gives.
  EXPECT_LT(energy_drift(0.1, 100000, "auto"), 4e-4);
}

TEST(Energy, ConservationConvergesAsDtSquared) {
  // 1e-4 at 0.05 dt_crit over the same 1e5 steps: the dt^2 law predicts 4x less than at 0.1.
  // At this step the walk is small enough that every kernel measures the same 1.37e-5.
  EXPECT_LT(energy_drift(0.05, 100000), 1e-4);
  EXPECT_LT(energy_drift(0.05, 100000, "auto"), 1e-4);
}

TEST(Energy, BalanceClosesWithDampingFrictionAndPlasticity) {
  core::System s = granular_box(1000, 0.4, 0.05, 2e3, 4);
  s.gravity = {0, 0, -9.81};
  s.prepare();
  s.dt = 0.1 * core::critical_time_step(s);
  s.update_energy();
  const double e0 = s.energy.total();
  for (int step = 0; step < 40000; ++step) s.advance();
  s.update_energy();
  const auto& e = s.energy;
  const double lhs = e0 + e.work_in();
  const double rhs = e.total() + e.dissipated();
  std::printf(
      "[measured] balance: e0 %.4e work %.4e final %.4e damping %.4e friction %.4e plastic "
      "%.4e, rel. error %.3e\n",
      e0, e.work_in(), e.total(), e.damping, e.friction, e.plastic, std::abs(lhs - rhs) / lhs);
  EXPECT_GT(e.damping, 0.01 * lhs);
  EXPECT_GT(e.friction, 0.01 * lhs);
  EXPECT_GT(e.plastic, 1e-4 * lhs);
  // 1e-3: the dissipation terms are booked with the same half-step velocities the integrator
  // uses; the residual is the O(dt^2) shadow-energy error of the elastic parts.
  EXPECT_LT(std::abs(lhs - rhs) / lhs, 1e-3);
}

TEST(Periodic, PairAcrossTheFaceFeelsTheSameForceAsInside) {
  auto run = [](double x0) {
    const double r = 0.5e-3;
    core::System s = make_system({elastic_material(1e5, 8e4, 0.3)}, 0.2 * r);
    s.domain.lo = {0, 0, 0};
    s.domain.hi = {10e-3, 10e-3, 10e-3};
    s.domain.periodic_x = true;
    s.particles.add(x0, 5e-3, 5e-3, r, 2650, 0);
    s.particles.add(x0 + 2 * r - 2e-5, 5.1e-3, 5e-3, r, 2650, 0);
    s.particles.vy[0] = 0.02;
    s.particles.wz[1] = 3.0;
    s.prepare();
    s.dt = 1e-7;
    for (int k = 0; k < 50; ++k) s.advance();
    const auto a = index_of(s, 0);
    return std::array<double, 4>{s.particles.fx[a], s.particles.fy[a], s.particles.fz[a],
                                 s.particles.tz[a]};
  };
  const auto inside = run(5e-3);
  const auto across = run(10e-3 - 0.6e-3);  // the second sphere starts beyond the x face
  std::printf("[measured] periodic vs inside force difference %.2e (relative)\n",
              std::abs(across[0] - inside[0]) / std::abs(inside[0]));
  for (int c = 0; c < 4; ++c) {
    // 1e-9 relative: the image is formed as x_j + L - x_i, which differs from x_j - x_i by
    // the rounding of positions near L = 1e-2 (eps * L / overlap ~ 1e-13 per step), amplified
    // through 50 steps of history.
    EXPECT_NEAR(across[c], inside[c], 1e-9 * std::abs(inside[0]) + 1e-300) << "component " << c;
  }
  EXPECT_GT(std::abs(inside[0]), 0.0);
}

TEST(Servo, HoldsTargetStressOnElasticBondedBlock) {
  const double r = 0.5e-3;
  core::Material m = elastic_material(2e5, 1e5, 0.3);
  m.damping = 0.7;
  core::System s = make_system({m}, 0.2 * r);
  core::BondModel b;
  b.kn_bar = 2e5 / (M_PI * r * r);
  b.ks_bar = b.kn_bar / 2;
  b.gap_tolerance = 0.01;
  s.materials.bond_models = {b};
  const int nx = 5, nz = 6;
  for (int iz = 0; iz < nz; ++iz)
    for (int iy = 0; iy < nx; ++iy)
      for (int ix = 0; ix < nx; ++ix)
        s.particles.add(2 * r * ix, 2 * r * iy, r + 2 * r * iz, r, 2650, 0);
  core::Wall floor, top;
  floor.normal = {0, 0, 1};
  top.point = {0, 0, 2 * r * nz};
  top.normal = {0, 0, -1};
  top.motion = core::WallMotion::servo;
  const double area = (2 * r * nx) * (2 * r * nx);
  top.area = floor.area = area;
  top.target_stress = 2e5;  // 200 kPa
  top.max_speed = 0.05;
  s.walls = {floor, top};
  const std::size_t nb = core::install_bonds(s);
  // Simple cubic 5 x 5 x 6: 4*5*6 + 5*4*6 + 5*5*5 nearest-neighbour bonds.
  ASSERT_EQ(nb, 365u);
  s.prepare();
  s.dt = 0.2 * core::critical_time_step(s);
  for (int step = 0; step < 60000; ++step) s.advance();
  std::printf("[measured] servo stress %.6e target %.6e\n", s.walls[1].stress, 2e5);
  // 1 %: settled means the unbalanced force has decayed; the servo's residual is the error
  // left by a gain that removes half the error per step.
  EXPECT_NEAR(s.walls[1].stress, 2e5, 0.01 * 2e5);
  EXPECT_NEAR(s.walls[0].stress, 2e5, 0.01 * 2e5);
}

}  // namespace

namespace {

TEST(Stability, BlowUpStopsWithStepAndParticle) {
  // Ten times the critical step on a stiff pair: the run must stop with a clear message, not
  // propagate NaN.
  const double r = 1e-3;
  core::System s = make_system({elastic_material(1e7, 0.0)}, 0.2 * r);
  s.particles.add(0, 0, 0, r, 2650, 0);
  s.particles.add(2 * r - 1e-4, 0, 0, r, 2650, 0);
  s.prepare();
  s.dt = 10 * core::critical_time_step(s);
  try {
    for (int k = 0; k < 10000; ++k) s.advance();
    FAIL() << "an unstable run went on";
  } catch (const core::InstabilityError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("step "), std::string::npos) << msg;
    EXPECT_NE(msg.find("particle id "), std::string::npos) << msg;
    EXPECT_NE(msg.find("[simulation] safety"), std::string::npos) << msg;
  }
}

// DESIGN §3.2: a dented pair (0 < U_n <= U_p) keeps its plastic overlap but carries no force and
// is no contact: not in the contact or sliding counts, not in the unbalanced-force ratio's mean
// contact force. Pair A–B is pressed to 10 U_y (perfectly plastic: U_p = 9 U_y), backed off to
// 5 U_y and then sheared; pair C–D is an elastic contact at U_y/2 whose free grain D (heavy, so
// it stays put over the 31 steps) feels only that force: the ratio is |F_CD| / |F_CD| = 1.
TEST(Contacts, DentedPairIsNoContactInAnyCount) {
  const double r = 1e-3, kn = 1e6;
  core::Material m = elastic_material(kn, 0.5 * kn, 0.5);
  m.yield_stress = 1e4;
  m.hardening = 0.0;
  // The pair spring is K_n = k_n/2 (two equal grains in series): U_y = F_y / K_n.
  const double fy = m.yield_stress * std::numbers::pi * r * r, uy = fy / (0.5 * kn);
  core::System s = make_system({m}, 0.2 * r);
  s.particles.add(0, 0, 0, r, 2650, 0, core::k_fixed);                    // A
  s.particles.add(2 * r, 0, 0, r, 2650, 0, core::k_prescribed_velocity);  // B
  s.particles.add(0, 0.5, 0, r, 2650, 0, core::k_fixed);                  // C
  s.particles.add(2 * r - 0.5 * uy * (1 + 1e-9), 0.5, 0, r, 1e12, 0);     // D
  s.dt = 1e-6;
  s.prepare();
  const double step = 0.5 * uy;
  auto move_b = [&](double vx, double vy, int steps) {
    for (int q = 0; q < steps; ++q) {
      const std::size_t b = index_of(s, 1);
      s.particles.vx[b] = vx;
      s.particles.vy[b] = vy;
      s.advance();
    }
  };
  move_b(-step / s.dt, 0, 20);  // overlap 10 U_y
  move_b(step / s.dt, 0, 10);   // back to 5 U_y: dented
  move_b(0, 0.1 * step / s.dt, 1);
  std::size_t dented = 0;
  for (std::size_t k = 0; k < s.pairs.size(); ++k) {
    const core::ParticleId a = s.particles.id[s.pairs.i[k]], b = s.particles.id[s.pairs.j[k]];
    if (std::min(a, b) != 0 || std::max(a, b) != 1) continue;
    EXPECT_TRUE(s.pairs.active[k]) << "a dented pair keeps its history";
    EXPECT_NEAR(s.pairs.u_p[k], 9 * uy, 1e-6 * uy);
    ++dented;
  }
  ASSERT_EQ(dented, 1u);
  EXPECT_EQ(s.counters.contacts, 1u) << "only C–D carries force";
  EXPECT_EQ(s.counters.sliding, 0u) << "a pair without normal force cannot slide";
  // 1e-12: both means are the one force |F_CD|, a few roundings apart.
  EXPECT_NEAR(core::unbalanced_force_ratio(s), 1.0, 1e-12);
}

}  // namespace
