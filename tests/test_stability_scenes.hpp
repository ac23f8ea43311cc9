// Scenes and experiments of the stability stress tests (issue 13, item 2), shared by the suite
// (tests/test_stability.cpp, small and fast) and the benchmark (bench/stability, larger runs):
// the largest stable time step found by bisection against the Δt_crit estimate, energy drift of
// long undamped runs, and the growth of tiny perturbations.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "core/io/case_file.hpp"
#include "core/step/stage_runner.hpp"

namespace fracdem::stability {

// A laterally periodic box of dense random spheres (radius ratio 2) between a fixed floor and a
// fixed lid, built by the packing generator (radius expansion): every grain touches several
// others, the state a pack is in under load. `friction` 0 makes it conservative.
inline std::string pack_case(double edge_mm = 1.5, double friction = 0.5) {
  const std::string e = std::to_string(edge_mm) + " mm";
  return R"([simulation]
name = "stability_pack"
seed = 3

[[material]]
name = "grain"
density = "2650 kg/m^3"
youngs_modulus = "10 GPa"
stiffness_ratio = 2.5
friction = )" +
         std::to_string(friction) +
         R"(

[domain]
lo = [0, 0, 0]
hi = [")" +
         e + "\", \"" + e + "\", \"" + e + R"("]
periodic_x = true
periodic_y = true

[[generate]]
kind = "packing"
material = "grain"
radius_min = "0.1 mm"
radius_max = "0.2 mm"
porosity = 0.38
lo = [0, 0, 0]
hi = [")" +
         e + "\", \"" + e + "\", \"" + e + R"("]

[[wall]]
name = "floor"
point = [0, 0, 0]
normal = [0, 0, 1]

[[wall]]
name = "lid"
point = [0, 0, ")" +
         e + R"("]
normal = [0, 0, -1]

[[stage]]
steps = 1
)";
}

// The bonded block of profiles/bonded_block.toml, made smaller (hcp lattice, ~200 grains, bonds
// of the profile), between a fixed floor and a fixed lid, undamped.
inline std::string block_case() {
  return R"([simulation]
name = "stability_block"
seed = 3

[[material]]
name = "shale"
density = "2500 kg/m^3"
youngs_modulus = "20 GPa"
stiffness_ratio = 2.0
friction = 0.5
yield_stress = "400 MPa"
hardening = 0.1

[[bond_model]]
materials = ["shale", "shale"]
gap_tolerance = 0.05
radius_multiplier = 1.0
bond_modulus = "20 GPa"
stiffness_ratio = 2.0
tensile_strength = "15 MPa"
cohesion = "30 MPa"
friction_angle = "25 deg"

[domain]
lo = ["-1 mm", "-1 mm", 0]
hi = ["3.4 mm", "3.4 mm", "6 mm"]

[[generate]]
kind = "lattice"
lattice = "hcp"
material = "shale"
radius = "0.3 mm"
lo = [0, 0, 0]
hi = ["2.4 mm", "2.4 mm", "4.8 mm"]

[[wall]]
name = "bottom"
point = [0, 0, 0]
normal = [0, 0, 1]
friction = 0.3

[[wall]]
name = "top"
point = [0, 0, "4.8 mm"]
normal = [0, 0, -1]
friction = 0.3
touch = true

[[stage]]
steps = 1
)";
}

// A dense polydisperse pack, radii uniform in 0.1-0.5 mm (ratio 5), in a laterally periodic box
// between a fixed floor and lid, of two materials: "shale" grains and "proppant" grains
// `contrast` times stiffer (grain modulus) and 1.28x denser. contrast_pack() assigns the
// proppant to the small grains (R < 0.3 mm: the light stiff grains, the fastest modes) or to the
// large ones, so that every radius ratio up to 5 meets in mixed contacts.
inline std::string contrast_case(double contrast) {
  return R"([simulation]
name = "stability_contrast"
seed = 11

[[material]]
name = "shale"
density = "2075 kg/m^3"
youngs_modulus = "5 GPa"
stiffness_ratio = 4.0
friction = 0.5

[[material]]
name = "proppant"
density = "2650 kg/m^3"
youngs_modulus = ")" +
         std::to_string(5.0 * contrast) + R"( GPa"
stiffness_ratio = 2.5
friction = 0.5

[domain]
lo = [0, 0, 0]
hi = ["3.4 mm", "3.4 mm", "3.4 mm"]
periodic_x = true
periodic_y = true

[[generate]]
kind = "packing"
material = "shale"
radius_min = "0.1 mm"
radius_max = "0.5 mm"
porosity = 0.40
lo = [0, 0, 0]
hi = ["3.4 mm", "3.4 mm", "3.4 mm"]

[[wall]]
name = "floor"
point = [0, 0, 0]
normal = [0, 0, 1]

[[wall]]
name = "lid"
point = [0, 0, "3.4 mm"]
normal = [0, 0, -1]

[[stage]]
steps = 1
)";
}

