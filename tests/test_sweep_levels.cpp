// The per-level table of sweep.md (issue 11 item 6): a fracture cell's summary.json holds one
// entry of `levels` per closure stress, so the closure-stress study of the paper is read off the
// levels of each case instead of running a case per stress. Each completed case's levels come
// out one line each, in order, with the swept key values of the row; cases that did not complete
// and columns of nested arrays stay out.
#include <gtest/gtest.h>

#include <string>

#include "core/studies/sweep.hpp"

using namespace fracdem;

namespace {

const std::string k_file = std::string(FRACDEM_SOURCE_DIR) + "/profiles/test_sweep_levels.toml";

TEST(SweepLevels, MarkdownListsEveryLevelOfEveryCompletedCase) {
  core::SweepSpec s = core::read_sweep_text(R"([sweep]
case = "impact.toml"
[[sweep.study]]
name = "speed"
key = "generate.0.velocity"
values = [["0.1 m/s", 0, 0], ["0.25 m/s", 0, 0], ["0.5 m/s", 0, 0]]
)",
                                            k_file);
  core::resolve_sweep_cases(s);
  ASSERT_EQ(s.cases.size(), 3u);
  std::vector<core::SweepCaseResult> r(3);
  // The numbers as flatten_summary gives them for a summary with two levels.
  const auto summary = core::flatten_summary(R"({"status": "completed", "steps": 7,
    "aperture_mean_m": 2e-4,
    "levels": [{"closure_stress_Pa": 1e7, "aperture_mean_m": 3e-4, "walls": [{"name": "top", "f": 1}]},
               {"closure_stress_Pa": 6e7, "aperture_mean_m": 2e-4, "plastic_zone_count": 12}]})",
                                             "summary.json");
  for (std::size_t k : {0u, 2u}) {
    r[k].status = "completed";
    r[k].completed = true;
    r[k].numbers = summary.numbers;
  }
  r[1].status = "missing";
  const std::string md = core::sweep_markdown(s, r);
  const auto at = md.find("## Per level");
  ASSERT_NE(at, std::string::npos) << md;
  const std::string levels = md.substr(at);
  EXPECT_NE(levels.find("| study | case | generate.0.velocity | level | closure_stress_Pa | "
                        "aperture_mean_m | plastic_zone_count |\n"),
            std::string::npos)
      << levels;
  const std::string c0 = s.cases[0].name, c2 = s.cases[2].name;
  EXPECT_NE(
      levels.find("| speed | " + c0 + " | [\"0.1 m/s\", 0, 0] | 0 | 10000000 | 0.0003 |  |\n" +
                  "| speed | " + c0 + " | [\"0.1 m/s\", 0, 0] | 1 | 60000000 | 0.0002 | 12 |\n" +
                  "| speed | " + c2 + " | [\"0.5 m/s\", 0, 0] | 0 |"),
      std::string::npos)
      << levels;
  EXPECT_EQ(levels.find(s.cases[1].name), std::string::npos) << "a missing case has no levels";
  EXPECT_EQ(levels.find("walls"), std::string::npos) << "nested arrays are not level columns";

  // Without levels (every other kind of case) sweep.md is as before: no per-level section.
  for (auto& x : r) x.numbers = {{"aperture_mean_m", 1e-4}};
  EXPECT_EQ(core::sweep_markdown(s, r).find("Per level"), std::string::npos);
}

}  // namespace
