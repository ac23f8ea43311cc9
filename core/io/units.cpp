#include "core/io/units.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace fracdem::core {

namespace {

struct Symbol {
  std::string_view name;
  double scale;
  Dimension dimension;
  bool prefixable;
};

// Base symbols. "kg" is g with the k prefix, so mass scales from the gram.
constexpr std::array k_symbols{
    Symbol{"m", 1.0, dim::length, true},
    Symbol{"g", 1e-3, dim::mass, true},
    Symbol{"s", 1.0, dim::time, true},
    Symbol{"N", 1.0, dim::force, true},
    Symbol{"Pa", 1.0, dim::stress, true},
    Symbol{"J", 1.0, dim::energy, true},
    Symbol{"rad", 1.0, dim::angle, true},
    Symbol{"deg", std::numbers::pi / 180.0, dim::angle, false},
    Symbol{"min", 60.0, dim::time, false},
    Symbol{"h", 3600.0, dim::time, false},
    Symbol{"bar", 1e5, dim::stress, false},
    Symbol{"psi", 6894.757293168361, dim::stress, true},  // kpsi is common in rock mechanics
    Symbol{"in", 0.0254, dim::length, false},
    Symbol{"ft", 0.3048, dim::length, false},
    Symbol{"lb", 0.45359237, dim::mass, false},
    Symbol{"lbf", 4.4482216152605, dim::force, false},
    Symbol{"%", 0.01, dim::dimensionless, false},
    Symbol{"1", 1.0, dim::dimensionless, false},
};

struct Prefix {
  std::string_view name;
  double scale;
};

constexpr std::array k_prefixes{
    Prefix{"n", 1e-9},        Prefix{"u", 1e-6}, Prefix{"\xc2\xb5", 1e-6},
    Prefix{"\xce\xbc", 1e-6}, Prefix{"m", 1e-3}, Prefix{"c", 1e-2},
    Prefix{"k", 1e3},         Prefix{"M", 1e6},  Prefix{"G", 1e9},
};

struct DimensionName {
  Dimension dimension;
  std::string_view name, si, example;
};

constexpr std::array k_names{
    DimensionName{dim::dimensionless, "a dimensionless number", "1", "0.5"},
    DimensionName{dim::length, "a length", "m", "\"0.4 mm\""},
    DimensionName{dim::area, "an area", "m^2", "\"25 mm^2\""},
    DimensionName{dim::mass, "a mass", "kg", "\"2 g\""},
    DimensionName{dim::time, "a time", "s", "\"1 us\""},
    DimensionName{dim::angle, "an angle", "rad", "\"30 deg\""},
    DimensionName{dim::velocity, "a velocity", "m/s", "\"5 mm/s\""},
    DimensionName{dim::acceleration, "an acceleration", "m/s^2", "\"9.81 m/s^2\""},
    DimensionName{dim::rate, "a rate", "1/s", "\"10 1/s\""},
    DimensionName{dim::angular_velocity, "an angular velocity", "rad/s", "\"10 rad/s\""},
    DimensionName{dim::force, "a force", "N", "\"10 kN\""},
    DimensionName{dim::stress, "a stress", "Pa", "\"30 MPa\""},
    DimensionName{dim::density, "a density", "kg/m^3", "\"2650 kg/m^3\""},
    DimensionName{dim::stiffness, "a stiffness", "N/m", "\"1e6 N/m\""},
    DimensionName{dim::stiffness_per_area, "a stiffness per area", "Pa/m", "\"1e14 Pa/m\""},
    DimensionName{dim::energy, "an energy", "J", "\"1 mJ\""},
    DimensionName{dim::mass_per_area, "a mass per area", "kg/m^2", "\"10 kg/m^2\""},
};

Dimension combine(Dimension a, Dimension b, int power) {
  return {static_cast<std::int8_t>(a.length + power * b.length),
          static_cast<std::int8_t>(a.mass + power * b.mass),
          static_cast<std::int8_t>(a.time + power * b.time),
          static_cast<std::int8_t>(a.angle + power * b.angle)};
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

bool find_symbol(std::string_view name, double& scale, Dimension& d) {
  for (const Symbol& s : k_symbols)
    if (s.name == name) {
      scale = s.scale;
      d = s.dimension;
      return true;
    }
  for (const Prefix& p : k_prefixes) {
    if (name.size() <= p.name.size() || name.substr(0, p.name.size()) != p.name) continue;
    const std::string_view rest = name.substr(p.name.size());
    for (const Symbol& s : k_symbols)
      if (s.prefixable && s.name == rest) {
        scale = p.scale * s.scale;
        d = s.dimension;
        return true;
      }
  }
  return false;
}

// One factor "sym" or "sym^n"; returns its scale and dimension raised to the power.
Quantity parse_factor(std::string_view f, std::string_view whole) {
  int power = 1;
  std::string_view name = f;
  if (const auto caret = f.find('^'); caret != std::string_view::npos) {
    name = f.substr(0, caret);
    const std::string_view p = f.substr(caret + 1);
    const auto* end = p.data() + p.size();
    const auto r = std::from_chars(p.data() + (p.starts_with('+') ? 1 : 0), end, power);
    if (p.empty() || r.ec != std::errc{} || r.ptr != end || power == 0)
      throw std::invalid_argument("bad power '^" + std::string(p) + "' in unit '" +
                                  std::string(whole) + "' (expected a non-zero integer)");
  } else if (f.ends_with("\xc2\xb2") || f.ends_with("\xc2\xb3")) {
    power = f.ends_with("\xc2\xb2") ? 2 : 3;
    name = f.substr(0, f.size() - 2);
  }
  double scale = 1.0;
  Dimension d;
  if (!find_symbol(name, scale, d))
    throw std::invalid_argument(
        "unknown unit '" + std::string(name) + "' in '" + std::string(whole) +
        "' (known: m, g, s, N, Pa, J, rad with prefixes n u m c k M G; deg, min, h, bar, psi, in, "
        "ft, lb, lbf, %)");
  return {std::pow(scale, power), combine({}, d, power)};
}

std::string exponent_string(Dimension d) {
  std::string out;
  auto part = [&](const char* sym, int e) {
    if (e == 0) return;
    if (!out.empty()) out += ' ';
    out += sym;
    if (e != 1) {
      out += '^';
      out += std::to_string(e);
    }
  };
  part("m", d.length);
  part("kg", d.mass);
  part("s", d.time);
  part("rad", d.angle);
  return out.empty() ? "dimensionless" : out;
}

}  // namespace

std::string describe(Dimension d) {
  for (const auto& n : k_names)
    if (n.dimension == d) return std::string(n.name) + " (" + std::string(n.si) + ")";
  return "a quantity in " + exponent_string(d);
}

std::string example(Dimension d) {
  for (const auto& n : k_names)
    if (n.dimension == d) return std::string(n.example);
  return "a number in SI units";
}

Quantity parse_unit(std::string_view unit) {
  const std::string_view whole = trim(unit);
  Quantity q{1.0, {}};
  if (whole.empty()) return q;
  std::string_view rest = whole;
  int sign = 1;  // +1 multiplies the next factor, -1 divides by it
  bool expect_factor = true;
  while (true) {
    rest = trim(rest);
    if (rest.empty()) break;
    if (rest.front() == '*' || rest.front() == '/') {
      if (expect_factor)
        throw std::invalid_argument("unit '" + std::string(whole) + "' has an operator '" +
                                    rest.front() + "' without a unit before it");
      sign = rest.front() == '/' ? -1 : 1;
      rest.remove_prefix(1);
      expect_factor = true;
      continue;
    }
    std::size_t end = 0;
    while (end < rest.size() && rest[end] != '*' && rest[end] != '/' && rest[end] != ' ') ++end;
    const Quantity f = parse_factor(rest.substr(0, end), whole);
    q.value = sign > 0 ? q.value * f.value : q.value / f.value;
    q.dimension = combine(q.dimension, f.dimension, sign);
    rest.remove_prefix(end);
    sign = 1;
    expect_factor = false;
  }
  if (expect_factor)
    throw std::invalid_argument("unit '" + std::string(whole) + "' ends with an operator");
  return q;
}

Quantity parse_quantity(std::string_view text) {
  const std::string_view s = trim(text);
  double number = 0.0;
  const char* begin = s.data() + (s.starts_with('+') ? 1 : 0);
  const auto r = std::from_chars(begin, s.data() + s.size(), number);
  if (r.ec == std::errc::result_out_of_range)
    throw std::invalid_argument("the number in '" + std::string(s) + "' is out of range");
  if (r.ec != std::errc{} || s.empty())
    throw std::invalid_argument("'" + std::string(s) +
                                "' does not start with a number (expected \"<number> <unit>\")");
  if (std::isnan(number)) throw std::invalid_argument("'" + std::string(s) + "' is not a number");
  const std::string_view unit = s.substr(static_cast<std::size_t>(r.ptr - s.data()));
  Quantity u = parse_unit(unit);
  u.value *= number;
  return u;
}

double parse_quantity_as(std::string_view text, Dimension expected) {
  const Quantity q = parse_quantity(text);
  if (q.dimension != expected)
    throw std::invalid_argument("'" + std::string(trim(text)) + "' is " + describe(q.dimension) +
                                ", expected " + describe(expected) + ", e.g. " + example(expected));
  return q.value;
}

}  // namespace fracdem::core