// Closure stress on the grains of a fracture cell without its bulk: the contrast pack (radii
// 0.1-0.5 mm, periodic laterally) of embedment.toml's materials, elasto-plastic shale grains
// (27.5 GPa, σ_y 400 MPa) and quartz sand (`sand_modulus`, 95 GPa in the profile) on the large
// grains (assign_proppant(s, false)), damped (α 0.7), the lid servo-loaded to `stress`.
inline std::string closure_case(const std::string& stress, const std::string& sand_modulus) {
  return R"([simulation]
name = "stability_closure"
seed = 11

[[material]]
name = "shale"
density = "2075 kg/m^3"
youngs_modulus = "27.5 GPa"
stiffness_ratio = 4.0
friction = 0.5
damping = 0.7
yield_stress = "400 MPa"
hardening = 0.1

[[material]]
name = "sand"
density = "2650 kg/m^3"
youngs_modulus = ")" +
         sand_modulus + R"("
stiffness_ratio = 2.5
friction = 0.5
damping = 0.7

[domain]
lo = [0, 0, 0]
hi = ["3.4 mm", "3.4 mm", "3.4 mm"]
periodic_x = true
periodic_y = true

[[generate]]
kind = "packing"
material = "shale"
radius_min = "0.1 mm"
radius_max = "0.5 mm"
porosity = 0.40
lo = [0, 0, 0]
hi = ["3.4 mm", "3.4 mm", "3.4 mm"]

[[wall]]
name = "floor"
point = [0, 0, 0]
normal = [0, 0, 1]
area = "11.56 mm^2"

[[wall]]
name = "lid"
point = [0, 0, "3.4 mm"]
normal = [0, 0, -1]
area = "11.56 mm^2"

[[stage]]
name = "closure"
quasi_static = true
quasi_static_ratio = 1e-2
check_interval = 50
steps = 30000
[stage.walls.lid]
motion = "servo"
target_stress = ")" +
         stress + R"("
max_speed = "2 m/s"
)";
}

// The built contrast pack with the proppant material on the small (or large) grains, masses and
// inertias of its density, forces recomputed. Returns the count of mixed contacts.
inline std::size_t assign_proppant(core::System& s, bool small_stiff) {
  auto& p = s.particles;
  const double rho = s.materials.materials[1].density;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if ((p.radius[k] < 0.3e-3) != small_stiff) continue;
    const double r = p.radius[k];
    const double m = rho * 4.0 / 3.0 * std::acos(-1.0) * r * r * r;
    p.material[k] = 1;
    p.inv_mass[k] = 1.0 / m;
    p.inv_inertia[k] = 1.0 / (0.4 * m * r * r);
  }
  s.prepare();
  std::size_t mixed = 0;
  for (std::size_t k = 0; k < s.pairs.size(); ++k)
    mixed += s.pairs.active[k] && p.material[s.pairs.i[k]] != p.material[s.pairs.j[k]];
  return mixed;
}

inline double mean_radius(const core::System& s) {
  double r = 0.0;
  for (std::size_t k = 0; k < s.particles.size(); ++k) r += s.particles.radius[k];
  return r / static_cast<double>(std::max<std::size_t>(1, s.particles.size()));
}

inline bool free_particle(const core::System& s, std::size_t k) {
  return !(s.particles.flags[k] & (core::k_fixed | core::k_prescribed_velocity));
}

