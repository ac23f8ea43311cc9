// Aligned, padded column storage for SoA data (DESIGN §6).
// Every column starts on a 64-byte boundary and its length is a multiple of k_pad, the widest
// SIMD width fracdem compiles for (16 floats = one AVX-512 register), so a vector loop never
// needs a scalar prologue and its masked tail reads padding, never foreign memory.
//
// Large columns (at least k_huge_bytes) are mapped on their own, aligned to 2 MiB and marked for
// transparent huge pages (Linux madvise(MADV_HUGEPAGE); kernels whose THP mode is `madvise` give
// them 4 KiB pages otherwise). The force kernels gather the j side of every pair at random over
// all particle columns, ~0.7-1.3 GB at 2M particles: with 4 KiB pages nearly every such gather
// also misses the TLB (a few thousand entries cover ~16 MB), with 2 MiB pages the TLB covers the
// scene. Elsewhere the aligned operator new serves them, as it serves the small ones.
#pragma once

#include <cstddef>
#include <cstdint>
#include <new>
#include <vector>

namespace fracdem::core {

inline constexpr std::size_t k_align = 64;
inline constexpr std::size_t k_pad = 16;
// Allocations from this size on are huge-page backed (one huge page at least).
inline constexpr std::size_t k_huge_page = std::size_t{2} << 20;
inline constexpr std::size_t k_huge_bytes = k_huge_page;

constexpr std::size_t padded_size(std::size_t n) { return (n + k_pad - 1) / k_pad * k_pad; }

// Storage of `bytes` bytes (>= k_huge_bytes), 2 MiB aligned, huge pages requested, zero-filled
// on first touch; huge_free releases it with the same size. Defined in aligned.cpp.
void* huge_alloc(std::size_t bytes);
void huge_free(void* p, std::size_t bytes) noexcept;
// Bytes of the huge_alloc blocks held now (malloc's statistics do not see them).
std::size_t huge_bytes_in_use() noexcept;

template <class T>
struct AlignedAllocator {
  using value_type = T;
  AlignedAllocator() noexcept = default;
  template <class U>
  AlignedAllocator(const AlignedAllocator<U>&) noexcept {}
  T* allocate(std::size_t n) {
    // std::allocator_traits passes the same n to deallocate, so the size decides the path.
    if (n * sizeof(T) >= k_huge_bytes) return static_cast<T*>(huge_alloc(n * sizeof(T)));
    return static_cast<T*>(::operator new (n * sizeof(T), std::align_val_t{k_align}));
  }
  void deallocate(T* p, std::size_t n) noexcept {
    if (n * sizeof(T) >= k_huge_bytes) return huge_free(p, n * sizeof(T));
    ::operator delete (p, std::align_val_t{k_align});
  }
  template <class U>
  bool operator==(const AlignedAllocator<U>&) const noexcept {
    return true;
  }
};

template <class T>
using AlignedVector = std::vector<T, AlignedAllocator<T>>;

}  // namespace fracdem::core
