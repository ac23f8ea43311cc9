// Helpers for the physics verification tests: small scenes assembled directly in a System.
#pragma once

#include <cmath>

#include "core/step/system.hpp"

namespace fracdem::test {

inline core::Material elastic_material(double kn, double ks, double mu = 0.0,
                                       double density = 2650.0) {
  core::Material m;
  m.name = "grain";
  m.density = density;
  m.kn = kn;
  m.ks = ks;
  m.friction = mu;
  return m;
}

// A system in a large closed box with the given materials and skin.
inline core::System make_system(std::vector<core::Material> mats, double skin, double box = 1.0) {
  core::System s;
  s.domain.lo = {-box, -box, -box};
  s.domain.hi = {box, box, box};
  s.materials.materials = std::move(mats);
  s.neighbors = core::NeighborSearch({skin, core::ReorderPolicy::every, 1});
  return s;
}

inline double mass(const core::System& s, std::size_t k) { return 1.0 / s.particles.inv_mass[k]; }

// Index of the particle with the given stable id (indices change at reorders).
inline std::size_t index_of(const core::System& s, core::ParticleId id) {
  for (std::size_t k = 0; k < s.particles.size(); ++k)
    if (s.particles.id[k] == id) return k;
  return s.particles.size();
}

}  // namespace fracdem::test