// Random velocities and spins on every free degree of freedom, uniform in [-v, v] (spins
// [-v/R, v/R]), so that every mode, the fastest included, starts excited. A prepared scene
// without friction or bonds stores no spins (System::fit_columns): they are stored for these,
// and the kernels chosen again for a scene with spins.
inline void random_velocities(core::System& s, double v, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  auto& p = s.particles;
  p.set_rotation(true);
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (!free_particle(s, k)) continue;
    const double w = v / p.radius[k];
    p.vx[k] = v * u(rng);
    p.vy[k] = v * u(rng);
    p.vz[k] = v * u(rng);
    p.wx[k] = w * u(rng);
    p.wy[k] = w * u(rng);
    p.wz[k] = w * u(rng);
  }
  if (s.prepared()) s.select_kernels();
}

// Walls stop, damping off: the scene then conserves its energy up to friction and plasticity,
// and any growth is the integrator's.
inline void freeze_walls_undamped(core::System& s) {
  for (core::Wall& w : s.walls) {
    w.motion = core::WallMotion::fixed;
    w.velocity = {0, 0, 0};
  }
  for (auto& m : s.materials.materials) m.damping = 0.0;
  std::fill(s.damping.begin(), s.damping.end(), 0.0);
}

// The spec of the run trials: one stage of `steps` steps at the fixed step dt, guards checked
// every `check` steps, no wall changes, the case's materials, walls and domain.
inline core::CaseSpec trial_spec(core::CaseSpec spec, double dt, std::uint64_t steps,
                                 std::uint64_t check) {
  spec.simulation.dt = dt;
  core::StageSpec st;
  st.name = "trial";
  st.steps = steps;
  st.check_interval = check;
  spec.stages = {st};
  return spec;
}

struct Trial {
  bool stable = false;
  std::string failure;     // the guard's message when stopped
  double max_ratio = 0.0;  // largest (kinetic + elastic energy) / (energy put in) at the checks
  std::uint64_t steps = 0;
};

// A run is stable when no runtime guard stops it (NaN, kinetic energy ten times the energy put
// in, overlap limit, leaving the box) and its energy stays below twice the energy put in at every
// check: an unstable mode grows by |λ| > 1 per step and passes both within a few dozen steps of
// becoming visible; below the limit velocity Verlet keeps a modified energy and the total stays
// near its start.
inline Trial trial(const core::System& base, const core::CaseSpec& spec, double dt,
                   std::uint64_t steps, std::uint64_t check = 10) {
  core::System s = base;
  s.dt = dt;
  s.track_energy = true;
  const core::CaseSpec ts = trial_spec(spec, dt, steps, check);
  s.update_energy();
  const double budget0 = s.energy.total() - s.energy.work_in();
  Trial t;
  auto observe = [&](const core::System& q, const core::StageProgress& pr) {
    if (pr.stage_step % check != 0) return;
    const double budget = std::max(budget0 + q.energy.work_in(), 1e-300);
    t.max_ratio = std::max(t.max_ratio, q.energy.total() / budget);
    if (!(q.energy.total() <= 2.0 * budget))
      throw core::RunFailure("energy " + std::to_string(q.energy.total()) +
                             " J above twice the energy put in at step " +
                             std::to_string(pr.stage_step));
  };
  try {
    core::run_stage(s, ts, 0, observe);
    t.stable = true;
  } catch (const core::RunFailure& e) {
    t.failure = e.what();
  }
  t.steps = s.step - base.step;
  return t;
}

struct Sweep {
  double dt_crit = 0.0;   // the estimate at the start of the sweep [s]
  double factor = 0.0;    // largest stable dt / dt_crit found (lower end of the bracket)
  double unstable = 0.0;  // smallest unstable factor tried (upper end), inf if none
  int trials = 0;
  std::string failure;  // the guard message at the upper end
};

