#include "core/model/materials.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace fracdem::core {

namespace {
void require(bool ok, const std::string& what, const std::string& field,
             const std::string& expect) {
  if (!ok) throw std::invalid_argument(what + ": '" + field + "' must be " + expect);
}
}  // namespace

void MaterialTable::finalize() {
  n = materials.size();
  if (n == 0) throw std::invalid_argument("at least one material is required");
  for (const auto& m : materials) {
    const std::string what = "material '" + m.name + "'";
    require(m.density > 0 && std::isfinite(m.density), what, "density", "> 0");
    if (m.youngs_modulus > 0) {
      require(std::isfinite(m.youngs_modulus), what, "youngs_modulus", "finite");
      require(m.stiffness_ratio > 0 && std::isfinite(m.stiffness_ratio), what, "stiffness_ratio",
              "> 0");
    } else {
      require(m.kn > 0 && std::isfinite(m.kn), what, "kn", "> 0 (or give youngs_modulus)");
      require(m.ks >= 0 && std::isfinite(m.ks), what, "ks", ">= 0");
    }
    require(m.friction >= 0 && std::isfinite(m.friction), what, "friction", ">= 0");
    require(m.damping >= 0 && m.damping < 1, what, "damping", "in [0, 1)");
    require(m.yield_stress > 0, what, "yield_stress", "> 0");
    require(m.hardening >= 0 && m.hardening < 1, what, "hardening", "in [0, 1)");
  }
  friction.assign(n * n, 0.0);
  yield_stress.assign(n * n, k_inf);
  hardening.assign(n * n, 0.0);
  bond_model.assign(n * n, -1);
  for (std::size_t a = 0; a < n; ++a)
    for (std::size_t b = 0; b < n; ++b) {
      const auto& ma = materials[a];
      const auto& mb = materials[b];
      friction[a * n + b] = std::min(ma.friction, mb.friction);
      const auto& weak = ma.yield_stress <= mb.yield_stress ? ma : mb;
      yield_stress[a * n + b] = weak.yield_stress;
      hardening[a * n + b] = weak.hardening;
    }
  for (std::size_t k = 0; k < bond_models.size(); ++k) {
    const auto& b = bond_models[k];
    const std::string what = "bond model " + std::to_string(k);
    require(b.material_a < n && b.material_b < n, what, "materials", "existing materials");
    require(b.radius_multiplier > 0, what, "radius_multiplier", "> 0");
    require(b.gap_tolerance >= 0, what, "gap_tolerance", ">= 0");
    if (b.bond_modulus > 0) {
      require(b.stiffness_ratio > 0, what, "stiffness_ratio", "> 0");
    } else {
      require(b.kn_bar > 0, what, "kn_bar", "> 0 (or give bond_modulus)");
      require(b.ks_bar >= 0, what, "ks_bar", ">= 0");
    }
    require(b.tensile_strength > 0, what, "tensile_strength", "> 0");
    require(b.cohesion > 0, what, "cohesion", "> 0");
    require(b.friction_angle >= 0 && b.friction_angle < M_PI / 2, what, "friction_angle",
            "in [0, 90) deg");
    require(b.moment_factor >= 0 && b.moment_factor <= 1, what, "moment_factor", "in [0, 1]");
    require(b.yield_tension > 0 && b.yield_compression > 0 && b.yield_shear > 0, what, "yield_*",
            "> 0");
    require(b.hardening >= 0 && b.hardening < 1, what, "hardening", "in [0, 1)");
    require(b.ductility > 0, what, "ductility", "> 0");
    const std::size_t ab = b.material_a * n + b.material_b, ba = b.material_b * n + b.material_a;
    require(bond_model[ab] < 0, what, "materials", "a pair no other bond model names");
    bond_model[ab] = bond_model[ba] = static_cast<std::int32_t>(k);
  }
}

std::size_t MaterialTable::find(const std::string& name) const {
  for (std::size_t k = 0; k < materials.size(); ++k)
    if (materials[k].name == name) return k;
  throw std::invalid_argument("no material named '" + name + "'");
}

}  // namespace fracdem::core
