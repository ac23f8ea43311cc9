// The sticky per-particle yielded flag of the plastic zone (DESIGN §3.2, §5): set by a yielded
// contact, a yielded bond or a broken bond; kept after the contact separates and its history
// is gone; never set on proppant (a material that bonds with nothing); carried through the
// Morton reorder and a checkpoint round trip; and what the output frames' "plastic" field shows.
#include <gtest/gtest.h>

#include <filesystem>

#include "core/io/checkpoint.hpp"
#include "core/io/output_h5.hpp"
#include "core/step/yield_flag.hpp"
#include "physics_util.hpp"

using namespace fracdem;
using namespace fracdem::test;

namespace {

constexpr double k_r = 1e-3;      // [m]
constexpr double k_rho = 2650.0;  // [kg/m^3]

// Material 0 "shale" (bonds with itself through the model; no bond is installed unless a test
// asks), material 1 "proppant" (no bond model). Both yield at sigma_y = 1 kPa, so that a
// 0.1 m/s collision (elastic peak overlap v sqrt(m/2 / K) ~ 1 um) passes the yield overlap
// F_y / K = sigma_y pi R^2 / 5e4 N/m ~ 0.06 um by far.
core::System two_grains(std::uint32_t mat_a, std::uint32_t mat_b, double v) {
  core::Material shale = elastic_material(1e5, 1e5), proppant = elastic_material(1e5, 1e5);
  shale.name = "shale";
  proppant.name = "proppant";
  for (core::Material* m : {&shale, &proppant}) m->yield_stress = 1e3, m->hardening = 0.1;
  core::System s = make_system({shale, proppant}, 0.2 * k_r, 0.1);
  core::BondModel b;
  b.bond_modulus = 1e9;
  s.materials.bond_models = {b};  // shale with shale
  // Particle 0 at +x, particle 1 at -x: the Morton reorder puts 1 first, so indices and ids
  // disagree after the first rebuild.
  s.particles.add(1.05 * k_r, 0, 0, k_r, k_rho, mat_a);
  s.particles.add(-1.05 * k_r, 0, 0, k_r, k_rho, mat_b);
  s.particles.vx[0] = -v;
  s.particles.vx[1] = v;
  return s;
}

bool flagged(const core::System& s, core::ParticleId id) {
  return (s.particles.flags[index_of(s, id)] & core::k_yielded) != 0;
}

double max_up(const core::System& s) {
  double m = 0;
  for (std::size_t k = 0; k < s.pairs.size(); ++k) m = std::max(m, s.pairs.u_p[k]);
  return m;
}

// Runs until the grains have collided, dented and flown apart beyond the skin.
void collide_and_separate(core::System& s, double& up_seen) {
  s.prepare();
  s.dt = 0.2 * core::critical_time_step(s);
  up_seen = 0;
  for (int k = 0; k < 20000; ++k) {
    s.advance();
    up_seen = std::max(up_seen, max_up(s));
  }
}

TEST(YieldFlag, ContactThatYieldedAndSeparatedStaysFlagged) {
  core::System s = two_grains(0, 0, 0.1);
  double up_seen = 0;
  collide_and_separate(s, up_seen);
  ASSERT_GT(up_seen, 0.0) << "the contact must yield, or the test shows nothing";
  // Separated: no pair carries a dent any more (the pair left the list), yet both stay flagged.
  EXPECT_EQ(max_up(s), 0.0);
  const double gap = std::abs(s.particles.x[0] - s.particles.x[1]) - 2 * k_r;
  EXPECT_GT(gap, 0.2 * k_r) << "the grains must have flown apart beyond the skin";
  EXPECT_TRUE(flagged(s, 0));
  EXPECT_TRUE(flagged(s, 1));
  // The reorder has run (ids and indices disagree) and the flag followed the ids.
  EXPECT_EQ(s.particles.id[0], 1u);
  const auto frame = io::plastic_flags(s);
  EXPECT_EQ(frame[0], 1);
  EXPECT_EQ(frame[1], 1);
}

TEST(YieldFlag, ElasticCollisionFlagsNothing) {
  core::System s = two_grains(0, 0, 1e-4);  // peak overlap ~1 nm, below the yield overlap
  double up_seen = 0;
  collide_and_separate(s, up_seen);
  EXPECT_EQ(up_seen, 0.0);
  EXPECT_FALSE(flagged(s, 0));
  EXPECT_FALSE(flagged(s, 1));
}

TEST(YieldFlag, ProppantIsNeverFlagged) {
  core::System s = two_grains(0, 1, 0.1);
  double up_seen = 0;
  collide_and_separate(s, up_seen);
  ASSERT_GT(up_seen, 0.0);
  EXPECT_TRUE(flagged(s, 0));   // shale
  EXPECT_FALSE(flagged(s, 1));  // proppant
  core::System q = two_grains(1, 1, 0.1);
  collide_and_separate(q, up_seen);
  ASSERT_GT(up_seen, 0.0);
  EXPECT_FALSE(flagged(q, 0));
  EXPECT_FALSE(flagged(q, 1));
}

TEST(YieldFlag, BrokenBondFlagsBothParticles) {
  core::Material shale = elastic_material(1e5, 1e5);
  core::System s = make_system({shale}, 0.2 * k_r, 0.1);
  core::BondModel b;
  b.bond_modulus = 1e9;
  b.gap_tolerance = 0.05;
  b.tensile_strength = 1e5;  // elastic to the break: no plastic displacement on the way
  s.materials.bond_models = {b};
  s.particles.add(0, 0, 0, k_r, k_rho, 0, core::k_fixed);
  s.particles.add(2 * k_r, 0, 0, k_r, k_rho, 0, core::k_prescribed_velocity);
  s.particles.vx[1] = 0.01;
  ASSERT_EQ(core::install_bonds(s), 1u);
  s.prepare();
  // Both particles are driven, so the stability bound does not apply; any dt that resolves
  // the ~2e-7 m stretch to the break (K̄_n A = 1.6e6 N/m, 0.31 N) in many steps will do.
  s.dt = 1e-7;
  for (int k = 0; k < 5000 && s.bonds.size() == 1; ++k) {
    EXPECT_FALSE(flagged(s, 0)) << "flagged before the break";
    s.advance();
  }
  ASSERT_EQ(s.bonds.size(), 0u) << "the bond must break";
  EXPECT_TRUE(flagged(s, 0));
  EXPECT_TRUE(flagged(s, 1));
}

TEST(YieldFlag, SurvivesCheckpointRoundTrip) {
  core::System s = two_grains(0, 1, 0.1);
  double up_seen = 0;
  collide_and_separate(s, up_seen);
  ASSERT_TRUE(flagged(s, 0));
  const auto dir = std::filesystem::temp_directory_path() / "fracdem_yield_flag_test";
  std::filesystem::create_directories(dir);
  io::write_checkpoint(dir / "c.h5", s);
  core::System r = two_grains(0, 1, 0.1);
  io::read_checkpoint(dir / "c.h5", r);
  std::filesystem::remove_all(dir);
  EXPECT_TRUE(flagged(r, 0));
  EXPECT_FALSE(flagged(r, 1));
  // The restored run keeps it: the grains are apart, nothing re-sets it.
  for (int k = 0; k < 100; ++k) r.advance();
  EXPECT_TRUE(flagged(r, 0));
}

}  // namespace
