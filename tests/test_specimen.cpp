// Specimens (kind = "specimen", DESIGN §4) and the tests run on them: the builder's geometry
// (height/width 2, the radius ratio, cylinder and disc trimming, bonds per particle) and its
// determinism; then small versions of the shipped profiles run in-process through the stage
// runner and the measurement module: a UCS test gives a finite positive E, 0 < nu < 0.5 and a
// positive UCS; E scales linearly with the grain and bond moduli, UCS with the bond strengths;
// nu rises with the stiffness ratio k_n/k_s;
// E is reproducible across packing seeds; a disc without bonds has no tensile strength.
//
// The runs use resolution 6-8 (a few hundred grains), safety 0.4 and a fast platen: each takes
// one to a few seconds. Their tolerances are measured, stated where they are used, and sit well
// inside what a broken scaling (a factor 2) or a broken seed handling (identical results) gives.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "core/io/case_file.hpp"
#include "core/io/input_error.hpp"
#include "core/measure/measure.hpp"
#include "core/step/stage_runner.hpp"

using namespace fracdem;

namespace {

const std::string k_ucs = std::string(FRACDEM_SOURCE_DIR) + "/profiles/ucs_oil_shale.toml";
const std::string k_bts = std::string(FRACDEM_SOURCE_DIR) + "/profiles/brazilian_oil_shale.toml";

// A small, fast version of a shipped profile: resolution, time-step safety 0.4, a platen at
// `speed` and a short seating stage.
std::vector<std::string> small(int resolution, double speed, std::vector<std::string> more = {}) {
  std::vector<std::string> o{
      "generate.0.resolution=" + std::to_string(resolution), "simulation.safety=0.4",
      "stage.seat.steps=2000",
      "stage.load.walls.top.velocity=[0, 0, " + std::to_string(-speed) + "]"};
  o.insert(o.end(), more.begin(), more.end());
  return o;
}

struct SpecimenRun {
  core::NamedValues results;
  std::size_t particles = 0, bonds = 0;
  std::string end_reason;  // of the last stage

  double get(const std::string& name) const {
    for (const auto& [k, v] : results)
      if (k == name) return v;
    ADD_FAILURE() << "no result '" << name << "'";
    return NAN;
  }
};

// Builds and runs a case in-process, sampling the specimen curve every 100 steps as the driver
// does at its series interval.
SpecimenRun run_case(const core::CaseSpec& spec) {
  core::System s;
  const core::BuildReport rep = core::build_system(spec, s);
  core::SpecimenMonitor mon(core::specimen_entry(spec)->specimen, s);
  mon.sample(s);
  const auto observe = [&](const core::System& sys, const core::StageProgress&) {
    if (sys.step % 100 == 0) mon.sample(sys);
  };
  std::string end;
  for (std::size_t k = 0; k < spec.stages.size(); ++k)
    end = core::run_stage(s, spec, k, observe).end_reason;
  mon.sample(s);
  return {mon.results(s), rep.particles, rep.bonds, end};
}

SpecimenRun run_profile(const std::string& file, const std::vector<std::string>& overrides) {
  return run_case(core::read_case_file(file, overrides));
}

// The baseline small UCS run, shared by the tests that compare against it (run once).
const SpecimenRun& baseline() {
  static const SpecimenRun run = run_profile(k_ucs, small(6, 0.4));
  return run;
}

struct Built {
  core::System s;
  core::BuildReport rep;
};

Built build(const std::string& file, const std::vector<std::string>& overrides) {
  Built b;
  b.rep = core::build_system(core::read_case_file(file, overrides), b.s);
  return b;
}

double extent(const core::ParticleStore& p, int axis) {
  return core::extent_along(p,
                            {axis == 0 ? 1.0 : 0.0, axis == 1 ? 1.0 : 0.0, axis == 2 ? 1.0 : 0.0});
}

}  // namespace

