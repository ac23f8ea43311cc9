// Half Verlet pair list with per-pair contact history (DESIGN §6).
// Pair k joins particles i[k] and j[k] (storage indices, valid until the next rebuild), with
// i < j except in the bonded section (below); j is seen through the periodic image shift
// (sx, sy) box lengths. History (F_s, U_p) is kept per pair and carried across rebuilds and
// reorders by the stable id pair. F_s is the shear force on j.
// A list stores only the history its contact law has (System::fit_columns): F_s with friction,
// U_p with contact plasticity; a column not stored is empty and reads as 0.
//
// With bonds the list has two sections (carry_bonded): the unbonded pairs first, in ascending
// (i, j), which the contact pass runs over; then one pair per bond, pair free_count() + k for
// bond k, in the bond's orientation (its i, j and image shifts; F_s is the force on the bond's
// j), whose contact law the bond kernel runs with the bond's (issue 12: one set of gathers and
// one scatter for both laws). Everything else reads the whole list, in either orientation.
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
  // Without friction (`friction` false) fs_x, fs_y, fs_z are not stored, without contact
  // plasticity (`plastic` false) u_p is not: they are empty, and read as 0.
  // Stored in float with precision "float" (set_single), else in double.
  StateColumn fs_x, fs_y, fs_z, u_p;
  AlignedVector<std::uint8_t> active;
  bool friction = true;
  bool plastic = true;
  // How many pairs at the end carry the bonds' contacts (0: no bonded section).
  std::size_t carried = 0;

  // Stores F_s (zeros) or frees it, as `with_friction` says (System::fit_columns decides).
  void set_friction(bool with_friction);
  // Stores u_p (zeros) or frees it, as `with_plastic` says (System::fit_columns decides).
  void set_plastic(bool with_plastic);
  // Stores the history in float (rounding it) or in double (System::fit_columns decides).
  void set_single(bool with_float);
  double plastic_overlap(std::size_t k) const { return u_p.empty() ? 0.0 : u_p[k]; }
  // |F_s|² of pair k (0 when the list stores no shear force).
  double shear_force2(std::size_t k) const {
    if (fs_x.empty()) return 0.0;
    return fs_x[k] * fs_x[k] + fs_y[k] * fs_y[k] + fs_z[k] * fs_z[k];
  }
  // The columns as the contact kernels see them: the whole list, or pairs [begin, begin + n).
  kernels::PairView view() { return view(0, size()); }
  kernels::PairView view(std::size_t begin, std::size_t n);

  std::size_t size() const { return i.size(); }
  // The unbonded pairs, [0, free_count()).
  std::size_t free_count() const { return size() - carried; }
  // Empties the list (and its bonded section).
  void clear();
  // Resizes every column to n pairs; new pairs have empty history (their i, j and shifts are
  // for the caller to fill). The list is then one unbonded section (carried = 0).
  void resize(std::size_t n);
};

struct BondList;

// Makes the bonded section of a list that has none (ascending (i, j), as find_pairs gives it):
// each bond's pair (same ends and image) moves, with its history, to pair free_count() + k,
// turned round into the bond's orientation (F_s negated); a bond whose spheres are beyond the
// search distance gets a pair with empty history. The other pairs keep their order.
void carry_bonded(PairList& pairs, const BondList& bonds);

// After bonds broke (keep[k] == 0 for bond k, as BondList::compact takes it): their pairs move
// into the unbonded section, turned round to i < j and merged into the ascending (i, j) order
// (after an unbonded pair of the same ends); the others stay in bond order.
void release_bonded(PairList& pairs, std::span<const std::uint8_t> keep);

// The list without its bonded section: every pair i < j, in ascending (i, j), as
// release_bonded would leave it if every bond broke. A checkpoint stores this form, and
// carry_bonded of it gives the list back as it was.
PairList plain_pairs(const PairList& pairs);

// Key of an unordered id pair: (min << 32) | max.
constexpr std::uint64_t pair_key(ParticleId a, ParticleId b) {
  const std::uint64_t lo = a < b ? a : b, hi = a < b ? b : a;
  return lo << 32 | hi;
}

// Active histories of a pair list, keyed by id pair, for carrying over into a new list.
// Bucketed by the lower id of the pair (a counting sort, O(pairs)): a new pair finds its
// history by scanning the few entries of its lower id, with no sort and no search.
// It keeps what the list stores, in the list's precision: F_s with friction, U_p with
// plasticity; a list that stores neither has nothing to carry (its flags are the next force
// pass's to set) and the archive then holds no memory.
class HistoryArchive {
 public:
  // Records every active pair of `pairs` under the ids the particles have now.
  void record(const PairList& pairs, std::span<const ParticleId> ids);
  // Copies the recorded history into every matching pair of `pairs` (ids as they are now). The
  // stored F_s is turned round when the pair's orientation (which id is j) has flipped.
  // Returns the number of histories restored.
  std::size_t restore(PairList& pairs, std::span<const ParticleId> ids) const;
  std::size_t size() const { return entries_.size(); }
  // Heap bytes the archive holds (capacity).
  std::size_t bytes() const;

 private:
  struct Entry {
    ParticleId other;  // the higher id of the pair
    ParticleId id_j;   // the id that was j (F_s is the force on j)
  };
  std::vector<std::uint32_t> start_;  // entries of lower id a: [start_[a], start_[a + 1])
  std::vector<Entry> entries_;        // by lower id, then in pair order
  // Entry e's history at [e * stride_, (e + 1) * stride_): F_s (3, with friction), then U_p
  // (with plasticity); float or double as the list stores it, so a copy is exact.
  StateColumn values_;
  bool fs_ = false, up_ = false;
  std::size_t stride_ = 0;
};

}  // namespace fracdem::core
