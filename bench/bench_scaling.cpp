// Full-step cost against the particle count (issue Step 8, item 4), LAMMPS on the same granular
// scene side by side (item 5), and this machine's arithmetic peak for the roofline
// (bench/report.py). Names are stable across commits:
//   step/<scene>/<kernel>/threads:<n>/n:<nominal count>   (the scenes of bench/scene.hpp on a
//       lattice of side round(cbrt(count)): 10648, 97336, 1000000 and 2000376 spheres);
//   lammps/granular/threads:1   (bench/lammps/run, when $FRACDEM_BENCH_LAMMPS names it);
//   compute/fma/<isa>/threads:1 (register-resident fused multiply-adds, flops/s).
// $FRACDEM_BENCH_SIZES (comma-separated counts, default 10000,100000) picks the sizes, so that
// the default `./fracdem bench` stays short; `./fracdem bench scaling` runs all four.
//
// One benchmark iteration is 100 steps (a neighbour rebuild comes every ~50-70 steps on these
// scenes, so each iteration includes one or two at the scene's own rate; at 2M particles one
// iteration is the whole repetition, and a timed loop of two or three steps would include a
// rebuild or not by chance). $FRACDEM_BENCH_STEPS overrides it (the smoke test's few steps).
#include <benchmark/benchmark.h>
#include <immintrin.h>
#include <malloc.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "bench/scene.hpp"

using namespace fracdem;

