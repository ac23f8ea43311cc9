#include "core/case_file.hpp"

#include <toml++/toml.h>
#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <numbers>
#include <random>
#include <set>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "core/input_error.hpp"
#include "core/neighbor_search.hpp"
#include "core/units.hpp"
#include "kernels/dispatch.hpp"

namespace fracdem::core {

namespace {

// ---------------------------------------------------------------- messages

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

// " (did you mean 'x'?)" when a candidate is close enough to be a likely typo, else "".
std::string did_you_mean(std::string_view given, const std::vector<std::string>& candidates) {
  std::string best;
  std::size_t best_d = std::numeric_limits<std::size_t>::max();
  for (const auto& c : candidates) {
    const std::size_t d = edit_distance(given, c);
    if (d < best_d) {
      best_d = d;
      best = c;
    }
  }
  const std::size_t limit = std::max<std::size_t>(2, given.size() / 3);
  return best_d <= limit ? " (did you mean '" + best + "'?)" : "";
}

std::string join(const std::vector<std::string>& v, const char* sep = ", ") {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : sep) + s;
  return out;
}

std::string location(const std::string& file, const toml::source_region& r) {
  const std::string f = r.path ? *r.path : file;
  // A value from a --set option has no line worth naming: the option is the location.
  if (!r.begin || f.starts_with("--set ")) return f;
  return f + ":" + std::to_string(r.begin.line) + ":" + std::to_string(r.begin.column);
}

std::string show(const toml::node& n) {
  std::ostringstream os;
  if (n.is_table())
    os << "a table";
  else
    n.visit([&](auto&& v) { os << v; });
  std::string s = os.str();
  for (char& c : s)
    if (c == '\n') c = ' ';
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

// Accepted interval of a number; NaN is never accepted, infinity only with allow_inf.
struct Range {
  double lo = -k_inf, hi = k_inf;
  bool lo_open = false, hi_open = false, allow_inf = false;

  bool contains(double v) const {
    if (std::isnan(v)) return false;
    if (std::isinf(v) && !allow_inf) return false;
    if (lo_open ? !(v > lo) : !(v >= lo)) return false;
    if (hi_open ? !(v < hi) : !(v <= hi)) return false;
    return true;
  }
  std::string text(double scale = 1.0, const char* unit = "") const {
    auto num = [&](double v) {
      std::ostringstream os;
      os << v / scale << unit;
      return os.str();
    };
    std::string out;
    if (lo > -k_inf && hi < k_inf)
      out = std::string("in ") + (lo_open ? "(" : "[") + num(lo) + ", " + num(hi) +
            (hi_open ? ")" : "]");
    else if (lo > -k_inf)
      out = std::string(lo_open ? "> " : ">= ") + num(lo);
    else if (hi < k_inf)
      out = std::string(hi_open ? "< " : "<= ") + num(hi);
    else
      out = "a number";
    return allow_inf ? out + " (inf allowed)" : out + ", finite";
  }
};

constexpr Range k_any{};
constexpr Range k_positive{0.0, k_inf, true, false, false};
constexpr Range k_positive_or_inf{0.0, k_inf, true, false, true};
constexpr Range k_non_negative{0.0, k_inf, false, false, false};
constexpr Range k_unit_open{0.0, 1.0, false, true, false};  // [0, 1)
constexpr Range k_unit_closed{0.0, 1.0, false, false, false};

// ---------------------------------------------------------------- reading a table

struct Context {
  std::string file;
};

// One TOML table being read. Every accessor records its key as known; finish() refuses the
// keys no accessor asked for, so a typo never silently falls back to a default.
class Reader {
 public:
  Reader(const Context& ctx, const toml::table& t, std::string where)
      : ctx_(ctx), t_(t), where_(std::move(where)) {}

  const std::string& where() const { return where_; }
  int line() const { return static_cast<int>(t_.source().begin.line); }
  const Context& context() const { return ctx_; }

  const toml::node* node(std::string_view key) {
    known_.emplace_back(key);
    return t_.get(key);
  }
  bool has(std::string_view key) const { return t_.contains(key); }

  [[noreturn]] void fail(std::string_view key, const toml::node& n,
                         const std::string& expected) const {
    throw InputError(location(ctx_.file, n.source()) + ": " + where_ + ": key '" +
                     std::string(key) + "' = " + show(n) + ": expected " + expected);
  }
  [[noreturn]] void fail_missing(std::string_view key, const std::string& expected) const {
    throw InputError(location(ctx_.file, t_.source()) + ": " + where_ + ": missing key '" +
                     std::string(key) + "' (" + expected + ")");
  }
  [[noreturn]] void fail_table(const std::string& message) const {
    throw InputError(location(ctx_.file, t_.source()) + ": " + where_ + ": " + message);
  }

  double number_of(std::string_view key, const toml::node& n, Dimension d, Range r,
                   std::string_view element = "") const {
    double v = 0.0;
    const std::string what = describe(d) + ", e.g. " + example(d);
    if (n.is_integer()) {
      v = static_cast<double>(n.as_integer()->get());
    } else if (n.is_floating_point()) {
      v = n.as_floating_point()->get();
    } else if (n.is_string()) {
      const std::string& text = n.as_string()->get();
      Quantity q;
      try {
        q = parse_quantity(text);
      } catch (const std::invalid_argument& e) {
        fail(key, n, std::string(element) + what + "; " + e.what());
      }
      if (q.dimension != d)
        fail(key, n,
             std::string(element) + what + ", but '" + text + "' is " + describe(q.dimension));
      v = q.value;
    } else {
      fail(key, n,
           std::string(element) + what + " as a number (SI) or a \"<number> <unit>\" string");
    }
    if (!r.contains(v)) {
      // Limits in the unit a person writes: degrees for angles, the SI unit otherwise.
      const std::string si = describe(d);
      const auto open = si.find(" ("), close = si.rfind(')');
      std::string unit =
          open == std::string::npos ? "" : " " + si.substr(open + 2, close - open - 2);
      if (unit == " 1") unit.clear();
      const bool angle = d == dim::angle;
      fail(key, n,
           std::string(element) + "a value " +
               r.text(angle ? std::numbers::pi / 180.0 : 1.0, angle ? " deg" : unit.c_str()));
    }
    return v;
  }

  std::optional<double> quantity(std::string_view key, Dimension d, Range r = k_any) {
    const toml::node* n = node(key);
    if (!n) return std::nullopt;
    return number_of(key, *n, d, r);
  }
  double quantity_or(std::string_view key, Dimension d, double fallback, Range r = k_any) {
    return quantity(key, d, r).value_or(fallback);
  }
  double required_quantity(std::string_view key, Dimension d, Range r = k_any) {
    const auto v = quantity(key, d, r);
    if (!v) fail_missing(key, describe(d) + ", e.g. " + example(d));
    return *v;
  }

  std::optional<Vec3d> vec3(std::string_view key, Dimension d, Range r = k_any) {
    const toml::node* n = node(key);
    if (!n) return std::nullopt;
    const toml::array* a = n->as_array();
    if (!a || a->size() != 3)
      fail(key, *n,
           "an array of 3 components, each " + describe(d) + ", e.g. [0, 0, " + example(d) + "]");
    Vec3d v{};
    for (std::size_t c = 0; c < 3; ++c)
      v[c] = number_of(key, *a->get(c), d, r, "component " + std::to_string(c) + " to be ");
    return v;
  }
  Vec3d required_vec3(std::string_view key, Dimension d, Range r = k_any) {
    const auto v = vec3(key, d, r);
    if (!v) fail_missing(key, "an array of 3 components, each " + describe(d));
    return *v;
  }

  std::optional<std::int64_t> integer(std::string_view key, std::int64_t lo,
                                      std::int64_t hi = std::numeric_limits<std::int64_t>::max()) {
    const toml::node* n = node(key);
    if (!n) return std::nullopt;
    if (!n->is_integer()) fail(key, *n, "an integer (no decimal point, no unit)");
    const std::int64_t v = n->as_integer()->get();
    if (v < lo || v > hi)
      fail(key, *n,
           "an integer >= " + std::to_string(lo) +
               (hi < std::numeric_limits<std::int64_t>::max() ? " and <= " + std::to_string(hi)
                                                              : ""));
    return v;
  }

  std::optional<bool> boolean(std::string_view key) {
    const toml::node* n = node(key);
    if (!n) return std::nullopt;
    if (!n->is_boolean()) fail(key, *n, "true or false");
    return n->as_boolean()->get();
  }

  std::optional<std::string> string(std::string_view key) {
    const toml::node* n = node(key);
    if (!n) return std::nullopt;
    if (!n->is_string()) fail(key, *n, "a string in double quotes");
    return n->as_string()->get();
  }

  // A string from a fixed list; `hints` explains choices that are known but refused.
  std::string choice(std::string_view key, const std::vector<std::string>& allowed,
                     const std::string& fallback,
                     const std::vector<std::pair<std::string, std::string>>& hints = {}) {
    const auto s = string(key);
    if (!s) return fallback;
    if (std::find(allowed.begin(), allowed.end(), *s) != allowed.end()) return *s;
    const toml::node& n = *t_.get(key);
    for (const auto& [name, why] : hints)
      if (*s == name) fail(key, n, "one of " + join(allowed) + "; '" + name + "' " + why);
    fail(key, n, "one of " + join(allowed) + did_you_mean(*s, allowed));
  }

  const toml::table* table(std::string_view key) {
    const toml::node* n = node(key);
    if (!n) return nullptr;
    if (!n->is_table()) fail(key, *n, "a table");
    return n->as_table();
  }

  // Refuses every key no accessor asked for.
  void finish(const std::string& note = "") const {
    for (auto&& [k, v] : t_) {
      const std::string key(k.str());
      if (std::find(known_.begin(), known_.end(), key) != known_.end()) continue;
      throw InputError(location(ctx_.file, k.source()) + ": " + where_ + ": unknown key '" + key +
                       "'" + did_you_mean(key, known_) + note + "; known keys: " + join(known_));
    }
  }

 private:
  const Context& ctx_;
  const toml::table& t_;
  std::string where_;
  std::vector<std::string> known_;
};

// Every entry of an array of tables [[name]]; refuses a plain table or value under the name.
std::vector<const toml::table*> table_array(Reader& root, std::string_view key) {
  std::vector<const toml::table*> out;
  const toml::node* n = root.node(key);
  if (!n) return out;
  const toml::array* a = n->as_array();
  if (!a || !a->is_array_of_tables())
    root.fail(key, *n, "an array of tables, written [[" + std::string(key) + "]]");
  for (const auto& e : *a) out.push_back(e.as_table());
  return out;
}

std::string entry_name(const std::string& section, std::size_t k, const std::string& name) {
  std::string s = "[[" + section + "]] #" + std::to_string(k + 1);
  if (!name.empty()) s += " '" + name + "'";
  return s;
}

// The "name" of an array-of-tables entry, if it is a string.
std::string peek_name(const toml::table& t) {
  if (const auto* n = t.get("name"); n && n->is_string()) return n->as_string()->get();
  return "";
}

// ---------------------------------------------------------------- sections

SimulationSpec read_simulation(Reader& r) {
  SimulationSpec s;
  if (auto name = r.string("name")) {
    const bool safe = !name->empty() && std::all_of(name->begin(), name->end(), [](char c) {
      return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
    });
    if (!safe || *name == "." || *name == "..")
      r.fail("name", *r.node("name"),
             "a non-empty name of letters, digits, '_', '-', '.' (it names the output folder)");
    s.name = *name;
  }
  s.dt = r.quantity_or("dt", dim::time, 0.0, k_positive);
  s.safety = r.quantity_or("safety", dim::dimensionless, s.safety, {0.0, 1.0, true, false});
  s.seed = static_cast<std::uint64_t>(r.integer("seed", 0).value_or(1));
  s.threads = static_cast<std::uint32_t>(r.integer("threads", 0, 4096).value_or(0));
  s.kernel = r.choice("kernel", {"auto", "scalar", "avx2", "avx512"}, "");
  if (!s.kernel.empty() && s.kernel != "auto" &&
      !kernels::isa_supported(kernels::parse_isa(s.kernel)))
    r.fail("kernel", *r.node("kernel"),
           "an instruction set this CPU has: '" + s.kernel + "' is not supported here (try auto)");
  s.precision = r.choice("precision", {"double", "float"}, "double");
  s.skin = r.quantity_or("skin", dim::length, 0.0, k_positive);
  s.dt_update_interval =
      static_cast<std::uint64_t>(r.integer("dt_update_interval", 1).value_or(1000));
  s.gravity = r.vec3("gravity", dim::acceleration).value_or(s.gravity);
  s.track_energy = r.boolean("track_energy").value_or(true);
  r.finish();
  return s;
}

Material read_material(Reader& r, const std::vector<std::string>& earlier) {
  Material m;
  const auto name = r.string("name");
  if (!name || name->empty()) r.fail_missing("name", "a non-empty string naming the material");
  if (std::find(earlier.begin(), earlier.end(), *name) != earlier.end())
    r.fail("name", *r.node("name"), "a name no other [[material]] uses");
  m.name = *name;
  m.density = r.quantity_or("density", dim::density, m.density, k_positive);
  const auto kn = r.quantity("kn", dim::stiffness, k_positive);
  const auto ks = r.quantity("ks", dim::stiffness, k_non_negative);
  const auto e = r.quantity("youngs_modulus", dim::stress, k_positive);
  const auto ratio = r.quantity("stiffness_ratio", dim::dimensionless, k_positive);
  if (kn && e)
    r.fail("youngs_modulus", *r.node("youngs_modulus"), "either kn or youngs_modulus, not both");
  if (!kn && !e) r.fail_missing("kn", "a stiffness in N/m, or give youngs_modulus instead");
  if (kn) {
    if (ratio)
      r.fail("stiffness_ratio", *r.node("stiffness_ratio"), "no stiffness_ratio with kn (give ks)");
    m.kn = *kn;
    m.ks = ks.value_or(*kn);
  } else {
    if (ks) r.fail("ks", *r.node("ks"), "no ks with youngs_modulus (give stiffness_ratio)");
    m.youngs_modulus = *e;
    m.stiffness_ratio = ratio.value_or(1.0);
  }
  m.friction = r.quantity_or("friction", dim::dimensionless, 0.0, k_non_negative);
  m.damping = r.quantity_or("damping", dim::dimensionless, 0.0, k_unit_open);
  m.yield_stress = r.quantity_or("yield_stress", dim::stress, k_inf, k_positive_or_inf);
  m.hardening = r.quantity_or("hardening", dim::dimensionless, 0.0, k_unit_open);
  r.finish();
  return m;
}

std::uint32_t material_index(Reader& r, std::string_view key, const toml::node& n,
                             const std::vector<std::string>& names) {
  if (!n.is_string()) r.fail(key, n, "a material name in double quotes");
  const std::string& s = n.as_string()->get();
  const auto it = std::find(names.begin(), names.end(), s);
  if (it == names.end())
    r.fail(key, n, "the name of a [[material]] (" + join(names) + ")" + did_you_mean(s, names));
  return static_cast<std::uint32_t>(it - names.begin());
}

BondModel read_bond_model(Reader& r, const std::vector<std::string>& names,
                          const std::vector<BondModel>& earlier) {
  BondModel b;
  const toml::node* mats = r.node("materials");
  if (!mats) r.fail_missing("materials", "two material names, e.g. [\"shale\", \"shale\"]");
  const toml::array* a = mats->as_array();
  if (!a || a->size() != 2)
    r.fail("materials", *mats, "two material names, e.g. [\"shale\", \"shale\"]");
  b.material_a = material_index(r, "materials", *a->get(0), names);
  b.material_b = material_index(r, "materials", *a->get(1), names);
  for (const auto& e : earlier)
    if ((e.material_a == b.material_a && e.material_b == b.material_b) ||
        (e.material_a == b.material_b && e.material_b == b.material_a))
      r.fail("materials", *mats, "a material pair no earlier [[bond_model]] names");
  b.radius_multiplier = r.quantity_or("radius_multiplier", dim::dimensionless, 1.0, k_positive);
  // Touching lattice neighbours sit at a gap of a few ulp either side of zero.
  b.gap_tolerance = r.quantity_or("gap_tolerance", dim::dimensionless, 1e-6, k_non_negative);
  const auto kn = r.quantity("kn_bar", dim::stiffness_per_area, k_positive);
  const auto ks = r.quantity("ks_bar", dim::stiffness_per_area, k_non_negative);
  const auto e = r.quantity("bond_modulus", dim::stress, k_positive);
  const auto ratio = r.quantity("stiffness_ratio", dim::dimensionless, k_positive);
  if (kn && e)
    r.fail("bond_modulus", *r.node("bond_modulus"), "either kn_bar or bond_modulus, not both");
  if (!kn && !e)
    r.fail_missing("kn_bar", "a stiffness per area in Pa/m, or give bond_modulus instead");
  if (kn) {
    if (ratio)
      r.fail("stiffness_ratio", *r.node("stiffness_ratio"),
             "no stiffness_ratio with kn_bar (give ks_bar)");
    b.kn_bar = *kn;
    b.ks_bar = ks.value_or(*kn);
  } else {
    if (ks)
      r.fail("ks_bar", *r.node("ks_bar"), "no ks_bar with bond_modulus (give stiffness_ratio)");
    b.bond_modulus = *e;
    b.stiffness_ratio = ratio.value_or(1.0);
  }
  b.tensile_strength = r.quantity_or("tensile_strength", dim::stress, k_inf, k_positive_or_inf);
  b.cohesion = r.quantity_or("cohesion", dim::stress, k_inf, k_positive_or_inf);
  b.friction_angle =
      r.quantity_or("friction_angle", dim::angle, 0.0, {0.0, std::numbers::pi / 2, false, true});
  b.moment_factor = r.quantity_or("moment_factor", dim::dimensionless, 1.0, k_unit_closed);
  b.yield_tension = r.quantity_or("yield_tension", dim::stress, k_inf, k_positive_or_inf);
  b.yield_compression = r.quantity_or("yield_compression", dim::stress, k_inf, k_positive_or_inf);
  b.yield_shear = r.quantity_or("yield_shear", dim::stress, k_inf, k_positive_or_inf);
  b.hardening = r.quantity_or("hardening", dim::dimensionless, 0.0, k_unit_open);
  b.ductility = r.quantity_or("ductility", dim::dimensionless, k_inf, k_positive_or_inf);
  r.finish();
  return b;
}

Domain read_domain(Reader& r) {
  Domain d;
  d.lo = r.required_vec3("lo", dim::length);
  d.hi = r.required_vec3("hi", dim::length);
  for (int a = 0; a < 3; ++a)
    if (!(d.hi[a] > d.lo[a]))
      r.fail("hi", *r.node("hi"), "every component greater than the same component of lo");
  d.periodic_x = r.boolean("periodic_x").value_or(false);
  d.periodic_y = r.boolean("periodic_y").value_or(false);
  r.finish(" (z is never periodic)");
  return d;
}

void require_inside(Reader& r, std::string_view key, const Vec3d& v, const Domain& d) {
  for (int a = 0; a < 3; ++a)
    if (v[a] < d.lo[a] || v[a] > d.hi[a])
      r.fail(key, *r.node(key),
             "a point inside the [domain] box (component " + std::to_string(a) + " outside [" +
                 std::to_string(d.lo[a]) + ", " + std::to_string(d.hi[a]) + "] m)");
}

// US standard sieve openings [mm] by mesh number (ASTM E11), for proppant sizes such as 20/40.
constexpr std::array<std::pair<int, double>, 19> k_sieves{{{8, 2.38},
                                                           {10, 2.00},
                                                           {12, 1.68},
                                                           {14, 1.41},
                                                           {16, 1.19},
                                                           {18, 1.00},
                                                           {20, 0.841},
                                                           {25, 0.707},
                                                           {30, 0.595},
                                                           {35, 0.500},
                                                           {40, 0.420},
                                                           {45, 0.354},
                                                           {50, 0.297},
                                                           {60, 0.250},
                                                           {70, 0.210},
                                                           {80, 0.177},
                                                           {100, 0.149},
                                                           {140, 0.105},
                                                           {200, 0.074}}};

double sieve_opening(int mesh) {
  for (const auto& [m, mm] : k_sieves)
    if (m == mesh) return mm * 1e-3;
  return 0.0;
}

// The size distribution of a random or packing entry: one radius, uniform radii between bounds
// (given directly or as a sieve range "20/40": grains passing the coarser sieve and retained on
// the finer one), or a log-normal truncated to the bounds.
void read_radii(Reader& r, GenerateSpec& g) {
  const bool lognormal =
      r.choice("distribution", {"uniform", "lognormal"}, "uniform") == "lognormal";
  const auto radius = r.quantity("radius", dim::length, k_positive);
  auto rmin = r.quantity("radius_min", dim::length, k_positive);
  auto rmax = r.quantity("radius_max", dim::length, k_positive);
  const auto sieve = r.string("sieve");
  const auto median = r.quantity("radius_median", dim::length, k_positive);
  const auto sigma = r.quantity("sigma", dim::dimensionless, {0.0, 2.0, true, false});
  if (sieve) {
    const toml::node& n = *r.node("sieve");
    int coarse = 0, fine = 0;
    const auto slash = sieve->find('/');
    const auto a =
        std::from_chars(sieve->data(), sieve->data() + std::min(slash, sieve->size()), coarse);
    const auto b =
        slash == std::string::npos
            ? std::from_chars_result{sieve->data(), std::errc::invalid_argument}
            : std::from_chars(sieve->data() + slash + 1, sieve->data() + sieve->size(), fine);
    std::string meshes;
    for (const auto& [m, mm] : k_sieves) {
      if (!meshes.empty()) meshes += ' ';
      meshes += std::to_string(m);
    }
    if (a.ec != std::errc{} || b.ec != std::errc{} || b.ptr != sieve->data() + sieve->size() ||
        sieve_opening(coarse) == 0.0 || sieve_opening(fine) == 0.0 || coarse >= fine)
      r.fail(
          "sieve", n,
          "a mesh range \"coarse/fine\" such as \"20/40\" of US standard sieves (" + meshes + ")");
    if (rmin || rmax || radius) r.fail("sieve", n, "either sieve or radius bounds, not both");
    rmax = 0.5 * sieve_opening(coarse);
    rmin = 0.5 * sieve_opening(fine);
  }
  if (lognormal) {
    g.distribution = RadiusDistribution::lognormal;
    if (radius)
      r.fail("radius", *r.node("radius"), "no single radius with distribution = \"lognormal\"");
    if (!median)
      r.fail_missing("radius_median", "the median radius of the log-normal distribution");
    if (!sigma) r.fail_missing("sigma", "the standard deviation of ln(radius), e.g. 0.2");
    g.radius_median = *median;
    g.sigma = *sigma;
    // Unbounded tails would make one giant grain the cell size; three sigma keeps 99.7 %.
    g.radius_min = rmin.value_or(*median * std::exp(-3.0 * *sigma));
    g.radius_max = rmax.value_or(*median * std::exp(3.0 * *sigma));
    if (g.radius_max < g.radius_min || g.radius_min > *median * std::exp(3.0 * *sigma) ||
        g.radius_max < *median * std::exp(-3.0 * *sigma))
      r.fail_table(
          "radius_min and radius_max must bracket a part of the distribution within "
          "three sigma of radius_median");
  } else {
    if (median)
      r.fail("radius_median", *r.node("radius_median"),
             "distribution = \"lognormal\" for a median");
    if (sigma) r.fail("sigma", *r.node("sigma"), "distribution = \"lognormal\" for sigma");
    if (radius && (rmin || rmax))
      r.fail("radius", *r.node("radius"), "either radius or radius_min with radius_max, not both");
    if (!radius && !(rmin && rmax))
      r.fail_missing(rmin ? "radius_max" : "radius_min",
                     "radius, radius_min and radius_max, or a sieve range such as \"20/40\"");
    g.radius_min = radius ? *radius : *rmin;
    g.radius_max = radius ? *radius : *rmax;
    if (g.radius_max < g.radius_min)
      r.fail("radius_max", *r.node("radius_max"), "a length >= radius_min");
  }
}

GenerateSpec read_generate(Reader& r, const std::vector<std::string>& names, const Domain& d) {
  GenerateSpec g;
  g.line = r.line();
  const std::string kind = r.choice("kind", {"lattice", "random", "packing", "sphere", "file"}, "");
  if (kind.empty()) r.fail_missing("kind", "one of lattice, random, packing, sphere, file");
  const toml::node* mat = r.node("material");
  if (!mat) r.fail_missing("material", "the name of a [[material]]");
  g.material = names[material_index(r, "material", *mat, names)];
  g.velocity = r.vec3("velocity", dim::velocity).value_or(g.velocity);
  g.angular_velocity =
      r.vec3("angular_velocity", dim::angular_velocity).value_or(g.angular_velocity);
  g.fixed = r.boolean("fixed").value_or(false);
  auto region = [&]() {
    g.lo = r.required_vec3("lo", dim::length);
    g.hi = r.required_vec3("hi", dim::length);
    require_inside(r, "lo", g.lo, d);
    require_inside(r, "hi", g.hi, d);
    for (int a = 0; a < 3; ++a)
      if (!(g.hi[a] > g.lo[a]))
        r.fail("hi", *r.node("hi"), "every component greater than the same component of lo");
  };
  if (kind == "lattice") {
    g.kind = GenerateKind::lattice;
    g.lattice = r.choice("lattice", {"cubic", "hcp"}, "cubic") == "hcp" ? LatticeKind::hcp
                                                                        : LatticeKind::cubic;
    g.radius = r.required_quantity("radius", dim::length, k_positive);
    region();
    g.spacing = r.quantity_or("spacing", dim::length, 2.0 * g.radius, k_positive);
    if (g.spacing < 2.0 * g.radius * (1.0 - 1e-12))
      r.fail("spacing", *r.node("spacing"),
             "a centre distance >= 2 * radius = " + std::to_string(2.0 * g.radius) +
                 " m (closer spheres would overlap)");
  } else if (kind == "random" || kind == "packing") {
    g.kind = kind == "random" ? GenerateKind::random : GenerateKind::packing;
    read_radii(r, g);
    g.radius = g.radius_max;
    region();
    if (g.kind == GenerateKind::packing) {
      // Radius expansion reaches any porosity a random packing can have; above ~0.64 solid
      // fraction it cannot relax its overlaps, which the builder reports.
      const auto phi = r.quantity("solid_fraction", dim::dimensionless, {0.0, 0.74, true, false});
      const auto porosity = r.quantity("porosity", dim::dimensionless, {0.26, 1.0, false, true});
      if (phi && porosity)
        r.fail("porosity", *r.node("porosity"), "either porosity or solid_fraction, not both");
      if (!phi && !porosity)
        r.fail_missing("porosity", "the target porosity, or give solid_fraction");
      g.solid_fraction = phi ? *phi : 1.0 - *porosity;
    } else {
      const auto count = r.integer("count", 1, 100'000'000);
      const auto phi = r.quantity("solid_fraction", dim::dimensionless, {0.0, 0.5, true, false});
      if (count && phi)
        r.fail("count", *r.node("count"), "either count or solid_fraction, not both");
      if (!count && !phi) r.fail_missing("count", "the number of spheres, or give solid_fraction");
      g.count = count ? static_cast<std::size_t>(*count) : 0;
      g.solid_fraction = phi.value_or(0.0);
    }
  } else if (kind == "file") {
    g.kind = GenerateKind::file;
    const auto path = r.string("path");
    if (!path || path->empty())
      r.fail_missing("path", "the CSV file of the particles, relative to the case");
    g.path = *path;
    if (const auto unit = r.string("unit")) {
      Quantity q;
      try {
        q = parse_unit(*unit);
      } catch (const std::invalid_argument& e) {
        r.fail("unit", *r.node("unit"), std::string("a length unit such as \"mm\"; ") + e.what());
      }
      if (q.dimension != dim::length)
        r.fail("unit", *r.node("unit"),
               "a length unit such as \"mm\", not " + describe(q.dimension));
      g.unit_scale = q.value;
    }
  } else {
    g.kind = GenerateKind::sphere;
    g.radius = r.required_quantity("radius", dim::length, k_positive);
    g.position = r.required_vec3("position", dim::length);
    require_inside(r, "position", g.position, d);
  }
  r.finish(" for kind = \"" + kind + "\"");
  return g;
}

WallMotion motion_of(const std::string& s) {
  return s == "servo"      ? WallMotion::servo
         : s == "velocity" ? WallMotion::velocity
                           : WallMotion::fixed;
}

WallSpec read_wall(Reader& r, const std::vector<std::string>& earlier, const Domain& d) {
  WallSpec ws;
  Wall& w = ws.wall;
  ws.line = r.line();
  const auto name = r.string("name");
  if (!name || name->empty()) r.fail_missing("name", "a non-empty string naming the wall");
  if (std::find(earlier.begin(), earlier.end(), *name) != earlier.end())
    r.fail("name", *r.node("name"), "a name no other [[wall]] uses");
  w.name = *name;
  w.point = r.required_vec3("point", dim::length);
  w.normal = r.required_vec3("normal", dim::dimensionless);
  const double len = std::hypot(w.normal[0], w.normal[1], w.normal[2]);
  if (!(len > 0))
    r.fail("normal", *r.node("normal"), "a non-zero vector pointing towards the particles");
  for (auto& c : w.normal) c /= len;
  w.kn = r.quantity_or("kn", dim::stiffness, k_inf, k_positive_or_inf);
  w.ks = r.quantity_or("ks", dim::stiffness, k_inf, k_positive_or_inf);
  w.friction = r.quantity_or("friction", dim::dimensionless, 0.0, k_non_negative);
  ws.touch = r.boolean("touch").value_or(false);
  w.motion = motion_of(r.choice("motion", {"fixed", "velocity", "servo"}, "fixed"));
  const auto v = r.vec3("velocity", dim::velocity);
  if (v && w.motion != WallMotion::velocity)
    r.fail("velocity", *r.node("velocity"), "no velocity unless motion = \"velocity\"");
  if (w.motion == WallMotion::velocity) w.velocity = v.value_or(Vec3d{0, 0, 0});
  const auto target = r.quantity("target_stress", dim::stress, k_non_negative);
  if (target && w.motion != WallMotion::servo)
    r.fail("target_stress", *r.node("target_stress"), "no target_stress unless motion = \"servo\"");
  w.target_stress = target.value_or(0.0);
  w.servo_fraction =
      r.quantity_or("servo_fraction", dim::dimensionless, 0.5, {0.0, 1.0, true, false});
  w.max_speed = r.quantity_or("max_speed", dim::velocity, 0.1, k_positive);
  const auto area = r.quantity("area", dim::area, k_positive);
  ws.area_given = area.has_value();
  if (area) {
    w.area = *area;
  } else {
    // An axis-aligned wall spans the box cross-section normal to its axis.
    int axis = -1;
    for (int a = 0; a < 3; ++a)
      if (std::abs(w.normal[a]) > 1.0 - 1e-12) axis = a;
    if (axis < 0)
      r.fail_missing("area", "an area in m^2: the wall is not axis-aligned, so it has no default");
    w.area = d.length((axis + 1) % 3) * d.length((axis + 2) % 3);
  }
  r.finish();
  return ws;
}

WallChange read_wall_change(Reader& r, const std::string& wall) {
  WallChange c;
  c.wall = wall;
  c.line = r.line();
  const bool has_motion = r.has("motion");
  const std::string motion = r.choice("motion", {"fixed", "velocity", "servo"}, "fixed");
  if (has_motion) c.motion = motion_of(motion);
  c.velocity = r.vec3("velocity", dim::velocity);
  c.target_stress = r.quantity("target_stress", dim::stress, k_non_negative);
  c.max_speed = r.quantity("max_speed", dim::velocity, k_positive);
  if (c.velocity && c.motion && *c.motion != WallMotion::velocity)
    r.fail("velocity", *r.node("velocity"), "no velocity unless motion = \"velocity\"");
  if (c.target_stress && c.motion && *c.motion != WallMotion::servo)
    r.fail("target_stress", *r.node("target_stress"), "no target_stress unless motion = \"servo\"");
  r.finish();
  return c;
}

std::string wall_name(Reader& r, std::string_view key, const std::vector<std::string>& walls) {
  const auto s = r.string(key);
  if (!s) return "";
  if (std::find(walls.begin(), walls.end(), *s) == walls.end())
    r.fail(key, *r.node(key),
           "the name of a [[wall]]" + (walls.empty()
                                           ? std::string(" (the case has none)")
                                           : " (" + join(walls) + ")" + did_you_mean(*s, walls)));
  return *s;
}

StageSpec read_stage(Reader& r, std::size_t index, const std::vector<std::string>& walls) {
  StageSpec s;
  s.line = r.line();
  s.name = r.string("name").value_or("stage " + std::to_string(index + 1));
  s.gravity = r.vec3("gravity", dim::acceleration);
  s.damping = r.quantity("damping", dim::dimensionless, k_unit_open);
  s.friction = r.quantity("friction", dim::dimensionless, k_non_negative);
  if (const toml::table* t = r.table("walls")) {
    for (auto&& [k, v] : *t) {
      const std::string name(k.str());
      if (std::find(walls.begin(), walls.end(), name) == walls.end())
        throw InputError(location(r.context().file, k.source()) + ": " + r.where() +
                         ": [walls] names unknown wall '" + name + "'" + did_you_mean(name, walls) +
                         "; walls: " + (walls.empty() ? "none" : join(walls)));
      if (!v.is_table())
        throw InputError(location(r.context().file, v.source()) + ": " + r.where() +
                         ": key 'walls." + name + "' = " + show(v) +
                         ": expected a table of motion, velocity, " + "target_stress, max_speed");
      Reader wr(r.context(), *v.as_table(), r.where() + " walls." + name);
      s.walls.push_back(read_wall_change(wr, name));
    }
  }
  s.steps = static_cast<std::uint64_t>(r.integer("steps", 1).value_or(0));
  s.duration = r.quantity_or("time", dim::time, 0.0, k_positive);
  s.strain = r.quantity_or("strain", dim::dimensionless, 0.0, {0.0, 1.0, true, false});
  s.strain_wall = wall_name(r, "strain_wall", walls);
  s.strain_length = r.quantity_or("strain_length", dim::length, 0.0, k_positive);
  if (s.strain > 0 && s.strain_wall.empty())
    r.fail_missing("strain_wall", "the wall whose displacement measures the strain");
  if (s.strain == 0 && !s.strain_wall.empty())
    r.fail_missing("strain", "the strain that ends the stage, since strain_wall is given");
  s.stress = r.quantity_or("stress", dim::stress, 0.0, k_positive);
  s.stress_wall = wall_name(r, "stress_wall", walls);
  if (s.stress > 0 && s.stress_wall.empty())
    r.fail_missing("stress_wall", "the wall whose stress ends the stage");
  if (s.stress == 0 && !s.stress_wall.empty())
    r.fail_missing("stress", "the wall stress that ends the stage, since stress_wall is given");
  s.quasi_static = r.boolean("quasi_static").value_or(false);
  s.quasi_static_ratio = r.quantity_or("quasi_static_ratio", dim::dimensionless, 1e-3, k_positive);
  s.check_interval = static_cast<std::uint64_t>(r.integer("check_interval", 1).value_or(100));
  s.broken_bonds = static_cast<std::uint64_t>(r.integer("broken_bonds", 1).value_or(0));
  if (s.steps == 0 && s.duration == 0)
    r.fail_missing("steps",
                   "steps or time: the upper bound that ends the stage if nothing else does");
  r.finish();
  return s;
}

OutputSpec read_output(Reader& r) {
  OutputSpec o;
  o.series_interval = static_cast<std::uint64_t>(r.integer("series_interval", 1).value_or(100));
  o.frame_interval = static_cast<std::uint64_t>(r.integer("frame_interval", 0).value_or(0));
  o.progress_interval = r.quantity_or("progress_interval", dim::time, 1.0, k_non_negative);
  r.finish();
  return o;
}

MeasureSpec read_measure(Reader& r, const std::vector<std::string>& walls) {
  MeasureSpec m;
  if (const toml::node* n = r.node("walls")) {
    const toml::array* a = n->as_array();
    if (!a) r.fail("walls", *n, "an array of wall names");
    for (const auto& e : *a) {
      if (!e.is_string() ||
          std::find(walls.begin(), walls.end(), e.as_string()->get()) == walls.end())
        r.fail("walls", e,
               "names of [[wall]] entries (" + (walls.empty() ? "none" : join(walls)) + ")" +
                   (e.is_string() ? did_you_mean(e.as_string()->get(), walls) : ""));
      m.walls.push_back(e.as_string()->get());
    }
  }
  m.energy = r.boolean("energy").value_or(true);
  m.unbalanced_force = r.boolean("unbalanced_force").value_or(true);
  r.finish();
  return m;
}

// ---------------------------------------------------------------- --set overrides

[[noreturn]] void bad_override(const std::string& o, const std::string& why) {
  throw InputError("--set " + o + ": " + why);
}

void apply_override(toml::table& root, const std::string& o) {
  const auto eq = o.find('=');
  if (eq == std::string::npos || eq == 0)
    bad_override(o, "expected key=value, e.g. simulation.dt=\"1 us\"");
  const std::string path = o.substr(0, eq), text = o.substr(eq + 1);
  std::vector<std::string> parts;
  for (std::size_t a = 0; a <= path.size();) {
    const std::size_t b = std::min(path.find('.', a), path.size());
    parts.push_back(path.substr(a, b - a));
    if (parts.back().empty()) bad_override(o, "empty key segment in '" + path + "'");
    a = b + 1;
  }
  // The value as TOML; a bare word that is no TOML value is taken as a string (quoted here so
  // that it, too, carries the option as its source).
  toml::table parsed;
  try {
    parsed = toml::parse("v = " + text, "--set " + o);
  } catch (const toml::parse_error&) {
    std::string quoted = "v = \"";
    for (const char c : text) {
      if (c == '"' || c == '\\') quoted += '\\';
      if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
        char buf[8];
        std::snprintf(buf, sizeof buf, "\\u%04x", c);
        quoted += buf;
      } else {
        quoted += c;
      }
    }
    try {
      parsed = toml::parse(quoted + "\"", "--set " + o);
    } catch (const toml::parse_error& e) {
      bad_override(o,
                   "the value is neither TOML nor a plain string: " + std::string(e.description()));
    }
  }
  toml::node* value = parsed.get("v");
  toml::table* t = &root;
  for (std::size_t k = 0; k + 1 < parts.size(); ++k) {
    toml::node* n = t->get(parts[k]);
    if (!n) {
      t = t->insert_or_assign(parts[k], toml::table{}).first->second.as_table();
      continue;
    }
    if (n->is_table()) {
      t = n->as_table();
      continue;
    }
    toml::array* a = n->as_array();
    if (!a || !a->is_array_of_tables())
      bad_override(o, "'" + parts[k] + "' is a value, not a table");
    const std::string& sel = parts[++k];
    toml::table* found = nullptr;
    std::size_t idx = 0;
    const auto r = std::from_chars(sel.data(), sel.data() + sel.size(), idx);
    if (r.ec == std::errc{} && r.ptr == sel.data() + sel.size()) {
      if (idx >= a->size())
        bad_override(o, "index " + sel + " but [[" + parts[k - 1] + "]] has " +
                            std::to_string(a->size()) + " entries (counted from 0)");
      found = a->get(idx)->as_table();
    } else {
      for (auto& e : *a)
        if (peek_name(*e.as_table()) == sel) found = e.as_table();
      if (!found) bad_override(o, "no [[" + parts[k - 1] + "]] entry named '" + sel + "'");
    }
    if (k + 1 >= parts.size()) bad_override(o, "a key is needed after the entry '" + sel + "'");
    t = found;
  }
  // A node moved from `parsed` keeps its "--set ..." source, so errors point at the option.
  const toml::source_region where = value->source();
  t->insert_or_assign(toml::key{parts.back(), where}, std::move(*value));
}

}  // namespace

