// SIMD kernels against their scalar twins (issue Step 4): every compiled instruction set and
// feature combination, counts that are not multiples of the SIMD width; 1, 2 and 4 threads
// bitwise equal; the feature set each shipped profile selects.
//
// Tolerance: the SIMD and scalar kernels run the same law source with FMA contraction off.
// AVX2 does the scalar's IEEE operations lane by lane and agrees exactly; AVX-512 double
// replaces divisions and roots by refined estimates within ~2 ulp (kernels/fast_math.hpp).
// A relative error e in the distance d moves a force by up to K e d, K the stiffness, so the
// bound is set on the force scale of the set, F = the largest force or shear history: every
// force and history within 1e-12 F, every torque within 1e-12 F r_max (the budget for
// double). With K d / F = d / overlap <= ~50 here, ~2 ulp of d is ~1e-14 F: a 100x margin,
// which a wrong lane, mask or gather would exceed by many orders.
#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <random>
#include <utility>

#include "core/io/case_file.hpp"
#include "core/step/force_blocks.hpp"
#include "core/step/parallel.hpp"
#include "core/step/system.hpp"
#include "kernels/contact_law.hpp"
#include "kernels/dispatch.hpp"
#include "kernels/forces_scalar.hpp"
#include "physics_util.hpp"

using namespace fracdem;
using namespace fracdem::kernels;

namespace {

std::vector<Isa> compiled_isas() {
  std::vector<Isa> out;
  for (Isa i : {Isa::scalar, Isa::avx2, Isa::avx512})
    if (isa_supported(i)) out.push_back(i);
  return out;
}

KernelTable table_of(Isa isa) {
  return isa == Isa::avx512 ? kernel_table_avx512()
         : isa == Isa::avx2 ? kernel_table_avx2()
                            : kernel_table_scalar();
}

// A random set of n independent pairs (particles 2k, 2k+1), some separated, some across a
// periodic face, two materials (one by modulus, one by stiffness), random histories.
struct PairScene {
  std::vector<double> x, y, z, vx, vy, vz, wx, wy, wz, r;
  std::vector<std::uint32_t> mat, i, j;
  std::vector<std::int8_t> sx, sy;
  std::vector<double> fs_x, fs_y, fs_z, u_p;
  std::vector<std::uint8_t> active;
  std::vector<double> kn_const{0.0, 3e5}, kn_per_r{2 * 5e9, 0.0}, ks_const{0.0, 2e5},
      ks_per_r{2 * 5e9 / 2.5, 0.0};
  std::vector<double> friction{0.5, 0.3, 0.3, 0.2}, yield{4e6, 2e6, 2e6, 3e6},
      hardening{0.1, 0.2, 0.2, 0.0};
  double lx = 5e-3, ly = 4e-3;

  explicit PairScene(std::size_t n, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1, 1), pos(0, 4e-3);
    for (std::size_t k = 0; k < n; ++k) {
      const double ri = 0.2e-3 * (1.5 + u(rng)), rj = 0.2e-3 * (1.5 + u(rng));
      double nx = u(rng), ny = u(rng), nz = u(rng);
      const double len = std::sqrt(nx * nx + ny * ny + nz * nz) + 1e-9;
      nx /= len, ny /= len, nz /= len;
      const double d = (ri + rj) * (1.0 - 0.03 * u(rng) - 0.01);
      const int shx = static_cast<int>(std::lround(u(rng))),
                shy = static_cast<int>(std::lround(u(rng)));
      const double xi = pos(rng), yi = pos(rng), zi = pos(rng);
      add(xi, yi, zi, ri, static_cast<std::uint32_t>(k % 2), rng);
      add(xi + d * nx - shx * lx, yi + d * ny - shy * ly, zi + d * nz, rj,
          static_cast<std::uint32_t>((k / 2) % 2), rng);
      i.push_back(static_cast<std::uint32_t>(2 * k));
      j.push_back(static_cast<std::uint32_t>(2 * k + 1));
      sx.push_back(static_cast<std::int8_t>(shx));
      sy.push_back(static_cast<std::int8_t>(shy));
      const bool act = u(rng) > -0.3;
      active.push_back(act);
      // A shear history lies in the contact plane of the step before: tangential, with a
      // normal part of at most 1 % from the turn of the plane since. (Far off the plane the
      // rotation back into it is ill-conditioned, |F_s| / |F_s,t|, for any arithmetic.)
      double f[3] = {1e-2 * u(rng), 1e-2 * u(rng), 1e-2 * u(rng)};
      const double fn = f[0] * nx + f[1] * ny + f[2] * nz, tilt = 1e-4 * u(rng);
      for (int c = 0; c < 3; ++c) f[c] += (tilt - fn) * (c == 0 ? nx : c == 1 ? ny : nz);
      fs_x.push_back(act ? f[0] : 0.0);
      fs_y.push_back(act ? f[1] : 0.0);
      fs_z.push_back(act ? f[2] : 0.0);
      u_p.push_back(act && u(rng) > 0 ? 2e-6 * (1 + u(rng)) : 0.0);
    }
  }
  void add(double px, double py, double pz, double rad, std::uint32_t m, std::mt19937_64& rng) {
    std::uniform_real_distribution<double> u(-1, 1);
    x.push_back(px), y.push_back(py), z.push_back(pz), r.push_back(rad), mat.push_back(m);
    vx.push_back(0.1 * u(rng)), vy.push_back(0.1 * u(rng)), vz.push_back(0.1 * u(rng));
    wx.push_back(300 * u(rng)), wy.push_back(300 * u(rng)), wz.push_back(300 * u(rng));
  }
  ParticleView particles() const { return {x, y, z, vx, vy, vz, wx, wy, wz, r, mat}; }
  ContactTables tables() const {
    return {kn_const, kn_per_r, ks_const, ks_per_r, friction, yield, hardening, 2};
  }
};

// Particle forces (c[0..2]) and torques (c[3..5]) of the pair scene's 2n particles: pair k
// alone acts on particles 2k (i, force -f) and 2k + 1 (j, force f), so each particle's total
// is its pair's output.
struct Outputs {
  std::vector<double> c[6];
  DeferredForces deferred;
  explicit Outputs(std::size_t n) {
    for (auto& col : c) col.assign(2 * n, 0.0);
  }
  ParticleForces view() { return {c[0], c[1], c[2], c[3], c[4], c[5]}; }
  // Owns every particle: nothing may be deferred.
  ForceSink sink(bool torques) { return {view(), 0, c[0].size(), &deferred, torques}; }
};

// Float kernels against their float scalar twin. AVX-512 contracts products and sums into FMA,
// so the two round differently: one float rounding of d (2^-24 d) moves a force by K 2^-24 d,
// ~1.5e-6 F at d / overlap ~25; the law rounds d, the overlap and the products a few times
// each (~1e-5 F measured at worst); the bound is 10x that.
constexpr double k_float_tolerance = 1e-4;

template <class V>
double max_abs(const V& v) {
  double m = 0;
  for (double q : v) m = std::max(m, std::abs(q));
  return m;
}

using Columns = std::vector<std::vector<double>*>;
using AlignedColumns = std::vector<core::AlignedVector<double>*>;

template <class V>
double max_abs_of(const std::vector<V*>& cols) {
  double m = 0;
  for (auto* v : cols) m = std::max(m, max_abs(*v));
  return m;
}
double max_abs(const Columns& cols) { return max_abs_of(cols); }

// Every column of a against b within tol * scale (by default the largest |value| in the
// column group of b).
// Largest difference over scale seen by expect_close since the last reset (for [measured]).
double g_worst = 0.0;

// Prints the largest difference expect_close saw for one instruction set and precision.
void report_worst(const char* kernel, Isa isa, int prec, std::size_t n) {
  std::printf(
      "[measured] %s/%s %s kernels vs scalar, n = %zu: largest difference %.1e of the "
      "scale\n",
      isa_name(isa), prec ? "f32" : "f64", kernel, n, g_worst);
}

