// Stability stress tests (issue 13, item 2), the fast versions; bench/stability runs the larger
// ones. The Δt_crit estimate (DESIGN §3.7) against the largest stable step found by bisection,
// stiffness and size contrast, closure stress against the overlap limit, a bonded block failing
// past its peak, energy drift of an undamped pack, perturbation growth and bitwise repeatability,
// and the runtime guards on injected NaN and a particle shot out of the box.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>

#include "core/io/case_file.hpp"
#include "core/step/stage_runner.hpp"
#include "physics_util.hpp"
#include "test_stability_scenes.hpp"

using namespace fracdem;
using namespace fracdem::stability;

namespace {

const std::string k_profiles = std::string(FRACDEM_SOURCE_DIR) + "/profiles/";

#define EXPECT_HAS(msg, part) EXPECT_NE((msg).find(part), std::string::npos) << (msg)

// A built scene, walls stopped and damping off, every mode excited by random velocities small
// enough (1e-7 R per Δt_crit) that no contact opens or closes: the linear regime in which
// velocity Verlet's limit 2/ω_max is sharp.
core::System linear_scene(const core::CaseSpec& spec) {
  core::System s;
  core::build_system(spec, s);
  freeze_walls_undamped(s);
  random_velocities(s, 1e-7 * mean_radius(s) / core::critical_time_step(s), 17);
  return s;
}

void report(const char* scene, const Sweep& w) {
  std::printf(
      "[measured] %s: dt_crit %.4e s, largest stable %.3f x dt_crit (unstable at %.3f), %d "
      "trials\n",
      scene, w.dt_crit, w.factor, w.unstable, w.trials);
}

// ------------------------------------------------------------------ Δt sweep (item 1)

// The estimate is a Gershgorin bound on ω_max², so a step of 1.0 x Δt_crit must be stable; its
// slack is at most the row sum over the neighbours against the true eigenvalue, which for packs
// of 4-12 contacts per grain stays below 9 in ω² (3 in Δt): the issue's "at most ~3x too
// cautious". 2000 steps: an unstable mode grows by |λ| ≈ 1 + √δ per step (h²ω² = 4 + δ), so
// from rounding noise it passes the energy test within 2000 steps once δ > 1e-4; the bracket is
// narrowed to 2 %, coarser than that.
void expect_safe_and_tight(const char* scene, const core::CaseSpec& spec, std::uint64_t steps) {
  const core::System base = linear_scene(spec);
  const Sweep w = largest_stable(base, spec, steps, 0.02);
  report(scene, w);
  EXPECT_GE(w.factor, 1.0) << scene << ": unstable at the estimate itself: " << w.failure;
  EXPECT_LE(w.factor, 3.0) << scene << ": the estimate is more than 3x too cautious";
  EXPECT_FALSE(w.failure.empty()) << scene << ": no unstable step found";
}

TEST(Stability, DtSweepGranularPack) {
  expect_safe_and_tight("granular pack", spec_of(pack_case(), "pack.toml"), 2000);
}

TEST(Stability, DtSweepBondedBlock) {
  expect_safe_and_tight("bonded block", spec_of(block_case(), "block.toml"), 2000);
}

// The head-on impact has one contact and no rotation: only the normal mode is excited, whose
// exact limit √2 √(m/K) = 6.66 µs is 2.02x the estimate (3.30 µs), which also bounds the
// shear-rotation modes a glancing contact would excite (k_s = k_n here). A single collision
// lasts a few steps near the limit, so "unstable" means the bounce came out with more than twice
// its energy, or a guard stopped it (measured: from 1.68x); every trial covers the approach,
// contact and separation.
TEST(Stability, DtSweepImpact) {
  const core::CaseSpec spec = core::read_case_file(k_profiles + "impact.toml");
  core::System base;
  core::build_system(spec, base);
  const Sweep w = largest_stable(base, spec, 0, 0.02, 16.0, 1, 0.4e-3);
  report("impact", w);
  EXPECT_GE(w.factor, 1.0) << w.failure;
  EXPECT_LE(w.factor, 3.0) << "the estimate is more than 3x too cautious";
}

// ------------------------------------------------------------------ stiffness contrast (item 2)

// Proppant 10x and 50x stiffer than the shale grains, on the small grains of a pack of radius
// ratio 5 (light stiff grains against heavy soft ones: the fastest modes) or on the large ones:
// the linear sweep is stable at the estimate, which bounds every mixed contact's row.
TEST(Stability, StiffnessAndSizeContrastKeepTheEstimateSafe) {
  for (const double contrast : {10.0, 50.0})
    for (const bool small_stiff : {true, false}) {
      const core::CaseSpec spec = spec_of(contrast_case(contrast), "contrast.toml");
      core::System s;
      core::build_system(spec, s);
      const std::size_t mixed = assign_proppant(s, small_stiff);
      freeze_walls_undamped(s);
      random_velocities(s, 1e-7 * mean_radius(s) / core::critical_time_step(s), 5);
      const Sweep w = largest_stable(s, spec, 2000, 0.02);
      char name[96];
      std::snprintf(name, sizeof name,
                    "proppant %.0fx stiffer on the %s grains, %zu mixed contacts", contrast,
                    small_stiff ? "small" : "large", mixed);
      report(name, w);
      EXPECT_GT(mixed, 20u) << name;
      EXPECT_GE(w.factor, 1.0) << name << ": " << w.failure;
      EXPECT_FALSE(w.failure.empty()) << name << ": no unstable step found";
    }
}

}  // namespace

