// Particle storage, structure of arrays (DESIGN §6).
// One aligned, padded column per scalar field. Padding entries [size(), padded_size()) are inert:
// zero radius, zero inverse mass and inertia, flag k_padding, and never enter a pair list.
// A particle is named by its stable id; its index changes at every Morton reorder.
// The rotation columns (spin wx wy wz, torque tx ty tz) are stored only while rotation() is on:
// a scene in which nothing can make a torque or a spin frees them (System::fit_columns).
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
  // Kinematics and loads. wx..wz and tx..tz are empty without rotation().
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

  // Whether the spin and torque columns are stored (a new store holds them).
  bool rotation() const { return rotation_; }
  // Stores the spin and torque columns (zeros) or frees them, as `with_rotation` says
  // (System::fit_columns decides).
  void set_rotation(bool with_rotation);

  // Calls f(column) for every stored double column, then g(column) for every uint32 column, so
  // that operations over all columns are written once.
  template <class F, class G>
  void for_each_column(F&& f, G&& g) {
    each_column(*this, f, g);
  }
  template <class F, class G>
  void for_each_column(F&& f, G&& g) const {
    each_column(*this, f, g);
  }

  ParticleId next_id() const { return next_id_; }
  void set_next_id(ParticleId v) { next_id_ = v; }

 private:
  template <class Self, class F, class G>
  static void each_column(Self& p, F& f, G& g) {
    for (auto* c : {&p.x, &p.y, &p.z, &p.vx, &p.vy, &p.vz, &p.fx, &p.fy, &p.fz, &p.radius,
                    &p.inv_mass, &p.inv_inertia})
      f(*c);
    if (p.rotation_)
      for (auto* c : {&p.wx, &p.wy, &p.wz, &p.tx, &p.ty, &p.tz}) f(*c);
    for (auto* c : {&p.material, &p.id, &p.flags}) g(*c);
  }
  void resize_padded(std::size_t n);
  std::size_t n_ = 0;
  ParticleId next_id_ = 0;
  bool rotation_ = true;
};

}  // namespace fracdem::core
