#include <gtest/gtest.h>

#include <cstdint>
#include <fstream>
#include <numeric>
#include <random>
#include <sstream>
#include <string>

#include "core/model/aligned.hpp"
#include "core/model/particles.hpp"

using namespace fracdem::core;

TEST(Particles, ColumnsAlignedAndPadded) {
  ParticleStore p;
  for (std::size_t n = 1; n <= 40; ++n) {
    p.add(n, 0, 0, 1e-3, 2650, 0);
    EXPECT_EQ(p.size(), n);
    EXPECT_EQ(p.padded_size() % k_pad, 0u);
    EXPECT_GE(p.padded_size(), n);
    p.for_each_column(
        [](auto& c) { EXPECT_EQ(reinterpret_cast<std::uintptr_t>(c.data()) % k_align, 0u); },
        [](auto& c) { EXPECT_EQ(reinterpret_cast<std::uintptr_t>(c.data()) % k_align, 0u); });
    for (std::size_t k = n; k < p.padded_size(); ++k) {
      EXPECT_TRUE(p.flags[k] & k_padding);
      EXPECT_EQ(p.radius[k], 0.0);
      EXPECT_EQ(p.inv_mass[k], 0.0);
      EXPECT_EQ(p.inv_inertia[k], 0.0);
    }
  }
}

// Columns of k_huge_bytes and more (core/model/aligned.hpp) start on a 2 MiB boundary and, on
// Linux, sit in a mapping marked for transparent huge pages ("hg" in its VmFlags in
// /proc/self/smaps), so that a kernel in THP mode `madvise` backs them with 2 MiB pages; they
// keep their contents through growth and come zeroed; smaller ones stay 64-byte aligned heap
// blocks.
TEST(Particles, LargeColumnsAreHugePageAligned) {
  const std::size_t big = k_huge_bytes / sizeof(double) + 5;
  AlignedVector<double> v(big, 0.0);
  ASSERT_EQ(reinterpret_cast<std::uintptr_t>(v.data()) % k_huge_page, 0u);
  std::iota(v.begin(), v.end(), 0.0);
  v.resize(3 * big);  // a new mapping: the first `big` values move, the rest are zero
  ASSERT_EQ(reinterpret_cast<std::uintptr_t>(v.data()) % k_huge_page, 0u);
  for (std::size_t k = 0; k < big; ++k) ASSERT_EQ(v[k], double(k));
  for (std::size_t k = big; k < v.size(); ++k) ASSERT_EQ(v[k], 0.0);
  AlignedVector<float> small(1000);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(small.data()) % k_align, 0u);
#if defined(__linux__)
  // The smaps entry of the mapping that holds v: its VmFlags line must carry "hg".
  // A kernel built without THP refuses the advice (the allocation still works, on base pages).
  if (!std::ifstream("/sys/kernel/mm/transparent_hugepage/enabled"))
    GTEST_SKIP() << "this kernel has no transparent huge pages";
  std::ifstream smaps("/proc/self/smaps");
  if (!smaps) GTEST_SKIP() << "no /proc/self/smaps";
  const auto at = reinterpret_cast<std::uintptr_t>(v.data());
  bool inside = false, found = false;
  for (std::string line; std::getline(smaps, line);) {
    std::uintptr_t lo = 0, hi = 0;
    char dash = 0;
    std::istringstream head(line);
    if (head >> std::hex >> lo >> dash >> hi && dash == '-') {
      inside = lo <= at && at < hi;
      continue;
    }
    if (inside && line.rfind("VmFlags:", 0) == 0) {
      found = true;
      EXPECT_NE(line.find(" hg"), std::string::npos) << line;
    }
  }
  EXPECT_TRUE(found) << "no mapping holds the column";
#endif
}

TEST(Particles, MassAndInertiaOfSolidSphere) {
  ParticleStore p;
  p.add(0, 0, 0, 0.5e-3, 2000, 0);
  const double m = 2000 * 4.0 / 3.0 * M_PI * 0.125e-9;
  EXPECT_NEAR(1.0 / p.inv_mass[0], m, 1e-15 * m);
  EXPECT_NEAR(1.0 / p.inv_inertia[0], 0.4 * m * 0.25e-6, 1e-15 * m * 0.25e-6);
  EXPECT_THROW(p.add(0, 0, 0, -1.0, 2000, 0), std::invalid_argument);
  EXPECT_THROW(p.add(0, 0, 0, 1.0, 0.0, 0), std::invalid_argument);
}

TEST(Particles, PermutationMovesEveryColumnTogether) {
  ParticleStore p;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  for (int k = 0; k < 37; ++k) {
    p.add(u(rng), u(rng), u(rng), 0.01 + 0.01 * u(rng), 2650, k % 3, k % 2 ? k_fixed : 0);
    p.vx[k] = u(rng);
    p.wz[k] = u(rng);
    p.tx[k] = u(rng);
  }
  const ParticleStore before = p;
  std::vector<std::uint32_t> perm(37);
  std::iota(perm.begin(), perm.end(), 0u);
  std::shuffle(perm.begin(), perm.end(), rng);
  p.permute(perm);
  for (std::size_t k = 0; k < 37; ++k) {
    const std::size_t o = perm[k];
    EXPECT_EQ(p.id[k], before.id[o]);
    EXPECT_EQ(p.x[k], before.x[o]);
    EXPECT_EQ(p.vx[k], before.vx[o]);
    EXPECT_EQ(p.wz[k], before.wz[o]);
    EXPECT_EQ(p.tx[k], before.tx[o]);
    EXPECT_EQ(p.radius[k], before.radius[o]);
    EXPECT_EQ(p.inv_mass[k], before.inv_mass[o]);
    EXPECT_EQ(p.material[k], before.material[o]);
    EXPECT_EQ(p.flags[k], before.flags[o]);
  }
  for (std::size_t k = 37; k < p.padded_size(); ++k) EXPECT_TRUE(p.flags[k] & k_padding);
}
