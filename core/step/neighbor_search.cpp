#include "core/step/neighbor_search.hpp"

#include <algorithm>
#include <stdexcept>

#include "core/step/parallel.hpp"

namespace fracdem::core {

double max_radius(const ParticleStore& p) {
  double r = 0.0;
  for (std::size_t k = 0; k < p.size(); ++k) r = std::max(r, p.radius[k]);
  return r;
}

namespace {

// The pairs whose i lies in [begin, end), in ascending (i, j).
struct PairChunk {
  std::vector<std::uint32_t> i, j;
  std::vector<std::int8_t> sx, sy;
};

PairChunk find_pairs_range(const ParticleStore& p, const Domain& d, const CellGrid& g, double skin,
                           std::size_t begin, std::size_t end) {
  const double len[3] = {d.length(0), d.length(1), d.length(2)};
  struct Candidate {
    std::uint32_t j;
    std::int8_t sx, sy;
  };
  PairChunk out;
  std::vector<Candidate> found;
  for (std::size_t i = begin; i < end; ++i) {
    const auto c = g.coords(g.cell_of[i]);
    const double xi = p.x[i], yi = p.y[i], zi = p.z[i], ri = p.radius[i];
    found.clear();
    for (int oz = -1; oz <= 1; ++oz) {
      const std::int64_t cz = std::int64_t{c[2]} + oz;
      if (cz < 0 || cz >= g.n[2]) continue;
      for (int oy = -1; oy <= 1; ++oy) {
        std::int64_t cy = std::int64_t{c[1]} + oy;
        int shift_y = 0;
        if (cy < 0 || cy >= g.n[1]) {
          if (!g.periodic[1]) continue;
          shift_y = cy < 0 ? -1 : 1;
          cy -= shift_y * std::int64_t{g.n[1]};
        }
        for (int ox = -1; ox <= 1; ++ox) {
          std::int64_t cx = std::int64_t{c[0]} + ox;
          int shift_x = 0;
          if (cx < 0 || cx >= g.n[0]) {
            if (!g.periodic[0]) continue;
            shift_x = cx < 0 ? -1 : 1;
            cx -= shift_x * std::int64_t{g.n[0]};
          }
          const std::uint32_t cell =
              g.linear(static_cast<std::uint32_t>(cx), static_cast<std::uint32_t>(cy),
                       static_cast<std::uint32_t>(cz));
          const double ox_len = shift_x * len[0], oy_len = shift_y * len[1];
          for (std::uint32_t s = g.cell_start[cell]; s < g.cell_start[cell + 1]; ++s) {
            const std::uint32_t j = g.cell_items[s];
            if (j <= i) continue;
            const double dx = p.x[j] + ox_len - xi, dy = p.y[j] + oy_len - yi, dz = p.z[j] - zi;
            const double cut = ri + p.radius[j] + skin;
            if (dx * dx + dy * dy + dz * dz < cut * cut)
              found.push_back(
                  {j, static_cast<std::int8_t>(shift_x), static_cast<std::int8_t>(shift_y)});
          }
        }
      }
    }
    std::sort(found.begin(), found.end(),
              [](const Candidate& a, const Candidate& b) { return a.j < b.j; });
    for (const auto& f : found) {
      out.i.push_back(static_cast<std::uint32_t>(i));
      out.j.push_back(f.j);
      out.sx.push_back(f.sx);
      out.sy.push_back(f.sy);
    }
  }
  return out;
}

}  // namespace

void find_pairs(const ParticleStore& p, const Domain& d, const CellGrid& g, double skin,
                PairList& out) {
  // Blocks of particles search in parallel; their pairs are appended in block order, so the
  // list is the serial one whatever the thread count.
  const std::vector<PairChunk> chunks = map_blocks<PairChunk>(
      p.size(),
      [&](std::size_t b, std::size_t e) { return find_pairs_range(p, d, g, skin, b, e); });
  std::vector<std::size_t> offset(chunks.size() + 1, out.size());
  for (std::size_t c = 0; c < chunks.size(); ++c) offset[c + 1] = offset[c] + chunks[c].i.size();
  out.resize(offset.back());
  tbb::parallel_for(std::size_t{0}, chunks.size(), [&](std::size_t b) {
    const PairChunk& c = chunks[b];
    std::copy(c.i.begin(), c.i.end(), out.i.begin() + offset[b]);
    std::copy(c.j.begin(), c.j.end(), out.j.begin() + offset[b]);
    std::copy(c.sx.begin(), c.sx.end(), out.sx.begin() + offset[b]);
    std::copy(c.sy.begin(), c.sy.end(), out.sy.begin() + offset[b]);
  });
}

NeighborSettings neighbor_settings(double skin, std::uint32_t reorder_interval) {
  if (reorder_interval == 0) return {skin, ReorderPolicy::first, 1};
  if (reorder_interval == 1) return {skin, ReorderPolicy::every, 1};
  return {skin, ReorderPolicy::every_kth, reorder_interval};
}

NeighborSearch::NeighborSearch(NeighborSettings s) : s_(s) {
  if (!(s_.skin >= 0.0)) throw std::invalid_argument("neighbour skin must be >= 0");
  if (s_.reorder == ReorderPolicy::every_kth && s_.reorder_interval == 0)
    throw std::invalid_argument("reorder interval must be >= 1");
}

bool NeighborSearch::needs_rebuild(const ParticleStore& p) const {
  if (stale(p)) return true;
  const double limit = rebuild_distance2();
  const auto moved = map_blocks<char>(p.size(), [&](std::size_t begin, std::size_t end) {
    for (std::size_t k = begin; k < end; ++k) {
      const double dx = p.x[k] - x0_[k], dy = p.y[k] - y0_[k], dz = p.z[k] - z0_[k];
      // Also true for NaN: the rebuild's checks then report it.
      if (!(dx * dx + dy * dy + dz * dz <= limit)) return char{1};
    }
    return char{0};
  });
  return std::any_of(moved.begin(), moved.end(), [](char c) { return c != 0; });
}

RebuildStats NeighborSearch::rebuild(ParticleStore& p, const Domain& d, PairList& pairs,
                                     BondList* bonds) {
  RebuildStats stats;
  const std::size_t n = p.size();
  archive_.record(pairs, p.id);

  for_blocks(n, [&](std::size_t begin, std::size_t end) {
    for (std::size_t k = begin; k < end; ++k) {
      d.wrap(0, p.x[k]);
      d.wrap(1, p.y[k]);
    }
  });

  grid_ = make_cell_grid(p, d, 2.0 * max_radius(p) + s_.skin);
  bin_particles(p, grid_);

  const bool reorder =
      s_.reorder == ReorderPolicy::every ||
      (s_.reorder == ReorderPolicy::every_kth && builds_ % s_.reorder_interval == 0) ||
      (s_.reorder == ReorderPolicy::first && builds_ == 0);
  perm_.clear();
  if (reorder && n > 1) {
    perm_ = morton_permutation(p, grid_);
    p.permute(perm_);
    std::vector<std::uint32_t> new_of_old(n);
    for (std::size_t k = 0; k < n; ++k) new_of_old[perm_[k]] = static_cast<std::uint32_t>(k);
    if (bonds) {
      bonds->remap(new_of_old);
      bonds->sort_for_locality();
    }
    bin_particles(p, grid_);
    stats.reordered = true;
  }
  if (bonds) bonds->update_shifts(p, d);

  pairs.clear();
  find_pairs(p, d, grid_, s_.skin, pairs);
  stats.histories_restored = archive_.restore(pairs, p.id);
  if (bonds) carry_bonded(pairs, *bonds);
  stats.pairs = pairs.size();

  x0_.assign(p.x.begin(), p.x.begin() + n);
  y0_.assign(p.y.begin(), p.y.begin() + n);
  z0_.assign(p.z.begin(), p.z.begin() + n);
  n_built_ = n;
  valid_ = true;
  ++builds_;
  return stats;
}

}  // namespace fracdem::core
