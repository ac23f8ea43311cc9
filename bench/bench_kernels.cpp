// Force-kernel and full-step throughput against the scalar reference, in one run (issue
// Step 4). Scenes, 100k spheres each:
//   granular: jittered simple-cubic pack pressed to 0.5 % overlap, friction 0.5, periodic x/y
//             (6 contacts per sphere, 3 pairs per sphere counted once, as LAMMPS counts);
//   bonded:   the same lattice bonded to its 6 neighbours (3 bonds per sphere counted once,
//             ~300k bonds; LAMMPS' bpm/rotational reference scene has 330k).
// Names are stable across commits: contacts/<kernel>/threads:<n>, bonds/<kernel>/threads:<n>,
// step/<scene>/<kernel>/threads:<n> (scene granular, granular-frictionless[-kept] or bonded),
// contacts-features/<kernel>/<features>.
#include <benchmark/benchmark.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <map>
#include <memory>

#include "bench/scene.hpp"
#include "core/step/force_blocks.hpp"
#include "core/step/parallel.hpp"
#include "core/step/system.hpp"

using namespace fracdem;

namespace {

// 46^3 = 97336 spheres; FRACDEM_BENCH_SIDE overrides it for cache studies (a side of 14 fits
// the scene in L2), which the stable benchmark names then do not say: use it only by hand.
const int k_side = [] {
  const char* e = std::getenv("FRACDEM_BENCH_SIDE");
  return e ? std::max(4, std::atoi(e)) : 46;
}();

// Bytes a contact update streams per pair (double, friction + periodic, no plasticity), as the
// report's bandwidth bound counts them: reads i, j (8), image shifts (2), shear history (24)
// and the contact flag (1); writes the history (24) and the flag (1). Forces are added to the
// particles of the pair's block, which sit in cache, and are not counted (nor the few
// deferred to other blocks, ~6 % of the pairs at 52 B each), nor the particle gathers.
constexpr double k_contact_bytes_per_pair = 8 + 2 + 24 + 1 + 24 + 1;

struct KernelArg {
  const char* isa;
  kernels::Precision prec;
  const char* label;
};

const KernelArg k_kernels[] = {{"scalar", kernels::Precision::f64, "scalar"},
                               {"avx2", kernels::Precision::f64, "avx2"},
                               {"avx512", kernels::Precision::f64, "avx512"},
                               {"scalar", kernels::Precision::f32, "scalar-f32"},
                               {"avx512", kernels::Precision::f32, "avx512-f32"}};

// Scenes (bench/scene.hpp: "granular", "granular-frictionless", "bonded"; and
// "granular-frictionless-kept", the frictionless scene with its spin and torque columns kept)
// are built once per (scene, kernel) and reused across thread counts.
core::System& scene(const std::string& name, const KernelArg& k) {
  static std::map<std::string, std::unique_ptr<core::System>> cache;
  auto& slot = cache[name + "/" + k.label];
  if (!slot)
    slot = std::make_unique<core::System>(
        bench::make_scene(name == "bonded", k.isa, k.prec, k_side,
                          name.starts_with("granular-frictionless"), name.ends_with("-kept")));
  return *slot;
}

void contacts(benchmark::State& state, KernelArg k, int threads) {
  core::System& s = scene("granular", k);
  core::PairList& pr = s.pairs;
  const kernels::PairView pv = pr.view();
  core::ParticleStore& p = s.particles;
  const kernels::ParticleForces out{p.fx, p.fy, p.fz, p.tx, p.ty, p.tz};
  std::vector<kernels::DeferredForces> deferred;
  const kernels::ContactTables t = s.contact_tables();
  const auto view = core::particle_view(s.particles);
  const double lx = s.domain.length(0), ly = s.domain.length(1);
  // The history update is the kernel's job, so it runs on live state; dt = 0 keeps the state
  // fixed from one iteration to the next.
  tbb::task_arena arena(threads);
  std::size_t in_contact = 0;
  for (auto _ : state)
    arena.execute([&] {
      for (const auto& b : core::run_force_blocks<kernels::ContactStats>(
               p.size(), core::k_force_block, pr.i, pr.j, true, out, true,
               s.kernel_set.features.friction, deferred,
               [&](const kernels::ForceSink&sink, auto lo, auto hi) {
                 return s.kernel_set.contact(view, pv, sink, t, lx, ly, 0.0, lo, hi);
               }))
        in_contact += b.in_contact;
    });
  state.counters["contacts/s"] =
      benchmark::Counter(double(pr.size()) * state.iterations(), benchmark::Counter::kIsRate);
  state.counters["pairs"] = double(pr.size());
  state.counters["bytes_per_pair"] = k_contact_bytes_per_pair;
  state.counters["touching_fraction"] =
      double(in_contact) / (double(pr.size()) * state.iterations());
  state.SetLabel(s.kernel_set.name);
}

// Candidate (b) of issue Step 8, for the record: a full list, every pair stored once per end
// and grouped by the particle it belongs to, each copy with its own history, so that every
// particle sums its own pairs (nothing deferred) at twice the law evaluations. Both copies run
// the law in the pair's orientation on the same inputs, so the j copy's force is the exact
// negation of the i copy's and their histories stay equal. Only the contact pass is measured
// (rate in pairs of the half list, the same work), against contacts/<kernel> (candidate a).
struct FullList {
  core::AlignedVector<std::uint32_t> self, i, j;
  core::AlignedVector<std::int8_t> sx, sy;
  core::StateColumn fs_x, fs_y, fs_z, u_p;  // stored as the half list stores them
  core::AlignedVector<std::uint8_t> active, side;
  explicit FullList(const core::PairList& pr) {
    for (auto* c : {&fs_x, &fs_y, &fs_z, &u_p}) c->set_single(pr.fs_x.single());
    // Each particle's pairs in ascending pair order, as 2 * pair + side (side 0: it is i).
    std::size_t n = 0;
    for (std::size_t k = 0; k < pr.size(); ++k) n = std::max<std::size_t>(n, pr.j[k] + 1);
    std::vector<std::uint32_t> start(n + 1, 0), entry(2 * pr.size());
    for (std::size_t k = 0; k < pr.size(); ++k) ++start[pr.i[k] + 1], ++start[pr.j[k] + 1];
    for (std::size_t q = 0; q < n; ++q) start[q + 1] += start[q];
    std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
    for (std::size_t k = 0; k < pr.size(); ++k) {
      entry[fill[pr.i[k]]++] = static_cast<std::uint32_t>(2 * k);
      entry[fill[pr.j[k]]++] = static_cast<std::uint32_t>(2 * k + 1);
    }
    for (std::size_t q = 0; q < n; ++q)
      for (std::uint32_t e = start[q]; e < start[q + 1]; ++e) {
        const std::uint32_t k = entry[e] >> 1;
        self.push_back(static_cast<std::uint32_t>(q));
        i.push_back(pr.i[k]);
        j.push_back(pr.j[k]);
        sx.push_back(pr.sx[k]);
        sy.push_back(pr.sy[k]);
        fs_x.push_back(pr.fs_x[k]);
        fs_y.push_back(pr.fs_y[k]);
        fs_z.push_back(pr.fs_z[k]);
        u_p.push_back(pr.plastic_overlap(k));
        active.push_back(pr.active[k]);
        side.push_back(static_cast<std::uint8_t>(entry[e] & 1u));
      }
  }
};

// Per full-list entry: self, i, j (12), shifts (2), history and flag in and out (50), side (1).
constexpr double k_full_list_bytes_per_pair = 2 * (12 + 2 + 50 + 1);

void contacts_full(benchmark::State& state, KernelArg k, int threads) {
  core::System& s = scene("granular", k);
  FullList fl(s.pairs);
  const kernels::PairView pv{fl.i,           fl.j,           fl.sx,
                             fl.sy,          fl.fs_x.view(), fl.fs_y.view(),
                             fl.fs_z.view(), fl.u_p.view(),  fl.active};
  core::ParticleStore& p = s.particles;
  const kernels::ParticleForces out{p.fx, p.fy, p.fz, p.tx, p.ty, p.tz};
  std::vector<kernels::DeferredForces> deferred;
  const kernels::ContactTables t = s.contact_tables();
  const auto view = core::particle_view(s.particles);
  const double lx = s.domain.length(0), ly = s.domain.length(1);
  tbb::task_arena arena(threads);
  for (auto _ : state)
    arena.execute([&] {
      core::run_force_blocks<kernels::ContactStats>(
          p.size(), core::k_force_block, fl.self, fl.self, true, out, true,
          s.kernel_set.features.friction, deferred,
          [&](const kernels::ForceSink& sink, auto lo, auto hi) {
            kernels::ForceSink own = sink;
            own.self_side = fl.side;
            return s.kernel_set.contact(view, pv, own, t, lx, ly, 0.0, lo, hi);
          });
    });
  state.counters["contacts/s"] =
      benchmark::Counter(double(s.pairs.size()) * state.iterations(), benchmark::Counter::kIsRate);
  state.counters["bytes_per_pair"] = k_full_list_bytes_per_pair;
  state.SetLabel(s.kernel_set.name + " full list");
}

void bonds(benchmark::State& state, KernelArg k, int threads) {
  core::System& s = scene("bonded", k);
  core::BondList& b = s.bonds;
  s.bond_broken.assign(b.size(), 0);
  const kernels::BondView bv = b.view(s.bond_broken);
  core::ParticleStore& p = s.particles;
  const kernels::ParticleForces out{p.fx, p.fy, p.fz, p.tx, p.ty, p.tz};
  std::vector<kernels::DeferredForces> deferred;
  const auto view = core::particle_view(s.particles);
  const auto bt = s.bond_tables.view();
  const kernels::ContactTables ct = s.contact_tables();
  // The bonded pairs' contacts, which the bond kernel runs (PairList::carried).
  const kernels::PairView carried = s.pairs.view(s.pairs.free_count(), b.size());
  const double lx = s.domain.length(0), ly = s.domain.length(1);
  tbb::task_arena arena(threads);
  for (auto _ : state)
    arena.execute([&] {
      core::run_force_blocks<kernels::BondStats>(
          p.size(), core::k_force_block, b.i, b.j, false, out, true, true, deferred,
          [&](const kernels::ForceSink& sink, auto lo, auto hi) {
            return s.kernel_set.bond(view, bv, carried, sink, bt, ct, lx, ly, 0.0, lo, hi);
          });
    });
  state.counters["bonds/s"] =
      benchmark::Counter(double(b.size()) * state.iterations(), benchmark::Counter::kIsRate);
  state.counters["bonds"] = double(b.size());
  state.SetLabel(s.kernel_set.name);
}

// The step benchmarks' window: every run of every kernel and thread count steps the same
// trajectory, k_window_steps steps from the built scene after k_window_warmup more. The scene
// relaxes while it is stepped (its free z faces open, contacts fall from 2.9 to 2.2 per
// particle over LAMMPS' 550 steps and the rebuild rate rises), so runs timed by
// --benchmark_min_time ran as many steps as their speed allowed and a faster run (2 threads,
// AVX-512) was charged a later, costlier stretch: 0.043 rebuilds per step at 2 threads against
// 0.024 at 1 thread in one run (2026-12-25). $FRACDEM_BENCH_STEPS and $FRACDEM_BENCH_WARMUP
// override the window (FRACDEM_BENCH_WARMUP=45 FRACDEM_BENCH_STEPS=500: LAMMPS' own, 50 + 500).
long env_steps(const char* name, long fallback) {
  const char* e = std::getenv(name);
  return e && *e && std::atol(e) >= 0 ? std::atol(e) : fallback;
}
const long k_window_steps = std::max(1L, env_steps("FRACDEM_BENCH_STEPS", 100));
const long k_window_warmup = env_steps("FRACDEM_BENCH_WARMUP", 0);

// `per_call` steps per advance() call: 1 ends every step with its own kick pass (the stage
// runner's step when something observes every step); more lets the end of one step and the
// start of the next share one pass over the particles (step-fused/..., 10 per call; the runner
// advances up to k_max_chunk steps per call between the steps something must look at).
void step(benchmark::State& state, std::string scene_name, KernelArg k, int threads, int per_call) {
  // A copy of the built scene: every run starts from the same state and, with the fixed
  // iteration count register_all() sets, steps the same window.
  core::System s = scene(scene_name, k);
  tbb::task_arena arena(threads);
  if (k_window_warmup > 0)
    arena.execute([&] { s.advance(static_cast<std::uint64_t>(k_window_warmup)); });
  const std::size_t builds0 = s.neighbors.rebuild_count();
  double contacts = 0;  // loaded contacts after each call, for the side-by-side with LAMMPS
  double sliding = 0;   // and those at the Coulomb cap
  for (auto _ : state) {
    arena.execute([&] { s.advance(static_cast<std::uint64_t>(per_call)); });
    contacts += double(s.counters.contacts);
    sliding += double(s.counters.sliding);
  }
  state.counters["rebuilds_per_step"] =
      double(s.neighbors.rebuild_count() - builds0) / double(state.iterations() * per_call);
  state.counters["particle-steps/s"] =
      benchmark::Counter(double(s.particles.size()) * double(per_call) * state.iterations(),
                         benchmark::Counter::kIsRate);
  state.counters["bytes_per_particle"] = double(s.column_bytes()) / double(s.particles.size());
  state.counters["pairs_per_particle"] = double(s.pairs.size()) / double(s.particles.size());
  // Loaded contacts per particle (each counted once), averaged over the run: the scene relaxes
  // while it is stepped, and bench/lammps/run prints the same figure for LAMMPS's run.
  state.counters["contacts_per_particle"] =
      contacts / double(state.iterations()) / double(s.particles.size());
  state.counters["sliding_per_particle"] =
      sliding / double(state.iterations()) / double(s.particles.size());
  state.counters["bonds_per_particle"] = double(s.bonds.size()) / double(s.particles.size());
  state.SetLabel(s.kernel_set.name);
}

// Two threads against one on one trajectory, in wall-clock time: two copies of the scene step
// the window in alternating chunks of 10 single steps, one copy on a 1-thread arena and one on a
// 2-thread arena (the states stay bitwise equal, DESIGN §6), so the drift of a shared VM
// between runs seconds or minutes apart falls on both alike. The step/ benchmarks' rates are per
// second of the calling thread's CPU time, which leaves out its waits for the worker (their
// 2-thread over 1-thread ratios can exceed 2); this one times the wall clock of both.
//   two_over_one: wall time at 1 thread over wall time at 2 threads, over the whole window.
void step_threads(benchmark::State& state, std::string scene_name, KernelArg k) {
  core::System s1 = scene(scene_name, k);
  core::System s2 = s1;
  tbb::task_arena a1(1), a2(2);
  if (k_window_warmup > 0) {
    a1.execute([&] { s1.advance(static_cast<std::uint64_t>(k_window_warmup)); });
    a2.execute([&] { s2.advance(static_cast<std::uint64_t>(k_window_warmup)); });
  }
  using clock = std::chrono::steady_clock;
  double t1 = 0, t2 = 0;
  bool first = true;  // which copy goes first in a chunk: alternated
  const auto chunk = [](tbb::task_arena& a, core::System& s) {
    const auto t0 = clock::now();
    a.execute([&] {
      for (int q = 0; q < 10; ++q) s.advance();
    });
    return std::chrono::duration<double>(clock::now() - t0).count();
  };
  for (auto _ : state) {
    if (first) {
      t1 += chunk(a1, s1);
      t2 += chunk(a2, s2);
    } else {
      t2 += chunk(a2, s2);
      t1 += chunk(a1, s1);
    }
    first = !first;
  }
  const double ps = double(s1.particles.size()) * 10.0 * double(state.iterations());
  state.counters["two_over_one"] = t1 / t2;
  state.counters["rate_1_thread"] = ps / t1;
  state.counters["rate_2_threads"] = ps / t2;
  state.counters["same_state"] =
      s1.particles.x == s2.particles.x && s1.particles.vx == s2.particles.vx;
  state.SetLabel(s1.kernel_set.name);
}

// What each skipped feature saves: the contact kernel on the granular scene's pairs with a
// feature set forced (friction and plasticity off or on; periodic always needed here).
void features(benchmark::State& state, const char* isa, int index) {
  core::System& s = scene("granular", k_kernels[2]);
  const kernels::KernelTable t = std::string(isa) == "scalar" ? kernels::kernel_table_scalar()
                                                              : kernels::kernel_table_avx512();
  const kernels::ContactFn fn = t.contact[0][index];
  core::PairList pr = s.pairs;  // a copy: forced features must not alter the shared scene
  pr.set_plastic(true);         // the scene stores no plastic overlap; forced plasticity needs it
  const kernels::PairView pv = pr.view();
  core::ParticleStore p = s.particles;  // a copy: forces written here must not alter the scene
  const kernels::ParticleForces out{p.fx, p.fy, p.fz, p.tx, p.ty, p.tz};
  std::vector<kernels::DeferredForces> deferred;
  const bool torques = (index & 1) != 0;
  core::MaterialTable mt = s.materials;
  for (auto& y : mt.yield_stress) y = 1e12;  // plastic branch evaluated, never taken
  const kernels::ContactTables tab{s.kn_const,  s.kn_per_r,      s.ks_const,   s.ks_per_r,
                                   mt.friction, mt.yield_stress, mt.hardening, mt.n};
  const auto view = core::particle_view(s.particles);
  for (auto _ : state)
    core::run_force_blocks<kernels::ContactStats>(
        p.size(), core::k_force_block, pr.i, pr.j, true, out, true, torques, deferred,
        [&](const kernels::ForceSink& sink, auto lo, auto hi) {
          return fn(view, pv, sink, tab, s.domain.length(0), s.domain.length(1), 0.0, lo, hi);
        });
  state.counters["contacts/s"] =
      benchmark::Counter(double(pr.size()) * state.iterations(), benchmark::Counter::kIsRate);
}

// The machine's streaming bandwidth, the bound of a streamed kernel: STREAM's triad
// a = b + s c over three 24 MB arrays (the size of the step's per-pair columns), counted as
// STREAM counts it, 24 B per element (the write-allocate read of `a` not included).
void stream(benchmark::State& state, int threads) {
  constexpr std::size_t n = 3'000'000;
  static core::AlignedVector<double> a(n, 0.0), b(n, 1.0), c(n, 2.0);
  tbb::task_arena arena(threads);
  for (auto _ : state) {
    arena.execute([&] {
      core::for_blocks(n, [&](std::size_t lo, std::size_t hi) {
        for (std::size_t k = lo; k < hi; ++k) a[k] = b[k] + 3.0 * c[k];
      });
    });
    benchmark::DoNotOptimize(a.data());
    benchmark::ClobberMemory();
  }
  state.counters["bytes/s"] =
      benchmark::Counter(24.0 * double(n) * state.iterations(), benchmark::Counter::kIsRate);
}

void register_all() {
  for (int th : {1, 2})
    benchmark::RegisterBenchmark(("memory/stream/threads:" + std::to_string(th)).c_str(), stream,
                                 th)
        ->Unit(benchmark::kMillisecond);
  for (const auto& k : k_kernels)
    for (int th : {1, 2}) {
      const std::string suffix = std::string(k.label) + "/threads:" + std::to_string(th);
      if (!kernels::isa_supported(kernels::parse_isa(k.isa))) continue;
      benchmark::RegisterBenchmark(("contacts/" + suffix).c_str(), contacts, k, th)
          ->Unit(benchmark::kMillisecond);
      benchmark::RegisterBenchmark(("bonds/" + suffix).c_str(), bonds, k, th)
          ->Unit(benchmark::kMillisecond);
      if (k.prec == kernels::Precision::f64)
        benchmark::RegisterBenchmark(("contacts-fulllist/" + suffix).c_str(), contacts_full, k, th)
            ->Unit(benchmark::kMillisecond);
      // Float steps too: history and bond state stored in float (issue Step 8 item 3).
      for (const char* scene_name : {"granular", "bonded"}) {
        benchmark::RegisterBenchmark(("step/" + std::string(scene_name) + "/" + suffix).c_str(),
                                     step, scene_name, k, th, 1)
            ->Iterations(k_window_steps)
            ->Unit(benchmark::kMillisecond);
        benchmark::RegisterBenchmark(
            ("step-fused/" + std::string(scene_name) + "/" + suffix).c_str(), step, scene_name, k,
            th, 10)
            ->Iterations(std::max(1L, k_window_steps / 10))
            ->Unit(benchmark::kMillisecond);
      }
      // A scene that stores no spin or torque columns (issue Step 8 item 2), and the same scene
      // with them kept and integrated (as before): the saving, measured in one run.
      for (const char* scene_name : {"granular-frictionless", "granular-frictionless-kept"})
        benchmark::RegisterBenchmark(("step/" + std::string(scene_name) + "/" + suffix).c_str(),
                                     step, scene_name, k, th, 1)
            ->Iterations(k_window_steps)
            ->Unit(benchmark::kMillisecond);
      if (th == 1)
        for (const char* scene_name : {"granular", "bonded"})
          benchmark::RegisterBenchmark(
              ("step-threads/" + std::string(scene_name) + "/" + std::string(k.label)).c_str(),
              step_threads, scene_name, k)
              ->Iterations(std::max(1L, k_window_steps / 10))
              ->Unit(benchmark::kMillisecond);
      // 200 steps per call, so that a call includes the neighbour rebuilds (and their history
      // archive) at the scene's own rate: for instruction counts (callgrind) per particle-step.
      benchmark::RegisterBenchmark(("step-long/granular-frictionless/" + suffix).c_str(), step,
                                   "granular-frictionless", k, th, 200)
          ->Unit(benchmark::kMillisecond);
    }
  for (const char* isa : {"scalar", "avx512"}) {
    if (!kernels::isa_supported(kernels::parse_isa(isa))) continue;
    const std::pair<int, const char*> sets[] = {
        {4, "periodic"}, {5, "friction+periodic"}, {7, "friction+plasticity+periodic"}};
    for (const auto& [index, name] : sets)
      benchmark::RegisterBenchmark((std::string("contacts-features/") + isa + "/" + name).c_str(),
                                   features, isa, index)
          ->Unit(benchmark::kMillisecond);
  }
}

}  // namespace

int main(int argc, char** argv) {
  register_all();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