namespace {

// ------------------------------------------------------------------ closure stress (item 3)

}  // namespace

namespace {

// 100 MPa closure (2.5x the top level of profiles/embedment.toml) on sand grains between
// elasto-plastic shale grains (σ_y 400 MPa): no pair overlaps by more than the guard's limit, half
// the smaller radius (DESIGN §8), and no grain sinks into a platen that far.
TEST(Stability, ClosureStressOf100MPaKeepsOverlapsBelowTheLimit) {
  const core::CaseSpec spec = spec_of(closure_case("100 MPa", "95 GPa"), "closure.toml");
  core::System s;
  core::build_system(spec, s);
  assign_proppant(s, false);
  Overlaps worst;
  auto observe = [&](const core::System& q, const core::StageProgress& pr) {
    if (pr.stage_step % 50) return;
    const Overlaps o = max_overlaps(q);
    worst.pair = std::max(worst.pair, o.pair);
    worst.wall = std::max(worst.wall, o.wall);
  };
  const core::StageResult r = core::run_stage(s, spec, 0, observe);
  const core::Wall& lid = s.walls[1];
  std::printf(
      "[measured] closure at %.1f MPa (%s after %llu steps): max overlap %.2f %% of the smaller "
      "radius (pairs), %.2f %% of R (walls), plastic work %.3e J\n",
      lid.stress / 1e6, r.end_reason.c_str(), static_cast<unsigned long long>(r.steps),
      100 * worst.pair, 100 * worst.wall, s.energy.plastic);
  EXPECT_GT(lid.stress, 95e6) << "the servo must reach the closure stress";
  EXPECT_LT(worst.pair, 0.5);
  EXPECT_LT(worst.wall, 0.5);
}

// Grains 100-300x softer (0.3 GPa) cannot carry 100 MPa: the overlap guard stops the run
// (RunFailure: exit status 3 in the driver) naming the pair, its materials, how far past the
// limit, and what to change. (Both materials soft: the step is 10x longer, the lid gets there
// in a few thousand steps.)
TEST(Stability, ClosureOnTooSoftGrainsStopsAtTheOverlapLimitNamingThePair) {
  const core::CaseSpec spec = spec_of(
      closure_case("100 MPa", "0.3 GPa"), "closure.toml",
      {"material.shale.youngs_modulus=\"0.3 GPa\"", "stage.0.walls.lid.max_speed=\"20 m/s\""});
  core::System s;
  core::build_system(spec, s);
  assign_proppant(s, false);
  try {
    core::run_stage(s, spec, 0, nullptr);
    ADD_FAILURE() << "soft grains carried 100 MPa at wall stress " << s.walls[1].stress;
  } catch (const core::RunFailure& e) {
    const std::string msg = e.what();
    std::printf("[measured] soft grains: %s\n", msg.c_str());
    EXPECT_HAS(msg, "stage 'closure', step ");
    EXPECT_HAS(msg, "particles ");
    EXPECT_HAS(msg, "of the smaller radius (limit 50 %)");
    EXPECT_HAS(msg, "(material");
    EXPECT_HAS(msg, "youngs_modulus");
  }
}

// One soft grain squeezed between the floor and a servo lid at 2 MPa: no pair exists, only the
// two wall contacts, each needing an overlap of R (F = σA = 2 N on k_n = 1e3 N/m, the walls adding
// no compliance). The wall check of the overlap guard stops it at half the radius, naming the
// grain, the wall and what to stiffen. Without it the grain was pushed through the floor and only
// the box guard caught it, 440 steps later, as "left the [domain] box".
TEST(Stability, GrainPressedIntoAWallStopsAtTheOverlapLimit) {
  const std::string text = R"([simulation]
name = "squeeze"

[[material]]
name = "soft"
kn = "1e3 N/m"
damping = 0.7

[domain]
lo = ["-3 mm", "-3 mm", "-1 mm"]
hi = ["3 mm", "3 mm", "3 mm"]

[[generate]]
kind = "sphere"
material = "soft"
radius = "1 mm"
position = [0, 0, "1 mm"]

[[wall]]
name = "floor"
point = [0, 0, 0]
normal = [0, 0, 1]

[[wall]]
name = "lid"
point = [0, 0, "2 mm"]
normal = [0, 0, -1]
area = "1 mm^2"

[[stage]]
name = "squeeze"
steps = 200000
check_interval = 10
[stage.walls.lid]
motion = "servo"
target_stress = "2 MPa"
max_speed = "1 m/s"
)";
  const core::CaseSpec spec = spec_of(text, "squeeze.toml");
  core::System s;
  core::build_system(spec, s);
  try {
    core::run_stage(s, spec, 0, nullptr);
    ADD_FAILURE() << "the grain was squeezed to lid stress " << s.walls[1].stress;
  } catch (const core::RunFailure& e) {
    const std::string msg = e.what();
    std::printf("[measured] squeezed grain: %s\n", msg.c_str());
    EXPECT_HAS(msg, "stage 'squeeze', step ");
    EXPECT_HAS(msg, "particle 0 (material 'soft') overlaps wall '");
    EXPECT_HAS(msg, "% of its radius (limit 50 %)");
    EXPECT_HAS(msg, "youngs_modulus or kn");
  }
}