// Largest stable multiple of the Δt_crit estimate: bracket from 1 (doubling up, or halving down
// if 1 is unstable), then bisect until the bracket is narrower than rel_tol. Each trial takes
// `steps` steps, or with `duration` > 0 as many as cover that simulated time.
inline Sweep largest_stable(const core::System& base, const core::CaseSpec& spec,
                            std::uint64_t steps, double rel_tol = 0.01, double max_factor = 16.0,
                            std::uint64_t check = 10, double duration = 0.0) {
  Sweep w;
  w.dt_crit = core::critical_time_step(base);
  auto stable = [&](double f, std::string* why = nullptr) {
    ++w.trials;
    const double dt = f * w.dt_crit;
    const std::uint64_t n =
        duration > 0 ? static_cast<std::uint64_t>(std::ceil(duration / dt)) : steps;
    const Trial t = trial(base, spec, dt, n, std::min<std::uint64_t>(check, n));
    if (!t.stable && why) *why = t.failure;
    return t.stable;
  };
  double lo = 1.0, hi = 1.0;
  std::string why;
  if (stable(1.0)) {
    hi = 2.0;
    while (hi <= max_factor && stable(hi)) {
      lo = hi;
      hi *= 2.0;
    }
    if (hi > max_factor) {
      w.factor = lo;
      w.unstable = std::numeric_limits<double>::infinity();
      return w;
    }
  } else {
    lo = 0.5;
    while (lo > 1e-3 && !stable(lo)) {
      hi = lo;
      lo *= 0.5;
    }
  }
  while (hi / lo > 1.0 + rel_tol) {
    const double mid = std::sqrt(lo * hi);
    if (stable(mid, &why))
      lo = mid;
    else
      hi = mid;
  }
  if (why.empty()) stable(hi, &why), --w.trials;
  w.factor = lo;
  w.unstable = hi;
  w.failure = why;
  return w;
}

// A dilute elastic gas (solid fraction 0.1, one radius, frictionless, no damping) in a laterally
// periodic box between a fixed floor and lid: binary collisions, the textbook chaotic system.
inline std::string gas_case(int count = 200) {
  return R"([simulation]
name = "stability_gas"
seed = 5

[[material]]
name = "grain"
density = "2650 kg/m^3"
kn = "1e4 N/m"
ks = "1e4 N/m"

[domain]
lo = [0, 0, 0]
hi = ["4 mm", "4 mm", "4 mm"]
periodic_x = true
periodic_y = true

[[generate]]
kind = "random"
material = "grain"
radius = "0.15 mm"
count = )" +
         std::to_string(count) + R"(
lo = [0, 0, 0]
hi = ["4 mm", "4 mm", "4 mm"]

[[wall]]
name = "floor"
point = [0, 0, 0]
normal = [0, 0, 1]

[[wall]]
name = "lid"
point = [0, 0, "4 mm"]
normal = [0, 0, -1]

[[stage]]
steps = 1
)";
}

// Kinetic + elastic energy: with fixed walls, no damping, friction or plasticity it is the
// whole energy of the scene.
inline double mechanical_energy(core::System& s) {
  s.update_energy();
  return s.energy.total();
}

struct Drift {
  double max_rel = 0.0;    // max |E(t) - E(0)| / E(0) over the samples
  double drift_rel = 0.0;  // (mean E over the last tenth - mean over the first tenth) / E(0)
  double end_rel = 0.0;    // (mean E over the last tenth - E(0)) / E(0)
  double e0 = 0.0;
  std::uint64_t steps = 0;
  std::size_t contacts_made = 0;  // contact onsets seen at the samples (a lower bound)
};

// Steps an undamped, frictionless scene at dt and samples its energy every `sample` steps.
inline Drift energy_drift(core::System s, double dt, std::uint64_t steps, std::uint64_t sample) {
  s.dt = dt;
  Drift d;
  d.e0 = mechanical_energy(s);
  std::vector<double> e;
  e.reserve(steps / sample + 1);
  for (std::uint64_t q = 1; q <= steps; ++q) {
    s.advance();
    if (q % sample) continue;
    const double v = mechanical_energy(s);
    e.push_back(v);
    d.max_rel = std::max(d.max_rel, std::abs(v - d.e0) / d.e0);
  }
  const std::size_t tenth = std::max<std::size_t>(1, e.size() / 10);
  double first = 0.0, last = 0.0;
  for (std::size_t k = 0; k < tenth; ++k) {
    first += e[k];
    last += e[e.size() - 1 - k];
  }
  d.drift_rel = (last - first) / static_cast<double>(tenth) / d.e0;
  d.end_rel = (last / static_cast<double>(tenth) - d.e0) / d.e0;
  d.steps = steps;
  return d;
}

