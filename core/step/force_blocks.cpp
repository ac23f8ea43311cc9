#include "core/step/force_blocks.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>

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

namespace {

// Adds the entries of d whose particle lies in [lo, hi), in list order.
void add_entries(const kernels::DeferredForces& d, std::uint32_t lo, std::uint32_t hi,
                 const kernels::ParticleForces& f, bool torques) {
  const std::uint32_t span = hi - lo;
  for (std::size_t e = 0; e < d.size(); ++e) {
    const std::uint32_t q = d.q[e];
    if (q - lo >= span) continue;  // unsigned: also q < lo
    const double* v = &d.v[6 * e];
    f.fx[q] += v[0];
    f.fy[q] += v[1];
    f.fz[q] += v[2];
    if (!torques) continue;
    f.tx[q] += v[3];
    f.ty[q] += v[4];
    f.tz[q] += v[5];
  }
}

}  // namespace

void add_deferred(std::span<const kernels::DeferredForces> deferred,
                  const kernels::ParticleForces& f, bool torques, std::size_t n,
                  std::size_t block) {
  std::size_t total = 0;
  for (const kernels::DeferredForces& d : deferred) total += d.size();
  const std::size_t nb = (n + block - 1) / block;
  const auto threads = static_cast<std::size_t>(tbb::this_task_arena::max_concurrency());
  const auto all = static_cast<std::uint32_t>(n);
  if (total < k_parallel_deferred || nb < 2 || threads < 2) {
    for (const kernels::DeferredForces& d : deferred) add_entries(d, 0, all, f, torques);
    return;
  }
  // One range of receiving particles per thread: each sweeps every list in order and adds the
  // entries it receives, so every particle gets its entries in the serial order. Each range
  // reads all the particle indices (4 B an entry) but adds only its own entries.
  const std::size_t parts = std::min(threads, nb);
  for_each_block(parts, [&](std::size_t part) {
    const auto lo = static_cast<std::uint32_t>(part * n / parts);
    const auto hi = static_cast<std::uint32_t>((part + 1) * n / parts);
    for (const kernels::DeferredForces& d : deferred) add_entries(d, lo, hi, f, torques);
  });
}

}  // namespace fracdem::core
