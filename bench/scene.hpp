// The benchmark scenes, shared by every benchmark program so that a name means one scene:
//   granular: jittered simple-cubic pack pressed to 0.5 % overlap, friction 0.5, periodic x/y
//             (6 contacts per sphere, 3 pairs per sphere counted once, as LAMMPS counts);
//   bonded:   the same lattice bonded to its 6 neighbours (3 bonds per sphere counted once;
//             LAMMPS' bpm/rotational reference scene has 330k bonds for 100k spheres).
// side^3 spheres of R = 0.25 mm; bench/lammps/granular.in builds the same granular scene.
// The scene moves (random velocities of 1e-3 m/s and spins of 1 rad/s; the free z faces
// relax), so a step benchmark that runs on it rebuilds its neighbours at the scene's own rate.
//   granular-frictionless: the granular scene with friction 0 and no spins (the same random
//             draws otherwise): nothing in it can make a torque or a spin, so it stores no spin
//             or torque columns; with keep_rotation it keeps them (System::keep_rotation, the
//             path every scene took before), for an A/B in one run.
#pragma once

#include <random>
#include <string>

#include "core/step/system.hpp"

namespace fracdem::bench {

constexpr double k_radius = 0.25e-3;

inline core::System make_scene(bool bonded, const std::string& kernel, kernels::Precision prec,
                               int side, bool frictionless = false, bool keep_rotation = false) {
  core::System s;
  core::Material m;
  m.name = "shale";
  m.youngs_modulus = 10e9;
  m.stiffness_ratio = 2.5;
  m.friction = frictionless ? 0.0 : 0.5;
  m.damping = bonded ? 0.7 : 0.0;
  s.materials.materials = {m};
  const double a = 2 * k_radius * 0.995;
  s.domain.lo = {0, 0, 0};
  s.domain.hi = {side * a, side * a, side * a};
  s.domain.periodic_x = s.domain.periodic_y = true;
  if (bonded) {
    core::BondModel b;
    b.bond_modulus = 10e9;
    b.stiffness_ratio = 2.5;
    b.gap_tolerance = 0.02;
    b.tensile_strength = 1e12;  // the benchmark measures the loop, not a collapse
    b.cohesion = 1e12;
    s.materials.bond_models = {b};
  }
  s.neighbors = core::NeighborSearch({0.1 * k_radius, core::ReorderPolicy::every, 1});
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int iz = 0; iz < side; ++iz)
    for (int iy = 0; iy < side; ++iy)
      for (int ix = 0; ix < side; ++ix) {
        const std::size_t k = s.particles.add(
            (ix + 0.5) * a + 1e-3 * k_radius * u(rng), (iy + 0.5) * a + 1e-3 * k_radius * u(rng),
            (iz + 0.5) * a + 1e-3 * k_radius * u(rng), k_radius, 2650, 0);
        s.particles.vx[k] = 1e-3 * u(rng);
        s.particles.vy[k] = 1e-3 * u(rng);
        s.particles.vz[k] = 1e-3 * u(rng);
        const double spin = 1.0 * u(rng);
        if (!frictionless) s.particles.wz[k] = spin;
      }
  if (bonded) core::install_bonds(s);
  s.kernel_request = kernel;
  s.precision = prec;
  s.keep_rotation = keep_rotation;
  s.track_energy = false;
  s.prepare();
  s.dt = 0.2 * core::critical_time_step(s);
  for (int k = 0; k < 5; ++k) s.advance();  // histories and bonds loaded
  return s;
}

}  // namespace fracdem::bench