TEST(Specimen, PrismIsTwiceAsHighAsWideWithTheRadiusRatioAndBonded) {
  const Built b = build(k_ucs, {"generate.0.resolution=6"});
  const auto& p = b.s.particles;
  ASSERT_GT(p.size(), 400u);
  // The packing fills its 50 x 50 x 100 mm box against walls, radii shrunk by < 1 %: the extents
  // are the box's to that shrink (0.5 mm of 50 mm).
  EXPECT_NEAR(extent(p, 0), 0.05, 0.5e-3);
  EXPECT_NEAR(extent(p, 1), 0.05, 0.5e-3);
  EXPECT_NEAR(extent(p, 2) / extent(p, 0), 2.0, 0.02);
  const auto [rmin, rmax] = std::minmax_element(p.radius.begin(), p.radius.begin() + p.size());
  // Uniform radii in [R_min, 1.66 R_min]: of ~470 draws the extremes lie within 4 % of the
  // bounds' ratio (each end misses its bound by ~1/470 of the range).
  EXPECT_LE(*rmax / *rmin, 1.66 * (1 + 1e-12));
  EXPECT_GT(*rmax / *rmin, 1.66 * 0.96);
  // Mean diameter = width / resolution (to the < 1 % shrink).
  double sum = 0.0;
  for (std::size_t k = 0; k < p.size(); ++k) sum += 2.0 * p.radius[k];
  EXPECT_NEAR(sum / static_cast<double>(p.size()), 0.05 / 6, 0.05 / 6 * 0.03);
  // Bonds per particle of a dense random packing cemented within 10 % of the radius: 6.5-6.8
  // measured at resolutions 8-20 (contact coordination of random dense packs is ~6); fewer than
  // 5 or more than 8.5 means the packing is loose or overlapping.
  EXPECT_GT(b.rep.bonds_per_particle, 5.0);
  EXPECT_LT(b.rep.bonds_per_particle, 8.5);
}

TEST(Specimen, CylinderAndDiscAreTrimmedToTheirCircle) {
  const Built c = build(k_ucs, {"generate.0.resolution=6", "generate.0.shape=cylinder"});
  const auto& p = c.s.particles;
  double worst = 0.0;
  for (std::size_t k = 0; k < p.size(); ++k)
    worst = std::max(worst, std::hypot(p.x[k] - 0.025, p.y[k] - 0.025) + p.radius[k]);
  EXPECT_LE(worst, 0.025 * (1 + 1e-12));
  EXPECT_GT(worst, 0.025 * 0.97);  // the surface is the circle, not a smaller one
  const Built d = build(k_bts, {"generate.0.resolution=8"});
  const auto& q = d.s.particles;
  for (std::size_t k = 0; k < q.size(); ++k)
    EXPECT_LE(std::hypot(q.x[k] - 0.025, q.z[k] - 0.025) + q.radius[k], 0.025 * (1 + 1e-12));
  EXPECT_NEAR(extent(q, 1), 0.025, 0.5e-3);  // thickness along y
}

TEST(Specimen, BuildIsDeterministicFromTheSeed) {
  const Built a = build(k_ucs, {"generate.0.resolution=6"});
  const Built b = build(k_ucs, {"generate.0.resolution=6"});
  const Built c = build(k_ucs, {"generate.0.resolution=6", "simulation.seed=12"});
  ASSERT_EQ(a.s.particles.size(), b.s.particles.size());
  for (std::size_t k = 0; k < a.s.particles.size(); ++k) {
    ASSERT_EQ(a.s.particles.x[k], b.s.particles.x[k]);
    ASSERT_EQ(a.s.particles.z[k], b.s.particles.z[k]);
    ASSERT_EQ(a.s.particles.radius[k], b.s.particles.radius[k]);
  }
  EXPECT_EQ(a.rep.bonds, b.rep.bonds);
  bool differs = c.s.particles.size() != a.s.particles.size();
  for (std::size_t k = 0; !differs && k < a.s.particles.size(); ++k)
    differs = a.s.particles.x[k] != c.s.particles.x[k];
  EXPECT_TRUE(differs);
}

TEST(Specimen, ConfiningStressNeedsAPrismAndAddsFourServoWalls) {
  EXPECT_THROW(core::read_case_file(
                   k_ucs, {"generate.0.shape=cylinder", "generate.0.confining_stress=\"5 MPa\""}),
               core::InputError);
  const Built b =
      build(k_ucs, {"generate.0.resolution=6", "generate.0.confining_stress=\"5 MPa\""});
  ASSERT_EQ(b.s.walls.size(), 6u);
  for (std::size_t w = 2; w < 6; ++w) {
    EXPECT_EQ(b.s.walls[w].motion, core::WallMotion::servo);
    EXPECT_EQ(b.s.walls[w].target_stress, 5e6);
  }
}

