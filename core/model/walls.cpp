#include "core/model/walls.hpp"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "kernels/contact_law.hpp"

namespace fracdem::core {

void rebuild_wall_contacts(std::vector<Wall>& walls, const ParticleStore& p, double skin) {
  for (auto& w : walls) {
    struct Kept {
      double fx, fy, fz;
    };
    std::unordered_map<ParticleId, Kept> kept;
    for (std::size_t c = 0; c < w.idx.size(); ++c)
      if (w.active[c]) kept[w.ids[c]] = {w.fs_x[c], w.fs_y[c], w.fs_z[c]};
    w.idx.clear();
    w.fs_x.clear();
    w.fs_y.clear();
    w.fs_z.clear();
    w.active.clear();
    w.ids.clear();
    for (std::size_t k = 0; k < p.size(); ++k) {
      if (w.distance(p.x[k], p.y[k], p.z[k]) >= p.radius[k] + skin) continue;
      w.idx.push_back(static_cast<std::uint32_t>(k));
      w.ids.push_back(p.id[k]);
      const auto it = kept.find(p.id[k]);
      const bool found = it != kept.end();
      w.fs_x.push_back(found ? it->second.fx : 0.0);
      w.fs_y.push_back(found ? it->second.fy : 0.0);
      w.fs_z.push_back(found ? it->second.fz : 0.0);
      w.active.push_back(found);
    }
    w.moved_since_build = {0, 0, 0};
  }
}

WallStats wall_forces(std::vector<Wall>& walls, ParticleStore& p, const MaterialTable& m,
                      double dt) {
  using kernels::Vec3;
  WallStats stats;
  const bool spins = p.rotation();
  for (auto& w : walls) {
    // Velocity Verlet moves the particles' kinetic energy by the trapezoid of the step's end
    // forces, ½(F_n + F_n+1)·Δx; the wall's work is booked the same way, ½(F_n + F_n+1)·v Δt,
    // or the balance runs ahead by ½F·v Δt. F_n is the force of the step before, still here
    // (and checkpointed: Wall::force).
    const std::array<double, 3> before = w.force;
    w.force = {0, 0, 0};
    w.contact_stiffness = 0.0;
    const Vec3<double> nw{w.normal[0], w.normal[1], w.normal[2]};
    const Vec3<double> vw{w.velocity[0], w.velocity[1], w.velocity[2]};
    double normal_force = 0.0;
    double k_one = 0.0;  // stiffest single contact, the servo's estimate when none touches
    for (std::size_t c = 0; c < w.idx.size(); ++c) {
      const std::uint32_t k = w.idx[c];
      const Material& mat = m.materials[p.material[k]];
      // The wall is particle i, infinitely large and heavy: its centre sits R_j behind the
      // contact plane along -n so that the shared law sees U_n = R_j - distance.
      const double r = p.radius[k];
      const double s = w.distance(p.x[k], p.y[k], p.z[k]);
      kernels::ContactInput<double> in;
      in.ri = 0.0;
      in.rj = r;
      in.dx = s * nw;
      in.vi = vw;
      in.vj = {p.vx[k], p.vy[k], p.vz[k]};
      in.wi = {0, 0, 0};
      // Without the rotation columns the spin is 0, and so is the moment (no grain friction).
      in.wj = spins ? Vec3<double>{p.wx[k], p.wy[k], p.wz[k]} : Vec3<double>{0, 0, 0};
      in.kn = series(w.kn, mat.kn_of(r));
      in.ks = series(w.ks, mat.ks_of(r));
      in.mu = std::min(w.friction, mat.friction);
      in.fy = k_inf;
      in.h = 0.0;
      in.dt = dt;
      if (s <= 1e-12 * r)
        in.dx = (1e-12 * r) * nw;  // centre on or behind the plane: push out along +n
      const kernels::ContactHistory<double> old{
          {w.fs_x[c], w.fs_y[c], w.fs_z[c]}, 0.0, w.active[c] ? 1.0 : 0.0};
      k_one = std::max(k_one, in.kn);
      const auto out = kernels::contact_law(in, old);
      w.fs_x[c] = out.hist.fs.x;
      w.fs_y[c] = out.hist.fs.y;
      w.fs_z[c] = out.hist.fs.z;
      w.active[c] = out.hist.active;
      stats.slip_work += out.slip_work;
      if (!out.hist.active) continue;
      p.fx[k] += out.f.x;
      p.fy[k] += out.f.y;
      p.fz[k] += out.f.z;
      if (spins) {
        p.tx[k] += out.tj.x;
        p.ty[k] += out.tj.y;
        p.tz[k] += out.tj.z;
      }
      for (int a = 0; a < 3; ++a) w.force[a] -= (a == 0 ? out.f.x : a == 1 ? out.f.y : out.f.z);
      normal_force += kernels::dot(out.f, nw);
      w.contact_stiffness += in.kn;
    }
    // w.force is the force on the wall; the particles receive its opposite.
    double f_dot_v = 0.0;
    for (int a = 0; a < 3; ++a) f_dot_v -= 0.5 * (before[a] + w.force[a]) * w.velocity[a];
    stats.work += f_dot_v * dt;
    if (w.contact_stiffness == 0.0) w.contact_stiffness = k_one;
    w.stress = normal_force / w.area;
  }
  return stats;
}

void move_walls(std::vector<Wall>& walls, double dt) {
  for (auto& w : walls) {
    if (w.motion == WallMotion::fixed) continue;
    if (w.motion == WallMotion::servo) {
      // v = G (sigma_target - sigma), G such that k_contacts * v * dt <= alpha_s * error * A.
      const double error = w.target_stress - w.stress;
      double speed = w.contact_stiffness > 0.0
                         ? w.servo_fraction * w.area / (w.contact_stiffness * dt) * error
                         : std::copysign(w.max_speed, error);
      speed = std::clamp(speed, -w.max_speed, w.max_speed);
      for (int a = 0; a < 3; ++a) w.velocity[a] = speed * w.normal[a];
    }
    for (int a = 0; a < 3; ++a) {
      const double step = w.velocity[a] * dt;
      w.point[a] += step;
      w.displacement[a] += step;
      w.moved_since_build[a] += step;
    }
  }
}

}  // namespace fracdem::core
