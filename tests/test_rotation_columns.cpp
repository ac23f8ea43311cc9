// Rotation columns stored only where a scene can make a torque or a spin (issue Step 8 item 2,
// DESIGN §6 "store only what the scene needs"). A scene without friction, bonds, external
// moments or spins stores no wx..wz, tx..tz and no rotational damping scratch, and integrates
// the translational degrees of freedom only. Its trajectory must be bitwise the one it had with
// the columns (keep_rotation: every scene's path before): there the rotational terms are exact
// zeros (+0 added to sums that are never -0), so any differing bit is a defect.
// Likewise the pairs' shear history F_s (fs_x..fs_z, and its copies in the history archive) is
// stored only with friction (suite ShearHistoryColumns): without it the law's F_s is 0, so a run
// that drops it must give the bits of one that keeps it (keep_shear_history).
#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <cstring>
#include <random>
#include <string>

#include "core/io/checkpoint.hpp"
#include "core/step/system.hpp"
#include "kernels/dispatch.hpp"
#include "physics_util.hpp"
#include "test_util.hpp"
#include "tests/fuzz/checkpoint_edit.hpp"

using namespace fracdem;

namespace {

constexpr double k_r = 0.25e-3;

// A frictionless polydisperse pack settling under gravity on a floor (which has friction of
// its own: the contact takes the smaller, 0), periodic in x and y, with local damping, random
// velocities of ~0.5 m/s (a few neighbour rebuilds and Morton reorders in 400 steps), one
// prescribed-velocity grain (boundary work) and thirteen force blocks.
// With a finite `yield_stress` [Pa] the contacts yield (the impacts of ~0.1 N exceed its
// yield force of ~0.02 N), so that the pairs carry a plastic overlap U_p and no F_s.
core::System frictionless_pack(const std::string& kernel, kernels::Precision precision,
                               bool keep_rotation, double mu = 0.0, bool keep_shear_history = false,
                               double yield_stress = core::k_inf) {
  core::Material m = test::elastic_material(2e5, 1.5e5, mu);
  m.damping = 0.3;
  m.yield_stress = yield_stress;
  m.hardening = 0.2;
  core::System s = test::make_system({m}, 0.2 * k_r);
  s.domain.lo = {0, 0, 0};
  s.domain.hi = {14 * 2 * k_r, 14 * 2 * k_r, 1};
  s.domain.periodic_x = s.domain.periodic_y = true;
  core::Wall floor;
  floor.name = "floor";
  floor.normal = {0, 0, 1};
  floor.friction = 0.5;
  s.walls = {floor};
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int iz = 0; iz < 16; ++iz)
    for (int iy = 0; iy < 14; ++iy)
      for (int ix = 0; ix < 14; ++ix) {
        const std::size_t k = s.particles.add(
            (2 * ix + 1) * k_r + 0.05 * k_r * u(rng), (2 * iy + 1) * k_r + 0.05 * k_r * u(rng),
            (2 * iz + 1) * k_r * 0.995, k_r * (1 + 0.1 * u(rng)), 2650, 0);
        s.particles.vx[k] = 0.5 * u(rng);
        s.particles.vy[k] = 0.5 * u(rng);
        s.particles.vz[k] = 0.5 * u(rng);
        if (k == 3000) s.particles.flags[k] |= core::k_prescribed_velocity;
      }
  s.gravity = {0, 0, -9.81};
  s.kernel_request = kernel;
  s.precision = precision;
  s.keep_rotation = keep_rotation;
  s.keep_shear_history = keep_shear_history;
  s.force_block = 256;
  s.prepare();
  s.dt = 0.2 * core::critical_time_step(s);
  return s;
}

// Single steps, then fused calls (the end of one step and the start of the next in one pass).
void run(core::System& s, int steps) {
  for (int k = 0; k < steps / 2; ++k) s.advance();
  for (int k = 0; k < steps / 20; ++k) s.advance(10);
}