template <class V>
void expect_close_of(const std::vector<V*>& a, const std::vector<V*>& b, double tol,
                     const std::string& what, double scale) {
  if (scale < 0) scale = max_abs_of(b);
  for (std::size_t c = 0; c < a.size(); ++c)
    for (std::size_t k = 0; k < a[c]->size(); ++k) {
      const double err = std::abs((*a[c])[k] - (*b[c])[k]);
      if (scale > 0) g_worst = std::max(g_worst, err / scale);
      ASSERT_LE(err, tol * scale) << what << " column " << c << " item " << k << ": " << (*a[c])[k]
                                  << " vs " << (*b[c])[k];
    }
}
void expect_close(const Columns& a, const Columns& b, double tol, const std::string& what,
                  double scale = -1) {
  expect_close_of(a, b, tol, what, scale);
}
void expect_close_aligned(const AlignedColumns& a, const AlignedColumns& b, double tol,
                          const std::string& what) {
  expect_close_of(a, b, tol, what, -1.0);
}

// State columns of a scene staged in the storage the kernels of one precision use (DESIGN §6:
// double, or float for the float kernels), and copied back when done (float widens exactly).
// The float kernels then read and write float columns as in a run.
struct Staged {
  std::vector<std::vector<double>*> src;
  std::vector<core::StateColumn> col;
  Staged(std::vector<std::vector<double>*> columns, int prec) : src(std::move(columns)) {
    col.resize(src.size());
    for (std::size_t c = 0; c < src.size(); ++c) {
      col[c].set_single(prec == 1);
      for (double v : *src[c]) col[c].push_back(v);
      EXPECT_EQ(col[c].single() ? col[c].floats().size() : col[c].doubles().size(), src[c]->size());
    }
  }
  StateSpan operator[](std::size_t c) { return col[c].view(); }
  ~Staged() {
    for (std::size_t c = 0; c < src.size(); ++c)
      for (std::size_t k = 0; k < src[c]->size(); ++k) (*src[c])[k] = std::as_const(col[c])[k];
  }
};

// Full AVX-512 batches (16 items, two halves of 8) among items [0, m) of a list whose halves' i
// ends lie within 8 particles from the half's first, of n: the condition of SortedEnds::ok.
// Returns {near, full}.
std::pair<std::size_t, std::size_t> near_batches(const std::vector<std::uint32_t>& i, std::size_t m,
                                                 std::size_t n) {
  std::size_t near = 0, full = 0;
  for (std::size_t k0 = 0; k0 + 16 <= m; k0 += 16, ++full) {
    bool ok = true;
    for (std::size_t h = k0; h < k0 + 16; h += 8)
      for (std::size_t q = h; q < h + 8; ++q)
        ok = ok && i[q] >= i[h] && i[q] - i[h] < 8 && i[h] + 8 <= n;
    near += ok;
  }
  return {near, full};
}

// The contact state and statistics of a run (a, sa) against the scalar twin's (b, sb) within
// tol: the shear history on `scale`, the plastic overlap, the flags, the force sum, the counts
// of contacts and sliding ones, the slip and plastic work.
void expect_same_contacts(PairScene& a, PairScene& b, const ContactStats& sa,
                          const ContactStats& sb, double tol, double scale,
                          const std::string& what) {
  expect_close({&a.fs_x, &a.fs_y, &a.fs_z}, {&b.fs_x, &b.fs_y, &b.fs_z}, tol, what + " history",
               scale);
  expect_close({&a.u_p}, {&b.u_p}, tol, what + " plastic overlap");
  EXPECT_EQ(a.active, b.active) << what;
  EXPECT_NEAR(sa.force_sum, sb.force_sum, tol * sb.force_sum) << what;
  EXPECT_EQ(sa.in_contact, sb.in_contact) << what;
  EXPECT_EQ(sa.sliding, sb.sliding) << what;
  EXPECT_NEAR(sa.slip_work, sb.slip_work, tol * std::abs(sb.slip_work) + 1e-300) << what;
  EXPECT_NEAR(sa.plastic_work, sb.plastic_work, tol * std::abs(sb.plastic_work) + 1e-300) << what;
}

// One instruction set's contact kernel (fn) against the scalar twin's (ref) on items [0, m) of a
// copy of base each, particles' outputs sized for `outputs` pairs, with the tolerances of
// ContactSimd: forces, torques, shear history, plastic overlap, flags, deferred entries, the
// force sum and the contact count. The force scale is the largest particle force, and with
// history_scale also the largest stored shear force. Returns both runs' statistics and the scale
// for the caller's further checks.
struct KernelRuns {
  ContactStats simd, scalar;
  double force_scale;
};
KernelRuns expect_contacts_match_scalar(const PairScene& base, ContactFn fn, ContactFn ref,
                                        int prec, int f, std::size_t m, std::size_t outputs,
                                        bool history_scale, const std::string& what) {
  PairScene a = base, b = base;
  Outputs oa(outputs), ob(outputs);
  auto run = [&](ContactFn k, PairScene& s, Outputs& o) {
    Staged h({&s.fs_x, &s.fs_y, &s.fs_z, &s.u_p}, prec);
    PairView pv{s.i, s.j, s.sx, s.sy, h[0], h[1], h[2], h[3], s.active};
    return k(s.particles(), pv, o.sink((f & 1) != 0), s.tables(), s.lx, s.ly, 1e-7, 0, m);
  };
  const ContactStats sa = run(fn, a, oa);
  const ContactStats sb = run(ref, b, ob);
  const double tol = prec == 0 ? 1e-12 : k_float_tolerance;
  double force_scale = max_abs({&ob.c[0], &ob.c[1], &ob.c[2]});
  if (history_scale) force_scale = std::max(force_scale, max_abs({&b.fs_x, &b.fs_y, &b.fs_z}));
  const double r_max = *std::max_element(b.r.begin(), b.r.end());
  expect_close({&oa.c[0], &oa.c[1], &oa.c[2]}, {&ob.c[0], &ob.c[1], &ob.c[2]}, tol, what + " force",
               force_scale);
  expect_close({&oa.c[3], &oa.c[4], &oa.c[5]}, {&ob.c[3], &ob.c[4], &ob.c[5]}, tol,
               what + " torque", force_scale * r_max);
  EXPECT_EQ(oa.deferred.size(), 0u) << what;
  expect_same_contacts(a, b, sa, sb, tol, force_scale, what);
  return {sa, sb, force_scale};
}

class ContactSimd : public ::testing::TestWithParam<std::size_t> {};

