#include "core/step/system.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>
#include <numbers>
#include <set>
#include <stdexcept>

#include "core/measure/measure.hpp"
#include "core/step/force_blocks.hpp"
#include "core/step/parallel.hpp"
#include "core/step/yield_flag.hpp"
#include "kernels/forces_scalar.hpp"
#include "kernels/integrate_scalar.hpp"

namespace fracdem::core {

namespace {

constexpr std::uint32_t k_not_free = k_fixed | k_prescribed_velocity | k_padding;

// Over the padded columns: the SIMD kick, damping and drift run whole batches, and padding
// entries are flagged inert. A column that is not stored (spin and torque without rotation)
// gives an empty span.
kernels::DynamicsView dynamics_view(ParticleStore& p) {
  const std::size_t n = p.padded_size();
  auto m = [n](AlignedVector<double>& v) { return kernels::mspan(v.data(), v.empty() ? 0 : n); };
  auto c = [n](const AlignedVector<double>& v) {
    return kernels::cspan(v.data(), v.empty() ? 0 : n);
  };
  return {m(p.vx),
          m(p.vy),
          m(p.vz),
          m(p.wx),
          m(p.wy),
          m(p.wz),
          m(p.fx),
          m(p.fy),
          m(p.fz),
          m(p.tx),
          m(p.ty),
          m(p.tz),
          c(p.inv_mass),
          c(p.inv_inertia),
          std::span<const std::uint32_t>(p.flags.data(), n),
          std::span<const std::uint32_t>(p.material.data(), n)};
}

struct PairSprings {
  double kn, ks;
};

PairSprings pair_springs(const System& s, std::uint32_t i, std::uint32_t j) {
  const auto& p = s.particles;
  const std::uint32_t mi = p.material[i], mj = p.material[j];
  return {series(s.kn_const[mi] + s.kn_per_r[mi] * p.radius[i],
                 s.kn_const[mj] + s.kn_per_r[mj] * p.radius[j]),
          series(s.ks_const[mi] + s.ks_per_r[mi] * p.radius[i],
                 s.ks_const[mj] + s.ks_per_r[mj] * p.radius[j])};
}

// Vector from i to the image of j.
std::array<double, 3> separation(const System& s, std::uint32_t i, std::uint32_t j, int sx,
                                 int sy) {
  const auto& p = s.particles;
  return {p.x[j] + sx * s.domain.length(0) - p.x[i], p.y[j] + sy * s.domain.length(1) - p.y[i],
          p.z[j] - p.z[i]};
}

double bond_energy(const kernels::BondParams<double>& bp, double n, double sx, double sy, double sz,
                   double t, double bx, double by, double bz) {
  double e = 0.0;
  if (bp.kn_a > 0) e += 0.5 * n * n / bp.kn_a;
  if (bp.ks_a > 0) e += 0.5 * (sx * sx + sy * sy + sz * sz) / bp.ks_a;
  if (bp.ks_j > 0) e += 0.5 * t * t / bp.ks_j;
  if (bp.kn_i > 0) e += 0.5 * (bx * bx + by * by + bz * bz) / bp.kn_i;
  return e;
}

}  // namespace

kernels::ParticleView particle_view(const ParticleStore& p) {
  const std::size_t n = p.size();
  auto c = [n](const AlignedVector<double>& v) {
    return kernels::cspan(v.data(), v.empty() ? 0 : n);
  };
  return {c(p.x),
          c(p.y),
          c(p.z),
          c(p.vx),
          c(p.vy),
          c(p.vz),
          c(p.wx),
          c(p.wy),
          c(p.wz),
          c(p.radius),
          std::span<const std::uint32_t>(p.material.data(), n)};
}

void System::prepare() {
  materials.finalize();
  shale_ = shale_materials(materials);
  any_shale_ = std::any_of(shale_.begin(), shale_.end(), [](std::uint8_t v) { return v != 0; });
  const std::size_t nm = materials.n;
  kn_const.assign(nm, 0);
  kn_per_r.assign(nm, 0);
  ks_const.assign(nm, 0);
  ks_per_r.assign(nm, 0);
  damping.assign(nm, 0);
  for (std::size_t m = 0; m < nm; ++m) {
    const Material& mat = materials.materials[m];
    if (mat.youngs_modulus > 0) {
      kn_per_r[m] = 2.0 * mat.youngs_modulus;
      ks_per_r[m] = 2.0 * mat.youngs_modulus / mat.stiffness_ratio;
    } else {
      kn_const[m] = mat.kn;
      ks_const[m] = mat.ks;
    }
    damping[m] = mat.damping;
  }
  for (std::size_t k = 0; k < particles.size(); ++k)
    if (particles.material[k] >= nm)
      throw std::invalid_argument("particle " + std::to_string(particles.id[k]) +
                                  " names material " + std::to_string(particles.material[k]) +
                                  ", but only " + std::to_string(nm) + " exist");
  for (auto& w : walls) {
    const double len = std::sqrt(w.normal[0] * w.normal[0] + w.normal[1] * w.normal[1] +
                                 w.normal[2] * w.normal[2]);
    if (!(len > 0)) throw std::invalid_argument("wall '" + w.name + "' has a zero normal");
    for (auto& c : w.normal) c /= len;
  }
  select_kernels();
  neighbors.invalidate();
  rebuild_neighbors();
  // The first forces belong to the initial positions: nothing has moved yet, so the incremental
  // laws (bond N, S, T, B; contact and wall shear) must not add an increment v dt. Otherwise a
  // bond with a prescribed velocity leads its displacement by one step for the whole run.
  const double dt_run = dt;
  dt = 0.0;
  compute_forces();
  dt = dt_run;
  for (auto* c : {&dfx, &dfy, &dfz}) c->assign(particles.padded_size(), 0.0);
  for (auto* c : {&dtx, &dty, &dtz})
    if (particles.rotation()) c->assign(particles.padded_size(), 0.0);
  damp_all();
  has_prescribed_ = std::any_of(particles.flags.begin(), particles.flags.begin() + particles.size(),
                                [](std::uint32_t f) { return (f & k_prescribed_velocity) != 0; });
  prepared_ = true;
}

void System::select_kernels() {
  std::string request = kernel_request;
  if (request.empty()) {
    const char* env = std::getenv("FRACDEM_KERNEL");
    request = env ? env : "auto";
  }
  kernel_set =
      kernels::select_kernels(scene_features(*this), kernels::parse_isa(request), precision);
  bond_tables = kernels::BondTableStore(materials.bond_models);
  // Without friction the kernels store no shear history: the law's values are then 0, which
  // the columns must hold. Without plasticity no plastic state is stored at all.
  if (!kernel_set.features.friction)
    for (auto* c : {&pairs.fs_x, &pairs.fs_y, &pairs.fs_z}) c->fill(0.0);
  fit_columns();
}

void System::fit_columns() {
  // No shear history without friction, no plastic state without plasticity. Switched on (a
  // stage turns friction on), a column starts at zero, the value the law would have left in it.
  pairs.set_friction(kernel_set.features.friction || keep_shear_history);
  pairs.set_plastic(kernel_set.features.contact_plasticity);
  bonds.set_plastic(kernel_set.features.bond_plasticity);
  // Without rotation no spin, torque or rotational damping is stored. Switched on (a stage
  // turns friction on), the columns start at zero: what they held, since nothing wrote them.
  const bool rotation = kernel_set.features.rotation;
  particles.set_rotation(rotation);
  for (auto* c : {&dtx, &dty, &dtz}) {
    if (!rotation)
      AlignedVector<double>().swap(*c);
    else if (!dfx.empty())  // sized like dfx once prepare() has made the scratch
      c->resize(dfx.size(), 0.0);
  }
  // The float kernels keep the contact history and bond state in float (DESIGN §6); their
  // values are floats already, so switching a restored double column loses nothing.
  const bool single = kernel_set.precision == kernels::Precision::f32;
  pairs.set_single(single);
  bonds.set_single(single);
  // Each column holds what it stores and no more: one push_back per particle (bond) while a
  // scene is assembled leaves up to twice that (50-80 B per particle at 10k-100k particles).
  const auto exact = [](auto& c) { c.shrink_to_fit(); };
  particles.for_each_column(exact, exact);
  bonds.for_each_column(exact, exact, exact);
}

bool System::walls_need_rebuild() const {
  const double limit = 0.25 * neighbors.settings().skin * neighbors.settings().skin;
  for (const auto& w : walls) {
    const auto& m = w.moved_since_build;
    if (m[0] * m[0] + m[1] * m[1] + m[2] * m[2] > limit) return true;
  }
  return false;
}

void check_stability(const ParticleStore& p, const Domain& d, std::uint64_t step) {
  const bool spins = p.rotation();
  for (std::size_t k = 0; k < p.size(); ++k) {
    const double c[3] = {p.x[k], p.y[k], p.z[k]};
    const double v[3] = {p.vx[k], p.vy[k], p.vz[k]};
    bool finite = true;
    for (double q : c) finite = finite && std::isfinite(q);
    for (double q : v) finite = finite && std::isfinite(q);
    if (spins)
      for (double q : {p.wx[k], p.wy[k], p.wz[k]}) finite = finite && std::isfinite(q);
    const char* what = finite ? nullptr : "a non-finite position or velocity";
    for (int a = 0; a < 3 && !what; ++a)
      // Along a periodic axis too: coordinates are wrapped at every rebuild, so one a box
      // length out has jumped that far in a few steps (and would overflow the wrap's count).
      if (c[a] < d.lo[a] - d.length(a) || c[a] > d.hi[a] + d.length(a)) what = "left the domain";
    if (!what) continue;
    throw InstabilityError("step " + std::to_string(step) + ": particle id " +
                           std::to_string(p.id[k]) + " has " + what +
                           "; the run is unstable: lower the time-step safety factor "
                           "([simulation] safety) or check stiffness and loading rates");
  }
}

void System::rebuild_neighbors() {
  check_stability(particles, domain, step);
  neighbors.rebuild(particles, domain, pairs, &bonds);
  rebuild_wall_contacts(walls, particles, neighbors.settings().skin);
  index_of_id_.assign(particles.next_id(), 0xffffffffu);
  for (std::size_t k = 0; k < particles.size(); ++k)
    index_of_id_[particles.id[k]] = static_cast<std::uint32_t>(k);
}

std::uint32_t System::load_index(ParticleId id) const {
  if (id >= index_of_id_.size() || index_of_id_[id] == 0xffffffffu)
    throw std::invalid_argument("external load names particle id " + std::to_string(id) +
                                ", which does not exist");
  return index_of_id_[id];
}

void System::compute_forces() {
  ParticleStore& p = particles;
  const std::size_t n = p.size();
  const kernels::ParticleView pv = particle_view(p);
  const double lx = domain.length(0), ly = domain.length(1);
  const kernels::ContactTables tables = contact_tables();
  // The unbonded pairs; the bond kernel runs the bonded pairs' contacts (PairList::carried).
  if (pairs.carried != bonds.size())
    throw std::logic_error("the pair list carries " + std::to_string(pairs.carried) +
                           " bonded pairs for " + std::to_string(bonds.size()) +
                           " bonds: rebuild the neighbours after changing the bonds");
  const std::size_t n_free = pairs.free_count();
  const kernels::PairView pairs_view = pairs.view(0, n_free);
  const auto contact = kernel_set.contact;
  kernels::ContactStats cs;
  const auto add_contact_stats = [&cs](const kernels::ContactStats& b) {
    cs.slip_work += b.slip_work;
    cs.plastic_work += b.plastic_work;
    cs.force_sum += b.force_sum;
    cs.in_contact += b.in_contact;
    cs.sliding += b.sliding;
  };
  // The contact pass zeroes each block's particles first (no separate pass); bonds, walls and
  // loads then add to the totals.
  const kernels::ParticleForces forces{p.fx, p.fy, p.fz, p.tx, p.ty, p.tz};
  for (const auto& b : run_force_blocks<kernels::ContactStats>(
           n, force_block, pairs_view.i, pairs_view.j, true, forces, true,
           kernel_set.features.friction, deferred_,
           [&](const kernels::ForceSink&sink, std::size_t begin, std::size_t end) {
             return contact(pv, pairs_view, sink, tables, lx, ly, dt, begin, end);
           }))
    add_contact_stats(b);

  counters.bonds_broken_step = 0;
  kernels::BondStats bs;
  if (bonds.size() > 0) {
    if (!p.rotation())  // scene_features asks for rotation where there are bonds
      throw std::logic_error("bonds without the rotation columns: call select_kernels()");
    bond_broken.resize(bonds.size());  // the bond kernel writes every entry
    const kernels::BondView bv = bonds.view(bond_broken);
    const kernels::PairView carried = pairs.view(n_free, bonds.size());
    const kernels::BondTables bt = bond_tables.view();
    const auto bond = kernel_set.bond;
    for (const auto& b : run_force_blocks<kernels::BondStats>(
             n, force_block, bonds.i, bonds.j, false, forces, false, true, deferred_,
             [&](const kernels::ForceSink&sink, std::size_t begin, std::size_t end) {
               return bond(pv, bv, carried, sink, bt, tables, lx, ly, dt, begin, end);
             })) {
      bs.plastic_work += b.plastic_work;
      bs.force_sum += b.force_sum;
      bs.broken += b.broken;
      add_contact_stats(b.contact);
    }
  }
  counters.contacts = cs.in_contact;
  counters.sliding = cs.sliding;
  force_sums = {cs.force_sum, 0.0, cs.in_contact, 0};
  energy.friction += cs.slip_work;
  energy.plastic += cs.plastic_work;
  const bool mark = track_plastic_zone && any_shale_;
  if (mark && kernel_set.features.contact_plasticity) mark_yielded_contacts(p, pairs, shale_);

  if (bonds.size() > 0) {
    energy.plastic += bs.plastic_work;
    force_sums.bond = bs.force_sum;
    force_sums.bonds = bonds.size() - bs.broken;
    if (mark && (kernel_set.features.bond_plasticity || bs.broken > 0))
      mark_yielded_bonds(p, bonds,
                         bs.broken > 0 ? std::span<const std::uint8_t>(bond_broken)
                                       : std::span<const std::uint8_t>(),
                         shale_);
    if (bs.broken > 0) {
      AlignedVector<std::uint8_t> keep(bonds.size());
      for (std::size_t k = 0; k < bonds.size(); ++k) {
        keep[k] = bond_broken[k] == 0;
        if (keep[k]) continue;
        const std::uint32_t i = bonds.i[k], j = bonds.j[k];
        const auto dx = separation(*this, i, j, bonds.sx[k], bonds.sy[k]);
        const double d = std::sqrt(dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2]);
        const double li = p.radius[i] - 0.5 * (p.radius[i] + p.radius[j] - d);
        Crack c{time + dt,
                {p.x[i] + li * dx[0] / d, p.y[i] + li * dx[1] / d, p.z[i] + li * dx[2] / d},
                static_cast<CrackMode>(bond_broken[k]),
                bonds.id_i[k],
                bonds.id_j[k]};
        cracks.push_back(c);
        const auto bp = kernels::bond_params(materials.bond_models[bonds.model[k]], bonds.rbar[k],
                                             p.radius[i], p.radius[j]);
        // The columns still hold the state of the step before (energy E_n-1); the law evaluated
        // again gives the state that broke (E_n) and this step's plastic work W_p. The particles
        // felt the bond for the first half-kick only, about half of the step's work on it, so
        // its loss is E_n-1 + (E_n - E_n-1 + W_p)/2: released ½(E_n-1 + E_n), plastic ½W_p
        // (the kernel leaves a breaking bond's W_p out of its sum).
        const kernels::BondState<double> old{bonds.n_force[k],
                                             {bonds.s_x[k], bonds.s_y[k], bonds.s_z[k]},
                                             bonds.t_moment[k],
                                             {bonds.b_x[k], bonds.b_y[k], bonds.b_z[k]},
                                             bonds.plastic ? bonds.up_n[k] : 0.0,
                                             bonds.plastic ? bonds.up_s[k] : 0.0,
                                             bonds.plastic ? bonds.up_acc[k] : 0.0};
        kernels::BondInput<double> in;
        in.dx = {dx[0], dx[1], dx[2]};
        in.ri = p.radius[i];
        in.rj = p.radius[j];
        in.vi = {p.vx[i], p.vy[i], p.vz[i]};
        in.vj = {p.vx[j], p.vy[j], p.vz[j]};
        in.wi = {p.wx[i], p.wy[i], p.wz[i]};
        in.wj = {p.wx[j], p.wy[j], p.wz[j]};
        in.dt = dt;
        const kernels::BondOutput<double> r = kernels::bond_law(in, bp, old);
        const auto& st = r.state;
        const double e_old =
            bond_energy(bp, old.n, old.s.x, old.s.y, old.s.z, old.t, old.b.x, old.b.y, old.b.z);
        const double e_new =
            bond_energy(bp, st.n, st.s.x, st.s.y, st.s.z, st.t, st.b.x, st.b.y, st.b.z);
        energy.bond_break += 0.5 * (e_old + e_new);
        energy.plastic += 0.5 * r.plastic_work;
      }
      bonds.compact(keep);
      release_bonded(pairs, keep);  // their contacts join the contact pass's pairs
      bonds_broken += bs.broken;
      counters.bonds_broken_step = bs.broken;
    }
  }

