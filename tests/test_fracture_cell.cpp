// Proppant for the fracture cell (DESIGN §4): a concentration per face area gives the mass in
// the cell to one grain; one that does not fit the gap is refused with the case line and key;
// and the gravity-deposited pack of profiles/packing.toml (reduced laterally) comes to rest by
// the quasi-static criterion, not by its time bound.
#include <gtest/gtest.h>

#include <fstream>
#include <numbers>
#include <sstream>
#include <string>

#include "core/io/case_file.hpp"
#include "core/io/input_error.hpp"
#include "core/measure/measure_fracture.hpp"
#include "core/step/stage_runner.hpp"

using namespace fracdem;

namespace {

const std::string k_packing = std::string(FRACDEM_SOURCE_DIR) + "/profiles/packing.toml";

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// packing.toml with its solid fraction replaced by a concentration.
std::string with_concentration(const std::string& value) {
  std::string t = read_text(k_packing);
  const std::string key = "solid_fraction = 0.25";
  const auto at = t.find(key);
  EXPECT_NE(at, std::string::npos);
  t.replace(at, key.size(), "concentration = " + value);
  return t;
}

double total_mass(const core::System& s, double& largest) {
  double m = 0;
  largest = 0;
  for (std::size_t k = 0; k < s.particles.size(); ++k) {
    m += 1.0 / s.particles.inv_mass[k];
    largest = std::max(largest, 1.0 / s.particles.inv_mass[k]);
  }
  return m;
}

TEST(FractureCell, ProppantMassEqualsConcentrationTimesArea) {
  // The region is 5 mm x 5 mm laterally: 1 lb/ft^2 = 4.8824 kg/m^2 gives 1.22e-4 kg, about 400
  // 20/40 grains; 4.9 kg/m^2 about the same.
  for (const auto& [text, c] :
       {std::pair{std::string("\"1 lb/ft^2\""), 0.45359237 / (0.3048 * 0.3048)},
        std::pair{std::string("\"4.9 kg/m^2\""), 4.9}}) {
    const core::CaseSpec spec = core::read_case_text(with_concentration(text), "conc.toml");
    ASSERT_NEAR(spec.generate[0].concentration, c, 1e-12 * c);
    core::System s;
    core::build_system(spec, s);
    double largest = 0;
    const double m = total_mass(s, largest);
    const double want = c * 5e-3 * 5e-3;
    // To one grain: the radii are drawn until their volume is the target's nearest, so the mass
    // misses by at most half the last grain; one largest grain is the stated bound.
    EXPECT_NEAR(m, want, largest) << text;
    EXPECT_GT(s.particles.size(), 100u);
  }
}

TEST(FractureCell, ConcentrationThatDoesNotFitTheGapIsRefused) {
  // 20 kg/m^2 of 2650 kg/m^3 grains in the 8 mm high region: solid fraction 0.94.
  const core::CaseSpec spec =
      core::read_case_text(with_concentration("\"20 kg/m^2\""), "conc.toml");
  core::System s;
  try {
    core::build_system(spec, s);
    ADD_FAILURE() << "a concentration the gap cannot hold was accepted";
  } catch (const core::InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("conc.toml"), std::string::npos) << msg;
    EXPECT_NE(msg.find("concentration"), std::string::npos) << msg;
    EXPECT_NE(msg.find("at most 0.5"), std::string::npos) << msg;
  }
  // Both a concentration and a solid fraction: refused at reading, naming the key.
  std::string both = with_concentration("\"4.9 kg/m^2\"");
  both.replace(both.find("concentration"), 0, "solid_fraction = 0.2\n");
  try {
    core::read_case_text(both, "both.toml");
    ADD_FAILURE() << "concentration with solid_fraction was accepted";
  } catch (const core::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("concentration"), std::string::npos) << e.what();
  }
}

TEST(FractureCell, PackingProfileComesToRest) {
  // A 3 mm x 3 mm cell (the smallest the neighbour grid allows) with a 4 mm high region (~60
  // grains, a fifth of the profile's) and a fall cut to 60 ms accordingly (landing at
  // (1 - 0.3) g from 4 mm takes 34 ms): the same deposition in seconds.
  const core::CaseSpec spec = core::read_case_file(
      k_packing, {"domain.hi=[\"3 mm\", \"3 mm\", \"8 mm\"]",
                  "generate.0.hi=[\"3 mm\", \"3 mm\", \"4 mm\"]", "stage.fall.time=\"60 ms\""});
  core::System s;
  core::build_system(spec, s);
  ASSERT_GT(s.particles.size(), 50u);
  std::vector<core::StageResult> r;
  for (std::size_t k = 0; k < spec.stages.size(); ++k) r.push_back(core::run_stage(s, spec, k, {}));
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r.back().end_reason, "quasi-static");
  EXPECT_LE(r.back().unbalanced_ratio, spec.stages.back().quasi_static_ratio);
  std::printf(
      "[measured] packing (reduced): %zu grains, settle ended by %s after %llu steps, "
      "unbalanced ratio %.3g\n",
      s.particles.size(), r.back().end_reason.c_str(),
      static_cast<unsigned long long>(r.back().steps), r.back().unbalanced_ratio);
}

}  // namespace

