// Half Verlet pair list with per-pair contact history (DESIGN §6).
// Pair k joins particles i[k] < j[k] (storage indices, valid until the next rebuild); j is seen
// through the periodic image shift (sx, sy) box lengths. History (F_s, U_p) is kept per pair and
// carried across rebuilds and reorders by the stable id pair. F_s is the shear force on j.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "core/model/aligned.hpp"
#include "core/model/particles.hpp"
#include "core/model/state_column.hpp"

namespace fracdem::core {

struct PairList {
  AlignedVector<std::uint32_t> i, j;
  AlignedVector<std::int8_t> sx, sy;
  // Contact history: shear force on j, plastic overlap, and whether the pair is in contact.
  // Without contact plasticity (`plastic` false) u_p is not stored: it is empty, and reads as 0.
  // Stored in float with precision "float" (set_single), else in double.
  StateColumn fs_x, fs_y, fs_z, u_p;
  AlignedVector<std::uint8_t> active;
  bool plastic = true;

  // Stores u_p (zeros) or frees it, as `with_plastic` says (System::select_kernels decides).
  void set_plastic(bool with_plastic);
  // Stores the history in float (rounding it) or in double (System::fit_columns decides).
  void set_single(bool with_float);
  double plastic_overlap(std::size_t k) const { return u_p.empty() ? 0.0 : u_p[k]; }
  // The columns as the contact kernels see them.
  kernels::PairView view() {
    return {i, j, sx, sy, fs_x.view(), fs_y.view(), fs_z.view(), u_p.view(), active};
  }

  std::size_t size() const { return i.size(); }
  void clear();
  // Appends a pair with empty history.
  void push(std::uint32_t pi, std::uint32_t pj, int shift_x, int shift_y);
  // Resizes every column to n pairs; new pairs have empty history (their i, j and shifts are
  // for the caller to fill).
  void resize(std::size_t n);
};

// Key of an unordered id pair: (min << 32) | max.
constexpr std::uint64_t pair_key(ParticleId a, ParticleId b) {
  const std::uint64_t lo = a < b ? a : b, hi = a < b ? b : a;
  return lo << 32 | hi;
}

// Active histories of a pair list, keyed by id pair, for carrying over into a new list.
// Bucketed by the lower id of the pair (a counting sort, O(pairs)): a new pair finds its
// history by scanning the few entries of its lower id, with no sort and no search.
class HistoryArchive {
 public:
  // Records every active pair of `pairs` under the ids the particles have now.
  void record(const PairList& pairs, std::span<const ParticleId> ids);
  // Copies the recorded history into every matching pair of `pairs` (ids as they are now). The
  // stored F_s is turned round when the pair's orientation (which id is j) has flipped.
  // Returns the number of histories restored.
  std::size_t restore(PairList& pairs, std::span<const ParticleId> ids) const;
  std::size_t size() const { return entries_.size(); }

 private:
  struct Entry {
    ParticleId other;  // the higher id of the pair
    ParticleId id_j;   // the id that was j (F_s is the force on j)
    double fs_x, fs_y, fs_z, u_p;
  };
  std::vector<std::uint32_t> start_;  // entries of lower id a: [start_[a], start_[a + 1])
  std::vector<Entry> entries_;        // by lower id, then in pair order
};

}  // namespace fracdem::core
