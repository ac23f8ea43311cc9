// Particle storage, structure of arrays (DESIGN §6).
// One aligned, padded column per scalar field. Padding entries [size(), padded_size()) are inert:
// zero radius, zero inverse mass and inertia, flag k_padding, and never enter a pair list.
// A particle is named by its stable id; its index changes at every Morton reorder.
#pragma once

#include <cstdint>
#include <span>

#include "core/model/aligned.hpp"

namespace fracdem::core {

// Particle flags (bit set).
inline constexpr std::uint32_t k_fixed = 1u << 0;                // never moves
inline constexpr std::uint32_t k_prescribed_velocity = 1u << 1;  // moves with its given v, w
inline constexpr std::uint32_t k_wall_owned = 1u << 2;           // belongs to a rigid wall body
inline constexpr std::uint32_t k_padding = 1u << 3;              // storage padding, not a particle
// Shale particle in the plastic zone: set once, never cleared (core/step/yield_flag.hpp).
inline constexpr std::uint32_t k_yielded = 1u << 4;

using ParticleId = std::uint32_t;

struct ParticleStore {
  // Kinematics and loads.
  AlignedVector<double> x, y, z;
  AlignedVector<double> vx, vy, vz;
  AlignedVector<double> wx, wy, wz;
  AlignedVector<double> fx, fy, fz;
  AlignedVector<double> tx, ty, tz;
  // Properties.
  AlignedVector<double> radius, inv_mass, inv_inertia;
  AlignedVector<std::uint32_t> material;
  AlignedVector<ParticleId> id;
  AlignedVector<std::uint32_t> flags;

  std::size_t size() const { return n_; }
  std::size_t padded_size() const { return x.size(); }

  // Appends a particle of the given radius and density; returns its index. Ids are assigned in
  // order of creation and never reused.
  std::size_t add(double px, double py, double pz, double r, double density, std::uint32_t mat,
                  std::uint32_t particle_flags = 0);
  void clear();

  // Applies `perm` (new index k holds old particle perm[k]) to every column.
  void permute(std::span<const std::uint32_t> perm);

  // Calls f(column) for every double column, then g(column) for every uint32 column, so that
  // operations over all columns are written once.
  template <class F, class G>
  void for_each_column(F&& f, G&& g) {
    for (auto* c : {&x, &y, &z, &vx, &vy, &vz, &wx, &wy, &wz, &fx, &fy, &fz, &tx, &ty, &tz, &radius,
                    &inv_mass, &inv_inertia})
      f(*c);
    for (auto* c : {&material, &id, &flags}) g(*c);
  }

  ParticleId next_id() const { return next_id_; }
  void set_next_id(ParticleId v) { next_id_ = v; }

 private:
  void resize_padded(std::size_t n);
  std::size_t n_ = 0;
  ParticleId next_id_ = 0;
};

}  // namespace fracdem::core