TEST_P(ContactSimd, EveryIsaAndFeatureSetMatchesScalar) {
  const std::size_t n = GetParam();
  const KernelTable ref = kernel_table_scalar();
  for (Isa isa : compiled_isas()) {
    const KernelTable t = table_of(isa);
    for (int prec = 0; prec < 2; ++prec) {
      g_worst = 0.0;
      for (int f = 0; f < 8; ++f) {
        const PairScene base(n, 11 + n);
        const std::string what = std::string(isa_name(isa)) + (prec ? "/f32" : "/f64") +
                                 " features " + std::to_string(f) + " n " + std::to_string(n);
        const auto [sa, sb, scale] =
            expect_contacts_match_scalar(base, t.contact[prec][f], ref.contact[prec][f], prec, f, n,
                                         n, /*history_scale=*/true, what);
        if (n >= 1000 && f == 7) {
          EXPECT_GT(sb.in_contact, n / 2) << "the scene must exercise contacts";
          EXPECT_GT(sb.sliding, 0u);
          EXPECT_GT(sb.plastic_work, 0.0);
        }
      }
      if (n == 10007) report_worst("contact", isa, prec, n);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Sizes, ContactSimd, ::testing::Values(1, 7, 8, 9, 1000, 10007));

// A random set of bonds over the pair scene's geometry, with strengths spread so that some
// break this step in tension, some in shear.
struct BondScene : PairScene {
  std::vector<std::uint32_t> model;
  std::vector<double> rbar, n_force, s_x, s_y, s_z, t_moment, b_x, b_y, b_z, up_n, up_s, up_acc;
  std::vector<std::uint8_t> broken;
  BondTableStore tables;
  BondScene(std::size_t n, std::uint64_t seed) : PairScene(n, seed) {
    std::mt19937_64 rng(seed + 1);
    std::uniform_real_distribution<double> u(-1, 1);
    for (std::size_t k = 0; k < n; ++k) {
      model.push_back(static_cast<std::uint32_t>(k % 2));
      rbar.push_back(0.8 * std::min(r[2 * k], r[2 * k + 1]));
      n_force.push_back(0.3 * u(rng));
      s_x.push_back(0.1 * u(rng));
      s_y.push_back(0.1 * u(rng));
      s_z.push_back(0.1 * u(rng));
      t_moment.push_back(1e-5 * u(rng));
      b_x.push_back(1e-5 * u(rng));
      b_y.push_back(1e-5 * u(rng));
      b_z.push_back(1e-5 * u(rng));
      up_n.push_back(k % 3 == 0 ? 1e-7 * u(rng) : 0.0);
      up_s.push_back(k % 5 == 0 ? 1e-7 * (1 + u(rng)) : 0.0);
      // Accumulated plastic displacement, at least |u_p,n| + u_p,s; for some around the
      // ductility limit of model a (1e-3 (R_i + R_j) ~ 6e-7 m), so that ductility breaks occur.
      up_acc.push_back(std::abs(up_n.back()) + up_s.back() +
                       (k % 7 == 0 ? 6e-7 * (1 + u(rng)) : 0.0));
    }
    broken.assign(n, 0);
    core::BondModel a, b;
    a.bond_modulus = 10e9;
    a.stiffness_ratio = 2.0;
    a.tensile_strength = 2.5e6;
    a.cohesion = 4e6;
    a.friction_angle = 0.5;
    a.yield_tension = 1.5e6;
    a.yield_compression = 6e6;
    a.yield_shear = 2e6;
    a.hardening = 0.1;
    a.ductility = 1e-3;
    b.kn_bar = 2e13;
    b.ks_bar = 1e13;
    b.tensile_strength = 3e6;
    b.cohesion = 3e6;
    std::vector<core::BondModel> models{a, b};
    tables = BondTableStore(models);
  }
};

class BondSimd : public ::testing::TestWithParam<std::size_t> {};

TEST_P(BondSimd, EveryIsaAndFeatureSetMatchesScalarIncludingBreaks) {
  const std::size_t n = GetParam();
  const KernelTable ref = kernel_table_scalar();
  for (Isa isa : compiled_isas()) {
    const KernelTable t = table_of(isa);
    for (int prec = 0; prec < 2; ++prec) {
      g_worst = 0.0;
      // Bond features (plasticity, periodic) with the carried contact's (friction, plasticity).
      for (int f = 0; f < 16; ++f) {
        const BondScene base(n, 5 + n);
        BondScene a = base, b = base;
        Outputs oa(n), ob(n);
        auto run = [&](BondFn fn, BondScene& s, Outputs& o) {
          Staged h({&s.rbar, &s.n_force, &s.s_x, &s.s_y, &s.s_z, &s.t_moment, &s.b_x, &s.b_y,
                    &s.b_z, &s.up_n, &s.up_s, &s.up_acc},
                   prec);
          Staged hc({&s.fs_x, &s.fs_y, &s.fs_z, &s.u_p}, prec);
          BondView bv{s.i,  s.j,  s.sx, s.sy, s.model, h[0], h[1],  h[2],  h[3],
                      h[4], h[5], h[6], h[7], h[8],    h[9], h[10], h[11], s.broken};
          // Bond k's pair is pair k of the scene, with its contact history.
          const PairView carried{s.i, s.j, s.sx, s.sy, hc[0], hc[1], hc[2], hc[3], s.active};
          return fn(s.particles(), bv, carried, o.sink(true), s.tables.view(),
                    s.PairScene::tables(), s.lx, s.ly, 1e-7, 0, n);
        };
        const BondStats sa = run(t.bond[prec][f], a, oa);
        const BondStats sb = run(ref.bond[prec][f], b, ob);
        const double tol = prec == 0 ? 1e-12 : k_float_tolerance;
        const std::string what = std::string(isa_name(isa)) + (prec ? "/f32" : "/f64") +
                                 " bond features " + std::to_string(f) + " n " + std::to_string(n);
        EXPECT_EQ(a.broken, b.broken) << what << ": break decisions must be identical";
        EXPECT_EQ(sa.broken, sb.broken) << what;
        for (int c = 0; c < 6; c += 3)
          expect_close({&oa.c[c], &oa.c[c + 1], &oa.c[c + 2]},
                       {&ob.c[c], &ob.c[c + 1], &ob.c[c + 2]}, tol,
                       what + " output " + std::to_string(c));
        expect_close({&a.n_force}, {&b.n_force}, tol, what + " N");
        expect_close({&a.s_x, &a.s_y, &a.s_z}, {&b.s_x, &b.s_y, &b.s_z}, tol, what + " S");
        expect_close({&a.t_moment}, {&b.t_moment}, tol, what + " T");
        expect_close({&a.b_x, &a.b_y, &a.b_z}, {&b.b_x, &b.b_y, &b.b_z}, tol, what + " B");
        expect_close({&a.up_n, &a.up_s, &a.up_acc}, {&b.up_n, &b.up_s, &b.up_acc}, tol,
                     what + " plastic");
        EXPECT_NEAR(sa.plastic_work, sb.plastic_work, tol * std::abs(sb.plastic_work) + 1e-300);
        EXPECT_NEAR(sa.force_sum, sb.force_sum, tol * sb.force_sum) << what;
        // The carried contacts: history on the force scale of the set, as in ContactSimd (a
        // sliding contact's F_s = mu F_n carries the normal force's error, K e d), statistics.
        const double fs_scale =
            std::max(max_abs({&b.fs_x, &b.fs_y, &b.fs_z}), max_abs({&ob.c[0], &ob.c[1], &ob.c[2]}));
        expect_same_contacts(a, b, sa.contact, sb.contact, tol, fs_scale, what + " contact");
        if (n >= 1000 && prec == 0) {
          if (f & 2) {  // periodic: the scene's pairs across a face are not apart
            EXPECT_GT(sb.contact.in_contact, n / 2) << what << ": the bonded pairs must touch";
            if (f & 4) {
              EXPECT_GT(sb.contact.sliding, 0u) << what;
            }
            if (f & 8) {
              EXPECT_GT(sb.contact.plastic_work, 0.0) << what;
            }
          }
          EXPECT_GT(sb.broken, n / 50) << "the scene must exercise breaks";
          if (f & 1) {  // plasticity: ductility breaks too
            EXPECT_GT(std::count(b.broken.begin(), b.broken.end(), std::uint8_t{3}), 0) << what;
          }
          EXPECT_LT(sb.broken, n / 2);
        }
      }
      if (n == 10007) report_worst("bond", isa, prec, n);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Sizes, BondSimd, ::testing::Values(1, 7, 8, 9, 1000, 10007));

// Force blocks (core/step/force_blocks.hpp) on a packed lattice where every particle has up to 18
// pairs (6 touching), so that SIMD lanes share particles and many pairs cross blocks of 64
// particles: 1 and 4 threads give the same bits; AVX2, which rounds as the scalar twin does, gives
// the scalar's bits through the lane-order scatter; AVX-512 agrees within 1e-12 of the largest pair
// force (its ~2 ulp per operation on at most 18 terms); and one block (no deferred entries) agrees
// with 64-particle blocks up to the summation order, 1e-13 of that force (a dozen roundings of
// 1e-16 each).
struct LatticeScene : PairScene {
  explicit LatticeScene(std::size_t side) : PairScene(0, 1) {
    std::mt19937_64 rng(side);
    std::uniform_real_distribution<double> u(-1, 1);
    const double rad = 0.2e-3, a = 2 * rad * 0.99;
    lx = ly = side * a;
    for (std::size_t q = 0; q < side * side * side; ++q)
      add((q % side + 0.5) * a + 0.02 * rad * u(rng),
          ((q / side) % side + 0.5) * a + 0.02 * rad * u(rng),
          (q / side / side + 0.5) * a + 0.02 * rad * u(rng), rad * (1 + 0.01 * u(rng)),
          static_cast<std::uint32_t>(q % 2), rng);
    const std::size_t n = x.size();
    for (std::uint32_t p = 0; p < n; ++p)
      for (std::uint32_t q = p + 1; q < n; ++q)
        for (int shx = -1; shx <= 1; ++shx)
          for (int shy = -1; shy <= 1; ++shy) {
            const double dx = x[q] + shx * lx - x[p], dy = y[q] + shy * ly - y[p], dz = z[q] - z[p];
            if (dx * dx + dy * dy + dz * dz > std::pow(1.5 * a, 2)) continue;
            i.push_back(p);
            j.push_back(q);
            sx.push_back(static_cast<std::int8_t>(shx));
            sy.push_back(static_cast<std::int8_t>(shy));
            const bool act = u(rng) > -0.5;
            active.push_back(act);
            fs_x.push_back(0), fs_y.push_back(0), fs_z.push_back(0);
            u_p.push_back(act && u(rng) > 0 ? 1e-6 * (1 + u(rng)) : 0.0);
          }
  }
};

// The deferred adds (core/step/force_blocks.hpp) run by receiving block, in parallel: every
// particle must still receive its entries list by list and in list order, so the sums are
// bitwise those of one serial sweep over the lists, with 1, 2 and 4 threads. The entries'
// magnitudes span 1e-6..1e6 with both signs, so that another order changes the sums (checked:
// the sweep in reverse order differs for most particles); receivers lie in every block, below
// and above the list's own (as the 16-item alignment of the block starts gives), and the block
// size does not divide the particle count.
TEST(ForceBlocks, ParallelDeferredAddsKeepEachParticlesOrder) {
  const std::size_t n = 2003, block = 37, lists = (n + block - 1) / block;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  std::uniform_int_distribution<std::uint32_t> who(0, n - 1);
  std::vector<DeferredForces> deferred(lists);
  // The same entries as flat lists, for the serial reference.
  std::vector<std::vector<std::uint32_t>> flat_q(lists);
  std::vector<std::vector<double>> flat_v(lists);
  std::size_t buckets = 0;
  for (std::size_t l = 0; l < lists; ++l) {
    deferred[l].clear(block);
    const std::size_t count = 1500 + l % 50;
    for (std::size_t e = 0; e < count; ++e) {
      // Mostly near the list's own block, as in a Morton-ordered scene; some anywhere.
      const std::uint32_t q =
          e % 5 == 0 ? who(rng)
                     : static_cast<std::uint32_t>(std::min<double>(
                           n - 1, std::max(0.0, double(l * block) + 3.0 * block * u(rng))));
      double v[6];
      for (double& x : v) x = u(rng) * std::pow(10.0, 6 * u(rng));
      deferred[l].push(q, v[0], v[1], v[2], v[3], v[4], v[5]);
      flat_q[l].push_back(q);
      flat_v[l].insert(flat_v[l].end(), v, v + 6);
    }
    ASSERT_EQ(deferred[l].size(), count);
    buckets += deferred[l].buckets().size();
  }
  ASSERT_GT(buckets, 10 * lists) << "each list must feed many receiving blocks";
  auto serial = [&](bool reverse) {
    std::vector<std::vector<double>> c(6, std::vector<double>(n, 1.0));
    for (std::size_t l = 0; l < lists; ++l) {
      const std::size_t ll = reverse ? lists - 1 - l : l;
      const std::size_t m = flat_q[ll].size();
      for (std::size_t k = 0; k < m; ++k) {
        const std::size_t e = reverse ? m - 1 - k : k;
        for (int a = 0; a < 6; ++a) c[a][flat_q[ll][e]] += flat_v[ll][6 * e + a];
      }
    }
    return c;
  };
  const auto ref = serial(false), rev = serial(true);
  std::size_t differ = 0;
  for (std::size_t q = 0; q < n; ++q) differ += ref[0][q] != rev[0][q];
  ASSERT_GT(differ, n / 2) << "the test must be sensitive to the order of the sums";
  for (const int threads : {1, 2, 4})
    for (const bool torques : {true, false}) {
      std::vector<std::vector<double>> c(6, std::vector<double>(n, 1.0));
      const ParticleForces f{c[0], c[1], c[2], c[3], c[4], c[5]};
      tbb::task_arena arena(threads);
      arena.execute([&] { core::add_deferred(deferred, f, torques, n, block); });
      for (int a = 0; a < 6; ++a) {
        const std::vector<double> want = a < 3 || torques ? ref[a] : std::vector<double>(n, 1.0);
        EXPECT_EQ(std::memcmp(c[a].data(), want.data(), n * sizeof(double)), 0)
            << threads << " threads, column " << a << (torques ? "" : " without torques");
      }
    }
}

TEST(ForceBlocks, ThreadsIsasAndBlockSizesAgree) {
  const LatticeScene base(10);
  const std::size_t n = base.x.size();
  ASSERT_GT(base.i.size(), 4 * n) << "the lattice must share particles between pairs";
  const KernelTable ref = kernel_table_scalar();
  struct Result {
    std::vector<double> c[6];
    ContactStats stats;
    std::size_t deferred = 0;
  };
  auto run = [&](const KernelTable& t, int threads, std::size_t block) {
    PairScene s = base;
    Result r;
    for (auto& col : r.c) col.assign(n, 0.0);
    std::vector<DeferredForces> deferred;
    const ParticleForces f{r.c[0], r.c[1], r.c[2], r.c[3], r.c[4], r.c[5]};
    Staged h({&s.fs_x, &s.fs_y, &s.fs_z, &s.u_p}, 0);
    PairView pv{s.i, s.j, s.sx, s.sy, h[0], h[1], h[2], h[3], s.active};
    tbb::task_arena arena(threads);
    arena.execute([&] {
      for (const ContactStats& b : core::run_force_blocks<ContactStats>(
               n, block, s.i, s.j, true, f, true, true, deferred,
               [&](const ForceSink&sink, std::size_t lo, std::size_t hi) {
                 return t.contact[0][7](s.particles(), pv, sink, s.tables(), s.lx, s.ly, 1e-7, lo,
                                        hi);
               })) {
        r.stats.force_sum += b.force_sum;
        r.stats.in_contact += b.in_contact;
      }
    });
    for (const auto& d : deferred) r.deferred += d.size();
    return r;
  };
  auto same = [](const Result& a, const Result& b) {
    for (int c = 0; c < 6; ++c)
      if (std::memcmp(a.c[c].data(), b.c[c].data(), a.c[c].size() * sizeof(double)) != 0)
        return false;
    return true;
  };
  const Result one = run(ref, 1, 64);
  ASSERT_GT(one.deferred, n / 4) << "pairs must cross blocks";
  ASSERT_GT(one.stats.in_contact, base.i.size() / 4);
  EXPECT_TRUE(same(one, run(ref, 4, 64))) << "4 threads";
  // The largest pair force is at most the largest total |F| a particle's pairs could give;
  // bounded here by the mean contact force times 20 (overlaps vary by < 10x in the lattice).
  const double f_pair = 20 * one.stats.force_sum / double(one.stats.in_contact);
  auto close = [&](const Result& a, const Result& b, double tol, const std::string& what) {
    for (int c = 0; c < 6; ++c)
      for (std::size_t q = 0; q < n; ++q)
        ASSERT_LE(std::abs(a.c[c][q] - b.c[c][q]), tol * f_pair * (c < 3 ? 1.0 : 0.2e-3 * 1.1))
            << what << " column " << c << " particle " << q;
  };
  const Result single = run(ref, 1, n);
  EXPECT_EQ(single.deferred, 0u);
  close(single, one, 1e-13, "one block against 64-particle blocks");
  for (Isa isa : compiled_isas()) {
    if (isa == Isa::scalar) continue;
    const Result r = run(table_of(isa), 2, 64);
    if (isa == Isa::avx2)
      EXPECT_TRUE(same(r, one)) << "AVX2 must give the scalar's bits";
    else
      close(r, one, 1e-12, isa_name(isa));
  }
}

// The kernels on a list sorted by (i, j), as the neighbour search builds it. On AVX-512 nearly
// every full batch then loads its i ends without gathers (kernels/fast_io.hpp, SortedEnds); the
// double kernels send the other full batches down the lane path, and the float ones gather
// them. The pair scene of ContactSimd above never has near batches (its items touch particles
// 2k and 2k + 1). Every instruction set, precision and periodic feature set against the scalar
// twin, with that test's tolerances; the item count leaves a tail of 3. Some items in every
// third run of 16 have their ends swapped (and their image shifts negated), so that those runs
// are far batches.
TEST(SortedList, ContactKernelsMatchScalar) {
  PairScene base = LatticeScene(7);
  std::mt19937_64 rng(5);
  for (std::size_t k = 0; k < base.i.size(); ++k)
    if (k / 16 % 3 == 1 && rng() % 4 == 0) {
      std::swap(base.i[k], base.j[k]);
      base.sx[k] = static_cast<std::int8_t>(-base.sx[k]);
      base.sy[k] = static_cast<std::int8_t>(-base.sy[k]);
    }
  const std::size_t n = base.x.size(), m = (base.i.size() / 16 - 1) * 16 + 3;
  const auto [near, full] = near_batches(base.i, m, n);
  ASSERT_GT(near, full / 2) << "most batches must load near";
  ASSERT_LT(near, full * 9 / 10) << "and some must not";
  const KernelTable ref = kernel_table_scalar();
  for (Isa isa : compiled_isas()) {
    const KernelTable t = table_of(isa);
    for (int prec = 0; prec < 2; ++prec)
      for (int f = 4; f < 8; ++f) {  // periodic, as the lattice
        const std::string what = std::string(isa_name(isa)) + (prec ? "/f32" : "/f64") +
                                 " features " + std::to_string(f);
        const auto [sa, sb, scale] =
            expect_contacts_match_scalar(base, t.contact[prec][f], ref.contact[prec][f], prec, f, m,
                                         n / 2 + 1, /*history_scale=*/false, what);
        ASSERT_GT(scale, 0.0) << what;
        EXPECT_GT(sb.in_contact, m / 4) << what;
      }
  }
}

// The scatter (kernels/forces_impl.hpp) holds the sums of the particle that consecutive i-ends
// add to in registers and stores them when the i-end moves on: every particle must still
// receive its items' additions in item order, each end as if added through memory, so the
// result is bitwise that of adding each item's contributions one by one in item order (end i,
// then end j; only end self_side[k] for a full list), the unowned ends deferred in that order,
// for every compiled instruction set. (The scalar twin skips the items clearly apart without
// history, whose contributions are zeros.)
// The item contributions come from the same kernel run on one item at a time (the lanes'
// arithmetic does not depend on the batch). The lists make every case the one-entry cache
// meets: j of one item equal to i of the next, runs of equal i, items whose ends are swapped
// (i > j, as bonds may store them), i-ends outside the owned range (deferred) between adds to
// the held particle, a j-end adding to the held particle, and a list of single ends. The
// starting forces span 0.1..10 of the largest pair force with both signs, so another order
// changes the sums (checked: the items in reverse order give other bits for over a tenth of the
// owned particles; ~2-5 of a particle's ~8 items touch).
// Every periodic contact feature set runs. On AVX-512 a full batch takes the fast path only when
// its i ends lie within 8 consecutive particles per half (kernels/fast_io.hpp, SortedEnds: loaded
// without gathers), and the lane path otherwise; the one-item runs take the lane path. So the
// sorted list, whose batches are nearly all near, shows that the near loads give the lane
// path's bits, and list 3 mixes the two paths in one call.
TEST(ForceBlocks, RegisterSumsAddEveryEndInItemOrder) {
  const LatticeScene base(6);
  const std::size_t n = base.x.size(), own_begin = n / 5, own_end = n - n / 6;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  struct List {
    std::vector<std::uint32_t> i, j;
    std::vector<std::uint8_t> side;  // empty: both ends
    std::vector<std::size_t> from;   // item of base
  };
  std::vector<List> lists(4);
  for (std::size_t k = 0; k < base.i.size(); ++k) {  // 0: as built, sorted by (i, j)
    lists[0].i.push_back(base.i[k]);
    lists[0].j.push_back(base.j[k]);
    lists[0].from.push_back(k);
  }
  // 1: runs of the sorted list shuffled locally, a quarter of the items with their ends swapped.
  lists[1] = lists[0];
  for (std::size_t k = 0; k + 8 <= lists[1].i.size(); k += 8) {
    for (std::size_t a = 0; a < 8; ++a) {
      const std::size_t b = k + rng() % 8;
      std::swap(lists[1].i[k + a], lists[1].i[b]);
      std::swap(lists[1].j[k + a], lists[1].j[b]);
      std::swap(lists[1].from[k + a], lists[1].from[b]);
    }
  }
  // (swapping ends changes the item's law orientation: the contribution table below is built
  // per list, from the list's own items)
  for (std::size_t k = 0; k < lists[1].i.size(); ++k)
    if (rng() % 4 == 0) std::swap(lists[1].i[k], lists[1].j[k]);
  // 2: the shuffled list with one end per item.
  lists[2] = lists[1];
  for (std::size_t k = 0; k < lists[2].i.size(); ++k)
    lists[2].side.push_back(static_cast<std::uint8_t>(rng() % 2));
  // 3: the sorted list with the ends of some items in every third run of 16 swapped: near and
  // gathered batches in one call.
  lists[3] = lists[0];
  for (std::size_t k = 0; k < lists[3].i.size(); ++k)
    if (k / 16 % 3 == 1 && rng() % 4 == 0) std::swap(lists[3].i[k], lists[3].j[k]);

  // The cases the cache meets, counted on the lists as the scatter walks them.
  std::size_t next_i = 0, j_to_held = 0, deferred_between = 0;
  for (const List& l : lists) {
    std::size_t held = ~std::size_t{0};
    bool unowned_since = false;
    auto owned = [&](std::size_t q) { return q >= own_begin && q < own_end; };
    for (std::size_t k = 0; k < l.i.size(); ++k) {
      if (l.side.empty() && k + 1 < l.i.size() && l.j[k] == l.i[k + 1] && owned(l.j[k])) ++next_i;
      const bool both = l.side.empty();
      for (int e = 0; e < 2; ++e) {
        if (!both && e != l.side[k]) continue;
        const std::size_t q = e == 0 ? l.i[k] : l.j[k];
        const bool hold = !both || e == 0;
        if (q == held) {
          j_to_held += !hold;
          deferred_between += unowned_since;
          unowned_since = false;
        } else if (owned(q)) {
          if (hold) held = q, unowned_since = false;
        } else {
          unowned_since = true;
        }
      }
    }
  }
  ASSERT_GT(next_i, 10u) << "j of one item must equal i of the next";
  ASSERT_GT(j_to_held, 10u) << "j-ends must add to the held particle";
  ASSERT_GT(deferred_between, 10u) << "deferred ends must come between adds to the held one";

  const auto [near0, full0] = near_batches(lists[0].i, lists[0].i.size(), n);
  const auto [near3, full3] = near_batches(lists[3].i, lists[3].i.size(), n);
  ASSERT_GT(near0, full0 * 9 / 10) << "the sorted list's batches must load near";
  ASSERT_GT(near3, full3 / 2);
  ASSERT_LT(near3, full3 * 9 / 10) << "list 3 must mix near and gathered batches";

  for (Isa isa : compiled_isas())
    for (int features = 4; features < 8; ++features) {  // periodic, as the lattice
      const ContactFn fn = table_of(isa).contact[0][features];
      ASSERT_NE(fn, nullptr);
      for (const List& l : lists) {
        const std::size_t m = l.i.size();
        PairScene s = base;
        std::vector<std::int8_t> sx(m), sy(m);
        std::vector<std::uint8_t> active(m);
        std::vector<double> h[4];
        for (std::size_t k = 0; k < m; ++k) {
          const std::size_t b = l.from[k];
          const bool swapped = l.i[k] != base.i[b];
          sx[k] = static_cast<std::int8_t>(swapped ? -base.sx[b] : base.sx[b]);
          sy[k] = static_cast<std::int8_t>(swapped ? -base.sy[b] : base.sy[b]);
          active[k] = base.active[b];
          h[0].push_back(0), h[1].push_back(0), h[2].push_back(0), h[3].push_back(base.u_p[b]);
        }
        // The scalar twin adds nothing for an item clearly apart without history
        // (kernels::contact_is_apart: the law's zeros, which leave the sums' bits as they are);
        // the SIMD kernels add every lane.
        std::vector<bool> skipped(m, false);
        std::size_t n_skipped = 0;
        if (isa == Isa::scalar) {
          for (std::size_t k = 0; k < m; ++k) {
            const std::uint32_t a = l.i[k], b = l.j[k];
            kernels::ContactInput<double> g;
            g.dx = {s.x[b] - s.x[a] + sx[k] * s.lx, s.y[b] - s.y[a] + sy[k] * s.ly,
                    s.z[b] - s.z[a]};
            g.ri = s.r[a];
            g.rj = s.r[b];
            kernels::ContactHistory<double> hist;
            hist.active = active[k] ? 1.0 : 0.0;
            skipped[k] = kernels::contact_is_apart(g, hist);
            n_skipped += skipped[k];
          }
          ASSERT_GT(n_skipped, m / 10) << "the lattice's diagonal pairs are apart";
        }
        // Each item alone on zeroed forces, all particles owned: its contribution to each end.
        std::vector<std::array<double, 6>> to_i(m), to_j(m);
        {
          std::vector<double> h1[4] = {h[0], h[1], h[2], h[3]};
          std::vector<std::uint8_t> act = active;
          Staged st({&h1[0], &h1[1], &h1[2], &h1[3]}, 0);
          const PairView pv{l.i, l.j, sx, sy, st[0], st[1], st[2], st[3], act};
          Outputs o(n / 2 + 1);
          for (std::size_t k = 0; k < m; ++k) {
            for (auto& c : o.c) std::fill(c.begin(), c.end(), 0.0);
            fn(s.particles(), pv, o.sink(true), s.tables(), s.lx, s.ly, 1e-7, k, k + 1);
            for (int c = 0; c < 6; ++c) to_i[k][c] = o.c[c][l.i[k]], to_j[k][c] = o.c[c][l.j[k]];
            ASSERT_TRUE(o.deferred.size() == 0);
          }
        }
        double f_pair = 0;
        for (const auto& v : to_j) f_pair = std::max({f_pair, std::abs(v[0]), std::abs(v[1])});
        ASSERT_GT(f_pair, 0.0);
        std::vector<double> start[6];
        for (auto& c : start)
          for (std::size_t q = 0; q < n; ++q) c.push_back(u(rng) * std::pow(10.0, u(rng)) * f_pair);
        // The reference: the items' ends one by one, in item order (or reversed, to show that the
        // order shows in the bits).
        auto reference = [&](bool reverse, DeferredForces& d) {
          std::vector<std::vector<double>> c(start, start + 6);
          for (std::size_t e = 0; e < m; ++e) {
            const std::size_t k = reverse ? m - 1 - e : e;
            if (skipped[k]) continue;
            for (int end = 0; end < 2; ++end) {
              if (!l.side.empty() && end != l.side[k]) continue;
              const std::uint32_t q = end == 0 ? l.i[k] : l.j[k];
              const auto& v = end == 0 ? to_i[k] : to_j[k];
              if (q >= own_begin && q < own_end) {
                for (int a = 0; a < 6; ++a) c[a][q] += v[a];
              } else {
                d.push(q, v[0], v[1], v[2], v[3], v[4], v[5]);
              }
            }
          }
          return c;
        };
        DeferredForces want_d, rev_d;
        const auto want = reference(false, want_d), rev = reference(true, rev_d);
        std::size_t differ = 0;
        for (std::size_t q = own_begin; q < own_end; ++q) differ += want[0][q] != rev[0][q];
        ASSERT_GT(differ, (own_end - own_begin) / 10) << "the sums must show their order";

        std::vector<double> c[6];
        for (int a = 0; a < 6; ++a) c[a] = start[a];
        std::vector<double> h2[4] = {h[0], h[1], h[2], h[3]};
        std::vector<std::uint8_t> act = active;
        Staged st({&h2[0], &h2[1], &h2[2], &h2[3]}, 0);
        const PairView pv{l.i, l.j, sx, sy, st[0], st[1], st[2], st[3], act};
        DeferredForces d;
        ForceSink sink{{c[0], c[1], c[2], c[3], c[4], c[5]}, own_begin, own_end, &d, true};
        sink.self_side = l.side;
        fn(s.particles(), pv, sink, s.tables(), s.lx, s.ly, 1e-7, 0, m);
        const std::string what = std::string(isa_name(isa)) + ", features " +
                                 std::to_string(features) + ", list " +
                                 std::to_string(&l - lists.data());
        for (int a = 0; a < 6; ++a)
          EXPECT_EQ(std::memcmp(c[a].data(), want[a].data(), n * sizeof(double)), 0)
              << what << ", column " << a;
        // The deferred entries bucket by bucket (one bucket here: no block size was set).
        ASSERT_EQ(d.buckets().size(), want_d.buckets().size()) << what;
        for (std::size_t b = 0; b < d.buckets().size(); ++b) {
          const auto& got = d.buckets()[b];
          const auto& ref = want_d.buckets()[b];
          EXPECT_EQ(got.block, ref.block) << what;
          ASSERT_EQ(got.entries.size(), ref.entries.size()) << what;
          for (std::size_t e = 0; e < got.entries.size(); ++e) {
            EXPECT_EQ(got.entries[e].q, ref.entries[e].q) << what << ", entry " << e;
            // (compared by value: a contribution read back from a zeroed column is +0 where the
            // kernel defers -0)
            for (int a = 0; a < 6; ++a)
              EXPECT_EQ(got.entries[e].v[a], ref.entries[e].v[a]) << what << ", entry " << e;
          }
        }
      }
    }
}

// The integration passes against their scalar twins: n real particles (free, fixed,
// prescribed, two damping materials) and the padding up to a multiple of 16, with gravity and
// energy tracking. AVX2 must be bitwise; AVX-512 contracts v + h a into FMA, one rounding
// less, so velocities and positions agree within 1e-15 of the largest value (a few ulp). The
// skin test must agree on whether a rebuild is due.
class IntegrateSimd : public ::testing::TestWithParam<std::size_t> {};

struct DynamicsScene {
  std::size_t n, np;
  // The kernels load whole aligned batches: 64-byte aligned columns, as the particle store's.
  core::AlignedVector<double> c[14];  // vx..wz, fx..tz, inv_mass, inv_inertia
  core::AlignedVector<double> x, y, z, x0, y0, z0, d[6];
  core::AlignedVector<std::uint32_t> flags, material;
  DynamicsScene(std::size_t count, std::uint64_t seed) : n(count), np((count + 15) / 16 * 16) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1, 1);
    for (int k = 0; k < 14; ++k) c[k].resize(np);
    for (auto* v : {&x, &y, &z, &x0, &y0, &z0}) v->resize(np);
    for (auto& v : d) v.assign(np, 0.0);
    flags.resize(np);
    material.resize(np);
    for (std::size_t q = 0; q < np; ++q) {
      const bool pad = q >= n;
      for (int k = 0; k < 12; ++k) c[k][q] = (k < 6 ? 0.3 : 2e-3) * u(rng);
      c[12][q] = pad ? 0.0 : 1e6 * (1.5 + u(rng));
      c[13][q] = pad ? 0.0 : 1e12 * (1.5 + u(rng));
      x[q] = x0[q] = 1e-2 * u(rng);
      y[q] = y0[q] = 1e-2 * u(rng);
      z[q] = z0[q] = 1e-2 * u(rng);
      const std::uint64_t r = rng() % 10;
      flags[q] = pad      ? core::k_padding | core::k_fixed
                 : r == 0 ? core::k_fixed
                 : r == 1 ? core::k_prescribed_velocity
                          : 0u;
      material[q] = static_cast<std::uint32_t>(rng() % 2);
    }
    if (n > 3) x[n / 2] += 1e-3;  // one particle past the skin since the build
  }
  // Without rotation the spin and torque spans are empty, as a scene that stores no such columns
  // gives them (the columns here stay untouched).
  DynamicsView view(bool rotation = true) {
    auto m = [&](int k) { return rotation || k % 6 < 3 ? mspan(c[k]) : mspan(); };
    return {m(0), m(1), m(2),  m(3),  m(4),  m(5),  m(6),  m(7),
            m(8), m(9), m(10), m(11), c[12], c[13], flags, material};
  }
  DampingView damping(bool rotation = true) {
    auto m = [&](int k) { return rotation || k < 3 ? mspan(d[k]) : mspan(); };
    return {m(0), m(1), m(2), m(3), m(4), m(5)};
  }
  DriftView drift(bool test) {
    const std::size_t m = test ? n : 0;
    return {x, y, z, cspan(x0.data(), m), cspan(y0.data(), m), cspan(z0.data(), m), 1e-6, 1e-8, m};
  }
};

TEST_P(IntegrateSimd, EveryIsaMatchesScalar) {
  const std::size_t n = GetParam();
  const double g[3] = {0.0, -3.0, -9.81};
  const std::vector<double> alpha{0.3, 0.7};
  const KernelTable ref = kernel_table_scalar();
  for (Isa isa : compiled_isas())
    for (const int rot : {1, 0}) {
      const KernelTable t = table_of(isa);
      const double tol = isa == Isa::avx512 ? 1e-15 : 0.0;
      DynamicsScene base(n, 31 + n);
      DynamicsScene a = base, b = base;
      const std::string what =
          std::string(isa_name(isa)) + " n " + std::to_string(n) + (rot ? "" : " no rotation");
      // Second half of a step (damping + half-kick), then the first half of the next one.
      const KickWork wa1 =
          t.damp_kick[rot](a.view(rot), alpha, g, a.damping(rot), 1e-6, true, 0, a.np);
      const KickWork wb1 =
          ref.damp_kick[rot](b.view(rot), alpha, g, b.damping(rot), 1e-6, true, 0, b.np);
      const KickWork wa2 =
          t.kick_drift[rot](a.view(rot), 1e-6, g, a.damping(rot), true, a.drift(true), 0, a.np);
      const KickWork wb2 =
          ref.kick_drift[rot](b.view(rot), 1e-6, g, b.damping(rot), true, b.drift(true), 0, b.np);
      for (int k = 0; k < 14; ++k)
        expect_close_aligned({&a.c[k]}, {&b.c[k]}, tol, what + " dynamics");
      for (int k = 0; k < 6; ++k)
        expect_close_aligned({&a.d[k]}, {&b.d[k]}, tol, what + " damping");
      expect_close_aligned({&a.x, &a.y, &a.z}, {&b.x, &b.y, &b.z}, tol, what + " positions");
      EXPECT_NEAR(wa1.damping + wa2.damping, wb1.damping + wb2.damping,
                  1e-12 * std::abs(wb1.damping + wb2.damping))
          << what;
      EXPECT_NEAR(wa1.gravity + wa2.gravity, wb1.gravity + wb2.gravity,
                  1e-12 * std::abs(wb1.gravity + wb2.gravity))
          << what;
      EXPECT_EQ(wa2.moved > 0, wb2.moved > 0) << what;
      EXPECT_EQ(wb2.moved > 0, n > 3) << what << ": the displaced particle must be seen";
      if (!rot) {
        // The translational degrees of freedom do not depend on the rotational ones: the same
        // bits as with rotation, and the spin, torque and their damping columns not touched.
        DynamicsScene full = base;
        t.damp_kick[1](full.view(), alpha, g, full.damping(), 1e-6, true, 0, full.np);
        t.kick_drift[1](full.view(), 1e-6, g, full.damping(), true, full.drift(true), 0, full.np);
        for (int k : {0, 1, 2, 6, 7, 8})
          expect_close_aligned({&a.c[k]}, {&full.c[k]}, 0.0, what + " against rotation");
        for (int k = 0; k < 3; ++k)
          expect_close_aligned({&a.d[k]}, {&full.d[k]}, 0.0, what + " damping against rotation");
        expect_close_aligned({&a.x, &a.y, &a.z}, {&full.x, &full.y, &full.z}, 0.0,
                             what + " positions against rotation");
        for (int k : {3, 4, 5, 9, 10, 11})
          expect_close_aligned({&a.c[k]}, {&base.c[k]}, 0.0, what + " rotation untouched");
        for (int k = 3; k < 6; ++k)
          expect_close_aligned({&a.d[k]}, {&base.d[k]}, 0.0, what + " damping untouched");
      }
      // Without damping columns to book (track_energy off) and without the skin test.
      DynamicsScene c = base, e = base;
      t.kick[rot](c.view(rot), 1e-6, g, c.damping(rot), false, 0, c.np);
      ref.kick[rot](e.view(rot), 1e-6, g, e.damping(rot), false, 0, e.np);
      EXPECT_EQ(
          t.kick_drift[rot](c.view(rot), 1e-6, g, c.damping(rot), false, c.drift(false), 0, c.np)
              .moved,
          0u);
      ref.kick_drift[rot](e.view(rot), 1e-6, g, e.damping(rot), false, e.drift(false), 0, e.np);
      for (int k = 0; k < 6; ++k) expect_close_aligned({&c.c[k]}, {&e.c[k]}, tol, what + " kick");
      expect_close_aligned({&c.x, &c.y, &c.z}, {&e.x, &e.y, &e.z}, tol, what + " drift");
    }
}

INSTANTIATE_TEST_SUITE_P(Sizes, IntegrateSimd, ::testing::Values(1, 7, 8, 9, 1000, 10007));

// A bonded block that breaks under a strained top layer, run on a given kernel and thread
// count; returns the final state for comparison.
core::System bonded_block_in(const std::string& kernel, Precision precision) {
  const double r = 0.25e-3;
  core::Material m = test::elastic_material(0, 0, 0.4);
  m.youngs_modulus = 5e9;
  m.stiffness_ratio = 2.5;
  m.damping = 0.2;
  core::System s = test::make_system({m}, 0.2 * r);
  core::BondModel b;
  b.bond_modulus = 5e9;
  b.stiffness_ratio = 2.5;
  b.gap_tolerance = 0.01;
  b.tensile_strength = 4e6;
  b.cohesion = 8e6;
  b.yield_tension = 3e6;
  b.hardening = 0.5;
  b.ductility = 2e-3;
  s.materials.bond_models = {b};
  const int nx = 12, ny = 12, nz = 12;
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int iz = 0; iz < nz; ++iz)
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix) {
        // Jittered by 0.2 % of r (well inside the bond gap tolerance) so that no two bonds
        // carry the same load by symmetry: where the block breaks is then decided by the
        // mechanics, not by the last bit of a tie.
        const std::size_t k =
            s.particles.add(2 * r * ix + 2e-3 * r * u(rng), 2 * r * iy + 2e-3 * r * u(rng),
                            2 * r * iz + 2e-3 * r * u(rng), r, 2650, 0);
        if (iz == nz - 1) {
          s.particles.flags[k] |= core::k_prescribed_velocity;
          s.particles.vz[k] = 2.0;  // pulls the top layer off: tensile breaks below it
        }
        if (iz == 0) s.particles.flags[k] |= core::k_fixed;
      }
  core::install_bonds(s);
  s.kernel_request = kernel;
  s.precision = precision;
  s.force_block = 256;  // 1728 particles: seven force blocks
  s.prepare();
  s.dt = 0.2 * core::critical_time_step(s);
  return s;
}

