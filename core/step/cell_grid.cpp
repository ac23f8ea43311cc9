#include "core/step/cell_grid.hpp"

#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "core/step/morton.hpp"
#include "core/step/parallel.hpp"

namespace fracdem::core {

namespace {
// Keeps the grid's memory proportional to the particle count in sparse scenes.
constexpr double k_max_cells_per_particle = 8.0;
}  // namespace

CellGrid make_cell_grid(const ParticleStore& p, const Domain& d, double min_cell) {
  if (!(min_cell > 0.0)) throw std::invalid_argument("cell size must be > 0");
  CellGrid g;
  const std::size_t n = p.size();
  const AlignedVector<double>* col[3] = {&p.x, &p.y, &p.z};
  std::array<double, 3> lo{}, extent{};
  for (int a = 0; a < 3; ++a) {
    g.periodic[a] = d.periodic(a);
    if (g.periodic[a]) {
      lo[a] = d.lo[a];
      extent[a] = d.length(a);
    } else if (n > 0) {
      const auto [mn, mx] = std::minmax_element(col[a]->begin(), col[a]->begin() + n);
      lo[a] = *mn;
      extent[a] = *mx - *mn;
    }
  }
  double cell = min_cell;
  const double budget = std::max(27.0, k_max_cells_per_particle * static_cast<double>(n));
  for (;;) {
    double total = 1.0;
    for (int a = 0; a < 3; ++a) {
      const double c = extent[a] / cell;
      total *= std::max(1.0, g.periodic[a] ? std::floor(c) : std::ceil(c));
    }
    if (total <= budget) break;
    cell *= 1.25;
  }
  for (int a = 0; a < 3; ++a) {
    g.origin[a] = lo[a];
    if (g.periodic[a]) {
      const double c = std::floor(extent[a] / cell);
      if (c < 3.0) {
        std::ostringstream msg;
        msg << "periodic axis "
            << "xyz"[a] << " is " << extent[a]
            << " m long; it must be at least 3 neighbour cells = 3 x (2 R_max + skin) = "
            << 3.0 * min_cell << " m";
        throw std::invalid_argument(msg.str());
      }
      g.n[a] = static_cast<std::uint32_t>(std::min(c, double{k_morton_max}));
      g.width[a] = extent[a] / g.n[a];
    } else {
      g.n[a] = static_cast<std::uint32_t>(
          std::clamp(std::ceil(extent[a] / cell), 1.0, double{k_morton_max}));
      g.width[a] = std::max(cell, extent[a] / g.n[a]);
    }
  }
  return g;
}

void bin_particles(const ParticleStore& p, CellGrid& g) {
  const std::size_t n = p.size();
  g.cell_of.resize(n);
  const AlignedVector<double>* col[3] = {&p.x, &p.y, &p.z};
  for_blocks(n, [&](std::size_t begin, std::size_t end) {
    for (std::size_t k = begin; k < end; ++k) {
      std::uint32_t c[3];
      for (int a = 0; a < 3; ++a) {
        const double f = std::floor(((*col[a])[k] - g.origin[a]) / g.width[a]);
        c[a] = static_cast<std::uint32_t>(std::clamp(f, 0.0, double(g.n[a] - 1)));
      }
      g.cell_of[k] = g.linear(c[0], c[1], c[2]);
    }
  });
  g.cell_start.assign(g.cells() + 1, 0);
  for (std::size_t k = 0; k < n; ++k) ++g.cell_start[g.cell_of[k] + 1];
  for (std::size_t c = 0; c < g.cells(); ++c) g.cell_start[c + 1] += g.cell_start[c];
  g.cell_items.resize(n);
  std::vector<std::uint32_t> fill(g.cell_start.begin(), g.cell_start.end() - 1);
  for (std::size_t k = 0; k < n; ++k)
    g.cell_items[fill[g.cell_of[k]]++] = static_cast<std::uint32_t>(k);
}

std::vector<std::uint32_t> morton_permutation(const ParticleStore& p, const CellGrid& g) {
  const std::size_t n = p.size();
  std::vector<std::uint64_t> key(n);
  std::vector<std::uint32_t> perm(n);
  for_blocks(n, [&](std::size_t begin, std::size_t end) {
    for (std::size_t k = begin; k < end; ++k) {
      const auto c = g.coords(g.cell_of[k]);
      key[k] = morton_encode(c[0], c[1], c[2]);
      perm[k] = static_cast<std::uint32_t>(k);
    }
  });
  // A strict total order (ids are unique): the parallel sort gives the serial permutation.
  tbb::parallel_sort(perm.begin(), perm.end(), [&](std::uint32_t a, std::uint32_t b) {
    return key[a] != key[b] ? key[a] < key[b] : p.id[a] < p.id[b];
  });
  return perm;
}

}  // namespace fracdem::core