// What a stage that changes friction does: every material's μ set, the kernels chosen again.
void set_friction(core::System& s, double mu) {
  for (auto& m : s.materials.materials) m.friction = mu;
  s.materials.finalize();
  s.select_kernels();
}

// The system make() builds, run `steps` steps, both inside an arena of `threads` threads.
template <class Make>
core::System built_and_run(int threads, int steps, Make make) {
  tbb::task_arena arena(threads);
  core::System s;
  arena.execute([&] {
    s = make();
    run(s, steps);
  });
  return s;
}

template <class V>
bool same_bits(const V& a, const V& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(a[0])) == 0);
}

// Positions, velocities, forces, ids, contact history, the damping forces, the energy account
// and the counters, bit for bit.
void expect_same_translation(const core::System& a, const core::System& b,
                             const std::string& what) {
  const auto &p = a.particles, &q = b.particles;
  ASSERT_EQ(p.size(), q.size()) << what;
  EXPECT_TRUE(same_bits(p.id, q.id)) << what;
  EXPECT_TRUE(same_bits(p.x, q.x) && same_bits(p.y, q.y) && same_bits(p.z, q.z)) << what;
  EXPECT_TRUE(same_bits(p.vx, q.vx) && same_bits(p.vy, q.vy) && same_bits(p.vz, q.vz)) << what;
  EXPECT_TRUE(same_bits(p.fx, q.fx) && same_bits(p.fy, q.fy) && same_bits(p.fz, q.fz)) << what;
  EXPECT_TRUE(same_bits(a.dfx, b.dfx) && same_bits(a.dfy, b.dfy) && same_bits(a.dfz, b.dfz))
      << what;
  EXPECT_TRUE(same_bits(a.pairs.i, b.pairs.i) && same_bits(a.pairs.active, b.pairs.active)) << what;
  const core::Energy &e = a.energy, &f = b.energy;
  for (auto m :
       {&core::Energy::kinetic, &core::Energy::elastic_contact, &core::Energy::elastic_wall,
        &core::Energy::work_gravity, &core::Energy::work_walls, &core::Energy::work_boundary,
        &core::Energy::damping, &core::Energy::friction})
    EXPECT_EQ(std::memcmp(&(e.*m), &(f.*m), sizeof(double)), 0)
        << what << ": energy " << e.*m << " against " << f.*m;
  EXPECT_EQ(a.step, b.step) << what;
  EXPECT_EQ(a.neighbors.rebuild_count(), b.neighbors.rebuild_count()) << what;
  EXPECT_EQ(a.counters.contacts, b.counters.contacts) << what;
}

std::vector<kernels::Isa> compiled_isas() {
  std::vector<kernels::Isa> out;
  for (auto isa : {kernels::Isa::scalar, kernels::Isa::avx2, kernels::Isa::avx512})
    if (kernels::isa_supported(isa)) out.push_back(isa);
  return out;
}

TEST(RotationColumns, AFrictionlessBondlessSceneStoresNone) {
  const core::System s = frictionless_pack("auto", kernels::Precision::f64, false);
  EXPECT_FALSE(s.kernel_set.features.rotation);
  EXPECT_FALSE(s.particles.rotation());
  for (const auto* c : {&s.particles.wx, &s.particles.wy, &s.particles.wz, &s.particles.tx,
                        &s.particles.ty, &s.particles.tz, &s.dtx, &s.dty, &s.dtz})
    EXPECT_EQ(c->capacity(), 0u);
  EXPECT_NE(s.kernel_set.name.find("no-rotation"), std::string::npos) << s.kernel_set.name;
  const core::System kept = frictionless_pack("auto", kernels::Precision::f64, true);
  EXPECT_TRUE(kept.kernel_set.features.rotation);
  EXPECT_EQ(kept.particles.wx.size(), kept.particles.padded_size());
  EXPECT_EQ(kept.dtx.size(), kept.particles.padded_size());
  EXPECT_EQ(kept.kernel_set.name.find("no-rotation"), std::string::npos) << kept.kernel_set.name;
}