// ---------------------------------------------------------------- entry points

CaseSpec read_case_text(std::string_view text, const std::string& file,
                        const std::vector<std::string>& overrides) {
  toml::table root;
  try {
    root = toml::parse(text, file);
  } catch (const toml::parse_error& e) {
    throw InputError(location(file, e.source()) +
                     ": TOML syntax error: " + std::string(e.description()));
  }
  for (const auto& o : overrides) apply_override(root, o);

  const Context ctx{file};
  CaseSpec spec;
  spec.file = file;
  spec.text = std::string(text);
  Reader top(ctx, root, "case");

  const toml::table empty;
  auto section = [&](std::string_view key) -> const toml::table& {
    const toml::table* t = top.table(key);
    return t ? *t : empty;
  };
  {
    Reader r(ctx, section("simulation"), "[simulation]");
    spec.simulation = read_simulation(r);
  }
  if (spec.simulation.name.empty()) {
    spec.simulation.name = std::filesystem::path(file).stem().string();
    if (spec.simulation.name.empty()) spec.simulation.name = "case";
  }

  std::vector<std::string> material_names;
  const auto materials = table_array(top, "material");
  if (materials.empty())
    throw InputError(file + ": the case defines no [[material]]; at least one is required");
  for (std::size_t k = 0; k < materials.size(); ++k) {
    Reader r(ctx, *materials[k], entry_name("material", k, peek_name(*materials[k])));
    spec.materials.push_back(read_material(r, material_names));
    material_names.push_back(spec.materials.back().name);
  }
  const auto bond_models = table_array(top, "bond_model");
  for (std::size_t k = 0; k < bond_models.size(); ++k) {
    Reader r(ctx, *bond_models[k], entry_name("bond_model", k, ""));
    spec.bond_models.push_back(read_bond_model(r, material_names, spec.bond_models));
  }

  const toml::table* domain = top.table("domain");
  if (!domain)
    throw InputError(file + ": the case has no [domain] table (lo, hi, periodic_x, periodic_y)");
  {
    Reader r(ctx, *domain, "[domain]");
    spec.domain = read_domain(r);
  }

  const auto generate = table_array(top, "generate");
  if (generate.empty())
    throw InputError(file + ": the case makes no particles; add a [[generate]] entry");
  for (std::size_t k = 0; k < generate.size(); ++k) {
    Reader r(ctx, *generate[k], entry_name("generate", k, ""));
    spec.generate.push_back(read_generate(r, material_names, spec.domain));
    spec.generate.back().index = k;
  }

  std::vector<std::string> wall_names;
  const auto walls = table_array(top, "wall");
  for (std::size_t k = 0; k < walls.size(); ++k) {
    Reader r(ctx, *walls[k], entry_name("wall", k, peek_name(*walls[k])));
    spec.walls.push_back(read_wall(r, wall_names, spec.domain));
    wall_names.push_back(spec.walls.back().wall.name);
  }

  const auto stages = table_array(top, "stage");
  if (stages.empty())
    throw InputError(file +
                     ": the case has no [[stage]]; at least one is required (with steps or time)");
  for (std::size_t k = 0; k < stages.size(); ++k) {
    Reader r(ctx, *stages[k], entry_name("stage", k, peek_name(*stages[k])));
    spec.stages.push_back(read_stage(r, k, wall_names));
  }
  {
    Reader r(ctx, section("output"), "[output]");
    spec.output = read_output(r);
  }
  {
    Reader r(ctx, section("measure"), "[measure]");
    spec.measure = read_measure(r, wall_names);
  }
  top.finish(" at the top level");
  return spec;
}