core::System bonded_block(const std::string& kernel) {
  return bonded_block_in(kernel, Precision::f64);
}
core::System bonded_block_float(const std::string& kernel) {
  return bonded_block_in(kernel, Precision::f32);
}

core::System granular_pack_in(const std::string& kernel, Precision precision) {
  const double r = 0.25e-3;
  core::System s = test::make_system({test::elastic_material(2e5, 1.5e5, 0.5)}, 0.2 * r);
  s.domain.lo = {0, 0, 0};
  s.domain.hi = {14 * 2 * r, 14 * 2 * r, 1};
  s.domain.periodic_x = s.domain.periodic_y = true;
  core::Wall floor;
  floor.normal = {0, 0, 1};
  s.walls = {floor};
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int iz = 0; iz < 16; ++iz)
    for (int iy = 0; iy < 14; ++iy)
      for (int ix = 0; ix < 14; ++ix) {
        const std::size_t k = s.particles.add(
            (2 * ix + 1) * r + 0.05 * r * u(rng), (2 * iy + 1) * r + 0.05 * r * u(rng),
            (2 * iz + 1) * r * 0.995, r * (1 + 0.1 * u(rng)), 2650, 0);
        s.particles.vx[k] = 0.05 * u(rng);
      }
  s.gravity = {0, 0, -9.81};
  s.kernel_request = kernel;
  s.precision = precision;
  s.force_block = 256;  // 3136 particles: thirteen force blocks
  s.prepare();
  s.dt = 0.2 * core::critical_time_step(s);
  return s;
}
core::System granular_pack(const std::string& kernel) {
  return granular_pack_in(kernel, Precision::f64);
}
core::System granular_pack_float(const std::string& kernel) {
  return granular_pack_in(kernel, Precision::f32);
}