// (a) Every compiled kernel in double and float: the same trajectory with the columns dropped
// as with them kept. The kept run takes the rotational kernels (checked), so the two runs take
// different code paths.
TEST(RotationColumns, DroppedColumnsGiveTheBitsOfKeptOnes) {
  for (kernels::Isa isa : compiled_isas())
    for (auto prec : {kernels::Precision::f64, kernels::Precision::f32}) {
      const std::string what = std::string(kernels::isa_name(isa)) +
                               (prec == kernels::Precision::f32 ? " float" : " double");
      core::System lean = frictionless_pack(kernels::isa_name(isa), prec, false);
      core::System kept = frictionless_pack(kernels::isa_name(isa), prec, true);
      ASSERT_FALSE(lean.particles.rotation()) << what;
      ASSERT_TRUE(kept.particles.rotation()) << what;
      ASSERT_NE(lean.kernel_set.kick, kept.kernel_set.kick) << what;
      ASSERT_NE(lean.kernel_set.fused, kept.kernel_set.fused) << what;
      run(lean, 400);
      run(kept, 400);
      ASSERT_GE(lean.neighbors.rebuild_count(), 3u) << what << ": the test needs reorders";
      ASSERT_GT(lean.counters.contacts, 1000u) << what;
      ASSERT_GT(lean.energy.damping, 0.0) << what;
      ASSERT_NE(lean.energy.work_boundary, 0.0) << what;
      lean.update_energy();
      kept.update_energy();
      expect_same_translation(lean, kept, what);
      // Nothing made a spin in the kept run: the dropped columns held zeros.
      for (std::size_t k = 0; k < kept.particles.size(); ++k)
        ASSERT_TRUE(kept.particles.wx[k] == 0 && kept.particles.wy[k] == 0 &&
                    kept.particles.wz[k] == 0 && kept.particles.tz[k] == 0)
            << what << " particle " << k;
      EXPECT_FALSE(lean.particles.rotation()) << what;
    }
}

// (b) The heap the columns held: six particle columns and three damping columns of the padded
// particle count, 72 B per particle; nothing else changes size.
TEST(RotationColumns, ColumnBytesDropByTheRotationColumns) {
  core::System lean = frictionless_pack("auto", kernels::Precision::f64, false);
  core::System kept = frictionless_pack("auto", kernels::Precision::f64, true);
  run(lean, 100);
  run(kept, 100);
  std::size_t rotation = 0;
  for (const auto* c :
       {&kept.particles.wx, &kept.particles.wy, &kept.particles.wz, &kept.particles.tx,
        &kept.particles.ty, &kept.particles.tz, &kept.dtx, &kept.dty, &kept.dtz})
    rotation += c->capacity() * sizeof(double);
  EXPECT_GE(rotation, 9 * sizeof(double) * kept.particles.padded_size());
  EXPECT_EQ(kept.column_bytes() - lean.column_bytes(), rotation);
  const double per_particle =
      double(kept.column_bytes() - lean.column_bytes()) / double(lean.particles.size());
  std::printf("[measured] column bytes per particle: %.1f kept, %.1f dropped (-%.1f)\n",
              double(kept.column_bytes()) / double(lean.particles.size()),
              double(lean.column_bytes()) / double(lean.particles.size()), per_particle);
}

