// Fracture-cell measures (DESIGN §5): aperture map, proppant embedment, plastic zone, pack
// porosity, Kozeny–Carman permeability and conductivity. Pure functions of a grain view (the
// particle columns plus each particle's role in the cell), so that they are tested on hand-made
// configurations; fracture_grains() makes the view of a System.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "core/measure/measure.hpp"  // NamedValues
#include "core/model/attribute_list.hpp"
#include "core/step/system.hpp"
#include "core/step/yield_flag.hpp"

namespace fracdem::core {

// A particle's role in the fracture cell.
enum class CellRole : std::uint8_t { other = 0, lower = 1, upper = 2, proppant = 3 };

// Bit set of the faces a proppant grain touches.
inline constexpr std::uint8_t k_touch_lower = 1, k_touch_upper = 2;

struct GrainView {
  std::span<const double> x, y, z, radius;
  std::span<const CellRole> role;
  std::span<const std::uint32_t> flags;  // k_yielded marks the plastic zone
  std::span<const std::uint8_t> touch;   // k_touch_* per particle (proppant only)
};

// The lateral cell split into nx x ny bins over [x0, x1) x [y0, y1); positions are wrapped
// into the cell (it is periodic).
struct BinGrid {
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  int nx = 8, ny = 8;
  int bin_of(double x, double y) const;
  double bin_area() const { return (x1 - x0) * (y1 - y0) / (nx * ny); }
};

struct Stats {
  double mean = 0, min = 0, max = 0, std = 0;
  std::size_t n = 0;
};
// Mean, min, max and population standard deviation of the finite values (n = their count;
// all zero when none).
Stats stats_of(std::span<const double> v);

// Per bin (row-major, x fastest): lower face = highest z + R of lower-block particles, upper
// face = lowest z - R of upper-block ones, width = upper - lower. A bin without a particle of
// either block has NaN width and stays out of the statistics.
struct ApertureMap {
  BinGrid grid;
  std::vector<double> lower, upper, width;
  Stats stats;
};
ApertureMap aperture_map(const GrainView& g, const BinGrid& grid);

// For each proppant grain touching a face, how far its surface passes the face's pre-load
// level in its bin (max(0, level - (z - R)) for the lower face, max(0, (z + R) - level) for
// the upper one); mean and max per face and over both. `preload` is the aperture map before
// loading.
struct EmbedmentStats {
  Stats lower, upper, both;
};
EmbedmentStats embedment(const GrainView& g, const ApertureMap& preload);

// Shale particles with the sticky yielded flag; depth = how far the centre lies below the
// block's original face (pre-load level of its bin), never negative.
struct PlasticZone {
  std::size_t count = 0, shale = 0;
  double fraction = 0, volume = 0;
  Stats depth_lower, depth_upper, depth;
};
PlasticZone plastic_zone(const GrainView& g, const ApertureMap& preload);

// Porosity of the pack between the faces: 1 - (proppant solid volume) / (sum over bins of
// bin area x width); clamped to [0, 1]. d50: mass-median proppant diameter.
struct PackProperties {
  double porosity = 0, d50 = 0, gap_volume = 0, solid_volume = 0;
  double permeability = 0;  // Kozeny–Carman k = d50^2 phi^3 / (180 (1 - phi)^2) [m^2]
  double conductivity = 0;  // k x mean aperture [m^3]
};
PackProperties pack_properties(const GrainView& g, const ApertureMap& now);
double kozeny_carman(double d50, double porosity);

// The view of a System's real particles, with the touch bits derived from the active
// contacts between proppant and shale of each block. `role` is indexed by particle id.
struct FractureView {
  std::vector<CellRole> role;
  std::vector<std::uint8_t> touch;
  GrainView view;
};
FractureView fracture_grains(const System& s, std::span<const CellRole> role_by_id);

// The fracture cell's measurement set over a run. Roles are fixed by id at construction
// (after the build): shale (a material in some bond model) below the proppant's mean height is
// the lower block, above it the upper; the rest is proppant. The pre-load faces are taken by
// set_reference() (the driver: at the end of the first stage, once the pack is at rest).
class FractureMonitor {
 public:
  FractureMonitor(const System& s, int bins, const std::string& platen);
  void set_reference(const System& s);
  bool has_reference() const { return has_ref_; }
  // closure_stress_Pa, aperture_*_m, embedment_*_m, plastic_zone_*, pack_porosity, d50_m,
  // permeability_m2, conductivity_m3 (DESIGN §5); NaN before the reference for what needs it.
  NamedValues measure(const System& s) const;
  const ApertureMap& reference() const { return ref_; }
  // The reference as checkpoint extras (fracture_ref_bins, fracture_ref_lower_<b>,
  // fracture_ref_upper_<b>; empty before set_reference), and back: a run resumed past the
  // first stage measures against the faces of its uninterrupted self. restore() throws
  // InputError naming `path` and the attribute when the extras do not fit this cell.
  io::AttributeList reference_attributes() const;
  void restore_reference(const io::AttributeList& extras, const std::string& path);
  std::span<const CellRole> roles() const { return role_by_id_; }

 private:
  std::vector<CellRole> role_by_id_;
  BinGrid grid_;
  ApertureMap ref_;
  bool has_ref_ = false;
  std::size_t platen_ = 0;
};

}  // namespace fracdem::core
