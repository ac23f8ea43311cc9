// Contact history and per-particle state survive Morton reorders and rebuilds, keyed by stable
// ids; histories of pairs that separated are gone.
#include <gtest/gtest.h>

#include <map>
#include <numeric>
#include <random>

#include "core/step/neighbor_search.hpp"
#include "test_util.hpp"

using namespace fracdem::core;
using fracdem::test::random_particles;

namespace {

struct Stored {
  ParticleId id_j;  // which id the force acts on
  double fs_x, fs_y, fs_z, u_p;
};

// An outside reorder (as a load balancer would make): particles and the pair list's indices
// move together; the pair list is no longer sorted, which the archive must not need.
void shuffle_particles(ParticleStore& p, PairList& pairs, std::mt19937_64& rng) {
  std::vector<std::uint32_t> perm(p.size());
  std::iota(perm.begin(), perm.end(), 0u);
  std::shuffle(perm.begin(), perm.end(), rng);
  p.permute(perm);
  std::vector<std::uint32_t> new_of_old(p.size());
  for (std::size_t k = 0; k < perm.size(); ++k) new_of_old[perm[k]] = static_cast<std::uint32_t>(k);
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    pairs.i[k] = new_of_old[pairs.i[k]];
    pairs.j[k] = new_of_old[pairs.j[k]];
  }
}

// In double and in float storage (precision "float", DESIGN §6): the float history is carried
// with its bits, and stays in float.
class HistoryCarry : public ::testing::TestWithParam<bool> {};

TEST_P(HistoryCarry, SurvivesHundredReordersAndRebuilds) {
  const bool single = GetParam();
  Domain d;
  d.hi = {3e-3, 3e-3, 3e-3};
  d.periodic_x = true;
  ParticleStore p = random_particles(800, d, 0.1e-3, 0.25e-3, 21);
  PairList pairs;
  pairs.set_single(single);
  NeighborSearch ns({0.05e-3, ReorderPolicy::every, 1});
  ns.rebuild(p, d, pairs, nullptr);

  // Give every overlapping pair a distinct history, as the contact kernel would.
  std::map<std::uint64_t, Stored> expect;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const auto i = pairs.i[k], j = pairs.j[k];
    const double dx = p.x[j] + pairs.sx[k] * d.length(0) - p.x[i];
    const double dy = p.y[j] - p.y[i], dz = p.z[j] - p.z[i];
    if (std::sqrt(dx * dx + dy * dy + dz * dz) >= p.radius[i] + p.radius[j]) continue;
    pairs.active[k] = 1;
    pairs.fs_x[k] = 1.0 + k;
    pairs.fs_y[k] = -2.0 * k;
    pairs.fs_z[k] = 0.5 / (1 + k);
    pairs.u_p[k] = 1e-9 * k;
    // What the column holds (rounded to float in float storage).
    expect[pair_key(p.id[i], p.id[j])] = {p.id[j], pairs.fs_x[k], pairs.fs_y[k], pairs.fs_z[k],
                                          pairs.u_p[k]};
  }
  ASSERT_GT(expect.size(), 100u);

  std::mt19937_64 rng(7);
  for (int round = 0; round < 100; ++round) {
    shuffle_particles(p, pairs, rng);
    // Translate the whole periodic sample along x: no pair changes, but particles cross the
    // periodic face (image shifts and i/j orientation change) and the Morton order changes.
    const double shift = std::uniform_real_distribution<double>(0, d.length(0))(rng);
    for (std::size_t k = 0; k < p.size(); ++k) p.x[k] += shift;
    ns.invalidate();
    const auto stats = ns.rebuild(p, d, pairs, nullptr);
    ASSERT_EQ(stats.histories_restored, expect.size()) << "round " << round;
    std::size_t matched = 0;
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      const ParticleId a = p.id[pairs.i[k]], b = p.id[pairs.j[k]];
      const auto it = expect.find(pair_key(a, b));
      if (it == expect.end()) {
        EXPECT_FALSE(pairs.active[k]);
        continue;
      }
      ++matched;
      ASSERT_TRUE(pairs.active[k]);
      const double sign = it->second.id_j == b ? 1.0 : -1.0;
      EXPECT_EQ(pairs.fs_x[k], sign * it->second.fs_x);
      EXPECT_EQ(pairs.fs_y[k], sign * it->second.fs_y);
      EXPECT_EQ(pairs.fs_z[k], sign * it->second.fs_z);
      EXPECT_EQ(pairs.u_p[k], it->second.u_p);
    }
    ASSERT_EQ(matched, expect.size());
    ASSERT_EQ(pairs.fs_x.single(), single);
    ASSERT_EQ(pairs.u_p.single() ? pairs.u_p.floats().size() : pairs.u_p.doubles().size(),
              pairs.size());
  }
  if (single) {
    // A value with more than float's bits is stored rounded: the columns are float.
    EXPECT_NE(pairs.fs_z[0], 0.5 / 3.0);
  }
}

