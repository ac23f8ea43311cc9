// Neighbour-list build throughput (particles/s) for 100k spheres at a solid fraction of 0.6,
// on Morton-sorted and on shuffled input, so that the benefit of sorting is measured.
// Centres are uniform random (a Poisson cloud at the number density of a 0.6 pack), which gives
// the candidate density of a dense pack: ~5.6 neighbours within 2R + skin per particle.
#include <benchmark/benchmark.h>

#include <cmath>
#include <numeric>
#include <random>

#include "core/model/bonds.hpp"
#include "core/step/neighbor_search.hpp"

using namespace fracdem::core;

namespace {

constexpr std::size_t k_n = 100'000;
constexpr double k_radius = 0.2e-3;
constexpr double k_fraction = 0.6;
constexpr double k_skin = 0.1 * k_radius;

struct Scene {
  ParticleStore p;
  Domain d;
};

Scene make_scene(bool sorted) {
  Scene s;
  const double edge = std::cbrt(k_n * 4.0 / 3.0 * M_PI * std::pow(k_radius, 3) / k_fraction);
  s.d.hi = {edge, edge, edge};
  s.d.periodic_x = s.d.periodic_y = true;
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(0.0, edge);
  for (std::size_t k = 0; k < k_n; ++k) s.p.add(u(rng), u(rng), u(rng), k_radius, 2650, 0);
  if (sorted) {
    PairList pairs;
    NeighborSearch ns({k_skin, ReorderPolicy::every, 1});
    ns.rebuild(s.p, s.d, pairs, nullptr);
  } else {
    std::vector<std::uint32_t> perm(k_n);
    std::iota(perm.begin(), perm.end(), 0u);
    std::shuffle(perm.begin(), perm.end(), rng);
    s.p.permute(perm);
  }
  return s;
}

void run(benchmark::State& state, bool sorted, ReorderPolicy policy) {
  Scene s = make_scene(sorted);
  PairList pairs;
  std::size_t n_pairs = 0;
  for (auto _ : state) {
    state.PauseTiming();
    ParticleStore p = s.p;  // every iteration starts from the same input order
    NeighborSearch ns({k_skin, policy, 1});
    state.ResumeTiming();
    n_pairs = ns.rebuild(p, s.d, pairs, nullptr).pairs;
    benchmark::DoNotOptimize(pairs.i.data());
  }
  state.counters["particles/s"] = benchmark::Counter(static_cast<double>(k_n) * state.iterations(),
                                                     benchmark::Counter::kIsRate);
  state.counters["pairs_per_particle"] = static_cast<double>(n_pairs) / k_n;
  state.SetLabel("N=100000 phi=0.6 skin=0.1R periodic_xy");
}

// What a step with breaks pays to give the broken bonds' pairs back to the contact pass
// (release_bonded, core/model/pairs.hpp): the sorted 100k scene, a bond on every other pair,
// `state.range(0)` bonds broken (spread over the list). Timed on a copy of the carried list.
void release(benchmark::State& state) {
  Scene s = make_scene(true);
  PairList pairs;
  NeighborSearch ns({k_skin, ReorderPolicy::never, 1});
  ns.rebuild(s.p, s.d, pairs, nullptr);
  BondList bonds;
  for (std::size_t k = 0; k < pairs.size(); k += 2) bonds.add(pairs.i[k], pairs.j[k], s.p, 0, 1e-4);
  bonds.update_shifts(s.p, s.d);
  carry_bonded(pairs, bonds);
  std::vector<std::uint8_t> keep(bonds.size(), 1);
  const auto broken = static_cast<std::size_t>(state.range(0));
  for (std::size_t b = 0; b < broken; ++b) keep[(2 * b + 1) * bonds.size() / (2 * broken)] = 0;
  for (auto _ : state) {
    state.PauseTiming();
    PairList l = pairs;
    state.ResumeTiming();
    release_bonded(l, keep);
    benchmark::DoNotOptimize(l.i.data());
  }
  state.counters["pairs"] = static_cast<double>(pairs.size());
  state.counters["pairs/s"] = benchmark::Counter(
      static_cast<double>(pairs.size()) * state.iterations(), benchmark::Counter::kIsRate);
}

}  // namespace

BENCHMARK(release)->Name("pairs/release_bonded")->Arg(1)->Arg(64)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run, sorted, true, ReorderPolicy::never)
    ->Name("neighbors/sorted")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run, shuffled, false, ReorderPolicy::never)
    ->Name("neighbors/shuffled")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run, shuffled_reorder, false, ReorderPolicy::every)
    ->Name("neighbors/shuffled+reorder")
    ->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
