// Loading paths of the fracture cell (issue 11 item 2): a [[stage]] with closure_stress = [levels]
// expands into one ramp-and-hold stage per level (and back down with unload), visible in the
// spec and its resolved text; bad level lists are refused with file, line and key; a
// concentration that needs more grains than the builder holds is refused with the bound; and
// the small cell of tests/data/loading_path.toml, run along its path, closes with rising stress,
// grows its plastic zone (never shrinking it), opens again on unloading and holds the
// proppant mass it was given.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>

#include "core/io/case_file.hpp"
#include "core/io/input_error.hpp"
#include "core/measure/measure_fracture.hpp"
#include "core/step/stage_runner.hpp"

using namespace fracdem;

namespace {

const std::string k_case = std::string(FRACDEM_SOURCE_DIR) + "/tests/data/loading_path.toml";
const std::string k_levels = "closure_stress = [\"10 MPa\", \"20 MPa\", \"40 MPa\"]";
const std::string k_unload = "unload = true";

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string replaced(std::string t, const std::string& what, const std::string& with) {
  const auto at = t.find(what);
  EXPECT_NE(at, std::string::npos) << what;
  if (at != std::string::npos) t.replace(at, what.size(), with);
  return t;
}

// The test case with the template's level list and unload line replaced.
std::string with_path(const std::string& levels, const std::string& unload = k_unload) {
  return replaced(replaced(read_text(k_case), k_levels, levels), k_unload, unload);
}

int line_of(const std::string& text, const std::string& needle) {
  const auto at = text.find(needle);
  EXPECT_NE(at, std::string::npos) << needle;
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + at, '\n'));
}

