#include "core/measure/measure.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "core/io/input_error.hpp"

namespace fracdem::core {

double kinetic_energy(const System& s) {
  const ParticleStore& p = s.particles;
  double ke = 0.0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.flags[k] & k_fixed) continue;
    ke += 0.5 / p.inv_mass[k] * (p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k] + p.vz[k] * p.vz[k]);
    if (p.rotation())  // else no spin
      ke += 0.5 / p.inv_inertia[k] * (p.wx[k] * p.wx[k] + p.wy[k] * p.wy[k] + p.wz[k] * p.wz[k]);
  }
  return ke;
}

double unbalanced_force_ratio(const System& s) {
  const ParticleStore& p = s.particles;
  double unbalanced = 0.0;
  std::size_t free = 0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.flags[k] & (k_fixed | k_prescribed_velocity)) continue;
    const double m = 1.0 / p.inv_mass[k];
    // The force columns hold the damped force; the damping part is kept beside them.
    const bool damped = s.dfx.size() > k;
    const double fx = p.fx[k] - (damped ? s.dfx[k] : 0.0), fy = p.fy[k] - (damped ? s.dfy[k] : 0.0),
                 fz = p.fz[k] - (damped ? s.dfz[k] : 0.0);
    unbalanced += std::hypot(fx + m * s.gravity[0], fy + m * s.gravity[1], fz + m * s.gravity[2]);
    ++free;
  }
  // The last force pass summed |F| over the loaded contacts (a dented pair, 0 < U_n <= U_p,
  // carries no force and is no contact, DESIGN §3.2) and the intact bonds.
  const double contact = s.force_sums.contact + s.force_sums.bond;
  const std::size_t n = s.force_sums.contacts + s.force_sums.bonds;
  if (free == 0) return 0.0;
  if (n == 0 || contact == 0.0) return k_inf;
  return (unbalanced / static_cast<double>(free)) / (contact / static_cast<double>(n));
}

double extent_along(const ParticleStore& p, const std::array<double, 3>& n) {
  double lo = k_inf, hi = -k_inf;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const double c = p.x[k] * n[0] + p.y[k] * n[1] + p.z[k] * n[2];
    lo = std::min(lo, c - p.radius[k]);
    hi = std::max(hi, c + p.radius[k]);
  }
  return hi > lo ? hi - lo : 0.0;
}

CrackCounts crack_counts(const System& s) {
  CrackCounts c;
  for (const Crack& k : s.cracks) {
    c.tensile += k.mode == CrackMode::tensile;
    c.shear += k.mode == CrackMode::shear;
    c.ductile += k.mode == CrackMode::ductile;
  }
  return c;
}

LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y) {
  LineFit f;
  f.n = std::min(x.size(), y.size());
  if (f.n < 2) {
    f.slope = f.intercept = std::numeric_limits<double>::quiet_NaN();
    return f;
  }
  // Centred sums: the strains are ~1e-3 and stresses ~1e7, so raw sums of squares would lose
  // the digits the slope needs.
  double mx = 0.0, my = 0.0;
  for (std::size_t k = 0; k < f.n; ++k) {
    mx += x[k];
    my += y[k];
  }
  mx /= static_cast<double>(f.n);
  my /= static_cast<double>(f.n);
  double sxx = 0.0, sxy = 0.0;
  for (std::size_t k = 0; k < f.n; ++k) {
    sxx += (x[k] - mx) * (x[k] - mx);
    sxy += (x[k] - mx) * (y[k] - my);
  }
  f.slope = sxx > 0.0 ? sxy / sxx : std::numeric_limits<double>::quiet_NaN();
  f.intercept = my - f.slope * mx;
  return f;
}

