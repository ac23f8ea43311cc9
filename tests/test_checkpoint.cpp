// Damaged and edited checkpoints (issue Step 5, item 1): every damage is refused with an
// InputError naming the file, the dataset or attribute and the reason, before the system is
// touched. Edits behind the checksum rewrite the dataset and its checksum, so that the
// validators must find them; raw byte flips leave the checksum stale, so that it must.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "core/io/checkpoint.hpp"
#include "core/io/input_error.hpp"
#include "test_util.hpp"
#include "tests/fuzz/checkpoint_edit.hpp"

namespace fracdem {
namespace {

namespace fs = std::filesystem;
namespace ck = test::ckpt;
constexpr double k_nan = std::numeric_limits<double>::quiet_NaN();

using fracdem::test::ScratchDir;

constexpr int k_steps = 300;

class DamagedCheckpoint : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new ScratchDir("checkpoint_damage");
    const core::System s = ck::run_scene(k_steps);
    base_ = dir_->path / "valid.h5";
    io::write_checkpoint(base_, s, {{"stage", std::int64_t{0}}});
    n_ = s.particles.size();
    pairs_ = s.pairs.size();
    bonds_ = s.bonds.size();
    wall_contacts_ = s.walls[0].idx.size();
  }
  static void TearDownTestSuite() { delete dir_; }

  // A fresh copy of the valid checkpoint, edited by `edit`.
  fs::path damaged(const std::function<void(hid_t)>& edit) const {
    const fs::path p = dir_->path / "damaged.h5";
    fs::copy_file(base_, p, fs::copy_options::overwrite_existing);
    {
      ck::File f(p);
      edit(f);
    }
    return p;
  }

  // The message of the refusal, after checking that it is an InputError naming the file and
  // that the system it was read into is untouched.
  static std::string refusal(const fs::path& p) {
    core::System s = ck::scene();
    const double x0 = s.particles.x[0];
    try {
      io::read_checkpoint(p, s);
    } catch (const core::InputError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("checkpoint '" + p.string() + "'"), std::string::npos) << msg;
      EXPECT_EQ(s.particles.x[0], x0);
      EXPECT_EQ(s.step, 0u);
      return msg;
    } catch (const std::exception& e) {
      ADD_FAILURE() << "not an InputError: " << e.what();
      return e.what();
    }
    ADD_FAILURE() << "the damaged checkpoint was read";
    return "";
  }

  static ScratchDir* dir_;
  static fs::path base_;
  static std::size_t n_, pairs_, bonds_, wall_contacts_;
};

ScratchDir* DamagedCheckpoint::dir_ = nullptr;
fs::path DamagedCheckpoint::base_;
std::size_t DamagedCheckpoint::n_ = 0, DamagedCheckpoint::pairs_ = 0, DamagedCheckpoint::bonds_ = 0,
            DamagedCheckpoint::wall_contacts_ = 0;

#define EXPECT_HAS(msg, text) EXPECT_NE((msg).find(text), std::string::npos) << (msg)

// A resumed run against the uninterrupted one: positions, velocities, spins, the pairs'
// history and the energy account, bit for bit.
void expect_bitwise_equal(const core::System& whole, const core::System& resumed) {
  ASSERT_EQ(resumed.particles.size(), whole.particles.size());
  const std::size_t bytes = whole.particles.size() * sizeof(double);
  EXPECT_EQ(std::memcmp(whole.particles.x.data(), resumed.particles.x.data(), bytes), 0);
  EXPECT_EQ(std::memcmp(whole.particles.vz.data(), resumed.particles.vz.data(), bytes), 0);
  EXPECT_EQ(std::memcmp(whole.particles.wy.data(), resumed.particles.wy.data(), bytes), 0);
  ASSERT_EQ(whole.pairs.size(), resumed.pairs.size());
  ASSERT_EQ(whole.bonds.size(), resumed.bonds.size());
  // State columns in the storage of the run (double, or float in precision "float").
  auto same = [](const core::StateColumn& a, const core::StateColumn& b) {
    EXPECT_EQ(a.single(), b.single());
    const auto u = a.widened(0), v = b.widened(0);
    return u.size() == v.size() &&
           (u.empty() || std::memcmp(u.data(), v.data(), u.size() * sizeof(double)) == 0);
  };
  for (auto c :
       {&core::PairList::fs_x, &core::PairList::fs_y, &core::PairList::fs_z, &core::PairList::u_p})
    EXPECT_TRUE(same(whole.pairs.*c, resumed.pairs.*c));
  for (auto c : {&core::BondList::n_force, &core::BondList::s_x, &core::BondList::s_y,
                 &core::BondList::s_z, &core::BondList::t_moment, &core::BondList::b_x,
                 &core::BondList::b_y, &core::BondList::b_z})
    EXPECT_TRUE(same(whole.bonds.*c, resumed.bonds.*c));
  EXPECT_EQ(std::memcmp(&whole.energy, &resumed.energy, sizeof whole.energy), 0);
}

