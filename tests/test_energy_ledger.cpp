// The energy account (DESIGN §5: initial total + work in = total + dissipated) step by step, not
// only at the end of a run: wall work, bond breaks (brittle and by ductility) and a bonded block
// crushed between platens with plasticity, friction, damping and breaks, checked at every series
// row.
//
// Velocity Verlet's kinetic energy is not the trapezoid's exactly: with F the force of the step's
// end, KE_n+1 - KE_n = ½(F_n + F_n+1)·Δx + (Δt²/8m)(|F_n+1|² - |F_n|²), so the account closes on
// KE - Σ Δt²/(8m)|F|² (and the same with torques and inertias). That term, the shadow S, is the
// O(Δt²) part of the residual (residual = S_0 - S: the reported kinetic energy runs ahead of the
// trapezoid's by S); the tests measure S and bound the rest.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "core/io/case_file.hpp"
#include "core/step/stage_runner.hpp"
#include "kernels/forces_scalar.hpp"
#include "physics_util.hpp"

using namespace fracdem;
using namespace fracdem::test;

namespace {

constexpr double k_r = 1e-3;
constexpr double k_rho = 2650.0;

// initial total + work in - total - dissipated, from the state now.
double residual(core::System& s, double e0) {
  s.update_energy();
  const core::Energy& e = s.energy;
  return e0 + e.work_in() - e.total() - e.dissipated();
}

// Verlet's offset of the kinetic energy over the free particles, Σ Δt²/8 (F_s·F/m + T_s·T/I):
// F the total force of the kicks (contacts, bonds, walls, damping, gravity), F_s its part from
// springs (without damping and gravity, whose work the kicks book exactly per half-kick).
double shadow(const core::System& s) {
  const auto& p = s.particles;
  double sum = 0.0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.flags[k] & (core::k_fixed | core::k_prescribed_velocity)) continue;
    const double m = 1.0 / p.inv_mass[k];
    const bool damped = s.dfx.size() > k;
    const double f[3] = {p.fx[k] + m * s.gravity[0], p.fy[k] + m * s.gravity[1],
                         p.fz[k] + m * s.gravity[2]};
    const double fs[3] = {p.fx[k] - (damped ? s.dfx[k] : 0.0), p.fy[k] - (damped ? s.dfy[k] : 0.0),
                          p.fz[k] - (damped ? s.dfz[k] : 0.0)};
    for (int a = 0; a < 3; ++a) sum += p.inv_mass[k] * fs[a] * f[a];
    if (!p.rotation()) continue;  // no torque in the scene (System::fit_columns)
    const double t[3] = {p.tx[k], p.ty[k], p.tz[k]};
    const double ts[3] = {p.tx[k] - (damped ? s.dtx[k] : 0.0), p.ty[k] - (damped ? s.dty[k] : 0.0),
                          p.tz[k] - (damped ? s.dtz[k] : 0.0)};
    for (int a = 0; a < 3; ++a) sum += p.inv_inertia[k] * ts[a] * t[a];
  }
  return s.dt * s.dt / 8.0 * sum;
}

// A free sphere at rest, touching a wall that moves into it at constant speed and throws it off.
// Along the normal everything is linear, so while they touch the account closes on the shadow
// alone: residual = -S to rounding. Booking the wall's work with the end-of-step force instead of
// ½(F_n + F_n+1) puts it ½F·v Δt ahead, O(ωΔt) of the contact energy instead of O((ωΔt)²).
TEST(EnergyLedger, WallWorkIsTheTrapezoidOfTheStepsForces) {
  const double kn = 1e5, vw = 0.1;
  core::System s = make_system({elastic_material(kn, 0.0)}, 0.2 * k_r);
  s.particles.add(0, 0, k_r, k_r, k_rho, 0);
  core::Wall w;
  w.name = "pusher";
  w.point = {0, 0, 0};
  w.normal = {0, 0, 1};
  w.motion = core::WallMotion::velocity;
  w.velocity = {0, 0, vw};
  s.walls = {w};
  s.prepare();
  s.dt = 0.05 * core::critical_time_step(s);
  s.update_energy();
  const double e0 = s.energy.total();
  const double m = mass(s, 0);
  // Scale: the kinetic energy the sphere leaves with, ½ m (2 v_w)².
  const double scale = 2.0 * m * vw * vw;
  int in_contact = 0;
  double worst = 0.0, worst_raw = 0.0;
  for (int q = 0; q < 400; ++q) {
    s.advance();
    const double r = residual(s, e0);
    if (s.energy.elastic_wall > 0) {
      ++in_contact;
      // 1e-12: the identity is exact for a linear spring along a fixed normal; what remains is
      // the rounding of ~100 steps' energies.
      EXPECT_NEAR(r, -shadow(s), 1e-12 * scale) << "step " << q;
      worst = std::max(worst, std::abs(r + shadow(s)) / scale);
      worst_raw = std::max(worst_raw, std::abs(r) / scale);
    }
  }
  EXPECT_GT(in_contact, 20) << "the collision must span many steps";
  EXPECT_LT(s.walls[0].force[2], 1e-300) << "the sphere must have left the wall";
  EXPECT_GT(s.particles.vz[0], 1.9 * vw);
  std::printf(
      "[measured] wall push: %d contact steps, |residual| <= %.2e, |residual + S| <= %.2e "
      "of the final KE\n",
      in_contact, worst_raw, worst);
}