CompressionMeasures analyse_compression(const SpecimenCurve& c, double fit_lo, double fit_hi) {
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  CompressionMeasures m;
  const std::vector<double>& q = c.deviator_stress;
  if (q.empty()) {
    m.young_modulus = m.poisson_ratio = m.peak_stress = m.peak_strain = nan;
    m.max_unbalanced_pre_peak = m.post_peak_stress_fraction = nan;
    return m;
  }
  m.peak_index = static_cast<std::size_t>(std::max_element(q.begin(), q.end()) - q.begin());
  m.peak_stress = q[m.peak_index];
  m.peak_strain = c.axial_strain[m.peak_index];
  m.post_peak_stress_fraction = m.peak_stress > 0 ? q.back() / m.peak_stress : nan;
  std::vector<double> ex, sq, el;
  std::size_t first = m.peak_index;
  for (std::size_t k = 0; k <= m.peak_index; ++k) {
    if (q[k] >= fit_lo * m.peak_stress) first = std::min(first, k);
    if (q[k] < fit_lo * m.peak_stress || q[k] > fit_hi * m.peak_stress) continue;
    ex.push_back(c.axial_strain[k]);
    sq.push_back(q[k]);
    if (k < c.lateral_strain.size()) el.push_back(c.lateral_strain[k]);
  }
  m.fit_rows = ex.size();
  // Three rows at least: two always make a line, and the fit should average some noise.
  if (m.fit_rows >= 3 && m.peak_stress > 0) {
    m.young_modulus = fit_line(ex, sq).slope;
    // Lateral extension positive, axial compression positive: nu is the slope itself.
    m.poisson_ratio = el.size() == ex.size() ? fit_line(ex, el).slope : nan;
  } else {
    m.young_modulus = m.poisson_ratio = nan;
  }
  m.max_unbalanced_pre_peak = nan;
  for (std::size_t k = first; k <= m.peak_index && k < c.unbalanced.size(); ++k)
    if (std::isfinite(c.unbalanced[k]))
      m.max_unbalanced_pre_peak = std::isnan(m.max_unbalanced_pre_peak)
                                      ? c.unbalanced[k]
                                      : std::max(m.max_unbalanced_pre_peak, c.unbalanced[k]);
  return m;
}

double brazilian_strength(double peak_force, double diameter, double thickness) {
  return 2.0 * peak_force / (std::numbers::pi * diameter * thickness);
}

namespace {

bool along_z(const Wall& w) { return std::abs(w.normal[2]) > 1.0 - 1e-9; }

double normal_force(const Wall& w) {
  // The particles push the wall against its normal: compression positive.
  return -(w.force[0] * w.normal[0] + w.force[1] * w.normal[1] + w.force[2] * w.normal[2]);
}

}  // namespace

SpecimenMonitor::SpecimenMonitor(const SpecimenSpec& spec, const System& s) : spec_(spec) {
  constexpr std::size_t none = std::numeric_limits<std::size_t>::max();
  std::size_t lower = none, upper = none;
  for (std::size_t k = 0; k < s.walls.size(); ++k) {
    const Wall& w = s.walls[k];
    if (!along_z(w)) continue;
    // The innermost wall on each side is the platen (a case may keep spare walls behind it).
    if (w.normal[2] > 0 && (lower == none || w.point[2] > s.walls[lower].point[2])) lower = k;
    if (w.normal[2] < 0 && (upper == none || w.point[2] < s.walls[upper].point[2])) upper = k;
  }
  if (lower == none || upper == none)
    throw std::invalid_argument(
        "a specimen test needs two platens: walls with normals +z (below) and -z (above)");
  lower_ = lower;
  upper_ = upper;
  gap0_ = s.walls[upper_].point[2] - s.walls[lower_].point[2];
  const ParticleStore& p = s.particles;
  double zlo = k_inf, zhi = -k_inf;
  for (std::size_t k = 0; k < p.size(); ++k) {
    zlo = std::min(zlo, p.z[k] - p.radius[k]);
    zhi = std::max(zhi, p.z[k] + p.radius[k]);
  }
  const double h = zhi - zlo;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.z[k] < zlo + 0.25 * h || p.z[k] > zlo + 0.75 * h) continue;
    band_ids_.push_back(p.id[k]);
    band_x0_.push_back(p.x[k]);
    band_y0_.push_back(p.y[k]);
    cx0_ += p.x[k];
    cy0_ += p.y[k];
  }
  if (!band_ids_.empty()) {
    cx0_ /= static_cast<double>(band_ids_.size());
    cy0_ /= static_cast<double>(band_ids_.size());
  }
}

