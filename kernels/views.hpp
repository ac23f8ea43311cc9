// Span views of the SoA columns that the force and integration kernels read and write
// (STYLE.md 2: kernels see spans, never containers).
#pragma once

#include <cstdint>
#include <span>

#include "core/materials.hpp"

namespace fracdem::kernels {

using cspan = std::span<const double>;
using mspan = std::span<double>;

struct ParticleView {
  cspan x, y, z, vx, vy, vz, wx, wy, wz, radius;
  std::span<const std::uint32_t> material;
};

struct PairView {
  std::span<const std::uint32_t> i, j;
  std::span<const std::int8_t> sx, sy;
  mspan fs_x, fs_y, fs_z, u_p;
  std::span<std::uint8_t> active;
};

// Per-item outputs of the force kernels (pairs or bonds). The force on j is stored by item k
// (i receives -f); the torques of both ends are interleaved by gather code c = 2k + side
// (side 0: i, side 1: j), the code the particle's CSR entry holds, so the gather reads a
// torque at its entry without a branch on the side. Torque columns are twice as long.
// Items that exert no moments (contacts without friction) leave the torque spans empty.
struct ItemOut {
  mspan fx, fy, fz, tx, ty, tz;
};

// Per-particle totals the gather writes.
struct ParticleForces {
  mspan fx, fy, fz, tx, ty, tz;
};

// Per-material stiffness (k = k_const + k_per_r * R) and per-pair mixed constants.
struct ContactTables {
  cspan kn_const, kn_per_r, ks_const, ks_per_r;
  cspan friction, yield_stress, hardening;  // n_mat x n_mat
  std::size_t n_mat = 1;
};

// Per bond-model constants (DESIGN §3.3–3.4), one entry per model, as the kernels need them:
// stiffness given directly (kn_bar, ks_bar) or through a modulus (kn_bar = E/(R_i+R_j),
// ks_bar = kn_bar/ratio when modulus > 0); strengths in Pa; tan of the friction angle.
struct BondTables {
  cspan kn_bar, ks_bar, modulus, ratio;
  cspan sigma_c, cohesion, tan_phi, beta;
  cspan yield_t, yield_c, yield_s, hardening, ductility;
};

struct BondView {
  std::span<const std::uint32_t> i, j;
  std::span<const std::int8_t> sx, sy;
  std::span<const std::uint32_t> model;
  cspan rbar;
  mspan n_force, s_x, s_y, s_z, t_moment, b_x, b_y, b_z, up_n, up_s, up_acc;
  std::span<std::uint8_t> broken;  // out: BondBreak code per bond
};

struct ContactStats {
  double slip_work = 0, plastic_work = 0;
  std::size_t in_contact = 0, sliding = 0;
};

struct BondStats {
  double plastic_work = 0;
  std::size_t broken = 0;
};

}  // namespace fracdem::kernels