INSTANTIATE_TEST_SUITE_P(Storage, HistoryCarry, ::testing::Values(false, true),
                         [](const auto& info) { return info.param ? "Float" : "Double"; });

TEST(History, SeparatedPairLosesItsHistory) {
  Domain d;
  d.hi = {10e-3, 10e-3, 10e-3};
  ParticleStore p;
  p.add(5e-3, 5e-3, 5e-3, 0.5e-3, 2650, 0);
  p.add(5.9e-3, 5e-3, 5e-3, 0.5e-3, 2650, 0);
  PairList pairs;
  const double skin = 0.1e-3;
  NeighborSearch ns({skin, ReorderPolicy::every, 1});
  ns.rebuild(p, d, pairs, nullptr);
  ASSERT_EQ(pairs.size(), 1u);
  pairs.active[0] = 1;
  pairs.fs_y[0] = 3.0;
  // Pull the pair beyond the cut-off: it leaves the list and its history with it.
  const std::size_t far = p.id[0] == 1 ? 0 : 1;
  p.x[far] += 3 * skin;
  ns.rebuild(p, d, pairs, nullptr);
  EXPECT_EQ(pairs.size(), 0u);
  p.x[far] -= 3 * skin;
  ns.rebuild(p, d, pairs, nullptr);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_FALSE(pairs.active[0]);
  EXPECT_EQ(pairs.fs_y[0], 0.0);
}

TEST(History, InactivePairsCarryNothing) {
  Domain d;
  d.hi = {10e-3, 10e-3, 10e-3};
  ParticleStore p;
  p.add(5e-3, 5e-3, 5e-3, 0.5e-3, 2650, 0);
  p.add(6.05e-3, 5e-3, 5e-3, 0.5e-3, 2650, 0);  // within skin, not touching
  PairList pairs;
  NeighborSearch ns({0.1e-3, ReorderPolicy::every, 1});
  ns.rebuild(p, d, pairs, nullptr);
  ASSERT_EQ(pairs.size(), 1u);
  pairs.fs_x[0] = 5.0;  // stale value on an inactive pair must not be carried
  ns.invalidate();
  ns.rebuild(p, d, pairs, nullptr);
  EXPECT_EQ(pairs.fs_x[0], 0.0);
}

class Reorder : public ::testing::TestWithParam<bool> {};