NamedValues SpecimenMonitor::sample(const System& s) {
  const Wall& lo = s.walls[lower_];
  const Wall& hi = s.walls[upper_];
  const double strain = gap0_ > 0 ? 1.0 - (hi.point[2] - lo.point[2]) / gap0_ : 0.0;
  const double force = 0.5 * (normal_force(lo) + normal_force(hi));
  const double stress = force / spec_.cross_section();
  const double deviator = stress - spec_.confining_stress;

  double lateral = 0.0;
  if (spec_.shape != SpecimenShape::disc && !band_ids_.empty()) {
    const ParticleStore& p = s.particles;
    std::vector<std::uint32_t> index(p.next_id(), std::numeric_limits<std::uint32_t>::max());
    for (std::size_t k = 0; k < p.size(); ++k) index[p.id[k]] = static_cast<std::uint32_t>(k);
    const std::size_t n = band_ids_.size();
    double ux = 0.0, uy = 0.0;
    for (std::size_t b = 0; b < n; ++b) {
      const std::uint32_t k = index[band_ids_[b]];
      ux += p.x[k] - band_x0_[b];
      uy += p.y[k] - band_y0_[b];
    }
    ux /= static_cast<double>(n);
    uy /= static_cast<double>(n);
    double num = 0.0, den = 0.0;
    for (std::size_t b = 0; b < n; ++b) {
      const std::uint32_t k = index[band_ids_[b]];
      const double rx = band_x0_[b] - cx0_, ry = band_y0_[b] - cy0_;
      num += (p.x[k] - band_x0_[b] - ux) * rx + (p.y[k] - band_y0_[b] - uy) * ry;
      den += rx * rx + ry * ry;
    }
    lateral = den > 0 ? num / den : 0.0;
  }
  const CrackCounts cc = crack_counts(s);
  const double ratio = unbalanced_force_ratio(s);
  curve_.axial_strain.push_back(strain);
  curve_.lateral_strain.push_back(lateral);
  curve_.axial_stress.push_back(stress);
  curve_.deviator_stress.push_back(deviator);
  curve_.platen_force.push_back(force);
  curve_.cracks.push_back(static_cast<double>(s.bonds_broken));
  curve_.unbalanced.push_back(ratio);
  return {{"axial_strain", strain},
          {"lateral_strain", lateral},
          {"axial_stress", stress},
          {"deviator_stress", deviator},
          {"platen_force", force},
          {"cracks", static_cast<double>(s.bonds_broken)},
          {"cracks_tensile", static_cast<double>(cc.tensile)},
          {"cracks_shear", static_cast<double>(cc.shear)}};
}

NamedValues SpecimenMonitor::results(const System& s) const {
  NamedValues out;
  const CompressionMeasures m = analyse_compression(curve_);
  if (spec_.shape == SpecimenShape::disc) {
    const double peak = curve_.platen_force.empty() ? 0.0
                                                    : *std::max_element(curve_.platen_force.begin(),
                                                                        curve_.platen_force.end());
    out.emplace_back("tensile_strength_Pa", brazilian_strength(peak, spec_.width, spec_.thickness));
    out.emplace_back("peak_force_N", peak);
    out.emplace_back("peak_strain", m.peak_strain);
    out.emplace_back("max_unbalanced_ratio_pre_peak", m.max_unbalanced_pre_peak);
  } else {
    out.emplace_back("young_modulus_Pa", m.young_modulus);
    out.emplace_back("poisson_ratio", m.poisson_ratio);
    out.emplace_back("ucs_Pa", m.peak_stress);
    out.emplace_back("peak_strain", m.peak_strain);
    out.emplace_back("confining_stress_Pa", spec_.confining_stress);
    out.emplace_back("fit_rows", static_cast<double>(m.fit_rows));
    out.emplace_back("max_unbalanced_ratio_pre_peak", m.max_unbalanced_pre_peak);
    out.emplace_back("post_peak_stress_fraction", m.post_peak_stress_fraction);
  }
  const CrackCounts cc = crack_counts(s);
  out.emplace_back("broken_bonds", static_cast<double>(s.bonds_broken));
  out.emplace_back("tensile_cracks", static_cast<double>(cc.tensile));
  out.emplace_back("shear_cracks", static_cast<double>(cc.shear));
  return out;
}