  if (!walls.empty()) {
    const WallStats ws = wall_forces(walls, p, materials, dt);
    energy.friction += ws.slip_work;
    energy.work_walls += ws.work;
  }

  for (const ExternalLoad& l : loads) {
    const std::uint32_t k = load_index(l.id);
    p.fx[k] += l.force[0];
    p.fy[k] += l.force[1];
    p.fz[k] += l.force[2];
    if (!p.rotation()) {
      if (l.moment[0] != 0 || l.moment[1] != 0 || l.moment[2] != 0)
        throw std::logic_error(
            "an external moment without the rotation columns: call "
            "select_kernels() after adding it");
      continue;
    }
    p.tx[k] += l.moment[0];
    p.ty[k] += l.moment[1];
    p.tz[k] += l.moment[2];
  }
}

std::uint64_t System::advance(std::uint64_t steps, const std::function<bool(const System&)>& stop) {
  if (!prepared_) throw std::logic_error("System::prepare() must run before advance()");
  if (steps == 0) return 0;
  ParticleStore& p = particles;
  const double h = 0.5 * dt;

  auto boundary_work = [&]() {
    // Prescribed-velocity particles push the rest with -F: work -F . v over the half step.
    double w = 0.0;
    if (!has_prescribed_) return w;  // most scenes have none: skip the serial scan
    const bool spins = p.rotation();
    for (std::size_t k = 0; k < p.size(); ++k)
      if ((p.flags[k] & (k_prescribed_velocity | k_fixed)) == k_prescribed_velocity) {
        if (spins)
          w -= h * (p.fx[k] * p.vx[k] + p.fy[k] * p.vy[k] + p.fz[k] * p.vz[k] + p.tx[k] * p.wx[k] +
                    p.ty[k] * p.wy[k] + p.tz[k] * p.wz[k]);
        else
          w -= h * (p.fx[k] * p.vx[k] + p.fy[k] * p.vy[k] + p.fz[k] * p.vz[k]);
      }
    return w;
  };
  // The drift and its neighbour-skin test (none when the list is stale: it is rebuilt anyway).
  bool stale = false;
  auto drift_view = [&]() {
    stale = neighbors.stale(p);
    const std::size_t n_test = stale ? 0 : p.size();
    return kernels::DriftView{p.x,
                              p.y,
                              p.z,
                              kernels::cspan(neighbors.built_x().data(), n_test),
                              kernels::cspan(neighbors.built_y().data(), n_test),
                              kernels::cspan(neighbors.built_z().data(), n_test),
                              dt,
                              neighbors.rebuild_distance2(),
                              n_test};
  };

  // Half-kick, drift and the neighbour-skin test in one pass over the particles; between two
  // steps of this call the end of one and the start of the next share one pass (the kicks
  // of a prescribed particle leave its velocity alone, so the boundary work of the end, read
  // after the next start's kick, is unchanged).
  kernels::KickWork w1 = kick_drift_all(h, drift_view());
  for (std::uint64_t k = 0; k < steps; ++k) {
    if (track_energy) {
      energy.work_boundary += boundary_work();
      // A constant load does work F . dx over the drift, dx = dt v with the half-step v.
      for (const ExternalLoad& l : loads) {
        const std::uint32_t q = load_index(l.id);
        if (p.flags[q] & k_fixed) continue;
        if (p.rotation())
          energy.work_boundary +=
              dt * (l.force[0] * p.vx[q] + l.force[1] * p.vy[q] + l.force[2] * p.vz[q] +
                    l.moment[0] * p.wx[q] + l.moment[1] * p.wy[q] + l.moment[2] * p.wz[q]);
        else  // no moment: compute_forces refuses one without the rotation columns
          energy.work_boundary +=
              dt * (l.force[0] * p.vx[q] + l.force[1] * p.vy[q] + l.force[2] * p.vz[q]);
      }
    }
    move_walls(walls, dt);
    if (stale || w1.moved > 0 || walls_need_rebuild()) rebuild_neighbors();
    compute_forces();
    // Nothing below reads time or step: the stop test sees those of the step's end.
    time += dt;
    ++step;
    const bool last = k + 1 == steps || (stop && stop(*this));
    kernels::KickWork w2, next;
    if (!last) {
      const kernels::FusedWork fw = fused_all(h, drift_view());
      w2 = fw.end;
      next = fw.start;
    } else {
      w2 = damp_kick_all(h);
    }
    if (track_energy) {
      energy.work_boundary += boundary_work();
      energy.work_gravity += w1.gravity + w2.gravity;
      energy.damping += w1.damping + w2.damping;
    }
    if (last) return k + 1;
    w1 = next;
  }
  return steps;
}

