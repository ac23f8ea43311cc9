// Stability stress tests (issue 13, item 2), the fast versions; bench/stability runs the larger
// ones. The Δt_crit estimate (DESIGN §3.7) against the largest stable step found by bisection,
// stiffness and size contrast, closure stress against the overlap limit, a bonded block failing
// past its peak, energy drift of an undamped pack, perturbation growth and bitwise repeatability,
// and the runtime guards on injected NaN and a particle shot out of the box.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include "core/case_file.hpp"
#include "core/stage_runner.hpp"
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
// exact limit is √2 √(m/K) = 3.28 µs (2.92 µs the estimate, which also bounds the shear-rotation
// modes a glancing contact would excite: k_s = k_n here). A single collision is a few steps at
// most near the limit, so "unstable" means the bounce gained energy beyond twice its own or a
// guard stopped it; the run covers the approach, contact and separation at every step tried.
TEST(Stability, DtSweepImpact) {
  const core::CaseSpec spec = core::read_case_file(k_profiles + "impact.toml");
  core::System base;
  core::build_system(spec, base);
  const Sweep w = largest_stable(base, spec, 0, 0.02, 16.0, 1, 0.4e-3);
  report("impact", w);
  EXPECT_GE(w.factor, 1.0) << w.failure;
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

// profiles/embedment.toml in a 1.6 mm x 1.6 mm cell with 0.6 mm blocks (about 230 shale and 40
// sand grains), seated at 1 MPa, then servo-loaded to `stress`.
core::CaseSpec small_cell(const std::string& stress, const std::vector<std::string>& extra = {}) {
  std::vector<std::string> sets{"domain.hi=[\"1.6 mm\", \"1.6 mm\", \"5.3 mm\"]",
                                "generate.0.hi=[\"1.6 mm\", \"1.6 mm\", \"0.6 mm\"]",
                                "generate.1.lo=[0, 0, \"0.6 mm\"]",
                                "generate.1.hi=[\"1.6 mm\", \"1.6 mm\", \"3.8 mm\"]",
                                "generate.2.lo=[0, 0, \"3.8 mm\"]",
                                "generate.2.hi=[\"1.6 mm\", \"1.6 mm\", \"4.4 mm\"]",
                                "wall.0.area=\"2.56 mm^2\"",
                                "wall.1.area=\"2.56 mm^2\"",
                                "wall.1.point=[0, 0, \"4.4 mm\"]",
                                "stage.1.walls.top.target_stress=\"" + stress + "\"",
                                "stage.1.name=\"closure\""};
  sets.insert(sets.end(), extra.begin(), extra.end());
  core::CaseSpec spec = core::read_case_file(k_profiles + "embedment.toml", sets);
  spec.stages.resize(2);
  return spec;
}

}  // namespace