// (c) A checkpoint of a scene without rotation resumes bitwise; the file holds the spin, torque
// and rotational damping columns as zeros of the padded length (the layout of every scene).
TEST(RotationColumns, CheckpointResumesBitwise) {
  test::ScratchDir dir("rotation_ckpt");
  const auto path = dir.path / "ckpt.h5";
  for (auto prec : {kernels::Precision::f64, kernels::Precision::f32}) {
    core::System first = frictionless_pack("auto", prec, false);
    run(first, 200);
    io::write_checkpoint(path, first, {});
    core::System whole = frictionless_pack("auto", prec, false);
    run(whole, 400);
    core::System resumed = frictionless_pack("auto", prec, false);
    io::read_checkpoint(path, resumed);
    EXPECT_FALSE(resumed.particles.rotation());
    EXPECT_TRUE(resumed.dtx.empty());
    run(resumed, 200);
    expect_same_translation(whole, resumed, "resumed");
    // The same file resumed into a system that keeps the columns runs the same bits too.
    core::System kept = frictionless_pack("auto", prec, true);
    io::read_checkpoint(path, kept);
    ASSERT_TRUE(kept.particles.rotation());
    ASSERT_EQ(kept.particles.wx.size(), kept.particles.padded_size());
    run(kept, 200);
    expect_same_translation(whole, kept, "resumed with the columns");
  }
}

// (d) 1, 2 and 4 threads bitwise without the columns.
TEST(RotationColumns, OneTwoFourThreadsBitwise) {
  auto with_threads = [](int threads) {
    return built_and_run(threads, 400,
                         [] { return frictionless_pack("auto", kernels::Precision::f64, false); });
  };
  const core::System one = with_threads(1);
  ASSERT_GT(one.particles.size(), 4 * one.force_block);
  for (int threads : {2, 4})
    expect_same_translation(one, with_threads(threads), std::to_string(threads) + " threads");
}

// A stage that switches friction on (core/step/stage_runner.cpp apply_stage) refits the
// columns: zeros, which is what they would have held, so the run continues with the bits of
// one that kept them all along, spins included.
TEST(RotationColumns, FrictionSwitchedOnMidRunRefitsTheColumns) {
  core::System lean = frictionless_pack("auto", kernels::Precision::f64, false);
  core::System kept = frictionless_pack("auto", kernels::Precision::f64, true);
  for (core::System* s : {&lean, &kept}) {
    run(*s, 200);
    set_friction(*s, 0.5);
    run(*s, 200);
  }
  ASSERT_TRUE(lean.particles.rotation());
  ASSERT_TRUE(lean.kernel_set.features.rotation && lean.kernel_set.features.friction);
  ASSERT_GT(lean.counters.sliding, 0u);
  expect_same_translation(lean, kept, "friction switched on");
  EXPECT_TRUE(same_bits(lean.particles.wx, kept.particles.wx));
  EXPECT_TRUE(same_bits(lean.particles.tz, kept.particles.tz));
  EXPECT_TRUE(same_bits(lean.dtx, kept.dtx));
  std::size_t spinning = 0;
  for (std::size_t k = 0; k < lean.particles.size(); ++k) spinning += lean.particles.wx[k] != 0;
  EXPECT_GT(spinning, lean.particles.size() / 2) << "friction must make the grains spin";
}