// ------------------------------------------------------------------ sudden failure (item 4)

// The bonded block, undamped and brittle, crushed at 1 m/s until its stress has dropped to 30 %
// of its peak (at 50 % the cascade's length depends on the trajectory: 273 -> 510 breaks at the
// old Δt_crit bound, 309 -> 421 at the tightened one): the bonds break in a cascade and the
// released strain energy turns into motion, yet the energy account closes at every check, the
// kinetic energy stays below the work done on the block (nothing can give more) and no guard fires.
// The residual bound: O(Δt²) defects of the trapezoid at each break, slip and contact kink
// (tests/test_energy_ledger.cpp measured 6e-5 of the energy put in at safety 0.2 with damping);
// 1e-3 of the energy put in here.
TEST(Stability, BondedBlockPastItsPeakBreaksWithoutEnergyBlowUp) {
  const core::CaseSpec spec = spec_of(
      block_case(), "failure.toml",
      {"stage.0.name=\"crush\"", "stage.0.steps=80000", "stage.0.peak_drop=0.3",
       "stage.0.peak_drop_wall=\"top\"", "stage.0.check_interval=50",
       "stage.0.walls.top.motion=\"velocity\"", "stage.0.walls.top.velocity=[0, 0, \"-1 m/s\"]"});
  core::System s;
  core::build_system(spec, s);
  s.update_energy();
  const double e0 = s.energy.total() - s.energy.work_in();
  double worst = 0.0, peak = 0.0, max_ke_share = 0.0;
  std::size_t broken_at_peak = 0;
  auto observe = [&](const core::System& q, const core::StageProgress& pr) {
    if (pr.stage_step % 50) return;
    const core::Energy& e = q.energy;  // recounted at this check (track_energy)
    const double put_in = e0 + e.work_in();
    const double r = e0 + e.work_in() - e.total() - e.dissipated();
    worst = std::max(worst, std::abs(r) / put_in);
    max_ke_share = std::max(max_ke_share, e.kinetic / put_in);
    if (q.walls[1].stress > peak) {
      peak = q.walls[1].stress;
      broken_at_peak = q.bonds_broken;
    }
  };
  const core::StageResult r = core::run_stage(s, spec, 0, observe);
  std::printf(
      "[measured] block past its peak (%s, %llu steps): peak %.1f MPa with %zu bonds broken, "
      "%zu at the end of %zu; max |residual| %.2e of the energy put in, kinetic energy up to "
      "%.3f of it\n",
      r.end_reason.c_str(), static_cast<unsigned long long>(r.steps), peak / 1e6, broken_at_peak,
      s.bonds_broken, s.bonds_broken + s.bonds.size(), worst, max_ke_share);
  EXPECT_EQ(r.end_reason, "peak drop");
  EXPECT_GT(s.bonds_broken, broken_at_peak + broken_at_peak / 2)
      << "the breaks must cascade past the peak";
  EXPECT_LT(worst, 1e-3);
  EXPECT_LT(max_ke_share, 1.0);
}

