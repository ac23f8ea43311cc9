// Materials, bond models and the pre-mixed per-pair tables (DESIGN §3).
// A material's contact stiffness is given either directly (k_n, k_s in N/m) or through a grain
// modulus E, k_n = 2 E R and k_s = k_n / stiffness_ratio: stiffness proportional to the radius,
// so that two equal grains in series give K_n = E R and a packing's stiffness does not depend on
// its grain size (a project choice; it is neither the stiffness of a cylinder of radius R and
// length 2R, which is pi E R / 2, nor PFC3D's older ball convention k_n = 4 E R).
// `youngs_modulus` is therefore a micro (grain) modulus, not the rock's Young's modulus: that one
// is a result of the packing, the grain and bond moduli and the stiffness ratios, and comes from
// calibration against a test (issue 10). Pair values are mixed once at set-up:
// K = k_i k_j / (k_i + k_j), mu = min, plasticity from the weaker material.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace fracdem::core {

inline constexpr double k_inf = std::numeric_limits<double>::infinity();

struct Material {
  std::string name;
  double density = 2650.0;      // [kg/m^3]
  double kn = 0.0;              // [N/m] used when youngs_modulus == 0
  double ks = 0.0;              // [N/m]
  double youngs_modulus = 0;    // [Pa] > 0: grain (micro) modulus, k_n = 2 E R
  double stiffness_ratio = 1;   // k_n / k_s with youngs_modulus
  double friction = 0.0;        // Coulomb coefficient mu
  double damping = 0.0;         // local damping alpha (DESIGN §3.5)
  double yield_stress = k_inf;  // sigma_y [Pa] of the elasto-plastic contact (§3.2)
  double hardening = 0.0;       // eta in [0, 1)

  // Particle normal and shear spring stiffness for radius r.
  double kn_of(double r) const { return youngs_modulus > 0 ? 2.0 * youngs_modulus * r : kn; }
  double ks_of(double r) const {
    return youngs_modulus > 0 ? 2.0 * youngs_modulus * r / stiffness_ratio : ks;
  }
};

// Parallel-bond parameters for one material pair (DESIGN §3.3, §3.4).
struct BondModel {
  std::uint32_t material_a = 0, material_b = 0;
  double radius_multiplier = 1.0;   // lambda-bar
  double gap_tolerance = 0.0;       // g_tol, relative to min(R_i, R_j)
  double kn_bar = 0.0;              // [Pa/m]; or from bond_modulus
  double ks_bar = 0.0;              // [Pa/m]
  double bond_modulus = 0.0;        // E-bar [Pa] > 0: kn_bar = E-bar / (R_i + R_j)
  double stiffness_ratio = 1.0;     // kappa-bar = kn_bar / ks_bar with bond_modulus
  double tensile_strength = k_inf;  // sigma-bar_c [Pa]
  double cohesion = k_inf;          // c-bar [Pa]
  double friction_angle = 0.0;      // phi-bar [rad]
  double moment_factor = 1.0;       // beta-bar
  // Elasto-plastic bond (§3.4); infinite yield = elastic.
  double yield_tension = k_inf;      // [Pa]
  double yield_compression = k_inf;  // [Pa]
  double yield_shear = k_inf;        // [Pa]
  double hardening = 0.0;            // eta-bar
  // eps-bar_p,max: break when the accumulated plastic displacement exceeds this * (R_i + R_j).
  double ductility = k_inf;

  double kn_bar_of(double ri, double rj) const {
    return bond_modulus > 0 ? bond_modulus / (ri + rj) : kn_bar;
  }
  double ks_bar_of(double ri, double rj) const {
    return bond_modulus > 0 ? bond_modulus / (ri + rj) / stiffness_ratio : ks_bar;
  }
};

// Flat symmetric per-pair tables, index a * n + b.
struct MaterialTable {
  std::vector<Material> materials;
  std::vector<BondModel> bond_models;
  std::size_t n = 0;
  std::vector<double> friction;          // min(mu_a, mu_b)
  std::vector<double> yield_stress;      // min(sigma_y,a, sigma_y,b)
  std::vector<double> hardening;         // eta of the material with the smaller yield stress
  std::vector<std::int32_t> bond_model;  // index into bond_models, -1 = pair does not bond

  // Validates every material and bond model and fills the pair tables. Throws
  // std::invalid_argument naming the material and field on bad values.
  void finalize();

  std::size_t pair(std::uint32_t a, std::uint32_t b) const { return std::size_t{a} * n + b; }
  std::size_t find(const std::string& name) const;  // throws when absent
};

// Series combination of two springs; an infinite spring leaves the other, a zero one gives 0.
inline double series(double a, double b) {
  if (a == k_inf) return b;
  if (b == k_inf) return a;
  const double sum = a + b;
  return sum > 0.0 ? a * b / sum : 0.0;
}

}  // namespace fracdem::core
