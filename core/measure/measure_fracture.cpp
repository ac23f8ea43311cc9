#include "core/measure/measure_fracture.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

#include "core/io/input_error.hpp"

namespace fracdem::core {

namespace {
constexpr double k_nan = std::numeric_limits<double>::quiet_NaN();

double wrap(double v, double lo, double hi) {
  const double len = hi - lo;
  double t = std::fmod(v - lo, len);
  if (t < 0) t += len;
  return t;
}

double sphere_volume(double r) { return 4.0 / 3.0 * std::numbers::pi * r * r * r; }
}  // namespace

int BinGrid::bin_of(double x, double y) const {
  const int ix = std::min(nx - 1, static_cast<int>(wrap(x, x0, x1) / (x1 - x0) * nx));
  const int iy = std::min(ny - 1, static_cast<int>(wrap(y, y0, y1) / (y1 - y0) * ny));
  return iy * nx + ix;
}

Stats stats_of(std::span<const double> v) {
  Stats s;
  double sum = 0, sum2 = 0;
  s.min = std::numeric_limits<double>::infinity();
  s.max = -s.min;
  for (double a : v) {
    if (!std::isfinite(a)) continue;
    ++s.n;
    sum += a;
    s.min = std::min(s.min, a);
    s.max = std::max(s.max, a);
  }
  if (s.n == 0) return Stats{};
  s.mean = sum / static_cast<double>(s.n);
  for (double a : v)
    if (std::isfinite(a)) sum2 += (a - s.mean) * (a - s.mean);
  s.std = std::sqrt(sum2 / static_cast<double>(s.n));
  return s;
}

ApertureMap aperture_map(const GrainView& g, const BinGrid& grid) {
  ApertureMap m;
  m.grid = grid;
  const std::size_t nb = static_cast<std::size_t>(grid.nx * grid.ny);
  m.lower.assign(nb, -std::numeric_limits<double>::infinity());
  m.upper.assign(nb, std::numeric_limits<double>::infinity());
  for (std::size_t k = 0; k < g.x.size(); ++k) {
    const std::size_t b = static_cast<std::size_t>(grid.bin_of(g.x[k], g.y[k]));
    if (g.role[k] == CellRole::lower) m.lower[b] = std::max(m.lower[b], g.z[k] + g.radius[k]);
    if (g.role[k] == CellRole::upper) m.upper[b] = std::min(m.upper[b], g.z[k] - g.radius[k]);
  }
  m.width.resize(nb);
  for (std::size_t b = 0; b < nb; ++b) {
    if (!std::isfinite(m.lower[b])) m.lower[b] = k_nan;
    if (!std::isfinite(m.upper[b])) m.upper[b] = k_nan;
    m.width[b] = m.upper[b] - m.lower[b];  // NaN when either is
  }
  m.stats = stats_of(m.width);
  return m;
}

EmbedmentStats embedment(const GrainView& g, const ApertureMap& preload) {
  std::vector<double> lo, up, both;
  for (std::size_t k = 0; k < g.x.size(); ++k) {
    if (g.role[k] != CellRole::proppant || g.touch.empty() || g.touch[k] == 0) continue;
    const std::size_t b = static_cast<std::size_t>(preload.grid.bin_of(g.x[k], g.y[k]));
    if ((g.touch[k] & k_touch_lower) && std::isfinite(preload.lower[b])) {
      lo.push_back(std::max(0.0, preload.lower[b] - (g.z[k] - g.radius[k])));
      both.push_back(lo.back());
    }
    if ((g.touch[k] & k_touch_upper) && std::isfinite(preload.upper[b])) {
      up.push_back(std::max(0.0, g.z[k] + g.radius[k] - preload.upper[b]));
      both.push_back(up.back());
    }
  }
  return {stats_of(lo), stats_of(up), stats_of(both)};
}

PlasticZone plastic_zone(const GrainView& g, const ApertureMap& preload) {
  PlasticZone z;
  std::vector<double> lo, up, both;
  for (std::size_t k = 0; k < g.x.size(); ++k) {
    const bool lower = g.role[k] == CellRole::lower, upper = g.role[k] == CellRole::upper;
    if (!lower && !upper) continue;
    ++z.shale;
    if ((g.flags[k] & k_yielded) == 0) continue;
    ++z.count;
    z.volume += sphere_volume(g.radius[k]);
    const std::size_t b = static_cast<std::size_t>(preload.grid.bin_of(g.x[k], g.y[k]));
    const double level = lower ? preload.lower[b] : preload.upper[b];
    if (!std::isfinite(level)) continue;
    const double d = std::max(0.0, lower ? level - g.z[k] : g.z[k] - level);
    (lower ? lo : up).push_back(d);
    both.push_back(d);
  }
  z.fraction = z.shale > 0 ? static_cast<double>(z.count) / static_cast<double>(z.shale) : 0.0;
  z.depth_lower = stats_of(lo);
  z.depth_upper = stats_of(up);
  z.depth = stats_of(both);
  return z;
}

double kozeny_carman(double d50, double porosity) {
  if (!(porosity > 0)) return 0.0;
  if (porosity >= 1) return std::numeric_limits<double>::infinity();
  return d50 * d50 * porosity * porosity * porosity / (180.0 * (1 - porosity) * (1 - porosity));
}

PackProperties pack_properties(const GrainView& g, const ApertureMap& now) {
  PackProperties p;
  for (double w : now.width)
    if (std::isfinite(w)) p.gap_volume += now.grid.bin_area() * std::max(0.0, w);
  std::vector<std::pair<double, double>> d_mass;  // diameter, volume (mass at one density)
  double total = 0;
  for (std::size_t k = 0; k < g.x.size(); ++k) {
    if (g.role[k] != CellRole::proppant) continue;
    const double v = sphere_volume(g.radius[k]);
    p.solid_volume += v;
    d_mass.emplace_back(2 * g.radius[k], v);
    total += v;
  }
  std::sort(d_mass.begin(), d_mass.end());
  double acc = 0;
  for (const auto& [d, v] : d_mass) {
    acc += v;
    if (acc >= 0.5 * total) {
      p.d50 = d;
      break;
    }
  }
  p.porosity = p.gap_volume > 0 ? std::clamp(1.0 - p.solid_volume / p.gap_volume, 0.0, 1.0) : 0.0;
  p.permeability = kozeny_carman(p.d50, p.porosity);
  p.conductivity = p.permeability * now.stats.mean;
  return p;
}

FractureView fracture_grains(const System& s, std::span<const CellRole> role_by_id) {
  const ParticleStore& p = s.particles;
  FractureView f;
  f.role.resize(p.size());
  for (std::size_t k = 0; k < p.size(); ++k)
    f.role[k] = p.id[k] < role_by_id.size() ? role_by_id[p.id[k]] : CellRole::other;
  f.touch.assign(p.size(), 0);
  const PairList& c = s.pairs;
  for (std::size_t k = 0; k < c.size(); ++k) {
    if (!c.active[k]) continue;
    const std::uint32_t a = c.i[k], b = c.j[k];
    for (auto [q, o] : {std::pair{a, b}, std::pair{b, a}}) {
      if (f.role[q] != CellRole::proppant) continue;
      if (f.role[o] == CellRole::lower) f.touch[q] |= k_touch_lower;
      if (f.role[o] == CellRole::upper) f.touch[q] |= k_touch_upper;
    }
  }
  const std::size_t n = p.size();
  f.view = GrainView{{p.x.data(), n}, {p.y.data(), n},     {p.z.data(), n}, {p.radius.data(), n},
                     f.role,          {p.flags.data(), n}, f.touch};
  return f;
}

FractureMonitor::FractureMonitor(const System& s, int bins, const std::string& platen) {
  const ParticleStore& p = s.particles;
  const std::vector<std::uint8_t> shale = shale_materials(s.materials);
  double zsum = 0;
  std::size_t np = 0;
  for (std::size_t k = 0; k < p.size(); ++k)
    if (!shale[p.material[k]]) zsum += p.z[k], ++np;
  const double mid =
      np > 0 ? zsum / static_cast<double>(np) : 0.5 * (s.domain.lo[2] + s.domain.hi[2]);
  role_by_id_.assign(p.next_id(), CellRole::other);
  for (std::size_t k = 0; k < p.size(); ++k)
    role_by_id_[p.id[k]] = !shale[p.material[k]] ? CellRole::proppant
                           : p.z[k] < mid        ? CellRole::lower
                                                 : CellRole::upper;
  grid_.x0 = s.domain.lo[0], grid_.x1 = s.domain.hi[0];
  grid_.y0 = s.domain.lo[1], grid_.y1 = s.domain.hi[1];
  grid_.nx = grid_.ny = bins;
  platen_ = s.walls.size();
  for (std::size_t w = 0; w < s.walls.size(); ++w)
    if (s.walls[w].name == platen) platen_ = w;
  if (platen_ == s.walls.size())
    throw std::invalid_argument("fracture measures: no wall named '" + platen + "'");
}

void FractureMonitor::set_reference(const System& s) {
  const FractureView f = fracture_grains(s, role_by_id_);
  ref_ = aperture_map(f.view, grid_);
  has_ref_ = true;
}

io::AttributeList FractureMonitor::reference_attributes() const {
  io::AttributeList a;
  if (!has_ref_) return a;
  a.emplace_back("fracture_ref_bins", static_cast<std::int64_t>(ref_.width.size()));
  // Bins without a face are NaN (HDF5 keeps NaN as it is).
  for (std::size_t b = 0; b < ref_.width.size(); ++b) {
    a.emplace_back("fracture_ref_lower_" + std::to_string(b), ref_.lower[b]);
    a.emplace_back("fracture_ref_upper_" + std::to_string(b), ref_.upper[b]);
  }
  return a;
}

void FractureMonitor::restore_reference(const io::AttributeList& extras, const std::string& path) {
  auto find = [&](const std::string& key) { return io::find_attribute(extras, key); };
  auto refuse = [&](const std::string& key, const std::string& why) {
    return InputError("checkpoint '" + path + "': attribute /extras/" + key + ": " + why);
  };
  const auto* bins = find("fracture_ref_bins");
  if (!bins) return;  // taken before the reference was: the first stage sets it
  const std::size_t nb = static_cast<std::size_t>(grid_.nx * grid_.ny);
  if (!std::holds_alternative<std::int64_t>(*bins) ||
      std::get<std::int64_t>(*bins) != static_cast<std::int64_t>(nb))
    throw refuse("fracture_ref_bins",
                 "expected the integer " + std::to_string(nb) + " (bins of the aperture map, " +
                     "[measure] fracture_bins squared); a resume may not change fracture_bins "
                     "once the reference is taken");
  ApertureMap m;
  m.grid = grid_;
  m.lower.resize(nb);
  m.upper.resize(nb);
  m.width.resize(nb);
  for (std::size_t b = 0; b < nb; ++b) {
    for (auto [name, out] : {std::pair{"fracture_ref_lower_", &m.lower[b]},
                             std::pair{"fracture_ref_upper_", &m.upper[b]}}) {
      const std::string key = name + std::to_string(b);
      const auto* v = find(key);
      if (!v || !std::holds_alternative<double>(*v))
        throw refuse(key, "missing or not a floating-point number; the file is damaged");
      const double x = std::get<double>(*v);
      if (std::isinf(x)) throw refuse(key, "infinite; expected a face height [m] or NaN");
      *out = x;
    }
    m.width[b] = m.upper[b] - m.lower[b];
  }
  m.stats = stats_of(m.width);
  ref_ = std::move(m);
  has_ref_ = true;
}

NamedValues FractureMonitor::measure(const System& s) const {
  const FractureView f = fracture_grains(s, role_by_id_);
  const ApertureMap now = aperture_map(f.view, grid_);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  NamedValues v;
  v.emplace_back("closure_stress_Pa", s.walls[platen_].stress);
  v.emplace_back("aperture_initial_m", has_ref_ ? ref_.stats.mean : nan);
  v.emplace_back("aperture_mean_m", now.stats.mean);
  v.emplace_back("aperture_min_m", now.stats.min);
  v.emplace_back("aperture_max_m", now.stats.max);
  v.emplace_back("aperture_std_m", now.stats.std);
  const ApertureMap& base = has_ref_ ? ref_ : now;
  const EmbedmentStats e = embedment(f.view, base);
  v.emplace_back("embedment_mean_m", has_ref_ ? e.both.mean : nan);
  v.emplace_back("embedment_max_m", has_ref_ ? e.both.max : nan);
  v.emplace_back("embedment_lower_mean_m", has_ref_ ? e.lower.mean : nan);
  v.emplace_back("embedment_upper_mean_m", has_ref_ ? e.upper.mean : nan);
  v.emplace_back("embedment_grains", static_cast<double>(e.both.n));
  const PlasticZone z = plastic_zone(f.view, base);
  v.emplace_back("plastic_zone_count", static_cast<double>(z.count));
  v.emplace_back("plastic_zone_fraction", z.fraction);
  v.emplace_back("plastic_zone_volume_m3", z.volume);
  v.emplace_back("plastic_zone_depth_mean_m", has_ref_ ? z.depth.mean : nan);
  v.emplace_back("plastic_zone_depth_max_m", has_ref_ ? z.depth.max : nan);
  v.emplace_back("plastic_zone_lower_count", static_cast<double>(z.depth_lower.n));
  v.emplace_back("plastic_zone_upper_count", static_cast<double>(z.depth_upper.n));
  const PackProperties pk = pack_properties(f.view, now);
  v.emplace_back("pack_porosity", pk.porosity);
  v.emplace_back("d50_m", pk.d50);
  v.emplace_back("permeability_m2", pk.permeability);
  v.emplace_back("conductivity_m3", pk.conductivity);
  const CrackCounts c = crack_counts(s);
  v.emplace_back("cracks_tensile", static_cast<double>(c.tensile));
  v.emplace_back("cracks_shear", static_cast<double>(c.shear));
  return v;
}

}  // namespace fracdem::core