// ------------------------------------------------------------------ long runs (item 5)

// A bonded two-grain fragment flying free after the peak, local damping on: its bond's shear and
// bending state decay geometrically to ~1e-154, |.|² subnormal. Carried into the new plane,
// that state was rescaled by √(|old|²/|in-plane|²), and the AVX-512 refined reciprocal of a
// subnormal is NaN (its estimate overflows), where IEEE division is finite: the 10-across UCS
// case of seed 11 at safety 0.9 stopped at step 16 819 with "particle id 84 has a non-finite
// position or velocity" (bond 84-383, bending moment NaN). Here: bonds and frictional contacts
// whose shear force and bending moment hold 1e-155 per component, one step on every kernel.
TEST(Stability, DecayedSubnormalHistoriesStayFiniteOnEveryKernel) {
  constexpr double r = 1e-3, rho = 2650;
  const int n = 17;                // 16 bonds or 16 contacts: whole SIMD batches and a tail
  constexpr double tiny = 1e-155;  // |.|² = 2e-310, subnormal
  for (const kernels::Isa isa : {kernels::Isa::scalar, kernels::Isa::avx2, kernels::Isa::avx512}) {
    if (!kernels::isa_supported(isa)) continue;
    const std::string what = kernels::isa_name(isa);
    for (const bool bonded : {true, false}) {
      core::System s = test::make_system({test::elastic_material(1e5, 1e5, 0.5, rho)}, 0.2 * r);
      s.kernel_request = what;
      if (bonded) {
        core::BondModel bm;
        bm.bond_modulus = 20e9;
        bm.stiffness_ratio = 2.5;
        bm.gap_tolerance = 0.01;
        bm.tensile_strength = 1e6;
        bm.cohesion = 1e6;
        s.materials.bond_models = {bm};
      }
      // Bonded: gaps of 1e-3 R; else touching, overlaps of 1e-6 R.
      for (int k = 0; k < n; ++k)
        s.particles.add(k * (2 * r + (bonded ? 1e-3 : -1e-6) * r), 0, 0, r, rho, 0);
      if (bonded) {
        ASSERT_EQ(core::install_bonds(s), std::size_t(n - 1));
      }
      s.prepare();
      s.dt = 0.1 * core::critical_time_step(s);
      for (std::size_t b = 0; b < s.bonds.size(); ++b) {
        s.bonds.s_y[b] = s.bonds.s_z[b] = tiny;
        s.bonds.b_y[b] = s.bonds.b_z[b] = tiny;
      }
      std::size_t touching = 0;
      for (std::size_t c = 0; c < s.pairs.size(); ++c)
        if (s.pairs.active[c]) {
          s.pairs.fs_y[c] = s.pairs.fs_z[c] = tiny;
          ++touching;
        }
      if (!bonded) {
        ASSERT_GE(touching, std::size_t(n - 1));
      }
      s.advance();
      EXPECT_EQ(s.bonds_broken, 0u) << what;
      for (std::size_t b = 0; b < s.bonds.size(); ++b)
        for (double v : {s.bonds.s_y[b], s.bonds.s_z[b], s.bonds.b_y[b], s.bonds.b_z[b]})
          ASSERT_TRUE(std::isfinite(v)) << what << ": bond " << b;
      for (std::size_t c = 0; c < s.pairs.size(); ++c)
        for (double v : {s.pairs.fs_x[c], s.pairs.fs_y[c], s.pairs.fs_z[c]})
          ASSERT_TRUE(std::isfinite(v)) << what << ": pair " << c;
      const auto& p = s.particles;
      for (std::size_t k = 0; k < p.size(); ++k) {
        for (double v : {p.vx[k], p.vy[k], p.vz[k]})
          ASSERT_TRUE(std::isfinite(v))
              << what << (bonded ? " bonded" : " contacts") << ": particle " << k;
        if (p.rotation()) {
          for (double v : {p.wx[k], p.wy[k], p.wz[k]})
            ASSERT_TRUE(std::isfinite(v))
                << what << (bonded ? " bonded" : " contacts") << ": particle " << k;
        }
      }
    }
  }
}