template <class Make>
core::System run_with_threads(Make make, const std::string& kernel, int threads, int steps) {
  tbb::task_arena arena(threads);
  core::System s;
  arena.execute([&] {
    s = make(kernel);
    for (int k = 0; k < steps; ++k) s.advance();
  });
  return s;
}

void expect_bitwise_equal(const core::System& a, const core::System& b, const std::string& what) {
  ASSERT_EQ(a.particles.size(), b.particles.size());
  auto same_raw = [](const auto& u, const auto& v) {
    // memcmp must not see the null data() of an empty column (no bonds in a granular pack).
    return u.size() == v.size() &&
           (u.empty() || std::memcmp(u.data(), v.data(), u.size() * sizeof(u[0])) == 0);
  };
  auto same = [&](const auto& u, const auto& v) {
    if constexpr (std::is_same_v<std::decay_t<decltype(u)>, core::StateColumn>)
      return u.single() == v.single() && same_raw(u.floats(), v.floats()) &&
             same_raw(u.doubles(), v.doubles());
    else
      return same_raw(u, v);
  };
  EXPECT_TRUE(same(a.particles.id, b.particles.id)) << what;
  EXPECT_TRUE(same(a.particles.x, b.particles.x)) << what;
  EXPECT_TRUE(same(a.particles.z, b.particles.z)) << what;
  EXPECT_TRUE(same(a.particles.vy, b.particles.vy)) << what;
  EXPECT_TRUE(same(a.particles.wx, b.particles.wx)) << what;
  for (auto c :
       {&core::PairList::fs_x, &core::PairList::fs_y, &core::PairList::fs_z, &core::PairList::u_p})
    EXPECT_TRUE(same(a.pairs.*c, b.pairs.*c)) << what;
  for (auto c : {&core::BondList::n_force, &core::BondList::s_x, &core::BondList::b_z,
                 &core::BondList::t_moment, &core::BondList::up_n, &core::BondList::up_acc})
    EXPECT_TRUE(same(a.bonds.*c, b.bonds.*c)) << what;
  EXPECT_EQ(a.bonds_broken, b.bonds_broken) << what;
  EXPECT_EQ(a.energy.friction, b.energy.friction) << what;
  EXPECT_EQ(a.energy.damping, b.energy.damping) << what;
}