TEST(Specimen, SmallUcsRunGivesPhysicalModuliAndStrength) {
  const SpecimenRun& r = baseline();
  const double e = r.get("young_modulus_Pa"), nu = r.get("poisson_ratio"), ucs = r.get("ucs_Pa");
  EXPECT_TRUE(std::isfinite(e) && e > 0) << e;
  EXPECT_TRUE(nu > 0 && nu < 0.5) << nu;
  EXPECT_GT(ucs, 0.0);
  EXPECT_GT(r.get("broken_bonds"), 0.0);
  // The load stage ends past the peak, once the top platen's stress is below 70 % of its peak.
  // The curve's stress is the mean of both platens, which lags the top one while the specimen
  // fails dynamically (0.78 measured at resolution 6), so the curve is only required to have
  // dropped clearly past its peak.
  EXPECT_EQ(r.end_reason, "peak drop");
  EXPECT_LT(r.get("post_peak_stress_fraction"), 0.9);
  EXPECT_GT(r.get("post_peak_stress_fraction"), 0.3);
  std::printf("[measured] resolution 6, %zu grains: E = %.4g GPa, nu = %.3f, UCS = %.4g MPa\n",
              r.particles, e / 1e9, nu, ucs / 1e6);
}

// "key=value" with the profile's value of a key scaled by `factor` (in SI).
std::string scaled(const std::string& key, double value, double factor) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", value * factor);
  return key + "=" + buf;
}

TEST(Specimen, YoungsModulusScalesWithGrainAndBondModuli) {
  const core::CaseSpec spec = core::read_case_file(k_ucs);
  const SpecimenRun& a = baseline();
  const SpecimenRun b = run_profile(
      k_ucs, small(6, 0.4,
                   {scaled("material.shale.youngs_modulus", spec.materials[0].youngs_modulus, 2),
                    scaled("bond_model.0.bond_modulus", spec.bond_models[0].bond_modulus, 2)}));
  const double ratio = b.get("young_modulus_Pa") / a.get("young_modulus_Pa");
  std::printf("[measured] E(2x moduli) / E = %.4f\n", ratio);
  // Every stiffness doubles: a quasi-static response is exactly twice as stiff. The dynamics
  // differ (the step shrinks by sqrt 2 at the same platen speed) and so does the geometry: at
  // half the strain fewer of the packing's small gaps (~0.2 % of R, left by the shrink that
  // relaxes the packing) close into contacts. Measured 1.927 at resolution 6 (3.6 % low); 5 %
  // is allowed.
  EXPECT_NEAR(ratio, 2.0, 2.0 * 0.05);
}

TEST(Specimen, UcsScalesWithBondStrengths) {
  const core::CaseSpec spec = core::read_case_file(k_ucs);
  const SpecimenRun& a = baseline();
  const SpecimenRun b = run_profile(
      k_ucs,
      small(6, 0.4,
            {scaled("bond_model.0.tensile_strength", spec.bond_models[0].tensile_strength, 2),
             scaled("bond_model.0.cohesion", spec.bond_models[0].cohesion, 2)}));
  const double ratio = b.get("ucs_Pa") / a.get("ucs_Pa");
  std::printf("[measured] UCS(2x bond strengths) / UCS = %.4f\n", ratio);
  // Doubling both strengths makes failure self-similar at twice the strain (friction follows the
  // normal forces, which double too); the gaps closing and the loading dynamics are not:
  // measured 1.913 (4.4 % low); 10 % is allowed.
  EXPECT_NEAR(ratio, 2.0, 2.0 * 0.10);
}

TEST(Specimen, PoissonRatioRisesWithTheStiffnessRatio) {
  const core::CaseSpec spec = core::read_case_file(k_ucs);
  const SpecimenRun& a = baseline();
  // Shear springs 4x stiffer (k_n/k_s 11.5 -> 2.9, grain and bond) on the same packing (it does
  // not depend on the stiffnesses): the grains resist sliding past each other more and the
  // specimen bulges less, so nu falls (Potyondy & Cundall 2004, Fig. 10).
  const SpecimenRun b = run_profile(
      k_ucs,
      small(6, 0.4,
            {scaled("material.shale.stiffness_ratio", spec.materials[0].stiffness_ratio, 0.25),
             scaled("bond_model.0.stiffness_ratio", spec.bond_models[0].stiffness_ratio, 0.25)}));
  const double nu = a.get("poisson_ratio"), nu_stiff = b.get("poisson_ratio");
  std::printf("[measured] nu at k_n/k_s = 11.5: %.4f, at 2.9: %.4f\n", nu, nu_stiff);
  // Measured 0.314 and 0.186 (resolution 6, seed 11); a wrong direction or no effect (a
  // stiffness ratio that did not reach the springs) fails. 0.05 lower is required: well above
  // the ~0.01 a change of packing alone moves nu (seed spread, README), far below the 0.13 seen.
  EXPECT_LT(nu_stiff, nu - 0.05);
}