void System::damp_all() {
  // A scene without local damping pays nothing for it (the damping columns stay zero).
  if (!has_damping()) return;
  const kernels::DynamicsView s = dynamics_view(particles);
  const kernels::DampingView d{dfx, dfy, dfz, dtx, dty, dtz};
  const kernels::DampFn damp = kernel_set.damp;
  const double g[3] = {gravity[0], gravity[1], gravity[2]};
  for_blocks(particles.padded_size(),
             [&](std::size_t begin, std::size_t end) { damp(s, damping, g, d, begin, end); });
}

// One integration pass over the padded particle blocks: `pass(view, damping, g, begin, end)`
// per block; returns the blocks' work summed in block order.
template <class Pass>
kernels::KickWork System::integration_pass(Pass&& pass) {
  const kernels::DynamicsView s = dynamics_view(particles);
  const kernels::DampingView d{dfx, dfy, dfz, dtx, dty, dtz};
  const double g[3] = {gravity[0], gravity[1], gravity[2]};
  kernels::KickWork w;
  for (const auto& b : map_blocks<kernels::KickWork>(
           particles.padded_size(),
           [&](std::size_t begin, std::size_t end) { return pass(s, d, g, begin, end); })) {
    w.gravity += b.gravity;
    w.damping += b.damping;
    w.moved += b.moved;
  }
  return w;
}

