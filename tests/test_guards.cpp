// Guards against hostile and extreme input (issue 9, items 2, 6, 7, 8): FIFOs and damaged
// particle files refused, one rule for names, step bounds and magnitudes that cannot overflow,
// an energy guard that sees NaN, a stop request honoured at a step boundary with a cursor that
// resumes exactly, and the keys a resume may not change.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "core/io/case_file.hpp"
#include "core/io/h5_util.hpp"
#include "core/io/input_error.hpp"
#include "core/step/stage_runner.hpp"

using namespace fracdem;
namespace fs = std::filesystem;

namespace {

// Two spheres approaching head-on (profiles/impact.toml made smaller).
const std::string k_case = R"([simulation]
name = "guards"
dt = "50 ns"

[[material]]
name = "grain"
density = "2650 kg/m^3"
kn = "1e6 N/m"

[domain]
lo = ["-5 mm", "-5 mm", "-5 mm"]
hi = ["5 mm", "5 mm", "5 mm"]

[[generate]]
kind = "sphere"
material = "grain"
radius = "1 mm"
position = ["-1.05 mm", 0, 0]
velocity = ["0.25 m/s", 0, 0]

[[generate]]
kind = "sphere"
material = "grain"
radius = "1 mm"
position = ["1.05 mm", 0, 0]
velocity = ["-0.25 m/s", 0, 0]

[[wall]]
name = "floor"
point = [0, 0, "-5 mm"]
normal = [0, 0, 1]

[[stage]]
name = "impact"
time = "0.1 ms"
check_interval = 10
)";

// A case importing `file` (relative to the case) instead of the two spheres.
const std::string k_import_case = R"([[material]]
name = "grain"
kn = "1e6 N/m"

[domain]
lo = [0, 0, 0]
hi = ["4 mm", "4 mm", "4 mm"]

[[generate]]
kind = "file"
material = "grain"
unit = "mm"
path = "FILE"

[[stage]]
steps = 10
)";

std::string replace(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  if (at == std::string::npos) throw std::logic_error("test text lacks '" + from + "'");
  return text.replace(at, from.size(), to);
}

class Guards : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("fracdem_guards_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override {
    core::clear_stop();
    fs::remove_all(dir_);
  }
  fs::path write(const std::string& text, const std::string& name = "case.toml") {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    return p;
  }
  // The InputError message of building the case, "" if it builds.
  std::string build_error(const std::string& text) {
    try {
      core::System s;
      core::build_system(core::read_case_file(write(text)), s);
    } catch (const core::InputError& e) {
      return e.what();
    }
    return "";
  }
  std::string import_error(const std::string& file) {
    return build_error(replace(k_import_case, "FILE", file));
  }
  fs::path dir_;
};

std::string read_error(const std::string& text, const std::vector<std::string>& sets = {}) {
  try {
    core::read_case_text(text, "case.toml", sets);
  } catch (const core::InputError& e) {
    return e.what();
  }
  return "";
}

#define EXPECT_HAS(msg, part) EXPECT_NE((msg).find(part), std::string::npos) << (msg)

// ------------------------------------------------------------------ files (item 8)

TEST_F(Guards, FifoAsCaseOrParticleFileIsRefusedNotBlockedOn) {
  const fs::path fifo = dir_ / "pipe.csv";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  try {
    core::read_case_file(fifo);
    ADD_FAILURE() << "a FIFO was read as a case file";
  } catch (const core::InputError& e) {
    EXPECT_HAS(std::string(e.what()), "not a regular file");
    EXPECT_HAS(std::string(e.what()), fifo.string());
  }
  const std::string csv = import_error("pipe.csv");
  EXPECT_HAS(csv, "not a regular file");
  EXPECT_HAS(csv, "pipe.csv");
  const fs::path h5fifo = dir_ / "pipe.h5";
  ASSERT_EQ(::mkfifo(h5fifo.c_str(), 0600), 0);
  const std::string h5 = import_error("pipe.h5");
  EXPECT_HAS(h5, "not a regular file");
  EXPECT_HAS(h5, "pipe.h5");
}

