// Morton (Z-order) keys: three 21-bit cell coordinates interleaved into one 64-bit key,
// bit 3k = x_k, 3k+1 = y_k, 3k+2 = z_k. Sorting particles by the key of their cell keeps
// spatial neighbours close in memory (DESIGN §6).
#pragma once

#include <cstdint>

namespace fracdem::core {

inline constexpr std::uint32_t k_morton_bits = 21;
inline constexpr std::uint32_t k_morton_max = (1u << k_morton_bits) - 1;

// Spreads the low 21 bits of v so that bit k moves to bit 3k.
constexpr std::uint64_t morton_spread(std::uint32_t v) {
  std::uint64_t x = v & k_morton_max;
  x = (x | x << 32) & 0x001f00000000ffffULL;
  x = (x | x << 16) & 0x001f0000ff0000ffULL;
  x = (x | x << 8) & 0x100f00f00f00f00fULL;
  x = (x | x << 4) & 0x10c30c30c30c30c3ULL;
  x = (x | x << 2) & 0x1249249249249249ULL;
  return x;
}

// Inverse of morton_spread: gathers every third bit back into the low 21 bits.
constexpr std::uint32_t morton_compact(std::uint64_t x) {
  x &= 0x1249249249249249ULL;
  x = (x | x >> 2) & 0x10c30c30c30c30c3ULL;
  x = (x | x >> 4) & 0x100f00f00f00f00fULL;
  x = (x | x >> 8) & 0x001f0000ff0000ffULL;
  x = (x | x >> 16) & 0x001f00000000ffffULL;
  x = (x | x >> 32) & 0x00000000001fffffULL;
  return static_cast<std::uint32_t>(x);
}

constexpr std::uint64_t morton_encode(std::uint32_t ix, std::uint32_t iy, std::uint32_t iz) {
  return morton_spread(ix) | morton_spread(iy) << 1 | morton_spread(iz) << 2;
}

struct MortonCell {
  std::uint32_t x, y, z;
};

constexpr MortonCell morton_decode(std::uint64_t key) {
  return {morton_compact(key), morton_compact(key >> 1), morton_compact(key >> 2)};
}

}  // namespace fracdem::core