CaseSpec read_case_file(const std::filesystem::path& file,
                        const std::vector<std::string>& overrides) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError("cannot read case file '" + file.string() + "'");
  std::ostringstream text;
  text << in.rdbuf();
  return read_case_text(text.str(), file.string(), overrides);
}

}  // namespace fracdem::core

namespace fracdem::core {

namespace {

[[noreturn]] void fail_build(const CaseSpec& spec, int line, const std::string& where,
                             const std::string& message) {
  throw InputError(spec.file + (line > 0 ? ":" + std::to_string(line) : "") + ": " + where + ": " +
                   message);
}

std::string generate_where(const GenerateSpec& g) {
  return "[[generate]] #" + std::to_string(g.index + 1);
}

std::string fmt(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

// Uniform double in [0, 1) from the top 53 bits, the same on every platform (the standard
// distributions are not specified bit-exactly).
double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// Lattice sites whose spheres lie inside the region (DESIGN §4, test scenes).
std::vector<Vec3d> lattice_sites(const GenerateSpec& g) {
  const double r = g.radius, a = g.spacing;
  // Relative slack so that a region of exactly n spacings holds n + 1 rows.
  const double slack = 1e-9 * a;
  std::array<double, 3> step{a, a, a};
  if (g.lattice == LatticeKind::hcp) step = {a, a * std::sqrt(3.0) / 2.0, a * std::sqrt(6.0) / 3.0};
  std::array<std::size_t, 3> n{};
  for (int c = 0; c < 3; ++c)
    n[c] =
        static_cast<std::size_t>(std::floor((g.hi[c] - g.lo[c] - 2.0 * r + slack) / step[c])) + 1;
  std::vector<Vec3d> out;
  for (std::size_t k = 0; k < n[2]; ++k)
    for (std::size_t j = 0; j < n[1]; ++j)
      for (std::size_t i = 0; i < n[0]; ++i) {
        Vec3d x{g.lo[0] + r + i * step[0], g.lo[1] + r + j * step[1], g.lo[2] + r + k * step[2]};
        if (g.lattice == LatticeKind::hcp) {
          x[0] += 0.5 * a * static_cast<double>((j + k) % 2);
          x[1] += step[1] * static_cast<double>(k % 2) / 3.0;
        }
        if (x[0] + r > g.hi[0] + slack || x[1] + r > g.hi[1] + slack || x[2] + r > g.hi[2] + slack)
          continue;
        out.push_back(x);
      }
  return out;
}

std::size_t lattice_estimate(const GenerateSpec& g) {
  double n = 1.0;
  for (int c = 0; c < 3; ++c)
    n *= std::max(0.0, std::floor((g.hi[c] - g.lo[c] - 2.0 * g.radius) / g.spacing) + 1.0);
  return n > 1e15 ? std::numeric_limits<std::size_t>::max() : static_cast<std::size_t>(n);
}

// Hash grid over sphere centres for overlap queries during random insertion, with minimum-image
// distances along periodic axes.
class OverlapGrid {
 public:
  OverlapGrid(const Domain& d, double cell) : d_(d) {
    for (int a = 0; a < 3; ++a) {
      n_[a] = std::max<long>(1, static_cast<long>(std::floor(d.length(a) / cell)));
      h_[a] = d.length(a) / static_cast<double>(n_[a]);
    }
  }
  void add(const Vec3d& x, double r) {
    centres_.push_back(x);
    radii_.push_back(r);
    cells_[key(cell_of(x))].push_back(static_cast<std::uint32_t>(centres_.size() - 1));
  }
  bool overlaps(const Vec3d& x, double r) const {
    const auto c = cell_of(x);
    std::set<std::uint64_t> seen;
    for (long dz = -1; dz <= 1; ++dz)
      for (long dy = -1; dy <= 1; ++dy)
        for (long dx = -1; dx <= 1; ++dx) {
          std::array<long, 3> q{c[0] + dx, c[1] + dy, c[2] + dz};
          bool outside = false;
          for (int a = 0; a < 3; ++a) {
            if (d_.periodic(a))
              q[a] = ((q[a] % n_[a]) + n_[a]) % n_[a];
            else if (q[a] < 0 || q[a] >= n_[a])
              outside = true;
          }
          if (outside || !seen.insert(key(q)).second) continue;
          const auto it = cells_.find(key(q));
          if (it == cells_.end()) continue;
          for (std::uint32_t k : it->second) {
            double d2 = 0.0;
            for (int a = 0; a < 3; ++a) {
              double dd = centres_[k][a] - x[a];
              if (d_.periodic(a)) dd -= d_.length(a) * std::round(dd / d_.length(a));
              d2 += dd * dd;
            }
            const double rr = radii_[k] + r;
            if (d2 < rr * rr) return true;
          }
        }
    return false;
  }

 private:
  std::array<long, 3> cell_of(const Vec3d& x) const {
    std::array<long, 3> c{};
    for (int a = 0; a < 3; ++a)
      c[a] = std::clamp(static_cast<long>(std::floor((x[a] - d_.lo[a]) / h_[a])), 0L, n_[a] - 1);
    return c;
  }
  static std::uint64_t key(const std::array<long, 3>& c) {
    return static_cast<std::uint64_t>(c[0]) | static_cast<std::uint64_t>(c[1]) << 21 |
           static_cast<std::uint64_t>(c[2]) << 42;
  }
  Domain d_;
  std::array<long, 3> n_{};
  std::array<double, 3> h_{};
  std::vector<Vec3d> centres_;
  std::vector<double> radii_;
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> cells_;
};

// Random sequential insertion: loose, non-overlapping spheres with uniform radii, deterministic
// from the seed. It jams near a solid fraction of 0.3-0.38, which is refused with a message;
// dense packs are made by letting a loose one settle or compress.
struct Placed {
  Vec3d x;
  double r;
};

// One radius from the entry's distribution; the log-normal by Box-Muller, truncated to the
// bounds by rejection (read_radii keeps the bounds within three sigma, so few are rejected).
double draw_radius(const GenerateSpec& g, std::mt19937_64& rng) {
  if (g.distribution == RadiusDistribution::uniform)
    return g.radius_min + (g.radius_max - g.radius_min) * uniform01(rng);
  while (true) {
    const double u1 = 1.0 - uniform01(rng), u2 = uniform01(rng);
    const double z = std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
    const double r = g.radius_median * std::exp(g.sigma * z);
    if (r >= g.radius_min && r <= g.radius_max) return r;
  }
}

// Radii drawn until their volume is the target's nearest (to half a sphere), so a requested
// solid fraction is met without the sampling error of the mean grain volume.
std::vector<double> radii_for_volume(const GenerateSpec& g, std::mt19937_64& rng, double target) {
  std::vector<double> radii;
  double drawn = 0.0;
  while (true) {
    const double r = draw_radius(g, rng);
    const double v = 4.0 / 3.0 * std::numbers::pi * r * r * r;
    if (drawn + 0.5 * v > target) break;
    radii.push_back(r);
    drawn += v;
  }
  return radii;
}

// Mean of r^3 of the entry's distribution: uniform (b^4 - a^4) / (4 (b - a)); log-normal
// median^3 exp(9 sigma^2 / 2), ignoring the truncation (used for size checks only).
double mean_cube(const GenerateSpec& g) {
  const double a = g.radius_min, b = g.radius_max;
  if (g.distribution == RadiusDistribution::lognormal)
    return std::pow(g.radius_median, 3) * std::exp(4.5 * g.sigma * g.sigma);
  return b > a ? (std::pow(b, 4) - std::pow(a, 4)) / (4.0 * (b - a)) : a * a * a;
}

std::vector<Placed> random_spheres(const CaseSpec& spec, const GenerateSpec& g,
                                   const ParticleStore& existing) {
  const Domain& d = spec.domain;
  const double rmax = g.radius_max;
  double vol = 1.0;
  for (int a = 0; a < 3; ++a) vol *= g.hi[a] - g.lo[a];
  const double estimate =
      g.count > 0 ? static_cast<double>(g.count)
                  : g.solid_fraction * vol / (4.0 / 3.0 * std::numbers::pi * mean_cube(g));
  const std::size_t memory = physical_memory();
  if (estimate > 1e9 ||
      (memory > 0 && estimate_memory(static_cast<std::size_t>(estimate),
                                     6 * static_cast<std::size_t>(estimate), 0) > memory / 2))
    fail_build(spec, g.line, generate_where(g),
               fmt(estimate) + " spheres would need more than half the machine's " +
                   fmt(static_cast<double>(memory) / 1e9) + " GB");
  std::mt19937_64 rng(spec.simulation.seed * 0x9E3779B97F4A7C15ull + g.index);
  std::vector<double> radii;
  if (g.count > 0) {
    radii.resize(g.count);
    for (auto& r : radii) r = draw_radius(g, rng);
  } else {
    radii = radii_for_volume(g, rng, g.solid_fraction * vol);
  }
  const std::size_t count = radii.size();
  if (count == 0)
    fail_build(
        spec, g.line, generate_where(g),
        "solid_fraction " + fmt(g.solid_fraction) + " of this region is less than one sphere");
  std::array<double, 3> lo{}, hi{};
  for (int a = 0; a < 3; ++a) {
    const bool wraps = d.periodic(a) && g.lo[a] <= d.lo[a] && g.hi[a] >= d.hi[a];
    lo[a] = wraps ? d.lo[a] : g.lo[a] + rmax;
    hi[a] = wraps ? d.hi[a] : g.hi[a] - rmax;
    if (hi[a] < lo[a])
      fail_build(spec, g.line, generate_where(g),
                 "the region is " + fmt(g.hi[a] - g.lo[a]) + " m wide along axis " +
                     std::to_string(a) + ", less than a sphere diameter " + fmt(2.0 * rmax) + " m");
  }
  double rmax_all = rmax;
  for (std::size_t k = 0; k < existing.size(); ++k)
    rmax_all = std::max(rmax_all, existing.radius[k]);
  OverlapGrid grid(d, 2.0 * rmax_all);
  for (std::size_t k = 0; k < existing.size(); ++k)
    grid.add({existing.x[k], existing.y[k], existing.z[k]}, existing.radius[k]);
  std::vector<Placed> out;
  out.reserve(std::min<std::size_t>(count, 1u << 20));
  constexpr int k_attempts = 2000;
  for (std::size_t n = 0; n < count; ++n) {
    const double r = radii[n];
    bool placed = false;
    for (int attempt = 0; attempt < k_attempts && !placed; ++attempt) {
      Vec3d x{};
      for (int a = 0; a < 3; ++a) x[a] = lo[a] + (hi[a] - lo[a]) * uniform01(rng);
      if (grid.overlaps(x, r)) continue;
      grid.add(x, r);
      out.push_back({x, r});
      placed = true;
    }
    if (!placed)
      fail_build(spec, g.line, generate_where(g),
                 "random insertion placed only " + std::to_string(n) + " of " +
                     std::to_string(count) + " spheres (no free spot after " +
                     std::to_string(k_attempts) +
                     " tries): random sequential insertion jams near a solid fraction of 0.3; "
                     "ask for fewer spheres or a larger region");
  }
  return out;
}

struct Packed {
  std::vector<Placed> spheres;
  double solid_fraction = 0, coordination = 0, mean_overlap = 0, max_overlap = 0;
  std::uint64_t steps = 0;
};

struct OverlapStats {
  double mean = 0, max = 0;  // overlap / smaller radius over touching pairs
  std::size_t contacts = 0;
};

OverlapStats overlap_stats(const System& t) {
  const ParticleStore& p = t.particles;
  OverlapStats st;
  double sum = 0.0;
  for (std::size_t k = 0; k < t.pairs.size(); ++k) {
    const std::uint32_t i = t.pairs.i[k], j = t.pairs.j[k];
    const double dx = p.x[j] + t.pairs.sx[k] * t.domain.length(0) - p.x[i];
    const double dy = p.y[j] + t.pairs.sy[k] * t.domain.length(1) - p.y[i];
    const double dz = p.z[j] - p.z[i];
    const double un = p.radius[i] + p.radius[j] - std::sqrt(dx * dx + dy * dy + dz * dz);
    if (un <= 0) continue;
    const double rel = un / std::min(p.radius[i], p.radius[j]);
    sum += rel;
    st.max = std::max(st.max, rel);
    ++st.contacts;
  }
  st.mean = st.contacts > 0 ? sum / static_cast<double>(st.contacts) : 0.0;
  return st;
}

void set_radius(ParticleStore& p, std::size_t k, double r, double density) {
  const double mass = density * 4.0 / 3.0 * std::numbers::pi * r * r * r;
  p.radius[k] = r;
  p.inv_mass[k] = 1.0 / mass;
  p.inv_inertia[k] = 1.0 / (0.4 * mass * r * r);
}

// Dense random packing by radius expansion (DESIGN §4): spheres start at random positions with
// radii shrunk to a 5 % solid fraction, then grow in small increments inside the region (walls on
// bounded axes, periodic where the region spans a periodic box axis) with frictionless, heavily
// damped contacts relaxing the overlaps after each increment. The radii and their count fix the
// solid fraction; what expansion must achieve is a non-overlapping assembly, so a target denser
// than random packing allows is refused by the overlaps left.
Packed packed_spheres(const CaseSpec& spec, const GenerateSpec& g, std::uint32_t mat) {
  const Domain& d = spec.domain;
  const double rmax = g.radius_max;
  double vol = 1.0;
  for (int a = 0; a < 3; ++a) vol *= g.hi[a] - g.lo[a];
  const double n_real = g.solid_fraction * vol / (4.0 / 3.0 * std::numbers::pi * mean_cube(g));
  if (n_real < 10.0)
    fail_build(spec, g.line, generate_where(g),
               "the region holds only " + fmt(n_real) +
                   " spheres at this solid fraction; a packing needs at least 10");
  if (n_real > 2e6)
    fail_build(spec, g.line, generate_where(g),
               "the packing would hold " + fmt(n_real) +
                   " spheres; the radius-expansion builder is limited to 2 million");
  std::mt19937_64 rng(spec.simulation.seed * 0x9E3779B97F4A7C15ull + 0x5851F42D4C957F2Dull +
                      g.index);
  const std::vector<double> radii = radii_for_volume(g, rng, g.solid_fraction * vol);
  const std::size_t count = radii.size();

  System t;
  t.track_energy = false;
  std::array<bool, 3> wraps{};
  for (int a = 0; a < 3; ++a) {
    wraps[a] = d.periodic(a) && g.lo[a] <= d.lo[a] && g.hi[a] >= d.hi[a];
    t.domain.lo[a] = wraps[a] ? d.lo[a] : g.lo[a] - rmax;
    t.domain.hi[a] = wraps[a] ? d.hi[a] : g.hi[a] + rmax;
    if (!wraps[a] && g.hi[a] - g.lo[a] < 2.0 * rmax)
      fail_build(spec, g.line, generate_where(g),
                 "the region is " + fmt(g.hi[a] - g.lo[a]) + " m wide along axis " +
                     std::to_string(a) + ", less than a sphere diameter " + fmt(2.0 * rmax) + " m");
  }
  t.domain.periodic_x = wraps[0];
  t.domain.periodic_y = wraps[1];
  Material m = spec.materials[mat];
  m.friction = 0.0;
  m.damping = 0.7;
  m.yield_stress = k_inf;
  t.materials.materials = {m};
  for (int a = 0; a < 3; ++a) {
    if (wraps[a]) continue;
    for (int side = 0; side < 2; ++side) {
      Wall w;
      w.name = "packing_" + std::to_string(a) + std::to_string(side);
      w.point = {0, 0, 0};
      w.point[a] = side == 0 ? g.lo[a] : g.hi[a];
      w.normal = {0, 0, 0};
      w.normal[a] = side == 0 ? 1.0 : -1.0;
      t.walls.push_back(w);
    }
  }
  const double s0 = std::min(1.0, std::cbrt(0.05 / g.solid_fraction));
  for (std::size_t k = 0; k < count; ++k) {
    Vec3d x{};
    const double r = s0 * radii[k];
    for (int a = 0; a < 3; ++a) {
      const double lo = wraps[a] ? g.lo[a] : g.lo[a] + r, hi = wraps[a] ? g.hi[a] : g.hi[a] - r;
      x[a] = lo + (hi - lo) * uniform01(rng);
    }
    t.particles.add(x[0], x[1], x[2], r, m.density, 0);
  }
  t.neighbors = NeighborSearch(NeighborSettings{0.2 * rmax, ReorderPolicy::every, 1});
  try {
    t.prepare();
  } catch (const std::invalid_argument& e) {
    fail_build(spec, g.line, generate_where(g),
               std::string("cannot set up the packing: ") + e.what());
  }
  t.dt = 0.2 * critical_time_step(t);

  // Radii grow by 1/k_increments of the way each time; growing only increases the critical step
  // (mass grows faster than stiffness), so the step of the last increment stays safe.
  constexpr int k_increments = 60, k_steps_per_increment = 80, k_final_steps = 20000;
  Packed out;
  auto relax = [&](int steps) {
    for (int n = 0; n < steps; ++n) t.advance();
    out.steps += static_cast<std::uint64_t>(steps);
  };
  for (int i = 1; i <= k_increments; ++i) {
    const double scale = s0 + (1.0 - s0) * i / k_increments;
    // Indices follow Morton reorders; the stable id names the sphere's drawn radius.
    for (std::size_t k = 0; k < t.particles.size(); ++k)
      set_radius(t.particles, k, scale * radii[t.particles.id[k]], m.density);
    t.neighbors.invalidate();
    relax(1);
    t.dt = 0.2 * critical_time_step(t);
    relax(k_steps_per_increment - 1);
  }
  // Relax at full size until the overlaps are those of touching, not interpenetrating, spheres.
  OverlapStats st = overlap_stats(t);
  for (int n = 0; n < k_final_steps && st.mean > 1e-3; n += 200) {
    relax(200);
    st = overlap_stats(t);
  }
  if (st.mean > 1e-2)
    fail_build(spec, g.line, generate_where(g),
               "solid fraction " + fmt(g.solid_fraction) + " (porosity " +
                   fmt(1.0 - g.solid_fraction) +
                   ") is unreachable: after radius expansion the spheres still overlap by " +
                   fmt(100.0 * st.mean) +
                   " % of their radius on average (random packings of spheres jam near a solid "
                   "fraction of 0.64); ask for a larger porosity");
  double solid = 0.0;
  for (std::size_t k = 0; k < t.particles.size(); ++k) {
    Vec3d x{t.particles.x[k], t.particles.y[k], t.particles.z[k]};
    for (int a = 0; a < 2; ++a) t.domain.wrap(a, x[a]);
    out.spheres.push_back({x, t.particles.radius[k]});
    solid += 4.0 / 3.0 * std::numbers::pi * std::pow(t.particles.radius[k], 3);
  }
  out.solid_fraction = solid / vol;
  out.coordination = 2.0 * static_cast<double>(st.contacts) / static_cast<double>(count);
  out.mean_overlap = st.mean;
  out.max_overlap = st.max;
  return out;
}

struct Imported {
  Placed sphere;
  Vec3d velocity{};
};

std::string_view trim_cell(std::string_view c) {
  while (!c.empty() && (c.front() == ' ' || c.front() == '\t')) c.remove_prefix(1);
  while (!c.empty() && (c.back() == ' ' || c.back() == '\t' || c.back() == '\r'))
    c.remove_suffix(1);
  return c;
}

std::vector<std::string_view> split_csv(std::string_view line) {
  std::vector<std::string_view> cells;
  for (std::size_t a = 0; a <= line.size();) {
    const std::size_t b = std::min(line.find(',', a), line.size());
    cells.push_back(trim_cell(line.substr(a, b - a)));
    a = b + 1;
  }
  return cells;
}

// Particles from a CSV file (header x, y, z, radius and optionally vx, vy, vz [m/s]; other
// columns are ignored; '#' starts a comment line). Positions and radii are in `unit`.
std::vector<Imported> csv_spheres(const CaseSpec& spec, const GenerateSpec& g) {
  const std::filesystem::path path = std::filesystem::path(spec.file).parent_path() / g.path;
  std::ifstream in(path);
  if (!in)
    fail_build(spec, g.line, generate_where(g),
               "cannot read the particle file '" + path.string() + "'");
  const std::string where = path.string();
  std::string line;
  std::size_t line_no = 0;
  std::vector<std::string> header;
  while (header.empty() && std::getline(in, line)) {
    ++line_no;
    const std::string_view t = trim_cell(line);
    if (t.empty() || t.front() == '#') continue;
    for (auto c : split_csv(t)) header.emplace_back(c);
  }
  auto column = [&](const char* name) -> int {
    const auto it = std::find(header.begin(), header.end(), name);
    return it == header.end() ? -1 : static_cast<int>(it - header.begin());
  };
  const int cx = column("x"), cy = column("y"), cz = column("z"), cr = column("radius");
  const int cv[3] = {column("vx"), column("vy"), column("vz")};
  if (cx < 0 || cy < 0 || cz < 0 || cr < 0)
    throw InputError(where + ":" + std::to_string(line_no) +
                     ": the header must name the columns x, y, z, radius (and optionally vx, vy, "
                     "vz); it has: " +
                     join(header));
  std::vector<Imported> out;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string_view t = trim_cell(line);
    if (t.empty() || t.front() == '#') continue;
    const auto cells = split_csv(t);
    auto value = [&](int c, const char* name) {
      if (c >= static_cast<int>(cells.size()))
        throw InputError(where + ":" + std::to_string(line_no) + ": column '" + name +
                         "' is missing (the row has " + std::to_string(cells.size()) + " cells)");
      const std::string_view cell = cells[static_cast<std::size_t>(c)];
      double v = 0.0;
      const auto r = std::from_chars(cell.data(), cell.data() + cell.size(), v);
      if (r.ec != std::errc{} || r.ptr != cell.data() + cell.size() || !std::isfinite(v))
        throw InputError(where + ":" + std::to_string(line_no) + ": column '" + name + "' = '" +
                         std::string(cell) + "': expected a finite number");
      return v;
    };
    Imported im;
    im.sphere.x = {value(cx, "x") * g.unit_scale, value(cy, "y") * g.unit_scale,
                   value(cz, "z") * g.unit_scale};
    im.sphere.r = value(cr, "radius") * g.unit_scale;
    if (!(im.sphere.r > 0))
      throw InputError(where + ":" + std::to_string(line_no) + ": column 'radius' = '" +
                       std::string(cells[static_cast<std::size_t>(cr)]) +
                       "': expected a radius > 0");
    const char* vnames[3] = {"vx", "vy", "vz"};
    for (int a = 0; a < 3; ++a) im.velocity[a] = cv[a] >= 0 ? value(cv[a], vnames[a]) : 0.0;
    for (int a = 0; a < 3; ++a)
      if (!spec.domain.periodic(a) &&
          (im.sphere.x[a] < spec.domain.lo[a] || im.sphere.x[a] > spec.domain.hi[a]))
        throw InputError(where + ":" + std::to_string(line_no) +
                         ": the particle lies outside the "
                         "[domain] box along axis " +
                         std::to_string(a) + " (is 'unit' right?)");
    out.push_back(im);
  }
  if (out.empty()) throw InputError(where + ": the file holds no particle rows");
  return out;
}

void add_generated(const CaseSpec& spec, const GenerateSpec& g, System& s, std::uint32_t mat,
                   std::size_t& added, std::vector<std::string>& notes) {
  const double density = spec.materials[mat].density;
  const std::uint32_t flags = g.fixed ? k_fixed : 0u;
  auto add = [&](const Vec3d& x, double r) {
    const std::size_t k = s.particles.add(x[0], x[1], x[2], r, density, mat, flags);
    s.particles.vx[k] = g.velocity[0];
    s.particles.vy[k] = g.velocity[1];
    s.particles.vz[k] = g.velocity[2];
    s.particles.wx[k] = g.angular_velocity[0];
    s.particles.wy[k] = g.angular_velocity[1];
    s.particles.wz[k] = g.angular_velocity[2];
    ++added;
  };
  const std::size_t memory = physical_memory();
  switch (g.kind) {
    case GenerateKind::lattice: {
      for (int a = 0; a < 3; ++a)
        if (g.hi[a] - g.lo[a] < 2.0 * g.radius * (1.0 - 1e-12))
          fail_build(spec, g.line, generate_where(g),
                     "radius " + fmt(g.radius) + " m is too large: the region is " +
                         fmt(g.hi[a] - g.lo[a]) + " m wide along axis " + std::to_string(a) +
                         ", less than one diameter");
      const std::size_t estimate = lattice_estimate(g);
      if (memory > 0 && estimate_memory(estimate, 6 * estimate, 6 * estimate) > memory / 2)
        fail_build(spec, g.line, generate_where(g),
                   "the lattice would hold about " + fmt(static_cast<double>(estimate)) +
                       " particles, needing more than half the machine's " +
                       fmt(static_cast<double>(memory) / 1e9) +
                       " GB; use a larger radius or a smaller region");
      for (const Vec3d& x : lattice_sites(g)) add(x, g.radius);
      break;
    }
    case GenerateKind::random: {
      for (const Placed& p : random_spheres(spec, g, s.particles)) add(p.x, p.r);
      break;
    }
    case GenerateKind::packing: {
      const Packed pk = packed_spheres(spec, g, mat);
      OverlapGrid grid(spec.domain, 2.0 * std::max(g.radius_max, max_radius(s.particles)));
      for (std::size_t k = 0; k < s.particles.size(); ++k)
        grid.add({s.particles.x[k], s.particles.y[k], s.particles.z[k]},
                 0.99 * s.particles.radius[k]);
      for (const Placed& p : pk.spheres)
        if (grid.overlaps(p.x, 0.99 * p.r))
          fail_build(spec, g.line, generate_where(g),
                     "the packing region overlaps particles of an earlier [[generate]] entry");
      for (const Placed& p : pk.spheres) add(p.x, p.r);
      notes.push_back(generate_where(g) + " packing: solid fraction " + fmt(pk.solid_fraction) +
                      " (porosity " + fmt(1.0 - pk.solid_fraction) + "), mean coordination " +
                      fmt(pk.coordination) + ", overlap mean " + fmt(100.0 * pk.mean_overlap) +
                      " % / max " + fmt(100.0 * pk.max_overlap) + " % of the radius, " +
                      std::to_string(pk.steps) + " relaxation steps");
      break;
    }
    case GenerateKind::file: {
      const std::vector<Imported> rows = csv_spheres(spec, g);
      double rmax = max_radius(s.particles);
      for (const auto& im : rows) rmax = std::max(rmax, im.sphere.r);
      OverlapGrid grid(spec.domain, 2.0 * rmax);
      for (std::size_t k = 0; k < s.particles.size(); ++k)
        grid.add({s.particles.x[k], s.particles.y[k], s.particles.z[k]},
                 0.99 * s.particles.radius[k]);
      for (std::size_t k = 0; k < rows.size(); ++k) {
        // Imported packs are often written touching to rounding; 1 % of overlap is let through.
        if (grid.overlaps(rows[k].sphere.x, 0.99 * rows[k].sphere.r))
          fail_build(spec, g.line, generate_where(g),
                     "particle row " + std::to_string(k + 1) + " of '" + g.path +
                         "' overlaps another particle by more than 1 % of the radii");
        grid.add(rows[k].sphere.x, 0.99 * rows[k].sphere.r);
      }
      for (const auto& im : rows) {
        add(im.sphere.x, im.sphere.r);
        const std::size_t k = s.particles.size() - 1;
        s.particles.vx[k] += im.velocity[0];
        s.particles.vy[k] += im.velocity[1];
        s.particles.vz[k] += im.velocity[2];
      }
      break;
    }
    case GenerateKind::sphere: {
      const auto& p = s.particles;
      for (std::size_t k = 0; k < p.size(); ++k) {
        const double d =
            std::hypot(p.x[k] - g.position[0], p.y[k] - g.position[1], p.z[k] - g.position[2]);
        const double overlap = p.radius[k] + g.radius - d;
        if (overlap > 0.01 * std::min(p.radius[k], g.radius))
          fail_build(spec, g.line, generate_where(g),
                     "the sphere overlaps particle " + std::to_string(p.id[k]) + " by " +
                         fmt(overlap) + " m (more than 1 % of the smaller radius)");
      }
      add(g.position, g.radius);
      break;
    }
  }
}

// Moves each `touch` wall along its normal so that its plane meets the nearest particle surface:
// a platen starts in contact however the lattice rows happen to end.
void touch_walls(const CaseSpec& spec, System& s) {
  const auto& p = s.particles;
  for (std::size_t w = 0; w < s.walls.size(); ++w) {
    if (!spec.walls[w].touch) continue;
    Wall& wall = s.walls[w];
    double gap = k_inf;
    for (std::size_t k = 0; k < p.size(); ++k)
      gap = std::min(gap, wall.distance(p.x[k], p.y[k], p.z[k]) - p.radius[k]);
    for (int a = 0; a < 3; ++a) wall.point[a] += gap * wall.normal[a];
  }
}

void check_walls(const CaseSpec& spec, const System& s) {
  const auto& p = s.particles;
  for (std::size_t w = 0; w < s.walls.size(); ++w) {
    const Wall& wall = s.walls[w];
    for (std::size_t k = 0; k < p.size(); ++k) {
      const double dist = wall.distance(p.x[k], p.y[k], p.z[k]);
      if (dist >= 0.5 * p.radius[k]) continue;
      fail_build(
          spec, spec.walls[w].line, "[[wall]] '" + wall.name + "'",
          "particle " + std::to_string(p.id[k]) + " at (" + fmt(p.x[k]) + ", " + fmt(p.y[k]) +
              ", " + fmt(p.z[k]) + ") m is " +
              (dist < 0 ? "behind the wall" : "overlapping it by more than half its radius") +
              "; the normal must point towards the particles and the plane must not cut them");
    }
  }
}

void check_domain(const CaseSpec& spec, const System& s) {
  const auto& p = s.particles;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const double c[3] = {p.x[k], p.y[k], p.z[k]};
    for (int a = 0; a < 3; ++a)
      if (!spec.domain.periodic(a) && (c[a] < spec.domain.lo[a] || c[a] > spec.domain.hi[a]))
        fail_build(spec, 0, "[domain]",
                   "particle " + std::to_string(p.id[k]) + " lies outside the box along axis " +
                       std::to_string(a));
  }
}

}  // namespace

