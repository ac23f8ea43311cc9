// The measurement module on synthetic inputs with known answers: the line fit, the compression
// analysis (E and nu on 10-50 % of the peak, UCS, peak strain, the largest unbalanced ratio
// before the peak) on a piecewise-linear curve whose windows are exact, the Brazilian formula,
// and the specimen monitor's platen strain and particle-based lateral strain on a hand-made
// homogeneous deformation.
//
// Tolerances: the curves are piecewise linear and the fit window falls inside one linear piece,
// so a least-squares fit reproduces the slope up to rounding of ~100 terms of magnitude
// E * strain (relative 1e-13 per term): 1e-9 relative is a wide margin that a window one row
// off (it would mix in a slope E/4 or E/2) fails by orders of magnitude.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include "core/measure/measure.hpp"

using namespace fracdem;
using core::SpecimenCurve;

namespace {

constexpr double k_e = 16.8e9;   // [Pa]
constexpr double k_nu = 0.30;    // [-]
constexpr double k_peak = 80e6;  // [Pa]
constexpr double k_rel = 1e-9;   // see the header

// Appends n rows (excluding the start) along a straight piece from the curve's last row with
// axial slope `e` (stress per strain) and lateral slope -nu, until the stress reaches `to`.
void piece(SpecimenCurve& c, double e, double nu, double to, int n, double unbalanced) {
  const double s0 = c.deviator_stress.back(), x0 = c.axial_strain.back(),
               l0 = c.lateral_strain.back();
  for (int k = 1; k <= n; ++k) {
    const double s = s0 + (to - s0) * k / n;
    const double x = x0 + (s - s0) / e;
    c.axial_strain.push_back(x);
    c.lateral_strain.push_back(l0 + nu * (x - x0));  // extension positive
    c.deviator_stress.push_back(s);
    c.axial_stress.push_back(s);
    c.platen_force.push_back(s);
    c.cracks.push_back(0);
    c.unbalanced.push_back(unbalanced);
  }
}

// Seating toe (slope E/4) to 10 % of the peak, linear (E, nu) to 60 %, then softening (E/2,
// nu 0.6) to the peak, then a drop to 70 % of it at rising strain. The unbalanced ratio is 1
// while seating (excluded), 0.02 once in the window (the answer), 0.001 elsewhere before the
// peak and 5 after it (excluded).
SpecimenCurve synthetic_curve() {
  SpecimenCurve c;
  c.axial_strain = {0.0};
  c.lateral_strain = {0.0};
  c.deviator_stress = c.axial_stress = c.platen_force = {0.0};
  c.cracks = {0.0};
  c.unbalanced = {std::numeric_limits<double>::infinity()};
  piece(c, k_e / 4, 0.1, 0.1 * k_peak, 20, 1.0);
  c.unbalanced.back() = 0.001;  // the toe's last row is at 10 % of the peak: inside the window
  piece(c, k_e, k_nu, 0.6 * k_peak, 100, 0.001);
  c.unbalanced[c.size() - 50] = 0.02;
  piece(c, k_e / 2, 0.6, k_peak, 40, 0.001);
  // Post-peak: stress falls while the platens keep advancing.
  const double x = c.axial_strain.back(), l = c.lateral_strain.back();
  for (int k = 1; k <= 30; ++k) {
    c.axial_strain.push_back(x + 1e-5 * k);
    c.lateral_strain.push_back(l + 2e-5 * k);
    const double s = k_peak * (1.0 - 0.01 * k);
    c.deviator_stress.push_back(s);
    c.axial_stress.push_back(s);
    c.platen_force.push_back(s);
    c.cracks.push_back(k);
    c.unbalanced.push_back(5.0);
  }
  return c;
}

TEST(Measure, LineFitIsExactOnALineFarFromTheOrigin) {
  std::vector<double> x, y;
  for (int k = 0; k < 50; ++k) {
    x.push_back(1e-3 + 1e-6 * k);
    y.push_back(3e10 * x.back() - 7e6);
  }
  const core::LineFit f = core::fit_line(x, y);
  EXPECT_EQ(f.n, 50u);
  EXPECT_NEAR(f.slope, 3e10, 3e10 * k_rel);
  EXPECT_NEAR(f.intercept, -7e6, 7e6 * 1e-6);  // intercept = mean(y) - slope mean(x): cancels
  EXPECT_TRUE(std::isnan(core::fit_line({1.0}, {2.0}).slope));
}

TEST(Measure, CompressionFitsTheWindowBetween10And50PercentOfThePeak) {
  const SpecimenCurve c = synthetic_curve();
  const core::CompressionMeasures m = core::analyse_compression(c);
  EXPECT_NEAR(m.young_modulus, k_e, k_e * k_rel);
  EXPECT_NEAR(m.poisson_ratio, k_nu, k_nu * k_rel);
  EXPECT_EQ(m.peak_stress, k_peak);
  EXPECT_EQ(m.peak_index, 160u);
  EXPECT_EQ(m.peak_strain, c.axial_strain[160]);
  // Rows with stress in [8, 40] MPa: the toe's last row (8 MPa) and 80 % of the linear piece.
  EXPECT_EQ(m.fit_rows, 81u);
  EXPECT_DOUBLE_EQ(m.max_unbalanced_pre_peak, 0.02);
  EXPECT_NEAR(m.post_peak_stress_fraction, 0.7, 1e-12);
}

TEST(Measure, AWiderWindowReachesTheSofteningAndLowersE) {
  // Up to 90 % of the peak the window takes in the E/2 piece: the fit must see it, so the
  // window bounds are honoured and not fixed inside the function.
  const core::CompressionMeasures m = core::analyse_compression(synthetic_curve(), 0.1, 0.9);
  EXPECT_LT(m.young_modulus, 0.95 * k_e);
  EXPECT_GT(m.poisson_ratio, 1.05 * k_nu);
}

TEST(Measure, TooFewRowsInTheWindowGiveNaN) {
  SpecimenCurve c;
  c.axial_strain = {0.0, 1e-3, 2e-3};
  c.lateral_strain = {0.0, 3e-4, 6e-4};
  c.deviator_stress = {0.0, 1e7, 2e7};
  c.unbalanced = {1e-3, 1e-3, 1e-3};
  const core::CompressionMeasures m = core::analyse_compression(c);
  EXPECT_TRUE(std::isnan(m.young_modulus));
  EXPECT_TRUE(std::isnan(m.poisson_ratio));
  EXPECT_EQ(m.peak_stress, 2e7);
  EXPECT_TRUE(std::isnan(core::analyse_compression(SpecimenCurve{}).peak_stress));
}

TEST(Measure, BrazilianStrengthIsTwoPOverPiDt) {
  // 2 * 1000 / (pi * 0.05 * 0.025) = 509295.8179 Pa.
  EXPECT_NEAR(core::brazilian_strength(1000.0, 0.05, 0.025), 509295.8178941, 1e-6);
}

// A lattice of particles between two platens, deformed by hand: axial shortening e_ax (the top
// platen moves down), a uniform lateral expansion e_lat about a point off the axis, plus a rigid
// lateral shift. The monitor must read e_ax from the platens and e_lat from the particles.
TEST(Measure, MonitorReadsPlatenStrainAndParticleLateralStrain) {
  core::System s;
  const double r = 1e-3;
  for (int k = 0; k < 8; ++k)
    for (int j = 0; j < 5; ++j)
      for (int i = 0; i < 5; ++i)
        s.particles.add(r + 2 * r * i, r + 2 * r * j, r + 2 * r * k, r, 2500, 0);
  core::Wall lo, hi;
  lo.name = "bottom";
  lo.point = {0, 0, 0};
  lo.normal = {0, 0, 1};
  hi.name = "top";
  hi.point = {0, 0, 16 * r};
  hi.normal = {0, 0, -1};
  s.walls = {lo, hi};
  core::SpecimenSpec sp;
  sp.width = sp.thickness = 10 * r;
  sp.height = 16 * r;
  core::SpecimenMonitor mon(sp, s);
  const auto first = mon.sample(s);
  EXPECT_EQ(first[0].second, 0.0);
  EXPECT_EQ(first[1].second, 0.0);

  const double e_ax = 2e-3, e_lat = 7e-4, shift = 3e-5, cx = 4.3 * r, cy = 5.1 * r;
  auto& p = s.particles;
  for (std::size_t k = 0; k < p.size(); ++k) {
    p.x[k] += e_lat * (p.x[k] - cx) + shift;
    p.y[k] += e_lat * (p.y[k] - cy) - shift;
  }
  s.walls[1].point[2] -= e_ax * 16 * r;
  const double f = 2000.0;  // [N] each platen, compression
  s.walls[0].force = {0, 0, -f};
  s.walls[1].force = {0, 0, f};
  s.bonds_broken = 3;
  const core::NamedValues row = mon.sample(s);
  ASSERT_EQ(row[0].first, "axial_strain");
  EXPECT_NEAR(row[0].second, e_ax, 1e-12);
  ASSERT_EQ(row[1].first, "lateral_strain");
  EXPECT_NEAR(row[1].second, e_lat, 1e-12);  // exact fit of a homogeneous field, to rounding
  EXPECT_NEAR(row[2].second, f / (100 * r * r), 1e-6);
  EXPECT_EQ(mon.curve().cracks.back(), 3.0);
  EXPECT_EQ(mon.curve().size(), 2u);
}

TEST(Measure, MonitorRefusesASceneWithoutPlatens) {
  core::System s;
  s.particles.add(0, 0, 0, 1e-3, 2500, 0);
  EXPECT_THROW(core::SpecimenMonitor(core::SpecimenSpec{}, s), std::invalid_argument);
}

}  // namespace