TEST_F(Guards, CsvHeaderWithARepeatedColumnIsRefused) {
  write("# grains\nx,y,z,radius,x\n1,1,1,0.5,3\n", "grains.csv");
  const std::string msg = import_error("grains.csv");
  EXPECT_EQ(msg.rfind((dir_ / "grains.csv").string() + ":2:", 0), 0u) << msg;
  EXPECT_HAS(msg, "column 5");
  EXPECT_HAS(msg, "'x'");
}

TEST_F(Guards, Hdf5VelocitiesMustBeFiniteAndOnePerParticle) {
  namespace h5 = fracdem::io::h5;
  auto file = [&](const std::string& name, std::vector<double> vx, bool with_vz = true) {
    const h5::Handle f = h5::create_file(dir_ / name);
    h5::write_column(f, "x", std::vector<double>{1.0, 2.2});
    h5::write_column(f, "y", std::vector<double>{2.0, 2.0});
    h5::write_column(f, "z", std::vector<double>{1.0, 1.0});
    h5::write_column(f, "radius", std::vector<double>{0.5, 0.5});
    h5::write_column(f, "vx", vx);
    h5::write_column(f, "vy", std::vector<double>{0.0, 0.0});
    if (with_vz) h5::write_column(f, "vz", std::vector<double>{0.0, 0.0});
  };
  file("nan.h5", {0.1, std::nan("")});
  const std::string nan = import_error("nan.h5");
  EXPECT_HAS(nan, "nan.h5");
  EXPECT_HAS(nan, "particle 1");
  EXPECT_HAS(nan, "dataset 'vx' holds a non-finite velocity");
  file("short.h5", {0.1});
  const std::string shorter = import_error("short.h5");
  EXPECT_HAS(shorter, "short.h5");
  EXPECT_HAS(shorter, "dataset 'vx' holds 1 values for 2");
  file("novz.h5", {0.1, 0.2}, false);
  EXPECT_HAS(import_error("novz.h5"), "only 2 of them");

  // A result frame whose velocity is not N x 3.
  {
    const h5::Handle f = h5::create_file(dir_ / "frame.h5");
    const h5::Handle frames = h5::create_group(f, "frames");
    const h5::Handle g = h5::create_group(frames, "000000");
    h5::write_column(g, "position", std::vector<double>{1e-3, 2e-3, 1e-3, 2.2e-3, 2e-3, 1e-3});
    h5::write_column(g, "radius", std::vector<double>{0.5e-3, 0.5e-3});
    h5::write_column(g, "velocity", std::vector<double>{0.1, 0, 0});
  }
  const std::string frame =
      build_error(replace(replace(k_import_case, "FILE", "frame.h5"), "unit = \"mm\"\n", ""));
  EXPECT_HAS(frame, "/frames/000000/velocity holds 3 values for 2 particles");
}

// ------------------------------------------------------------------ names (item 8)

TEST_F(Guards, OneNameRuleForCaseMaterialWallAndStage) {
  const std::vector<std::string> bad{"a/b", "a\nb", "a,b", "a\"b", " a", "", std::string(65, 'w')};
  for (const auto& name : bad) {
    for (const char* key : {"wall.0.name", "material.0.name", "stage.0.name", "simulation.name"}) {
      std::string value = "\"";  // a TOML basic string
      for (const char c : name)
        value += c == '\n'  ? std::string("\\n")
                 : c == '"' ? std::string("\\\"")
                            : std::string(1, c);
      value += "\"";
      const std::string msg = read_error(k_case, {std::string(key) + "=" + value});
      EXPECT_HAS(msg, "key 'name'");
      EXPECT_HAS(msg, "a name of 1 to 64 letters");
    }
  }
  // Inner spaces, dots and dashes pass (stage names default to "stage 1").
  EXPECT_EQ(read_error(k_case, {"wall.0.name=\"floor plate-1.a\"", "stage.0.name=\"stage 1\""}),
            "");
}

// ------------------------------------------------------------------ extreme values (item 6)