TEST(Threads, OneTwoFourThreadsBitwiseEqualOnBondedBlockWithBreakage) {
  const core::System one = run_with_threads(bonded_block, "auto", 1, 300);
  ASSERT_GT(one.particles.size(), 4 * one.force_block) << "needs several force blocks";
  ASSERT_GT(one.bonds_broken, 0u) << "the test must break bonds";
  for (int threads : {2, 4})
    expect_bitwise_equal(one, run_with_threads(bonded_block, "auto", threads, 300),
                         std::to_string(threads) + " threads");
}

// The float kernels keep the contact history and the bond state in float (DESIGN §6), and
// their sums in double in the same fixed order: 1, 2 and 4 threads give the same bits too.
TEST(Threads, OneTwoFourThreadsBitwiseEqualInFloatWithFloatState) {
  for (auto make : {&bonded_block_float, &granular_pack_float}) {
    const core::System one = run_with_threads(make, "auto", 1, 300);
    ASSERT_GT(one.particles.size(), 4 * one.force_block) << "needs several force blocks";
    ASSERT_EQ(one.kernel_set.precision, Precision::f32);
    // The state is stored in float: the float columns hold it, the double ones are empty.
    EXPECT_TRUE(one.pairs.fs_x.single() && one.pairs.u_p.single());
    EXPECT_EQ(one.pairs.fs_x.floats().size(), one.pairs.size());
    EXPECT_TRUE(one.pairs.fs_x.doubles().empty());
    EXPECT_EQ(one.bonds.n_force.floats().size(), one.bonds.size());
    EXPECT_TRUE(one.bonds.n_force.doubles().empty() && one.bonds.b_z.doubles().empty());
    if (one.bonds.size() > 0) {
      EXPECT_GT(one.bonds_broken, 0u) << "the test must break bonds";
    }
    if (one.bonds.size() == 0) {
      EXPECT_GT(one.counters.sliding, 0u);
    }
    for (int threads : {2, 4})
      expect_bitwise_equal(one, run_with_threads(make, "auto", threads, 300),
                           std::to_string(threads) + " threads, float");
  }
}