namespace {

// The closure stress of the fracture cell raised to 100 MPa (2.5x the profile's top level): the
// shale contacts yield (σ_y 400 MPa) and the sand grains press into the faces, yet no pair
// overlaps by more than the guard's limit, half the smaller radius (DESIGN §8), and no grain
// sinks into a platen that far. Measured: the largest pair overlap is a few % of R.
TEST(Stability, ClosureStressOf100MPaKeepsOverlapsBelowTheLimit) {
  const core::CaseSpec spec = small_cell("100 MPa", {"stage.1.steps=60000"});
  core::System s;
  core::build_system(spec, s);
  Overlaps worst;
  auto observe = [&](const core::System& q, const core::StageProgress& pr) {
    if (pr.stage_step % 100) return;
    const Overlaps o = max_overlaps(q);
    worst.pair = std::max(worst.pair, o.pair);
    worst.wall = std::max(worst.wall, o.wall);
  };
  core::run_stage(s, spec, 0, observe);
  const core::StageResult r = core::run_stage(s, spec, 1, observe);
  const core::Wall& top = s.walls[1];
  std::printf(
      "[measured] cell at %.1f MPa (%s after %llu steps): max overlap %.2f %% of the smaller "
      "radius (pairs), %.2f %% of R (walls)\n",
      top.stress / 1e6, r.end_reason.c_str(), static_cast<unsigned long long>(r.steps),
      100 * worst.pair, 100 * worst.wall);
  EXPECT_GT(top.stress, 95e6) << "the servo must reach the closure stress";
  EXPECT_LT(worst.pair, 0.5);
  EXPECT_LT(worst.wall, 0.5);
}

// Grains 300x softer than sand (0.3 GPa) cannot carry 100 MPa: the overlap guard stops the run
// (RunFailure: exit status 3 in the driver) naming the pair, how far past the limit, and what
// to change.
TEST(Stability, ClosureOnTooSoftGrainsStopsAtTheOverlapLimitNamingThePair) {
  const core::CaseSpec spec =
      small_cell("100 MPa", {"material.sand.youngs_modulus=\"0.3 GPa\"", "stage.1.steps=60000"});
  core::System s;
  core::build_system(spec, s);
  core::run_stage(s, spec, 0, nullptr);
  try {
    core::run_stage(s, spec, 1, nullptr);
    ADD_FAILURE() << "soft grains carried 100 MPa at wall stress " << s.walls[1].stress;
  } catch (const core::RunFailure& e) {
    const std::string msg = e.what();
    std::printf("[measured] soft grains: %s\n", msg.c_str());
    EXPECT_HAS(msg, "stage 'closure', step ");
    EXPECT_HAS(msg, "particles ");
    EXPECT_HAS(msg, "of the smaller radius (limit 50 %)");
    EXPECT_HAS(msg, "'sand'");
    EXPECT_HAS(msg, "youngs_modulus");
  }
}

// ------------------------------------------------------------------ sudden failure (item 4)

// The bonded block, undamped and brittle, crushed at 1 m/s until its stress has dropped to half
// its peak: the bonds break in a cascade and the released strain energy turns into motion, yet
// the energy account closes at every check, the kinetic energy stays below the work done on the
// block (nothing can give more) and no guard fires. The residual bound: O(Δt²) defects of the
// trapezoid at each break, slip and contact kink (tests/test_energy_ledger.cpp measured 6e-5 of
// the energy put in at safety 0.2 with damping); 1e-3 of the energy put in here.
TEST(Stability, BondedBlockPastItsPeakBreaksWithoutEnergyBlowUp) {
  const core::CaseSpec spec = spec_of(
      block_case(), "failure.toml",
      {"stage.0.name=\"crush\"", "stage.0.steps=80000", "stage.0.peak_drop=0.5",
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
  EXPECT_GT(s.bonds_broken, 2 * broken_at_peak + 20) << "the breaks must cascade past the peak";
  EXPECT_LT(worst, 1e-3);
  EXPECT_LT(max_ke_share, 1.0);
}

// ------------------------------------------------------------------ long runs (item 5)

// An undamped, frictionless pack (elastic contacts opening and closing: random velocities of
// 1e-3 R per Δt_crit move a grain by more than the 0.1 % overlaps in a contact period). Velocity
// Verlet conserves a modified energy to O(Δt²): the energy error of the safety-0.2 run is
// bounded and about 4x that of the safety-0.1 run. The 1e6-step runs are in bench/stability.
TEST(Stability, UndampedPackEnergyErrorIsBoundedAndScalesAsDtSquared) {
  const core::CaseSpec spec = spec_of(pack_case(1.5, 0.0), "elastic.toml");
  core::System s;
  core::build_system(spec, s);
  freeze_walls_undamped(s);
  const double dt_crit = core::critical_time_step(s);
  random_velocities(s, 1e-3 * mean_radius(s) / dt_crit, 23);
  const Drift coarse = energy_drift(s, 0.2 * dt_crit, 20000, 100);
  const Drift fine = energy_drift(s, 0.1 * dt_crit, 20000, 100);
  std::printf(
      "[measured] undamped pack, %zu grains, 2e4 steps: safety 0.2 max |dE|/E %.3e (drift "
      "%.2e), safety 0.1 max %.3e (drift %.2e), ratio %.2f\n",
      s.particles.size(), coarse.max_rel, coarse.drift_rel, fine.max_rel, fine.drift_rel,
      coarse.max_rel / fine.max_rel);
  EXPECT_LT(coarse.max_rel, 1e-2);
  EXPECT_GT(coarse.max_rel / fine.max_rel, 2.8) << "the error must fall like Δt², not Δt";
  EXPECT_LT(coarse.max_rel / fine.max_rel, 5.7);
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
  const std::size_t n = a.particles.size() * sizeof(double);
  for (auto col : {&core::ParticleStore::x, &core::ParticleStore::y, &core::ParticleStore::z,
                   &core::ParticleStore::vx, &core::ParticleStore::vy, &core::ParticleStore::vz,
                   &core::ParticleStore::wx, &core::ParticleStore::wy, &core::ParticleStore::wz})
    EXPECT_EQ(std::memcmp((a.particles.*col).data(), (b.particles.*col).data(), n), 0);
  EXPECT_EQ(a.energy.friction, b.energy.friction);
}

// A 1e-12 perturbation of every position and velocity of an elastic gas grows like the physical
// chaos of colliding spheres, no faster: each collision turns a displacement δ into an angle
// ~δ/R, which the next free flight ℓ turns into a displacement ~ℓδ/R, so ln δ grows by ~ln(ℓ/R)
// per collision, λ ≈ ν ln(ℓ/R) with ν the collision rate per grain (Krylov; hard-sphere gas
// simulations give the same form). A numerical instability would outgrow it by far (rounding
// noise amplified per step, not per collision). Bound: 2x the estimate (the constant of the
// form is not exact); the measured exponent must also be a sizeable fraction of it (0.3x), or
// the perturbation did not grow by the physics at all.
TEST(Stability, PerturbationsGrowAtThePhysicalChaoticRate) {
  const core::CaseSpec spec = spec_of(gas_case(200), "gas.toml");
  core::System s;
  core::build_system(spec, s);
  random_velocities(s, 1.0, 31);
  const double dt = 0.2 * core::critical_time_step(s);
  const Growth g = perturbation_growth(s, dt, 40000, 200, 1e-12, 37);
  std::printf(
      "[measured] gas: collision rate %.1f /s per grain, free path %.3f mm (%.1f R), "
      "exponent %.1f /s (fitted %.2e..%.2e s), nu ln(l/R) %.1f /s, ratio %.2f; distance "
      "%.2e -> %.2e\n",
      g.collision_rate, 1e3 * g.free_path, g.free_path / mean_radius(s), g.exponent, g.fit_from,
      g.fit_to, g.predicted, g.exponent / g.predicted, g.d0, g.d_end);
  EXPECT_GT(g.fit_to - g.fit_from, 0.0) << "no exponential phase to fit";
  EXPECT_LT(g.exponent, 2.0 * g.predicted);
  EXPECT_GT(g.exponent, 0.3 * g.predicted);
}

// ------------------------------------------------------------------ guards (item 7)

// Injected mid-run: a NaN velocity, and a grain shot out of the box at 1 km/s. Each stops the
// stage at the next check (every 10 steps) naming the step and the particle id.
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
        p.vz[0] = 1e3;
    };
    try {
      core::run_stage(s, spec, 0, inject);
      ADD_FAILURE() << (nan ? "NaN" : "escape") << " went unnoticed";
    } catch (const core::RunFailure& e) {
      const std::string msg = e.what();
      std::printf("[measured] %s: %s\n", nan ? "NaN" : "escape", msg.c_str());
      EXPECT_HAS(msg, "stage 'impact'");
      if (nan) {
        EXPECT_HAS(msg, "step 110: particle id " + id + " has a non-finite position or velocity");
      } else {
        EXPECT_HAS(msg, "particle " + id + " left the [domain] box along axis 2");
      }
    }
  }
}

}  // namespace
