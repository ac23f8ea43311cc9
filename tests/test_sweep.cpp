// Sweeps (issue 11 item 5): expansion of grids, zips and studies, case identity and folder
// names, the manifest that refuses another sweep's folder, validation of every case through the
// case reader before anything runs, and the flattening of summary.json into table columns.
// The sweeps are over profiles/impact.toml; the sweep text is given as if it stood in
// profiles/, so `case = "impact.toml"` resolves there.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include "core/io/input_error.hpp"
#include "core/io/run_folder.hpp"
#include "core/studies/sweep.hpp"
#include "test_util.hpp"

using namespace fracdem;
namespace fs = std::filesystem;

namespace {

const std::string k_file = std::string(FRACDEM_SOURCE_DIR) + "/profiles/test_sweep.toml";

core::SweepSpec sweep(const std::string& body, bool resolve = true) {
  core::SweepSpec s = core::read_sweep_text("[sweep]\ncase = \"impact.toml\"\n" + body, k_file);
  if (resolve) core::resolve_sweep_cases(s);
  return s;
}

// The message of the InputError `f` throws, or "" when it throws none.
template <class F>
std::string refusal(F&& f) {
  try {
    f();
  } catch (const core::InputError& e) {
    return e.what();
  }
  return "";
}

using fracdem::test::ScratchDir;

const std::string k_grid = R"(
[[sweep.axis]]
key = "material.grain.kn"
values = ["5e5 N/m", "2e6 N/m"]
[[sweep.axis]]
key = "stage.0.time"
values = ["0.2 ms", "0.3 ms", "0.5 ms"]
)";

}  // namespace

TEST(Sweep, GridIsTheProductFirstAxisSlowest) {
  const auto s = sweep(k_grid);
  ASSERT_EQ(s.studies.size(), 1u);
  EXPECT_EQ(s.studies[0].name, "test_sweep");  // the file's stem
  ASSERT_EQ(s.rows.size(), 6u);
  ASSERT_EQ(s.cases.size(), 6u);
  EXPECT_EQ(s.rows[0].values[0].second, "\"5e5 N/m\"");
  EXPECT_EQ(s.rows[0].values[1].second, "\"0.2 ms\"");
  EXPECT_EQ(s.rows[1].values[1].second, "\"0.3 ms\"");
  EXPECT_EQ(s.rows[3].values[0].second, "\"2e6 N/m\"");
  EXPECT_EQ(s.rows[3].values[1].second, "\"0.2 ms\"");
  // Every case carries both overrides, in axis order, as --set takes them.
  EXPECT_EQ(s.cases[5].overrides,
            (std::vector<std::string>{"material.grain.kn=\"2e6 N/m\"", "stage.0.time=\"0.5 ms\""}));
}