// (e) Every writer of a torque or a spin keeps the columns: grain friction, a bond, an external
// moment, an initial spin. A wall's friction alone does not (the contact takes the grain's 0).
TEST(RotationColumns, EveryTorqueWriterKeepsTheColumns) {
  auto pair_scene = [](double mu) {
    core::System s = test::make_system({test::elastic_material(1e5, 5e4, mu)}, 0.1 * k_r);
    s.particles.add(0, 0, 0, k_r, 2650, 0);
    s.particles.add(1.99 * k_r, 0, 0, k_r, 2650, 0);
    core::Wall w;
    w.name = "floor";
    w.point = {0, 0, -k_r};
    w.normal = {0, 0, 1};
    w.friction = 0.5;
    s.walls = {w};
    return s;
  };
  {
    core::System s = pair_scene(0.0);
    s.prepare();
    EXPECT_FALSE(s.particles.rotation()) << "wall friction alone";
    // A moment added after set-up needs the columns: refused until the kernels are chosen again.
    s.loads.push_back({0, {0, 0, 0}, {0, 0, 1e-9}});
    EXPECT_THROW(s.advance(), std::logic_error);
    s.select_kernels();
    EXPECT_TRUE(s.particles.rotation());
    s.dt = 1e-7;
    s.advance();
    EXPECT_GT(s.particles.wz[test::index_of(s, 0)], 0.0);
  }
  {
    core::System s = pair_scene(0.3);
    s.prepare();
    EXPECT_TRUE(s.particles.rotation()) << "grain friction";
  }
  {
    core::System s = pair_scene(0.0);
    s.particles.wy[1] = 2.0;
    s.prepare();
    EXPECT_TRUE(s.particles.rotation()) << "an initial spin";
    EXPECT_EQ(s.particles.wy[test::index_of(s, 1)], 2.0);
  }
  {
    core::System s = pair_scene(0.0);
    core::BondModel b;
    b.kn_bar = 1e12;
    b.ks_bar = 5e11;
    b.gap_tolerance = 0.05;
    s.materials.bond_models = {b};
    s.prepare();
    ASSERT_FALSE(s.particles.rotation()) << "bond models, no bond yet";
    ASSERT_EQ(core::install_bonds(s), 1u);  // on a prepared system: the kernels are chosen again
    EXPECT_TRUE(s.particles.rotation()) << "a bond";
    s.dt = 1e-8;
    s.advance();
  }
}

// --- Pair shear history without friction ---------------------------------------------------

constexpr double k_yield = 1e5;  // [Pa]: the pack's contacts yield (frictionless_pack)

bool same_state(const core::StateColumn& a, const core::StateColumn& b, std::size_t n) {
  return a.single() == b.single() && same_bits(a.widened(n), b.widened(n));
}

// The translational state (expect_same_translation) and the plastic overlaps, bit for bit.
void expect_same_run(const core::System& a, const core::System& b, const std::string& what) {
  expect_same_translation(a, b, what);
  EXPECT_TRUE(same_state(a.pairs.u_p, b.pairs.u_p, a.pairs.size())) << what;
  EXPECT_EQ(std::memcmp(&a.energy.plastic, &b.energy.plastic, sizeof(double)), 0)
      << what << ": plastic work " << a.energy.plastic << " against " << b.energy.plastic;
}

double shear_history_bytes(const core::System& s) {
  return double(s.pairs.fs_x.bytes() + s.pairs.fs_y.bytes() + s.pairs.fs_z.bytes());
}

TEST(ShearHistoryColumns, OnlyFrictionStoresThem) {
  for (double yield : {core::k_inf, k_yield}) {
    core::System lean =
        frictionless_pack("auto", kernels::Precision::f64, false, 0.0, false, yield);
    run(lean, 100);
    EXPECT_FALSE(lean.pairs.friction);
    EXPECT_EQ(shear_history_bytes(lean), 0.0);
    EXPECT_EQ(lean.pairs.u_p.empty(), yield == core::k_inf);
    // Without friction and plasticity the archive has nothing to carry and holds nothing; with
    // plasticity it holds U_p alone (one double per active pair besides the two ids).
    if (yield == core::k_inf) {
      EXPECT_EQ(lean.neighbors.archive().bytes(), 0u);
      EXPECT_EQ(lean.neighbors.archive().size(), 0u);
    } else {
      EXPECT_GT(lean.neighbors.archive().size(), 100u);
    }
  }
  core::System kept = frictionless_pack("auto", kernels::Precision::f64, false, 0.0, true);
  EXPECT_TRUE(kept.pairs.friction);
  EXPECT_EQ(kept.pairs.fs_x.size(), kept.pairs.size());
  core::System rough = frictionless_pack("auto", kernels::Precision::f64, false, 0.5);
  EXPECT_TRUE(rough.pairs.friction);
  EXPECT_EQ(rough.pairs.fs_z.size(), rough.pairs.size());
}

