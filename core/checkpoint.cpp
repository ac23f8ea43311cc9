#include "core/checkpoint.hpp"

#include <algorithm>
#include <bit>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <system_error>

#include "core/h5_util.hpp"

namespace fracdem::io {

namespace {

constexpr const char* k_format = "fracdem checkpoint";
// 2: torque outputs interleaved by gather code (tx, ty, tz of length 2 n).
constexpr std::int64_t k_format_version = 2;

// Column lists written once for reading and writing; P is const for writing.
template <class P, class F>
void particle_columns(P& p, F&& f) {
  f("x", p.x), f("y", p.y), f("z", p.z);
  f("vx", p.vx), f("vy", p.vy), f("vz", p.vz);
  f("wx", p.wx), f("wy", p.wy), f("wz", p.wz);
  f("fx", p.fx), f("fy", p.fy), f("fz", p.fz);
  f("tx", p.tx), f("ty", p.ty), f("tz", p.tz);
  f("radius", p.radius), f("inv_mass", p.inv_mass), f("inv_inertia", p.inv_inertia);
  f("material", p.material), f("id", p.id), f("flags", p.flags);
}

template <class L, class F>
void pair_columns(L& c, F&& f) {
  f("i", c.i), f("j", c.j), f("sx", c.sx), f("sy", c.sy);
  f("fs_x", c.fs_x), f("fs_y", c.fs_y), f("fs_z", c.fs_z), f("u_p", c.u_p), f("active", c.active);
  f("csr_start", c.csr_start), f("csr_entry", c.csr_entry);
}

template <class B, class F>
void bond_columns(B& b, F&& f) {
  f("i", b.i), f("j", b.j), f("id_i", b.id_i), f("id_j", b.id_j), f("sx", b.sx), f("sy", b.sy);
  f("model", b.model), f("rbar", b.rbar), f("n_force", b.n_force);
  f("s_x", b.s_x), f("s_y", b.s_y), f("s_z", b.s_z), f("t_moment", b.t_moment);
  f("b_x", b.b_x), f("b_y", b.b_y), f("b_z", b.b_z), f("up_n", b.up_n), f("up_s", b.up_s);
  f("up_acc", b.up_acc);
  f("csr_start", b.csr_start), f("csr_entry", b.csr_entry);
}

template <class S, class F>
void scratch_columns(S& s, F&& f) {
  f("dfx", s.dfx), f("dfy", s.dfy), f("dfz", s.dfz), f("dtx", s.dtx), f("dty", s.dty),
      f("dtz", s.dtz);
}

// Per-item force outputs of the last step. The step loop recomputes them before use, but the
// stage runner's unbalanced-force ratio reads them between steps, so a resumed system keeps
// them too.
template <class I, class F>
void item_columns(I& o, F&& f) {
  f("fx", o.fx), f("fy", o.fy), f("fz", o.fz), f("tx", o.tx), f("ty", o.ty), f("tz", o.tz);
}

// The System's damping columns, read before the System is touched.
struct DampingScratch {
  core::AlignedVector<double> dfx, dfy, dfz, dtx, dty, dtz;
};

template <class E, class F>
void energy_fields(E& e, F&& f) {
  f("kinetic", e.kinetic), f("elastic_contact", e.elastic_contact);
  f("elastic_bond", e.elastic_bond), f("elastic_wall", e.elastic_wall);
  f("work_gravity", e.work_gravity), f("work_walls", e.work_walls);
  f("work_boundary", e.work_boundary), f("damping", e.damping), f("friction", e.friction);
  f("plastic", e.plastic), f("bond_break", e.bond_break);
}

// Scalar and 3-vector fields of a wall; the contact lists are columns.
template <class W, class F, class G>
void wall_fields(W& w, F&& scalar, G&& vec3) {
  vec3("point", w.point), vec3("normal", w.normal);
  scalar("kn", w.kn), scalar("ks", w.ks), scalar("friction", w.friction);
  vec3("velocity", w.velocity);
  scalar("target_stress", w.target_stress), scalar("area", w.area);
  scalar("servo_fraction", w.servo_fraction), scalar("max_speed", w.max_speed);
  vec3("force", w.force), scalar("stress", w.stress);
  scalar("contact_stiffness", w.contact_stiffness);
  vec3("displacement", w.displacement), vec3("moved_since_build", w.moved_since_build);
}

template <class W, class F>
void wall_columns(W& w, F&& f) {
  f("idx", w.idx), f("ids", w.ids), f("fs_x", w.fs_x), f("fs_y", w.fs_y), f("fs_z", w.fs_z);
  f("active", w.active);
}

struct Fnv {
  std::uint64_t h = 1469598103934665603ull;
  void bytes(const void* p, std::size_t n) {
    const auto* c = static_cast<const unsigned char*>(p);
    for (std::size_t k = 0; k < n; ++k) h = (h ^ c[k]) * 1099511628211ull;
  }
  void operator()(double v) { bytes(&v, sizeof v); }
  void operator()(std::uint32_t v) { bytes(&v, sizeof v); }
  void operator()(const std::string& s) {
    const std::uint64_t n = s.size();
    bytes(&n, sizeof n);
    bytes(s.data(), s.size());
  }
};

std::string wall_group(std::size_t k) {
  char buf[24];  // room for any size_t
  std::snprintf(buf, sizeof buf, "%03zu", k);
  return buf;
}

[[noreturn]] void mismatch(const std::filesystem::path& path, const std::string& what) {
  throw std::runtime_error("checkpoint '" + path.string() + "' does not fit this case: " + what);
}

template <class Vec>
void read_sized(hid_t g, const std::string& name, Vec& v, std::size_t expected,
                const std::filesystem::path& path) {
  h5::read_column(g, name, v);
  if (v.size() != expected)
    throw std::runtime_error("checkpoint '" + path.string() + "': column '" + name + "' has " +
                             std::to_string(v.size()) + " entries, expected " +
                             std::to_string(expected));
}

std::array<double, 3> read_vec3(hid_t g, const std::string& name) {
  const std::vector<double> v = h5::read_attr_doubles(g, name);
  if (v.size() != 3) throw std::runtime_error("attribute '" + name + "' is not a 3-vector");
  return {v[0], v[1], v[2]};
}

core::ParticleStore read_particles(hid_t file, const std::filesystem::path& path) {
  h5::Handle g = h5::open_group(file, "particles");
  const auto n = static_cast<std::size_t>(h5::read_attr_int(g, "count"));
  const auto padded = static_cast<std::size_t>(h5::read_attr_int(g, "padded_size"));
  core::ParticleStore p;
  // add() is the only way to size the store; every column it fills is overwritten below.
  for (std::size_t k = 0; k < n; ++k) p.add(0.0, 0.0, 0.0, 1.0, 1.0, 0);
  if (p.padded_size() != padded)
    throw std::runtime_error("checkpoint '" + path.string() + "' pads " + std::to_string(n) +
                             " particles to " + std::to_string(padded) + ", this build to " +
                             std::to_string(p.padded_size()));
  particle_columns(p, [&](const char* name, auto& col) { read_sized(g, name, col, padded, path); });
  p.set_next_id(static_cast<core::ParticleId>(h5::read_attr_int(g, "next_id")));
  return p;
}

}  // namespace

std::uint64_t materials_fingerprint(const core::System& s) {
  Fnv f;
  for (const core::Material& m : s.materials.materials) {
    f(m.name);
    for (double v : {m.density, m.kn, m.ks, m.youngs_modulus, m.stiffness_ratio, m.friction,
                     m.damping, m.yield_stress, m.hardening})
      f(v);
  }
  for (const core::BondModel& b : s.materials.bond_models) {
    f(b.material_a);
    f(b.material_b);
    for (double v :
         {b.radius_multiplier, b.gap_tolerance, b.kn_bar, b.ks_bar, b.bond_modulus,
          b.stiffness_ratio, b.tensile_strength, b.cohesion, b.friction_angle, b.moment_factor,
          b.yield_tension, b.yield_compression, b.yield_shear, b.hardening, b.ductility})
      f(v);
  }
  return f.h;
}

void write_checkpoint(const std::filesystem::path& path, const core::System& s,
                      const AttributeList& extras) {
  const std::filesystem::path tmp(path.string() + ".tmp");
  try {
    h5::Handle file = h5::create_file(tmp);
    h5::write_attr(file, "format", k_format);
    h5::write_attr(file, "format_version", k_format_version);
    h5::write_attr(file, "n_materials", static_cast<std::int64_t>(s.materials.materials.size()));
    h5::write_attr(file, "n_bond_models",
                   static_cast<std::int64_t>(s.materials.bond_models.size()));
    h5::write_attr(file, "materials_fingerprint",
                   std::bit_cast<std::int64_t>(materials_fingerprint(s)));
    h5::write_attr(file, "domain_lo", std::span<const double>(s.domain.lo));
    h5::write_attr(file, "domain_hi", std::span<const double>(s.domain.hi));
    h5::write_attr(file, "periodic_x", std::int64_t{s.domain.periodic_x});
    h5::write_attr(file, "periodic_y", std::int64_t{s.domain.periodic_y});
    const core::NeighborSettings& ns = s.neighbors.settings();
    h5::write_attr(file, "skin", ns.skin);
    h5::write_attr(file, "reorder", static_cast<std::int64_t>(ns.reorder));
    h5::write_attr(file, "reorder_interval", std::int64_t{ns.reorder_interval});

    h5::write_attr(file, "time", s.time);
    h5::write_attr(file, "step", std::bit_cast<std::int64_t>(s.step));
    h5::write_attr(file, "dt", s.dt);
    h5::write_attr(file, "gravity", std::span<const double>(s.gravity));
    h5::write_attr(file, "track_energy", std::int64_t{s.track_energy});
    h5::write_attr(file, "bonds_broken", static_cast<std::int64_t>(s.bonds_broken));
    h5::write_attr(file, "contacts", static_cast<std::int64_t>(s.counters.contacts));
    h5::write_attr(file, "sliding", static_cast<std::int64_t>(s.counters.sliding));
    h5::write_attr(file, "bonds_broken_step",
                   static_cast<std::int64_t>(s.counters.bonds_broken_step));

    auto columns = [](hid_t g) {
      return [g](const char* name, const auto& col) { h5::write_column(g, name, col); };
    };
    {
      h5::Handle g = h5::create_group(file, "particles");
      h5::write_attr(g, "count", static_cast<std::int64_t>(s.particles.size()));
      h5::write_attr(g, "padded_size", static_cast<std::int64_t>(s.particles.padded_size()));
      h5::write_attr(g, "next_id", std::int64_t{s.particles.next_id()});
      particle_columns(s.particles, columns(g));
    }
    {
      h5::Handle g = h5::create_group(file, "scratch");
      scratch_columns(s, columns(g));
      h5::Handle po = h5::create_group(g, "pair_out"), bo = h5::create_group(g, "bond_out");
      item_columns(s.pair_out, columns(po));
      item_columns(s.bond_out, columns(bo));
    }
    {
      h5::Handle g = h5::create_group(file, "pairs");
      pair_columns(s.pairs, columns(g));
    }
    {
      h5::Handle g = h5::create_group(file, "bonds");
      bond_columns(s.bonds, columns(g));
    }
    {
      h5::Handle g = h5::create_group(file, "walls");
      h5::write_attr(g, "count", static_cast<std::int64_t>(s.walls.size()));
      for (std::size_t k = 0; k < s.walls.size(); ++k) {
        const core::Wall& w = s.walls[k];
        h5::Handle wg = h5::create_group(g, wall_group(k));
        h5::write_attr(wg, "name", w.name);
        h5::write_attr(wg, "motion", static_cast<std::int64_t>(w.motion));
        wall_fields(
            w, [&](const char* name, double v) { h5::write_attr(wg, name, v); },
            [&](const char* name, const std::array<double, 3>& v) {
              h5::write_attr(wg, name, std::span<const double>(v));
            });
        wall_columns(w, columns(wg));
      }
    }
    {
      h5::Handle g = h5::create_group(file, "energy");
      energy_fields(s.energy, [&](const char* name, double v) { h5::write_attr(g, name, v); });
    }
    {
      h5::Handle g = h5::create_group(file, "cracks");
      const std::size_t nc = s.cracks.size();
      std::vector<double> t(nc), px(nc), py(nc), pz(nc);
      std::vector<std::uint8_t> mode(nc);
      std::vector<std::uint32_t> ii(nc), jj(nc);
      for (std::size_t k = 0; k < nc; ++k) {
        const core::Crack& c = s.cracks[k];
        t[k] = c.time;
        px[k] = c.position[0];
        py[k] = c.position[1];
        pz[k] = c.position[2];
        mode[k] = static_cast<std::uint8_t>(c.mode);
        ii[k] = c.id_i;
        jj[k] = c.id_j;
      }
      h5::write_column(g, "time", t);
      h5::write_column(g, "x", px);
      h5::write_column(g, "y", py);
      h5::write_column(g, "z", pz);
      h5::write_column(g, "mode", mode);
      h5::write_column(g, "id_i", ii);
      h5::write_column(g, "id_j", jj);
    }
    {
      h5::Handle g = h5::create_group(file, "neighbors");
      const core::NeighborSearch::BuildState st = s.neighbors.build_state();
      h5::write_attr(g, "builds", static_cast<std::int64_t>(st.builds));
      h5::write_attr(g, "n_built", static_cast<std::int64_t>(st.n_built));
      h5::write_attr(g, "valid", std::int64_t{st.valid});
      h5::write_column(g, "x0", st.x0);
      h5::write_column(g, "y0", st.y0);
      h5::write_column(g, "z0", st.z0);
    }
    {
      h5::Handle g = h5::create_group(file, "extras", true);
      h5::write_attribute_list(g, extras);
    }
    file.close_checked("closing checkpoint '" + tmp.string() + "'");
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw;
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec)
    throw std::runtime_error("cannot rename checkpoint '" + tmp.string() + "' to '" +
                             path.string() + "': " + ec.message());
}

AttributeList read_checkpoint(const std::filesystem::path& path, core::System& s) {
  h5::Handle file = h5::open_file_readonly(path);
  if (!h5::attr_exists(file, "format") || h5::read_attr_string(file, "format") != k_format)
    throw std::runtime_error("'" + path.string() + "' is not a fracdem checkpoint");
  const std::int64_t version = h5::read_attr_int(file, "format_version");
  if (version != k_format_version)
    throw std::runtime_error("checkpoint '" + path.string() + "' has format version " +
                             std::to_string(version) + ", this build reads " +
                             std::to_string(k_format_version));

  // The case must be the one the checkpoint was written from.
  auto count_matches = [&](const char* key, std::size_t have, const char* what) {
    const std::int64_t saved = h5::read_attr_int(file, key);
    if (saved != static_cast<std::int64_t>(have))
      mismatch(path, "it was written with " + std::to_string(saved) + " " + what +
                         ", the case has " + std::to_string(have));
  };
  count_matches("n_materials", s.materials.materials.size(), "materials");
  count_matches("n_bond_models", s.materials.bond_models.size(), "bond models");
  if (h5::read_attr_int(file, "materials_fingerprint") !=
      std::bit_cast<std::int64_t>(materials_fingerprint(s)))
    mismatch(path, "material or bond-model parameters differ");
  if (read_vec3(file, "domain_lo") != s.domain.lo || read_vec3(file, "domain_hi") != s.domain.hi ||
      h5::read_attr_int(file, "periodic_x") != std::int64_t{s.domain.periodic_x} ||
      h5::read_attr_int(file, "periodic_y") != std::int64_t{s.domain.periodic_y})
    mismatch(path, "the domain differs");
  const core::NeighborSettings& ns = s.neighbors.settings();
  if (h5::read_attr_double(file, "skin") != ns.skin ||
      h5::read_attr_int(file, "reorder") != static_cast<std::int64_t>(ns.reorder) ||
      h5::read_attr_int(file, "reorder_interval") != ns.reorder_interval)
    mismatch(path, "the neighbour settings (skin, reorder) differ");

  core::ParticleStore particles = read_particles(file, path);
  const std::size_t n = particles.size();
  if (s.particles.size() != 0 && s.particles.size() != n)
    mismatch(path, "it holds " + std::to_string(n) + " particles, the scene " +
                       std::to_string(s.particles.size()));

  std::vector<core::Wall> walls = s.walls;
  {
    h5::Handle g = h5::open_group(file, "walls");
    const auto nw = static_cast<std::size_t>(h5::read_attr_int(g, "count"));
    if (nw != walls.size())
      mismatch(path,
               "it has " + std::to_string(nw) + " walls, the case " + std::to_string(walls.size()));
    for (std::size_t k = 0; k < nw; ++k) {
      core::Wall& w = walls[k];
      h5::Handle wg = h5::open_group(g, wall_group(k));
      const std::string name = h5::read_attr_string(wg, "name");
      if (name != w.name)
        mismatch(path, "wall " + std::to_string(k) + " is '" + name + "' there, '" + w.name +
                           "' in the case");
      w.motion = static_cast<core::WallMotion>(h5::read_attr_int(wg, "motion"));
      wall_fields(
          w, [&](const char* field, double& v) { v = h5::read_attr_double(wg, field); },
          [&](const char* field, std::array<double, 3>& v) { v = read_vec3(wg, field); });
      wall_columns(w, [&](const char* field, auto& col) { h5::read_column(wg, field, col); });
      const std::size_t nc = w.idx.size();
      for (std::size_t c :
           {w.ids.size(), w.fs_x.size(), w.fs_y.size(), w.fs_z.size(), w.active.size()})
        if (c != nc)
          throw std::runtime_error("checkpoint '" + path.string() + "': wall '" + w.name +
                                   "' has contact lists of different lengths");
    }
  }

  core::NeighborSearch::BuildState build;
  {
    h5::Handle g = h5::open_group(file, "neighbors");
    build.builds = static_cast<std::size_t>(h5::read_attr_int(g, "builds"));
    build.n_built = static_cast<std::size_t>(h5::read_attr_int(g, "n_built"));
    build.valid = h5::read_attr_int(g, "valid") != 0;
    h5::read_column(g, "x0", build.x0);
    h5::read_column(g, "y0", build.y0);
    h5::read_column(g, "z0", build.z0);
  }

  // Everything is read and checked before `s` is touched, so a damaged file leaves the
  // caller's system as it was (until prepare() below, which only fails on a bad case).
  auto damaged = [&](const std::string& what) {
    throw std::runtime_error("checkpoint '" + path.string() + "' is damaged: " + what);
  };
  auto indices_ok = [n](const auto& col) {
    return std::all_of(col.begin(), col.end(), [n](std::uint32_t k) { return k < n; });
  };
  for (const core::Wall& w : walls)
    if (!indices_ok(w.idx)) damaged("wall '" + w.name + "' names a particle beyond the store");
  DampingScratch scratch;
  core::ItemForces pair_out, bond_out;
  {
    h5::Handle g = h5::open_group(file, "scratch");
    // The damping columns span the padded store, like every column the kick reads.
    scratch_columns(scratch, [&](const char* name, auto& col) {
      read_sized(g, name, col, core::padded_size(n), path);
    });
    h5::Handle po = h5::open_group(g, "pair_out"), bo = h5::open_group(g, "bond_out");
    item_columns(pair_out, [&](const char* name, auto& col) { h5::read_column(po, name, col); });
    item_columns(bond_out, [&](const char* name, auto& col) { h5::read_column(bo, name, col); });
  }
  core::PairList pairs;
  {
    h5::Handle g = h5::open_group(file, "pairs");
    pair_columns(pairs, [&](const char* name, auto& col) { h5::read_column(g, name, col); });
    const std::size_t np = pairs.i.size();
    for (std::size_t c :
         {pairs.j.size(), pairs.sx.size(), pairs.sy.size(), pairs.fs_x.size(), pairs.fs_y.size(),
          pairs.fs_z.size(), pairs.u_p.size(), pairs.active.size()})
      if (c != np) damaged("pair columns have different lengths");
    if (pairs.csr_start.size() != n + 1 || pairs.csr_entry.size() != 2 * np)
      damaged("the pair gather index does not match the pairs");
    if (!indices_ok(pairs.i) || !indices_ok(pairs.j)) damaged("a pair names a missing particle");
    // The contact kernel writes one force per pair and a torque per pair end.
    bool out_ok = true;
    item_columns(pair_out, [&](const char* name, const auto& c) {
      out_ok = out_ok && c.size() == (name[0] == 't' ? 2 * np : np);
    });
    if (!out_ok) damaged("the pair force outputs do not match the pairs");
  }
  core::BondList bonds;
  {
    h5::Handle g = h5::open_group(file, "bonds");
    bond_columns(bonds, [&](const char* name, auto& col) { h5::read_column(g, name, col); });
    const std::size_t nb = bonds.i.size();
    // A scene without bonds may never have built the bond index.
    const bool start_ok = bonds.csr_start.size() == n + 1 || (nb == 0 && bonds.csr_start.empty());
    if (!start_ok || bonds.csr_entry.size() != 2 * nb)
      damaged("the bond gather index does not match the bonds");
    bool columns_ok = true;
    bonds.for_each_column([&](auto& c) { columns_ok = columns_ok && c.size() == nb; },
                          [&](auto& c) { columns_ok = columns_ok && c.size() == nb; },
                          [&](auto& c) { columns_ok = columns_ok && c.size() == nb; });
    if (!columns_ok) damaged("bond columns have different lengths");
    if (!indices_ok(bonds.i) || !indices_ok(bonds.j)) damaged("a bond names a missing particle");
    for (std::uint32_t m : bonds.model)
      if (m >= s.materials.bond_models.size()) damaged("a bond names a missing bond model");
  }
  core::Energy energy;
  {
    h5::Handle g = h5::open_group(file, "energy");
    energy_fields(energy, [&](const char* name, double& v) { v = h5::read_attr_double(g, name); });
  }
  std::vector<core::Crack> cracks;
  {
    h5::Handle g = h5::open_group(file, "cracks");
    std::vector<double> t, px, py, pz;
    std::vector<std::uint8_t> mode;
    std::vector<std::uint32_t> ii, jj;
    h5::read_column(g, "time", t);
    const std::size_t nc = t.size();
    read_sized(g, "x", px, nc, path);
    read_sized(g, "y", py, nc, path);
    read_sized(g, "z", pz, nc, path);
    read_sized(g, "mode", mode, nc, path);
    read_sized(g, "id_i", ii, nc, path);
    read_sized(g, "id_j", jj, nc, path);
    for (std::size_t k = 0; k < nc; ++k)
      cracks.push_back(
          {t[k], {px[k], py[k], pz[k]}, static_cast<core::CrackMode>(mode[k]), ii[k], jj[k]});
  }
  const double time = h5::read_attr_double(file, "time");
  const auto step = std::bit_cast<std::uint64_t>(h5::read_attr_int(file, "step"));
  const double dt = h5::read_attr_double(file, "dt");
  const std::array<double, 3> gravity = read_vec3(file, "gravity");
  const bool track_energy = h5::read_attr_int(file, "track_energy") != 0;
  const auto bonds_broken = static_cast<std::size_t>(h5::read_attr_int(file, "bonds_broken"));
  core::StepCounters counters;
  counters.contacts = static_cast<std::size_t>(h5::read_attr_int(file, "contacts"));
  counters.sliding = static_cast<std::size_t>(h5::read_attr_int(file, "sliding"));
  counters.bonds_broken_step =
      static_cast<std::size_t>(h5::read_attr_int(file, "bonds_broken_step"));
  AttributeList extras;
  {
    h5::Handle g = h5::open_group(file, "extras");
    extras = h5::read_attribute_list(g);
  }

  // prepare() derives the kernel tables and marks the system ready, but it also rebuilds the
  // neighbours, and the System's private id -> index map (for external loads) is made at that
  // rebuild. Run it on the positions of the saved build, with a build count that skips an
  // every_kth reorder: its Morton order (ties broken by id) is then exactly the saved order,
  // so that map is the one the saved run had. Everything prepare() computes is replaced below.
  {
    core::ParticleStore at_build = particles;
    if (build.x0.size() == n && build.y0.size() == n && build.z0.size() == n) {
      std::copy(build.x0.begin(), build.x0.end(), at_build.x.begin());
      std::copy(build.y0.begin(), build.y0.end(), at_build.y.begin());
      std::copy(build.z0.begin(), build.z0.end(), at_build.z.begin());
    }
    s.particles = std::move(at_build);
    s.pairs.clear();
    s.bonds = core::BondList{};
    s.walls = walls;
    s.neighbors.restore_build_state({{}, {}, {}, 1, 0, false});
    s.prepare();
  }

  s.particles = std::move(particles);
  s.walls = std::move(walls);
  s.neighbors.restore_build_state(std::move(build));
  s.dfx = std::move(scratch.dfx);
  s.dfy = std::move(scratch.dfy);
  s.dfz = std::move(scratch.dfz);
  s.dtx = std::move(scratch.dtx);
  s.dty = std::move(scratch.dty);
  s.dtz = std::move(scratch.dtz);
  s.pairs = std::move(pairs);
  s.bonds = std::move(bonds);
  s.pair_out = std::move(pair_out);
  s.bond_out = std::move(bond_out);
  s.energy = energy;
  s.cracks = std::move(cracks);
  s.time = time;
  s.step = step;
  s.dt = dt;
  s.gravity = gravity;
  s.track_energy = track_energy;
  s.bonds_broken = bonds_broken;
  s.counters = counters;
  return extras;
}

}  // namespace fracdem::io