TEST(Sweep, ZipTakesTheIthValuesTogether) {
  const auto s = sweep("mode = \"zip\"\n" + std::string(R"(
[[sweep.axis]]
key = "material.grain.kn"
values = ["5e5 N/m", "1e6 N/m", "2e6 N/m"]
[[sweep.axis]]
key = "stage.0.time"
values = ["0.2 ms", "0.3 ms", "0.5 ms"]
)"));
  ASSERT_EQ(s.rows.size(), 3u);
  EXPECT_EQ(s.rows[2].values[0].second, "\"2e6 N/m\"");
  EXPECT_EQ(s.rows[2].values[1].second, "\"0.5 ms\"");
  const std::string why = refusal([] {
    sweep("mode = \"zip\"\n" + std::string(R"(
[[sweep.axis]]
key = "material.grain.kn"
values = ["5e5 N/m", "1e6 N/m"]
[[sweep.axis]]
key = "stage.0.time"
values = ["0.2 ms", "0.3 ms", "0.5 ms"]
)"),
          false);
  });
  EXPECT_NE(why.find("test_sweep.toml:9:"), std::string::npos) << why;
  EXPECT_NE(why.find("has 3 values and 'material.grain.kn' has 2"), std::string::npos) << why;
}

// The paper's shape: one key at a time around a base point that every study contains. The base
// point resolves to the base case's own text in each study, so it is one case shared by three
// rows: 3 + 3 + 3 rows, 7 cases.
TEST(Sweep, StudiesShareTheirBasePoint) {
  const auto s = sweep(R"(
[[sweep.study]]
name = "speed"
key = "generate.0.velocity"
values = [["0.1 m/s", 0, 0], ["0.25 m/s", 0, 0], ["0.5 m/s", 0, 0]]
[[sweep.study]]
name = "stiffness"
key = "material.grain.kn"
values = ["5e5 N/m", "1e6 N/m", "2e6 N/m"]
[[sweep.study]]
name = "duration"
mode = "grid"
[[sweep.study.axis]]
key = "stage.impact.time"
values = ["0.3 ms", "0.4 ms", "0.6 ms"]
)");
  ASSERT_EQ(s.studies.size(), 3u);
  EXPECT_EQ(s.studies[2].name, "duration");
  ASSERT_EQ(s.rows.size(), 9u);
  EXPECT_EQ(s.cases.size(), 7u);
  EXPECT_EQ(s.rows[1].case_index, s.rows[4].case_index);
  EXPECT_EQ(s.rows[1].case_index, s.rows[7].case_index);
  EXPECT_NE(s.rows[0].case_index, s.rows[3].case_index);
}

TEST(Sweep, SetAppliesToEveryCaseFirst) {
  const auto s =
      sweep("[sweep.set]\n\"output.series_interval\" = 50\nstage.0.check_interval = 10\n" + k_grid);
  for (const auto& c : s.cases) {
    ASSERT_GE(c.overrides.size(), 4u);
    EXPECT_EQ(c.overrides[0], "output.series_interval=50");
    EXPECT_EQ(c.overrides[1], "stage.0.check_interval=10");
  }
  // The base case is fingerprinted with [sweep.set], so changing it changes the fingerprint.
  EXPECT_NE(s.case_fingerprint, sweep(k_grid).case_fingerprint);
  EXPECT_EQ(s.grid_fingerprint, sweep(k_grid).grid_fingerprint);
}

// Floats are written in their shortest form that reads back the same: they become --set values
// and folder names (toml++ itself writes 0.05 as 0.050000000000000003).
TEST(Sweep, ValuesKeepTheirShortestForm) {
  const auto s = sweep(R"(
[[sweep.axis]]
key = "simulation.safety"
values = [0.05, 1e-3, 1.0, 1]
)",
                       false);
  EXPECT_EQ(s.studies[0].axes[0].values, (std::vector<std::string>{"0.05", "0.001", "1.0", "1"}));
  const auto r = sweep(
      "[[sweep.axis]]\nkey = \"generate.0.velocity\"\nvalues = [[0.5, 0, \"1 m/s\"]]\n", false);
  EXPECT_EQ(r.studies[0].axes[0].values[0], "[0.5, 0, \"1 m/s\"]");
  EXPECT_EQ(core::sweep_case_name({{"simulation.safety", "0.05"}}, 0).substr(0, 12),
            "safety-0.05-");
}

TEST(Sweep, FolderNamesAreStableSanitisedAndUnique) {
  EXPECT_EQ(core::sweep_case_name({{"generate.1.sieve", "\"20/40\""}}, 0x1234),
            "sieve-20-40-00001234");
  EXPECT_EQ(core::sweep_case_name({{"material.0.youngs_modulus", "\"25 GPa\""},
                                   {"stage.1.target_stress", "\"30 MPa\""}},
                                  0xabcdef0123456789ull),
            "youngs_modulus-25GPa_target_stress-30MPa-23456789");
  // No separator, quote or space of a value reaches the file system; long names are cut.
  const std::string odd = core::sweep_case_name(
      {{"simulation.name", "\"a/b\\\\c d'e..$(rm -rf)\""}, {"x", std::string(200, 'y')}}, 1);
  EXPECT_EQ(odd.find_first_of("/\\ '\"$()"), std::string::npos) << odd;
  EXPECT_LE(odd.size(), 60u + 9u);
  const auto a = sweep(k_grid), b = sweep(k_grid);
  std::set<std::string> names;
  for (std::size_t k = 0; k < a.cases.size(); ++k) {
    EXPECT_EQ(a.cases[k].name, b.cases[k].name);
    names.insert(a.cases[k].name);
  }
  EXPECT_EQ(names.size(), a.cases.size());
  EXPECT_EQ(a.cases[0].name.substr(0, 21), "kn-5e5N-m_time-0.2ms-");
}

