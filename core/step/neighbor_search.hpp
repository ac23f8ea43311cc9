// Verlet neighbour search with skin, Morton reorder and contact-history carry-over (DESIGN §6).
// A pair (i < j) is listed while d < R_i + R_j + skin; the list stays valid until some particle
// has moved more than skin/2 since the build. At a rebuild, periodic coordinates are wrapped
// into the box, particles are (optionally) reordered by the Morton key of their cell — the one
// permutation is applied to every particle column and the bonds — and each new pair takes the
// history its id pair had before.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "core/model/aligned.hpp"
#include "core/model/bonds.hpp"
#include "core/model/domain.hpp"
#include "core/model/pairs.hpp"
#include "core/model/particles.hpp"
#include "core/step/cell_grid.hpp"

namespace fracdem::core {

// every: at each rebuild; every_kth: at rebuild 0, k, 2k, ...; never; first: at rebuild 0 only.
// (Checkpoints store the number: append new policies.)
enum class ReorderPolicy { every, every_kth, never, first };

struct NeighborSettings {
  double skin = 0.0;  // [m]
  ReorderPolicy reorder = ReorderPolicy::every;
  std::uint32_t reorder_interval = 1;  // with every_kth: reorder at rebuild 0, k, 2k, ...
};

// The settings of the case key simulation.reorder_interval = n: reorder at every n-th
// rebuild, n = 0 only at the first (rebuild 0).
NeighborSettings neighbor_settings(double skin, std::uint32_t reorder_interval);

struct RebuildStats {
  std::size_t pairs = 0;
  std::size_t histories_restored = 0;
  bool reordered = false;
};

// Appends to `out` every pair (i < j) of binned particles with d < R_i + R_j + skin, in
// ascending (i, j). Pure: depends only on positions, radii and the grid.
void find_pairs(const ParticleStore& p, const Domain& d, const CellGrid& g, double skin,
                PairList& out);

// Largest radius over the real particles (0 when there are none).
double max_radius(const ParticleStore& p);

class NeighborSearch {
 public:
  explicit NeighborSearch(NeighborSettings s);

  const NeighborSettings& settings() const { return s_; }
  // True when never built, invalidated, or some particle moved more than skin/2 since the build.
  bool needs_rebuild(const ParticleStore& p) const;
  // The parts of needs_rebuild() for a caller that tests the displacements itself (the step's
  // fused kick-drift pass): never built, invalidated or a different particle count; the
  // positions of the last build; and the squared displacement that makes a rebuild due.
  bool stale(const ParticleStore& p) const { return !valid_ || n_built_ != p.size(); }
  const AlignedVector<double>& built_x() const { return x0_; }
  const AlignedVector<double>& built_y() const { return y0_; }
  const AlignedVector<double>& built_z() const { return z0_; }
  double rebuild_distance2() const { return 0.25 * s_.skin * s_.skin; }
  // Forces the next needs_rebuild() to be true (radii or particle set changed).
  void invalidate() { valid_ = false; }
  // Wraps, bins, reorders (per the policy) and lists the pairs with their carried history;
  // with `bonds`, the bonds follow the reorder and the list gets its bonded section
  // (carry_bonded, pairs.hpp).
  RebuildStats rebuild(ParticleStore& p, const Domain& d, PairList& pairs, BondList* bonds);
  std::size_t rebuild_count() const { return builds_; }
  const CellGrid& grid() const { return grid_; }
  // The contact histories recorded at the last rebuild (kept until the next one).
  const HistoryArchive& archive() const { return archive_; }
  // The permutation applied at the last rebuild (empty if it did not reorder).
  const std::vector<std::uint32_t>& last_permutation() const { return perm_; }

  // What decides the next rebuild and reorder: positions at the last build, the build count
  // (every_kth reorders) and validity. Checkpoints save and restore it so that a resumed run
  // rebuilds on the same steps; the grid, history archive and permutation are remade at
  // every rebuild and need no saving.
  struct BuildState {
    AlignedVector<double> x0, y0, z0;
    std::size_t builds = 0, n_built = 0;
    bool valid = false;
  };
  BuildState build_state() const { return {x0_, y0_, z0_, builds_, n_built_, valid_}; }
  void restore_build_state(BuildState st) {
    x0_ = std::move(st.x0);
    y0_ = std::move(st.y0);
    z0_ = std::move(st.z0);
    builds_ = st.builds;
    n_built_ = st.n_built;
    valid_ = st.valid;
  }

 private:
  NeighborSettings s_;
  AlignedVector<double> x0_, y0_, z0_;
  std::size_t builds_ = 0;
  std::size_t n_built_ = 0;
  bool valid_ = false;
  CellGrid grid_;
  HistoryArchive archive_;
  std::vector<std::uint32_t> perm_;
};

}  // namespace fracdem::core
