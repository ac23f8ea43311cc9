#include "core/step/force_blocks.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <utility>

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

// Adds entries [e_begin, e_end) of d, in that order (or those listed in `order`).
void add_entries(const kernels::DeferredForces& d, const std::uint32_t* order, std::size_t e_begin,
                 std::size_t e_end, const kernels::ParticleForces& f, bool torques) {
  for (std::size_t k = e_begin; k < e_end; ++k) {
    const std::size_t e = order ? order[k] : k;
    const std::uint32_t q = d.q[e];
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

// One list's entries for one receiving block: positions [begin, end) of the list's order.
struct Run {
  std::uint32_t list, begin, end;
};

}  // namespace

void add_deferred(std::span<const kernels::DeferredForces> deferred,
                  const kernels::ParticleForces& f, bool torques, std::size_t n,
                  std::size_t block) {
  std::size_t total = 0;
  for (const kernels::DeferredForces& d : deferred) total += d.size();
  const std::size_t nb = (n + block - 1) / block;
  // One thread gains nothing from the bucketing below (same bits either way).
  if (total < k_parallel_deferred || nb < 2 || tbb::this_task_arena::max_concurrency() < 2) {
    for (const kernels::DeferredForces& d : deferred)
      add_entries(d, nullptr, 0, d.size(), f, torques);
    return;
  }
  // Per list: its entries ordered by receiving block, in list order within one (a stable
  // counting sort over the nb blocks), and the runs of one receiving block each.
  const std::size_t lists = deferred.size();
  std::vector<std::vector<std::uint32_t>> order(lists);
  std::vector<std::vector<std::pair<std::uint32_t, std::uint32_t>>> runs(lists);  // block, end
  for_each_block(lists, [&](std::size_t l) {
    prof::Busy busy_;
    const kernels::DeferredForces& d = deferred[l];
    std::vector<std::uint32_t> fill(nb + 1, 0);
    for (std::size_t e = 0; e < d.size(); ++e) ++fill[d.q[e] / block + 1];
    auto& r = runs[l];
    for (std::size_t b = 0; b < nb; ++b) {
      fill[b + 1] += fill[b];
      if (fill[b + 1] > fill[b]) r.emplace_back(static_cast<std::uint32_t>(b), fill[b + 1]);
    }
    auto& o = order[l];
    o.resize(d.size());
    for (std::size_t e = 0; e < d.size(); ++e)
      o[fill[d.q[e] / block]++] = static_cast<std::uint32_t>(e);
  });
  // Per receiving block, its runs in list order.
  std::vector<std::uint32_t> start(nb + 1, 0);
  for (const auto& r : runs)
    for (const auto& [b, end] : r) ++start[b + 1];
  for (std::size_t b = 0; b < nb; ++b) start[b + 1] += start[b];
  std::vector<Run> by_block(start.back());
  std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
  for (std::size_t l = 0; l < lists; ++l) {
    std::uint32_t begin = 0;
    for (const auto& [b, end] : runs[l]) {
      by_block[fill[b]++] = {static_cast<std::uint32_t>(l), begin, end};
      begin = end;
    }
  }
  for_each_block(nb, [&](std::size_t b) {
    prof::Busy busy_;
    for (std::uint32_t k = start[b]; k < start[b + 1]; ++k) {
      const Run& r = by_block[k];
      add_entries(deferred[r.list], order[r.list].data(), r.begin, r.end, f, torques);
    }
  });
}

}  // namespace fracdem::core
