// Physical quantities in case files (DESIGN §2). A value is a plain number in SI units or a
// string "<number> <unit>" such as "0.4 mm", "30 MPa", "2650 kg/m^3", "1 us", "10 deg". The unit
// is an expression of symbols (with SI prefixes) joined by '*' or '/', each with an optional
// integer power '^n'; its dimension must match the one the key expects. Angles are their own
// dimension so that "10 deg" cannot be given where a dimensionless ratio is meant; a plain number
// for an angle is in radians.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace fracdem::core {

// Exponents of length, mass, time and angle.
struct Dimension {
  std::int8_t length = 0, mass = 0, time = 0, angle = 0;
  friend bool operator==(const Dimension&, const Dimension&) = default;
};

namespace dim {
inline constexpr Dimension dimensionless{};
inline constexpr Dimension length{1, 0, 0, 0};
inline constexpr Dimension area{2, 0, 0, 0};
inline constexpr Dimension mass{0, 1, 0, 0};
inline constexpr Dimension time{0, 0, 1, 0};
inline constexpr Dimension angle{0, 0, 0, 1};
inline constexpr Dimension velocity{1, 0, -1, 0};
inline constexpr Dimension acceleration{1, 0, -2, 0};
inline constexpr Dimension rate{0, 0, -1, 0};
inline constexpr Dimension angular_velocity{0, 0, -1, 1};
inline constexpr Dimension force{1, 1, -2, 0};
inline constexpr Dimension stress{-1, 1, -2, 0};
inline constexpr Dimension density{-3, 1, 0, 0};
inline constexpr Dimension stiffness{0, 1, -2, 0};            // N/m
inline constexpr Dimension stiffness_per_area{-2, 1, -2, 0};  // Pa/m
inline constexpr Dimension energy{2, 1, -2, 0};
inline constexpr Dimension mass_per_area{-2, 1, 0, 0};  // proppant concentration, kg/m^2
}  // namespace dim

// "a stress (Pa)" for a known dimension, else the exponents, "m^2 kg s^-1".
std::string describe(Dimension d);
// An example value string for error messages, e.g. "\"30 MPa\"".
std::string example(Dimension d);

struct Quantity {
  double value = 0;  // SI
  Dimension dimension;
};

// Parses "<number> [unit]" into SI. Throws std::invalid_argument with a message saying what is
// wrong with the text (unknown unit symbol, bad number, bad power); the caller adds the location.
Quantity parse_quantity(std::string_view text);

// The unit expression alone ("MPa", "kg/m^3"): its scale to SI and dimension.
Quantity parse_unit(std::string_view unit);

// parse_quantity, then requires the dimension `expected`; the message names both dimensions.
double parse_quantity_as(std::string_view text, Dimension expected);

}  // namespace fracdem::core