// Phase-space distance of two copies of one scene: positions (minimum image along periodic
// axes) and velocities scaled by a time, matched by stable id (reorders may differ).
inline double distance(const core::System& a, const core::System& b, double time_scale) {
  std::vector<std::uint32_t> at(a.particles.next_id(), 0);
  for (std::size_t k = 0; k < b.particles.size(); ++k)
    at[b.particles.id[k]] = static_cast<std::uint32_t>(k);
  double sum = 0.0;
  const auto& p = a.particles;
  const auto& q = b.particles;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const std::uint32_t m = at[p.id[k]];
    double dx[3] = {p.x[k] - q.x[m], p.y[k] - q.y[m], p.z[k] - q.z[m]};
    for (int ax = 0; ax < 2; ++ax)
      if (a.domain.periodic(ax))
        dx[ax] -= a.domain.length(ax) * std::round(dx[ax] / a.domain.length(ax));
    const double dv[3] = {p.vx[k] - q.vx[m], p.vy[k] - q.vy[m], p.vz[k] - q.vz[m]};
    for (int ax = 0; ax < 3; ++ax)
      sum += dx[ax] * dx[ax] + dv[ax] * dv[ax] * time_scale * time_scale;
  }
  return std::sqrt(sum);
}

struct Growth {
  double exponent = 0.0;        // fitted d ln(distance) / dt [1/s] over the exponential phase
  double collision_rate = 0.0;  // collisions per particle per second
  double free_path = 0.0;       // mean free path [m], from the collision rate and mean speed
  double predicted = 0.0;       // ν ln(1 / (n σ³)) [1/s], the dilute hard-sphere gas's form
  double d0 = 0.0, d_end = 0.0;
  double fit_from = 0.0, fit_to = 0.0;            // times of the fitted window [s]
  std::vector<std::pair<double, double>> series;  // (t, distance)
};

// Perturbs one copy's positions and velocities by `eps` (relative: eps·R and eps·v_rms, random
// signs) and follows the distance of the two copies. The exponent is the least-squares slope of
// ln d(t) while d stays between 1e3 d0 and 1e-2 R (past the first collisions, before the copies'
// histories part altogether). The collision rate is the mean contact count over the contact
// duration π √(m*/K) of the linear spring (m* = m/2 for equal grains), per particle: ν = 2 C /
// (N t_c); the free path ℓ = v_mean / ν; n the number density, σ = 2R.
inline Growth perturbation_growth(const core::System& base, double dt, std::uint64_t steps,
                                  std::uint64_t sample, double eps, std::uint64_t seed) {
  core::System a = base, b = base;
  a.dt = b.dt = dt;
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> sign(0, 1);
  auto sg = [&]() { return sign(rng) ? 1.0 : -1.0; };
  auto& p = b.particles;
  double v2 = 0.0;
  for (std::size_t k = 0; k < p.size(); ++k)
    v2 += p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k] + p.vz[k] * p.vz[k];
  const double vrms = std::sqrt(v2 / static_cast<double>(p.size()));
  double vmean = 0.0;
  for (std::size_t k = 0; k < p.size(); ++k)
    vmean += std::sqrt(p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k] + p.vz[k] * p.vz[k]);
  vmean /= static_cast<double>(p.size());
  const double r = mean_radius(base);
  const double tscale = r / vrms;  // velocities weighted like positions
  for (std::size_t k = 0; k < p.size(); ++k) {
    p.x[k] += sg() * eps * r;
    p.y[k] += sg() * eps * r;
    p.z[k] += sg() * eps * r;
    p.vx[k] += sg() * eps * vrms;
    p.vy[k] += sg() * eps * vrms;
    p.vz[k] += sg() * eps * vrms;
  }
  b.prepare();  // forces at the perturbed positions
  Growth g;
  g.d0 = distance(a, b, tscale);
  g.series.push_back({0.0, g.d0});
  double contacts = 0.0;
  std::uint64_t samples = 0;
  for (std::uint64_t q = 1; q <= steps; ++q) {
    a.advance();
    b.advance();
    contacts += static_cast<double>(a.counters.contacts);
    ++samples;
    if (q % sample == 0) g.series.push_back({a.time - base.time, distance(a, b, tscale)});
  }
  const double m = 1.0 / base.particles.inv_mass[0];
  const core::Material& mat = base.materials.materials[0];
  const double k = core::series(mat.kn_of(r), mat.kn_of(r));
  const double tc = std::acos(-1.0) * std::sqrt(0.5 * m / k);
  g.collision_rate =
      2.0 * contacts / static_cast<double>(samples) / (static_cast<double>(p.size()) * tc);
  g.free_path = vmean / g.collision_rate;
  const double n_density = static_cast<double>(p.size()) /
                           (base.domain.length(0) * base.domain.length(1) * base.domain.length(2));
  g.predicted = g.collision_rate * std::log(1.0 / (n_density * 8.0 * r * r * r));
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int n = 0;
  for (const auto& [t, d] : g.series) {
    if (d < 1e3 * g.d0 || d > 1e-2 * r) continue;
    if (n == 0) g.fit_from = t;
    g.fit_to = t;
    const double y = std::log(d);
    sx += t;
    sy += y;
    sxx += t * t;
    sxy += t * y;
    ++n;
  }
  g.exponent = n >= 3 ? (n * sxy - sx * sy) / (n * sxx - sx * sx) : 0.0;
  g.d_end = g.series.back().second;
  return g;
}