TEST_F(DamagedCheckpoint, TheSceneHasEveryKindOfState) {
  EXPECT_EQ(n_, 60u);
  EXPECT_GT(pairs_, 50u);
  EXPECT_EQ(bonds_, 2u);
  EXPECT_GT(wall_contacts_, 0u);
  ck::File f(base_);
  bool shifted = false;
  for (std::int8_t sx : ck::read<std::int8_t>(f, "/pairs/sx")) shifted = shifted || sx != 0;
  EXPECT_TRUE(shifted) << "no pair across a periodic face";
}

TEST_F(DamagedCheckpoint, ValidCheckpointResumesBitwise) {
  core::System whole = ck::run_scene(2 * k_steps);
  core::System resumed = ck::scene();
  io::read_checkpoint(base_, resumed);
  for (int k = 0; k < k_steps; ++k) resumed.advance();
  expect_bitwise_equal(whole, resumed);
}

// Precision "float" stores the contact history and the bond state in float (DESIGN §6). The
// checkpoint keeps format 5's double columns (a float widens exactly), so a float run resumes
// bitwise: the columns come back in float storage with the saved bits.
TEST_F(DamagedCheckpoint, FloatStateResumesBitwise) {
  const auto f32 = kernels::Precision::f32;
  const core::System first = ck::run_scene(k_steps, f32);
  ASSERT_TRUE(first.pairs.fs_x.single() && first.bonds.n_force.single());
  ASSERT_EQ(first.pairs.fs_x.floats().size(), first.pairs.size());
  const fs::path p = dir_->path / "float.h5";
  io::write_checkpoint(p, first, {{"stage", std::int64_t{0}}});
  {
    // Written in double, every value a float's.
    ck::File f(p);
    std::size_t sheared = 0;
    for (const char* name : {"/pairs/fs_x", "/pairs/fs_y", "/pairs/fs_z"})
      for (double v : ck::read<double>(f, name)) {
        EXPECT_EQ(static_cast<double>(static_cast<float>(v)), v) << name;
        sheared += v != 0;
      }
    EXPECT_GT(sheared, 0u) << "the scene must carry shear history";
    for (double v : ck::read<double>(f, "/bonds/n_force"))
      EXPECT_EQ(static_cast<double>(static_cast<float>(v)), v);
  }
  core::System whole = ck::run_scene(2 * k_steps, f32);
  core::System resumed = ck::scene();
  resumed.precision = f32;
  io::read_checkpoint(p, resumed);
  EXPECT_TRUE(resumed.pairs.fs_x.single() && resumed.bonds.b_z.single());
  EXPECT_TRUE(resumed.pairs.fs_x.doubles().empty());
  for (int k = 0; k < k_steps; ++k) resumed.advance();
  expect_bitwise_equal(whole, resumed);
  // Float is a different run: the trajectory must not be the double one's.
  const core::System dbl = ck::run_scene(2 * k_steps);
  EXPECT_NE(std::memcmp(dbl.particles.x.data(), whole.particles.x.data(),
                        whole.particles.size() * sizeof(double)),
            0);
}

// Format 4 held the same state plus a gather index; a build of format 5 resumes it, bitwise
// the same as from the format-5 file.
TEST_F(DamagedCheckpoint, PreviousFormatResumesBitwise) {
  core::System whole = ck::run_scene(2 * k_steps);
  core::System resumed = ck::scene();
  io::read_checkpoint(damaged([](hid_t f) { ck::to_format_4(f); }), resumed);
  {
    ck::File f(dir_->path / "damaged.h5");
    EXPECT_EQ(ck::read<std::uint32_t>(f, "/pairs/csr_entry").size(), 2 * pairs_);
  }
  for (int k = 0; k < k_steps; ++k) resumed.advance();
  expect_bitwise_equal(whole, resumed);
}

