// The run's result file (DESIGN §7): one HDF5 file with
//   /case                 the case text (scalar string dataset)
//   /meta                 attributes version, git_revision, kernel, threads, dt, precision
//   /series/<name>        extendible 1-D double datasets, one value per output row
//   /frames/NNNNNN/       per-particle fields (in stable-id order), attributes time and step
//   /cracks/              time, position (M x 3), mode, id_i, id_j of every broken bond
//   /summary              attributes from a key/value list
//   /topology/vertices_N  0..N-1 (N x 1), the Polyvertex connectivity the XDMF file names
//   /fracture/            a fracture cell's role_by_id and aperture maps (reference, level_N)
// and an XDMF 3 file beside it (a temporal collection of Polyvertex grids pointing into the
// frames) so that ParaView opens the frames directly. Both are written under "*.tmp" names,
// created exclusively (never through a link planted at the name), and renamed by finish(),
// result.h5 first so that result.xmf never exists without it; a writer destroyed without
// finish() deletes its temporaries, so an interrupted run never leaves a file that looks
// complete. Every failure to write or close throws; one the machine caused (a full disk) throws
// core::EnvironmentError.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/model/attribute_list.hpp"
#include "core/step/system.hpp"

namespace fracdem::core {
struct ApertureMap;
enum class CellRole : std::uint8_t;
}  // namespace fracdem::core

namespace fracdem::io {

struct RunMeta {
  std::string version;
  std::string git_revision;
  std::string kernel;
  std::int64_t threads = 1;
  double dt = 0.0;
  std::string precision = "double";
  std::string overrides;  // the run's --set options, one a line ("" when none)
};

// One output row of the time series, in the caller's order; every row must name the same
// series in the same order as the first.
using SeriesRow = std::vector<std::pair<std::string, double>>;

// The standard series row of a system: time, step, the energy account (energy_*; call
// System::update_energy() first for the kinetic and elastic terms), per wall
// wall_<name>_{force_x,force_y,force_z,stress,disp_x,disp_y,disp_z}, bonds, bonds_broken,
// contacts and sliding contacts of the last step.
SeriesRow standard_series(const core::System& s);

// Per-particle flag: the sticky yielded bit of the plastic zone (core/step/yield_flag.hpp): a shale
// particle that has ever had a yielded contact or bond or lost a bond; proppant never. Indexed
// like the particle store.
std::vector<std::uint8_t> plastic_flags(const core::System& s);

// Number of broken bonds (cracks) each particle took part in. Indexed like the particle store.
std::vector<std::uint32_t> broken_bond_counts(const core::System& s);

class ResultWriter {
 public:
  // Creates `dir` if needed and opens dir/result.h5.tmp. A result.h5 / result.xmf left in dir
  // by an earlier run is removed first, so that the directory never shows a complete-looking
  // file that this run did not finish. A stale result.h5.tmp is replaced, so `dir` must be this
  // writer's alone (the driver holds a core::RunFolder lock on it). Throws
  // core::EnvironmentError on I/O failure.
  ResultWriter(const std::filesystem::path& dir, std::string_view case_text, const RunMeta& meta);
  ~ResultWriter();
  ResultWriter(const ResultWriter&) = delete;
  ResultWriter& operator=(const ResultWriter&) = delete;

  // Per-particle fields a frame may hold besides position (always written).
  static const std::vector<std::string>& frame_field_names();
  // Restricts the frames (and the XDMF) to these fields; throws std::invalid_argument naming an
  // unknown one. Default: all of frame_field_names().
  void set_frame_fields(const std::vector<std::string>& fields);

  // Appends one value to each series. The first row fixes the names (non-empty, no '/').
  void append_series(const SeriesRow& row);
  // Writes /frames/NNNNNN with position (N x 3), radius, velocity (N x 3), angular_velocity
  // (N x 3), material, id, plastic, broken_bonds; particles sorted by id so that row k is the
  // same particle in every frame of a run that neither adds nor removes particles.
  void write_frame(const core::System& s);
  // Writes /fracture/<name>: the aperture map of a fracture cell (DESIGN §5) as width, lower
  // and upper (ny x nx, x fastest; NaN in a bin without a grain of a block), with the bin grid
  // (x0, x1, y0, y1) and closure_stress_Pa as attributes: the plots draw the map from it.
  void write_aperture_map(const std::string& name, const core::ApertureMap& map,
                          double closure_stress);
  // Writes /fracture/role_by_id (0 other, 1 lower block, 2 upper block, 3 proppant), so that a
  // frame's particles (see their id) can be told apart by role, not only by material.
  void write_cell_roles(std::span<const core::CellRole> role_by_id);
  // Pushes buffered data to the temporary file (it still carries the .tmp name).
  void flush();
  // Writes /cracks from s.cracks and /summary, writes the XDMF file, closes and renames both
  // files to their final names. The writer is finished afterwards; further calls throw.
  void finish(const core::System& s, const AttributeList& summary);

  std::size_t frame_count() const { return frames_.size(); }
  std::size_t series_rows() const { return rows_; }
  std::filesystem::path result_path() const { return dir_ / "result.h5"; }
  std::filesystem::path xdmf_path() const { return dir_ / "result.xmf"; }

 private:
  struct FrameInfo {
    std::string group;
    double time;
    std::size_t particles;
  };
  struct Impl;
  void require_open() const;
  std::string xdmf_text() const;
  void discard() noexcept;

  std::filesystem::path dir_;
  std::unique_ptr<Impl> impl_;  // HDF5 handles, kept out of this header
  std::vector<std::string> series_names_;
  std::size_t rows_ = 0;
  std::vector<FrameInfo> frames_;
  std::vector<std::string> frame_fields_ = frame_field_names();
  bool finished_ = false;
  bool created_ = false;  // the temporaries are this writer's to remove
  bool writes(std::string_view field) const;
};

}  // namespace fracdem::io
