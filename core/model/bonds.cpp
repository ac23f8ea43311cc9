#include "core/model/bonds.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace fracdem::core {

void BondList::add(std::uint32_t bi, std::uint32_t bj, const ParticleStore& p,
                   std::uint32_t model_index, double bond_radius) {
  i.push_back(bi);
  j.push_back(bj);
  id_i.push_back(p.id[bi]);
  id_j.push_back(p.id[bj]);
  sx.push_back(0);
  sy.push_back(0);
  model.push_back(model_index);
  rbar.push_back(bond_radius);
  for (auto* c : {&n_force, &s_x, &s_y, &s_z, &t_moment, &b_x, &b_y, &b_z}) c->push_back(0.0);
  if (plastic)
    for (auto* c : {&up_n, &up_s, &up_acc}) c->push_back(0.0);
}

void BondList::set_plastic(bool with_plastic) {
  plastic = with_plastic;
  for (auto* c : {&up_n, &up_s, &up_acc}) c->store_if(plastic, size());
}

void BondList::set_single(bool with_float) {
  for (auto* c :
       {&rbar, &n_force, &s_x, &s_y, &s_z, &t_moment, &b_x, &b_y, &b_z, &up_n, &up_s, &up_acc})
    c->set_single(with_float);
}

void BondList::compact(std::span<const std::uint8_t> keep) {
  auto apply = [&](auto& col) {
    std::size_t w = 0;
    for (std::size_t k = 0; k < col.size(); ++k)
      if (keep[k]) col[w++] = col[k];
    col.resize(w);
  };
  for_each_column(apply, apply, apply);
}

void BondList::remap(std::span<const std::uint32_t> new_of_old) {
  for (std::size_t k = 0; k < size(); ++k) {
    i[k] = new_of_old[i[k]];
    j[k] = new_of_old[j[k]];
  }
}

void BondList::sort_for_locality() {
  std::vector<std::uint32_t> order(size());
  std::iota(order.begin(), order.end(), 0u);
  auto key = [&](std::uint32_t k) {
    return std::uint64_t{std::min(i[k], j[k])} << 32 | std::max(i[k], j[k]);
  };
  std::sort(order.begin(), order.end(), [&](auto a, auto b) { return key(a) < key(b); });
  auto apply = [&](auto& col) {
    if (col.empty()) return;  // a column the bonds do not store
    auto tmp = col;
    for (std::size_t k = 0; k < order.size(); ++k) tmp[k] = col[order[k]];
    col.swap(tmp);
  };
  for_each_column(apply, apply, apply);
}

void BondList::update_shifts(const ParticleStore& p, const Domain& d) {
  for (std::size_t k = 0; k < size(); ++k) {
    sx[k] = d.periodic_x
                ? static_cast<std::int8_t>(-std::lround((p.x[j[k]] - p.x[i[k]]) / d.length(0)))
                : 0;
    sy[k] = d.periodic_y
                ? static_cast<std::int8_t>(-std::lround((p.y[j[k]] - p.y[i[k]]) / d.length(1)))
                : 0;
  }
}

}  // namespace fracdem::core
