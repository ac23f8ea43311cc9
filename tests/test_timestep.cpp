// Critical time step (DESIGN §3.7) against the exact velocity-Verlet bound 2/ω_max of the
// linearised bonded system (Eigen), and stability of the integrator just below the computed
// bound and just above the exact one.
// GCC 12 with -march=native (AVX-512) reports false -Wmaybe-uninitialized inside the
// intrinsics that Eigen's vectorised kernels inline (GCC bug 105593), not in this file's code.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <stdexcept>

#include "core/io/case_file.hpp"
#include "kernels/forces_scalar.hpp"
#include "physics_util.hpp"
#include "test_stability_scenes.hpp"

using namespace fracdem;
using namespace fracdem::test;

namespace {

constexpr double k_pi = std::numbers::pi;
constexpr double k_r = 1e-3;
constexpr double k_rho = 2650.0;
constexpr double k_gap = 1e-3 * k_r;  // bonded spheres do not touch: contact springs stay idle

core::BondModel bond_model() {
  core::BondModel b;
  b.bond_modulus = 20e9;
  b.stiffness_ratio = 2.5;
  b.gap_tolerance = 0.01;
  return b;
}

core::Material grain() {
  core::Material m = elastic_material(1e5, 1e5);  // 300x softer than a bond's K̄_n A
  m.density = k_rho;
  return m;
}

// n spheres along x (ids in x order), neighbours bonded; the first gets first_flags.
core::System bonded_line(int n, std::uint32_t first_flags) {
  core::System s = make_system({grain()}, 0.2 * k_r);
  s.materials.bond_models = {bond_model()};
  for (int k = 0; k < n; ++k)
    s.particles.add(k * (2 * k_r + k_gap), 0, 0, k_r, k_rho, 0, k == 0 ? first_flags : 0);
  EXPECT_EQ(core::install_bonds(s), std::size_t(n - 1));
  return s;
}

Eigen::Matrix3d skew(const Eigen::Vector3d& a) {
  Eigen::Matrix3d m;
  m << 0, -a.z(), a.y(), a.z(), 0, -a.x(), -a.y(), a.x(), 0;
  return m;
}

// Exact bound 2/ω_max of the linearised system: ω_max² is the largest eigenvalue of
// M^-1/2 K M^-1/2 over the free degrees of freedom. K is assembled from the bond law's own
// kinematics (DESIGN §2–3.3): relative contact-point displacement
//   s = (u_j - u_i) + l_j n × θ_j + l_i n × θ_i   (the integral of v_rel)
// with K̄_n A along n and K̄_s A across it, and relative rotation φ = θ_j - θ_i with K̄_s J about n
// and K̄_n I across it; lever arms l = R - U_n/2 at the current (unloaded) geometry.
double exact_bound(const core::System& s) {
  const auto& p = s.particles;
  const std::size_t n = p.size(), dof = 6 * n;
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(dof, dof);
  for (std::size_t b = 0; b < s.bonds.size(); ++b) {
    const std::uint32_t i = s.bonds.i[b], j = s.bonds.j[b];
    const auto bp = kernels::bond_params(s.materials.bond_models[s.bonds.model[b]], s.bonds.rbar[b],
                                         p.radius[i], p.radius[j]);
    Eigen::Vector3d dx(p.x[j] - p.x[i], p.y[j] - p.y[i], p.z[j] - p.z[i]);
    const double d = dx.norm();
    const Eigen::Vector3d nv = dx / d;
    const double un = p.radius[i] + p.radius[j] - d;
    const double li = p.radius[i] - 0.5 * un, lj = p.radius[j] - 0.5 * un;
    const Eigen::Matrix3d nn = nv * nv.transpose(), tt = Eigen::Matrix3d::Identity() - nn;
    Eigen::Matrix<double, 3, 12> bs = Eigen::Matrix<double, 3, 12>::Zero(), bw = bs;
    bs.block<3, 3>(0, 0) = -Eigen::Matrix3d::Identity();
    bs.block<3, 3>(0, 3) = li * skew(nv);
    bs.block<3, 3>(0, 6) = Eigen::Matrix3d::Identity();
    bs.block<3, 3>(0, 9) = lj * skew(nv);
    bw.block<3, 3>(0, 3) = -Eigen::Matrix3d::Identity();
    bw.block<3, 3>(0, 9) = Eigen::Matrix3d::Identity();
    const Eigen::Matrix3d ds = bp.kn_a * nn + bp.ks_a * tt, dw = bp.ks_j * nn + bp.kn_i * tt;
    const Eigen::Matrix<double, 12, 12> kl = bs.transpose() * ds * bs + bw.transpose() * dw * bw;
    const std::size_t at[2] = {6 * i, 6 * j};
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < 2; ++c) k.block(at[r], at[c], 6, 6) += kl.block(6 * r, 6 * c, 6, 6);
  }
  // Touching contacts (not bonded): K_n along n and K_s across it at the same lever arms.
  for (std::size_t c = 0; c < s.pairs.size(); ++c) {
    const std::uint32_t i = s.pairs.i[c], j = s.pairs.j[c];
    bool bonded = false;
    for (std::size_t b = 0; b < s.bonds.size(); ++b)
      bonded = bonded || (std::minmax(s.bonds.i[b], s.bonds.j[b]) == std::minmax(i, j));
    // To the image of j across a periodic face.
    Eigen::Vector3d dx(p.x[j] + s.pairs.sx[c] * s.domain.length(0) - p.x[i],
                       p.y[j] + s.pairs.sy[c] * s.domain.length(1) - p.y[i], p.z[j] - p.z[i]);
    const double d = dx.norm();
    const double un = p.radius[i] + p.radius[j] - d;
    if (bonded || un <= 0) continue;
    const Eigen::Vector3d nv = dx / d;
    const double li = p.radius[i] - 0.5 * un, lj = p.radius[j] - 0.5 * un;
    const core::Material& mi = s.materials.materials[p.material[i]];
    const core::Material& mj = s.materials.materials[p.material[j]];
    const double kn = core::series(mi.kn_of(p.radius[i]), mj.kn_of(p.radius[j]));
    const double ks = core::series(mi.ks_of(p.radius[i]), mj.ks_of(p.radius[j]));
    const Eigen::Matrix3d nn = nv * nv.transpose(), tt = Eigen::Matrix3d::Identity() - nn;
    Eigen::Matrix<double, 3, 12> bs = Eigen::Matrix<double, 3, 12>::Zero();
    bs.block<3, 3>(0, 0) = -Eigen::Matrix3d::Identity();
    bs.block<3, 3>(0, 3) = li * skew(nv);
    bs.block<3, 3>(0, 6) = Eigen::Matrix3d::Identity();
    bs.block<3, 3>(0, 9) = lj * skew(nv);
    const Eigen::Matrix3d ds = kn * nn + ks * tt;
    const Eigen::Matrix<double, 12, 12> kl = bs.transpose() * ds * bs;
    const std::size_t at[2] = {6 * i, 6 * j};
    for (int r = 0; r < 2; ++r)
      for (int c2 = 0; c2 < 2; ++c2) k.block(at[r], at[c2], 6, 6) += kl.block(6 * r, 6 * c2, 6, 6);
  }
  // Touching wall contacts: the particle alone, K_n along the wall normal, K_s across it at the
  // lever arm R - U_n.
  for (const core::Wall& w : s.walls)
    for (std::uint32_t q : w.idx) {
      const double un = p.radius[q] - w.distance(p.x[q], p.y[q], p.z[q]);
      if (un <= 0) continue;
      const Eigen::Vector3d nv(-w.normal[0], -w.normal[1], -w.normal[2]);  // into the wall
      const core::Material& m = s.materials.materials[p.material[q]];
      const double kn = core::series(w.kn, m.kn_of(p.radius[q]));
      const double ks = core::series(w.ks, m.ks_of(p.radius[q]));
      Eigen::Matrix<double, 3, 6> bs;
      bs.block<3, 3>(0, 0) = Eigen::Matrix3d::Identity();
      bs.block<3, 3>(0, 3) = -(p.radius[q] - un) * skew(nv);
      const Eigen::Matrix3d nn = nv * nv.transpose(), tt = Eigen::Matrix3d::Identity() - nn;
      k.block(6 * q, 6 * q, 6, 6) += bs.transpose() * (kn * nn + ks * tt) * bs;
    }
  std::vector<int> free_dof;
  std::vector<double> inv_sqrt_m;
  for (std::size_t q = 0; q < n; ++q) {
    if (p.flags[q] & (core::k_fixed | core::k_prescribed_velocity)) continue;
    for (int a = 0; a < 6; ++a) {
      free_dof.push_back(static_cast<int>(6 * q + a));
      inv_sqrt_m.push_back(std::sqrt(a < 3 ? p.inv_mass[q] : p.inv_inertia[q]));
    }
  }
  const int nf = static_cast<int>(free_dof.size());
  Eigen::MatrixXd a(nf, nf);
  for (int r = 0; r < nf; ++r)
    for (int c = 0; c < nf; ++c)
      a(r, c) = inv_sqrt_m[r] * k(free_dof[r], free_dof[c]) * inv_sqrt_m[c];
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(a, Eigen::EigenvaluesOnly);
  return 2.0 / std::sqrt(eig.eigenvalues().maxCoeff());
}

