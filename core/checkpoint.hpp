// Checkpoints (DESIGN §7): the whole dynamic state of a System in one HDF5 file, so that a run
// resumed from it continues bitwise as if it had never stopped. Stored: every particle column
// (padding included) and the next id, the pair list with contact history and its gather index,
// every bond column, every wall field (motion, servo state, contact lists with shear history),
// the damping scratch columns (they carry the damping force from one step into the next) and
// the per-pair and per-bond force outputs of the last step, the
// neighbour search's build state, time, step, dt, gravity, the energy account, counters,
// cracks and the broken-bond count. Not stored: what the case defines (materials, bond models,
// domain, neighbour settings, external loads); a fingerprint of them is stored and checked.
#pragma once

#include <cstdint>
#include <filesystem>

#include "core/attribute_list.hpp"
#include "core/system.hpp"

namespace fracdem::io {

// Writes the state of `s` (which must have been prepared) to `path`, through `path`.tmp and a
// rename so that an interrupted write leaves the previous checkpoint intact. `extras` carries
// the driver's own state (stage index, RNG state, output counters) as attributes.
void write_checkpoint(const std::filesystem::path& path, const core::System& s,
                      const AttributeList& extras = {});

// Restores the state saved in `path` into `s`, which must be assembled from the same case:
// materials, bond models, domain, neighbour settings and walls (matched by name) as when it
// was saved. Particles, pairs and bonds already in `s` are replaced. Calls s.prepare() (so
// advance() may follow directly) and then overwrites everything prepare() computed. Throws
// std::runtime_error naming the mismatch when the checkpoint does not fit the case. Returns
// the extras given to write_checkpoint.
AttributeList read_checkpoint(const std::filesystem::path& path, core::System& s);

// Fingerprint (FNV-1a) of every field of the materials and bond models of `s`.
std::uint64_t materials_fingerprint(const core::System& s);

}  // namespace fracdem::io