TEST_F(Guards, StepBoundsThatOverflowOrExceedTheLimitAreRefused) {
  // 0.1 ms at 1e-30 s is 1e26 steps: once "at most 0 steps" and a run that never ended.
  const std::string msg = read_error(k_case, {"simulation.dt=1e-30"});
  const auto stage_line =
      1 + std::count(k_case.begin(), k_case.begin() + static_cast<long>(k_case.find("[[stage]]")),
                     '\n');
  EXPECT_HAS(msg, "case.toml:" + std::to_string(stage_line) + ": [[stage]] #1 'impact'");
  EXPECT_HAS(msg, "time = 0.0001 s at dt = 1e-30 s needs 1e+26 steps");
  EXPECT_HAS(msg, "more than the 1e+10");
  EXPECT_HAS(read_error(k_case, {"stage.0.steps=1000000000000"}), "<= 10000000000");
  // The adaptive step is known after the build; the same check refuses it there.
  const core::CaseSpec spec = core::read_case_text(k_case, "case.toml");
  EXPECT_NO_THROW(core::check_step_bounds(spec, 1.01e-14));  // just under 1e10 steps
  EXPECT_THROW(core::check_step_bounds(spec, 0.99e-14), core::InputError);
  const double huge = core::stage_step_bound(spec.stages[0], 1e-300);
  EXPECT_TRUE(std::isfinite(huge) && huge > 1e295) << huge;  // no integer overflow to 0
}

TEST_F(Guards, MagnitudesWhoseProductsWouldOverflowAreRefused) {
  // kn = 1e308 ran to "completed" with NaN contact energy and the spheres passing through.
  for (const char* set : {"material.0.kn=1e308", "wall.0.kn=1e308", "material.0.density=1e60",
                          "generate.0.radius=\"1e-60 m\""}) {
    const std::string msg = read_error(k_case, {set});
    EXPECT_HAS(msg, "a magnitude between 1e-50 and 1e50");
  }
  EXPECT_EQ(read_error(k_case, {"material.0.kn=1e49"}), "");
}

TEST_F(Guards, EnergyGuardStopsOnANonFiniteEnergy) {
  const core::CaseSpec spec = core::read_case_text(k_case, "case.toml");
  core::System s;
  core::build_system(spec, s);
  // An account gone non-finite: positions and velocities stay finite, so only the energy guard
  // can see it (NaN compares false against the kinetic-energy budget).
  s.energy.damping = std::nan("");
  try {
    core::run_stage(s, spec, 0, nullptr);
    ADD_FAILURE() << "a NaN energy went unnoticed";
  } catch (const core::RunFailure& e) {
    const std::string msg = e.what();
    EXPECT_HAS(msg, "stage 'impact', step 10");
    EXPECT_HAS(msg, "energy dissipated by damping is nan");
  }
}

// ------------------------------------------------------------------ stop requests (item 7)

TEST_F(Guards, StopRequestEndsTheStageAtAStepBoundaryWithACursorThatResumesExactly) {
  const core::CaseSpec spec = core::read_case_text(k_case, "case.toml");
  core::System full, part;
  core::build_system(spec, full);
  core::build_system(spec, part);
  core::run_stage(full, spec, 0, nullptr);

  std::uint64_t seen = 0;
  const auto observe = [&](const core::System& s, const core::StageProgress&) {
    if (++seen == 700) {
      EXPECT_EQ(core::request_stop(SIGTERM), 0);
    }
    EXPECT_LE(seen, 700u) << "stepped on after the stop request, at step " << s.step;
  };
  core::StageCursor cursor;
  try {
    core::run_stage(part, spec, 0, observe);
    ADD_FAILURE() << "the stop request was ignored";
  } catch (const core::Interrupted& e) {
    EXPECT_EQ(e.signal(), SIGTERM);
    EXPECT_EQ(e.stage(), 0u);
    EXPECT_EQ(e.cursor().steps, 700u);
    EXPECT_EQ(part.step, 700u);
    cursor = e.cursor();
  }
  // A second request keeps the first signal.
  EXPECT_EQ(core::request_stop(SIGINT), SIGTERM);
  core::clear_stop();
  const core::StageResult r = core::run_stage(part, spec, 0, nullptr, &cursor);
  EXPECT_EQ(r.end_reason, "time");
  EXPECT_EQ(part.step, full.step);
  for (std::size_t k = 0; k < full.particles.size(); ++k) {
    // Bitwise: the same operations in the same order.
    EXPECT_EQ(part.particles.x[k], full.particles.x[k]);
    EXPECT_EQ(part.particles.vx[k], full.particles.vx[k]);
  }
}