TEST(Specimen, YoungsModulusIsReproducibleAcrossPackingSeeds) {
  // Resolution 8 (~1100 grains): at 6 (~470) one packing differs from the next by up to 14 %.
  // The platen runs at twice the other tests' speed to keep this short: E moves by 0.1 % per
  // halving of the rate (README), far below the spread.
  std::vector<double> e;
  for (int seed : {11, 12, 13})
    e.push_back(run_profile(k_ucs, small(8, 0.8, {"simulation.seed=" + std::to_string(seed)}))
                    .get("young_modulus_Pa"));
  const double mean = (e[0] + e[1] + e[2]) / 3.0;
  const double spread =
      (*std::max_element(e.begin(), e.end()) - *std::min_element(e.begin(), e.end())) / mean;
  std::printf(
      "[measured] E over seeds 11-13 at resolution 8: %.4g, %.4g, %.4g GPa (spread %.2f %%)\n",
      e[0] / 1e9, e[1] / 1e9, e[2] / 1e9, 100 * spread);
  // Different packings (the seeds must change them): the spread (max - min) / mean measured is
  // 2.3 % (17.34, 17.74, 17.47 GPa); 10 % is allowed.
  EXPECT_GT(spread, 0.0);
  EXPECT_LT(spread, 0.10);
}

TEST(Specimen, DiscWithoutBondsHasNoTensileStrength) {
  const std::vector<std::string> o{"generate.0.resolution=8", "stage.seat.steps=2000",
                                   "stage.load.walls.top.velocity=[0, 0, -0.4]"};
  const core::CaseSpec bonded = core::read_case_file(k_bts, o);
  std::string text = bonded.text;
  const auto from = text.find("[[bond_model]]"), to = text.find("[domain]");
  ASSERT_TRUE(from != std::string::npos && to != std::string::npos);
  text.erase(from, to - from);
  const core::CaseSpec loose = core::read_case_text(text, k_bts, o);
  ASSERT_TRUE(loose.bond_models.empty());
  const SpecimenRun a = run_case(bonded), b = run_case(loose);
  EXPECT_EQ(b.bonds, 0u);
  const double bts = a.get("tensile_strength_Pa"), none = b.get("tensile_strength_Pa");
  std::printf("[measured] BTS bonded %.4g MPa, without bonds %.4g MPa\n", bts / 1e6, none / 1e6);
  EXPECT_GT(bts, 1e6);
  // Loose grains between platens carry only what friction and inertia give while they are
  // squeezed out: measured 0.07 MPa against 15.6 MPa bonded (0.4 %); 3 % is allowed.
  EXPECT_LT(none, 0.03 * bts);
}

TEST(Specimen, ConfinementRaisesThePeakDeviatorStress) {
  const SpecimenRun& ucs = baseline();
  const SpecimenRun tri =
      run_profile(k_ucs, small(6, 0.4, {"generate.0.confining_stress=\"10 MPa\""}));
  const double q0 = ucs.get("ucs_Pa"), q10 = tri.get("ucs_Pa");
  std::printf("[measured] peak deviator stress: %.4g MPa unconfined, %.4g MPa at 10 MPa\n",
              q0 / 1e6, q10 / 1e6);
  EXPECT_EQ(tri.get("confining_stress_Pa"), 10e6);
  // Mohr-Coulomb: q_peak = UCS + (tan^2(45 + phi/2) - 1) sigma_3, some 20-30 MPa more at 10 MPa
  // for rock friction angles of 30-40 deg; a confinement that did nothing (walls not pressing)
  // would leave it at the UCS to the few per cent of the run's noise. 5 MPa more is required.
  EXPECT_GT(q10, q0 + 5e6);
}
