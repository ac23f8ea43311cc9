// Uniform cell grid for the neighbour search (DESIGN §6). Cells are at least `min_cell` wide
// (2 R_max + skin), so every pair closer than the cut-off lies in the same or an adjacent cell.
// Periodic axes span the box exactly and need at least 3 cells, so that the 27 neighbour cells
// are distinct and a pair has at most one image within the cut-off; bounded axes span the
// particles' bounding box.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "core/model/domain.hpp"
#include "core/model/particles.hpp"

namespace fracdem::core {

struct CellGrid {
  std::array<double, 3> origin{};
  std::array<double, 3> width{};
  std::array<std::uint32_t, 3> n{1, 1, 1};
  std::array<bool, 3> periodic{};
  std::vector<std::uint32_t> cell_of;     // per particle: linear cell index
  std::vector<std::uint32_t> cell_start;  // per cell: first slot in cell_items; size cells+1
  std::vector<std::uint32_t> cell_items;  // particle indices grouped by cell, ascending within

  std::size_t cells() const { return std::size_t{n[0]} * n[1] * n[2]; }
  std::array<std::uint32_t, 3> coords(std::uint32_t cell) const {
    return {cell % n[0], cell / n[0] % n[1], cell / (n[0] * n[1])};
  }
  std::uint32_t linear(std::uint32_t cx, std::uint32_t cy, std::uint32_t cz) const {
    return (cz * n[1] + cy) * n[0] + cx;
  }
};

// Lays out the grid for the current positions (periodic coordinates must already be wrapped).
// Throws std::invalid_argument when a periodic axis is shorter than 3 cells.
CellGrid make_cell_grid(const ParticleStore& p, const Domain& d, double min_cell);

// Assigns particles to cells and fills cell_start / cell_items (counting sort, stable).
void bin_particles(const ParticleStore& p, CellGrid& g);

// Permutation that orders particles by the Morton key of their cell, ties by stable id.
std::vector<std::uint32_t> morton_permutation(const ParticleStore& p, const CellGrid& g);

}  // namespace fracdem::core