namespace {

const std::string k_embedment = std::string(FRACDEM_SOURCE_DIR) + "/profiles/embedment.toml";

// profiles/embedment.toml shrunk to a 1.6 mm cell of 40/70 proppant (R_max 0.21 mm: the
// neighbour grid needs 3 (2 R_max + skin) < 1.6 mm) between 0.6 mm blocks: ~300 grains, the
// same stages.
std::vector<std::string> small_cell() {
  return {"generate.0.hi=[\"1.6 mm\", \"1.6 mm\", \"0.6 mm\"]",
          "generate.1.sieve=\"40/70\"",
          "generate.1.lo=[0, 0, \"0.6 mm\"]",
          "generate.1.hi=[\"1.6 mm\", \"1.6 mm\", \"3.8 mm\"]",
          "generate.2.lo=[0, 0, \"3.8 mm\"]",
          "generate.2.hi=[\"1.6 mm\", \"1.6 mm\", \"4.4 mm\"]",
          "domain.hi=[\"1.6 mm\", \"1.6 mm\", \"4.6 mm\"]",
          "wall.bottom.area=\"2.56 mm^2\"",
          "wall.top.area=\"2.56 mm^2\"",
          "wall.top.point=[0, 0, \"4.4 mm\"]"};
}

double value(const core::NamedValues& v, const std::string& name) {
  for (const auto& [k, x] : v)
    if (k == name) return x;
  ADD_FAILURE() << "no measure '" << name << "'";
  return NAN;
}

TEST(FractureCell, SmallCellUnderRisingClosureStress) {
  const core::CaseSpec spec = core::read_case_file(k_embedment, small_cell());
  core::System s;
  const core::BuildReport rep = core::build_system(spec, s);
  ASSERT_GT(rep.bonds, 0u);
  core::FractureMonitor mon(s, spec.measure.fracture_bins, spec.measure.fracture_platen);
  // Zero closure stress: the built cell, run 5000 steps with both platens fixed, must neither
  // break a bond nor yield anything.
  {
    core::System z = s;
    core::StageSpec rest = spec.stages[0];
    rest.walls.clear();
    rest.name = "rest";
    rest.steps = 5000;  // the cell is unloaded: no stored energy to be quasi-static against
    rest.quasi_static = false;
    core::CaseSpec zs = spec;
    zs.stages = {rest};
    const core::StageResult r = core::run_stage(z, zs, 0, {});
    EXPECT_EQ(z.bonds_broken, 0u) << "ended by " << r.end_reason;
    std::size_t yielded = 0;
    for (std::size_t k = 0; k < z.particles.size(); ++k)
      yielded += (z.particles.flags[k] & core::k_yielded) != 0;
    EXPECT_EQ(yielded, 0u);
  }
  std::vector<core::NamedValues> levels;
  for (std::size_t k = 0; k < spec.stages.size(); ++k) {
    const core::StageResult r = core::run_stage(s, spec, k, {});
    EXPECT_EQ(r.end_reason, "quasi-static") << r.name;
    if (k == 0)
      mon.set_reference(s);
    else
      levels.push_back(mon.measure(s));
  }
  ASSERT_EQ(levels.size(), 3u);
  for (std::size_t k = 0; k < levels.size(); ++k) {
    std::printf(
        "[measured] small cell level %zu: closure %.3g MPa, aperture %.5g mm, "
        "embedment mean %.3g um max %.3g um, plastic zone %g, conductivity %.3g m^3\n",
        k, value(levels[k], "closure_stress_Pa") / 1e6, value(levels[k], "aperture_mean_m") * 1e3,
        value(levels[k], "embedment_mean_m") * 1e6, value(levels[k], "embedment_max_m") * 1e6,
        value(levels[k], "plastic_zone_count"), value(levels[k], "conductivity_m3"));
    if (k == 0) continue;
    EXPECT_GT(value(levels[k], "closure_stress_Pa"), value(levels[k - 1], "closure_stress_Pa"));
    EXPECT_LT(value(levels[k], "aperture_mean_m"), value(levels[k - 1], "aperture_mean_m"));
    EXPECT_GE(value(levels[k], "plastic_zone_count"), value(levels[k - 1], "plastic_zone_count"));
  }
  EXPECT_GT(value(levels.back(), "plastic_zone_count"),
            value(levels.front(), "plastic_zone_count"));
}

}  // namespace
