// Parallel-bond physics against closed forms (DESIGN §3.3–3.5): stiffness of one bond in each
// mode, tensile/shear (Mohr–Coulomb) breaking and the crack record, a straight chain's static
// stiffness and fundamental period, a bonded cantilever's tip deflection, the elasto-plastic
// contact and bond hysteresis loops, the external-load feature the beam tests use, and the
// contact law's zero result for pairs apart that the scalar twin takes without the law.
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <functional>
#include <numbers>
#include <random>
#include <vector>

#include "kernels/bond_law.hpp"
#include "kernels/contact_law.hpp"
#include "kernels/forces_scalar.hpp"
#include "physics_util.hpp"

using namespace fracdem;
using namespace fracdem::test;

namespace {

constexpr double k_pi = std::numbers::pi;
constexpr double k_r = 1e-3;      // particle radius [m]
constexpr double k_rho = 2650.0;  // density [kg/m^3]
constexpr double k_ebar = 20e9;   // bond modulus: K̄_n = Ē/(2R) = 1e13 Pa/m
constexpr double k_kappa = 2.5;   // K̄_n / K̄_s
constexpr double k_kn_bar = k_ebar / (2 * k_r);
constexpr double k_ks_bar = k_kn_bar / k_kappa;
constexpr double k_area = k_pi * k_r * k_r;  // λ̄ = 1: R̄ = R
constexpr double k_inertia = 0.25 * k_pi * k_r * k_r * k_r * k_r;
constexpr double k_polar = 2 * k_inertia;

core::BondModel bond_model() {
  core::BondModel b;
  b.bond_modulus = k_ebar;
  b.stiffness_ratio = k_kappa;
  b.gap_tolerance = 0.05;
  return b;
}

// Contact springs far softer than the bond (K̄_n A = 3.1e7 N/m), so that a contact that does
// form in compression is visible only in particle forces, never in the bond state.
core::Material grain(double damping = 0.0) {
  core::Material m = elastic_material(1e5, 1e5);
  m.density = k_rho;
  m.damping = damping;
  return m;
}

// Two spheres along x, ids 0 (origin) and 1 (at 2R + gap), joined by one installed bond.
core::System bonded_pair(const core::BondModel& bm, double gap, std::uint32_t flags0,
                         std::uint32_t flags1) {
  core::System s = make_system({grain()}, 0.2 * k_r);
  s.materials.bond_models = {bm};
  s.particles.add(0, 0, 0, k_r, k_rho, 0, flags0);
  s.particles.add(2 * k_r + gap, 0, 0, k_r, k_rho, 0, flags1);
  EXPECT_EQ(core::install_bonds(s), 1u);
  return s;
}

// The bond's orientation (i -> j) is fixed at installation; every test below reads id 0 as i.
void expect_orientation(const core::System& s) {
  ASSERT_EQ(s.bonds.size(), 1u);
  ASSERT_EQ(s.bonds.id_i[0], 0u);
  ASSERT_EQ(s.bonds.id_j[0], 1u);
}

void set_motion(core::System& s, core::ParticleId id, std::array<double, 3> v,
                std::array<double, 3> w) {
  const std::size_t k = index_of(s, id);
  auto& p = s.particles;
  p.vx[k] = v[0];
  p.vy[k] = v[1];
  p.vz[k] = v[2];
  p.wx[k] = w[0];
  p.wy[k] = w[1];
  p.wz[k] = w[2];
}

double rel(double a, double b) { return std::abs(a - b) / std::abs(b); }

// ---------------------------------------------------------------------------------------------
// 1. One bond: stiffness in each mode from a small imposed motion.

constexpr double k_gap = 0.01 * k_r;  // no contact while the compression stays below 10 µm
constexpr double k_dt = 1e-7;         // both particles are prescribed: dt sets only increments
constexpr int k_steps = 50;
// δ = 5 nm = 5e-6 R: geometric terms of the bond law (tilt of n, change of d) scale like
// (δ/d)² ~ 6e-12, far below the 1e-9 tolerance used with it.
constexpr double k_step_disp = 1e-10;

// 1e-9 relative: the bond forces are sums of 50 exactly-known increments (rounding ~1e-14)
// and the geometric nonlinearity is ~1e-11 (see k_step_disp); an error in a stiffness, sign or
// lever arm shows at O(1).
constexpr double k_tol_stiff = 1e-9;

TEST(BondPair, AxialStiffnessIsKnA) {
  core::System s = bonded_pair(bond_model(), k_gap, core::k_fixed, core::k_prescribed_velocity);
  const double v = k_step_disp / k_dt;
  for (const double sign : {+1.0, -1.0}) {  // tension, then (from the same start) compression
    core::System t = s;
    set_motion(t, 1, {sign * v, 0, 0}, {0, 0, 0});
    t.dt = k_dt;
    t.prepare();
    expect_orientation(t);
    for (int k = 0; k < k_steps; ++k) t.advance();
    const double delta = sign * k_steps * k_step_disp;
    const double n_expect = k_kn_bar * k_area * delta;  // tension positive
    const std::size_t i = index_of(t, 0), j = index_of(t, 1);
    EXPECT_LT(rel(t.particles.x[j] - (2 * k_r + k_gap), delta), 1e-9);  // the imposed motion
    EXPECT_LT(rel(t.bonds.n_force[0], n_expect), k_tol_stiff);
    // Force on j is -N n: tension pulls j back towards i; i feels the opposite.
    EXPECT_LT(rel(t.particles.fx[j], -n_expect), k_tol_stiff);
    EXPECT_LT(rel(t.particles.fx[i], n_expect), k_tol_stiff);
    EXPECT_EQ(t.particles.fy[j], 0.0);
    EXPECT_EQ(t.particles.tz[j], 0.0);
  }
}

// Shear of the bond installed across `gap`: force K̄_s A δ, torques with the lever arm R + gap/2.
void check_shear(const core::BondModel& bm, double gap) {
  for (int axis : {1, 2}) {  // shear along y, then along z
    core::System s = bonded_pair(bm, gap, core::k_fixed, core::k_prescribed_velocity);
    std::array<double, 3> v{0, 0, 0};
    v[axis] = k_step_disp / k_dt;
    set_motion(s, 1, v, {0, 0, 0});
    s.dt = k_dt;
    s.prepare();
    expect_orientation(s);
    for (int k = 0; k < k_steps; ++k) s.advance();
    const double delta = k_steps * k_step_disp;
    const double s_expect = -k_ks_bar * k_area * delta;  // shear force on j opposes its motion
    const std::size_t i = index_of(s, 0), j = index_of(s, 1);
    const auto& p = s.particles;
    const double fj[3] = {p.fx[j], p.fy[j], p.fz[j]};
    const double fi[3] = {p.fx[i], p.fy[i], p.fz[i]};
    EXPECT_LT(rel(fj[axis], s_expect), k_tol_stiff);
    EXPECT_LT(rel(fi[axis], -s_expect), k_tol_stiff);
    // Torques -l n x S with lever arms l = R - U_n/2 = R + gap/2 (contact point at mid-gap):
    // for S along y the z-torque on both is -l S_y; for S along z the y-torque is +l S_z.
    const double lever = k_r + 0.5 * gap;
    const double torque = axis == 1 ? -lever * s_expect : lever * s_expect;
    const double tj = axis == 1 ? p.tz[j] : p.ty[j], ti = axis == 1 ? p.tz[i] : p.ty[i];
    EXPECT_LT(rel(tj, torque), k_tol_stiff);
    EXPECT_LT(rel(ti, torque), k_tol_stiff);
    // Angular momentum balance about i's centre: t_i + t_j + (x_j - x_i) x f_j = 0, because
    // l_i + l_j = d. Relative to one torque, 1e-9 as above.
    const double d = p.x[j] - p.x[i];
    const double balance = axis == 1 ? ti + tj + d * fj[1] : ti + tj - d * fj[2];
    EXPECT_LT(std::abs(balance) / std::abs(torque), k_tol_stiff);
  }
}

TEST(BondPair, ShearStiffnessIsKsAWithLeverArmMoments) { check_shear(bond_model(), k_gap); }

// A bond across a gap of one radius (interaction range, Scholtès & Donzé 2013): the spring is
// K̄_s A as for touching grains (K̄ = Ē/(R_i + R_j), independent of the gap), the contact point
// is at mid-gap, so the lever arms are 1.5 R, and the installation distance is the rest length
// (no force before any motion).
TEST(BondPair, BondAcrossOneRadiusGapHasMidGapLeverArms) {
  core::BondModel bm = bond_model();
  bm.gap_tolerance = 1.0;
  {
    core::System s = bonded_pair(bm, k_r, core::k_fixed, core::k_fixed);
    s.dt = k_dt;
    s.prepare();
    s.advance();
    EXPECT_EQ(s.bonds.n_force[0], 0.0);
    EXPECT_EQ(s.particles.fx[index_of(s, 1)], 0.0);
  }
  check_shear(bm, k_r);
  // Just beyond the tolerance no bond is installed.
  core::System far = make_system({grain()}, 0.2 * k_r);
  far.materials.bond_models = {bm};
  far.particles.add(0, 0, 0, k_r, k_rho, 0);
  far.particles.add(3 * k_r * (1 + 1e-9), 0, 0, k_r, k_rho, 0);
  EXPECT_EQ(core::install_bonds(far), 0u);
}

// Opposite spins of the two spheres about one axis: relative rotation 2 ω t and zero mean spin,
// and for equal radii the contact points do not slide (no shear force), so the moment is the
// twisting or bending spring alone.
void check_moment(int axis, double stiffness) {
  core::System s =
      bonded_pair(bond_model(), k_gap, core::k_prescribed_velocity, core::k_prescribed_velocity);
  const double w = 1e-8 / k_dt;  // 1e-8 rad per step each, 1e-6 rad relative after 50 steps
  std::array<double, 3> wi{0, 0, 0}, wj{0, 0, 0};
  wi[axis] = -w;
  wj[axis] = w;
  set_motion(s, 0, {0, 0, 0}, wi);
  set_motion(s, 1, {0, 0, 0}, wj);
  s.dt = k_dt;
  s.prepare();
  expect_orientation(s);
  for (int k = 0; k < k_steps; ++k) s.advance();
  const double theta = 2 * w * k_dt * k_steps;
  const std::size_t i = index_of(s, 0), j = index_of(s, 1);
  const auto& p = s.particles;
  const double tj[3] = {p.tx[j], p.ty[j], p.tz[j]}, ti[3] = {p.tx[i], p.ty[i], p.tz[i]};
  EXPECT_LT(rel(tj[axis], -stiffness * theta), k_tol_stiff) << "axis " << axis;
  EXPECT_LT(rel(ti[axis], stiffness * theta), k_tol_stiff) << "axis " << axis;
  // No force: 1e-9 of the force that a shear spring would give at lever R for this rotation.
  const double f_scale = k_ks_bar * k_area * k_r * theta;
  for (double f : {p.fx[j], p.fy[j], p.fz[j]}) EXPECT_LT(std::abs(f), 1e-9 * f_scale);
}

TEST(BondPair, TwistStiffnessIsKsJ) { check_moment(0, k_ks_bar * k_polar); }

TEST(BondPair, BendingStiffnessIsKnI) {
  check_moment(1, k_kn_bar * k_inertia);
  check_moment(2, k_kn_bar * k_inertia);
}

// ---------------------------------------------------------------------------------------------
// 1b. Breaking and the crack record.

// Runs until the bond breaks or max_steps pass; returns the step count of the break (0: none).
int run_until_break(core::System& s, int max_steps,
                    const std::function<void(core::System&)>& before_step = {}) {
  for (int k = 1; k <= max_steps; ++k) {
    if (before_step) before_step(s);
    s.advance();
    if (s.bonds.size() == 0) return k;
  }
  return 0;
}

TEST(BondBreak, TensileBreakWhenSigmaReachesStrength) {
  core::BondModel bm = bond_model();
  bm.tensile_strength = 10e6;
  core::System s = bonded_pair(bm, k_gap, core::k_fixed, core::k_prescribed_velocity);
  // σ̄ grows by K̄_n v dt per step; σ̄_c is 100.4 increments, so the first step with σ̄ ≥ σ̄_c
  // is 101 (the fraction .4 keeps the decision far from rounding).
  const double d_sigma = bm.tensile_strength / 100.4;
  const double v = d_sigma / k_kn_bar / k_dt;
  set_motion(s, 1, {v, 0, 0}, {0, 0, 0});
  s.dt = k_dt;
  s.prepare();
  expect_orientation(s);
  const int broke = run_until_break(s, 1000);
  EXPECT_EQ(broke, 101);
  ASSERT_EQ(s.cracks.size(), 1u);
  const core::Crack& c = s.cracks[0];
  EXPECT_EQ(c.mode, core::CrackMode::tensile);
  EXPECT_EQ(c.id_i, 0u);
  EXPECT_EQ(c.id_j, 1u);
  // Time and position to rounding (1e-12): the break is recorded at the end of step 101 at the
  // bond centre, the mid-gap point x_i + l_i with l_i = d/2 for equal radii.
  EXPECT_NEAR(c.time, 101 * k_dt, 1e-12 * 101 * k_dt);
  const double d = 2 * k_r + k_gap + 101 * v * k_dt;
  EXPECT_NEAR(c.position[0], 0.5 * d, 1e-12 * d);
  EXPECT_EQ(c.position[1], 0.0);
  EXPECT_EQ(c.position[2], 0.0);
  EXPECT_EQ(s.bonds_broken, 1u);
  // The broken pair exerts no force (apart and unbonded).
  EXPECT_EQ(s.particles.fx[index_of(s, 1)], 0.0);
}

// A bond across a one-radius gap breaks in tension; the pair then pushed back through its
// installation distance into contact is no bond again (bonds are installed once, at the build):
// no force while apart, the contact spring alone once touching.
TEST(BondBreak, BrokenGappedBondIsNotRestoredWhenThePairReturns) {
  core::BondModel bm = bond_model();
  bm.gap_tolerance = 1.0;
  bm.tensile_strength = 10e6;
  const double gap = k_r;
  core::System s = bonded_pair(bm, gap, core::k_fixed, core::k_prescribed_velocity);
  const double v = bm.tensile_strength / 100.4 / k_kn_bar / k_dt;  // breaks at step 101
  set_motion(s, 1, {v, 0, 0}, {0, 0, 0});
  s.dt = k_dt;
  s.prepare();
  ASSERT_EQ(run_until_break(s, 1000), 101);
  // Back at 10x the speed: through the installation distance 3R (after ~10 steps) to an
  // overlap of 1 µm (0.001 R).
  const std::size_t j = index_of(s, 1);
  const double back = s.particles.x[j] - (2 * k_r - 1e-6);
  const double vb = 10 * v;
  const int steps = static_cast<int>(std::ceil(back / (vb * k_dt)));
  set_motion(s, 1, {-back / (steps * k_dt), 0, 0}, {0, 0, 0});
  bool crossed_install = false;
  for (int k = 0; k < steps; ++k) {
    s.advance();
    const std::size_t jj = index_of(s, 1);
    const double d = s.particles.x[jj] - s.particles.x[index_of(s, 0)];
    if (d <= 2 * k_r + gap) crossed_install = true;
    EXPECT_EQ(s.bonds.size(), 0u);
    if (d > 2 * k_r) {
      EXPECT_EQ(s.particles.fx[jj], 0.0) << "step " << k << ", gap " << d - 2 * k_r;
    }
  }
  EXPECT_TRUE(crossed_install);
  // Touching: the contact alone, K_n = series(1e5, 1e5) times the overlap (1e-9: the end
  // position is a sum of equal increments).
  const std::size_t jj = index_of(s, 1);
  const double overlap = 2 * k_r - (s.particles.x[jj] - s.particles.x[index_of(s, 0)]);
  ASSERT_GT(overlap, 0.0);
  EXPECT_LT(rel(s.particles.fx[jj], 0.5e5 * overlap), 1e-6);
  EXPECT_EQ(s.bonds_broken, 1u);
}

TEST(BondBreak, BendingTensionBreaksAtPeakFibreStress) {
  // σ̄ = N/A + β̄ |B| R̄/I with N = 0: pure bending by opposite spins, |B| = K̄_n I 2 ω t, so the
  // peak fibre stress rises by K̄_n R̄ 2 ω dt per step; σ̄_c is 60.3 increments -> step 61.
  core::BondModel bm = bond_model();
  bm.tensile_strength = 10e6;
  core::System s = bonded_pair(bm, k_gap, core::k_prescribed_velocity, core::k_prescribed_velocity);
  const double w = bm.tensile_strength / 60.3 / (k_kn_bar * k_r * 2 * k_dt);
  set_motion(s, 0, {0, 0, 0}, {0, -w, 0});
  set_motion(s, 1, {0, 0, 0}, {0, w, 0});
  s.dt = k_dt;
  s.prepare();
  EXPECT_EQ(run_until_break(s, 1000), 61);
  ASSERT_EQ(s.cracks.size(), 1u);
  EXPECT_EQ(s.cracks[0].mode, core::CrackMode::tensile);
}

TEST(BondBreak, NoBreakUnderAnyCompression) {
  core::BondModel bm = bond_model();
  bm.tensile_strength = 1e6;  // weak in tension, so that a sign error would break at once
  core::System s = bonded_pair(bm, k_gap, core::k_fixed, core::k_prescribed_velocity);
  // Compress up to 500 σ̄_c (δ = 5e-5 m: the spheres overlap by 40 µm, contact and bond act in
  // parallel); the bond must stay, with N = -K̄_n A δ.
  const double step = 1e-7;
  set_motion(s, 1, {-step / k_dt, 0, 0}, {0, 0, 0});
  s.dt = k_dt;
  s.prepare();
  EXPECT_EQ(run_until_break(s, 500), 0);
  EXPECT_TRUE(s.cracks.empty());
  ASSERT_EQ(s.bonds.size(), 1u);
  EXPECT_LT(s.bonds.n_force[0] / k_area, -499 * bm.tensile_strength);
  // 1e-9 as for the stiffness tests: 500 exact increments, geometry exactly 1D.
  EXPECT_LT(rel(s.bonds.n_force[0], -k_kn_bar * k_area * 500 * step), 1e-9);
  // The contact acts in parallel once the gap has closed: the fixed sphere feels bond + contact.
  const double overlap = 500 * step - k_gap;
  const double contact = 0.5e5 * overlap;  // K_n = series(1e5, 1e5)
  EXPECT_LT(rel(s.particles.fx[index_of(s, 0)], -k_kn_bar * k_area * 500 * step - contact), 1e-9);
}

// Compress (or stretch) the bond to normal stress sigma_n first, then shear it along a circle
// about i (velocity kept perpendicular to the current n, so N stays put) until it breaks.
void check_shear_break(double sigma_n) {
  core::BondModel bm = bond_model();
  bm.tensile_strength = 1e9;
  bm.cohesion = 5e6;
  bm.friction_angle = 30.0 * k_pi / 180.0;
  core::System s = bonded_pair(bm, k_gap, core::k_fixed, core::k_prescribed_velocity);
  const int pre_steps = 40;
  const double pre_v = sigma_n / k_kn_bar / pre_steps / k_dt;  // N/A = K̄_n δ
  set_motion(s, 1, {pre_v, 0, 0}, {0, 0, 0});
  s.dt = k_dt;
  s.prepare();
  for (int k = 0; k < pre_steps; ++k) s.advance();
  ASSERT_EQ(s.bonds.size(), 1u);
  // The pre-stress to 1e-12 (exact increments along a fixed n).
  ASSERT_NEAR(s.bonds.n_force[0] / k_area, sigma_n, 1e-12 * std::abs(sigma_n));
  const double tau_c = bm.cohesion + std::max(-sigma_n, 0.0) * std::tan(bm.friction_angle);
  // τ̄ grows by K̄_s v dt per step; τ̄_c is 120.5 increments -> the break comes at step 121.
  const double d_tau = tau_c / 120.5;
  const double v = d_tau / k_ks_bar / k_dt;
  auto tangential = [v](core::System& t) {
    const std::size_t i = index_of(t, 0), j = index_of(t, 1);
    const auto& p = t.particles;
    const double dx = p.x[j] - p.x[i], dy = p.y[j] - p.y[i], d = std::hypot(dx, dy);
    set_motion(t, 1, {-v * dy / d, v * dx / d, 0}, {0, 0, 0});
  };
  double n_before = 0.0;
  auto watch = [&](core::System& t) {
    tangential(t);
    if (t.bonds.size()) n_before = t.bonds.n_force[0];
  };
  const int broke = run_until_break(s, 1000, watch);
  EXPECT_EQ(broke, 121) << "sigma_n " << sigma_n;
  // Each step's velocity is ⊥ the old n, but the law sees it against the new n (turned by
  // v dt/d): a normal increment (v dt)²/d per step, 121 (v dt)²/d K̄_n = 700 Pa = 3.5e-5 of
  // σ_n after the run; 1e-4 bounds it. It shifts τ̄_c by < 0.01 of one increment Δτ.
  EXPECT_NEAR(n_before / k_area, sigma_n, 1e-4 * std::abs(sigma_n));
  ASSERT_EQ(s.cracks.size(), 1u);
  const core::Crack& c = s.cracks[0];
  EXPECT_EQ(c.mode, core::CrackMode::shear);
  EXPECT_NEAR(c.time, (pre_steps + 121) * k_dt, 1e-12 * (pre_steps + 121) * k_dt);
  // Bond centre at mid-gap on the segment i -> j: half the current centre distance from i.
  const std::size_t j = index_of(s, 1);
  const auto& p = s.particles;
  EXPECT_NEAR(c.position[0], 0.5 * p.x[j], 1e-12 * k_r);
  EXPECT_NEAR(c.position[1], 0.5 * p.y[j], 1e-12 * k_r);
  // Constant shear strength c̄ would have broken it at step ceil(c̄ / Δτ).
  if (sigma_n < 0) {
    EXPECT_GT(broke, std::ceil(bm.cohesion / d_tau) + 10);
  }
}

TEST(BondBreak, ShearBreakMohrCoulombUnderCompression) { check_shear_break(-20e6); }

TEST(BondBreak, ShearBreakTensionGivesCohesionOnly) { check_shear_break(3e6); }

TEST(BondBreak, TwistShearBreak) {
  // τ̄ = β̄ |T| R̄/J with |T| = K̄_s J 2 ω t: rises by K̄_s R̄ 2 ω dt per step; 80.6 increments.
  core::BondModel bm = bond_model();
  bm.cohesion = 5e6;
  core::System s = bonded_pair(bm, k_gap, core::k_prescribed_velocity, core::k_prescribed_velocity);
  const double w = bm.cohesion / 80.6 / (k_ks_bar * k_r * 2 * k_dt);
  set_motion(s, 0, {0, 0, 0}, {-w, 0, 0});
  set_motion(s, 1, {0, 0, 0}, {w, 0, 0});
  s.dt = k_dt;
  s.prepare();
  EXPECT_EQ(run_until_break(s, 1000), 81);
  ASSERT_EQ(s.cracks.size(), 1u);
  EXPECT_EQ(s.cracks[0].mode, core::CrackMode::shear);
}

// ---------------------------------------------------------------------------------------------
// External loads (the feature the chain and beam tests use).

TEST(ExternalLoad, ConstantForceAndMomentOnAFreeSphere) {
  core::System s = make_system({grain()}, 0.2 * k_r);
  // Two spheres far apart; the Morton reorder at prepare() puts id 0 (at +x) after id 1, so the
  // load must follow the id, not the index.
  s.particles.add(0.5, 0.5, 0.5, k_r, k_rho, 0);
  s.particles.add(-0.5, -0.5, -0.5, k_r, k_rho, 0);
  const std::array<double, 3> f{1e-3, -2e-3, 0.5e-3}, m{0, 0, 3e-9};
  s.loads.push_back({0, f, m});
  s.dt = 1e-5;
  s.prepare();
  ASSERT_NE(index_of(s, 0), 0u) << "the reorder this test relies on did not happen";
  const int steps = 200;
  for (int k = 0; k < steps; ++k) s.advance();
  const std::size_t a = index_of(s, 0), b = index_of(s, 1);
  const auto& p = s.particles;
  const double mass_a = 1 / p.inv_mass[a], t = steps * s.dt;
  // Velocity Verlet is exact for a constant force: v = F t/m, x = x0 + F t²/(2m). 1e-12 relative
  // is rounding of 200 steps.
  EXPECT_NEAR(p.vx[a], f[0] / mass_a * t, 1e-12 * std::abs(f[0] / mass_a * t));
  EXPECT_NEAR(p.vy[a], f[1] / mass_a * t, 1e-12 * std::abs(f[1] / mass_a * t));
  EXPECT_NEAR(p.x[a] - 0.5, 0.5 * f[0] / mass_a * t * t, 1e-9 * 0.5 * f[0] / mass_a * t * t);
  EXPECT_NEAR(p.wz[a], m[2] * p.inv_inertia[a] * t, 1e-12 * m[2] * p.inv_inertia[a] * t);
  EXPECT_EQ(p.vx[b], 0.0);
  EXPECT_EQ(p.wz[b], 0.0);
  // Its work enters the energy account: W = kinetic energy (1e-10 relative: rounding).
  s.update_energy();
  EXPECT_NEAR(s.energy.work_boundary, s.energy.kinetic, 1e-10 * s.energy.kinetic);
  EXPECT_GT(s.energy.kinetic, 0.0);
  s.loads.push_back({7, f, m});  // no particle has id 7
  EXPECT_THROW(s.advance(), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// 2. Straight chain along x.

constexpr int k_chain = 21;                 // particles; M = 20 bonds
constexpr double k_chain_gap = 1e-4 * k_r;  // no contact for the tiny motions below
constexpr double k_spacing = 2 * k_r + k_chain_gap;

core::System chain(double damping, std::uint32_t first_flags = core::k_fixed) {
  core::System s = make_system({grain(damping)}, 0.2 * k_r);
  s.materials.bond_models = {bond_model()};
  for (int k = 0; k < k_chain; ++k)
    s.particles.add(k * k_spacing, 0, 0, k_r, k_rho, 0, k == 0 ? first_flags : 0);
  EXPECT_EQ(core::install_bonds(s), std::size_t(k_chain - 1));
  return s;
}

double sphere_mass() { return k_rho * 4.0 / 3.0 * k_pi * k_r * k_r * k_r; }

TEST(BondChain, StaticAxialStiffnessIsKnAOverBonds) {
  core::System s = chain(0.7);
  const double k_bond = k_kn_bar * k_area;
  const double force = 1e-5 * k_bond * k_spacing;  // tip stretch 2e-4 of the spacing
  s.loads.push_back({k_chain - 1, {force, 0, 0}, {0, 0, 0}});
  s.prepare();
  s.dt = 0.8 * core::critical_time_step(s);
  for (int k = 0; k < 20000; ++k) s.advance();
  const std::size_t tip = index_of(s, k_chain - 1), base = index_of(s, 0);
  const double stretch = s.particles.x[tip] - (k_chain - 1) * k_spacing;
  const double k_expect = k_bond / (k_chain - 1);
  // 1e-8: local damping drives the unbalanced force to zero, and 20000 steps (~130 periods of
  // the slowest mode) leave well below that; the chain stays exactly 1D (no tilt of n).
  EXPECT_LT(rel(force / stretch, k_expect), 1e-8);
  // The tensioned first bond pulls the fixed end towards the chain, +x: the reaction.
  EXPECT_LT(rel(s.particles.fx[base], force), 1e-8);
  // Every bond carries the same tension F.
  for (std::size_t b = 0; b < s.bonds.size(); ++b) EXPECT_LT(rel(s.bonds.n_force[b], force), 1e-8);
  std::printf("chain static stiffness: rel error %.2e\n", rel(force / stretch, k_expect));
}

TEST(BondChain, FundamentalPeriodFixedFree) {
  // Fixed particle 0 and M = N-1 free masses m on M springs k = K̄_n A. The exact modes of this
  // discrete chain are u_n = sin(n θ_r), θ_r = (2r-1)π/(2M+1), ω_r = 2 sqrt(k/m) sin(θ_r/2)
  // (the free-end equation forces cos((M+1/2)θ) = 0). Its continuum limit is a fixed-free rod
  // with T₁ = 4L/c₀, c₀ = a sqrt(k/m) (EA = k a, ρA = m/a): each mass stands for one cell of
  // length a, so the rod runs from the fixed centre to the outer face of the last cell,
  // L = (M + 1/2) a. Then 4L/c₀ = 2(2M+1)/sqrt(k/m) and T₁(discrete)/T₁(rod) = x/sin x with
  // x = π/(2(2M+1)) -> 1 + x²/6 = 1 + 2.4e-4. (With L = M a instead, the rod would be 2.5 % off:
  // the end mass counts.)
  core::System s = chain(0.0);
  const int m_free = k_chain - 1;
  const double k_bond = k_kn_bar * k_area, mass = sphere_mass();
  const double theta = k_pi / (2 * m_free + 1);
  const double omega = 2 * std::sqrt(k_bond / mass) * std::sin(0.5 * theta);
  const double amp_v = 1e-6 * k_spacing * omega;  // displacement amplitude 1e-6 a
  for (int n = 0; n < k_chain; ++n) s.particles.vx[n] = amp_v * std::sin(n * theta);
  s.prepare();
  s.dt = 0.2 * core::critical_time_step(s);
  const core::ParticleId tip_id = k_chain - 1;
  const double x0 = (k_chain - 1) * k_spacing;
  // Tip displacement ~ sin(ω t): time its upward zero crossings over 5 periods.
  const double t_discrete = 2 * k_pi / omega;
  std::vector<double> crossings;
  double prev = 0.0;
  while (s.time < 5.6 * t_discrete) {
    s.advance();
    const double u = s.particles.x[index_of(s, tip_id)] - x0;
    if (prev < 0 && u >= 0) crossings.push_back(s.time - s.dt * u / (u - prev));
    prev = u;
  }
  ASSERT_GE(crossings.size(), 5u);
  const double period = (crossings.back() - crossings.front()) / (crossings.size() - 1);
  const double length = (m_free + 0.5) * k_spacing, c0 = k_spacing * std::sqrt(k_bond / mass);
  const double t_rod = 4 * length / c0;
  // 2 % against the rod (the required bound; the true offset is 2.4e-4, see above).
  EXPECT_LT(rel(period, t_rod), 0.02);
  EXPECT_GT(period, t_rod);  // the discrete chain is slower than the rod (x/sin x > 1)
  // 1e-5 against the discrete closed form: at ~600 steps per period Verlet shortens the period by
  // (ω dt)²/24 = 4.3e-6.
  EXPECT_LT(rel(period, t_discrete), 1e-5);
  // Velocity Verlet maps this mode exactly with sin(ω̃ dt/2) = ω dt/2, so the period of the
  // computed motion is known in closed form too; 1e-8: linear interpolation of a crossing of
  // sin errs by O((ω dt)³) of a step (the curvature vanishes there); measured 3e-9.
  const double t_verlet = k_pi * s.dt / std::asin(0.5 * omega * s.dt);
  EXPECT_LT(rel(period, t_verlet), 2e-8);
  std::printf(
      "chain period: measured %.9e, discrete %.9e (rel %.2e), Verlet-exact (rel %.2e), rod 4L/c0 "
      "%.9e (rel %.2e)\n",
      period, t_discrete, rel(period, t_discrete), rel(period, t_verlet), t_rod,
      rel(period, t_rod));
}

// ---------------------------------------------------------------------------------------------
// 3. Bonded cantilever.

TEST(BondCantilever, TipDeflectionMatchesBeamTheory) {
  // Particle 0 fixed (no translation, no rotation): the clamp is the first bond's bending spring.
  // Tip load P along -y at the centre of the last particle; L = M a from the clamp centre.
  core::System s = chain(0.7);
  const int m = k_chain - 1;
  const double length = m * k_spacing;
  const double e_beam = k_kn_bar * (2 * k_r), i_beam = k_inertia;  // E = K̄_n (R_i+R_j) = Ē
  const double delta_eb_unit = length * length * length / (3 * e_beam * i_beam);
  const double load = 1e-5 * length / delta_eb_unit;  // tip deflection 1e-5 L: linear regime
  s.loads.push_back({m, {0, -load, 0}, {0, 0, 0}});
  s.prepare();
  s.dt = 0.8 * core::critical_time_step(s);
  for (int k = 0; k < 200000; ++k) s.advance();
  const double deflection = -s.particles.y[index_of(s, m)];
  const double delta_eb = load * delta_eb_unit;

  // Exact statics of the discrete chain (rigid spheres joined at the mid-gap contact points by a
  // bending spring k_θ = K̄_n I and a shear spring k_s = K̄_s A): bond k (between particles k and
  // k+1, k = 0..M-1) carries shear P and moment P a (M - k - 1/2), hence a kink P a (M-k-1/2)/k_θ
  // that lifts the tip by that angle times the same lever; the shear springs add P/k_s each:
  //   δ = P a² Σ (j+1/2)² / k_θ + M P / k_s = P a² M(4M²-1)/(12 k_θ) + M P/k_s.
  // Against Euler–Bernoulli P L³/(3EI) with E = K̄_n 2R, L = M a, the bending part is
  // δ_b/δ_EB = (2R/a)(1 - 1/(4M²)): discreteness (the kinks sit at the contact points, a rotation
  // spring per cell) -6.25e-4, the gap a - 2R = 1e-4 R -5e-5; the shear springs add
  // δ_s/δ_EB = 1.5 κ̄ R³/(M² a³) ≈ 3κ̄/(16M²) = +1.17e-3 (Timoshenko-like). Net +4.97e-4, well
  // inside the 5 % the mapping is held to.
  const double k_theta = k_kn_bar * k_inertia, k_s = k_ks_bar * k_area;
  const double delta_exact =
      load * k_spacing * k_spacing * m * (4.0 * m * m - 1) / (12 * k_theta) + m * load / k_s;
  // 5 %: the required bond-to-beam mapping tolerance (the departure is 5e-4, see above).
  EXPECT_LT(rel(deflection, delta_eb), 0.05);
  // 1e-8 against the exact discrete statics: the damped run (2e5 steps, ~20 periods of the first
  // bending mode) is at rest to ~1e-10, the geometric nonlinearity at a 1e-5 L deflection ~1e-10.
  EXPECT_LT(rel(deflection, delta_exact), 1e-8);
  // Bending moments along the chain: |B_k| = P a (M - k - 1/2) from statics.
  for (std::size_t b = 0; b < s.bonds.size(); ++b) {
    const int pos = static_cast<int>(std::min(s.bonds.id_i[b], s.bonds.id_j[b]));  // ids follow x
    const double b_expect = load * k_spacing * (m - pos - 0.5);
    EXPECT_LT(rel(std::abs(s.bonds.b_z[b]), b_expect), 1e-8) << "bond at " << pos;
  }
  std::printf("cantilever: deflection %.9e, exact discrete %.9e (rel %.2e), EB %.9e (rel %.2e)\n",
              deflection, delta_exact, rel(deflection, delta_exact), delta_eb,
              rel(deflection, delta_eb));
}

// ---------------------------------------------------------------------------------------------
// 4. Elasto-plastic hysteresis loops, driving the laws directly.

// 1e-9 relative to the peak force: the 1D return mapping with linear hardening is exact for any
// increment, so only rounding remains (~1e-15 per increment over a few hundred increments).
constexpr double k_tol_loop = 1e-9;

TEST(ElastoPlastic, ContactLoadUnloadReloadLoop) {
  const double r = k_r, kn = 1e6, fy = 10.0, eta = 0.2;
  const double h = eta * kn / (1 - eta);
  const double uy = fy / kn;
  // Analytic loop: elastic to (U_y, F_y); hardening slope η K_n; the plastic overlap after a peak
  // U_max is U_p = U_max - F(U_max)/K_n, then F = max(0, K_n (U - U_p)) below the peak.
  auto envelope = [&](double u) { return u <= uy ? kn * u : fy + eta * kn * (u - uy); };
  auto plastic = [&](double u_max) { return u_max <= uy ? 0.0 : u_max - envelope(u_max) / kn; };
  auto analytic = [&](double u, double u_max) {
    return std::max(0.0, u >= u_max ? envelope(u) : kn * (u - plastic(u_max)));
  };
  // Path: load to 3 U_y, unload to 2 U_y (still pressed), reload to 4 U_y (U_p = 2.4 U_y), unload
  // into the dent to 1 U_y (no force, U_p kept), reload to 5 U_y, unload to separation.
  const std::vector<double> turns{0.0, 3 * uy, 2 * uy, 4 * uy, 1 * uy, 5 * uy, 0.0};
  kernels::ContactHistory<double> hist{{0, 0, 0}, 0.0, false};
  double u_max = 0.0, work = 0.0, first_yield = -1, up_before_separation = 0;
  int dent_steps = 0;
  for (std::size_t leg = 1; leg < turns.size(); ++leg) {
    const int n = 37;  // increments per leg; U_y and U_p are not on the grid
    for (int k = 1; k <= n; ++k) {
      const double u = turns[leg - 1] + (turns[leg] - turns[leg - 1]) * k / n;
      kernels::ContactInput<double> in{};
      in.dx = {2 * r - u, 0, 0};
      in.ri = in.rj = r;
      in.kn = kn;
      in.ks = 0.0;
      in.fy = fy;
      in.h = h;
      in.dt = 1e-7;
      up_before_separation = hist.up;
      const auto out = kernels::contact_law(in, hist);
      hist = out.hist;
      work += out.plastic_work;
      if (first_yield < 0 && hist.up > 0) first_yield = u;
      u_max = std::max(u_max, u);
      if (u <= 0) {  // geometric separation ends the contact and drops the history
        EXPECT_FALSE(hist.active);
        EXPECT_EQ(hist.up, 0.0);
        EXPECT_EQ(out.f.x, 0.0);
        continue;
      }
      EXPECT_TRUE(hist.active);
      EXPECT_NEAR(out.f.x, analytic(u, u_max), k_tol_loop * 20.0) << "leg " << leg << " step " << k;
      EXPECT_NEAR(hist.up, plastic(u_max), k_tol_loop * plastic(u_max) + 1e-20) << "leg " << leg;
      if (u < plastic(u_max)) ++dent_steps;
    }
  }
  EXPECT_GT(dent_steps, 10);  // the path did cross the dent, where F = 0 but U_p stays
  // Yield point: the first increment past U_y (increments of 3U_y/37).
  EXPECT_GT(first_yield, uy);
  EXPECT_LT(first_yield, uy + 3 * uy / 37 + 1e-15);
  // Permanent set after the final 5 U_y peak, and the plastic work along the hardening line,
  // W_p = F_y U_p + H U_p²/2 (the slopes are checked point by point above).
  const double up_final = 5 * uy - (fy + eta * kn * 4 * uy) / kn;  // = 3.2 U_y
  EXPECT_NEAR(up_before_separation, up_final, k_tol_loop * up_final);
  EXPECT_NEAR(work, fy * up_final + 0.5 * h * up_final * up_final, k_tol_loop * fy * up_final);
}

struct BondDriver {
  kernels::BondParams<double> bp;
  kernels::BondState<double> st{};
  double work = 0.0;
  // Advances the bond by a relative displacement of j (normal along x, shear along y).
  kernels::BondOutput<double> move(double dn, double ds) {
    const double dt = 1e-7;
    kernels::BondInput<double> in{};
    in.dx = {2 * k_r, 0, 0};
    in.ri = in.rj = k_r;
    in.vj = {dn / dt, ds / dt, 0};
    in.dt = dt;
    const auto out = kernels::bond_law(in, bp, st);
    st = out.state;
    work += out.plastic_work;
    return out;
  }
};

TEST(ElastoPlastic, BondNormalTensionCompressionLoop) {
  core::BondModel bm = bond_model();
  bm.yield_tension = 5e6;
  bm.yield_compression = 8e6;
  bm.hardening = 0.25;
  BondDriver drv{kernels::bond_params(bm, k_r, k_r, k_r)};
  const double k = drv.bp.kn_a, eta = bm.hardening, h = drv.bp.h_n;
  const double yt = bm.yield_tension * k_area, yc = bm.yield_compression * k_area;
  // Analytic path (stretch δ, tension +). The tension surface is Y_t + H max(u_p, 0), the
  // compression surface Y_c + H max(-u_p, 0): plastic displacement of one sign does not harden
  // the other side, and flow towards the other side first unwinds it at the flat yield force.
  //  A: 0 -> δ1 = 3 Y_t/K: yield at Y_t/K, then N = Y_t + ηK(δ - Y_t/K); u_p1 = δ1 - N1/K.
  //  B: -> δ2 = -2 Y_c/K: elastic N = K(δ - u_p1) down to -Y_c at δ = u_p1 - Y_c/K; then N = -Y_c
  //     while u_p falls from u_p1 to 0 (δ = -Y_c/K); then N = -(Y_c + ηK(-Y_c/K - δ)).
  //  C: -> δ3 = 2 Y_t/K: elastic N = K(δ - u_p2) up to Y_t; N = Y_t while u_p rises from u_p2 < 0
  //     to 0 (δ = Y_t/K); then the virgin envelope N = Y_t + ηK(δ - Y_t/K).
  const double d1 = 3 * yt / k;
  const double n1 = yt + eta * k * (d1 - yt / k), up1 = d1 - n1 / k;
  const double d2 = -2 * yc / k;
  const double n2 = -(yc + eta * k * (-yc / k - d2)), up2 = d2 - n2 / k;
  const double d3 = 2 * yt / k;
  const double n3 = yt + eta * k * (d3 - yt / k), up3 = d3 - n3 / k;
  auto analytic = [&](int leg, double d) {
    if (leg == 0) return d <= yt / k ? k * d : yt + eta * k * (d - yt / k);
    if (leg == 1) {
      const double elastic = k * (d - up1);
      if (elastic >= -yc) return elastic;
      if (d >= -yc / k) return -yc;
      return -(yc + eta * k * (-yc / k - d));
    }
    const double elastic = k * (d - up2);
    if (elastic <= yt) return elastic;
    if (d <= yt / k) return yt;
    return yt + eta * k * (d - yt / k);
  };
  const std::vector<double> turns{0.0, d1, d2, d3};
  double d = 0.0;
  int flat_steps = 0;
  for (int leg = 0; leg < 3; ++leg) {
    const int n = 53;
    for (int s = 1; s <= n; ++s) {
      const double next = turns[leg] + (turns[leg + 1] - turns[leg]) * s / n;
      const auto out = drv.move(next - d, 0.0);
      d = next;
      EXPECT_NEAR(out.state.n, analytic(leg, d), k_tol_loop * n1) << "leg " << leg << " step " << s;
      EXPECT_EQ(out.broken, static_cast<double>(kernels::BondBreak::none));
      if (std::abs(std::abs(out.state.n) - (leg == 1 ? yc : yt)) < 1e-12 * yt && leg > 0)
        ++flat_steps;
    }
  }
  EXPECT_GT(flat_steps, 10);  // both flat (unwinding) stretches were crossed by several increments
  EXPECT_NEAR(drv.st.up_n, up3, k_tol_loop * up1);  // permanent set after the last tensile peak
  // Plastic work: tension flow along Y_t + H u (0 -> u_p1), flat compression flow at Y_c over
  // u_p1, compression hardening over |u_p2|, flat tension flow at Y_t over |u_p2|, tension
  // hardening over u_p3.
  const double w = yt * up1 + 0.5 * h * up1 * up1 + yc * up1 + yc * -up2 + 0.5 * h * up2 * up2 +
                   yt * -up2 + yt * up3 + 0.5 * h * up3 * up3;
  EXPECT_NEAR(drv.work, w, k_tol_loop * w);
}

TEST(ElastoPlastic, BondShearLoadReverseLoop) {
  core::BondModel bm = bond_model();
  bm.yield_shear = 4e6;
  bm.hardening = 0.3;
  BondDriver drv{kernels::bond_params(bm, k_r, k_r, k_r)};
  const double k = drv.bp.ks_a, h = drv.bp.h_s, eta = bm.hardening;
  const double ys = bm.yield_shear * k_area;
  // Shear slip s of j along y; the force on j is S = -K_s (s - p) with p the signed plastic slip
  // and u_p,s = Σ|Δp| its accumulated magnitude (isotropic hardening: |S| ≤ Y_s + H u_p,s).
  //  A: 0 -> s1 = 4 Y_s/K: |S| = Y_s + ηK(s - Y_s/K), p1 = s1 - |S1|/K.
  //  B: reverse to s2 = -4 Y_s/K: elastic until S = +(Y_s + H p1) at s = p1 - (Y_s + H p1)/K,
  //     then reverse flow Δ: K(p1 - Δ - s) = Y_s + H(p1 + Δ) -> Δ = (K(p1 - s) - Y_s - H p1)/(K+H).
  const double s1 = 4 * ys / k;
  const double f1 = ys + eta * k * (s1 - ys / k), p1 = s1 - f1 / k;
  auto analytic = [&](int leg, double s) {  // returns S_y (force on j)
    if (leg == 0) return -(s <= ys / k ? k * s : ys + eta * k * (s - ys / k));
    const double elastic = -k * (s - p1);
    if (elastic <= ys + h * p1) return elastic;
    const double delta = (k * (p1 - s) - ys - h * p1) / (k + h);
    return ys + h * (p1 + delta);
  };
  const std::vector<double> turns{0.0, s1, -s1};
  double s = 0.0;
  for (int leg = 0; leg < 2; ++leg) {
    const int n = 41;
    for (int q = 1; q <= n; ++q) {
      const double next = turns[leg] + (turns[leg + 1] - turns[leg]) * q / n;
      const auto out = drv.move(0.0, next - s);
      s = next;
      EXPECT_NEAR(out.state.s.y, analytic(leg, s), k_tol_loop * f1) << "leg " << leg;
    }
  }
  const double delta_end = (k * (p1 + s1) - ys - h * p1) / (k + h);
  EXPECT_NEAR(drv.st.up_s, p1 + delta_end, k_tol_loop * p1);
  const double u = p1 + delta_end;
  EXPECT_NEAR(drv.work, ys * u + 0.5 * h * u * u, k_tol_loop * ys * u);
}

// Ductility (DESIGN §3.4): the limit is on the accumulated plastic displacement Σ|Δu_p|, so a
// bond cycled between tension and compression breaks after a predictable number of cycles even
// though its net plastic displacement stays bounded. Perfectly plastic (η̄ = 0), symmetric yield
// Y = σ̄_y A, amplitude a = 3 Y/K: leg 0 (0 -> +a) flows p = a - Y/K = 2 Y/K; every later leg
// (±a -> ∓a) unloads 2 Y/K elastically and flows 2p. With the limit L = 4.5 p the sum reaches
// p, 3p, then L during leg 2, after 2 Y/K + 1.5 p of its 2a: step ceil(41.67) = 42 of 50 (a
// step of δ = a/25). The net measure |u_p,n| never exceeds p < L: it never breaks.
struct DuctilityCycle {
  core::BondModel bm = bond_model();
  double k = 0, y = 0, a = 0, p = 0, delta = 0;
  static constexpr int first_leg = 25, leg = 50;
  int predicted_step = 0;  // 1-based, counted over all legs
  DuctilityCycle() {
    bm.yield_tension = bm.yield_compression = 5e6;
    bm.hardening = 0.0;
    const auto bp = kernels::bond_params(bm, k_r, k_r, k_r);
    k = bp.kn_a;
    y = bm.yield_tension * k_area;
    a = 3 * y / k;
    p = a - y / k;
    bm.ductility = 4.5 * p / (2 * k_r);
    delta = a / first_leg;
    const double in_leg = (2 * y / k + 1.5 * p) / delta;
    // The crossing lies well inside a step, so rounding cannot move it.
    EXPECT_GT(in_leg - std::floor(in_leg), 0.2);
    EXPECT_LT(in_leg - std::floor(in_leg), 0.8);
    predicted_step = first_leg + leg + static_cast<int>(std::ceil(in_leg));
  }
  // Signed displacement increment of step q (1-based): out to +a, then legs of 2a.
  double increment(int q) const {
    if (q <= first_leg) return delta;
    return ((q - first_leg - 1) / leg) % 2 == 0 ? -delta : delta;
  }
};

TEST(ElastoPlastic, CyclicBondBreaksByDuctilityAtThePredictedCycle) {
  const DuctilityCycle c;
  BondDriver drv{kernels::bond_params(c.bm, k_r, k_r, k_r)};
  int broke_at = 0;
  double net_max = 0.0;
  for (int q = 1; q <= c.first_leg + 8 * c.leg && broke_at == 0; ++q) {
    const auto out = drv.move(c.increment(q), 0.0);
    net_max = std::max(net_max, std::abs(out.state.up_n));
    if (q == c.first_leg) {
      EXPECT_NEAR(out.state.up_acc, c.p, k_tol_loop * c.p);
    }
    if (q == c.first_leg + c.leg) {
      EXPECT_NEAR(out.state.up_acc, 3 * c.p, k_tol_loop * c.p);
    }
    if (out.broken != 0) {
      EXPECT_EQ(out.broken, static_cast<double>(kernels::BondBreak::ductility));
      broke_at = q;
    }
  }
  EXPECT_EQ(broke_at, c.predicted_step) << "leg 2 of the cycle, step 42";
  EXPECT_LT(net_max, 1.0001 * c.p);  // the net plastic displacement alone stays below L
}

// The same cycle through the System (bond columns, dispatch, the widest kernel): particle 1 is
// moved by a prescribed velocity, and the bond is gone after the predicted step.
TEST(ElastoPlastic, CyclicBondInASystemBreaksByDuctilityAtThePredictedStep) {
  const DuctilityCycle c;
  core::System s = bonded_pair(c.bm, k_gap, core::k_fixed, core::k_prescribed_velocity);
  s.dt = k_dt;
  s.prepare();
  expect_orientation(s);
  int broke_at = 0;
  for (int q = 1; q <= c.first_leg + 8 * c.leg && broke_at == 0; ++q) {
    set_motion(s, 1, {c.increment(q) / k_dt, 0, 0}, {0, 0, 0});
    s.advance();
    if (s.bonds.size() == 0) broke_at = q;
  }
  EXPECT_EQ(broke_at, c.predicted_step);
  ASSERT_EQ(s.cracks.size(), 1u);
  EXPECT_EQ(s.cracks[0].mode, core::CrackMode::ductile);
}

// The scalar twin skips the contact law for a pair apart without history and uses
// contact_apart() instead: the law's own result must be those bits, field by field, at every
// separation including exactly zero overlap (inside the shortcut's margin, where the law runs),
// whatever stale shear force or dent the columns hold, with or without friction and plasticity.
// A pair touching, or apart but still carrying history (its release energy is booked), must run
// the law.
template <kernels::ContactFeatures F>
void check_apart_pairs_get_the_laws_zeros() {
  std::mt19937_64 rng(20261225);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  auto bits = [](const kernels::ContactOutput<double>& o) {
    const double v[] = {o.f.x,          o.f.y,       o.f.z,     o.ti.x,        o.ti.y,
                        o.ti.z,         o.tj.x,      o.tj.y,    o.tj.z,        o.hist.fs.x,
                        o.hist.fs.y,    o.hist.fs.z, o.hist.up, o.hist.active, o.slip_work,
                        o.plastic_work, o.slipped,   o.loaded};
    std::vector<std::uint64_t> b;
    for (double x : v) b.push_back(std::bit_cast<std::uint64_t>(x));
    return b;
  };
  const std::vector<std::uint64_t> zeros = bits(kernels::contact_apart<double>());
  for (std::uint64_t b : zeros) EXPECT_EQ(b, 0u);  // +0.0 everywhere, as the law's selects give
  int apart = 0;
  for (int k = 0; k < 2000; ++k) {
    kernels::ContactInput<double> in{};
    in.ri = k_r * (1 + 0.5 * u(rng));
    in.rj = k_r * (1 + 0.5 * u(rng));
    double nx = u(rng), ny = u(rng), nz = u(rng);
    const double len = std::sqrt(nx * nx + ny * ny + nz * nz);
    nx /= len, ny /= len, nz /= len;
    // Gaps from overlapping to 0.1 R apart, and exact contact every fourth pair along an axis.
    const double gap = k % 4 == 0 ? 0.0 : 0.1 * k_r * u(rng);
    const double d = in.ri + in.rj + gap;
    in.dx = k % 4 == 0 ? kernels::Vec3<double>{0.0, 0.0, d}
                       : kernels::Vec3<double>{d * nx, d * ny, d * nz};
    in.vi = {u(rng), u(rng), u(rng)};
    in.vj = {u(rng), u(rng), u(rng)};
    in.wi = {1e3 * u(rng), 1e3 * u(rng), 1e3 * u(rng)};
    in.wj = {1e3 * u(rng), 1e3 * u(rng), 1e3 * u(rng)};
    in.kn = 1e6;
    in.ks = F.friction ? 4e5 : 0.0;
    in.mu = F.friction ? 0.5 : 0.0;
    in.fy = F.plasticity ? 10.0 : 0.0;
    in.h = F.plasticity ? 2.5e5 : 0.0;
    in.dt = 1e-7;
    kernels::ContactHistory<double> old{{u(rng), u(rng), u(rng)}, 1e-6 * (1 + u(rng)), 0.0};
    old.active = k % 3 == 0 ? 1.0 : 0.0;
    const bool touching = in.ri + in.rj - std::sqrt(kernels::norm2(in.dx)) > 0;
    const bool skipped = kernels::contact_is_apart(in, old);
    // Never a pair the law would give anything but zeros; always one clearly apart.
    if (touching || old.active != 0.0) {
      ASSERT_FALSE(skipped) << "pair " << k;
    }
    if (gap > 1e-5 * k_r && old.active == 0.0) {
      ASSERT_TRUE(skipped) << "pair " << k;
    }
    if (!touching && old.active == 0.0) {  // the shortcut's zeros are the law's, margin or not
      ++apart;
      EXPECT_EQ(bits(kernels::contact_law<F>(in, old)), zeros) << "pair " << k << " gap " << gap;
    }
  }
  EXPECT_GT(apart, 500);  // the draw did reach the shortcut, exact contact included
}

TEST(ContactLaw, ApartPairsGetTheLawsZeros) {
  check_apart_pairs_get_the_laws_zeros<kernels::ContactFeatures{true, true}>();
  check_apart_pairs_get_the_laws_zeros<kernels::ContactFeatures{true, false}>();
  check_apart_pairs_get_the_laws_zeros<kernels::ContactFeatures{false, true}>();
  check_apart_pairs_get_the_laws_zeros<kernels::ContactFeatures{false, false}>();
}

}  // namespace
