// Kernel selection (STYLE.md 4–5): every instruction set is compiled in its own translation
// unit with its own flags and registers a table of kernels, one per compiled feature
// combination and precision. A scene derives its features once; select_kernels() picks the
// instantiation at set-up and nothing is dispatched inside the step loop.
//
// Compiled combinations (all of them, the product is small):
//   contact: friction x plasticity x periodic (8), bond: plasticity x periodic x the
//   contact's friction x plasticity (16),
//   each in double and in float (positions differenced in double); integration in double,
//   with and without the rotational degrees of freedom (2).
// The force kernels add straight into the particles (views.hpp ForceSink); there is no
// per-item force output and no gather.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

#include "kernels/integrate_scalar.hpp"
#include "kernels/views.hpp"

namespace fracdem::kernels {

enum class Isa { scalar, avx2, avx512 };
enum class Precision { f64, f32 };

using ContactFn = ContactStats (*)(const ParticleView&, const PairView&, const ForceSink&,
                                   const ContactTables&, double lx, double ly, double dt,
                                   std::size_t begin, std::size_t end);
// A bond kernel also runs its pairs' contact law (the pair list's bonded section, `carried`).
using BondFn = BondStats (*)(const ParticleView&, const BondView&, const PairView& carried,
                             const ForceSink&, const BondTables&, const ContactTables&, double lx,
                             double ly, double dt, std::size_t begin, std::size_t end);
using KickFn = KickWork (*)(const DynamicsView&, double h, const double g[3], const DampingView&,
                            bool track_energy, std::size_t begin, std::size_t end);
using DampFn = void (*)(const DynamicsView&, cspan damping, const double g[3], const DampingView&,
                        std::size_t begin, std::size_t end);
using KickDriftFn = KickWork (*)(const DynamicsView&, double h, const double g[3],
                                 const DampingView&, bool track_energy, const DriftView&,
                                 std::size_t begin, std::size_t end);
using DampKickFn = KickWork (*)(const DynamicsView&, cspan damping, const double g[3],
                                const DampingView&, double h, bool track_energy, std::size_t begin,
                                std::size_t end);
using FusedFn = FusedWork (*)(const DynamicsView&, cspan damping, bool damp, const double g[3],
                              const DampingView&, double h, bool track_energy, const DriftView&,
                              std::size_t begin, std::size_t end);

// What a scene needs from the force and integration kernels. Without rotation nothing can make
// a torque or a spin: no spin or torque columns are stored, and the integration moves the
// three translational degrees of freedom only.
struct SceneFeatures {
  bool friction = true;
  bool contact_plasticity = true;
  bool bond_plasticity = true;
  bool periodic = true;
  bool rotation = true;
};

inline constexpr int contact_index(bool friction, bool plasticity, bool periodic) {
  return (friction ? 1 : 0) | (plasticity ? 2 : 0) | (periodic ? 4 : 0);
}
// With the contact features of the bonded pairs' contacts, which the bond kernel runs.
inline constexpr int bond_index(bool plasticity, bool periodic, bool friction,
                                bool contact_plasticity) {
  return (plasticity ? 1 : 0) | (periodic ? 2 : 0) | (friction ? 4 : 0) |
         (contact_plasticity ? 8 : 0);
}

// One instruction set's kernels.
struct KernelTable {
  std::size_t width_f64 = 1, width_f32 = 1;
  ContactFn contact[2][8] = {};  // [precision][contact_index]
  BondFn bond[2][16] = {};       // [precision][bond_index]
  // Integration, [rotation]: 0 translation only, 1 with the rotational degrees of freedom.
  KickFn kick[2] = {};
  DampFn damp[2] = {};
  KickDriftFn kick_drift[2] = {};  // first half of a step: half-kick, drift, skin test
  DampKickFn damp_kick[2] = {};    // second half: damping, half-kick
  FusedFn fused[2] = {};           // second half, then the next step's first half
};

KernelTable kernel_table_scalar();
KernelTable kernel_table_avx2();
KernelTable kernel_table_avx512();

// The kernels one run uses.
struct KernelSet {
  Isa isa = Isa::scalar;
  Precision precision = Precision::f64;
  SceneFeatures features;
  std::size_t width = 1;
  ContactFn contact = nullptr;
  BondFn bond = nullptr;
  KickFn kick = nullptr;
  DampFn damp = nullptr;
  KickDriftFn kick_drift = nullptr;
  DampKickFn damp_kick = nullptr;
  FusedFn fused = nullptr;
  // e.g. "avx512/f64/friction+plasticity+periodic", "scalar/f64/elastic+no-rotation"
  std::string name;
};

bool isa_supported(Isa isa);  // by this CPU
Isa best_isa();               // widest supported
const char* isa_name(Isa isa);
// "scalar", "avx2", "avx512" or "auto"; throws std::invalid_argument naming the choices.
Isa parse_isa(std::string_view s);
std::string feature_name(const SceneFeatures& f);
// Throws std::invalid_argument when the CPU lacks the instruction set.
KernelSet select_kernels(const SceneFeatures& f, Isa isa, Precision precision = Precision::f64);

}  // namespace fracdem::kernels