double kinetic(const core::System& s) {
  const auto& p = s.particles;
  double e = 0.0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    e += 0.5 / p.inv_mass[k] * (p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k] + p.vz[k] * p.vz[k]);
    if (p.rotation())
      e += 0.5 / p.inv_inertia[k] * (p.wx[k] * p.wx[k] + p.wy[k] * p.wy[k] + p.wz[k] * p.wz[k]);
  }
  return e;
}

// Integrates from zero displacement with small random velocities on every free degree of
// freedom (so that every mode, the fastest included, is excited) and returns max KE / KE(0).
double max_energy_ratio(core::System s, double dt, int steps) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  auto& p = s.particles;
  const double v = 1e-6;  // m/s: displacements ~1e-13 m, deep in the linear regime
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.flags[k] & core::k_fixed) continue;
    p.vx[k] = v * u(rng);
    p.vy[k] = v * u(rng);
    p.vz[k] = v * u(rng);
    p.wx[k] = v / k_r * u(rng);
    p.wy[k] = v / k_r * u(rng);
    p.wz[k] = v / k_r * u(rng);
  }
  s.dt = dt;
  s.prepare();
  const double e0 = kinetic(s);
  double worst = 1.0;
  try {
    for (int k = 0; k < steps && worst < 1e12; ++k) {
      s.advance();
      const double e = kinetic(s);
      worst = std::isfinite(e) ? std::max(worst, e / e0) : 1e300;
    }
  } catch (const std::exception&) {
    worst = 1e300;  // the run stopped itself as unstable
  }
  return worst;
}