core::BondModel bond_model() {
  core::BondModel b;
  b.bond_modulus = 20e9;
  b.stiffness_ratio = 2.5;
  b.gap_tolerance = 0.05;
  return b;
}

struct BreakRun {
  double residual, released, plastic, scale, bound;
  core::CrackMode mode;
  int steps_bonded;
};

// Sphere 1 leaves the fixed sphere 0 at v0 along the bond and breaks it. Before (unstretched)
// and after (bond gone) no spring holds energy and S = 0, so the residual is the booking error of
// the break itself plus the trapezoid's defect at kinks (yield): each at most K Δu²/4 and K Δu²/8
// for the step's stretch Δu <= v0 Δt, bounded together by ½ K Δu². Booking the state of the step
// before alone (E_n-1) misses ½(E_n - E_n-1); adding the last step's plastic work on top counts
// ½W_p too much, masking it alone ½W_p too little: both are O(N Δu), first order.
BreakRun break_run(const core::BondModel& bm, double v0) {
  core::System s = make_system({elastic_material(1e5, 1e5)}, 0.2 * k_r);
  s.materials.bond_models = {bm};
  s.particles.add(0, 0, 0, k_r, k_rho, 0, core::k_fixed);
  s.particles.add(2 * k_r + 0.01 * k_r, 0, 0, k_r, k_rho, 0);
  EXPECT_EQ(core::install_bonds(s), 1u);
  s.particles.vx[1] = v0;
  s.prepare();
  s.dt = 0.02 * core::critical_time_step(s);
  s.update_energy();
  const double e0 = s.energy.total();
  int steps = 0;
  while (s.bonds.size() > 0 && steps < 100000) {
    s.advance();
    ++steps;
  }
  for (int q = 0; q < 5; ++q) s.advance();
  const auto bp = kernels::bond_params(bm, k_r, k_r, k_r);
  const double du = v0 * s.dt;
  EXPECT_EQ(s.cracks.size(), 1u);
  return {residual(s, e0),
          s.energy.bond_break,
          s.energy.plastic,
          e0,
          0.5 * bp.kn_a * du * du,
          s.cracks.empty() ? core::CrackMode::tensile : s.cracks[0].mode,
          steps};
}

TEST(EnergyLedger, BrittleBreakReleasesTheMeanOfTheStepsEnergies) {
  core::BondModel bm = bond_model();
  bm.tensile_strength = 10e6;
  // v0 such that the free swing would stretch the bond to twice the breaking stretch.
  const auto bp = kernels::bond_params(bm, k_r, k_r, k_r);
  const double u_break = bm.tensile_strength * bp.area / bp.kn_a;
  const double m = k_rho * 4.0 / 3.0 * std::numbers::pi * k_r * k_r * k_r;
  const double v0 = 2.0 * u_break * std::sqrt(bp.kn_a / m);
  const BreakRun r = break_run(bm, v0);
  std::printf(
      "[measured] brittle break after %d steps: released %.4e J of %.4e J, residual "
      "%.2e J (bound %.2e J)\n",
      r.steps_bonded, r.released, r.scale, r.residual, r.bound);
  EXPECT_EQ(r.mode, core::CrackMode::tensile);
  EXPECT_GT(r.released, 0.1 * r.scale);
  EXPECT_LT(std::abs(r.residual), r.bound);
}