// An undamped, frictionless pack (elastic contacts opening and closing: random velocities of
// 1e-3 R per Δt_crit move a grain by more than the 0.1 % overlaps in a contact period). Each
// contact event leaves an energy error of random sign ∝ (ωΔt)² (next test), so one run's error
// is a random walk whose ratio between two Δt is a poor statistic (one run at 2e4 steps gave
// 5.1 before the Δt_crit bound was tightened and 2.9 after). Over 4 random starts, each Δt run
// for the same simulated time: the error stays below a bound and its rms falls with Δt like
// Δt² (4 per halving). The 1e6-step runs are in bench/stability.
TEST(Stability, UndampedPackEnergyErrorIsBoundedAndScalesAsDtSquared) {
  const core::CaseSpec spec = spec_of(pack_case(1.5, 0.0), "elastic.toml");
  core::System s;
  core::build_system(spec, s);
  freeze_walls_undamped(s);
  const double dt_crit = core::critical_time_step(s);
  double ss_coarse = 0.0, ss_fine = 0.0, worst = 0.0;
  for (const std::uint64_t seed : {23u, 24u, 25u, 26u}) {
    core::System q = s;
    random_velocities(q, 1e-3 * mean_radius(q) / dt_crit, seed);
    const Drift coarse = energy_drift(q, 0.2 * dt_crit, 10000, 100);
    const Drift fine = energy_drift(q, 0.1 * dt_crit, 20000, 100);
    ss_coarse += coarse.end_rel * coarse.end_rel;
    ss_fine += fine.end_rel * fine.end_rel;
    worst = std::max(worst, coarse.max_rel);
  }
  const double ratio = std::sqrt(ss_coarse / ss_fine);
  std::printf(
      "[measured] undamped pack, %zu grains, 4 starts, equal time (1e4 steps at safety 0.2, 2e4 "
      "at 0.1): rms end error %.3e / %.3e, ratio %.2f; max |dE|/E at 0.2 %.3e\n",
      s.particles.size(), std::sqrt(ss_coarse / 4), std::sqrt(ss_fine / 4), ratio, worst);
  // Bound: 4x the largest measured at safety 0.2 before the tightened Δt_crit (4.8e-5).
  EXPECT_LT(worst, 2e-4);
  // Δt² gives 4, Δt 2; with 4 starts the rms is known to ~±35 %.
  EXPECT_GT(ratio, 2.6) << "the error must fall like Δt², not Δt";
}