// Bounded: for velocity Verlet on ẍ = -ω²x with x(0) = 0 the quadratic invariant
// hω²(1 - h²ω²/4) x² + h v² gives |v(t)| ≤ |v(0)| whenever hω < 2, mode by mode; the modes are
// M-orthogonal, so KE(t) ≤ KE(0). 1e-6 covers rounding and the (1e-10) geometric nonlinearity;
// a mode beyond the limit grows by |λ| > 1 per step and passes 1e6 within a few dozen steps.
constexpr double k_bounded = 1.0 + 1e-6;
constexpr double k_blown = 1e6;

void check_bounds(const core::System& base, const char* what) {
  core::System s = base;
  s.prepare();  // pair list for critical_time_step
  const double computed = core::critical_time_step(s);
  const double exact = exact_bound(s);
  std::printf("%s: Gershgorin %.6e s, exact 2/w_max %.6e s, ratio %.4f\n", what, computed, exact,
              computed / exact);
  // Gershgorin bounds ω_max² from above, so its step is never longer than the exact one.
  EXPECT_LE(computed, exact) << what;
  // ...but not uselessly short: row sums over at most two springs per DOF overshoot ω_max² by
  // less than a factor 4 here (a looser bound would waste steps).
  EXPECT_GT(computed, 0.5 * exact) << what;
  EXPECT_LT(max_energy_ratio(base, 0.9 * computed, 4000), k_bounded) << what;
  // Just below the exact limit still bounded (the bound is sharp, not just safe)...
  EXPECT_LT(max_energy_ratio(base, 0.98 * exact, 4000), k_bounded) << what;
  // ...and just above it the fastest mode runs away.
  EXPECT_GT(max_energy_ratio(base, 1.1 * exact, 2000), k_blown) << what;
}

TEST(TimeStep, BondedPairBoundAndStability) { check_bounds(bonded_line(2, 0), "bonded pair"); }

TEST(TimeStep, BondedChainBoundAndStability) {
  check_bounds(bonded_line(20, 0), "free chain of 20");
  check_bounds(bonded_line(20, core::k_fixed), "chain of 20, one end fixed");
}

TEST(TimeStep, TwoEqualSpheresOnOneNormalSpringIsSqrt2SqrtMOverK) {
  const double kn = 1e6;
  core::System s = make_system({elastic_material(kn, 0.0)}, 0.2 * k_r);
  s.particles.add(0, 0, 0, k_r, k_rho, 0);
  s.particles.add(2 * k_r - 1e-6, 0, 0, k_r, k_rho, 0);  // touching
  s.prepare();
  const double k = core::series(kn, kn);  // the pair's one spring
  const double m = mass(s, 0);
  // Two masses m on one spring k: ω² = 2k/m, limit 2/ω = √2 √(m/k); Gershgorin is exact for a
  // 2x2 system. 1e-12: a handful of roundings.
  const double expect = std::sqrt(2.0) * std::sqrt(m / k);
  EXPECT_NEAR(core::critical_time_step(s), expect, 1e-12 * expect);
}