TEST(Threads, OneTwoFourThreadsBitwiseEqualOnGranularPack) {
  const core::System one = run_with_threads(granular_pack, "auto", 1, 400);
  ASSERT_GT(one.particles.size(), 4 * one.force_block) << "needs several force blocks";
  ASSERT_GT(one.counters.sliding, 0u);
  for (int threads : {2, 4})
    expect_bitwise_equal(one, run_with_threads(granular_pack, "auto", threads, 400),
                         std::to_string(threads) + " threads");
}

// advance(steps) runs the end of one step and the start of the next in one pass: it must give
// the bits of as many advance() calls, energy account included, through rebuilds (granular
// pack), damping, prescribed velocities and bond breaks (bonded block).
TEST(Fused, ManyStepsPerCallGiveTheBitsOfOneByOne) {
  for (auto make : {&bonded_block, &granular_pack}) {
    core::System a = make("auto"), b = make("auto");
    for (int k = 0; k < 120; ++k) a.advance();
    for (int k = 0; k < 12; ++k) b.advance(10);
    expect_bitwise_equal(a, b, "advance(10) x 12 against advance() x 120");
    EXPECT_EQ(a.step, b.step);
    EXPECT_EQ(a.neighbors.rebuild_count(), b.neighbors.rebuild_count());
    EXPECT_EQ(a.energy.work_gravity, b.energy.work_gravity);
    EXPECT_EQ(a.energy.work_boundary, b.energy.work_boundary);
    EXPECT_EQ(a.energy.plastic, b.energy.plastic);
    EXPECT_EQ(std::memcmp(a.dfx.data(), b.dfx.data(), a.dfx.size() * sizeof(double)), 0);
  }
}