namespace {

std::vector<long> sizes() {
  const char* e = std::getenv("FRACDEM_BENCH_SIZES");
  std::vector<long> out;
  std::stringstream in(e && *e ? e : "10000,100000");
  for (std::string item; std::getline(in, item, ',');)
    if (const long n = std::atol(item.c_str()); n > 0) out.push_back(n);
  return out;
}

long steps_per_iteration() {
  const char* e = std::getenv("FRACDEM_BENCH_STEPS");
  return e && std::atol(e) > 0 ? std::atol(e) : 100;
}

int side_of(long n) { return std::max(4, int(std::lround(std::cbrt(double(n))))); }

// Heap bytes in use (glibc: small-chunk arena plus mmapped chunks) and the columns of 2 MiB and
// more, which core::AlignedAllocator maps itself on huge pages.
std::size_t heap_in_use() {
  const struct mallinfo2 m = mallinfo2();
  return m.uordblks + m.hblkhd + core::huge_bytes_in_use();
}

struct Scene {
  core::System s;
  std::size_t heap_bytes = 0;  // every allocation the scene holds after its warm-up steps
};

// Scenes (bench/scene.hpp: "granular", "granular-frictionless", "bonded") are built once per
// (scene, kernel, size) and kept across the interleaved repetitions, so each repetition
// continues the motion where the last one stopped.
Scene& scene(const std::string& name, const char* kernel, kernels::Precision prec, long n) {
  static std::map<std::string, std::unique_ptr<Scene>> cache;
  auto& slot = cache[name + "/" + kernel + (prec == kernels::Precision::f32 ? "-f32/" : "/") +
                     std::to_string(n)];
  if (!slot) {
    const std::size_t before = heap_in_use();
    slot = std::make_unique<Scene>();
    slot->s = bench::make_scene(name == "bonded", kernel, prec, side_of(n),
                                name == "granular-frictionless");
    slot->heap_bytes = heap_in_use() - before;
  }
  return *slot;
}

// The columns' own bytes (padded length, not capacity: a Morton reorder swaps buffers between
// columns of one type, so a column's capacity depends on which columns the scene stores; the
// heap counter above measures what is allocated).
template <class Columns>
std::size_t column_bytes(Columns&& for_each) {
  std::size_t bytes = 0;
  auto add = [&](const auto& v) { bytes += v.size() * sizeof(v[0]); };
  for_each(add);
  return bytes;
}

void step(benchmark::State& state, std::string scene_name, const char* kernel,
          kernels::Precision prec, int threads, long n) {
  Scene& sc = scene(scene_name, kernel, prec, n);
  core::System& s = sc.s;
  tbb::task_arena arena(threads);
  const std::size_t builds0 = s.neighbors.rebuild_count();
  const long k = steps_per_iteration();
  double contacts = 0;  // loaded contacts summed over the steps
  for (auto _ : state)
    arena.execute([&] {
      for (long q = 0; q < k; ++q) {
        s.advance();
        contacts += double(s.counters.contacts);
      }
    });
  const double np = double(s.particles.size()), steps = double(k) * double(state.iterations());
  state.counters["particle-steps/s"] = benchmark::Counter(np * steps, benchmark::Counter::kIsRate);
  // Seconds per particle-step (the inverse rate), the figure that should stay flat with n.
  state.counters["s_per_particle_step"] =
      benchmark::Counter(np * steps, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["steps"] = steps;
  state.counters["particles"] = np;
  state.counters["rebuilds_per_step"] = double(s.neighbors.rebuild_count() - builds0) / steps;
  state.counters["pairs_per_particle"] = double(s.pairs.size()) / np;
  // Loaded contacts per particle (each counted once), averaged over the steps: scenes of other
  // sizes are compared at equal contact density and rebuild rate.
  state.counters["contacts_per_particle"] = contacts / steps / np;
  state.counters["bonds_per_particle"] = double(s.bonds.size()) / np;
  // State size: every heap byte the scene holds (particle, pair, history and bond columns,
  // per-item outputs, scratch and the neighbour grid), and the particle and bond columns alone.
  state.counters["bytes_per_particle"] = double(sc.heap_bytes) / np;
  state.counters["particle_bytes_per_particle"] =
      double(column_bytes([&](auto add) { s.particles.for_each_column(add, add); })) / np;
  state.counters["bond_bytes_per_particle"] =
      double(column_bytes([&](auto add) { s.bonds.for_each_column(add, add, add); })) / np;
  // The pairs' contact history (shear force, plastic overlap): float or double per precision.
  std::size_t history = 0;
  for (const auto* c : {&s.pairs.fs_x, &s.pairs.fs_y, &s.pairs.fs_z, &s.pairs.u_p})
    history += c->bytes();
  state.counters["history_bytes_per_particle"] = double(history) / np;
  state.counters["dt"] = s.dt;
  state.SetLabel(s.kernel_set.name);
}

// LAMMPS on the granular scene: one run of bench/lammps/run per repetition; its own loop time
// of the timed run is the iteration time, so that the interleaved rounds pair it with the
// fracdem steps of the same minutes.
void lammps(benchmark::State& state, std::string script) {
  for (auto _ : state) {
    FILE* f = popen((script + " --raw 2>&1").c_str(), "r");
    if (!f) {
      state.SkipWithError("cannot start bench/lammps/run");
      return;
    }
    std::string out;
    char buf[512];
    while (std::fgets(buf, sizeof buf, f)) out += buf;
    const int rc = pclose(f);
    double t = 0, steps = 0, atoms = 0, builds = 0, neighs = 0, dt = 0;
    const auto pos = out.find("lammps-raw:");
    if (rc != 0 || pos == std::string::npos ||
        std::sscanf(out.c_str() + pos,
                    "lammps-raw: loop_time=%lf steps=%lf atoms=%lf builds=%lf neighs=%lf dt=%lf",
                    &t, &steps, &atoms, &builds, &neighs, &dt) != 6 ||
        t <= 0) {
      state.SkipWithError(("bench/lammps/run failed: " + out.substr(0, 400)).c_str());
      return;
    }
    state.SetIterationTime(t);
    state.counters["particle-steps/s"] = steps * atoms / t;
    state.counters["s_per_particle_step"] = t / (steps * atoms);
    state.counters["particles"] = atoms;
    state.counters["rebuilds_per_step"] = builds / steps;
    state.counters["pairs_per_particle"] = neighs;  // LAMMPS' half list, as fracdem's pairs
    state.counters["dt"] = dt;
  }
  state.SetLabel("lammps gran/hooke/history");
}

// Peak arithmetic: 16 independent chains of fused multiply-adds (two FMA ports with a 4-cycle
// latency need 8), in registers, counted as 2 flops per lane.
__attribute__((target("avx512f"))) void fma_avx512(benchmark::State& state) {
  __m512d acc[16];
  for (int k = 0; k < 16; ++k) acc[k] = _mm512_set1_pd(1.0 + 1e-3 * k);
  const __m512d a = _mm512_set1_pd(0.999999), b = _mm512_set1_pd(1e-7);
  constexpr long inner = 1 << 16;
  for (auto _ : state) {
    for (long r = 0; r < inner; ++r)
      for (auto& c : acc) c = _mm512_fmadd_pd(c, a, b);
    for (auto& c : acc) benchmark::DoNotOptimize(c);
  }
  state.counters["flops/s"] =
      benchmark::Counter(2.0 * 8 * 16 * inner * state.iterations(), benchmark::Counter::kIsRate);
}

__attribute__((target("avx2,fma"))) void fma_avx2(benchmark::State& state) {
  __m256d acc[16];
  for (int k = 0; k < 16; ++k) acc[k] = _mm256_set1_pd(1.0 + 1e-3 * k);
  const __m256d a = _mm256_set1_pd(0.999999), b = _mm256_set1_pd(1e-7);
  constexpr long inner = 1 << 16;
  for (auto _ : state) {
    for (long r = 0; r < inner; ++r)
      for (auto& c : acc) c = _mm256_fmadd_pd(c, a, b);
    for (auto& c : acc) benchmark::DoNotOptimize(c);
  }
  state.counters["flops/s"] =
      benchmark::Counter(2.0 * 4 * 16 * inner * state.iterations(), benchmark::Counter::kIsRate);
}

void register_all() {
  if (kernels::isa_supported(kernels::parse_isa("avx512")))
    benchmark::RegisterBenchmark("compute/fma/avx512/threads:1", fma_avx512);
  if (kernels::isa_supported(kernels::parse_isa("avx2")))
    benchmark::RegisterBenchmark("compute/fma/avx2/threads:1", fma_avx2);
  const char* widest = kernels::isa_supported(kernels::parse_isa("avx512")) ? "avx512" : "avx2";
  for (const long n : sizes()) {
    for (const char* scene_name : {"granular", "bonded"})
      for (const auto prec : {kernels::Precision::f64, kernels::Precision::f32})
        for (const char* kernel : {"scalar", widest}) {
          // The scalar reference is the LAMMPS and SIMD yardstick at the 100k scene; larger
          // scenes time only the widest kernel. Float (history and bond state stored in
          // float, issue Step 8 item 3) is the same list with "-f32" after the kernel.
          if (std::string(kernel) == "scalar" && n > 100000) continue;
          if (!kernels::isa_supported(kernels::parse_isa(kernel))) continue;
          const std::string name = std::string("step/") + scene_name + "/" + kernel +
                                   (prec == kernels::Precision::f32 ? "-f32" : "") +
                                   "/threads:1/n:" + std::to_string(n);
          benchmark::RegisterBenchmark(name.c_str(), step, scene_name, kernel, prec, 1, n)
              ->Unit(benchmark::kMillisecond);
        }
    // No spin or torque columns (issue Step 8 item 2): the widest kernel, double.
    if (kernels::isa_supported(kernels::parse_isa(widest)))
      benchmark::RegisterBenchmark((std::string("step/granular-frictionless/") + widest +
                                    "/threads:1/n:" + std::to_string(n))
                                       .c_str(),
                                   step, "granular-frictionless", widest, kernels::Precision::f64,
                                   1, n)
          ->Unit(benchmark::kMillisecond);
  }
  if (const char* script = std::getenv("FRACDEM_BENCH_LAMMPS"); script && *script)
    benchmark::RegisterBenchmark("lammps/granular/threads:1", lammps, std::string(script))
        ->Iterations(1)  // one LAMMPS run per repetition; report.py drops the name's suffixes
        ->UseManualTime()
        ->Unit(benchmark::kMillisecond);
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