bool System::has_damping() const {
  return std::any_of(damping.begin(), damping.end(), [](double a) { return a > 0.0; });
}

kernels::KickWork System::kick_drift_all(double h, const kernels::DriftView& dv) {
  const kernels::KickDriftFn fn = kernel_set.kick_drift;
  return integration_pass([&](const auto& s, const auto& d, const double* g, auto b, auto e) {
    return fn(s, h, g, d, track_energy, dv, b, e);
  });
}

kernels::KickWork System::damp_kick_all(double h) {
  // A scene without local damping pays nothing for it (the damping columns stay zero).
  if (!has_damping()) return kick_all(h);
  const kernels::DampKickFn fn = kernel_set.damp_kick;
  return integration_pass([&](const auto& s, const auto& d, const double* g, auto b, auto e) {
    return fn(s, damping, g, d, h, track_energy, b, e);
  });
}

kernels::FusedWork System::fused_all(double h, const kernels::DriftView& dv) {
  const kernels::FusedFn fn = kernel_set.fused;
  const bool damp = has_damping();
  const kernels::DynamicsView s = dynamics_view(particles);
  const kernels::DampingView d{dfx, dfy, dfz, dtx, dty, dtz};
  const double g[3] = {gravity[0], gravity[1], gravity[2]};
  kernels::FusedWork w;
  for (const auto& b : map_blocks<kernels::FusedWork>(
           particles.padded_size(), [&](std::size_t begin, std::size_t end) {
             return fn(s, damping, damp, g, d, h, track_energy, dv, begin, end);
           })) {
    for (auto [to, from] : {std::pair{&w.end, &b.end}, std::pair{&w.start, &b.start}}) {
      to->gravity += from->gravity;
      to->damping += from->damping;
      to->moved += from->moved;
    }
  }
  return w;
}

