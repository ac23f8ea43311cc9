// The output folder (issue 9, items 3 and 5): its lock, and files that are new files of the run,
// never written through a link planted at their names. Each planted link points to a file
// outside the folder whose content must come through unchanged.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "core/io/checkpoint.hpp"
#include "core/io/h5_util.hpp"
#include "core/io/input_error.hpp"
#include "core/io/output_h5.hpp"
#include "core/io/run_folder.hpp"
#include "physics_util.hpp"
#include "test_util.hpp"

using namespace fracdem;
namespace fs = std::filesystem;

namespace {

using fracdem::test::ScratchDir;

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void put(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

// A file outside the folder and a link to it at `name` inside the folder.
fs::path plant_link(const fs::path& folder, const fs::path& outside, const std::string& name) {
  const fs::path target = outside / ("target_" + name);
  put(target, "precious " + name);
  fs::create_symlink(target, folder / name);
  return target;
}

std::string lock_text(const fs::path& folder) {
  return slurp(folder / core::RunFolder::k_lock_name);
}

core::System tiny_system() {
  core::System s = test::make_system({test::elastic_material(1e5, 5e4)}, 1e-4, 0.05);
  s.particles.add(0.0, 0.0, 0.0, 1e-3, 2650, 0);
  s.particles.add(0.003, 0.0, 0.0, 1e-3, 2650, 0);
  s.prepare();
  return s;
}

}  // namespace

TEST(RunFolder, ASecondLockIsRefusedNamingTheHolder) {
  ScratchDir dir("second");
  const fs::path out = dir.path / "a" / "b";  // missing parents are made
  core::RunFolder first(out);
  EXPECT_TRUE(first.note().empty());
  EXPECT_NE(lock_text(out).find("pid " + std::to_string(::getpid()) + "\n"), std::string::npos);
  // flock is per open file, so a second RunFolder in this process meets the first's lock as
  // another process would.
  try {
    core::RunFolder second(out);
    ADD_FAILURE() << "a second lock on one folder was granted";
  } catch (const core::EnvironmentError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("in use by another run (PID " + std::to_string(::getpid())), std::string::npos)
        << m;
    EXPECT_NE(m.find(out.string()), std::string::npos) << m;
  }
  // The refused one must not have taken the lock file away from the holder.
  EXPECT_TRUE(fs::exists(out / core::RunFolder::k_lock_name));
}

TEST(RunFolder, ReleaseRemovesTheLockFileAndFreesTheFolder) {
  ScratchDir dir("release");
  { core::RunFolder first(dir.path); }
  EXPECT_FALSE(fs::exists(dir.path / core::RunFolder::k_lock_name));
  core::RunFolder again(dir.path);
  EXPECT_TRUE(again.note().empty()) << again.note();
}

TEST(RunFolder, AStaleLockIsTakenOverWithANote) {
  ScratchDir dir("stale");
  put(dir.path / core::RunFolder::k_lock_name,
      "pid 999999999\nstarted 2026-01-01T00:00:00Z\nhost elsewhere\n");
  core::RunFolder folder(dir.path);
  EXPECT_NE(folder.note().find("stale lock of PID 999999999 on elsewhere"), std::string::npos)
      << folder.note();
  EXPECT_NE(lock_text(dir.path).find("pid " + std::to_string(::getpid()) + "\n"),
            std::string::npos);
}

TEST(RunFolder, APlantedLockSymlinkIsNotFollowed) {
  ScratchDir dir("lock_link");
  fs::create_directories(dir.path / "out");
  const fs::path target = plant_link(dir.path / "out", dir.path, core::RunFolder::k_lock_name);
  {
    core::RunFolder folder(dir.path / "out");
    EXPECT_FALSE(fs::is_symlink(dir.path / "out" / core::RunFolder::k_lock_name));
  }
  EXPECT_EQ(slurp(target), std::string("precious ") + core::RunFolder::k_lock_name);
}

TEST(RunFolder, AFolderThatIsAFileIsRefused) {
  ScratchDir dir("not_folder");
  put(dir.path / "out", "x");
  EXPECT_THROW(core::RunFolder(dir.path / "out"), core::EnvironmentError);
  EXPECT_THROW(core::RunFolder(dir.path / "out" / "below"), core::EnvironmentError);
}

TEST(RunFolder, EarlierOutputsAreRemovedButNothingElse) {
  ScratchDir dir("clear");
  const fs::path out = dir.path / "out", outside = dir.path / "outside";
  fs::create_directories(out);
  fs::create_directories(outside);
  // An earlier result whose series are "time" and "step": its plots are time.png and step.png.
  core::System s = tiny_system();
  {
    io::ResultWriter w(out, "case", io::RunMeta{});
    w.append_series({{"time", 0.0}, {"step", 0.0}});
    w.finish(s, {});
  }
  const std::vector<std::string> outputs = {"checkpoint_0000001000.h5",
                                            "checkpoint_final.h5",
                                            "checkpoint_0000002000.h5.tmp",
                                            "summary.json",
                                            "summary.json.tmp",
                                            "series.csv",
                                            "case.toml",
                                            "case.toml.tmp",
                                            "result.h5.tmp",
                                            "result.xmf.tmp",
                                            "energies.png",
                                            "time.png",
                                            "step.png"};
  for (const auto& n : outputs) put(out / n, n);
  const std::vector<std::string> others = {"notes.txt", "other.png", "checkpoint.txt",
                                           "my_result.h5"};
  for (const auto& n : others) put(out / n, n);
  fs::create_directories(out / "checkpoint_dir.h5");  // a folder is never removed
  const fs::path target = plant_link(out, outside, "checkpoint_0000003000.h5");
  put(out / "checkpoint_0000004000.h5", "resume from me");

  core::RunFolder folder(out);
  const std::vector<std::string> removed =
      folder.clear_earlier_outputs(out / "checkpoint_0000004000.h5");
  std::vector<std::string> expected = outputs;
  expected.insert(expected.end(), {"result.h5", "result.xmf", "checkpoint_0000003000.h5"});
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(removed, expected);
  for (const auto& n : expected) EXPECT_FALSE(fs::exists(fs::symlink_status(out / n))) << n;
  for (const auto& n : others) EXPECT_TRUE(fs::exists(out / n)) << n;
  EXPECT_TRUE(fs::is_directory(out / "checkpoint_dir.h5"));
  EXPECT_EQ(slurp(out / "checkpoint_0000004000.h5"), "resume from me");
  EXPECT_EQ(slurp(target), "precious checkpoint_0000003000.h5") << "removed through the link";
  EXPECT_TRUE(fs::exists(out / core::RunFolder::k_lock_name));
}

