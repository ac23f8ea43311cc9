#include "kernels/forces_scalar.hpp"

#include <cmath>
#include <numbers>

#include "kernels/bond_law.hpp"
#include "kernels/contact_law.hpp"

namespace fracdem::kernels {

namespace {
void store(const ItemOut& out, std::size_t k, const Vec3<double>& f, const Vec3<double>& ti,
           const Vec3<double>& tj) {
  out.fx[k] = f.x;
  out.fy[k] = f.y;
  out.fz[k] = f.z;
  out.tix[k] = ti.x;
  out.tiy[k] = ti.y;
  out.tiz[k] = ti.z;
  out.tjx[k] = tj.x;
  out.tjy[k] = tj.y;
  out.tjz[k] = tj.z;
}
}  // namespace

// Builds the per-bond constants of bond_law from the bond model and the particle radii.
BondParams<double> bond_params(const core::BondModel& m, double rbar, double ri, double rj) {
  BondParams<double> bp;
  const double pi = std::numbers::pi;
  bp.rbar = rbar;
  bp.area = pi * rbar * rbar;
  bp.inertia = 0.25 * pi * rbar * rbar * rbar * rbar;
  bp.polar = 2.0 * bp.inertia;
  const double knb = m.kn_bar_of(ri, rj), ksb = m.ks_bar_of(ri, rj);
  bp.kn_a = knb * bp.area;
  bp.ks_a = ksb * bp.area;
  bp.ks_j = ksb * bp.polar;
  bp.kn_i = knb * bp.inertia;
  bp.sigma_c = m.tensile_strength;
  bp.cohesion = m.cohesion;
  bp.tan_phi = std::tan(m.friction_angle);
  bp.beta = m.moment_factor;
  bp.yield_t = m.yield_tension * bp.area;
  bp.yield_c = m.yield_compression * bp.area;
  bp.yield_s = m.yield_shear * bp.area;
  bp.h_n = m.hardening * bp.kn_a / (1.0 - m.hardening);
  bp.h_s = m.hardening * bp.ks_a / (1.0 - m.hardening);
  bp.ductility_length = m.ductility * (ri + rj);
  return bp;
}

ContactStats contact_forces_scalar(const ParticleView& p, const PairView& pairs, const ItemOut& out,
                                   const ContactTables& t, double lx, double ly, double dt) {
  ContactStats stats;
  for (std::size_t k = 0; k < pairs.i.size(); ++k) {
    const std::uint32_t i = pairs.i[k], j = pairs.j[k];
    const std::uint32_t mi = p.material[i], mj = p.material[j];
    const std::size_t mij = mi * t.n_mat + mj;
    ContactInput<double> in;
    in.dx = {p.x[j] + pairs.sx[k] * lx - p.x[i], p.y[j] + pairs.sy[k] * ly - p.y[i],
             p.z[j] - p.z[i]};
    in.ri = p.radius[i];
    in.rj = p.radius[j];
    in.vi = {p.vx[i], p.vy[i], p.vz[i]};
    in.vj = {p.vx[j], p.vy[j], p.vz[j]};
    in.wi = {p.wx[i], p.wy[i], p.wz[i]};
    in.wj = {p.wx[j], p.wy[j], p.wz[j]};
    in.kn = core::series(t.kn_const[mi] + t.kn_per_r[mi] * in.ri,
                         t.kn_const[mj] + t.kn_per_r[mj] * in.rj);
    in.ks = core::series(t.ks_const[mi] + t.ks_per_r[mi] * in.ri,
                         t.ks_const[mj] + t.ks_per_r[mj] * in.rj);
    in.mu = t.friction[mij];
    const double rmin = std::min(in.ri, in.rj);
    in.fy = t.yield_stress[mij] * std::numbers::pi * rmin * rmin;
    const double eta = t.hardening[mij];
    in.h = eta * in.kn / (1.0 - eta);
    in.dt = dt;
    const ContactHistory<double> old{
        {pairs.fs_x[k], pairs.fs_y[k], pairs.fs_z[k]}, pairs.u_p[k], pairs.active[k] != 0};
    const ContactOutput<double> r = contact_law(in, old);
    pairs.fs_x[k] = r.hist.fs.x;
    pairs.fs_y[k] = r.hist.fs.y;
    pairs.fs_z[k] = r.hist.fs.z;
    pairs.u_p[k] = r.hist.up;
    pairs.active[k] = r.hist.active;
    store(out, k, r.f, r.ti, r.tj);
    stats.slip_work += r.slip_work;
    stats.plastic_work += r.plastic_work;
    stats.in_contact += r.hist.active;
    stats.sliding += r.slipped;
  }
  return stats;
}

BondStats bond_forces_scalar(const ParticleView& p, const BondView& b, const ItemOut& out,
                             std::span<const core::BondModel> models, double lx, double ly,
                             double dt) {
  BondStats stats;
  for (std::size_t k = 0; k < b.i.size(); ++k) {
    const std::uint32_t i = b.i[k], j = b.j[k];
    BondInput<double> in;
    in.dx = {p.x[j] + b.sx[k] * lx - p.x[i], p.y[j] + b.sy[k] * ly - p.y[i], p.z[j] - p.z[i]};
    in.ri = p.radius[i];
    in.rj = p.radius[j];
    in.vi = {p.vx[i], p.vy[i], p.vz[i]};
    in.vj = {p.vx[j], p.vy[j], p.vz[j]};
    in.wi = {p.wx[i], p.wy[i], p.wz[i]};
    in.wj = {p.wx[j], p.wy[j], p.wz[j]};
    in.dt = dt;
    const BondParams<double> bp = bond_params(models[b.model[k]], b.rbar[k], in.ri, in.rj);
    const BondState<double> old{b.n_force[k],  {b.s_x[k], b.s_y[k], b.s_z[k]},
                                b.t_moment[k], {b.b_x[k], b.b_y[k], b.b_z[k]},
                                b.up_n[k],     b.up_s[k]};
    const BondOutput<double> r = bond_law(in, bp, old);
    stats.plastic_work += r.plastic_work;
    b.broken[k] = static_cast<std::uint8_t>(r.broken);
    if (r.broken != BondBreak::none) {
      ++stats.broken;
      store(out, k, {0, 0, 0}, {0, 0, 0}, {0, 0, 0});
      continue;
    }
    b.n_force[k] = r.state.n;
    b.s_x[k] = r.state.s.x;
    b.s_y[k] = r.state.s.y;
    b.s_z[k] = r.state.s.z;
    b.t_moment[k] = r.state.t;
    b.b_x[k] = r.state.b.x;
    b.b_y[k] = r.state.b.y;
    b.b_z[k] = r.state.b.z;
    b.up_n[k] = r.state.up_n;
    b.up_s[k] = r.state.up_s;
    store(out, k, r.f, r.mi, r.mj);
  }
  return stats;
}

void gather_scalar(std::span<const std::uint32_t> start, std::span<const std::uint32_t> entry,
                   const ItemOut& items, mspan fx, mspan fy, mspan fz, mspan tx, mspan ty,
                   mspan tz) {
  const std::size_t n = start.size() - 1;
  for (std::size_t q = 0; q < n; ++q) {
    double f0 = 0, f1 = 0, f2 = 0, t0 = 0, t1 = 0, t2 = 0;
    for (std::uint32_t e = start[q]; e < start[q + 1]; ++e) {
      const std::uint32_t code = entry[e], k = code >> 1;
      if (code & 1u) {
        f0 += items.fx[k];
        f1 += items.fy[k];
        f2 += items.fz[k];
        t0 += items.tjx[k];
        t1 += items.tjy[k];
        t2 += items.tjz[k];
      } else {
        f0 -= items.fx[k];
        f1 -= items.fy[k];
        f2 -= items.fz[k];
        t0 += items.tix[k];
        t1 += items.tiy[k];
        t2 += items.tiz[k];
      }
    }
    fx[q] += f0;
    fy[q] += f1;
    fz[q] += f2;
    tx[q] += t0;
    ty[q] += t1;
    tz[q] += t2;
  }
}

}  // namespace fracdem::kernels
