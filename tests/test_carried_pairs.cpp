// The pair list's bonded section (core/model/pairs.hpp, issue 12): carry_bonded moves each
// bond's pair, with its history turned into the bond's orientation, behind the unbonded pairs;
// release_bonded gives a broken bond's pair back to them; plain_pairs (the checkpoint's form)
// and carry_bonded undo each other bit for bit, which a restart needs to continue exactly.
#include <gtest/gtest.h>

#include <map>
#include <random>
#include <tuple>

#include "core/model/bonds.hpp"
#include "core/model/pairs.hpp"
#include "core/step/neighbor_search.hpp"
#include "test_util.hpp"

using namespace fracdem::core;
using fracdem::test::random_particles;

namespace {

using Key = std::tuple<std::uint32_t, std::uint32_t, int, int>;  // i < j and the shifts

Key key_of(const PairList& l, std::size_t k) {
  const bool turned = l.i[k] > l.j[k];
  return {std::min(l.i[k], l.j[k]), std::max(l.i[k], l.j[k]), turned ? -l.sx[k] : l.sx[k],
          turned ? -l.sy[k] : l.sy[k]};
}

void expect_same_bits(const PairList& a, const PairList& b, const std::string& what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  EXPECT_EQ(a.carried, b.carried) << what;
  EXPECT_TRUE(a.i == b.i && a.j == b.j && a.sx == b.sx && a.sy == b.sy) << what;
  EXPECT_TRUE(a.active == b.active) << what;
  for (const auto& [ca, cb] : {std::pair{&a.fs_x, &b.fs_x}, std::pair{&a.fs_y, &b.fs_y},
                               std::pair{&a.fs_z, &b.fs_z}, std::pair{&a.u_p, &b.u_p}}) {
    ASSERT_EQ(ca->size(), cb->size()) << what;
    ASSERT_EQ(ca->single(), cb->single()) << what;
    for (std::size_t k = 0; k < ca->size(); ++k)
      ASSERT_EQ(std::bit_cast<std::uint64_t>((*ca)[k]), std::bit_cast<std::uint64_t>((*cb)[k]))
          << what << " pair " << k;
  }
}

// A periodic random packing's pair list with a distinct history on every pair, and bonds on
// every fourth pair: half of them turned round (i > j in storage), plus bonds between spheres
// beyond the search distance (no pair of their own).
struct Scene {
  Domain d;
  ParticleStore p;
  PairList pairs;  // plain, as find_pairs lists it
  BondList bonds;
  std::size_t far_bonds = 0;
  explicit Scene(bool single) {
    d.hi = {3e-3, 3e-3, 3e-3};
    d.periodic_x = d.periodic_y = true;
    p = random_particles(900, d, 0.1e-3, 0.25e-3, 17);
    pairs.set_single(single);
    NeighborSearch ns({0.05e-3, ReorderPolicy::every, 1});
    ns.rebuild(p, d, pairs, nullptr);
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> u(-1, 1);
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      pairs.active[k] = k % 3 != 0;
      pairs.fs_x[k] = u(rng);
      pairs.fs_y[k] = u(rng);
      pairs.fs_z[k] = u(rng);
      pairs.u_p[k] = 1e-9 * (1 + u(rng));
    }
    for (std::size_t k = 0; k < pairs.size(); k += 4) {
      const bool turn = k % 8 == 0;
      bonds.add(turn ? pairs.j[k] : pairs.i[k], turn ? pairs.i[k] : pairs.j[k], p, 0, 1e-4);
    }
    for (std::uint32_t q = 0; q + 1 < 40; q += 2) {
      const std::uint32_t a = q, b = static_cast<std::uint32_t>(p.size() - 1 - q);
      const double dx = p.x[b] - p.x[a], dy = p.y[b] - p.y[a], dz = p.z[b] - p.z[a];
      if (dx * dx + dy * dy + dz * dz < 1e-6) continue;  // within 1 mm: may be listed
      bonds.add(a, b, p, 0, 1e-4);
      ++far_bonds;
    }
    bonds.update_shifts(p, d);
    bonds.sort_for_locality();
  }
};

class CarriedPairs : public ::testing::TestWithParam<bool> {};

