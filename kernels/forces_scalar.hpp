// Scalar reference kernels: the oracle for the SIMD variants (STYLE.md 3). Each loops once
// around its force law and writes per-item outputs, so the loops have no write conflicts.
#pragma once

#include <span>
#include <vector>

#include "core/materials.hpp"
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

// Fixed-order gather of per-item outputs into particle force and torque (DESIGN §6) for
// particles [begin, end), one block of a parallel gather: f[q] += sum over items (side 0:
// -f_item, side 1: +f_item), t[q] += t_i or t_j; with accumulate false the totals are assigned.
void gather_range(std::span<const std::uint32_t> start, std::span<const std::uint32_t> entry,
                  const ItemOut& items, mspan fx, mspan fy, mspan fz, mspan tx, mspan ty, mspan tz,
                  std::size_t begin, std::size_t end, bool accumulate);

}  // namespace fracdem::kernels