std::size_t estimate_memory(std::size_t particles, std::size_t pairs, std::size_t bonds) {
  // Particle: 18 double + 3 uint32 columns, 6 damping scratch, 3 neighbour reference positions,
  // cell index and Morton key. Pair: indices, shifts, 4 history doubles, flag, 9 output doubles,
  // 2 CSR entries, archived history. Bond: 5 uint32, 2 shifts, 11 state and 9 output doubles,
  // flag, 2 CSR entries.
  constexpr std::size_t k_particle = 18 * 8 + 3 * 4 + 6 * 8 + 3 * 8 + 16;
  constexpr std::size_t k_pair = 2 * 4 + 2 + 4 * 8 + 1 + 9 * 8 + 2 * 4 + 40;
  constexpr std::size_t k_bond = 5 * 4 + 2 + 11 * 8 + 9 * 8 + 1 + 2 * 4;
  return particles * k_particle + pairs * k_pair + bonds * k_bond;
}

std::size_t physical_memory() {
  const long pages = sysconf(_SC_PHYS_PAGES), size = sysconf(_SC_PAGE_SIZE);
  return pages > 0 && size > 0 ? static_cast<std::size_t>(pages) * static_cast<std::size_t>(size)
                               : 0;
}

BuildReport build_system(const CaseSpec& spec, System& s) {
  BuildReport rep;
  s = System{};
  s.domain = spec.domain;
  s.materials.materials = spec.materials;
  s.materials.bond_models = spec.bond_models;
  s.gravity = spec.simulation.gravity;
  s.track_energy = spec.simulation.track_energy;
  s.kernel_request = spec.simulation.kernel;
  s.precision =
      spec.simulation.precision == "float" ? kernels::Precision::f32 : kernels::Precision::f64;
  std::vector<std::string> names;
  for (const auto& m : spec.materials) names.push_back(m.name);
  for (const GenerateSpec& g : spec.generate) {
    const auto mat = static_cast<std::uint32_t>(std::find(names.begin(), names.end(), g.material) -
                                                names.begin());
    std::size_t added = 0;
    add_generated(spec, g, s, mat, added, rep.notes);
    if (added == 0)
      fail_build(spec, g.line, generate_where(g),
                 "makes no particles (the region holds none of this radius)");
    rep.particles_per_generate.push_back(added);
  }
  rep.particles = s.particles.size();
  check_domain(spec, s);
  for (const WallSpec& w : spec.walls) s.walls.push_back(w.wall);
  touch_walls(spec, s);
  check_walls(spec, s);

  rep.skin = spec.simulation.skin > 0 ? spec.simulation.skin : 0.2 * max_radius(s.particles);
  s.neighbors = NeighborSearch(NeighborSettings{rep.skin, ReorderPolicy::every, 1});
  try {
    rep.bonds = install_bonds(s);
    s.prepare();
  } catch (const std::invalid_argument& e) {
    throw InputError(spec.file + ": the scene cannot be set up: " + e.what());
  }
  rep.bonds_per_particle =
      rep.particles > 0 ? 2.0 * static_cast<double>(rep.bonds) / static_cast<double>(rep.particles)
                        : 0.0;
  rep.pairs = s.pairs.size();
  rep.dt_critical = critical_time_step(s);
  if (!std::isfinite(rep.dt_critical) && spec.simulation.dt == 0)
    throw InputError(spec.file +
                     ": [simulation]: no spring acts on any free particle, so no critical "
                     "time step exists; give dt");
  rep.dt = spec.simulation.dt > 0 ? spec.simulation.dt : spec.simulation.safety * rep.dt_critical;
  rep.dt_exceeds_critical = rep.dt > rep.dt_critical;
  s.dt = rep.dt;
  rep.memory_bytes = estimate_memory(rep.particles, rep.pairs, rep.bonds);
  const std::size_t memory = physical_memory();
  if (memory > 0 && rep.memory_bytes > memory)
    throw InputError(spec.file + ": the scene needs about " +
                     fmt(static_cast<double>(rep.memory_bytes) / 1e9) + " GB but the machine has " +
                     fmt(static_cast<double>(memory) / 1e9) + " GB");
  return rep;
}

}  // namespace fracdem::core
