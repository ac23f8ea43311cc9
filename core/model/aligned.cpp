#include "core/model/aligned.hpp"

#include <atomic>

#if defined(__linux__)
#include <sys/mman.h>
#include <unistd.h>
#endif

namespace fracdem::core {

namespace {
std::atomic<std::size_t> huge_in_use{0};
}  // namespace

std::size_t huge_bytes_in_use() noexcept { return huge_in_use.load(std::memory_order_relaxed); }

#if defined(__linux__)

namespace {
// The mapping's length: whole base pages (the last huge page of a column that does not fill it
// stays on base pages; no byte beyond the column is mapped).
std::size_t mapped_length(std::size_t bytes) {
  const std::size_t page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
  return (bytes + page - 1) / page * page;
}
}  // namespace

void* huge_alloc(std::size_t bytes) {
  const std::size_t len = mapped_length(bytes);
  // Over-map by one huge page, then unmap the head and tail around the aligned start.
  const std::size_t over = len + k_huge_page;
  void* raw = mmap(nullptr, over, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (raw == MAP_FAILED) throw std::bad_alloc();
  const auto start = reinterpret_cast<std::uintptr_t>(raw);
  const std::uintptr_t aligned = (start + k_huge_page - 1) & ~std::uintptr_t{k_huge_page - 1};
  if (aligned > start) munmap(raw, aligned - start);
  const std::uintptr_t end = aligned + len, over_end = start + over;
  if (over_end > end) munmap(reinterpret_cast<void*>(end), over_end - end);
  void* p = reinterpret_cast<void*>(aligned);
  // Advice only: a kernel without THP (or with it switched off) keeps base pages.
  madvise(p, len, MADV_HUGEPAGE);
  huge_in_use.fetch_add(bytes, std::memory_order_relaxed);
  return p;
}

void huge_free(void* p, std::size_t bytes) noexcept {
  munmap(p, mapped_length(bytes));
  huge_in_use.fetch_sub(bytes, std::memory_order_relaxed);
}

#else

void* huge_alloc(std::size_t bytes) {
  void* p = ::operator new (bytes, std::align_val_t{k_huge_page});
  huge_in_use.fetch_add(bytes, std::memory_order_relaxed);
  return p;
}
void huge_free(void* p, std::size_t bytes) noexcept {
  ::operator delete (p, std::align_val_t{k_huge_page});
  huge_in_use.fetch_sub(bytes, std::memory_order_relaxed);
}

#endif

}  // namespace fracdem::core
