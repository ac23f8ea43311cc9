#include "core/model/pairs.hpp"

#include <algorithm>
#include <ranges>
#include <stdexcept>
#include <type_traits>
#include <utility>

#include "core/model/bonds.hpp"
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
  carried = 0;
}

kernels::PairView PairList::view(std::size_t begin, std::size_t n) {
  return {std::span<const std::uint32_t>(i).subspan(begin, n),
          std::span<const std::uint32_t>(j).subspan(begin, n),
          std::span<const std::int8_t>(sx).subspan(begin, n),
          std::span<const std::int8_t>(sy).subspan(begin, n),
          fs_x.view().sub(begin, n),
          fs_y.view().sub(begin, n),
          fs_z.view().sub(begin, n),
          u_p.view().sub(begin, n),
          std::span<std::uint8_t>(active).subspan(begin, n)};
}

namespace {

constexpr std::uint32_t k_no_pair = 0xffffffffu;

std::uint64_t ends_key(std::uint32_t a, std::uint32_t b) {
  return std::uint64_t{std::min(a, b)} << 32 | std::max(a, b);
}

// How many of the first n pairs (ascending (i, j), i < j) have ends below `key`, or with
// `or_equal` up to it: by bisection.
std::size_t pairs_before(const PairList& pairs, std::size_t n, std::uint64_t key, bool or_equal) {
  const auto first = std::views::iota(std::size_t{0}, n);
  const auto q = std::ranges::partition_point(first, [&](std::size_t k) {
    const std::uint64_t e = ends_key(pairs.i[k], pairs.j[k]);
    return or_equal ? e <= key : e < key;
  });
  return static_cast<std::size_t>(q - first.begin());
}

// A list of the same columns and precision whose pair t is pair src[t] of `from`, turned round
// where turn[t] (i and j swapped, image shifts and F_s negated); src[t] = k_no_pair leaves pair
// t empty (ends 0, no history: the caller sets its ends).
PairList gathered(const PairList& from, std::span<const std::uint32_t> src,
                  std::span<const std::uint8_t> turn) {
  PairList out;
  out.friction = from.friction;
  out.plastic = from.plastic;
  out.set_single(from.fs_x.single());
  out.resize(src.size());
  const bool fs = !from.fs_x.empty() && !out.fs_x.empty();
  const bool up = !from.u_p.empty() && !out.u_p.empty();
  for_blocks(src.size(), [&](std::size_t begin, std::size_t end) {
    for (std::size_t t = begin; t < end; ++t) {
      const std::uint32_t q = src[t];
      if (q == k_no_pair) continue;
      const bool r = turn[t] != 0;
      out.i[t] = r ? from.j[q] : from.i[q];
      out.j[t] = r ? from.i[q] : from.j[q];
      out.sx[t] = static_cast<std::int8_t>(r ? -from.sx[q] : from.sx[q]);
      out.sy[t] = static_cast<std::int8_t>(r ? -from.sy[q] : from.sy[q]);
      if (fs) {
        const double sign = r ? -1.0 : 1.0;
        out.fs_x.set(t, sign * from.fs_x[q]);
        out.fs_y.set(t, sign * from.fs_y[q]);
        out.fs_z.set(t, sign * from.fs_z[q]);
      }
      if (up) out.u_p.set(t, from.u_p[q]);
      out.active[t] = from.active[q];
    }
  });
  return out;
}

// f(column of a, the same column of b) for every stored column of two lists of one layout and
// precision (the state columns as the vectors they store).
template <class F>
void each_column_pair(PairList& a, const PairList& b, F&& f) {
  f(a.i, b.i);
  f(a.j, b.j);
  f(a.sx, b.sx);
  f(a.sy, b.sy);
  f(a.active, b.active);
  for (auto [ca, cb] : {std::pair{&a.fs_x, &b.fs_x}, std::pair{&a.fs_y, &b.fs_y},
                        std::pair{&a.fs_z, &b.fs_z}, std::pair{&a.u_p, &b.u_p}}) {
    if (ca->empty() || cb->empty()) continue;
    ca->visit([&](auto& va) {
      cb->visit([&](const auto& vb) {
        if constexpr (std::is_same_v<std::decay_t<decltype(va)>, std::decay_t<decltype(vb)>>)
          f(va, vb);
      });
    });
  }
}

// The list without its bonded section: the bonded pairs turned round to i < j and merged into
// the unbonded ones' ascending (i, j) order, an unbonded pair before a bonded one of the same
// ends and bonded ones in bond order.
PairList merged(const PairList& pairs) {
  const std::size_t nf = pairs.free_count(), nb = pairs.carried;
  std::vector<std::uint32_t> freed(nb);
  for (std::size_t k = 0; k < nb; ++k) freed[k] = static_cast<std::uint32_t>(nf + k);
  const auto key = [&](std::uint32_t q) { return ends_key(pairs.i[q], pairs.j[q]); };
  std::stable_sort(freed.begin(), freed.end(),
                   [&](std::uint32_t a, std::uint32_t b) { return key(a) < key(b); });
  std::vector<std::uint32_t> src;
  std::vector<std::uint8_t> turn;
  src.reserve(pairs.size());
  turn.reserve(pairs.size());
  const auto take_freed = [&](std::uint32_t q) {
    src.push_back(q);
    turn.push_back(pairs.i[q] > pairs.j[q]);
  };
  std::size_t f = 0;
  for (std::uint32_t t = 0; t < nf; ++t) {
    for (; f < freed.size() && key(freed[f]) < key(t); ++f) take_freed(freed[f]);
    src.push_back(t);
    turn.push_back(0);
  }
  for (; f < freed.size(); ++f) take_freed(freed[f]);
  return gathered(pairs, src, turn);
}

}  // namespace