// A bond installed across a gap has lever arms l = R - U_n/2 > R (DESIGN §2): its shear spring
// turns the spheres with the longer arm, and the bound must use it. Gap 0.8 R, a thin bond
// (λ̄ = 0.5: small bending and twisting springs) and κ̄ = 1, so that the shear–rotation modes
// are the fastest. With the arm R the bound came out 1.155x the exact limit (unsafe).
TEST(TimeStep, GappedBondUsesItsRealLeverArm) {
  core::System s = make_system({grain()}, 0.2 * k_r);
  core::BondModel b = bond_model();
  b.stiffness_ratio = 1.0;
  b.radius_multiplier = 0.5;
  b.gap_tolerance = 1.0;
  s.materials.bond_models = {b};
  s.particles.add(0, 0, 0, k_r, k_rho, 0);
  s.particles.add(2.8 * k_r, 0, 0, k_r, k_rho, 0);
  ASSERT_EQ(core::install_bonds(s), 1u);
  check_bounds(s, "bond across a 0.8 R gap");
}

// Until the next estimate a particle may meet a grain of another material. A soft, heavy shale
// grain and a stiff, light proppant grain, apart: each alone would be bounded by a partner of its
// own kind (old rule, k/m with the translational spring only). Brought into contact, the
// proppant grain's shear–rotation modes are faster than that: the bound estimated while they
// were apart must already be safe against the exact 2/ω_max of the touching pair.
TEST(TimeStep, BoundBeforeContactIsSafeForEveryMaterialPresent) {
  core::Material shale, proppant;
  shale.name = "shale";
  shale.density = 2500;
  shale.youngs_modulus = 10e9;
  shale.stiffness_ratio = 1.0;
  proppant.name = "proppant";
  proppant.density = 3000;
  proppant.youngs_modulus = 60e9;
  proppant.stiffness_ratio = 1.0;
  const double rs = 1e-3, rp = 0.3e-3;
  core::System apart = make_system({shale, proppant}, 0.1 * rp);
  apart.particles.add(0, 0, 0, rs, shale.density, 0);
  apart.particles.add(0.1, 0, 0, rp, proppant.density, 1);
  core::System touching = apart;
  touching.particles.x[1] = rs + rp - 1e-9;
  apart.prepare();
  touching.prepare();
  ASSERT_EQ(apart.pairs.size(), 0u);
  ASSERT_EQ(touching.pairs.size(), 1u);
  const double before = core::critical_time_step(apart);
  const double after = core::critical_time_step(touching);
  const double exact = exact_bound(touching);
  std::printf("[measured] two materials: bound apart %.4e s, touching %.4e s, exact %.4e s\n",
              before, after, exact);
  EXPECT_LE(before, exact) << "the bound estimated apart must be safe once they touch";
  EXPECT_LE(after, exact);
  // The worst-partner rule is a bound, not a guess: within a factor 4 of the exact limit (the
  // Gershgorin slack of one contact, see check_bounds).
  EXPECT_GT(before, 0.25 * exact);
  EXPECT_GT(after, 0.5 * exact);
}

// Real scenes against the exact limit of their touching contacts, bonds and wall contacts: the
// estimate (which also counts the pairs within the skin and a worst new partner) is safe, and
// within the issue's ~3x of the exact step. The contrast packs (radius ratio 5, proppant 10-50x
// stiffer than the shale grains on the small or the large grains) are where the former
// worst-partner rule, mixing the stiffest and lightest members of a material, was 3.5-3.7x
// too cautious.
TEST(TimeStep, RealScenesBoundAgainstExactLimit) {
  struct Scene {
    std::string name;
    core::System s;
  };
  std::vector<Scene> scenes;
  auto built = [](const std::string& text, const char* name) {
    core::System s;
    core::build_system(stability::spec_of(text, name), s);
    return s;
  };
  scenes.push_back({"granular pack", built(stability::pack_case(), "pack.toml")});
  scenes.push_back({"bonded block", built(stability::block_case(), "block.toml")});
  for (const double contrast : {10.0, 50.0})
    for (const bool small_stiff : {true, false}) {
      core::System s = built(stability::contrast_case(contrast), "contrast.toml");
      stability::assign_proppant(s, small_stiff);
      scenes.push_back({"contrast " + std::to_string(static_cast<int>(contrast)) + "x on the " +
                            (small_stiff ? "small" : "large") + " grains",
                        std::move(s)});
    }
  for (const Scene& sc : scenes) {
    const double est = core::critical_time_step(sc.s), exact = exact_bound(sc.s);
    std::printf("[measured] %s (%zu grains): estimate %.4e s, exact %.4e s, exact/estimate %.3f\n",
                sc.name.c_str(), sc.s.particles.size(), est, exact, exact / est);
    EXPECT_LE(est, exact) << sc.name;
    EXPECT_GE(est, exact / 3.0) << sc.name;
  }
}

}  // namespace