TEST(Files, WriteAtomicallyNeverFollowsAPlantedTemporary) {
  ScratchDir dir("atomic");
  const fs::path target = plant_link(dir.path, dir.path, "summary.json.tmp");
  core::write_file_atomically(dir.path / "summary.json", "{}\n");
  EXPECT_EQ(slurp(dir.path / "summary.json"), "{}\n");
  EXPECT_FALSE(fs::exists(fs::symlink_status(dir.path / "summary.json.tmp")));
  EXPECT_EQ(slurp(target), "precious summary.json.tmp");
  // A dangling link too: following it would create the file it names.
  fs::create_symlink(dir.path / "created_through_link", dir.path / "series.csv.tmp");
  core::write_file_atomically(dir.path / "series.csv", "a\n");
  EXPECT_FALSE(fs::exists(dir.path / "created_through_link"));
}

TEST(Files, AFolderAtATemporaryNameIsRefused) {
  ScratchDir dir("tmp_dir");
  fs::create_directories(dir.path / "case.toml.tmp");
  try {
    core::write_file_atomically(dir.path / "case.toml", "x");
    ADD_FAILURE() << "wrote over a folder";
  } catch (const core::EnvironmentError& e) {
    EXPECT_NE(std::string(e.what()).find("case.toml.tmp"), std::string::npos) << e.what();
  }
}

TEST(Files, HdfCreateNeverFollowsAPlantedLink) {
  ScratchDir dir("h5_link");
  const fs::path target = plant_link(dir.path, dir.path, "x.h5");
  {
    const io::h5::Handle f = io::h5::create_file(dir.path / "x.h5");
    io::h5::write_attr(f, "a", 1.0);
  }
  EXPECT_EQ(slurp(target), "precious x.h5");
  EXPECT_TRUE(fs::is_regular_file(fs::symlink_status(dir.path / "x.h5")));
}

TEST(Files, HdfErrorsFromTheSystemAreEnvironmentErrorsWithTheErrnoText) {
  ScratchDir dir("h5_errno");
  try {
    io::h5::create_file(dir.path / "missing" / "x.h5");
    ADD_FAILURE() << "created a file in a missing folder";
  } catch (const core::EnvironmentError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("missing/x.h5"), std::string::npos) << m;
    EXPECT_NE(m.find("No such file or directory"), std::string::npos) << m;
  }
}

TEST(Files, ResultTemporariesNeverFollowPlantedLinks) {
  ScratchDir dir("result_links");
  const fs::path out = dir.path / "out";
  fs::create_directories(out);
  const fs::path h5 = plant_link(out, dir.path, "result.h5.tmp");
  const fs::path xmf = plant_link(out, dir.path, "result.xmf.tmp");
  const fs::path final_h5 = plant_link(out, dir.path, "result.h5");
  core::System s = tiny_system();
  {
    io::ResultWriter w(out, "case", io::RunMeta{});
    w.append_series(io::standard_series(s));
    w.write_frame(s);
    w.finish(s, {});
  }
  EXPECT_EQ(slurp(h5), "precious result.h5.tmp");
  EXPECT_EQ(slurp(xmf), "precious result.xmf.tmp");
  EXPECT_EQ(slurp(final_h5), "precious result.h5");
  EXPECT_TRUE(fs::is_regular_file(fs::symlink_status(out / "result.h5")));
  EXPECT_TRUE(fs::is_regular_file(fs::symlink_status(out / "result.xmf")));
}

TEST(Files, CheckpointTemporaryNeverFollowsAPlantedLink) {
  ScratchDir dir("ckpt_link");
  const fs::path target = plant_link(dir.path, dir.path, "checkpoint_final.h5.tmp");
  core::System s = tiny_system();
  io::write_checkpoint(dir.path / "checkpoint_final.h5", s);
  EXPECT_EQ(slurp(target), "precious checkpoint_final.h5.tmp");
  EXPECT_TRUE(fs::is_regular_file(fs::symlink_status(dir.path / "checkpoint_final.h5")));
}

// result.xmf only points into result.h5: when result.h5 cannot be put in place, result.xmf must
// not appear either (the h5 goes first).
TEST(Files, ResultXmfNeverExistsWithoutResultH5) {
  ScratchDir dir("xmf_order");
  core::System s = tiny_system();
  io::ResultWriter w(dir.path, "case", io::RunMeta{});
  w.write_frame(s);
  // A non-empty folder at the final name makes the rename fail.
  fs::create_directories(dir.path / "result.h5" / "in_the_way");
  EXPECT_THROW(w.finish(s, {}), core::EnvironmentError);
  EXPECT_FALSE(fs::exists(dir.path / "result.xmf"));
}