void carry_bonded(PairList& pairs, const BondList& bonds) {
  if (pairs.carried != 0) throw std::logic_error("carry_bonded: the list has a bonded section");
  const std::size_t np = pairs.size(), nb = bonds.size();
  if (nb == 0) return;
  // Bond k's pair: the same ends and image, looked up by bisection in the (i, j) order.
  std::vector<std::uint32_t> found(nb, k_no_pair);
  for_blocks(nb, [&](std::size_t begin, std::size_t end) {
    for (std::size_t k = begin; k < end; ++k) {
      const std::uint32_t bi = bonds.i[k], bj = bonds.j[k];
      const bool turned = bi > bj;
      const int sx = turned ? -bonds.sx[k] : bonds.sx[k], sy = turned ? -bonds.sy[k] : bonds.sy[k];
      const std::uint64_t want = ends_key(bi, bj);
      for (std::size_t q = pairs_before(pairs, np, want, false);
           q < np && ends_key(pairs.i[q], pairs.j[q]) == want; ++q)
        if (pairs.sx[q] == sx && pairs.sy[q] == sy) {
          found[k] = static_cast<std::uint32_t>(q);
          break;
        }
    }
  });
  std::vector<std::uint8_t> taken(np, 0);
  for (std::uint32_t& q : found) {  // two bonds of one pair: the second gets an empty one
    if (q == k_no_pair) continue;
    if (taken[q])
      q = k_no_pair;
    else
      taken[q] = 1;
  }
  std::vector<std::uint32_t> src;
  std::vector<std::uint8_t> turn;
  src.reserve(np + nb);
  turn.reserve(np + nb);
  for (std::uint32_t q = 0; q < np; ++q)
    if (!taken[q]) {
      src.push_back(q);
      turn.push_back(0);
    }
  const std::size_t nf = src.size();
  for (std::size_t k = 0; k < nb; ++k) {
    src.push_back(found[k]);
    turn.push_back(found[k] != k_no_pair && pairs.i[found[k]] != bonds.i[k]);
  }
  PairList out = gathered(pairs, src, turn);
  for (std::size_t k = 0; k < nb; ++k) {  // the bond's ends and image, found or not
    out.i[nf + k] = bonds.i[k];
    out.j[nf + k] = bonds.j[k];
    out.sx[nf + k] = bonds.sx[k];
    out.sy[nf + k] = bonds.sy[k];
  }
  out.carried = nb;
  pairs = std::move(out);
}

void release_bonded(PairList& pairs, std::span<const std::uint8_t> keep) {
  const std::size_t nf = pairs.free_count(), nb = pairs.carried;
  if (keep.size() != nb) throw std::logic_error("release_bonded: one keep flag per bond is needed");
  std::vector<std::uint32_t> gone;  // the broken bonds, ascending
  for (std::size_t k = 0; k < nb; ++k)
    if (!keep[k]) gone.push_back(static_cast<std::uint32_t>(k));
  if (gone.empty()) return;
  const std::size_t m = gone.size();
  // In place, in runs (a step with breaks must not copy the whole list, ~3 ms for 276k pairs):
  // the list keeps its size, the unbonded section grows by m and the bonded one shrinks by m.
  // 1. The freed pairs aside, turned to i < j, in ascending (i, j), bond order among equals.
  const auto key = [&](std::size_t q) { return ends_key(pairs.i[q], pairs.j[q]); };
  std::vector<std::uint32_t> src(m);
  for (std::size_t e = 0; e < m; ++e) src[e] = static_cast<std::uint32_t>(nf + gone[e]);
  std::stable_sort(src.begin(), src.end(),
                   [&](std::uint32_t a, std::uint32_t b) { return key(a) < key(b); });
  std::vector<std::uint8_t> turn(m);
  for (std::size_t e = 0; e < m; ++e) turn[e] = pairs.i[src[e]] > pairs.j[src[e]];
  const PairList freed = gathered(pairs, src, turn);
  // The freed pair e goes after the unbonded pairs of keys up to its own: at[e] of them.
  std::vector<std::size_t> at(m + 1, nf);
  for (std::size_t e = 0; e < m; ++e)
    at[e] = pairs_before(pairs, nf, ends_key(freed.i[e], freed.j[e]), true);
  const auto shift = [&](std::size_t begin, std::size_t end, std::size_t by) {
    if (by == 0 || begin == end) return;
    each_column_pair(pairs, pairs, [&](auto& c, const auto&) {
      std::copy_backward(c.begin() + begin, c.begin() + end, c.begin() + end + by);
    });
  };
  // 2. The kept bonds' pairs to [nf + m, size): the run after the r-th broken one moves right by
  // the m - r - 1 broken after it; the rightmost runs first, so no source is overwritten.
  for (std::size_t r = m; r-- > 0;) {
    const std::size_t end = r + 1 < m ? gone[r + 1] : nb;
    shift(nf + gone[r] + 1, nf + end, m - r - 1);
  }
  if (gone[0] > 0) shift(nf, nf + gone[0], m);
  // 3. The unbonded run between freed pairs e - 1 and e moves right by e, and freed pair e - 1
  // goes in front of it.
  for (std::size_t e = m; e > 0; --e) {
    shift(at[e - 1], at[e], e);
    const std::size_t to = at[e - 1] + e - 1;
    each_column_pair(pairs, freed, [&](auto& c, const auto& fc) { c[to] = fc[e - 1]; });
  }
  pairs.carried = nb - m;
}

PairList plain_pairs(const PairList& pairs) {
  if (pairs.carried == 0) return pairs;
  return merged(pairs);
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
