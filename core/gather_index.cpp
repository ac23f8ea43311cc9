#include "core/gather_index.hpp"

namespace fracdem::core {

void build_gather_index(std::size_t n, std::span<const std::uint32_t> a,
                        std::span<const std::uint32_t> b, std::vector<std::uint32_t>& start,
                        std::vector<std::uint32_t>& entry) {
  start.assign(n + 1, 0);
  for (std::size_t k = 0; k < a.size(); ++k) {
    ++start[a[k] + 1];
    ++start[b[k] + 1];
  }
  for (std::size_t q = 0; q < n; ++q) start[q + 1] += start[q];
  entry.resize(2 * a.size());
  std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
  for (std::size_t k = 0; k < a.size(); ++k) {
    entry[fill[a[k]]++] = static_cast<std::uint32_t>(2 * k);
    entry[fill[b[k]]++] = static_cast<std::uint32_t>(2 * k + 1);
  }
}

}  // namespace fracdem::core
