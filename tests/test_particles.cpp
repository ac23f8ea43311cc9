#include <gtest/gtest.h>

#include <cstdint>
#include <numeric>
#include <random>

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