TEST(Sweep, ManifestOfAnotherSweepIsRefused) {
  ScratchDir dir("manifest");
  const auto s = sweep(k_grid);
  EXPECT_EQ(refusal([&] { core::check_sweep_manifest(dir.path, s, false); }), "");
  EXPECT_NE(refusal([&] { core::check_sweep_manifest(dir.path, s, true); }).find("holds no sweep"),
            std::string::npos);
  core::write_file_atomically(dir.path / "sweep.json", core::sweep_manifest(s));
  EXPECT_EQ(refusal([&] { core::check_sweep_manifest(dir.path, s, true); }), "");
  std::string other_grid = k_grid;
  other_grid.replace(other_grid.find("0.5 ms"), 6, "0.6 ms");
  const std::string why =
      refusal([&] { core::check_sweep_manifest(dir.path, sweep(other_grid), false); });
  EXPECT_NE(why.find("sweep.json: the folder holds another sweep"), std::string::npos) << why;
  EXPECT_NE(why.find("the studies, keys or values differ"), std::string::npos) << why;
  const std::string base = refusal([&] {
    core::check_sweep_manifest(dir.path, sweep("[sweep.set]\n\"simulation.seed\" = 7\n" + k_grid),
                               false);
  });
  EXPECT_NE(base.find("the base case (as resolved with [sweep.set]) differ"), std::string::npos)
      << base;
}

// Every case is read by the case reader before anything is run: the messages name the sweep
// file's line of the value and the case reader's reason.
TEST(Sweep, EveryCaseIsValidatedByTheCaseReader) {
  const std::string unknown = refusal([] {
    sweep("[[sweep.axis]]\nkey = \"material.grain.youngs_modulos\"\nvalues = [\"1 GPa\"]\n");
  });
  EXPECT_NE(unknown.find("test_sweep.toml:5:11: study 'test_sweep' key "
                         "'material.grain.youngs_modulos' value \"1 GPa\""),
            std::string::npos)
      << unknown;
  EXPECT_NE(unknown.find("unknown key 'youngs_modulos' (did you mean 'youngs_modulus'?)"),
            std::string::npos)
      << unknown;
  const std::string index =
      refusal([] { sweep("[[sweep.axis]]\nkey = \"generate.5.radius\"\nvalues = [\"1 mm\"]\n"); });
  EXPECT_NE(index.find("index 5 but [[generate]] has 2 entries"), std::string::npos) << index;
  // The second value is the bad one: the message points at it, not at the first.
  const std::string unit = refusal([] {
    sweep("[[sweep.axis]]\nkey = \"material.grain.kn\"\nvalues = [\"1e6 N/m\", \"2 mm\"]\n");
  });
  EXPECT_NE(unit.find("test_sweep.toml:5:22:"), std::string::npos) << unit;
  EXPECT_NE(unit.find("key 'kn' = '2 mm': expected a stiffness"), std::string::npos) << unit;
  const std::string set =
      refusal([] { sweep("[sweep.set]\n\"simulation.sefety\" = 0.1\n" + k_grid); });
  EXPECT_NE(set.find("test_sweep.toml:4:"), std::string::npos) << set;
  EXPECT_NE(set.find("unknown key 'sefety'"), std::string::npos) << set;
}

