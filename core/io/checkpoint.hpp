// Checkpoints (DESIGN §7): the whole dynamic state of a System in one HDF5 file, so that a run
// resumed from it continues bitwise as if it had never stopped. Stored: every particle column
// (padding included) and the next id, the pair list with contact history and its gather index,
// every bond column, every wall field (motion, servo state, contact lists with shear history),
// the damping scratch columns (they carry the damping force from one step into the next) and
// the per-pair and per-bond force outputs of the last step, the
// neighbour search's build state, time, step, dt, gravity, the energy account, counters,
// cracks and the broken-bond count. Not stored: what the case defines (materials, bond models,
// domain, neighbour settings, external loads); a fingerprint of them is stored and checked.
// Every dataset carries a 64-bit checksum of its data and every group one over its attributes,
// so a flipped byte is refused naming the dataset; and every value is validated on load
// (lengths against each other and the file's real sizes before allocating, index ranges and
// cross-references, finiteness, signs, uniqueness, padding), so that no damaged or edited file
// reaches the kernels.
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <filesystem>
#include <string>

#include "core/model/attribute_list.hpp"
#include "core/step/system.hpp"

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
// core::InputError naming the file, the dataset or attribute and the reason when the file
// cannot be read, is damaged, fails validation or does not fit the case; every check runs
// before `s` is touched. Returns the extras given to write_checkpoint.
AttributeList read_checkpoint(const std::filesystem::path& path, core::System& s);

// Only the extras of a checkpoint (format and checksums verified), for a driver that needs its
// own state before it can assemble the system the checkpoint fits. Throws core::InputError.
AttributeList read_checkpoint_extras(const std::filesystem::path& path);

// The checksums as stored, for tests and tools that edit a checkpoint on purpose: the one of a
// dataset at `path` in the file (e.g. "/pairs/i") over its raw bytes, written as attribute
// k_checksum_attribute of the dataset; and the one over the other attributes of the group
// `obj` at `path` ("/" for the root), written as its attribute k_attributes_checksum_attribute.
inline constexpr const char* k_checksum_attribute = "checksum";
inline constexpr const char* k_attributes_checksum_attribute = "attr_checksum";
std::int64_t dataset_checksum(const std::string& path, const void* data, std::size_t bytes);
std::int64_t attributes_checksum(hid_t obj, const std::string& path);

// Fingerprint (FNV-1a) of every field of the materials and bond models of `s`.
std::uint64_t materials_fingerprint(const core::System& s);

}  // namespace fracdem::io
