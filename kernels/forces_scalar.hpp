// Scalar reference helpers: bond-model tables and per-bond constants shared with the kernels.
#pragma once

#include <span>
#include <vector>

#include "core/model/materials.hpp"
#include "kernels/bond_law.hpp"
#include "kernels/views.hpp"

namespace fracdem::kernels {

// Bond-model constants laid out for the kernels (one entry per model).
struct BondTableStore {
  BondTableStore() = default;
  explicit BondTableStore(std::span<const core::BondModel> models);
  BondTables view() const;
  std::vector<double> kn_bar, ks_bar, modulus, ratio, sigma_c, cohesion, tan_phi, beta, yield_t,
      yield_c, yield_s, hardening, ductility;
};

// Per-bond constants of bond_law from the bond model, the bond radius and the particle radii.
BondParams<double> bond_params(const core::BondModel& m, double rbar, double ri, double rj);

}  // namespace fracdem::kernels
