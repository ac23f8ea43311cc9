// Fracture-cell measures (DESIGN §5) on hand-made configurations with known answers: flat
// shale faces made of grain layers whose tops (lower block) and bottoms (upper block) lie
// exactly on planes, so the aperture per bin is known; one proppant grain pressed into the
// lower face by a known depth; flagged shale particles at known depths; a pack of known solid
// volume in a known gap. Tolerance: every answer is a handful of additions and products of
// exactly given inputs, so 1e-12 relative (about 1e4 ulp) is generous and a wrong face or bin
// (errors of a grain radius, 1e-4 m, against answers of 1e-3 m) fails by orders of magnitude.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "core/measure/measure_fracture.hpp"

using namespace fracdem;
using core::CellRole;

namespace {

constexpr double k_rel = 1e-12;
constexpr double k_a = 1e-4;     // shale grain radius [m]
constexpr double k_w = 2e-3;     // base aperture [m]
constexpr int k_side = 32;       // shale grains per side and block (4 x 4 per bin of 8 x 8)
constexpr double k_cell = 1e-2;  // lateral cell edge [m]

struct Config {
  std::vector<double> x, y, z, r;
  std::vector<CellRole> role;
  std::vector<std::uint32_t> flags;
  std::vector<std::uint8_t> touch;
  std::size_t add(double px, double py, double pz, double pr, CellRole ro, std::uint8_t t = 0) {
    x.push_back(px), y.push_back(py), z.push_back(pz), r.push_back(pr), role.push_back(ro);
    flags.push_back(0), touch.push_back(t);
    return x.size() - 1;
  }
  core::GrainView view() const { return {x, y, z, r, role, flags, touch}; }
};

core::BinGrid grid() {
  core::BinGrid g;
  g.x1 = g.y1 = k_cell;
  return g;
}

// Upper face height above the lower face (z = 0) in bin b: k_w (1 + b / 100).
double width_of_bin(int b) { return k_w * (1 + b / 100.0); }

// Lower block: one layer of grains with tops at z = 0 plus a buried one below (lower tops);
// upper block: bottoms at the bin's width, a layer above. Lateral positions are shifted by a
// whole cell for some grains to exercise the periodic wrap.
Config flat_faces() {
  Config c;
  const core::BinGrid g = grid();
  const double pitch = k_cell / k_side;
  for (int i = 0; i < k_side; ++i)
    for (int j = 0; j < k_side; ++j) {
      const double px = (i + 0.5) * pitch + ((i + j) % 5 == 0 ? k_cell : 0.0);
      const double py = (j + 0.5) * pitch - ((i * j) % 7 == 0 ? k_cell : 0.0);
      const double w = width_of_bin(g.bin_of(px, py));
      c.add(px, py, -k_a, k_a, CellRole::lower);
      c.add(px, py, -3 * k_a, k_a, CellRole::lower);
      c.add(px, py, w + k_a, k_a, CellRole::upper);
      c.add(px, py, w + 3 * k_a, k_a, CellRole::upper);
    }
  return c;
}

TEST(MeasureFracture, ApertureOfFlatFacesIsExact) {
  const Config c = flat_faces();
  const core::ApertureMap m = core::aperture_map(c.view(), grid());
  ASSERT_EQ(m.width.size(), 64u);
  std::vector<double> want;
  for (int b = 0; b < 64; ++b) {
    EXPECT_NEAR(m.lower[b], 0.0, k_rel * k_w) << "bin " << b;
    EXPECT_NEAR(m.width[b], width_of_bin(b), k_rel * k_w) << "bin " << b;
    want.push_back(width_of_bin(b));
  }
  // Widths k_w (1 + b/100), b = 0..63: mean k_w (1 + 0.315), min k_w, max 1.63 k_w, std
  // k_w / 100 * sqrt((64^2 - 1) / 12).
  EXPECT_EQ(m.stats.n, 64u);
  EXPECT_NEAR(m.stats.mean, k_w * 1.315, k_rel * k_w);
  EXPECT_NEAR(m.stats.min, k_w, k_rel * k_w);
  EXPECT_NEAR(m.stats.max, k_w * 1.63, k_rel * k_w);
  EXPECT_NEAR(m.stats.std, k_w / 100 * std::sqrt((64.0 * 64.0 - 1) / 12), 1e-9 * k_w);
}

TEST(MeasureFracture, EmptyBinIsLeftOut) {
  Config c;
  c.add(0.1 * k_cell, 0.1 * k_cell, -k_a, k_a, CellRole::lower);
  c.add(0.1 * k_cell, 0.1 * k_cell, k_w + k_a, k_a, CellRole::upper);
  const core::ApertureMap m = core::aperture_map(c.view(), grid());
  EXPECT_EQ(m.stats.n, 1u);
  EXPECT_NEAR(m.stats.mean, k_w, k_rel * k_w);
  EXPECT_TRUE(std::isnan(m.width[63]));
}

TEST(MeasureFracture, ProppantPressedInByKnownDepth) {
  Config c = flat_faces();
  const core::ApertureMap pre = core::aperture_map(c.view(), grid());
  const double rp = 4e-4, delta = 3.7e-5;
  // One grain pressed delta into the lower face, one resting on it, one pressed 2 delta into
  // the upper face of bin 9 (face at width_of_bin(9)), one that touches nothing.
  c.add(0.06 * k_cell, 0.06 * k_cell, rp - delta, rp, CellRole::proppant, core::k_touch_lower);
  c.add(0.56 * k_cell, 0.31 * k_cell, rp, rp, CellRole::proppant, core::k_touch_lower);
  const double x9 = 1.5 * k_cell / 8, y9 = 1.5 * k_cell / 8;
  ASSERT_EQ(grid().bin_of(x9, y9), 9);
  c.add(x9, y9, width_of_bin(9) - rp + 2 * delta, rp, CellRole::proppant, core::k_touch_upper);
  c.add(0.5 * k_cell, 0.5 * k_cell, 0.5 * k_w, rp, CellRole::proppant);
  const core::EmbedmentStats e = core::embedment(c.view(), pre);
  EXPECT_EQ(e.lower.n, 2u);
  EXPECT_NEAR(e.lower.max, delta, k_rel * k_w);
  EXPECT_NEAR(e.lower.mean, 0.5 * delta, k_rel * k_w);
  EXPECT_EQ(e.upper.n, 1u);
  EXPECT_NEAR(e.upper.max, 2 * delta, k_rel * k_w);
  EXPECT_EQ(e.both.n, 3u);
  EXPECT_NEAR(e.both.mean, delta, k_rel * k_w);
  EXPECT_NEAR(e.both.max, 2 * delta, k_rel * k_w);
}

TEST(MeasureFracture, PlasticZoneCountsFlaggedShaleOnly) {
  Config c = flat_faces();
  const core::ApertureMap pre = core::aperture_map(c.view(), grid());
  const std::size_t shale = c.x.size();
  const std::size_t prop = c.add(0.5 * k_cell, 0.5 * k_cell, k_w / 2, 3 * k_a, CellRole::proppant);
  c.flags[prop] = core::k_yielded;  // must not count even if someone set it
  // Flag the first top-layer lower grain (centre a below the face), the first buried one (3 a)
  // and the first upper top-layer grain (centre a above its face).
  c.flags[0] = c.flags[1] = c.flags[2] = core::k_yielded;
  const core::PlasticZone z = core::plastic_zone(c.view(), pre);
  EXPECT_EQ(z.shale, shale);
  EXPECT_EQ(z.count, 3u);
  EXPECT_NEAR(z.fraction, 3.0 / static_cast<double>(shale), k_rel);
  EXPECT_NEAR(z.volume, 3 * 4.0 / 3.0 * std::numbers::pi * k_a * k_a * k_a,
              k_rel * k_a * k_a * k_a);
  EXPECT_EQ(z.depth_lower.n, 2u);
  EXPECT_NEAR(z.depth_lower.max, 3 * k_a, k_rel * k_w);
  EXPECT_NEAR(z.depth_lower.mean, 2 * k_a, k_rel * k_w);
  EXPECT_NEAR(z.depth_upper.max, k_a, k_rel * k_w);
  EXPECT_NEAR(z.depth.max, 3 * k_a, k_rel * k_w);
  EXPECT_NEAR(z.depth.mean, 5.0 / 3.0 * k_a, k_rel * k_w);
}

TEST(MeasureFracture, PackPorosityPermeabilityConductivity) {
  // Uniform aperture k_w over the whole cell: gap volume k_cell^2 k_w.
  Config c;
  const double pitch = k_cell / 8;
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 8; ++j) {
      c.add((i + 0.5) * pitch, (j + 0.5) * pitch, -k_a, k_a, CellRole::lower);
      c.add((i + 0.5) * pitch, (j + 0.5) * pitch, k_w + k_a, k_a, CellRole::upper);
    }
  // 100 grains of radius 3e-4 and 100 of 2e-4: solid volume 4/3 pi 100 (2.7e-11 + 0.8e-11).
  for (int k = 0; k < 100; ++k) {
    c.add(0.5 * k_cell, 0.5 * k_cell, 0.5 * k_w, 3e-4, CellRole::proppant);
    c.add(0.5 * k_cell, 0.5 * k_cell, 0.5 * k_w, 2e-4, CellRole::proppant);
  }
  const core::ApertureMap m = core::aperture_map(c.view(), grid());
  const core::PackProperties p = core::pack_properties(c.view(), m);
  const double vs = 4.0 / 3.0 * std::numbers::pi * 100 * (2.7e-11 + 0.8e-11);
  const double vg = k_cell * k_cell * k_w;
  const double phi = 1 - vs / vg;
  EXPECT_NEAR(p.solid_volume, vs, k_rel * vs);
  EXPECT_NEAR(p.gap_volume, vg, k_rel * vg);
  EXPECT_NEAR(p.porosity, phi, k_rel);
  // The large grains carry 27/35 of the mass: the mass median is their diameter.
  EXPECT_DOUBLE_EQ(p.d50, 6e-4);
  const double k = 6e-4 * 6e-4 * phi * phi * phi / (180 * (1 - phi) * (1 - phi));
  EXPECT_NEAR(p.permeability, k, k_rel * k);
  EXPECT_NEAR(p.conductivity, k * k_w, k_rel * k * k_w);
  // Kozeny–Carman on round numbers: d 1 mm, phi 0.4: 1e-6 0.064 / (180 0.36) = 9.8765e-10.
  EXPECT_NEAR(core::kozeny_carman(1e-3, 0.4), 1e-6 * 0.064 / 64.8, 1e-22);
  EXPECT_EQ(core::kozeny_carman(1e-3, 0.0), 0.0);
}

}  // namespace