// (a) Every compiled kernel, double and float, single and fused steps, with and without contact
// plasticity: the run that drops F_s gives the bits of the run that keeps it. The kept run's
// archive carries F_s (zeros) and the active flags across rebuilds, the dropped one's carries
// U_p alone or nothing (checked), so the two runs take different history paths.
TEST(ShearHistoryColumns, DroppedColumnsGiveTheBitsOfKeptOnes) {
  for (kernels::Isa isa : compiled_isas())
    for (auto prec : {kernels::Precision::f64, kernels::Precision::f32})
      for (double yield : {core::k_inf, k_yield}) {
        const std::string what = std::string(kernels::isa_name(isa)) +
                                 (prec == kernels::Precision::f32 ? " float" : " double") +
                                 (yield < core::k_inf ? " plastic" : "");
        core::System lean =
            frictionless_pack(kernels::isa_name(isa), prec, false, 0.0, false, yield);
        core::System kept =
            frictionless_pack(kernels::isa_name(isa), prec, false, 0.0, true, yield);
        run(lean, 400);
        run(kept, 400);
        ASSERT_GE(lean.neighbors.rebuild_count(), 3u) << what << ": the test needs rebuilds";
        ASSERT_TRUE(lean.pairs.fs_x.empty()) << what;
        ASSERT_EQ(kept.pairs.fs_x.size(), kept.pairs.size()) << what;
        ASSERT_GT(kept.neighbors.archive().size(), 100u) << what;
        if (yield < core::k_inf) {
          ASSERT_GT(lean.energy.plastic, 0.0) << what << ": the contacts must yield";
          ASSERT_GT(lean.neighbors.archive().size(), 100u) << what;
        } else {
          ASSERT_EQ(lean.neighbors.archive().size(), 0u) << what;
        }
        lean.update_energy();
        kept.update_energy();
        expect_same_run(lean, kept, what);
        for (std::size_t k = 0; k < kept.pairs.size(); ++k)
          ASSERT_EQ(kept.pairs.shear_force2(k), 0.0) << what << " pair " << k;
      }
}

// (b) The column bytes drop by exactly the three shear columns' capacity, at least 24 B per pair
// in double and 12 B in float; the archive's copies drop by at least as much per active pair.
TEST(ShearHistoryColumns, ColumnBytesDropByTheShearColumns) {
  for (auto prec : {kernels::Precision::f64, kernels::Precision::f32}) {
    core::System lean = frictionless_pack("auto", prec, false);
    core::System kept = frictionless_pack("auto", prec, false, 0.0, true);
    run(lean, 100);
    run(kept, 100);
    const std::size_t width = prec == kernels::Precision::f32 ? sizeof(float) : sizeof(double);
    ASSERT_EQ(lean.pairs.size(), kept.pairs.size());
    EXPECT_GE(shear_history_bytes(kept), double(3 * width * kept.pairs.size()));
    EXPECT_EQ(double(kept.column_bytes() - lean.column_bytes()), shear_history_bytes(kept));
    const std::size_t active = kept.neighbors.archive().size();
    EXPECT_GE(kept.neighbors.archive().bytes(), active * (8 + 3 * width));
    EXPECT_EQ(lean.neighbors.archive().bytes(), 0u);
    const double n = double(lean.particles.size());
    std::printf(
        "[measured] %s: column bytes per particle %.1f kept, %.1f dropped (-%.1f); "
        "archive %.1f -> %.1f\n",
        width == 4 ? "float" : "double", double(kept.column_bytes()) / n,
        double(lean.column_bytes()) / n, shear_history_bytes(kept) / n,
        double(kept.neighbors.archive().bytes()) / n, double(lean.neighbors.archive().bytes()) / n);
  }
}