// ------------------------------------------------------------------ resume keys (item 2)

TEST_F(Guards, ResumeMayChangeOutputsAndLaterStagesOnly) {
  auto resolved = [](const std::vector<std::string>& sets, const std::string& text = k_case) {
    return core::read_case_text(text, "case.toml", sets).resolved_text;
  };
  const std::string base = resolved({});
  const std::string two = k_case + "\n[[stage]]\nname = \"rest\"\nsteps = 5\n";
  const std::string base2 = resolved({}, two);
  auto conflicts = [&](const std::vector<std::string>& sets, std::size_t first_free,
                       const std::string& text = k_case) {
    return core::resume_conflicts(text == k_case ? base : base2, resolved(sets, text), first_free);
  };
  // Allowed: outputs, threads, kernel, name, and stages not yet started (also added ones).
  EXPECT_TRUE(
      conflicts({"output.series_interval=7", "checkpoint.interval=9", "simulation.threads=1",
                 "simulation.kernel=\"scalar\"", "simulation.name=other", "measure.energy=false"},
                1)
          .empty());
  EXPECT_TRUE(conflicts({"stage.1.steps=50"}, 1, two).empty());
  // A section that exists on one side only, holding free keys only.
  const std::string bare = replace(k_case, "[simulation]\nname = \"guards\"\ndt = \"50 ns\"\n", "");
  EXPECT_TRUE(
      core::resume_conflicts(resolved({}, bare), resolved({"simulation.threads=1"}, bare), 1)
          .empty());
  EXPECT_TRUE(core::resume_conflicts(base, base2, 1).empty());  // a stage added after the last
  EXPECT_TRUE(core::resume_conflicts(resolved({"material.0.kn=1000000"}),
                                     resolved({"material.0.kn=1e6"}), 1)
                  .empty());  // the same number, written differently
  // Refused, naming the key and both values.
  const auto gravity = conflicts({"simulation.gravity=[0, 0, -9.81]"}, 1);
  ASSERT_EQ(gravity.size(), 1u);
  EXPECT_HAS(gravity[0], "simulation.gravity = (not set: the default) in the checkpoint's case");
  EXPECT_HAS(gravity[0], "-9.81");
  const auto velocity = conflicts({"generate.0.velocity=[\"0.3 m/s\", 0, 0]"}, 1);
  ASSERT_EQ(velocity.size(), 1u);
  EXPECT_HAS(velocity[0], "generate.0.velocity = [ '0.25 m/s', 0, 0 ]");
  EXPECT_HAS(velocity[0], "[ '0.3 m/s', 0, 0 ] now");
  for (const char* set : {"simulation.seed=4", "wall.0.friction=0.3", "wall.0.point=[0, 0, 0]",
                          "stage.0.time=\"0.2 ms\"", "simulation.precision=\"float\""})
    EXPECT_EQ(conflicts({set}, 1).size(), 1u) << set;
  EXPECT_HAS(
      conflicts({"stage.0.walls.floor.motion=\"fixed\""}, 1).at(0),
      "stage.0.walls.floor.motion = (not set: the default) in the checkpoint's case, 'fixed' now");
  EXPECT_EQ(conflicts({"stage.1.steps=50"}, 2, two).size(), 1u);  // stage 1 had started
  EXPECT_HAS(core::resume_conflicts(base2, base, 2).at(0), "stage: 2 entries");
}

TEST_F(Guards, OverridesAreKeptAndTheResolvedTextReproducesThem) {
  const std::vector<std::string> sets{"stage.0.time=\"0.2 ms\"", "simulation.seed=9"};
  const core::CaseSpec spec = core::read_case_text(k_case, "case.toml", sets);
  EXPECT_EQ(spec.overrides, sets);
  const core::CaseSpec again = core::read_case_text(spec.resolved_text, "case.toml");
  EXPECT_EQ(again.stages[0].duration, spec.stages[0].duration);
  EXPECT_EQ(again.simulation.seed, 9u);
  EXPECT_TRUE(again.overrides.empty());
}

}  // namespace