TEST(Trajectory, SimdAndScalarAgreeOverThousandStepsOfABondedBlock) {
  for (Isa isa : compiled_isas()) {
    if (isa == Isa::scalar) continue;
    core::System a = bonded_block("scalar"), b = bonded_block(isa_name(isa));
    for (int k = 0; k < 1000; ++k) {
      a.advance();
      b.advance();
    }
    // AVX2 does the scalar's operations and coincides; AVX-512's refined quotients and roots
    // differ by ~2 ulp per operation (measured 3e-17 m). Bound: 1e-12 of the block size, the
    // issue's double budget, far above rounding and far below any wrong force.
    double worst = 0;
    ASSERT_EQ(a.particles.size(), b.particles.size());
    for (std::size_t k = 0; k < a.particles.size(); ++k)
      worst = std::max({worst, std::abs(a.particles.x[k] - b.particles.x[k]),
                        std::abs(a.particles.z[k] - b.particles.z[k])});
    std::printf(
        "[measured] %s vs scalar, 1000 steps bonded block: max position difference %.3e m\n",
        isa_name(isa), worst);
    EXPECT_LE(worst, 1e-12 * 6e-3);
    EXPECT_EQ(a.bonds_broken, b.bonds_broken);
    EXPECT_GT(a.bonds_broken, 0u);
  }
}

TEST(Dispatch, ProfilesSelectTheirFeatureSets) {
  struct Expect {
    const char* file;
    bool friction, contact_plasticity, bond_plasticity, periodic;
  };
  // What each shipped profile is made of (see the files): the dispatcher must not pay for
  // more, and must not drop what the scene needs.
  const Expect expect[] = {
      {"impact.toml", false, false, false, false},
      {"packing.toml", true, false, false, true},
      {"bonded_block.toml", true, true, false, false},
      {"default.toml", true, false, false, false},
  };
  for (const auto& e : expect) {
    const auto path = std::filesystem::path(FRACDEM_SOURCE_DIR) / "profiles" / e.file;
    if (!std::filesystem::exists(path)) {
      ADD_FAILURE() << "missing profile " << path;
      continue;
    }
    core::System s;
    core::build_system(core::read_case_file(path), s);
    const SceneFeatures f = core::scene_features(s);
    EXPECT_EQ(f.friction, e.friction) << e.file;
    EXPECT_EQ(f.contact_plasticity, e.contact_plasticity) << e.file;
    EXPECT_EQ(f.bond_plasticity, e.bond_plasticity) << e.file;
    EXPECT_EQ(f.periodic, e.periodic) << e.file;
    EXPECT_EQ(s.kernel_set.features.friction, e.friction) << e.file;
    EXPECT_NE(s.kernel_set.name.find(feature_name(f)), std::string::npos) << s.kernel_set.name;
  }
}

}  // namespace