TEST_F(DamagedCheckpoint, PairNamesAMissingParticle) {
  const std::string msg =
      refusal(damaged([](hid_t f) { ck::set<std::uint32_t>(f, "/pairs/j", 3, 1000000); }));
  EXPECT_HAS(msg, "dataset /pairs/j: entry 3 = 1000000 is out of range [0, 60)");
}

TEST_F(DamagedCheckpoint, RandomByteFlipsInBondsAreFoundByTheChecksum) {
  std::mt19937_64 rng(11);
  int flips = 0;
  for (const char* name : {"i",    "j",       "id_i", "id_j", "sx",        "sy",       "model",
                           "rbar", "n_force", "s_x",  "s_y",  "s_z",       "t_moment", "b_x",
                           "b_y",  "b_z",     "up_n", "up_s"}) {
    const std::string path = std::string("/bonds/") + name;
    std::size_t bytes = 0;
    {
      ck::File f(base_);
      const hid_t d = H5Dopen2(f, path.c_str(), H5P_DEFAULT);
      bytes = H5Dget_storage_size(d);
      H5Dclose(d);
    }
    ASSERT_GT(bytes, 0u) << path;
    for (int rep = 0; rep < 3; ++rep, ++flips) {
      const fs::path p = dir_->path / "flipped.h5";
      fs::copy_file(base_, p, fs::copy_options::overwrite_existing);
      const auto mask = static_cast<unsigned char>(1u << (rng() % 8));
      ck::flip_byte(p, path, rng() % bytes, mask);
      const std::string msg = refusal(p);
      EXPECT_HAS(msg, "dataset " + path + ": the checksum over its data does not match");
    }
  }
  EXPECT_EQ(flips, 54);  // 18 datasets, 3 flips each
}

TEST_F(DamagedCheckpoint, AnAttributeChangedBehindTheChecksumIsFound) {
  const std::string msg = refusal(damaged([](hid_t f) {
    const hid_t o = H5Oopen(f, "/energy", H5P_DEFAULT);
    const hid_t a = H5Aopen(o, "kinetic", H5P_DEFAULT);
    const double v = 1.0;
    H5Awrite(a, H5T_NATIVE_DOUBLE, &v);
    H5Aclose(a);
    H5Oclose(o);
  }));
  EXPECT_HAS(msg, "group /energy: the checksum over its attributes does not match");
}

TEST_F(DamagedCheckpoint, ParticleIdOutOfRange) {
  const std::string msg =
      refusal(damaged([](hid_t f) { ck::set<std::uint32_t>(f, "/particles/id", 3, 1000); }));
  EXPECT_HAS(msg, "dataset /particles/id: entry 3 = 1000 is out of range [0, 60)");
}

TEST_F(DamagedCheckpoint, DuplicateParticleIds) {
  const std::string msg = refusal(damaged([](hid_t f) {
    std::vector<std::uint32_t> id = ck::read<std::uint32_t>(f, "/particles/id");
    id[9] = id[4];
    ck::write(f, "/particles/id", id);
  }));
  EXPECT_HAS(msg, "dataset /particles/id: entry 9 = ");
  EXPECT_HAS(msg, "is given twice");
}

TEST_F(DamagedCheckpoint, NegativeInverseMass) {
  const std::string msg =
      refusal(damaged([](hid_t f) { ck::set<double>(f, "/particles/inv_mass", 7, -1.0); }));
  EXPECT_HAS(msg, "dataset /particles/inv_mass: entry 7 = -1 is negative");
}

TEST_F(DamagedCheckpoint, NonFiniteParticleColumns) {
  std::string msg =
      refusal(damaged([](hid_t f) { ck::set<double>(f, "/particles/vx", 2, k_nan); }));
  EXPECT_HAS(msg, "dataset /particles/vx: entry 2 = nan is not finite");
  msg = refusal(damaged([](hid_t f) {
    ck::set<double>(f, "/particles/z", 5, std::numeric_limits<double>::infinity());
  }));
  EXPECT_HAS(msg, "dataset /particles/z: entry 5 = inf is not finite");
  // Finite, but where no run can take a particle.
  msg = refusal(damaged([](hid_t f) { ck::set<double>(f, "/particles/x", 5, 1e300); }));
  EXPECT_HAS(msg, "dataset /particles/x: entry 5 = 1.0000000000000001e+300 lies far outside");
}