// (c) A checkpoint without the shear columns holds them as zeros of the pair count (the layout
// of every scene) and resumes bitwise, also into a system that keeps them.
TEST(ShearHistoryColumns, CheckpointResumesBitwise) {
  test::ScratchDir dir("shear_ckpt");
  const auto path = dir.path / "ckpt.h5";
  for (auto prec : {kernels::Precision::f64, kernels::Precision::f32}) {
    core::System first = frictionless_pack("auto", prec, false, 0.0, false, k_yield);
    run(first, 200);
    io::write_checkpoint(path, first, {});
    {
      test::ckpt::File f(path);
      for (const char* name : {"/pairs/fs_x", "/pairs/fs_y", "/pairs/fs_z"}) {
        const auto v = test::ckpt::read<double>(f, name);
        EXPECT_EQ(v.size(), first.pairs.size()) << name;
        for (double x : v) ASSERT_EQ(x, 0.0) << name;
      }
    }
    core::System whole = frictionless_pack("auto", prec, false, 0.0, false, k_yield);
    run(whole, 400);
    core::System resumed = frictionless_pack("auto", prec, false, 0.0, false, k_yield);
    io::read_checkpoint(path, resumed);
    EXPECT_TRUE(resumed.pairs.fs_x.empty());
    run(resumed, 200);
    expect_same_run(whole, resumed, "resumed");
    core::System kept = frictionless_pack("auto", prec, false, 0.0, true, k_yield);
    io::read_checkpoint(path, kept);
    ASSERT_EQ(kept.pairs.fs_x.size(), kept.pairs.size());
    run(kept, 200);
    expect_same_run(whole, kept, "resumed with the shear columns");
  }
}

// (d) 1, 2 and 4 threads bitwise without the shear columns (plastic, so the archive carries U_p).
TEST(ShearHistoryColumns, OneTwoFourThreadsBitwise) {
  auto with_threads = [](int threads) {
    return built_and_run(threads, 400, [] {
      return frictionless_pack("auto", kernels::Precision::f64, false, 0.0, false, k_yield);
    });
  };
  const core::System one = with_threads(1);
  for (int threads : {2, 4})
    expect_same_run(one, with_threads(threads), std::to_string(threads) + " threads");
}

// (e) Friction switched on mid-run (a stage): the shear columns come back as zeros, what they
// held in the run that kept them, so both continue with the same bits, F_s included.
TEST(ShearHistoryColumns, FrictionSwitchedOnMidRunRefitsTheColumns) {
  for (auto prec : {kernels::Precision::f64, kernels::Precision::f32}) {
    core::System lean = frictionless_pack("auto", prec, false, 0.0, false, k_yield);
    core::System kept = frictionless_pack("auto", prec, true, 0.0, true, k_yield);
    for (core::System* s : {&lean, &kept}) {
      run(*s, 200);
      set_friction(*s, 0.5);
      run(*s, 200);
    }
    ASSERT_TRUE(lean.pairs.friction);
    expect_same_run(lean, kept, "friction switched on");
    const std::size_t n = lean.pairs.size();
    EXPECT_TRUE(same_state(lean.pairs.fs_x, kept.pairs.fs_x, n) &&
                same_state(lean.pairs.fs_y, kept.pairs.fs_y, n) &&
                same_state(lean.pairs.fs_z, kept.pairs.fs_z, n));
    EXPECT_TRUE(same_bits(lean.particles.wx, kept.particles.wx));
    // Friction must load the shear springs of the loaded contacts (~790 of ~2250 touching
    // pairs here: many touch inside a plastic dent, with no normal force and so no F_s).
    std::size_t sheared = 0;
    for (std::size_t k = 0; k < n; ++k) sheared += lean.pairs.shear_force2(k) > 0;
    EXPECT_GT(sheared, 200u);
    // And off again: the columns go, the run goes on.
    set_friction(lean, 0.0);
    EXPECT_TRUE(lean.pairs.fs_x.empty());
    run(lean, 20);
  }
}

}  // namespace