kernels::KickWork System::kick_all(double h) {
  const kernels::KickFn fn = kernel_set.kick;
  return integration_pass([&](const auto& s, const auto& d, const double* g, auto b, auto e) {
    return fn(s, h, g, d, track_energy, b, e);
  });
}

kernels::SceneFeatures scene_features(const System& s) {
  kernels::SceneFeatures f{false, false, false, s.domain.periodic_x || s.domain.periodic_y, false};
  for (const auto& m : s.materials.materials) {
    f.friction = f.friction || m.friction > 0;
    f.contact_plasticity = f.contact_plasticity || m.yield_stress < k_inf;
  }
  for (const auto& b : s.materials.bond_models)
    f.bond_plasticity = f.bond_plasticity || b.yield_tension < k_inf ||
                        b.yield_compression < k_inf || b.yield_shear < k_inf || b.ductility < k_inf;
  // Every writer of a torque or a spin (DESIGN §3): the contact and wall shear force (a wall's
  // friction is the smaller of its own and the grain's, so grain friction covers it), the bond
  // moments and shear, an external moment, and a spin already there (an initial or prescribed
  // angular velocity; damping only removes what a torque made).
  const ParticleStore& p = s.particles;
  auto nonzero = [](const std::array<double, 3>& v) { return v[0] != 0 || v[1] != 0 || v[2] != 0; };
  f.rotation = s.keep_rotation || f.friction || s.bonds.size() > 0 ||
               std::any_of(s.loads.begin(), s.loads.end(),
                           [&](const ExternalLoad& l) { return nonzero(l.moment); });
  if (!f.rotation && p.rotation())
    for (std::size_t k = 0; k < p.size() && !f.rotation; ++k)
      f.rotation = p.wx[k] != 0 || p.wy[k] != 0 || p.wz[k] != 0;
  return f;
}