// profiles/embedment.toml (in `profiles`) in a 2.8 mm x 2.8 mm cell (three neighbour cells
// of the largest sand grain) with 0.4 mm blocks (about 400 shale and 130 sand grains), seated at 1
// MPa, then servo-loaded to `stress` in a stage named "closure".
inline core::CaseSpec small_cell(const std::string& profiles, const std::string& stress,
                                 const std::vector<std::string>& extra = {}) {
  std::vector<std::string> sets{"domain.hi=[\"2.8 mm\", \"2.8 mm\", \"4.9 mm\"]",
                                "generate.0.hi=[\"2.8 mm\", \"2.8 mm\", \"0.4 mm\"]",
                                "generate.1.lo=[0, 0, \"0.4 mm\"]",
                                "generate.1.hi=[\"2.8 mm\", \"2.8 mm\", \"3.6 mm\"]",
                                "generate.2.lo=[0, 0, \"3.6 mm\"]",
                                "generate.2.hi=[\"2.8 mm\", \"2.8 mm\", \"4.0 mm\"]",
                                "wall.0.area=\"7.84 mm^2\"",
                                "wall.1.area=\"7.84 mm^2\"",
                                "wall.1.point=[0, 0, \"4.0 mm\"]",
                                "stage.1.walls.top.target_stress=\"" + stress + "\"",
                                "stage.1.name=\"closure\""};
  sets.insert(sets.end(), extra.begin(), extra.end());
  core::CaseSpec spec = core::read_case_file(profiles + "embedment.toml", sets);
  spec.stages.resize(2);
  return spec;
}

// Builds a System from case text (with --set style overrides).
inline core::CaseSpec spec_of(const std::string& text, const std::string& name,
                              const std::vector<std::string>& sets = {}) {
  return core::read_case_text(text, name, sets);
}

// Largest overlap of any active pair over the smaller radius, and over the radius for walls.
struct Overlaps {
  double pair = 0.0, wall = 0.0;
};

inline Overlaps max_overlaps(const core::System& s) {
  const auto& p = s.particles;
  const auto& pl = s.pairs;
  Overlaps o;
  for (std::size_t k = 0; k < pl.size(); ++k) {
    if (!pl.active[k]) continue;
    const std::uint32_t i = pl.i[k], j = pl.j[k];
    const double dx = p.x[j] + pl.sx[k] * s.domain.length(0) - p.x[i];
    const double dy = p.y[j] + pl.sy[k] * s.domain.length(1) - p.y[i], dz = p.z[j] - p.z[i];
    const double un = p.radius[i] + p.radius[j] - std::sqrt(dx * dx + dy * dy + dz * dz);
    o.pair = std::max(o.pair, un / std::min(p.radius[i], p.radius[j]));
  }
  for (const core::Wall& w : s.walls)
    for (std::uint32_t k : w.idx) {
      const double d = (p.x[k] - w.point[0]) * w.normal[0] + (p.y[k] - w.point[1]) * w.normal[1] +
                       (p.z[k] - w.point[2]) * w.normal[2];
      o.wall = std::max(o.wall, (p.radius[k] - d) / p.radius[k]);
    }
  return o;
}

}  // namespace fracdem::stability