TEST(EnergyLedger, DuctilityBreakBooksHalfItsLastPlasticWork) {
  core::BondModel bm = bond_model();
  bm.yield_tension = 5e6;
  bm.hardening = 0.0;
  const auto bp = kernels::bond_params(bm, k_r, k_r, k_r);
  const double y = bm.yield_tension * bp.area, uy = y / bp.kn_a;
  const double flow = 4.0 * uy;  // plastic stretch at the break
  bm.ductility = flow / (2 * k_r);
  // Twice the energy needed to reach the break: elastic ½ Y u_y, then plastic Y · flow.
  const double m = k_rho * 4.0 / 3.0 * std::numbers::pi * k_r * k_r * k_r;
  const double v0 = std::sqrt(2.0 * 2.0 * (0.5 * y * uy + y * flow) / m);
  const BreakRun r = break_run(bm, v0);
  std::printf(
      "[measured] ductility break after %d steps: plastic %.4e J, released %.4e J of "
      "%.4e J, residual %.2e J (bound %.2e J)\n",
      r.steps_bonded, r.plastic, r.released, r.scale, r.residual, r.bound);
  EXPECT_EQ(r.mode, core::CrackMode::ductile);
  EXPECT_NEAR(r.plastic, y * flow, 0.05 * y * flow);  // the flow did happen, up to the limit
  EXPECT_LT(std::abs(r.residual), r.bound);
}

// A bonded block crushed between platens until it has shattered: elasto-plastic bonds (tension
// and shear yield, ductility limit, tensile and shear strength), plastic denting contacts,
// friction on grains and walls, local damping, a moving wall. At every series row the residual
// is O(Δt²): the shadow S plus the defects of the trapezoid at kinks (contact onsets and ends,
// yields, slips, breaks), each second order in the step's motion. Measured as a fraction of the
// energy put in, worst over the rows: 6.1e-5 at safety 0.2, 1.6e-5 at 0.1, 1.0e-5 at 0.05 (and
// |residual + S - S_0| 5.1e-5, 1.4e-5, 2.3e-6: the Δt² law). The bound, 2e-4, is 3x the measured
// worst; the first-order booking errors fixed with these tests were 1.4e-3 (slip work with the
// end-of-step cap), ½F·v Δt of the wall work and ½(E_n - E_n-1) per break. Halving Δt must shrink
// the worst residual by more than the factor 2 of a first-order error (Δt² gives 4; measured 4).
constexpr const char* k_block = R"(
[simulation]
name = "ledger_block"
safety = 0.2
seed = 5

[[material]]
name = "shale"
density = "2500 kg/m^3"
youngs_modulus = "20 GPa"
stiffness_ratio = 2.0
friction = 0.5
damping = 0.3
yield_stress = "400 MPa"
hardening = 0.1

[[bond_model]]
materials = ["shale", "shale"]
gap_tolerance = 0.05
bond_modulus = "20 GPa"
stiffness_ratio = 2.0
tensile_strength = "15 MPa"
cohesion = "30 MPa"
friction_angle = "25 deg"
yield_tension = "10 MPa"
yield_shear = "20 MPa"
hardening = 0.2
ductility = 0.002

[domain]
lo = ["-2.4 mm", "-2.4 mm", 0]
hi = ["4.8 mm", "4.8 mm", "6 mm"]

[[generate]]
kind = "lattice"
lattice = "hcp"
material = "shale"
radius = "0.3 mm"
lo = [0, 0, 0]
hi = ["2.4 mm", "2.4 mm", "4.8 mm"]

[[wall]]
name = "bottom"
point = [0, 0, 0]
normal = [0, 0, 1]
friction = 0.3

[[wall]]
name = "top"
point = [0, 0, "4.8 mm"]
normal = [0, 0, -1]
friction = 0.3
touch = true

[[stage]]
name = "load"
strain = 0.015
strain_wall = "top"
steps = 60000
[stage.walls.top]
motion = "velocity"
velocity = [0, 0, "-1 m/s"]

[output]
series_interval = 100
)";

constexpr double k_block_bound = 2e-4;

