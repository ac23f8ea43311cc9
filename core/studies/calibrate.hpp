// Automatic micro-parameter calibration (DESIGN §4, §5; issue 10 item 5): finds the grain and
// bond moduli, stiffness ratios, bond tensile strength and cohesion for which a bonded specimen
// shows the rock's Young's modulus E, Poisson's ratio nu, UCS and (with a Brazilian case) BTS.
//
// Method. A bonded-particle specimen has two exact scalings in the quasi-static limit: scaling
// every stiffness by s scales E by s and leaves nu, UCS and BTS (stresses at a given load state)
// unchanged; scaling both bond strengths by s scales UCS and BTS by s and leaves E and nu. So in
// log space the problem separates into
//   log E   = a + h_E(z),   nu = h_nu(z),   log UCS = b + h_U(z),   log BTS = b + h_B(z),
// with a = log of the modulus scale, b = log of the strength level, and the shape variables
// z = (log of the stiffness-ratio scale, log of tensile strength / cohesion), the strengths
// moving as sigma_t ~ e^(b + z/2), c ~ e^(b - z/2). The first trial is the starting point. Then
// each iteration
//   1. fits the shape model h(z) ~ h(z_c) + D (z - z_c) around the best trial so far (c) to
//      every trial, by ridge regression towards D0, the known directions (nu rises and E and
//      the strengths fall with k_n/k_s, BTS follows the tensile strength; measured on the
//      shipped prism), with signs and sizes kept plausible — DEM responses are a little noisy,
//      and a secant through two close noisy trials is not a slope;
//   2. solves h(z_c) + D dz = target for the shape step (nu sets the stiffness ratio, UCS/BTS
//      the strength ratio), each variable limited to a factor 2 per step and clamped to the
//      explored bounds;
//   3. sets a and b by the exact scalings so that the model predicts E and UCS on target;
//   4. runs the trial (UCS and Brazilian side by side) until every target is within tolerance.
// A target that needs a shape variable beyond its bound, when the trial at that bound still
// falls short, is refused with the range of the response seen over the explored interval; the
// iteration limit ends "not converged" with the best trial.
#pragma once

#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "core/io/case_file.hpp"
#include "core/measure/measure.hpp"