std::string refusal(const std::function<void()>& f) {
  try {
    f();
  } catch (const core::InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "accepted";
  return "";
}

std::vector<std::string> names(const core::CaseSpec& spec) {
  std::vector<std::string> out;
  for (const auto& st : spec.stages) out.push_back(st.name);
  return out;
}

double target(const core::StageSpec& st, const std::string& wall) {
  for (const auto& c : st.walls)
    if (c.wall == wall && c.target_stress) return *c.target_stress;
  return NAN;
}

TEST(LoadingPath, ExpandsIntoOneStagePerLevelThenUnloads) {
  const std::string text = read_text(k_case);
  const core::CaseSpec spec = core::read_case_text(text, "path.toml");
  const std::vector<std::string> want{"seat",   "10 MPa",        "20 MPa",
                                      "40 MPa", "unload 20 MPa", "unload 10 MPa"};
  ASSERT_EQ(names(spec), want);
  const double levels[] = {1e6, 10e6, 20e6, 40e6, 20e6, 10e6};
  const int template_line = line_of(text, k_levels) - 1;  // its [[stage]] header
  for (std::size_t k = 0; k < spec.stages.size(); ++k) {
    const core::StageSpec& st = spec.stages[k];
    EXPECT_EQ(target(st, "top"), levels[k]) << st.name;
    EXPECT_TRUE(st.quasi_static) << st.name;  // the default of a level: hold until at rest
    EXPECT_EQ(st.quasi_static_ratio, 1e-2) << st.name;
    EXPECT_EQ(st.steps, 200000u) << st.name;
    ASSERT_EQ(st.walls.size(), 1u);
    EXPECT_EQ(*st.walls[0].motion, core::WallMotion::servo);
    EXPECT_EQ(*st.walls[0].max_speed, 0.2) << st.name;  // the template's ramp speed
    if (k > 0) {
      EXPECT_EQ(st.line, template_line) << st.name;
    }
  }
  // The resolved text holds the expanded stages: read again, it is the same list, and it is
  // what checkpoints and resumes compare stage by stage.
  EXPECT_EQ(spec.resolved_text.find("closure_stress"), std::string::npos);
  const core::CaseSpec again = core::read_case_text(spec.resolved_text, "resolved.toml");
  ASSERT_EQ(names(again), want);
  for (std::size_t k = 0; k < again.stages.size(); ++k)
    EXPECT_EQ(target(again.stages[k], "top"), levels[k]);

  // An unloading list, a named template, and a --set on the entry as written.
  const core::CaseSpec named =
      core::read_case_text(replaced(with_path(k_levels, "unload = [\"30 MPa\", \"0 MPa\"]"),
                                    k_levels, "name = \"load\"\n" + k_levels),
                           "named.toml", {"stage.load.closure_stress=[\"5 MPa\", \"50 MPa\"]"});
  EXPECT_EQ(names(named), (std::vector<std::string>{"seat", "load 5 MPa", "load 50 MPa",
                                                    "load unload 30 MPa", "load unload 0 MPa"}));
  EXPECT_EQ(target(named.stages[4], "top"), 0.0);
  // unload = false: loading only.
  EXPECT_EQ(core::read_case_text(with_path(k_levels, "unload = false"), "p.toml").stages.size(),
            4u);
}

TEST(LoadingPath, BadLevelListsAreRefusedWithFileLineAndKey) {
  struct Bad {
    std::string levels, unload, key, expected;
  };
  const std::vector<Bad> bad{
      {"closure_stress = [\"10 MPa\", \"40 MPa\", \"20 MPa\"]", k_unload, "closure_stress",
       "expected element 3 to be greater than the level before it, 40 MPa"},
      {"closure_stress = [\"10 MPa\", \"10 MPa\"]", k_unload, "closure_stress",
       "expected element 2 to be greater than the level before it, 10 MPa"},
      {"closure_stress = [\"10 MPa\", \"-20 MPa\"]", k_unload, "closure_stress",
       "expected element 2 to be a value >= 0 Pa"},
      {"closure_stress = []", k_unload, "closure_stress", "expected a non-empty array"},
      {"closure_stress = \"10 MPa\"", k_unload, "closure_stress", "expected a non-empty array"},
      {"closure_stress = [\"10 mm\"]", k_unload, "closure_stress",
       "expected element 1 to be a stress (Pa)"},
      {k_levels, "unload = [\"50 MPa\"]", "unload",
       "expected element 1 to be less than the last loading level 40 MPa"},
      {k_levels, "unload = [\"30 MPa\", \"35 MPa\"]", "unload",
       "expected element 2 to be less than the level before it, 30 MPa"},
      {k_levels, "unload = [\"30 MPa\", \"-1 MPa\"]", "unload",
       "expected element 2 to be a value >= 0 Pa"},
      {k_levels, "unload = []", "unload", "expected true (step back down"},
      {"closure_stress = [\"10 MPa\"]", k_unload, "unload", "with one closure_stress level"},
      {k_levels, "closure_wall = \"lid\"", "closure_wall", "expected the name of a [[wall]]"},
  };
  for (const Bad& b : bad) {
    const std::string text = with_path(b.levels, b.unload);
    const std::string why = refusal([&] { core::read_case_text(text, "path.toml"); });
    const std::string line =
        std::to_string(line_of(text, b.key == "closure_stress" ? b.levels : b.unload));
    EXPECT_NE(why.find("path.toml:" + line + ":"), std::string::npos) << why;
    EXPECT_NE(why.find("[[stage]] #2"), std::string::npos) << why;
    EXPECT_NE(why.find("key '" + b.key + "'"), std::string::npos) << why;
    EXPECT_NE(why.find(b.expected), std::string::npos) << why;
  }
  // The closure wall's target is the levels'; a level list in the first stage would take the
  // pre-load reference at its first level; unload alone is no path.
  const std::string base = read_text(k_case);
  const std::string target_given = replaced(base, "max_speed = \"0.2 m/s\"\n\n[output]",
                                            "max_speed = \"0.2 m/s\"\ntarget_stress = \"5 MPa\"\n"
                                            "\n[output]");
  std::string why = refusal([&] { core::read_case_text(target_given, "path.toml"); });
  EXPECT_NE(why.find("key 'walls.top.target_stress'"), std::string::npos) << why;
  EXPECT_NE(why.find("no target_stress for the closure wall"), std::string::npos) << why;
  const std::string first =
      replaced(base, "name = \"seat\"\n", "name = \"seat\"\n" + k_levels + "\n");
  why = refusal([&] { core::read_case_text(first, "path.toml"); });
  EXPECT_NE(why.find("path.toml:" + std::to_string(line_of(first, k_levels)) + ":"),
            std::string::npos)
      << why;
  EXPECT_NE(why.find("a seating stage before the loading path"), std::string::npos) << why;
  const std::string alone = replaced(base, "name = \"seat\"\n", "name = \"seat\"\nunload = true\n");
  why = refusal([&] { core::read_case_text(alone, "path.toml"); });
  EXPECT_NE(why.find("[[stage]] #1 'seat': key 'unload'"), std::string::npos) << why;
  EXPECT_NE(why.find("closure_stress in the same [[stage]]"), std::string::npos) << why;
}

TEST(LoadingPath, ConcentrationNeedingTooManyGrainsIsRefused) {
  // 4.9 kg/m^2 of 40/70 sand (R 0.105-0.21 mm) on 20 cm x 20 cm: 7.4e-5 m^3 of grains, about
  // 6e6 grains, where the packing builder holds 2e6 (solid fraction 0.37: it fits the gap).
  const std::string text =
      "[[material]]\nname = \"sand\"\ndensity = \"2650 kg/m^3\"\nyoungs_modulus = \"95 GPa\"\n"
      "[domain]\nlo = [0, 0, 0]\nhi = [\"200 mm\", \"200 mm\", \"5 mm\"]\nperiodic_x = true\n"
      "periodic_y = true\n"
      "[[generate]]\nkind = \"packing\"\nmaterial = \"sand\"\nsieve = \"40/70\"\n"
      "concentration = \"4.9 kg/m^2\"\nlo = [0, 0, 0]\nhi = [\"200 mm\", \"200 mm\", \"5 mm\"]\n"
      "[[stage]]\nsteps = 1\n";
  const core::CaseSpec spec = core::read_case_text(text, "big.toml");
  core::System s;
  const std::string why = refusal([&] { core::build_system(spec, s); });
  EXPECT_NE(why.find("big.toml:" + std::to_string(line_of(text, "[[generate]]")) + ":"),
            std::string::npos)
      << why;
  EXPECT_NE(why.find("concentration 4.9 kg/m^2"), std::string::npos) << why;
  EXPECT_NE(why.find("grains; expected at most 2e+06"), std::string::npos) << why;
  EXPECT_NE(why.find("a concentration up to"), std::string::npos) << why;
  EXPECT_EQ(s.particles.size(), 0u);  // refused before a grain was placed
}

double value(const core::NamedValues& v, const std::string& name) {
  for (const auto& [k, x] : v)
    if (k == name) return x;
  ADD_FAILURE() << "no measure '" << name << "'";
  return NAN;
}

TEST(LoadingPath, SmallCellAlongItsPath) {
  const core::CaseSpec spec = core::read_case_file(k_case);
  core::System s;
  core::build_system(spec, s);
  core::FractureMonitor mon(s, spec.measure.fracture_bins, spec.measure.fracture_platen);
  // Mass balance: the proppant in the cell is the concentration times the face area, to one
  // grain (the radii are drawn until their volume is nearest the target's).
  double mass = 0, largest = 0;
  const auto roles = mon.roles();
  for (std::size_t k = 0; k < s.particles.size(); ++k)
    if (roles[s.particles.id[k]] == core::CellRole::proppant) {
      mass += 1.0 / s.particles.inv_mass[k];
      largest = std::max(largest, 1.0 / s.particles.inv_mass[k]);
    }
  const double lb_ft2 = 0.45359237 / (0.3048 * 0.3048);
  EXPECT_NEAR(mass, lb_ft2 * 1.6e-3 * 1.6e-3, largest);

  std::vector<core::NamedValues> levels;
  for (std::size_t k = 0; k < spec.stages.size(); ++k) {
    const core::StageResult r = core::run_stage(s, spec, k, {});
    EXPECT_EQ(r.end_reason, "quasi-static") << r.name;
    if (k == 0)
      mon.set_reference(s);
    else
      levels.push_back(mon.measure(s));
  }
  ASSERT_EQ(levels.size(), 5u);  // 10, 20, 40, then 20, 10 MPa
  for (std::size_t k = 0; k < levels.size(); ++k) {
    const auto& l = levels[k];
    std::printf(
        "[measured] path level %zu '%s': closure %.4g MPa, aperture %.5g mm (min %.5g), "
        "embedment mean %.3g um max %.3g um, plastic zone %g (depth max %.3g um), porosity "
        "%.4f, conductivity %.3g m^3\n",
        k, spec.stages[k + 1].name.c_str(), value(l, "closure_stress_Pa") / 1e6,
        value(l, "aperture_mean_m") * 1e3, value(l, "aperture_min_m") * 1e3,
        value(l, "embedment_mean_m") * 1e6, value(l, "embedment_max_m") * 1e6,
        value(l, "plastic_zone_count"), value(l, "plastic_zone_depth_max_m") * 1e6,
        value(l, "pack_porosity"), value(l, "conductivity_m3"));
    // Each level holds its target to servo_tolerance (stage_runner's servo test; the default
    // 1 %): a level asked for at 40 MPa is measured at 40 MPa, not 10 % short of it.
    EXPECT_NEAR(value(l, "closure_stress_Pa"), target(spec.stages[k + 1], "top"),
                spec.stages[k + 1].servo_tolerance * target(spec.stages[k + 1], "top"));
    if (k == 0) continue;
    // The flag is sticky: the plastic zone never shrinks, not even on unloading.
    EXPECT_GE(value(l, "plastic_zone_count"), value(levels[k - 1], "plastic_zone_count"));
    if (k <= 2) {
      EXPECT_LT(value(l, "aperture_mean_m"), value(levels[k - 1], "aperture_mean_m"));
    } else {
      // Unloading: the elastic part of the closure springs back, so the aperture grows again
      // (whether it stays below the loading aperture of the level is within the noise of ~300
      // grains: not asserted).
      EXPECT_GT(value(l, "aperture_mean_m"), value(levels[k - 1], "aperture_mean_m"));
    }
  }
  EXPECT_GT(value(levels[2], "plastic_zone_count"), value(levels[0], "plastic_zone_count"));
}

}  // namespace