TEST_F(DamagedCheckpoint, BadParticleProperties) {
  std::string msg =
      refusal(damaged([](hid_t f) { ck::set<double>(f, "/particles/radius", 1, 0.0); }));
  EXPECT_HAS(msg, "dataset /particles/radius: entry 1 = 0 is not > 0");
  msg = refusal(damaged([](hid_t f) { ck::set<std::uint32_t>(f, "/particles/material", 1, 3); }));
  EXPECT_HAS(msg, "dataset /particles/material: entry 1 = 3 is out of range [0, 3)");
  msg =
      refusal(damaged([](hid_t f) { ck::set<std::uint32_t>(f, "/particles/flags", 1, 1u << 7); }));
  EXPECT_HAS(msg, "dataset /particles/flags: entry 1 = 128 has unknown bits");
  // The padding (60 particles pad to 64 here) must stay inert.
  msg = refusal(damaged([](hid_t f) { ck::set<double>(f, "/particles/inv_mass", 62, 1.0); }));
  EXPECT_HAS(msg, "group /particles: padding entry 62 is not inert");
}

// The plastic zone is shale only (DESIGN §5): material 0 of the scene bonds with nothing.
TEST_F(DamagedCheckpoint, YieldedProppantIsRefused) {
  const std::string msg = refusal(damaged([](hid_t f) {
    ck::set<std::uint32_t>(f, "/particles/material", 1, 0);
    ck::set<std::uint32_t>(f, "/particles/flags", 1, core::k_yielded);
  }));
  EXPECT_HAS(msg, "dataset /particles/flags: entry 1 = 16 marks a particle of a material that");
}

TEST_F(DamagedCheckpoint, NaNWallPoint) {
  const std::string msg = refusal(damaged([](hid_t f) {
    ck::set_attr(f, "/walls/000", "point", std::vector<double>{k_nan, 0.0, 0.0});
  }));
  EXPECT_HAS(msg, "attribute /walls/000/point: holds nan, not a finite number");
}

TEST_F(DamagedCheckpoint, WallContactOutOfRange) {
  std::string msg =
      refusal(damaged([](hid_t f) { ck::set<std::uint32_t>(f, "/walls/000/idx", 0, 60); }));
  EXPECT_HAS(msg, "dataset /walls/000/idx: entry 0 = 60 is out of range [0, 60)");
  msg = refusal(damaged([](hid_t f) {
    std::vector<std::uint32_t> ids = ck::read<std::uint32_t>(f, "/walls/000/ids");
    ids[0] = (ids[0] + 1) % 60;
    ck::write(f, "/walls/000/ids", ids);
  }));
  EXPECT_HAS(msg, "dataset /walls/000/ids: entry 0 = ");
}

TEST_F(DamagedCheckpoint, TimeStepZeroOrNegative) {
  for (double dt : {0.0, -1e-7}) {
    const std::string msg =
        refusal(damaged([&](hid_t f) { ck::set_attr(f, "/", "dt", std::vector<double>{dt}); }));
    EXPECT_HAS(msg, "attribute /dt: = " + std::string(dt == 0 ? "0" : "-9.9999999999999995e-08") +
                        " is not > 0");
  }
  const std::string msg =
      refusal(damaged([&](hid_t f) { ck::set_attr(f, "/", "time", std::vector<double>{k_nan}); }));
  EXPECT_HAS(msg, "attribute /time: = nan is not finite");
}

TEST_F(DamagedCheckpoint, BondNamesTheWrongParticle) {
  std::string msg = refusal(damaged([](hid_t f) {
    std::vector<std::uint32_t> id = ck::read<std::uint32_t>(f, "/bonds/id_i");
    id[0] = (id[0] + 1) % 60;
    ck::write(f, "/bonds/id_i", id);
  }));
  EXPECT_HAS(msg, "dataset /bonds/id_i: entry 0 = ");
  EXPECT_HAS(msg, "but particle i = ");
  msg = refusal(damaged([](hid_t f) { ck::set<std::uint32_t>(f, "/bonds/model", 1, 2); }));
  EXPECT_HAS(msg, "dataset /bonds/model: entry 1 = 2 is out of range [0, 2)");
}

