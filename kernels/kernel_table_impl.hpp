// Fills a KernelTable with every compiled combination for one instruction set. Included by
// exactly one translation unit per instruction set, after defining FRACDEM_ISA.
#pragma once

#include "kernels/dispatch.hpp"
#include "kernels/dual.hpp"
#include "kernels/forces_impl.hpp"
#include "kernels/integrate_impl.hpp"

namespace fracdem::kernels {
inline namespace FRACDEM_ISA {

template <class B, int Index>
constexpr ContactFn contact_entry() {
  constexpr ContactFeatures f{(Index & 1) != 0, (Index & 2) != 0};
  return &contact_block<B, f, (Index & 4) != 0>;
}

template <class B, int Index>
constexpr BondFn bond_entry() {
  constexpr BondFeatures f{(Index & 1) != 0};
  constexpr ContactFeatures c{(Index & 4) != 0, (Index & 8) != 0};
  return &bond_block<B, f, c, (Index & 2) != 0>;
}

template <class B, int... I>
void fill_contact(ContactFn (&row)[8], std::integer_sequence<int, I...>) {
  ((row[I] = contact_entry<B, I>()), ...);
}

template <class B, int... I>
void fill_bond(BondFn (&row)[16], std::integer_sequence<int, I...>) {
  ((row[I] = bond_entry<B, I>()), ...);
}

// The double force kernels (number type F64) and the integration (B64) of one table.
template <class B64, class F64 = B64>
void fill_f64(KernelTable& t) {
  t.width_f64 = Lanes<F64>::W;
  fill_contact<F64>(t.contact[0], std::make_integer_sequence<int, 8>{});
  fill_bond<F64>(t.bond[0], std::make_integer_sequence<int, 16>{});
  t.kick[0] = &kick_block<B64, false>;
  t.kick[1] = &kick_block<B64, true>;
  t.damp[0] = &damp_block<B64, false>;
  t.damp[1] = &damp_block<B64, true>;
  t.kick_drift[0] = &kick_drift_block<B64, false>;
  t.kick_drift[1] = &kick_drift_block<B64, true>;
  t.damp_kick[0] = &damp_kick_block<B64, false>;
  t.damp_kick[1] = &damp_kick_block<B64, true>;
  t.fused[0] = &damp_kick_kick_drift_block<B64, false>;
  t.fused[1] = &damp_kick_kick_drift_block<B64, true>;
}

// The float force kernels (number type F32).
template <class F32>
void fill_f32(KernelTable& t) {
  t.width_f32 = Lanes<F32>::W;
  fill_contact<F32>(t.contact[1], std::make_integer_sequence<int, 8>{});
  fill_bond<F32>(t.bond[1], std::make_integer_sequence<int, 16>{});
}

template <class B64, class B32>
KernelTable make_kernel_table() {
  KernelTable t;
  fill_f64<B64>(t);
  fill_f32<B32>(t);
  return t;
}

}  // namespace FRACDEM_ISA
}  // namespace fracdem::kernels
