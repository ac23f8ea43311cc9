#include "core/pairs.hpp"

#include <algorithm>

#include "core/gather_index.hpp"
#include "core/parallel.hpp"

#include <tbb/parallel_sort.h>

namespace fracdem::core {

void PairList::clear() {
  for (auto* c : {&i, &j}) c->clear();
  for (auto* c : {&sx, &sy}) c->clear();
  for (auto* c : {&fs_x, &fs_y, &fs_z, &u_p}) c->clear();
  active.clear();
}

void PairList::push(std::uint32_t pi, std::uint32_t pj, int shift_x, int shift_y) {
  i.push_back(pi);
  j.push_back(pj);
  sx.push_back(static_cast<std::int8_t>(shift_x));
  sy.push_back(static_cast<std::int8_t>(shift_y));
  fs_x.push_back(0.0);
  fs_y.push_back(0.0);
  fs_z.push_back(0.0);
  u_p.push_back(0.0);
  active.push_back(0);
}

void PairList::build_csr(std::size_t n) { build_gather_index(n, i, j, csr_start, csr_entry); }

void HistoryArchive::record(const PairList& pairs, std::span<const ParticleId> ids) {
  entries_.clear();
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    if (!pairs.active[k]) continue;
    const ParticleId a = ids[pairs.i[k]], b = ids[pairs.j[k]];
    entries_.push_back(
        {pair_key(a, b), b, pairs.fs_x[k], pairs.fs_y[k], pairs.fs_z[k], pairs.u_p[k]});
  }
  // Keys are unique (one pair per id pair), so the parallel sort's order is the serial one.
  tbb::parallel_sort(entries_.begin(), entries_.end(),
                     [](const Entry& l, const Entry& r) { return l.key < r.key; });
}

std::size_t HistoryArchive::restore(PairList& pairs, std::span<const ParticleId> ids) const {
  if (entries_.empty()) return 0;
  // Each pair looks up and writes only its own history: blocks run in parallel.
  std::size_t found = 0;
  for (std::size_t c : map_blocks<std::size_t>(pairs.size(), [&](std::size_t lo, std::size_t hi) {
         std::size_t n = 0;
         for (std::size_t k = lo; k < hi; ++k) {
           const ParticleId a = ids[pairs.i[k]], b = ids[pairs.j[k]];
           const std::uint64_t key = pair_key(a, b);
           auto it = std::lower_bound(entries_.begin(), entries_.end(), key,
                                      [](const Entry& e, std::uint64_t v) { return e.key < v; });
           if (it == entries_.end() || it->key != key) continue;
           const double sign = it->id_j == b ? 1.0 : -1.0;
           pairs.fs_x[k] = sign * it->fs_x;
           pairs.fs_y[k] = sign * it->fs_y;
           pairs.fs_z[k] = sign * it->fs_z;
           pairs.u_p[k] = it->u_p;
           pairs.active[k] = 1;
           ++n;
         }
         return n;
       }))
    found += c;
  return found;
}

}  // namespace fracdem::core
