#include "core/model/pairs.hpp"

#include <algorithm>

#include "core/step/parallel.hpp"

namespace fracdem::core {

void PairList::clear() { resize(0); }

void PairList::resize(std::size_t n) {
  for (auto* c : {&i, &j}) c->resize(n, 0);
  for (auto* c : {&sx, &sy}) c->resize(n, 0);
  if (friction)
    for (auto* c : {&fs_x, &fs_y, &fs_z}) c->resize(n, 0.0);
  if (plastic) u_p.resize(n, 0.0);
  active.resize(n, 0);
}

void PairList::set_friction(bool with_friction) {
  friction = with_friction;
  for (auto* c : {&fs_x, &fs_y, &fs_z}) c->store_if(friction, size());
}

void PairList::set_plastic(bool with_plastic) {
  plastic = with_plastic;
  u_p.store_if(plastic, size());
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
  fs_ = !pairs.fs_x.empty();
  up_ = !pairs.u_p.empty();
  stride_ = (fs_ ? 3 : 0) + (up_ ? 1 : 0);
  if (stride_ == 0) {  // no history to carry: hold nothing
    std::vector<std::uint32_t>().swap(start_);
    std::vector<Entry>().swap(entries_);
    values_.release();
    return;
  }
  values_.set_single(pairs.fs_x.empty() ? pairs.u_p.single() : pairs.fs_x.single());
  ParticleId top = 0;
  for (std::size_t k = 0; k < pairs.size(); ++k)
    if (pairs.active[k]) top = std::max({top, ids[pairs.i[k]], ids[pairs.j[k]]});
  start_.assign(pairs.size() > 0 ? std::size_t{top} + 2 : 1, 0);
  for (std::size_t k = 0; k < pairs.size(); ++k)
    if (pairs.active[k]) ++start_[std::min(ids[pairs.i[k]], ids[pairs.j[k]]) + 1];
  for (std::size_t a = 1; a < start_.size(); ++a) start_[a] += start_[a - 1];
  entries_.resize(start_.back());
  values_.resize(start_.back() * stride_);
  std::vector<std::uint32_t> fill(start_.begin(), start_.end() - 1);
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    if (!pairs.active[k]) continue;
    const ParticleId a = ids[pairs.i[k]], b = ids[pairs.j[k]];
    const std::uint32_t e = fill[std::min(a, b)]++;
    entries_[e] = {std::max(a, b), b};
    std::size_t v = e * stride_;
    if (fs_)
      for (const StateColumn* c : {&pairs.fs_x, &pairs.fs_y, &pairs.fs_z})
        values_.set(v++, (*c)[k]);
    if (up_) values_.set(v, pairs.u_p[k]);
  }
}

std::size_t HistoryArchive::bytes() const {
  return start_.capacity() * sizeof(start_[0]) + entries_.capacity() * sizeof(Entry) +
         values_.bytes();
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
             // A column the archive holds and the list does not (friction or plasticity
             // switched off in between) is dropped; one the list has and the archive does not
             // keeps its zeros (System::fit_columns made it).
             std::size_t v = e * stride_;
             if (fs_) {
               const double sign = h.id_j == b ? 1.0 : -1.0;
               if (!pairs.fs_x.empty())
                 for (StateColumn* c : {&pairs.fs_x, &pairs.fs_y, &pairs.fs_z})
                   (*c)[k] = sign * values_[v++];
               else
                 v += 3;
             }
             if (up_ && !pairs.u_p.empty()) pairs.u_p[k] = values_[v];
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
