// Measurements (DESIGN §4, §5; STYLE 10): the one home of what a run measures on its state —
// kinetic energy, the unbalanced-force ratio, extents — and of the specimen test measures
// (UCS, triaxial, Brazilian): the stress–strain curve recorded on the platens and the particles,
// and the pure functions that turn a recorded curve into Young's modulus, Poisson's ratio, UCS,
// peak strain and the tensile (Brazilian) strength. The stage runner, the driver's series and
// summary, and the calibration call these; nothing else computes them.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "core/io/case_file.hpp"
#include "core/model/attribute_list.hpp"
#include "core/step/system.hpp"

namespace fracdem::core {

// Named scalar results in the order they are reported (summary.json, /summary, stdout).
using NamedValues = std::vector<std::pair<std::string, double>>;

// Translational plus rotational kinetic energy of the particles that move [J].
double kinetic_energy(const System& s);

// Mean |sum of forces incl. gravity| over free particles divided by the mean contact and bond
// force magnitude (DESIGN §4); infinity when nothing touches.
double unbalanced_force_ratio(const System& s);

// Extent of the particles along a unit direction: max(x.n + R) - min(x.n - R).
double extent_along(const ParticleStore& p, const std::array<double, 3>& n);

struct CrackCounts {
  std::size_t tensile = 0, shear = 0, ductile = 0;
  std::size_t total() const { return tensile + shear + ductile; }
};
CrackCounts crack_counts(const System& s);

// Least-squares straight line y = slope x + intercept; n = points used (slope NaN below 2).
struct LineFit {
  double slope = 0.0, intercept = 0.0;
  std::size_t n = 0;
};
LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y);

// A specimen test's curve, one entry per recorded row. Strains are compression positive
// (axial) and extension positive (lateral), stresses compression positive [Pa].
struct SpecimenCurve {
  std::vector<double> axial_strain;     // 1 - platen gap / initial gap
  std::vector<double> lateral_strain;   // best-fit radial strain of the particles (see monitor)
  std::vector<double> axial_stress;     // mean platen force / initial cross-section
  std::vector<double> deviator_stress;  // axial stress - confining stress
  std::vector<double> platen_force;     // mean normal force on the two platens [N]
  std::vector<double> cracks;           // broken bonds so far
  std::vector<double> unbalanced;       // unbalanced-force ratio at the row

  std::size_t size() const { return axial_strain.size(); }
};

// What the curve of a compression test (UCS or triaxial) gives. The fits use the rows before
// the peak whose deviator stress lies in [fit_lo, fit_hi] x peak: E is the slope of deviator
// stress against axial strain there (a tangent modulus on the near-linear part, above seating
// and below the onset of cracking), nu the slope of lateral (extension positive) against axial
// (compression positive) strain on the same rows, i.e. -d(eps_lat)/d(eps_ax) in one sign
// convention. NaN where fewer than 3 rows qualify.
struct CompressionMeasures {
  double young_modulus = 0.0;              // [Pa]
  double poisson_ratio = 0.0;              // [-]
  double peak_stress = 0.0;                // peak deviator stress [Pa] (UCS when unconfined)
  double peak_strain = 0.0;                // axial strain at the peak
  std::size_t peak_index = 0;              // row of the peak
  std::size_t fit_rows = 0;                // rows in the fit window
  double max_unbalanced_pre_peak = 0.0;    // largest ratio from fit_lo x peak to the peak
  double post_peak_stress_fraction = 0.0;  // last row's stress / peak (< 1: past the peak)
};
CompressionMeasures analyse_compression(const SpecimenCurve& c, double fit_lo = 0.1,
                                        double fit_hi = 0.5);

// Brazilian (indirect) tensile strength of a disc of diameter d and thickness t failing at
// force p: sigma_t = 2 P / (pi D t) (ISRM 1978, the elastic solution at the disc centre).
double brazilian_strength(double peak_force, double diameter, double thickness);

// Records the specimen curve of a run whose case has a kind = "specimen" entry. The platens are
// the two walls whose normals lie along the specimen axis (z), facing each other; the reference
// state is the system at construction (the built scene).
//
// Lateral strain is measured on the particles, not on walls: the particles whose centres start
// in the middle half of the height (away from the platens, whose friction restrains the ends, as
// lab gauges sit at mid-height) are followed by id, and their lateral displacements u are fitted
// by a uniform radial strain plus a rigid shift, u = eps_lat (X0 - C0) + t, least squares over
// the particles: eps_lat = sum (u - u_mean).(X0 - C0) / sum |X0 - C0|^2. It is exact for a
// homogeneous lateral expansion and weights the outer particles (r^2), like a circumferential
// gauge, while using every particle of the band so that one spalling grain barely moves it.
class SpecimenMonitor {
 public:
  SpecimenMonitor(const SpecimenSpec& spec, const System& s);

  // Appends one row from the current state; returns the columns for the run's series.
  NamedValues sample(const System& s);

  const SpecimenCurve& curve() const { return curve_; }
  const SpecimenSpec& spec() const { return spec_; }

  // The curve recorded so far as checkpoint attributes (/extras/specimen_curve_*), and back:
  // a test resumed from a checkpoint fits E, nu and UCS on the whole curve, as the
  // uninterrupted run does, not on the part after the resume. The rest of the monitor (platens,
  // band, initial gap) comes from the build, which is deterministic.
  io::AttributeList curve_attributes() const;
  // Throws InputError naming the file and attribute on a damaged record; no record: no change.
  void restore_curve(const io::AttributeList& extras, const std::string& path);

  // The named results for summary.json: compression measures for a prism or cylinder, the
  // tensile strength for a disc, and the crack counts.
  NamedValues results(const System& s) const;

 private:
  SpecimenSpec spec_;
  std::size_t lower_ = 0, upper_ = 0;  // platen wall indices
  double gap0_ = 0.0;
  std::vector<ParticleId> band_ids_;
  std::vector<double> band_x0_, band_y0_;  // lateral reference coordinates (x, y)
  double cx0_ = 0.0, cy0_ = 0.0;
  SpecimenCurve curve_;
};

}  // namespace fracdem::core
