#include "core/step/force_blocks.hpp"

#include <algorithm>
#include <stdexcept>

namespace fracdem::core {

std::vector<std::size_t> force_block_starts(std::size_t n, std::size_t block,
                                            std::span<const std::uint32_t> i,
                                            std::span<const std::uint32_t> j, bool lower_is_i) {
  const std::size_t items = i.size(), nb = (n + block - 1) / block;
  auto key = [&](std::size_t k) { return lower_is_i ? i[k] : std::min(i[k], j[k]); };
  std::vector<std::size_t> start(nb + 1, items);
  start[0] = 0;
  for (std::size_t b = 1; b < nb; ++b) {
    std::size_t lo = start[b - 1], hi = items;
    const std::size_t first = b * block;
    while (lo < hi) {
      const std::size_t mid = lo + (hi - lo) / 2;
      if (key(mid) < first)
        lo = mid + 1;
      else
        hi = mid;
    }
    start[b] = std::max(start[b - 1], lo & ~std::size_t{15});
  }
  return start;
}

void add_deferred(std::span<const kernels::DeferredForces> deferred,
                  const kernels::ParticleForces& f, bool torques, std::size_t n,
                  std::size_t block) {
  using Bucket = kernels::DeferredForces::Bucket;
  const std::size_t nb = (n + block - 1) / block;
  // The buckets each receiving block takes, list by list in order (a counting sort).
  std::vector<std::size_t> start(nb + 1, 0);
  for (const kernels::DeferredForces& d : deferred)
    for (const Bucket& b : d.buckets()) {
      if (b.block >= nb) throw std::logic_error("deferred forces bucketed for another block size");
      ++start[b.block + 1];
    }
  for (std::size_t c = 0; c < nb; ++c) start[c + 1] += start[c];
  std::vector<const Bucket*> order(start[nb]);
  std::vector<std::size_t> fill(start.begin(), start.end() - 1);
  for (const kernels::DeferredForces& d : deferred)
    for (const Bucket& b : d.buckets()) order[fill[b.block]++] = &b;
  // Receiving blocks in parallel: each writes only its own particles.
  for_each_block(nb, [&](std::size_t c) {
    for (std::size_t k = start[c]; k < start[c + 1]; ++k) {
      for (const kernels::DeferredForces::Entry& e : order[k]->entries) f.add(e.q, e.v, torques);
    }
  });
}

}  // namespace fracdem::core