// Worst |residual| / (energy put in) over the series rows of the crushed block.
double crushed_block(const char* safety, const char* precision = "double") {
  const core::CaseSpec spec =
      core::read_case_text(k_block, "ledger_block.toml",
                           {std::string("simulation.safety=") + safety,
                            std::string("simulation.precision=\"") + precision + "\""});
  core::System s;
  core::build_system(spec, s);
  s.update_energy();
  const double e0 = s.energy.total() - s.energy.work_in();
  const double s0 = shadow(s);
  int rows = 0;
  double worst = 0.0, worst_s = 0.0;
  std::size_t broken_rows = 0;
  auto observe = [&](const core::System&, const core::StageProgress&) {
    if (s.step % spec.output.series_interval != 0) return;
    const double r = residual(s, e0);
    const double put_in = e0 + s.energy.work_in();
    ++rows;
    broken_rows += s.bonds_broken > 0;
    worst = std::max(worst, std::abs(r) / put_in);
    worst_s = std::max(worst_s, std::abs(r + shadow(s) - s0) / put_in);
    EXPECT_LT(std::abs(r), k_block_bound * put_in) << "row at step " << s.step;
  };
  core::run_stage(s, spec, 0, observe);
  const core::Energy& e = s.energy;
  const auto ductile = std::count_if(s.cracks.begin(), s.cracks.end(), [](const core::Crack& c) {
    return c.mode == core::CrackMode::ductile;
  });
  std::printf(
      "[measured] crushed block, safety %s, %s: %d rows, %zu bonds broken (%td ductile), "
      "plastic %.3e J, break %.3e J, damping %.3e J, friction %.3e J, wall work %.3e J; "
      "max |residual| %.2e, max |residual + S - S_0| %.2e of the energy put in\n",
      safety, precision, rows, s.bonds_broken, ductile, e.plastic, e.bond_break, e.damping,
      e.friction, e.work_walls, worst, worst_s);
  EXPECT_GT(rows, 50);
  EXPECT_GT(broken_rows, 20u) << "rows after breaks began";
  EXPECT_GT(ductile, 0) << "ductility breaks among them";
  EXPECT_GT(e.plastic, 0.05 * e.work_walls);
  EXPECT_GT(e.bond_break, 0.05 * e.work_walls);
  EXPECT_GT(e.friction, 0.05 * e.work_walls);
  return worst;
}

TEST(EnergyLedger, ClosesAtEverySeriesRowOfACrushedBondedBlock) {
  const double coarse = crushed_block("0.2");
  const double fine = crushed_block("0.1");
  EXPECT_LT(fine, 0.4 * coarse) << "the residual must converge faster than first order";
}

// Precision "float" (float force kernels, contact history and bond state stored in float, sums
// and positions in double; DESIGN §6): the same account closes within the same bound at every
// row, with float state read back as it is stored (measured 5.9e-5 of the energy put in at
// safety 0.2, against 6.6e-5 in double: the float rounding is far below the Δt² defects).
TEST(EnergyLedger, ClosesAtEverySeriesRowOfACrushedBondedBlockInFloat) {
  crushed_block("0.2", "float");
}

// A sphere sliding and spinning on a fixed one under a constant load (it slides first, then
// rolls off): the contact forms sliding, and every slipping step moves the Coulomb cap. Along the
// path the account closes on the shadow to the kinks' defects (measured 4e-7 of the slip work);
// booking the slip with the end-of-step cap alone left 6e-4.
TEST(EnergyLedger, SlidingContactBooksTheTrapezoidsSlipWork) {
  const double kn = 1e6;
  core::System s = make_system({elastic_material(kn, 0.5 * kn, 0.5)}, 0.2 * k_r);
  s.particles.add(0, 0, 0, k_r, k_rho, 0, core::k_fixed);
  s.particles.add(0, 0, 2 * k_r - 1e-6, k_r, k_rho, 0);
  s.loads.push_back({1, {0, 0, -0.5}, {0, 0, 0}});
  s.particles.vx[1] = 0.2;
  s.particles.wy[1] = -5000;
  s.prepare();
  s.dt = 0.05 * core::critical_time_step(s);
  s.update_energy();
  const double e0 = s.energy.total();
  const double s0 = shadow(s);
  double worst = 0.0;
  for (int q = 0; q < 2000; ++q) {
    s.advance();
    worst = std::max(worst, std::abs(residual(s, e0) + shadow(s) - s0));
  }
  std::printf("[measured] sliding sphere: slip work %.4e J, max |residual + S - S_0| %.2e J\n",
              s.energy.friction, worst);
  EXPECT_GT(s.energy.friction, 0.5 * e0) << "it must slide off most of its kinetic energy";
  EXPECT_LT(worst, 1e-5 * s.energy.friction);
}

}  // namespace