TEST_F(DamagedCheckpoint, InconsistentLengths) {
  const std::string msg = refusal(damaged([](hid_t f) {
    std::vector<double> v = ck::read<double>(f, "/pairs/fs_y");
    v.pop_back();
    ck::write(f, "/pairs/fs_y", v);
  }));
  EXPECT_HAS(msg, "dataset /pairs/fs_y: has " + std::to_string(pairs_ - 1) + " entries, expected " +
                      std::to_string(pairs_) + " (as many as /pairs/i)");
}

// A particle count of 1e12 is refused at once; so is a count the file's data cannot hold,
// even with every column declared that long: a dataset declared with 2^31 entries but never
// written holds no data, and the reader must not allocate (2^31 particles x 21 columns would
// be 360 GB) before it finds that out.
TEST_F(DamagedCheckpoint, HugeParticleCountIsRefusedWithoutAllocating) {
  std::string msg = refusal(damaged(
      [](hid_t f) { ck::set_attr(f, "/particles", "count", std::int64_t{1000000000000}); }));
  EXPECT_HAS(msg, "attribute /particles/count: = 1000000000000 is out of range [0, 4294967294]");

  const std::int64_t n = std::int64_t{1} << 31;
  const auto start = std::chrono::steady_clock::now();
  msg = refusal(damaged([&](hid_t f) {
    ck::set_attr(f, "/particles", "count", n);
    ck::set_attr(f, "/particles", "padded_size", n);
    for (const char* c : {"x", "y", "z"}) {
      const std::string path = std::string("/particles/") + c;
      H5Ldelete(f, path.c_str(), H5P_DEFAULT);
      const hsize_t dims = static_cast<hsize_t>(n);
      const hid_t sp = H5Screate_simple(1, &dims, nullptr);
      const hid_t d =
          H5Dcreate2(f, path.c_str(), H5T_NATIVE_DOUBLE, sp, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
      H5Sclose(sp);
      H5Dclose(d);
    }
  }));
  EXPECT_HAS(msg, "dataset /particles/x: declares 2147483648 entries, but the file holds 0 bytes");
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_LT(seconds, 5.0) << "the refusal took long enough to have allocated";
}

TEST_F(DamagedCheckpoint, WrongFormatVersion) {
  const std::string msg =
      refusal(damaged([](hid_t f) { ck::set_attr(f, "/", "format_version", std::int64_t{3}); }));
  EXPECT_HAS(msg, "has format version 3, this build reads versions 4 to 5");
  EXPECT_HAS(refusal(damaged([](hid_t f) {
               ck::set_attr(f, "/", "format_version", std::int64_t{6});
             })),
             "has format version 6, this build reads versions 4 to 5");
}

TEST_F(DamagedCheckpoint, MissingDatasetOrWrongType) {
  std::string msg = refusal(damaged([](hid_t f) { H5Ldelete(f, "/pairs/u_p", H5P_DEFAULT); }));
  EXPECT_HAS(msg, "dataset /pairs/u_p: opening dataset 'u_p'");
  msg = refusal(damaged([](hid_t f) {
    const std::vector<double> v = ck::read<double>(f, "/particles/radius");
    ck::write(f, "/particles/radius", std::vector<float>(v.begin(), v.end()));
  }));
  EXPECT_HAS(msg, "dataset /particles/radius: is not stored as float64");
}

// Found by the fuzz target: a finite but huge velocity is a valid-looking state; the next drift
// takes the particle 1e293 m along the periodic x axis, and the rebuild's wrap counted the box
// lengths in an int (undefined behaviour). The stability guard now stops a particle a box
// length out along periodic axes too, before the wrap.
TEST_F(DamagedCheckpoint, AHugeVelocityAlongAPeriodicAxisIsStoppedByTheGuard) {
  const fs::path p = damaged([](hid_t f) { ck::set<double>(f, "/particles/vx", 4, 1e300); });
  core::System s = ck::scene();
  io::read_checkpoint(p, s);
  try {
    for (int k = 0; k < 3; ++k) s.advance();
    ADD_FAILURE() << "a particle 1e293 m out of the periodic box went on";
  } catch (const core::InstabilityError& e) {
    EXPECT_HAS(std::string(e.what()), "has left the domain");
  }
}

TEST(Checkpoint, NotACheckpointFileIsBadInput) {
  ScratchDir dir("checkpoint_notafile");
  core::System s = ck::scene();
  for (const fs::path& p : {dir.path / "missing.h5", dir.path}) {
    try {
      io::read_checkpoint(p, s);
      ADD_FAILURE() << p;
    } catch (const core::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace fracdem