// Why a long undamped run has no clean Δt² drift law (bench/stability "drift"): the linear contact
// force k max(0, overlap) has a kink at the contact edge, where velocity Verlet's modified
// energy does not carry over. Each contact onset and end leaves an energy error of random sign
// and size O((ωΔt)²) of the collision's energy, set by where the edge falls between two steps
// and by the contact duration modulo Δt. One head-on collision of two equal frictionless spheres
// (exact: elastic, E_after = E_before), 4000 trials per Δt with the phase of the edge and the
// spring (×0.5-2, so the duration modulo Δt) drawn at random: the rms error falls like Δt²
// (measured 4.16x and 4.00x) and its mean is within a standard error of 0 (measured): over many
// events the errors add as a random walk, growing like √N, not as a drift.
TEST(Stability, ContactEventEnergyErrorIsUnbiasedAndScalesAsDtSquared) {
  constexpr double r = 1e-3, kn0 = 1e5, v = 0.1;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  struct Stats {
    double rms = 0, mean = 0, sem = 0;
  };
  auto run = [&](double safety) {
    const int trials = 4000;
    double sum = 0, sum2 = 0;
    for (int t = 0; t < trials; ++t) {
      const double kn = kn0 * std::exp(std::log(0.5) + u(rng) * std::log(4.0));
      core::System s = test::make_system({test::elastic_material(kn, 0.0)}, 0.2 * r);
      s.particles.add(0, 0, 0, r, 2650, 0);
      s.particles.add(2 * r + 1e-6 * r, 0, 0, r, 2650, 0);  // apart: the step bounds the contact
      s.prepare();
      const double m = test::mass(s, 0);
      // Two spheres on the pair's spring: the exact limit √2 √(m/k) (TimeStep tests), of the
      // middle spring kn0, so that the contact duration modulo Δt varies with kn.
      s.dt = safety * std::sqrt(2.0) * std::sqrt(m / core::series(kn0, kn0));
      const double gap = (1.0 + u(rng)) * 2 * v * s.dt;  // the edge at a random phase
      s.particles.x[1] = 2 * r + gap;
      s.particles.vx[0] = v;
      s.particles.vx[1] = -v;
      s.prepare();
      const double e0 = mechanical_energy(s);
      while (!(s.particles.vx[0] < 0 && s.particles.x[1] - s.particles.x[0] > 2 * r + gap))
        s.advance();
      const double e = (mechanical_energy(s) - e0) / e0;
      sum += e;
      sum2 += e * e;
    }
    Stats st;
    st.mean = sum / trials;
    st.rms = std::sqrt(sum2 / trials);
    st.sem = std::sqrt((sum2 / trials - st.mean * st.mean) / trials);
    return st;
  };
  const Stats a = run(0.2), b = run(0.1), c = run(0.05);
  std::printf(
      "[measured] one collision, energy error rms (mean ± s.e.): safety 0.2 %.3e (%.1e ± %.1e), "
      "0.1 %.3e (%.1e ± %.1e), 0.05 %.3e (%.1e ± %.1e); ratios %.2f %.2f\n",
      a.rms, a.mean, a.sem, b.rms, b.mean, b.sem, c.rms, c.mean, c.sem, a.rms / b.rms,
      b.rms / c.rms);
  // Δt²: 4 per halving; 4000 trials give each rms to ~±3 %, so 3.4-4.7 (Δt would give 2, Δt³ 8).
  for (const double q : {a.rms / b.rms, b.rms / c.rms}) {
    EXPECT_GT(q, 3.4);
    EXPECT_LT(q, 4.7);
  }
  // Unbiased: the mean within 4 standard errors of 0 and below 5 % of the rms (a bias of f·rms
  // per event would overtake the random walk after 1/f² events).
  for (const Stats& st : {a, b, c}) {
    EXPECT_LT(std::abs(st.mean), 4 * st.sem);
    EXPECT_LT(std::abs(st.mean), 0.05 * st.rms);
  }
}

// ------------------------------------------------------------------ perturbations (item 6)

// Two runs of one scene from one state are the same operations in the same order: bitwise equal.
TEST(Stability, IdenticalRunsAreBitwiseEqual) {
  const core::CaseSpec spec = spec_of(pack_case(1.5, 0.5), "twice.toml");
  core::System s;
  core::build_system(spec, s);
  random_velocities(s, 1e-3 * mean_radius(s) / core::critical_time_step(s), 29);
  s.dt = 0.2 * core::critical_time_step(s);
  core::System a = s, b = s;
  for (int q = 0; q < 3000; ++q) {
    a.advance();
    b.advance();
  }
  ASSERT_EQ(a.particles.size(), b.particles.size());
  ASSERT_EQ(a.particles.rotation(), b.particles.rotation());
  const std::size_t n = a.particles.size() * sizeof(double);
  for (auto col : {&core::ParticleStore::x, &core::ParticleStore::y, &core::ParticleStore::z,
                   &core::ParticleStore::vx, &core::ParticleStore::vy, &core::ParticleStore::vz,
                   &core::ParticleStore::wx, &core::ParticleStore::wy, &core::ParticleStore::wz})
    if (!(a.particles.*col).empty()) {  // no spins without rotation (System::fit_columns)
      EXPECT_EQ(std::memcmp((a.particles.*col).data(), (b.particles.*col).data(), n), 0);
    }
  EXPECT_EQ(a.energy.friction, b.energy.friction);
}