namespace {

// Each column travels as comma-separated %.17g strings (exact for doubles) of at most
// k_curve_chunk values: an HDF5 attribute in the object header holds at most 64 KiB.
constexpr std::size_t k_curve_chunk = 1000;

std::vector<std::pair<const char*, std::vector<double> SpecimenCurve::*>> curve_columns() {
  return {{"axial_strain", &SpecimenCurve::axial_strain},
          {"lateral_strain", &SpecimenCurve::lateral_strain},
          {"axial_stress", &SpecimenCurve::axial_stress},
          {"deviator_stress", &SpecimenCurve::deviator_stress},
          {"platen_force", &SpecimenCurve::platen_force},
          {"cracks", &SpecimenCurve::cracks},
          {"unbalanced", &SpecimenCurve::unbalanced}};
}

}  // namespace

io::AttributeList SpecimenMonitor::curve_attributes() const {
  io::AttributeList a;
  const std::size_t rows = curve_.size();
  a.emplace_back("specimen_curve_rows", static_cast<std::int64_t>(rows));
  for (const auto& [name, member] : curve_columns()) {
    const std::vector<double>& col = curve_.*member;
    for (std::size_t c = 0; c * k_curve_chunk < rows; ++c) {
      std::string text;
      char buf[32];
      for (std::size_t r = c * k_curve_chunk; r < std::min(rows, (c + 1) * k_curve_chunk); ++r) {
        std::snprintf(buf, sizeof buf, "%.17g", col[r]);
        if (!text.empty()) text += ',';
        text += buf;
      }
      a.emplace_back("specimen_curve_" + std::string(name) + "_" + std::to_string(c), text);
    }
  }
  return a;
}

void SpecimenMonitor::restore_curve(const io::AttributeList& extras, const std::string& path) {
  auto find = [&](const std::string& key) { return io::find_attribute(extras, key); };
  auto refuse = [&](const std::string& key, const std::string& why) {
    return InputError("checkpoint '" + path + "': attribute /extras/" + key + ": " + why);
  };
  const auto* n = find("specimen_curve_rows");
  if (!n) return;
  if (!std::holds_alternative<std::int64_t>(*n) || std::get<std::int64_t>(*n) < 0 ||
      std::get<std::int64_t>(*n) > 100'000'000)
    throw refuse("specimen_curve_rows", "expected a row count in [0, 100000000]");
  const auto rows = static_cast<std::size_t>(std::get<std::int64_t>(*n));
  SpecimenCurve restored;
  for (const auto& [name, member] : curve_columns()) {
    std::vector<double>& col = restored.*member;
    col.reserve(rows);
    for (std::size_t c = 0; c * k_curve_chunk < rows; ++c) {
      const std::string key = "specimen_curve_" + std::string(name) + "_" + std::to_string(c);
      const auto* v = find(key);
      if (!v || !std::holds_alternative<std::string>(*v))
        throw refuse(key, "missing or not a string; the file is damaged");
      const std::string& text = std::get<std::string>(*v);
      const char* at = text.c_str();
      while (*at != '\0') {
        char* end = nullptr;
        const double x = std::strtod(at, &end);
        if (end == at || std::isinf(x) || (*end != ',' && *end != '\0'))
          throw refuse(key, "expected comma-separated finite numbers (or nan)");
        col.push_back(x);
        at = *end == ',' ? end + 1 : end;
      }
    }
    if (col.size() != rows)
      throw refuse("specimen_curve_" + std::string(name) + "_0",
                   "holds " + std::to_string(col.size()) + " values, specimen_curve_rows says " +
                       std::to_string(rows));
  }
  curve_ = std::move(restored);
}

}  // namespace fracdem::core