std::size_t System::column_bytes() const {
  std::size_t bytes = 0;
  auto add = [&](const auto& v) { bytes += v.capacity() * sizeof(v[0]); };
  particles.for_each_column(add, add);
  bonds.for_each_column(add, add, add);
  for (const auto* v : {&pairs.i, &pairs.j}) add(*v);
  for (const auto* v : {&pairs.sx, &pairs.sy}) add(*v);
  for (const auto* v : {&pairs.fs_x, &pairs.fs_y, &pairs.fs_z, &pairs.u_p}) bytes += v->bytes();
  add(pairs.active);
  for (const auto* v : {&dfx, &dfy, &dfz, &dtx, &dty, &dtz}) add(*v);
  return bytes;
}

void System::update_energy() {
  const ParticleStore& p = particles;
  energy.kinetic = kinetic_energy(*this);
  double ec = 0.0;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    if (!pairs.active[k]) continue;
    const std::uint32_t i = pairs.i[k], j = pairs.j[k];
    const auto dx = separation(*this, i, j, pairs.sx[k], pairs.sy[k]);
    const double un =
        p.radius[i] + p.radius[j] - std::sqrt(dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2]);
    const PairSprings k_ij = pair_springs(*this, i, j);
    const double fn = std::max(0.0, k_ij.kn * (un - pairs.plastic_overlap(k)));
    ec += 0.5 * fn * fn / k_ij.kn;
    const double fs2 = pairs.shear_force2(k);
    if (k_ij.ks > 0) ec += 0.5 * fs2 / k_ij.ks;
  }
  energy.elastic_contact = ec;
  double eb = 0.0;
  for (std::size_t k = 0; k < bonds.size(); ++k) {
    const auto bp = kernels::bond_params(materials.bond_models[bonds.model[k]], bonds.rbar[k],
                                         p.radius[bonds.i[k]], p.radius[bonds.j[k]]);
    eb += bond_energy(bp, bonds.n_force[k], bonds.s_x[k], bonds.s_y[k], bonds.s_z[k],
                      bonds.t_moment[k], bonds.b_x[k], bonds.b_y[k], bonds.b_z[k]);
  }
  energy.elastic_bond = eb;
  double ew = 0.0;
  for (const auto& w : walls)
    for (std::size_t c = 0; c < w.idx.size(); ++c) {
      if (!w.active[c]) continue;
      const std::uint32_t k = w.idx[c];
      const Material& mat = materials.materials[p.material[k]];
      const double r = p.radius[k];
      const double un = r - w.distance(p.x[k], p.y[k], p.z[k]);
      const double kn = series(w.kn, mat.kn_of(r)), ks = series(w.ks, mat.ks_of(r));
      const double fn = std::max(0.0, kn * un);
      ew += 0.5 * fn * fn / kn;
      if (ks > 0)
        ew += 0.5 * (w.fs_x[c] * w.fs_x[c] + w.fs_y[c] * w.fs_y[c] + w.fs_z[c] * w.fs_z[c]) / ks;
    }
  energy.elastic_wall = ew;
}

