#include "core/model/pairs.hpp"

#include <algorithm>

#include "core/step/parallel.hpp"

namespace fracdem::core {

void PairList::clear() { resize(0); }

void PairList::resize(std::size_t n) {
  for (auto* c : {&i, &j}) c->resize(n, 0);
  for (auto* c : {&sx, &sy}) c->resize(n, 0);
  for (auto* c : {&fs_x, &fs_y, &fs_z}) c->resize(n, 0.0);
  if (plastic) u_p.resize(n, 0.0);
  active.resize(n, 0);
}

void PairList::set_plastic(bool with_plastic) {
  plastic = with_plastic;
  if (plastic)
    u_p.resize(size(), 0.0);
  else
    u_p.release();
}

void PairList::set_single(bool with_float) {
  for (auto* c : {&fs_x, &fs_y, &fs_z, &u_p}) c->set_single(with_float);
}

void PairList::push(std::uint32_t pi, std::uint32_t pj, int shift_x, int shift_y) {
  const std::size_t k = size();
  resize(k + 1);
  i[k] = pi;
  j[k] = pj;
  sx[k] = static_cast<std::int8_t>(shift_x);
  sy[k] = static_cast<std::int8_t>(shift_y);
}

void HistoryArchive::record(const PairList& pairs, std::span<const ParticleId> ids) {
  ParticleId top = 0;
  for (std::size_t k = 0; k < pairs.size(); ++k)
    if (pairs.active[k]) top = std::max({top, ids[pairs.i[k]], ids[pairs.j[k]]});
  start_.assign(pairs.size() > 0 ? std::size_t{top} + 2 : 1, 0);
  for (std::size_t k = 0; k < pairs.size(); ++k)
    if (pairs.active[k]) ++start_[std::min(ids[pairs.i[k]], ids[pairs.j[k]]) + 1];
  for (std::size_t a = 1; a < start_.size(); ++a) start_[a] += start_[a - 1];
  entries_.resize(start_.back());
  std::vector<std::uint32_t> fill(start_.begin(), start_.end() - 1);
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    if (!pairs.active[k]) continue;
    const ParticleId a = ids[pairs.i[k]], b = ids[pairs.j[k]];
    entries_[fill[std::min(a, b)]++] = {
        std::max(a, b), b, pairs.fs_x[k], pairs.fs_y[k], pairs.fs_z[k], pairs.plastic_overlap(k)};
  }
}

std::size_t HistoryArchive::restore(PairList& pairs, std::span<const ParticleId> ids) const {
  if (entries_.empty()) return 0;
  // Each pair looks up and writes only its own history: blocks run in parallel.
  std::size_t found = 0;
  for (std::size_t c : map_blocks<std::size_t>(pairs.size(), [&](std::size_t lo, std::size_t hi) {
         std::size_t n = 0;
         for (std::size_t k = lo; k < hi; ++k) {
           const ParticleId a = ids[pairs.i[k]], b = ids[pairs.j[k]];
           const ParticleId low = std::min(a, b), high = std::max(a, b);
           if (std::size_t{low} + 1 >= start_.size()) continue;
           for (std::uint32_t e = start_[low]; e < start_[low + 1]; ++e) {
             const Entry& h = entries_[e];
             if (h.other != high) continue;
             const double sign = h.id_j == b ? 1.0 : -1.0;
             pairs.fs_x[k] = sign * h.fs_x;
             pairs.fs_y[k] = sign * h.fs_y;
             pairs.fs_z[k] = sign * h.fs_z;
             if (pairs.plastic) pairs.u_p[k] = h.u_p;
             pairs.active[k] = 1;
             ++n;
             break;
           }
         }
         return n;
       }))
    found += c;
  return found;
}

}  // namespace fracdem::core