namespace fracdem::core {

inline constexpr double k_nan = std::numeric_limits<double>::quiet_NaN();

// [calibrate] (optional case section): the targets and settings of `fracdem calibrate CASE`, an
// alternative to its options. --target or --curve on the command line replaces the section's
// targets and curve as a whole; --tolerance, --max-iterations and --brazilian replace their own
// key. The case reader validates the section (file:line:column, did-you-mean) and `fracdem run`
// ignores it; a resume may change it. Paths are resolved against the case file's folder.
struct CalibrateSpec {
  bool present = false;
  std::string origin;  // "file:line:column: [calibrate]" of the header, for later messages
  double young_modulus = k_nan;  // [Pa] key E
  double poisson_ratio = k_nan;  // key nu
  double ucs = k_nan;            // [Pa]
  double bts = k_nan;            // [Pa]
  std::string bts_origin;        // "file:line:column: [calibrate]: key 'bts'" when given
  std::string curve;             // measured stress-strain CSV; "" none
  std::string curve_origin;
  std::string brazilian;  // Brazilian disc case for bts; "" none
  std::optional<double> tolerance;
  std::optional<int> max_trials;
  bool has_targets() const {
    return std::isfinite(young_modulus) || std::isfinite(poisson_ratio) || std::isfinite(ucs) ||
           std::isfinite(bts);
  }
};

// The [calibrate] section of a read case (its text with its --set overrides; defined beside the
// case reader, which has already refused a bad section when `spec` was read).
CalibrateSpec calibrate_section(const CaseSpec& spec);

struct CalibrationTargets {
  double young_modulus = k_nan;  // [Pa] required
  double poisson_ratio = k_nan;  // optional: without it the stiffness ratios stay
  double ucs = k_nan;            // [Pa] required
  double bts = k_nan;            // [Pa] optional: needs a Brazilian case
  bool has_nu() const { return std::isfinite(poisson_ratio); }
  bool has_bts() const { return std::isfinite(bts); }
};

// Parses "E=16.8GPa,nu=0.30,ucs=80MPa[,bts=8MPa]" (keys case-insensitive; stresses need a
// unit). Throws InputError naming `option` and the item when a value is no number, lacks its
// unit, is negative or out of range (nu in (0, 0.5)), a key is unknown or repeated.
// With require_e_ucs false (a measured curve supplies them) E and ucs may be absent.
CalibrationTargets parse_targets(const std::string& text, const std::string& option = "--target",
                                 bool require_e_ucs = true);

// A measured stress–strain curve (lab test): strictly increasing axial strain (compression
// positive, a fraction), stress [Pa], optionally lateral strain (extension positive).
struct MeasuredCurve {
  std::string file;
  std::vector<double> axial_strain, stress, lateral_strain;  // lateral empty when not given
};

// Reads a CSV with a header naming the columns: axial_strain, one stress column (stress_Pa,
// stress_MPa, stress_GPa, or deviator_stress in Pa as in a fracdem series.csv) and optionally
// lateral_strain; other columns are ignored. Throws InputError with file:line:column for a
// missing or repeated column, a cell that is no finite number, non-increasing strain, or fewer
// than k_min_curve_points rows, or too few rows in the elastic fit window.
inline constexpr std::size_t k_min_curve_points = 10;
MeasuredCurve read_curve_csv(const std::filesystem::path& file);

// The curve's E, nu (NaN without lateral strain) and UCS by the same fit as a specimen run.
CompressionMeasures measure_curve(const MeasuredCurve& c);

// RMS of (model stress - measured stress) over the measured points inside the common strain
// range (up to the end of the shorter curve), relative to the measured peak stress; the model is
// interpolated linearly in strain. NaN when the ranges do not overlap.
double curve_misfit(const MeasuredCurve& measured, const std::vector<double>& model_strain,
                    const std::vector<double>& model_stress);

// The micro-parameters calibration adjusts (one material and its bond model).
struct MicroParameters {
  double grain_modulus = 0.0;          // [Pa] youngs_modulus
  double bond_modulus = 0.0;           // [Pa]
  double grain_stiffness_ratio = 1.0;  // k_n / k_s
  double bond_stiffness_ratio = 1.0;
  double tensile_strength = 0.0;  // [Pa]
  double cohesion = 0.0;          // [Pa]
};

// What one trial measured. bts NaN when no Brazilian case runs; seconds = wall clock.
struct Response {
  double young_modulus = k_nan, poisson_ratio = k_nan, ucs = k_nan, bts = k_nan;
  double seconds = 0.0;
};

struct CalibrationSettings {
  double tolerance = 0.03;  // relative, every target
  int max_iterations = 15;  // trial runs (one UCS + one Brazilian each)
  // Bounds of the explored shape: the larger of the two stiffness ratios k_n/k_s stays within
  // [stiffness_ratio_min, stiffness_ratio_max], and tensile strength / cohesion within
  // [strength_ratio_min, strength_ratio_max]. k_s > k_n has no grain-scale meaning; above 20
  // nu rises ever more slowly (the shipped prism 6 grains across: nu 0.30, 0.35, 0.39 at
  // k_n/k_s = 10, 20, 40) while E and UCS keep falling, and shear springs 20x softer than the
  // normal ones are already beyond what bonded-particle models use.
  double stiffness_ratio_min = 1.0, stiffness_ratio_max = 20.0;
  double strength_ratio_min = 0.1, strength_ratio_max = 4.0;
  double max_step = std::log(2.0);  // largest change of each shape variable per iteration (log)
};

struct Iteration {
  int index = 0;  // from 1
  MicroParameters parameters;
  Response response;
  // Relative errors (measured / target - 1), NaN for targets not given.
  double error_e = k_nan, error_nu = k_nan, error_ucs = k_nan, error_bts = k_nan;
  double worst_error() const;
};

enum class CalibrationStatus { converged, unreachable, not_converged };
const char* status_name(CalibrationStatus s);

struct CalibrationResult {
  CalibrationStatus status = CalibrationStatus::not_converged;
  std::vector<Iteration> history;
  std::size_t best = 0;  // history index of the smallest worst error (the last when converged)
  std::string message;   // the reason, with the reachable range when unreachable
  // Unreachable: which target, and the range of that quantity over the explored trials.
  std::string unreachable_target;
  double reachable_lo = k_nan, reachable_hi = k_nan;
};

// One trial at the given parameters (iteration from 1). May throw; the exception ends the
// calibration and propagates.
using Evaluator = std::function<Response(const MicroParameters&, int iteration)>;
using IterationObserver = std::function<void(const Iteration&)>;

// The iteration described at the top of this file. Requires finite E and UCS targets, and a
// Brazilian response (bts) from the evaluator when targets.bts is given.
CalibrationResult calibrate(const MicroParameters& start, const CalibrationTargets& targets,
                            const CalibrationSettings& settings, const Evaluator& evaluate,
                            const IterationObserver& observe = {});

// ---------------------------------------------------------------- DEM trials

// The material of the case's specimen and its bond model, read from a parsed case. Throws
// InputError naming the file when the case has no kind = "specimen" entry, no [[bond_model]]
// for that material, stiffnesses given as kn/kn_bar instead of moduli, or infinite strengths.
struct CalibratedEntries {
  std::string material;
  std::size_t material_index = 0, bond_model_index = 0;
};
CalibratedEntries calibrated_entries(const CaseSpec& spec);
MicroParameters start_parameters(const CaseSpec& spec);

// The --set overrides that put `p` into a case (material by name, bond model by index).
std::vector<std::string> parameter_overrides(const CaseSpec& spec, const MicroParameters& p);

struct TrialOutcome {
  NamedValues results;  // as summary.json's specimen results
  SpecimenCurve curve;
  double seconds = 0.0;
};

// Runs a specimen case as `fracdem run` does (read_case_file with `sets`, build_system, every
// stage, the specimen monitor sampled every series_interval steps) on at most `threads` worker
// threads, without writing files. RunFailure (a guard) propagates.
TrialOutcome run_specimen_trial(const std::filesystem::path& case_file,
                                const std::vector<std::string>& sets, std::size_t threads);

// One calibration trial: the UCS case and, when given, the Brazilian case with the same
// parameters, side by side on threads split between them. `sets` are the user's --set options
// (applied to both cases before the parameters), `brazilian_sets` to the disc only, after them. E,
// nu and UCS come from the UCS run's specimen results, BTS from the disc's tensile_strength_Pa (NaN
// without a Brazilian case).
struct CalibrationCases {
  std::filesystem::path ucs, brazilian;  // brazilian empty: none
  std::vector<std::string> sets, brazilian_sets;
  CaseSpec ucs_spec, brazilian_spec;  // parsed with the sets, for the override addresses
};
// Parses both cases and checks them for calibration (InputError naming the file): a specimen
// with a bond model in each, the Brazilian one a disc and the UCS one a prism or cylinder.
CalibrationCases load_calibration_cases(const std::filesystem::path& ucs,
                                        const std::filesystem::path& brazilian,
                                        const std::vector<std::string>& sets,
                                        const std::vector<std::string>& brazilian_sets = {});
struct DemTrial {
  Response response;
  TrialOutcome ucs, brazilian;
};
DemTrial run_calibration_trial(const CalibrationCases& cases, const MicroParameters& p,
                               std::size_t threads);

// The [[material]] and [[bond_model]] blocks of the calibrated entries, ready to paste into or
// replace in another case; every other key of the two entries as in `spec`.
std::string calibrated_toml(const CaseSpec& spec, const MicroParameters& p,
                            const std::string& header_comment);

}  // namespace fracdem::core
