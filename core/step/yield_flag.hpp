// The sticky per-particle yielded flag of the plastic zone (DESIGN §3.2, §3.4, §5).
// A shale particle (a material that takes part in some bond model) gets k_yielded once any of
// its contacts has a plastic overlap U_p > 0, any of its bonds a plastic displacement, or any
// of its bonds breaks. The bit lives in ParticleStore::flags, so it follows the particle
// through every Morton reorder and is saved with the checkpoint's flags column; nothing ever
// clears it. Proppant (a material that bonds with nothing) is never flagged.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "core/model/bonds.hpp"
#include "core/model/materials.hpp"
#include "core/model/pairs.hpp"
#include "core/model/particles.hpp"

namespace fracdem::core {

// 1 for each material that takes part in a bond model (the shale role), else 0. Needs a
// finalized table.
std::vector<std::uint8_t> shale_materials(const MaterialTable& m);

// Flags both particles of every pair with u_p > 0 (when they are shale).
void mark_yielded_contacts(ParticleStore& p, const PairList& pairs,
                           std::span<const std::uint8_t> shale);
// Flags both particles of every bond with a plastic displacement or with broken[k] != 0
// (broken may be empty: no bond broke).
void mark_yielded_bonds(ParticleStore& p, const BondList& bonds,
                        std::span<const std::uint8_t> broken, std::span<const std::uint8_t> shale);

}  // namespace fracdem::core
