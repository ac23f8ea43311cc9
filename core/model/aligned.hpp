// Aligned, padded column storage for SoA data (DESIGN §6).
// Every column starts on a 64-byte boundary and its length is a multiple of k_pad, the widest
// SIMD width fracdem compiles for (16 floats = one AVX-512 register), so a vector loop never
// needs a scalar prologue and its masked tail reads padding, never foreign memory.
#pragma once

#include <cstddef>
#include <new>
#include <vector>

namespace fracdem::core {

inline constexpr std::size_t k_align = 64;
inline constexpr std::size_t k_pad = 16;

constexpr std::size_t padded_size(std::size_t n) { return (n + k_pad - 1) / k_pad * k_pad; }

template <class T>
struct AlignedAllocator {
  using value_type = T;
  AlignedAllocator() noexcept = default;
  template <class U>
  AlignedAllocator(const AlignedAllocator<U>&) noexcept {}
  T* allocate(std::size_t n) {
    return static_cast<T*>(::operator new (n * sizeof(T), std::align_val_t{k_align}));
  }
  void deallocate(T* p, std::size_t) noexcept { ::operator delete (p, std::align_val_t{k_align}); }
  template <class U>
  bool operator==(const AlignedAllocator<U>&) const noexcept {
    return true;
  }
};

template <class T>
using AlignedVector = std::vector<T, AlignedAllocator<T>>;

}  // namespace fracdem::core
