// Fixed-order gather index (CSR) from pair or bond endpoints to particles (DESIGN §6).
// For particle q, entry[start[q] .. start[q+1]) lists 2*k + side for every item k touching q
// (side 0: q is the first endpoint, 1: the second), in ascending k. Summing per-item outputs
// in this order makes the per-particle totals independent of how the item loop was split
// across threads.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

namespace fracdem::core {

void build_gather_index(std::size_t n, std::span<const std::uint32_t> a,
                        std::span<const std::uint32_t> b, std::vector<std::uint32_t>& start,
                        std::vector<std::uint32_t>& entry);

}  // namespace fracdem::core