std::size_t install_bonds(System& s) {
  s.materials.finalize();
  if (s.materials.bond_models.empty()) return 0;
  ParticleStore& p = s.particles;
  double gtol = 0.0;
  for (const auto& b : s.materials.bond_models) gtol = std::max(gtol, b.gap_tolerance);
  for (std::size_t k = 0; k < p.size(); ++k) {
    s.domain.wrap(0, p.x[k]);
    s.domain.wrap(1, p.y[k]);
  }
  const double reach = gtol * max_radius(p);
  CellGrid grid = make_cell_grid(p, s.domain, 2.0 * max_radius(p) + reach);
  bin_particles(p, grid);
  PairList cand;
  find_pairs(p, s.domain, grid, reach * (1.0 + 1e-12), cand);
  std::set<std::uint64_t> existing;
  for (std::size_t k = 0; k < s.bonds.size(); ++k)
    existing.insert(pair_key(s.bonds.id_i[k], s.bonds.id_j[k]));
  std::size_t added = 0;
  for (std::size_t k = 0; k < cand.size(); ++k) {
    const std::uint32_t i = cand.i[k], j = cand.j[k];
    const std::int32_t model =
        s.materials.bond_model[s.materials.pair(p.material[i], p.material[j])];
    if (model < 0 || existing.count(pair_key(p.id[i], p.id[j]))) continue;
    const BondModel& bm = s.materials.bond_models[model];
    const auto dx = separation(s, i, j, cand.sx[k], cand.sy[k]);
    const double gap =
        std::sqrt(dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2]) - p.radius[i] - p.radius[j];
    const double rmin = std::min(p.radius[i], p.radius[j]);
    if (gap > bm.gap_tolerance * rmin) continue;
    s.bonds.add(i, j, p, static_cast<std::uint32_t>(model), bm.radius_multiplier * rmin);
    ++added;
  }
  s.bonds.update_shifts(p, s.domain);
  s.neighbors.invalidate();
  if (s.prepared() && added > 0) s.select_kernels();  // bonds need the rotation columns
  return added;
}

namespace {

// The springs between two bodies (DESIGN §3.7): normal kn along n, shear ks across it acting at
// the contact point (lever arms from each centre), twisting kt about n and bending kb across it
// on the relative rotation. A contact has kt = kb = 0, a wall is a partner of infinite mass.
struct Springs {
  double kn = 0, ks = 0, kt = 0, kb = 0;
};

// σ² = λ_max(C^T C) of one body's side of a spring set: C maps the body's mass-scaled
// displacement (√m u, √I θ) to the spring-weighted relative displacement z (√kn n·s, √ks P_t s,
// √kt n·φ, √kb P_t φ), so that the pair's energy is |C_i y_i + C_j y_j|² / 2. Per tangential
// direction the shear (lever l) and the bending of the same rotation couple in a 2x2 block.
double side_norm2(const Springs& k, double inv_m, double inv_i, double lever) {
  const double a = k.ks * (inv_m + lever * lever * inv_i), c = k.kb * inv_i;
  const double b = lever * std::sqrt(k.ks * k.kb) * inv_i;
  const double shear_bend = 0.5 * (a + c) + std::sqrt(0.25 * (a - c) * (a - c) + b * b);
  return std::max({k.kn * inv_m, k.kt * inv_i, shear_bend});
}

}  // namespace

