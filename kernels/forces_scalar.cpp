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

namespace {

template <bool Torques>
void gather_loop(std::span<const std::uint32_t> start, std::span<const std::uint32_t> entry,
                 const ItemOut& items, const ParticleForces& out, bool accumulate,
                 std::size_t begin, std::size_t end) {
  // The j-side entries land anywhere in the item columns: prefetching the lines of the
  // particle k_ahead places on hides part of their latency (measured ~15 % on the granular
  // benchmark scene with cold caches; 4 is too close, 64 no better).
  constexpr std::size_t k_ahead = 16;
  for (std::size_t q = begin; q < end; ++q) {
    if (q + k_ahead < end)
      for (std::uint32_t e = start[q + k_ahead]; e < start[q + k_ahead + 1]; ++e) {
        const std::uint32_t code = entry[e], k = code >> 1;
        for (const double* c : {&items.fx[k], &items.fy[k], &items.fz[k]}) __builtin_prefetch(c);
        if constexpr (Torques)
          for (const double* c : {&items.tx[code], &items.ty[code], &items.tz[code]})
            __builtin_prefetch(c);
      }
    double f0 = 0, f1 = 0, f2 = 0, t0 = 0, t1 = 0, t2 = 0;
    for (std::uint32_t e = start[q]; e < start[q + 1]; ++e) {
      const std::uint32_t code = entry[e], k = code >> 1;
      const double sign = static_cast<double>(static_cast<int>(code & 1u) * 2 - 1);  // exact
      f0 += sign * items.fx[k];
      f1 += sign * items.fy[k];
      f2 += sign * items.fz[k];
      if constexpr (Torques) {
        t0 += items.tx[code];
        t1 += items.ty[code];
        t2 += items.tz[code];
      }
    }
    if (accumulate) {
      f0 += out.fx[q], f1 += out.fy[q], f2 += out.fz[q];
      t0 += out.tx[q], t1 += out.ty[q], t2 += out.tz[q];
    }
    out.fx[q] = f0, out.fy[q] = f1, out.fz[q] = f2;
    out.tx[q] = t0, out.ty[q] = t1, out.tz[q] = t2;
  }
}

}  // namespace

void gather_range(std::span<const std::uint32_t> start, std::span<const std::uint32_t> entry,
                  const ItemOut& items, const ParticleForces& out, bool accumulate,
                  std::size_t begin, std::size_t end) {
  if (items.tx.empty())
    gather_loop<false>(start, entry, items, out, accumulate, begin, end);
  else
    gather_loop<true>(start, entry, items, out, accumulate, begin, end);
}

}  // namespace fracdem::kernels
