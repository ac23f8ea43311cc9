// Hertz check of proppant embedment (issue 11 item 7): a monolayer of equal sand grains pressed
// at low closure stress into a bonded block of the calibrated oil shale (profiles/
// hertz_embedment.toml), the embedment increment of each level against the Hertz sphere on a
// half-space, delta = (9 F^2 / (16 R E*^2))^(1/3), 1/E* = (1 - nu_r^2)/E_r + (1 - nu_p^2)/E_p,
// with the rock's measured E_r = 17.03 GPa and nu_r = 0.309 (ucs_oil_shale.toml's calibration,
// same grains, radius ratio and porosity) and the quartz E_p = 95 GPa, nu_p = 0.074.
//
// What is compared: the median sinking of the grains since the seated reference, minus the
// uniform compression of the laterally confined block, (sigma - sigma_ref) H / M (M the
// oedometric modulus of E_r, nu_r), against delta(F) - delta(F_ref), F = sigma x area / grains.
// The printed table is the README's "Hertz check".
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "core/io/case_file.hpp"
#include "core/measure/measure_fracture.hpp"
#include "core/step/stage_runner.hpp"

using namespace fracdem;

namespace {

const std::string k_profile = std::string(FRACDEM_SOURCE_DIR) + "/profiles/hertz_embedment.toml";

constexpr double k_E_rock = 17.03e9, k_nu_rock = 0.309;  // ucs_oil_shale.toml, measured at 1 /s
constexpr double k_E_sand = 95e9, k_nu_sand = 0.074;     // quartz, as the profile

double value(const core::NamedValues& v, const std::string& name) {
  for (const auto& [k, x] : v)
    if (k == name) return x;
  ADD_FAILURE() << "no measure '" << name << "'";
  return NAN;
}

struct Level {
  double stress = 0, force = 0, sinking = 0, bulk = 0, embedment = 0, hertz = 0, hertz_rock = 0;
  double design_embedment = 0;
};

TEST(HertzEmbedment, MonolayerOnBondedShaleAgainstHertz) {
  const core::CaseSpec spec = core::read_case_file(k_profile, {});
  core::System s;
  core::build_system(spec, s);
  core::FractureMonitor mon(s, spec.measure.fracture_bins, spec.measure.fracture_platen);
  const auto roles = mon.roles();
  std::size_t top = 0;
  for (std::size_t w = 0; w < s.walls.size(); ++w)
    if (s.walls[w].name == "top") top = w;
  const double area = s.walls[top].area;

  const double c_r = (1 - k_nu_rock * k_nu_rock) / k_E_rock;
  const double c_p = (1 - k_nu_sand * k_nu_sand) / k_E_sand;
  const double e_star = 1 / (c_r + c_p);
  const double M = k_E_rock * (1 - k_nu_rock) / ((1 + k_nu_rock) * (1 - 2 * k_nu_rock));

  std::vector<double> z_ref;  // by particle id
  double sigma_ref = 0, radius = 0, thickness = 0, design_ref = 0;
  std::size_t grains = 0;
  std::vector<Level> levels;
  auto hertz = [&](double F) { return std::cbrt(9 * F * F / (16 * radius * e_star * e_star)); };
  for (std::size_t k = 0; k < spec.stages.size(); ++k) {
    const core::StageResult r = core::run_stage(s, spec, k, {});
    // The servo holds the level (its tolerance: 10 x the quasi-static ratio of the stress).
    ASSERT_FALSE(spec.stages[k].walls.empty());
    const double target = spec.stages[k].walls.front().target_stress.value_or(0.0);
    EXPECT_NEAR(s.walls[top].stress, target, 10 * spec.stages[k].quasi_static_ratio * target)
        << r.name;
    std::printf("[measured] stage '%s': %llu steps, ended by %s, top stress %.4g MPa\n",
                r.name.c_str(), static_cast<unsigned long long>(r.steps), r.end_reason.c_str(),
                s.walls[top].stress / 1e6);
    const core::ParticleStore& p = s.particles;
    if (k == 0) {
      mon.set_reference(s);
      z_ref.assign(p.next_id(), NAN);
      double zlo = INFINITY;
      for (std::size_t q = 0; q < p.size(); ++q) {
        if (roles[p.id[q]] == core::CellRole::proppant) {
          z_ref[p.id[q]] = p.z[q];
          radius = p.radius[q];
          ++grains;
        } else {
          zlo = std::min(zlo, p.z[q] - p.radius[q]);
        }
      }
      const auto& faces = mon.reference().lower;
      double sum = 0;
      for (double f : faces) sum += f;
      thickness = sum / static_cast<double>(faces.size()) - zlo;
      sigma_ref = s.walls[top].stress;
      design_ref = value(mon.measure(s), "embedment_mean_m");
      continue;
    }
    Level L;
    L.stress = s.walls[top].stress;
    L.force = L.stress * area / static_cast<double>(grains);
    // The median grain: one grain that rolls off a surface grain into a hollow (a rearrangement,
    // not elastic embedment) moves the mean by microns but not the median.
    std::vector<double> sink;
    for (std::size_t q = 0; q < p.size(); ++q)
      if (roles[p.id[q]] == core::CellRole::proppant) sink.push_back(z_ref[p.id[q]] - p.z[q]);
    std::sort(sink.begin(), sink.end());
    L.sinking = sink[sink.size() / 2];
    std::printf("[measured] level %zu per-grain sinking [um]:", k);
    for (double d : sink) std::printf(" %.3g", d * 1e6);
    std::printf("\n");
    L.bulk = (L.stress - sigma_ref) * thickness / M;
    L.embedment = L.sinking - L.bulk;
    L.hertz = hertz(L.force) - hertz(sigma_ref * area / static_cast<double>(grains));
    L.hertz_rock = L.hertz * c_r / (c_r + c_p);
    L.design_embedment = value(mon.measure(s), "embedment_mean_m");
    levels.push_back(L);
  }
  ASSERT_EQ(grains, 9u);
  ASSERT_EQ(levels.size(), spec.stages.size() - 1);

  std::size_t yielded = 0;
  for (std::size_t q = 0; q < s.particles.size(); ++q)
    yielded += (s.particles.flags[q] & core::k_yielded) != 0;
  std::printf(
      "[measured] Hertz check: %zu grains R %.3g mm, block H %.3g mm, E* %.4g GPa, M %.4g GPa, "
      "reference %.4g MPa (DESIGN embedment at the reference %.3g um); %zu yielded, %zu bonds "
      "broken\n",
      grains, radius * 1e3, thickness * 1e3, e_star / 1e9, M / 1e9, sigma_ref / 1e6,
      design_ref * 1e6, yielded, s.bonds_broken);
  std::printf(
      "[measured] | sigma MPa | F N | sinking um | bulk um | embedment um | Hertz um | rock share "
      "um | embedment/Hertz | DESIGN embedment_mean um |\n");
  for (const Level& L : levels)
    std::printf("[measured] | %.3g | %.3g | %.4g | %.3g | %.4g | %.4g | %.4g | %.3g | %.4g |\n",
                L.stress / 1e6, L.force, L.sinking * 1e6, L.bulk * 1e6, L.embedment * 1e6,
                L.hertz * 1e6, L.hertz_rock * 1e6, L.embedment / L.hertz, L.design_embedment * 1e6);
  const Level &a = levels.front(), &b = levels.back();
  const double n_dem = std::log(b.embedment / a.embedment) / std::log((b.force - 0) / a.force);
  std::printf("[measured] exponent of embedment increment vs F (first to last level): %.3f\n",
              n_dem);

  // The increment between the two highest levels, after the grains have seated: DEM against
  // Hertz.
  const Level& c = levels[levels.size() - 2];
  const double top_ratio = (b.embedment - c.embedment) / (b.hertz - c.hertz);
  std::printf(
      "[measured] increment %.3g -> %.3g MPa: embedment %.4g um, Hertz %.4g um, ratio %.3g\n",
      c.stress / 1e6, b.stress / 1e6, (b.embedment - c.embedment) * 1e6, (b.hertz - c.hertz) * 1e6,
      top_ratio);

  // Elastic: the check is meaningless once anything yields or breaks.
  EXPECT_EQ(yielded, 0u);
  EXPECT_EQ(s.bonds_broken, 0u);
  for (std::size_t k = 1; k < levels.size(); ++k)
    EXPECT_GT(levels[k].embedment, levels[k - 1].embedment);
  // Tolerance of the seated increment, a factor 2 either way. Discreteness: the Hertz contact
  // radius a = (3 F R / 4 E*)^(1/3) is 19-31 um at 0.5-2 N, a tenth to a third of a shale grain
  // (R 100-166 um), so each sand grain rests on 1-3 surface grains; their footprint, wider than
  // 2a, makes the DEM stiffer than Hertz, by up to (a / R_grain)^(1/2), 0.3-0.55 here. Effective
  // modulus: a free surface takes about half the bonded neighbours of a grain (bulk: 6.5), so the
  // medium just below the face is softer than the calibrated bulk E; with E_eff down to E/3 delta
  // grows by 3^(2/3) ~ 2. Seating (grains rolling into hollows, microns at the first levels:
  // the per-grain spread above) is left out by taking the increment between the two highest.
  EXPECT_GT(top_ratio, 0.5);
  EXPECT_LT(top_ratio, 2.0);
  // Every level, seating included, stays within the seating bound: the grains' sinking is
  // Hertz plus at most a few microns of rearrangement, so below 4 x Hertz from 0.5 N up.
  for (const Level& L : levels) EXPECT_LT(L.embedment / L.hertz, 4.0) << L.stress;
}

}  // namespace