TEST_P(Reorder, PerIdStateIsIdenticalAfterAReorder) {
  const bool single = GetParam();  // bond state in float storage
  Domain d;
  d.hi = {4e-3, 4e-3, 4e-3};
  d.periodic_y = true;
  ParticleStore p = random_particles(1500, d, 0.1e-3, 0.3e-3, 31);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  for (std::size_t k = 0; k < p.size(); ++k) {
    for (auto* c :
         {&p.vx, &p.vy, &p.vz, &p.wx, &p.wy, &p.wz, &p.fx, &p.fy, &p.fz, &p.tx, &p.ty, &p.tz})
      (*c)[k] = u(rng);
    p.material[k] = k % 4;
    p.flags[k] = k % 5 == 0 ? k_fixed : 0;
  }
  BondList bonds;
  bonds.set_single(single);
  for (std::uint32_t k = 0; k + 1 < p.size(); k += 3) {
    bonds.add(k, k + 1, p, k % 2, 1e-4 * (1 + k % 7));
    bonds.n_force.back() = 1.0 * k + 1.0 / 3.0;
    bonds.s_y.back() = -0.5 * k;
    bonds.b_z.back() = 0.25 * k;
  }
  const ParticleStore before = p;
  const BondList bonds_before = bonds;
  PairList pairs;
  NeighborSearch ns({0.05e-3, ReorderPolicy::every, 1});
  const auto stats = ns.rebuild(p, d, pairs, &bonds);
  ASSERT_TRUE(stats.reordered);

  std::vector<std::size_t> where(p.size());
  for (std::size_t k = 0; k < p.size(); ++k) where[before.id[k]] = k;
  std::size_t moved = 0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const std::size_t o = where[p.id[k]];
    moved += o != k;
    EXPECT_EQ(p.x[k], before.x[o]);  // no particle crossed a periodic face here
    EXPECT_EQ(p.y[k], before.y[o]);
    EXPECT_EQ(p.z[k], before.z[o]);
    EXPECT_EQ(p.vx[k], before.vx[o]);
    EXPECT_EQ(p.wy[k], before.wy[o]);
    EXPECT_EQ(p.fz[k], before.fz[o]);
    EXPECT_EQ(p.tx[k], before.tx[o]);
    EXPECT_EQ(p.radius[k], before.radius[o]);
    EXPECT_EQ(p.inv_mass[k], before.inv_mass[o]);
    EXPECT_EQ(p.inv_inertia[k], before.inv_inertia[o]);
    EXPECT_EQ(p.material[k], before.material[o]);
    EXPECT_EQ(p.flags[k], before.flags[o]);
  }
  EXPECT_GT(moved, p.size() / 2) << "the Morton reorder should move most particles";

  // Bonds follow their particles and keep their state.
  ASSERT_EQ(bonds.size(), bonds_before.size());
  std::map<std::uint64_t, std::size_t> old_bond;
  for (std::size_t k = 0; k < bonds_before.size(); ++k)
    old_bond[pair_key(bonds_before.id_i[k], bonds_before.id_j[k])] = k;
  for (std::size_t k = 0; k < bonds.size(); ++k) {
    EXPECT_EQ(p.id[bonds.i[k]], bonds.id_i[k]);
    EXPECT_EQ(p.id[bonds.j[k]], bonds.id_j[k]);
    const std::size_t o = old_bond.at(pair_key(bonds.id_i[k], bonds.id_j[k]));
    EXPECT_EQ(bonds.id_i[k], bonds_before.id_i[o]);
    EXPECT_EQ(bonds.n_force[k], bonds_before.n_force[o]);
    EXPECT_EQ(bonds.s_y[k], bonds_before.s_y[o]);
    EXPECT_EQ(bonds.b_z[k], bonds_before.b_z[o]);
    EXPECT_EQ(bonds.rbar[k], bonds_before.rbar[o]);
    if (k > 0) {
      EXPECT_LE(std::min(bonds.i[k - 1], bonds.j[k - 1]), std::min(bonds.i[k], bonds.j[k]));
    }
  }
  EXPECT_EQ(bonds.n_force.single(), single);
  EXPECT_EQ(bonds.b_z.single() ? bonds.b_z.floats().size() : bonds.b_z.doubles().size(),
            bonds.size());
  if (single && bonds.size() > 0) {
    EXPECT_NE(bonds_before.n_force[0], 1.0 / 3.0) << "float storage rounds";
  }
}

INSTANTIATE_TEST_SUITE_P(Storage, Reorder, ::testing::Values(false, true),
                         [](const auto& info) { return info.param ? "Float" : "Double"; });

}  // namespace
