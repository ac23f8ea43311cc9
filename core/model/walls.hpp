// Rigid plane walls (DESIGN §3.8). A wall is the plane through `point` with unit `normal`
// pointing to the side the particles are on; a particle overlaps it by U_n = R - (x - point).n.
// It acts through the linear contact law of §3.1 with its own k_n, k_s, mu in series with the
// particle's springs. Motion: fixed, prescribed velocity, or servo-controlled to a target
// normal stress (Potyondy & Cundall's servo, gain limited so that one step changes the wall
// force by at most a fraction alpha_s of the stress error).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/model/materials.hpp"
#include "core/model/particles.hpp"

namespace fracdem::core {

enum class WallMotion { fixed, velocity, servo };

struct Wall {
  std::string name;
  std::array<double, 3> point{};
  std::array<double, 3> normal{0, 0, 1};
  double kn = k_inf, ks = k_inf, friction = 0.0;  // inf: the particle's spring alone
  WallMotion motion = WallMotion::fixed;
  std::array<double, 3> velocity{};  // prescribed velocity (velocity motion), current (servo)
  double target_stress = 0.0;        // [Pa], compression positive (servo)
  double area = 1.0;                 // [m^2] for the stress
  double servo_fraction = 0.5;       // alpha_s
  double max_speed = 0.1;            // [m/s] servo speed limit

  // Measured each step.
  // Total force the particles exert on the wall; the next step's wall work uses it as F_n.
  std::array<double, 3> force{};
  double stress = 0.0;                   // normal force on the wall / area, compression positive
  double contact_stiffness = 0.0;        // sum of K_n over the wall's contacts
  std::array<double, 3> displacement{};  // since the start
  std::array<double, 3> moved_since_build{};

  // Contacts: candidate particles (within skin at the last rebuild) and their shear history.
  std::vector<std::uint32_t> idx;
  std::vector<ParticleId> ids;
  std::vector<double> fs_x, fs_y, fs_z;
  std::vector<std::uint8_t> active;

  double distance(double x, double y, double z) const {
    return (x - point[0]) * normal[0] + (y - point[1]) * normal[1] + (z - point[2]) * normal[2];
  }
};

// Rebuilds each wall's candidate list (particles within R + skin of the plane), carrying
// shear history by particle id.
void rebuild_wall_contacts(std::vector<Wall>& walls, const ParticleStore& p, double skin);

struct WallStats {
  double slip_work = 0;
  double work = 0;  // work of the moving walls on the particles this step, ½(F_n + F_n+1)·v Δt
};

// Contact forces between walls and particles, added to the particle forces and torques.
WallStats wall_forces(std::vector<Wall>& walls, ParticleStore& p, const MaterialTable& m,
                      double dt);

// Moves every non-fixed wall by its velocity over dt; servo walls first set their velocity
// from the stress error of the last step.
void move_walls(std::vector<Wall>& walls, double dt);

}  // namespace fracdem::core