TEST(Sweep, BadSweepFilesAreRefusedWithLineAndKey) {
  auto why = [](const std::string& body) { return refusal([&] { sweep(body, false); }); };
  EXPECT_NE(why("[[sweep.axis]]\nkey = \"stage.0.time\"\nvalues = []\n")
                .find("test_sweep.toml:5:10: [[sweep.axis]] #1: key 'values' of 'stage.0.time' "
                      "is empty: expected at least one value"),
            std::string::npos);
  EXPECT_NE(why("cas = 1\n").find("unknown key 'cas' (did you mean 'case'?)"), std::string::npos);
  EXPECT_NE(why("[[sweep.axis]]\nkey = \"stage.0.time\"\nvalue = [1]\n")
                .find("unknown key 'value' (did you mean 'values'?)"),
            std::string::npos);
  EXPECT_NE(why("mode = \"product\"\n" + k_grid).find("key 'mode': expected \"grid\""),
            std::string::npos);
  EXPECT_NE(why("").find("nothing is swept"), std::string::npos);
  EXPECT_NE(why("[[sweep.axis]]\nkey = \"stage.0.time\"\nvalues = [\"1 ms\", \"1 ms\"]\n")
                .find("is given twice"),
            std::string::npos);
  EXPECT_NE(why("[[sweep.axis]]\nkey = \"stage..time\"\nvalues = [1]\n").find("dotted path"),
            std::string::npos);
  EXPECT_NE(why("[[sweep.axis]]\nkey = \"a\"\nvalues = [1]\n[[sweep.study]]\nkey = \"a\"\nvalues = "
                "[1]\n")
                .find("not both"),
            std::string::npos);
  EXPECT_NE(
      refusal([] { core::read_sweep_text("[case]\n", k_file); }).find("needs a [sweep] table"),
      std::string::npos);
  // 101 x 100 cases exceed the bound before any case is read.
  std::string big = "[[sweep.axis]]\nkey = \"simulation.seed\"\nvalues = [";
  for (int k = 0; k < 101; ++k) big += std::to_string(k) + ",";
  big += "]\n[[sweep.axis]]\nkey = \"stage.0.steps\"\nvalues = [";
  for (int k = 1; k <= 100; ++k) big += std::to_string(k) + ",";
  EXPECT_NE(why(big + "]\n").find("more than 10000 cases"), std::string::npos);
}

TEST(Sweep, SummaryIsFlattenedToColumns) {
  const auto f = core::flatten_summary(R"({"case": "x", "status": "completed",
    "overrides": ["a=1", "b=\"2 mm\""], "particles": 12, "aperture_mean_m": 1.5e-4,
    "energy": {"kinetic": 0.5, "dissipated": null}, "ok": true,
    "walls": [{"name": "top", "stress": -3e6}, {"name": "bottom", "stress": 3e6}],
    "levels": [{"closure_stress_Pa": 1e7, "aperture_mean_m": 2e-4}, {"closure_stress_Pa": 2e7}]})",
                                       "summary.json");
  EXPECT_EQ(f.status, "completed");
  EXPECT_EQ(f.overrides, (std::vector<std::string>{"a=1", "b=\"2 mm\""}));
  std::vector<std::string> names;
  for (const auto& [k, v] : f.numbers) names.push_back(k);
  EXPECT_EQ(names, (std::vector<std::string>{
                       "particles", "aperture_mean_m", "energy.kinetic", "energy.dissipated",
                       "walls[top].stress", "walls[bottom].stress", "levels[0].closure_stress_Pa",
                       "levels[0].aperture_mean_m", "levels[1].closure_stress_Pa"}));
  EXPECT_EQ(f.numbers[1].second, 1.5e-4);
  EXPECT_TRUE(std::isnan(f.numbers[3].second));  // null: a non-finite value
  EXPECT_TRUE(core::is_headline_column("energy.kinetic"));
  EXPECT_FALSE(core::is_headline_column("levels[1].closure_stress_Pa"));
  EXPECT_NE(refusal([] { core::flatten_summary("{\"a\": [1, 2", "s.json"); }).find("s.json"),
            std::string::npos);
}

