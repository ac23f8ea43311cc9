#include "kernels/forces_scalar.hpp"

#include <cmath>

#include "kernels/forces_impl.hpp"

namespace fracdem::kernels {

BondTableStore::BondTableStore(std::span<const core::BondModel> models) {
  for (const auto& m : models) {
    kn_bar.push_back(m.bond_modulus > 0 ? 0.0 : m.kn_bar);
    ks_bar.push_back(m.bond_modulus > 0 ? 0.0 : m.ks_bar);
    modulus.push_back(m.bond_modulus);
    ratio.push_back(m.stiffness_ratio);
    sigma_c.push_back(m.tensile_strength);
    cohesion.push_back(m.cohesion);
    tan_phi.push_back(std::tan(m.friction_angle));
    beta.push_back(m.moment_factor);
    yield_t.push_back(m.yield_tension);
    yield_c.push_back(m.yield_compression);
    yield_s.push_back(m.yield_shear);
    hardening.push_back(m.hardening);
    ductility.push_back(m.ductility);
  }
}

BondTables BondTableStore::view() const {
  return {kn_bar, ks_bar,  modulus, ratio,   sigma_c,   cohesion, tan_phi,
          beta,   yield_t, yield_c, yield_s, hardening, ductility};
}

BondParams<double> bond_params(const core::BondModel& m, double rbar, double ri, double rj) {
  // The same arithmetic as the kernels (make_bond_params / set_bond_strengths), so that
  // energies and break loads computed outside the step agree with the scalar kernel to the
  // last bit (and with AVX-512's refined quotients to ~2 ulp).
  const BondTableStore t(std::span<const core::BondModel>(&m, 1));
  BondParams<double> bp =
      make_bond_params(t.kn_bar[0], t.ks_bar[0], t.modulus[0], t.ratio[0], rbar, ri, rj);
  set_bond_strengths(bp, t.sigma_c[0], t.cohesion[0], t.tan_phi[0], t.beta[0], t.yield_t[0],
                     t.yield_c[0], t.yield_s[0], t.hardening[0], t.ductility[0], ri, rj);
  return bp;
}

}  // namespace fracdem::kernels