// A 1e-12 perturbation of every position and velocity of an elastic gas grows like the physical
// chaos of colliding spheres, no faster. Each collision turns a displacement δ into an angle
// ~δ/R that the next free flight ℓ turns into ~ℓδ/R, so the largest Lyapunov exponent of a
// dilute hard-sphere gas is λ = ν (ln(1/(nσ³)) + O(1)), ν the collision rate per grain, n the
// number density, σ the diameter (van Beijeren, Dorfman, Dellago & Posch). A numerical
// instability would grow per step, not per collision: its exponent would scale like 1/Δt. So:
// λ within a factor 2 of ν ln(1/(nσ³)) (the O(1) term is not known exactly for soft spheres),
// and the same λ at half the step (±25 %: the fit over a random process).
TEST(Stability, PerturbationsGrowAtThePhysicalChaoticRate) {
  const core::CaseSpec spec = spec_of(gas_case(200), "gas.toml");
  core::System s;
  core::build_system(spec, s);
  random_velocities(s, 1.0, 31);
  const double dt = 0.2 * core::critical_time_step(s);
  const Growth g = perturbation_growth(s, dt, 40000, 200, 1e-12, 37);
  const Growth h = perturbation_growth(s, 0.5 * dt, 80000, 400, 1e-12, 37);
  std::printf(
      "[measured] gas: collision rate %.1f /s per grain, free path %.3f mm (%.1f R), "
      "exponent %.1f /s (fitted %.2e..%.2e s; %.1f /s at half the step), nu ln(1/(n s^3)) %.1f "
      "/s, ratio %.2f; distance %.2e -> %.2e\n",
      g.collision_rate, 1e3 * g.free_path, g.free_path / mean_radius(s), g.exponent, g.fit_from,
      g.fit_to, h.exponent, g.predicted, g.exponent / g.predicted, g.d0, g.d_end);
  EXPECT_GT(g.fit_to - g.fit_from, 0.0) << "no exponential phase to fit";
  EXPECT_LT(g.exponent, 2.0 * g.predicted);
  EXPECT_GT(g.exponent, 0.5 * g.predicted);
  EXPECT_NEAR(h.exponent, g.exponent, 0.25 * g.exponent) << "the exponent must not scale with dt";
}

// ------------------------------------------------------------------ guards (item 7)

// Injected mid-run at step 105: a NaN velocity, and a grain shot out of the box (put 3 R beyond
// its lid: more than a step of any stable run can carry it). The NaN stops the next step (the
// neighbour check sees it), the escape the next guard check (every 10 steps), each naming the
// particle id.
TEST(Stability, GuardsStopOnInjectedNaNAndOnAParticleShotOutOfTheBox) {
  const core::CaseSpec spec =
      core::read_case_file(k_profiles + "impact.toml", {"stage.0.check_interval=10"});
  for (const bool nan : {true, false}) {
    core::System s;
    core::build_system(spec, s);
    std::string id;
    auto inject = [&](const core::System& q, const core::StageProgress& pr) {
      if (pr.stage_step != 105) return;
      auto& p = const_cast<core::System&>(q).particles;  // a fault from outside the engine
      id = std::to_string(p.id[0]);
      if (nan)
        p.vy[0] = std::nan("");
      else
        p.z[0] = q.domain.hi[2] + 3 * p.radius[0];
    };
    try {
      core::run_stage(s, spec, 0, inject);
      ADD_FAILURE() << (nan ? "NaN" : "escape") << " went unnoticed";
    } catch (const core::RunFailure& e) {
      const std::string msg = e.what();
      std::printf("[measured] %s: %s\n", nan ? "NaN" : "escape", msg.c_str());
      EXPECT_HAS(msg, "stage 'impact'");
      EXPECT_LE(s.step, 110u);
      if (nan) {
        EXPECT_HAS(msg, "particle id " + id + " has a non-finite position or velocity");
      } else {
        EXPECT_HAS(msg, "step 110, t = ");
        EXPECT_HAS(msg, "particle " + id + " left the [domain] box along axis 2");
      }
    }
  }
}

}  // namespace