TEST(Sweep, TablesHaveOneRowPerStudyAndCase) {
  const auto s = sweep(R"(
[[sweep.study]]
name = "speed"
key = "generate.0.velocity"
values = [["0.1 m/s", 0, 0], ["0.25 m/s", 0, 0]]
[[sweep.study]]
name = "stiffness"
key = "material.grain.kn"
values = ["1e6 N/m"]
)");
  ASSERT_EQ(s.cases.size(), 2u);
  std::vector<core::SweepCaseResult> r(2);
  r[0].status = "completed";
  r[0].completed = true;
  r[0].numbers = {{"aperture_mean_m", 1e-4}, {"walls[top].stress", 2.5}};
  r[1].status = "missing";
  const std::string csv = core::sweep_csv(s, r);
  const std::string want_head =
      "study,case,generate.0.velocity,material.grain.kn,status,aperture_mean_m,walls[top].stress\n";
  EXPECT_EQ(csv.substr(0, want_head.size()), want_head);
  EXPECT_NE(
      csv.find("speed," + s.cases[0].name + ",\"[\"\"0.1 m/s\"\", 0, 0]\",,completed,0.0001,2.5\n"),
      std::string::npos)
      << csv;
  EXPECT_NE(csv.find("stiffness," + s.cases[1].name + ",,1e6 N/m,missing,,\n"), std::string::npos)
      << csv;
  const std::string md = core::sweep_markdown(s, r);
  EXPECT_NE(md.find("| study | case | generate.0.velocity | material.grain.kn | status | "
                    "aperture_mean_m |\n"),
            std::string::npos)
      << md;
  EXPECT_EQ(md.find("walls[top]"), std::string::npos);
}

TEST(Sweep, CaseStateNeedsCompletedStatusAndTheSameOverrides) {
  ScratchDir dir("state");
  core::SweepCase c;
  c.overrides = {"stage.0.time=\"0.2 ms\""};
  EXPECT_EQ(core::read_sweep_case(dir.path, c).status, "missing");
  core::write_file_atomically(dir.path / "summary.json",
                              "{\"status\": \"interrupted: SIGTERM\", \"overrides\": "
                              "[\"stage.0.time=\\\"0.2 ms\\\"\"], \"steps\": 5}");
  auto r = core::read_sweep_case(dir.path, c);
  EXPECT_FALSE(r.completed);
  EXPECT_EQ(r.status, "interrupted: SIGTERM");
  core::write_file_atomically(dir.path / "summary.json",
                              "{\"status\": \"completed\", \"overrides\": [\"stage.0.time=1\"]}");
  EXPECT_FALSE(core::read_sweep_case(dir.path, c).completed);
  core::write_file_atomically(dir.path / "summary.json",
                              "{\"status\": \"completed\", \"overrides\": "
                              "[\"stage.0.time=\\\"0.2 ms\\\"\"], \"steps\": 5}");
  r = core::read_sweep_case(dir.path, c);
  EXPECT_TRUE(r.completed);
  ASSERT_EQ(r.numbers.size(), 1u);
  EXPECT_EQ(r.numbers[0].second, 5.0);
}

TEST(Sweep, SlurmScriptHasOneTaskPerCase) {
  const auto s = sweep(k_grid);
  const std::string script = core::sweep_slurm_script(s, "/tmp/x", "/opt/fracdem");
  EXPECT_NE(script.find("#SBATCH --array=0-5\n"), std::string::npos);
  EXPECT_NE(script.find("  5) name=" + s.cases[5].name +
                        "; sets=(--set "
                        "'material.grain.kn=\"2e6 N/m\"' --set 'stage.0.time=\"0.5 ms\"') ;;\n"),
            std::string::npos)
      << script;
  EXPECT_EQ(core::shell_quote("it's"), "'it'\\''s'");
}