// Critical step of velocity Verlet, 2/√λ with λ ≥ ω_max² = λ_max(M^-1/2 K M^-1/2) (DESIGN §3.7).
// K is a sum of pair terms K_c = (C_i, C_j)^T (C_i, C_j), and by Cauchy–Schwarz with weight
// t = σ_j/σ_i, |C_i y_i + C_j y_j|² ≤ (σ_i² + σ_i σ_j)|y_i|² + (σ_j² + σ_i σ_j)|y_j|²; summed over
// the pairs, K ≤ diag(λ_i) in the mass-scaled metric, so ω_max² ≤ max_i λ_i with
//   λ_i = Σ_{c ∋ i} (σ_ci² + σ_ci σ_cj)
// over the bonds, the pair list (touching or within the skin: every partner that can touch before
// the next neighbour rebuild) and the wall contacts. For one pair of equal spheres it is exact.
// Until the next estimate a grain may also meet a partner it does not have yet: λ_i is at least
// its worst single contact with any grain or wall present (see below).
double critical_time_step(const System& s) {
  const ParticleStore& p = s.particles;
  const std::size_t n = p.size();
  std::vector<double> row(n, 0.0);
  auto inv_m = [&](std::uint32_t k) { return (p.flags[k] & k_not_free) ? 0.0 : p.inv_mass[k]; };
  auto inv_i = [&](std::uint32_t k) { return (p.flags[k] & k_not_free) ? 0.0 : p.inv_inertia[k]; };
  auto pair_term = [&](std::uint32_t i, std::uint32_t j, const Springs& k, double li, double lj) {
    const double si = std::sqrt(side_norm2(k, inv_m(i), inv_i(i), li));
    const double sj = std::sqrt(side_norm2(k, inv_m(j), inv_i(j), lj));
    row[i] += si * (si + sj);
    row[j] += sj * (si + sj);
  };
  std::set<std::uint64_t> bonded;
  for (std::size_t k = 0; k < s.bonds.size(); ++k) {
    const std::uint32_t i = s.bonds.i[k], j = s.bonds.j[k];
    const auto bp = kernels::bond_params(s.materials.bond_models[s.bonds.model[k]], s.bonds.rbar[k],
                                         p.radius[i], p.radius[j]);
    const PairSprings c = pair_springs(s, i, j);
    const auto dx = separation(s, i, j, s.bonds.sx[k], s.bonds.sy[k]);
    const double d = std::sqrt(dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2]);
    // Lever arms l = R - U_n/2 (DESIGN §2): a gapped bond's arms are longer than R. A bonded pair
    // may also touch (then the gap is 0): its contact springs act in parallel.
    const double half_gap = std::max(0.0, 0.5 * (d - p.radius[i] - p.radius[j]));
    pair_term(i, j, {bp.kn_a + c.kn, bp.ks_a + c.ks, bp.ks_j, bp.kn_i}, p.radius[i] + half_gap,
              p.radius[j] + half_gap);
    bonded.insert(pair_key(p.id[i], p.id[j]));
  }
  for (std::size_t k = 0; k < s.pairs.size(); ++k) {
    const std::uint32_t i = s.pairs.i[k], j = s.pairs.j[k];
    if (bonded.count(pair_key(p.id[i], p.id[j]))) continue;
    const PairSprings c = pair_springs(s, i, j);
    // Touching, the arms R - U_n/2 are at most R.
    pair_term(i, j, {c.kn, c.ks, 0, 0}, p.radius[i], p.radius[j]);
  }
  auto wall_springs = [&](const Wall& w, std::uint32_t k) {
    const Material& mat = s.materials.materials[p.material[k]];
    return Springs{series(w.kn, mat.kn_of(p.radius[k])), series(w.ks, mat.ks_of(p.radius[k])), 0,
                   0};
  };
  for (const auto& w : s.walls)
    for (std::uint32_t k : w.idx)
      row[k] += side_norm2(wall_springs(w, k), inv_m(k), inv_i(k), p.radius[k]);

  // The allowance for partners to come: a soft heavy shale grain touching a stiff light proppant
  // grain has a faster mode than either pair of equals. The partners are grouped by material and
  // radius (bins of ratio 2^(1/8)); a group stands for its stiffest member (largest radius: k_n,
  // k_s grow with R) with its lightest free mass and largest R²/I, so that its single-contact
  // term bounds that of each member, within the bin's few per cent.
  struct Group {
    double r = 0, inv_m = 0, r2_inv_i = 0;
    std::uint32_t material = 0;
  };
  std::map<std::pair<std::uint32_t, int>, Group> groups;
  for (std::uint32_t k = 0; k < n; ++k) {
    if (p.flags[k] & k_padding) continue;
    const int bin = static_cast<int>(std::floor(8.0 * std::log2(p.radius[k])));
    Group& g = groups[{p.material[k], bin}];
    g.material = p.material[k];
    g.r = std::max(g.r, p.radius[k]);
    g.inv_m = std::max(g.inv_m, inv_m(k));
    g.r2_inv_i = std::max(g.r2_inv_i, p.radius[k] * p.radius[k] * inv_i(k));
  }
  std::vector<Group> partners;
  for (const auto& entry : groups) partners.push_back(entry.second);
  double worst = 0.0;
  for (std::uint32_t k = 0; k < n; ++k) {
    worst = std::max(worst, row[k]);
    const double mk = inv_m(k), ik = inv_i(k), rk = p.radius[k];
    if (mk == 0.0 && ik == 0.0) continue;
    const Material& mat = s.materials.materials[p.material[k]];
    const double kn_k = mat.kn_of(rk), ks_k = mat.ks_of(rk);
    for (const Group& g : partners) {
      const Material& q = s.materials.materials[g.material];
      const Springs c{series(kn_k, q.kn_of(g.r)), series(ks_k, q.ks_of(g.r)), 0, 0};
      const double si = std::sqrt(side_norm2(c, mk, ik, rk));
      // The partner's side with lever R_j: ks (1/m + R²/I) and kn/m, each at its group maximum.
      const double sj = std::sqrt(std::max(c.kn * g.inv_m, c.ks * (g.inv_m + g.r2_inv_i)));
      worst = std::max(worst, si * (si + sj));
    }
    for (const auto& w : s.walls)
      worst = std::max(worst, side_norm2(wall_springs(w, k), mk, ik, rk));
  }
  if (!(worst > 0.0)) return k_inf;
  return 2.0 / std::sqrt(worst);
}

}  // namespace fracdem::core
