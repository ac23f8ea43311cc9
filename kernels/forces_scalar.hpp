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

// Fixed-order gather (DESIGN §6) for particles [begin, end): each sums the item outputs of its
// CSR entries in entry order, f -= f_k on side 0 (i), f += f_k on side 1 (j), t += the torque
// stored at the entry's code; assigned to `out`, or added with accumulate. Branch-free (the
// side is a sign and a torque index), so 1, 2 or N threads give the same bits. Items without
// torque columns (frictionless contacts) contribute no torque: 0 is assigned or added.
void gather_range(std::span<const std::uint32_t> start, std::span<const std::uint32_t> entry,
                  const ItemOut& items, const ParticleForces& out, bool accumulate,
                  std::size_t begin, std::size_t end);

// Per-bond constants of bond_law from the bond model, the bond radius and the particle radii.
BondParams<double> bond_params(const core::BondModel& m, double rbar, double ri, double rj);

}  // namespace fracdem::kernels
