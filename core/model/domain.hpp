// The simulation box. Periodic boundaries are allowed along x and y only (lateral faces of a
// fracture sample); z is always bounded by walls or open.
#pragma once

#include <array>
#include <cmath>

namespace fracdem::core {

struct Domain {
  std::array<double, 3> lo{0.0, 0.0, 0.0};
  std::array<double, 3> hi{1.0, 1.0, 1.0};
  bool periodic_x = false;
  bool periodic_y = false;

  double length(int axis) const { return hi[axis] - lo[axis]; }
  bool periodic(int axis) const { return axis == 0 ? periodic_x : axis == 1 ? periodic_y : false; }

  // Maps a coordinate into [lo, hi) along a periodic axis; returns the number of box lengths
  // it was shifted by (used to keep image shifts consistent).
  int wrap(int axis, double& c) const {
    if (!periodic(axis)) return 0;
    const double l = length(axis);
    const double s = std::floor((c - lo[axis]) / l);
    if (s == 0.0) return 0;
    c -= s * l;
    if (c >= hi[axis]) c = lo[axis];  // rounding: c - s*l may land exactly on hi
    return static_cast<int>(s);
  }
};

}  // namespace fracdem::core
