#include <gtest/gtest.h>

#include "core/step/morton.hpp"

using namespace fracdem::core;

// Exact bit patterns: x owns bits 0,3,6,..., y bits 1,4,7,..., z bits 2,5,8,...
static_assert(morton_encode(0, 0, 0) == 0);
static_assert(morton_encode(1, 0, 0) == 0b001);
static_assert(morton_encode(0, 1, 0) == 0b010);
static_assert(morton_encode(0, 0, 1) == 0b100);
static_assert(morton_encode(1, 1, 1) == 0b111);

TEST(Morton, PinnedBitPatterns) {
  EXPECT_EQ(morton_encode(2, 0, 0), 0b001000u);
  // 3 = 011, 5 = 101, 6 = 110 -> per bit level k (z y x): k0: 0 1 1, k1: 1 0 1, k2: 1 1 0
  EXPECT_EQ(morton_encode(3, 5, 6), 0b110'101'011u);
  EXPECT_EQ(morton_encode(k_morton_max, 0, 0), 0x1249249249249249ULL);
  EXPECT_EQ(morton_encode(0, k_morton_max, 0), 0x2492492492492492ULL);
  EXPECT_EQ(morton_encode(0, 0, k_morton_max), 0x4924924924924924ULL);
  EXPECT_EQ(morton_encode(k_morton_max, k_morton_max, k_morton_max), 0x7fffffffffffffffULL);
  EXPECT_EQ(morton_encode(1u << 20, 0, 0), 1ULL << 60);
  EXPECT_EQ(morton_encode(0, 0, 1u << 20), 1ULL << 62);
  // Bits above 21 are ignored, not smeared into other axes.
  EXPECT_EQ(morton_encode(1u << 21, 0, 0), 0u);
}

TEST(Morton, RoundTrip) {
  for (std::uint32_t v : {0u, 1u, 2u, 7u, 1000u, 123456u, k_morton_max}) {
    const auto c = morton_decode(morton_encode(v, v / 3, k_morton_max - v));
    EXPECT_EQ(c.x, v);
    EXPECT_EQ(c.y, v / 3);
    EXPECT_EQ(c.z, k_morton_max - v);
  }
}

TEST(Morton, MonotoneAlongEachAxis) {
  // Raising one coordinate with the others fixed always raises the key.
  for (std::uint32_t a = 0; a < 3; ++a)
    for (std::uint32_t other : {0u, 5u, 1000u})
      for (std::uint32_t v = 0; v < 4096; ++v) {
        auto key = [&](std::uint32_t t) {
          return a == 0   ? morton_encode(t, other, other)
                 : a == 1 ? morton_encode(other, t, other)
                          : morton_encode(other, other, t);
        };
        ASSERT_LT(key(v), key(v + 1)) << "axis " << a << " v " << v;
      }
}