TEST_P(CarriedPairs, EachBondGetsItsPairWithItsHistoryInItsOrientation) {
  const Scene s(GetParam());
  ASSERT_GT(s.bonds.size(), 200u);
  ASSERT_GT(s.far_bonds, 5u);
  std::map<Key, std::size_t> at;  // plain list: pair of each key
  for (std::size_t k = 0; k < s.pairs.size(); ++k) at[key_of(s.pairs, k)] = k;
  PairList l = s.pairs;
  carry_bonded(l, s.bonds);
  ASSERT_EQ(l.carried, s.bonds.size());
  ASSERT_EQ(l.size(), s.pairs.size() + s.far_bonds);
  std::map<Key, std::size_t> bonded;
  std::size_t found = 0;
  for (std::size_t k = 0; k < s.bonds.size(); ++k) {
    const std::size_t q = l.free_count() + k;
    EXPECT_EQ(l.i[q], s.bonds.i[k]);
    EXPECT_EQ(l.j[q], s.bonds.j[k]);
    EXPECT_EQ(l.sx[q], s.bonds.sx[k]);
    EXPECT_EQ(l.sy[q], s.bonds.sy[k]);
    bonded[key_of(l, q)] = k;
    const auto it = at.find(key_of(l, q));
    if (it == at.end()) {  // beyond the search distance: an empty pair
      EXPECT_FALSE(l.active[q]);
      EXPECT_EQ(l.fs_x[q], 0.0);
      EXPECT_EQ(l.u_p[q], 0.0);
      continue;
    }
    ++found;
    const std::size_t o = it->second;
    const double sign = s.pairs.i[o] == l.i[q] ? 1.0 : -1.0;  // F_s is the force on j
    EXPECT_EQ(l.fs_x[q], sign * s.pairs.fs_x[o]);
    EXPECT_EQ(l.fs_y[q], sign * s.pairs.fs_y[o]);
    EXPECT_EQ(l.fs_z[q], sign * s.pairs.fs_z[o]);
    EXPECT_EQ(l.u_p[q], s.pairs.u_p[o]);
    EXPECT_EQ(l.active[q], s.pairs.active[o]);
  }
  EXPECT_EQ(found, s.bonds.size() - s.far_bonds);
  // The unbonded section: the plain list without the bonded pairs, in its order.
  std::size_t t = 0;
  for (std::size_t o = 0; o < s.pairs.size(); ++o) {
    if (bonded.count(key_of(s.pairs, o))) continue;
    ASSERT_LT(t, l.free_count());
    EXPECT_EQ(l.i[t], s.pairs.i[o]);
    EXPECT_EQ(l.j[t], s.pairs.j[o]);
    EXPECT_EQ(l.fs_y[t], s.pairs.fs_y[o]);
    ++t;
  }
  EXPECT_EQ(t, l.free_count());
}

TEST_P(CarriedPairs, PlainFormAndCarryUndoEachOtherBitForBit) {
  const Scene s(GetParam());
  PairList l = s.pairs;
  carry_bonded(l, s.bonds);
  const PairList plain = plain_pairs(l);
  EXPECT_EQ(plain.carried, 0u);
  ASSERT_EQ(plain.size(), l.size());
  for (std::size_t k = 0; k < plain.size(); ++k) {
    ASSERT_LT(plain.i[k], plain.j[k]) << "pair " << k;
    if (k > 0) {
      ASSERT_LE(std::pair(plain.i[k - 1], plain.j[k - 1]), std::pair(plain.i[k], plain.j[k]));
    }
  }
  PairList again = plain;
  carry_bonded(again, s.bonds);
  expect_same_bits(again, l, "carry_bonded(plain_pairs(l))");
}

TEST_P(CarriedPairs, ReleasedPairsJoinTheUnbondedOnesAsARestartWouldCarryThem) {
  const Scene s(GetParam());
  PairList l = s.pairs;
  carry_bonded(l, s.bonds);
  std::vector<std::uint8_t> keep(s.bonds.size());
  std::mt19937_64 rng(9);
  for (auto& v : keep) v = rng() % 10 < 7;
  const std::size_t freed = std::count(keep.begin(), keep.end(), std::uint8_t{0});
  ASSERT_GT(freed, 20u);
  PairList released = l;
  release_bonded(released, keep);
  EXPECT_EQ(released.carried, s.bonds.size() - freed);
  EXPECT_EQ(released.free_count(), l.free_count() + freed);
  // What a restart after the breaks builds from the checkpoint's plain list.
  BondList kept = s.bonds;
  kept.compact(keep);
  PairList restart = plain_pairs(l);
  carry_bonded(restart, kept);
  expect_same_bits(released, restart, "release_bonded");
  // A freed pair that was turned round has its history back in the i < j orientation.
  std::map<Key, std::size_t> at;
  for (std::size_t k = 0; k < s.pairs.size(); ++k) at[key_of(s.pairs, k)] = k;
  std::size_t checked = 0;
  for (std::size_t k = 0; k < released.free_count(); ++k) {
    ASSERT_LT(released.i[k], released.j[k]);
    const auto it = at.find(key_of(released, k));
    if (it == at.end()) continue;  // a far bond's empty pair
    EXPECT_EQ(released.fs_x[k], s.pairs.fs_x[it->second]);
    EXPECT_EQ(released.fs_z[k], s.pairs.fs_z[it->second]);
    ++checked;
  }
  std::size_t freed_listed = 0;  // freed bonds whose pair the plain list has
  for (std::size_t k = 0; k < s.bonds.size(); ++k)
    freed_listed += !keep[k] && at.count(key_of(l, l.free_count() + k));
  EXPECT_EQ(checked, l.free_count() + freed_listed);
  // Every bond released: the plain list itself.
  PairList all = l;
  release_bonded(all, std::vector<std::uint8_t>(s.bonds.size(), 0));
  expect_same_bits(all, plain_pairs(l), "every bond released");
}

INSTANTIATE_TEST_SUITE_P(Storage, CarriedPairs, ::testing::Values(false, true),
                         [](const auto& p) { return p.param ? "Float" : "Double"; });

}  // namespace
