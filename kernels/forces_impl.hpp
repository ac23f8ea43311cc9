// The kernel loops, written once around the force laws (STYLE.md 2) and instantiated per
// instruction set: B = double / float gives the scalar reference, B = xsimd::batch<Real, Arch>
// the SIMD variant. Each block call handles items [begin, end): gather W items into aligned
// lane buffers (positions differenced in double, then converted to Real), run the law on
// batches, add the valid lanes' forces and moments to the particles through a ForceSink
// (views.hpp) and store the updated per-item state. The tail repeats the last item in the
// unused lanes and masks them out of sums, stores and statistics, so any count works. A block
// writes only the particles it owns and its own deferred list, so blocks may run on any thread
// in any order; no per-item force is stored.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <numbers>
#include <type_traits>

#include "kernels/bond_law.hpp"
#include "kernels/contact_law.hpp"
#include "kernels/end_rows.hpp"
#include "kernels/fast_io.hpp"
#include "kernels/lanes.hpp"
#include "kernels/views.hpp"

namespace fracdem::kernels {
inline namespace FRACDEM_ISA {

// Series spring k_i k_j / (k_i + k_j); zero when both are zero (no shear spring).
template <class T>
FRACDEM_INLINE T series_spring(const T& a, const T& b) {
  const T sum = a + b;
  return select(sum > T(0), divide(a * b, sum), T(0));
}

template <class T>
FRACDEM_INLINE BondParams<T> make_bond_params(const T& kn_bar, const T& ks_bar, const T& modulus,
                                              const T& ratio, const T& rbar, const T& ri,
                                              const T& rj) {
  BondParams<T> bp;
  const T pi(std::numbers::pi);
  const Mask<T> by_modulus = modulus > T(0);
  const T per_length = divide(modulus, ri + rj);
  const T knb = select(by_modulus, per_length, kn_bar);
  const T ksb = select(by_modulus, divide(per_length, ratio), ks_bar);
  bp.rbar = rbar;
  bp.area = pi * rbar * rbar;
  bp.inertia = T(0.25) * pi * rbar * rbar * rbar * rbar;
  bp.polar = T(2) * bp.inertia;
  // Multiplications by these replace five divisions per bond and step in the break test.
  bp.inv_area = recip(bp.area);
  bp.bend_factor = divide(T(4) * bp.inv_area, rbar);
  bp.kn_a = knb * bp.area;
  bp.ks_a = ksb * bp.area;
  bp.ks_j = ksb * bp.polar;
  bp.kn_i = knb * bp.inertia;
  return bp;
}

template <class T>
FRACDEM_INLINE void set_bond_strengths(BondParams<T>& bp, const T& sigma_c, const T& cohesion,
                                       const T& tan_phi, const T& beta, const T& yield_t,
                                       const T& yield_c, const T& yield_s, const T& hardening,
                                       const T& ductility, const T& ri, const T& rj) {
  bp.sigma_c = sigma_c;
  bp.cohesion = cohesion;
  bp.tan_phi = tan_phi;
  bp.beta = beta;
  bp.yield_t = yield_t * bp.area;
  bp.yield_c = yield_c * bp.area;
  bp.yield_s = yield_s * bp.area;
  const T ratio = divide(hardening, T(1) - hardening);
  bp.h_n = ratio * bp.kn_a;
  bp.h_s = ratio * bp.ks_a;
  bp.ductility_length = ductility * (ri + rj);
}

// Full batches of any SIMD type take the fast path of fast_io.hpp; the scalar twin and the
// tails go through the lane buffers.
template <class B>
inline constexpr bool k_fast_path = Lanes<B>::W > 1;

// Per-lane values of a small table (per material or per model) selected by a per-item index.
template <class B, class Key>
FRACDEM_INLINE B lookup(cspan table, const Key& key) {
  using Real = typename Lanes<B>::Real;
  alignas(64) Real buf[Lanes<B>::W];
  for (std::size_t l = 0; l < Lanes<B>::W; ++l) buf[l] = static_cast<Real>(table[key(l)]);
  return Lanes<B>::load(buf);
}

// Gathers the geometry of items (x_j + image - x_i, radii) and, with `velocities`, the
// velocities of both ends into a law input: shared by the contact and bond fast paths. Near:
// the i ends load through the batch's SortedEnds (FastIo::near_ok).
template <bool Periodic, bool Near = false, class IO, class Input>
FRACDEM_INLINE void gather_kinematics(const IO& io, const ParticleView& p,
                                      std::span<const std::int8_t> sx,
                                      std::span<const std::int8_t> sy, double lx, double ly,
                                      bool velocities, Input& in) {
  if constexpr (Periodic)
    in.dx = {io.template diff<Near>(p.x, sx, lx), io.template diff<Near>(p.y, sy, ly),
             io.template diff<Near>(p.z)};
  else
    in.dx = {io.template diff<Near>(p.x), io.template diff<Near>(p.y), io.template diff<Near>(p.z)};
  in.ri = io.template pi<Near>(p.radius);
  in.rj = io.pj(p.radius);
  if (!velocities) return;
  in.vi = {io.template pi<Near>(p.vx), io.template pi<Near>(p.vy), io.template pi<Near>(p.vz)};
  in.vj = {io.pj(p.vx), io.pj(p.vy), io.pj(p.vz)};
  in.wi = {io.template pi<Near>(p.wx), io.template pi<Near>(p.wy), io.template pi<Near>(p.wz)};
  in.wj = {io.pj(p.wx), io.pj(p.wy), io.pj(p.wz)};
}

// Writes one batch of results to per-item columns at [k0, k0 + n): vector stores for a full
// batch on the fast path, lane copies for the scalar twin and the tail.
template <class B>
struct ItemWriter {
  using Real = typename Lanes<B>::Real;
  std::size_t k0, n;
  bool fast;
  void operator()(const B& v, const StateSpan& col) const {
    if constexpr (k_fast_path<B>) {
      if (fast) return FastIo<B>::store_at(v, col, k0);
    }
    alignas(64) Real buf[Lanes<B>::W];
    Lanes<B>::store(v, buf);
    for (std::size_t l = 0; l < n; ++l) col.as<Real>()[k0 + l] = buf[l];
  }
  // A 0/1 (or small code) batch into a byte column; returns how many lanes are non-zero.
  std::size_t flags(const B& v, std::span<std::uint8_t> col) const {
    alignas(64) Real buf[Lanes<B>::W];
    Lanes<B>::store(v, buf);
    std::size_t set = 0;
    for (std::size_t l = 0; l < n; ++l) {
      col[k0 + l] = static_cast<std::uint8_t>(buf[l]);
      set += buf[l] != Real(0);
    }
    return set;
  }
};

// Adds one batch of item results to the particles (DESIGN §6), lane by lane in item order:
// i receives -f and its moment, then j receives f and its moment, widened to double. The
// scalar twin (W == 1) adds straight into the particle columns. The SIMD kernels add into the
// block's own copy of its particles' sums, a row of 8 doubles a particle (block_rows,
// end_rows.hpp: one 8-wide add per end instead of six scalar ones), copied in from the columns
// when the Scatter starts and back when it finishes (finish()). The row of the owned particle
// the i-ends run over (the pair list is sorted by i) is held in registers while consecutive
// items add to it: a one-entry write-back cache, loaded when an i-end (or self end) moves to a
// particle and stored back when the next one moves on; every add to that particle in between,
// a j-end's included, goes to the cache. Unowned ends go to the deferred list in item order.
// Each particle therefore receives the same additions in the same order as the scalar twin's,
// and the sums are the same to the bit.
template <class B>
struct Scatter {
  static constexpr std::size_t W = Lanes<B>::W;
  static constexpr std::size_t k_none = ~std::size_t{0};
  const ForceSink& out;
  std::span<const std::uint32_t> i, j;
  std::size_t held = k_none;  // the particle whose row `acc` holds
  alignas(64) double acc[8] = {};
  double* rows = nullptr;  // the owned particles' sums (SIMD only)

  Scatter(const ForceSink& o, std::span<const std::uint32_t> ii, std::span<const std::uint32_t> jj)
      : out(o), i(ii), j(jj) {
    if constexpr (W > 1) {
      rows = block_rows(out.own_end - out.own_begin);
      copy_columns(true);
    }
  }
  // Stores the held row and the owned sums back into the columns (SIMD); call once, after the
  // last batch.
  void finish() {
    if constexpr (W > 1) {
      release();
      copy_columns(false);
    }
  }
  // Items [k0, k0 + n) of the batch: force f on j, moments mi on i and mj on j. The scalar
  // twin's call is inlined, so its one lane stays in registers (callgrind: 12 % fewer
  // instructions in the scalar contact pass, same order of sums); the SIMD kernels keep it a
  // call, as the compiler chose before.
  FRACDEM_INLINE void operator()(std::size_t k0, std::size_t n, const Vec3<B>& f, const Vec3<B>& mi,
                                 const Vec3<B>& mj) requires(W == 1) {
    (void)n;  // one lane: n is 1
    const double v[9] = {f.x, f.y, f.z, mi.x, mi.y, mi.z, mj.x, mj.y, mj.z};
    if (!out.self_side.empty()) {
      if (out.self_side[k0])
        add_column(j[k0], 1.0, v, 6);
      else
        add_column(i[k0], -1.0, v, 3);
      return;
    }
    add_column(i[k0], -1.0, v, 3);
    add_column(j[k0], 1.0, v, 6);
  }
  [[gnu::noinline]] void operator()(std::size_t k0, std::size_t n, const Vec3<B>& f,
                                    const Vec3<B>& mi, const Vec3<B>& mj) requires(W > 1) {
    alignas(64) double ri[8 * W], rj[8 * W];
    end_rows(f, mi, mj, ri, rj);
    // The cache and the block bounds in locals for the batch: through `this` the compiler
    // reloads them after every store to a row.
    const std::size_t ob = out.own_begin, on = out.own_end - out.own_begin;
    double* const rw = rows;
    std::size_t h = held;
    alignas(64) double a[8];
    std::copy_n(acc, 8, a);
    // r = {f, m, 0, 0} of one end (m = 0 without torques: the moment slots are then never
    // copied back). `hold`: an i-end (self end), whose particle the cache takes over.
    const auto add = [&](std::uint32_t q, const double* r, bool hold)
        __attribute__((always_inline)) {
      if (q == h) return add_row_to<B>(a, a, r);
      const std::size_t rq = q - ob;  // unsigned: at least `on` when q is not owned
      if (rq >= on) return defer(q, r[0], r[1], r[2], r[3], r[4], r[5]);
      double* s = rw + 8 * rq;
      if (hold) {
        if (h != k_none) std::copy_n(a, 8, rw + 8 * (h - ob));
        h = q;
        return add_row_to<B>(a, s, r);
      }
      add_row_to<B>(s, s, r);
    };
    if (!out.self_side.empty()) {
      for (std::size_t l = 0; l < n; ++l) {
        if (out.self_side[k0 + l])
          add(j[k0 + l], rj + 8 * l, true);
        else
          add(i[k0 + l], ri + 8 * l, true);
      }
    } else {
      for (std::size_t l = 0; l < n; ++l) {
        add(i[k0 + l], ri + 8 * l, true);
        add(j[k0 + l], rj + 8 * l, false);
      }
    }
    held = h;
    std::copy_n(a, 8, acc);
  }

 private:
  bool owned(std::size_t q) const { return q >= out.own_begin && q < out.own_end; }
  void defer(std::uint32_t q, double f0, double f1, double f2, double m0, double m1, double m2) {
    out.deferred->push(q, f0, f1, f2, m0, m1, m2);
  }
  // The scalar twin: v = {f, mi, mj}, the moment at offset t; without torques no moment.
  FRACDEM_INLINE void add_column(std::uint32_t q, double sign, const double (&v)[9], int t) {
    const bool m = out.torques;
    const double e[6] = {sign * v[0],    sign * v[1],        sign * v[2],
                         m ? v[t] : 0.0, m ? v[t + 1] : 0.0, m ? v[t + 2] : 0.0};
    if (!owned(q)) return defer(q, e[0], e[1], e[2], e[3], e[4], e[5]);
    out.f.add(q, e, m);
  }
  void release() {
    if (held == k_none) return;
    std::copy_n(acc, 8, rows + 8 * (held - out.own_begin));
    held = k_none;
  }
  // Columns to rows (in) or back (out) for the owned particles; moments only with torques.
  // Starting from zero sums (the step's first list), the rows are zeroed instead of read. On
  // AVX-512 eight particles at a time through the 8 x 8 transpose, the rest lane by lane.
  void copy_columns(bool in) {
    const mspan col[6] = {out.f.fx, out.f.fy, out.f.fz, out.f.tx, out.f.ty, out.f.tz};
    const int nc = out.torques ? 6 : 3;
    const std::size_t n = out.own_end - out.own_begin, b = out.own_begin;
    if (in && out.zeroed) {
      std::fill_n(rows, 8 * n, 0.0);
      return;
    }
    std::size_t q0 = 0;
    if constexpr (DoubleHalves<B>::k_avx512) {
      for (; q0 + 8 <= n; q0 += 8) {
        __m512d r[8], o[8];
        if (in) {
          for (int c = 0; c < 8; ++c)
            r[c] = c < nc ? _mm512_loadu_pd(col[c].data() + b + q0) : _mm512_setzero_pd();
          transpose8(r, o);
          for (int l = 0; l < 8; ++l) _mm512_store_pd(rows + 8 * (q0 + l), o[l]);
        } else {
          for (int l = 0; l < 8; ++l) r[l] = _mm512_load_pd(rows + 8 * (q0 + l));
          transpose8(r, o);
          for (int c = 0; c < nc; ++c) _mm512_storeu_pd(col[c].data() + b + q0, o[c]);
        }
      }
    }
    for (int c = 0; c < nc; ++c) {
      double* a = col[c].data() + b;
      if (in)
        for (std::size_t q = q0; q < n; ++q) rows[8 * q + c] = a[q];
      else
        for (std::size_t q = q0; q < n; ++q) a[q] = rows[8 * q + c];
    }
  }
};

// Software prefetch (issue 12): the lines of the particle columns that the items
// k_prefetch_ahead on will gather at their ends j, one prefetch per item and column, issued
// while this batch computes. The pair ends are Morton-ordered neighbours, so j jumps between
// the few layers of the curve around i, which the hardware prefetcher does not follow (perf:
// the kernel waited on its gathers); i advances through its columns sequentially and is
// streamed by the hardware. Measured on the 97k and 2M scenes (AVX-512, Zen 5, README Step 8):
// 16 to 256 items ahead all within noise of each other, none ahead 20-45 % slower; 32 items
// keep the fetched lines (320 for ten columns) inside L1. Prefetching the i-ends, the force
// columns (in cache: the block zeroed them) or the per-item state measured slower or equal.
// The scalar twin prefetches the same way: 1.04-1.14x (granular) and 1.01-1.05x (bonded) on
// its step, side by side (2026-12-25; on 2026-12-24 it had gone without, measured together with
// the register cache it does not use).
inline constexpr std::size_t k_prefetch_ahead = 32;

template <std::size_t N>
struct LineFetch {
  const double* col[N];
  // Prefetches, for the batch of W items at k0, the lines of the W items k_prefetch_ahead
  // places on (in whole batches) at their ends j, and returns those ends; nullptr where
  // nothing is fetched (the list's last batches).
  template <std::size_t W>
  FRACDEM_INLINE const std::uint32_t* ahead(std::span<const std::uint32_t> j,
                                            std::size_t k0) const {
    constexpr std::size_t skip = (k_prefetch_ahead + W - 1) / W * W;
    if (k0 + skip + W > j.size()) return nullptr;
    const std::uint32_t* jn = j.data() + k0 + skip;
    for (std::size_t l = 0; l < W; ++l)
      for (std::size_t c = 0; c < N; ++c) __builtin_prefetch(col[c] + jn[l]);
    return jn;
  }
};

// What a contact with friction, or a bond, gathers at j: position, radius, velocity, spin.
inline LineFetch<10> kinematic_lines(const ParticleView& p) {
  return {{p.x.data(), p.y.data(), p.z.data(), p.radius.data(), p.vx.data(), p.vy.data(),
           p.vz.data(), p.wx.data(), p.wy.data(), p.wz.data()}};
}

// Sum over the lanes of a per-lane accumulator.
template <class B>
inline double lane_sum(const B& v) {
  alignas(64) typename Lanes<B>::Real buf[Lanes<B>::W];
  Lanes<B>::store(v, buf);
  double s = 0;
  for (std::size_t l = 0; l < Lanes<B>::W; ++l) s += buf[l];
  return s;
}

// Without friction (plasticity) the law gives F_s = 0 (U_p = 0), the value the columns
// already hold (System::select_kernels clears them): nothing to store.
template <ContactFeatures F, class B>
FRACDEM_INLINE void store_history(const ItemWriter<B>& put, const ContactHistory<B>& h,
                                  const PairView& pr) {
  if constexpr (F.friction) {
    put(h.fs.x, pr.fs_x);
    put(h.fs.y, pr.fs_y);
    put(h.fs.z, pr.fs_z);
  }
  if constexpr (F.plasticity) put(h.up, pr.u_p);
  put.flags(h.active, pr.active);
}

// Per-lane sums of a kernel's contact statistics (ContactStats), the valid lanes only.
template <class B>
struct ContactSums {
  B slip = B(0), plastic = B(0), touching = B(0), sliding = B(0), force_sum = B(0);
  FRACDEM_INLINE void add(const B& valid, const ContactOutput<B>& r) {
    slip = slip + valid * r.slip_work;
    plastic = plastic + valid * r.plastic_work;
    touching = touching + valid * r.loaded;
    sliding = sliding + valid * r.slipped;
    force_sum = force_sum + valid * r.loaded * root(norm2(r.f));
  }
  ContactStats stats() const {
    ContactStats s;
    s.slip_work = lane_sum(slip);
    s.plastic_work = lane_sum(plastic);
    s.force_sum = lane_sum(force_sum);
    s.in_contact = static_cast<std::size_t>(lane_sum(touching) + 0.5);
    s.sliding = static_cast<std::size_t>(lane_sum(sliding) + 0.5);
    return s;
  }
};

template <class B, ContactFeatures F, bool Periodic>
ContactStats contact_block(const ParticleView& p, const PairView& pr, const ForceSink& out,
                           const ContactTables& t, double lx, double ly, double dt,
                           std::size_t begin, std::size_t end) {
  using L = Lanes<B>;
  using Real = typename L::Real;
  constexpr std::size_t W = L::W;
  // clang-format off
  enum : int {
    DX, DY, DZ, RI, RJ, KI, KJ, SI, SJ, MU, SY, ETA, VIX, VIY, VIZ, VJX, VJY, VJZ, WIX, WIY, WIZ,
    WJX, WJY, WJZ, FSX, FSY, FSZ, UP, ACT, VALID, N_IN
  };
  // clang-format on
  alignas(64) Real in_buf[N_IN][W];
  const std::size_t nm = t.n_mat;
  ContactSums<B> sums;
  Scatter<B> scatter{out, pr.i, pr.j};
  const B dtb(static_cast<Real>(dt)), pi(static_cast<Real>(std::numbers::pi));
  const B zero(0), one(1);
  const Vec3<B> zero3{zero, zero, zero};
  const auto fetch = [&] {
    if constexpr (F.friction)
      return kinematic_lines(p);
    else
      return LineFetch<4>{{p.x.data(), p.y.data(), p.z.data(), p.radius.data()}};
  }();
  for (std::size_t k0 = begin; k0 < end; k0 += W) {
    const std::size_t nl = std::min(W, end - k0);
    if (const std::uint32_t* jn = fetch.template ahead<W>(pr.j, k0); jn && nm > 1)
      for (std::size_t l = 0; l < W; ++l) __builtin_prefetch(p.material.data() + jn[l]);
    ContactInput<B> in;
    ContactHistory<B> old;
    B valid = one;
    // Material-pair constants: stiffness of i and j, and what the features need.
    B ki, kj, si = zero, sj = zero, mu = zero, sy = zero, eta = zero;
    old.up = zero;
    old.fs = zero3;
    old.active = zero;
    in.vi = in.vj = in.wi = in.wj = zero3;
    bool fast = false;
    if constexpr (k_fast_path<B>) {
      // A full batch takes the fast path. On AVX-512 a batch whose i ends lie close together
      // (FastIo::near_ok: nearly every batch of the list sorted by i) loads them without
      // gathers. In double the other full batches take the lane path, which gives the same
      // bits (ForceBlocks.RegisterSumsAddEveryEndInItemOrder): a branch between near and
      // gathered loads inside the fast path measured as fast, but changed which products the
      // AVX-512 unit contracts into FMAs after it, and with them the results' last bits. In
      // float the lane path rounds the stiffnesses otherwise (in double, then to float), so
      // there the fast path branches. SortedList.ContactKernelsMatchScalar runs both kinds of
      // batch in every precision.
      using IO = FastIo<B, /*SortedI=*/true>;  // the pair list is sorted by i
      constexpr bool far_by_lanes = IO::k_near && std::is_same_v<Real, double>;
      if (nl == W) {
        const IO io(pr.i, pr.j, k0);
        const bool near = IO::k_near && io.near_ok(p.x.size());
        fast = near || !far_by_lanes;
        if (fast) {
          if (near)
            gather_kinematics<Periodic, IO::k_near>(io, p, pr.sx, pr.sy, lx, ly, F.friction, in);
          else
            gather_kinematics<Periodic>(io, p, pr.sx, pr.sy, lx, ly, F.friction, in);
          auto mat_i = [&](std::size_t l) { return p.material[pr.i[k0 + l]]; };
          auto mat_j = [&](std::size_t l) { return p.material[pr.j[k0 + l]]; };
          auto mat_ij = [&](std::size_t l) { return mat_i(l) * nm + mat_j(l); };
          if (nm == 1) {
            ki = B(Real(t.kn_const[0])) + B(Real(t.kn_per_r[0])) * in.ri;
            kj = B(Real(t.kn_const[0])) + B(Real(t.kn_per_r[0])) * in.rj;
          } else {
            ki = lookup<B>(t.kn_const, mat_i) + lookup<B>(t.kn_per_r, mat_i) * in.ri;
            kj = lookup<B>(t.kn_const, mat_j) + lookup<B>(t.kn_per_r, mat_j) * in.rj;
          }
          if constexpr (F.plasticity) {
            sy = nm == 1 ? B(Real(t.yield_stress[0])) : lookup<B>(t.yield_stress, mat_ij);
            eta = nm == 1 ? B(Real(t.hardening[0])) : lookup<B>(t.hardening, mat_ij);
            old.up = io.item(pr.u_p);
          }
          if constexpr (F.friction) {
            if (nm == 1) {
              si = B(Real(t.ks_const[0])) + B(Real(t.ks_per_r[0])) * in.ri;
              sj = B(Real(t.ks_const[0])) + B(Real(t.ks_per_r[0])) * in.rj;
              mu = B(Real(t.friction[0]));
            } else {
              si = lookup<B>(t.ks_const, mat_i) + lookup<B>(t.ks_per_r, mat_i) * in.ri;
              sj = lookup<B>(t.ks_const, mat_j) + lookup<B>(t.ks_per_r, mat_j) * in.rj;
              mu = lookup<B>(t.friction, mat_ij);
            }
            old.fs = {io.item(pr.fs_x), io.item(pr.fs_y), io.item(pr.fs_z)};
            old.active = io.flag(pr.active);
          }
        }
      }
    }
    if (!fast) {
      bool apart = false;
      for (std::size_t l = 0; l < W; ++l) {
        const std::size_t k = k0 + (l < nl ? l : nl - 1);
        const std::uint32_t i = pr.i[k], j = pr.j[k];
        double dx = p.x[j] - p.x[i], dy = p.y[j] - p.y[i];
        if constexpr (Periodic) {
          dx += pr.sx[k] * lx;
          dy += pr.sy[k] * ly;
        }
        in_buf[DX][l] = static_cast<Real>(dx);
        in_buf[DY][l] = static_cast<Real>(dy);
        in_buf[DZ][l] = static_cast<Real>(p.z[j] - p.z[i]);
        const double ri = p.radius[i], rj = p.radius[j];
        if constexpr (W == 1) {
          // The scalar twin skips the law for a pair clearly apart without history (below),
          // before it loads what only the law needs.
          ContactInput<B> g;
          g.dx = {in_buf[DX][0], in_buf[DY][0], in_buf[DZ][0]};
          g.ri = static_cast<Real>(ri);
          g.rj = static_cast<Real>(rj);
          ContactHistory<B> h;
          h.active = pr.active[k] ? Real(1) : Real(0);
          if ((apart = contact_is_apart(g, h))) break;
        }
        // One material: index 0 without loading the material column, a line per end that the
        // prefetch does not fetch (perf: the scalar twin stalled on the j end's).
        const std::uint32_t mi = nm == 1 ? 0 : p.material[i], mj = nm == 1 ? 0 : p.material[j];
        in_buf[RI][l] = static_cast<Real>(ri);
        in_buf[RJ][l] = static_cast<Real>(rj);
        in_buf[KI][l] = static_cast<Real>(t.kn_const[mi] + t.kn_per_r[mi] * ri);
        in_buf[KJ][l] = static_cast<Real>(t.kn_const[mj] + t.kn_per_r[mj] * rj);
        in_buf[VALID][l] = l < nl ? Real(1) : Real(0);
        if constexpr (F.plasticity) {
          in_buf[SY][l] = static_cast<Real>(t.yield_stress[mi * nm + mj]);
          in_buf[ETA][l] = static_cast<Real>(t.hardening[mi * nm + mj]);
          in_buf[UP][l] = pr.u_p.at<Real>(k);
        }
        if constexpr (F.friction) {
          in_buf[SI][l] = static_cast<Real>(t.ks_const[mi] + t.ks_per_r[mi] * ri);
          in_buf[SJ][l] = static_cast<Real>(t.ks_const[mj] + t.ks_per_r[mj] * rj);
          in_buf[MU][l] = static_cast<Real>(t.friction[mi * nm + mj]);
          in_buf[VIX][l] = static_cast<Real>(p.vx[i]);
          in_buf[VIY][l] = static_cast<Real>(p.vy[i]);
          in_buf[VIZ][l] = static_cast<Real>(p.vz[i]);
          in_buf[VJX][l] = static_cast<Real>(p.vx[j]);
          in_buf[VJY][l] = static_cast<Real>(p.vy[j]);
          in_buf[VJZ][l] = static_cast<Real>(p.vz[j]);
          in_buf[WIX][l] = static_cast<Real>(p.wx[i]);
          in_buf[WIY][l] = static_cast<Real>(p.wy[i]);
          in_buf[WIZ][l] = static_cast<Real>(p.wz[i]);
          in_buf[WJX][l] = static_cast<Real>(p.wx[j]);
          in_buf[WJY][l] = static_cast<Real>(p.wy[j]);
          in_buf[WJZ][l] = static_cast<Real>(p.wz[j]);
          in_buf[FSX][l] = pr.fs_x.at<Real>(k);
          in_buf[FSY][l] = pr.fs_y.at<Real>(k);
          in_buf[FSZ][l] = pr.fs_z.at<Real>(k);
          in_buf[ACT][l] = pr.active[k] ? Real(1) : Real(0);
        }
      }
      if (apart) {
        // The law's result for it is zeros, which leave the sums as they are and only clear
        // the pair's history.
        store_history<F>(ItemWriter<B>{k0, nl, fast}, contact_apart<B>().hist, pr);
        continue;
      }
      auto ld = [&](int f) { return L::load(in_buf[f]); };
      in.dx = {ld(DX), ld(DY), ld(DZ)};
      in.ri = ld(RI);
      in.rj = ld(RJ);
      ki = ld(KI);
      kj = ld(KJ);
      valid = ld(VALID);
      if constexpr (F.plasticity) {
        sy = ld(SY);
        eta = ld(ETA);
        old.up = ld(UP);
      }
      if constexpr (F.friction) {
        si = ld(SI);
        sj = ld(SJ);
        mu = ld(MU);
        in.vi = {ld(VIX), ld(VIY), ld(VIZ)};
        in.vj = {ld(VJX), ld(VJY), ld(VJZ)};
        in.wi = {ld(WIX), ld(WIY), ld(WIZ)};
        in.wj = {ld(WJX), ld(WJY), ld(WJZ)};
        old.fs = {ld(FSX), ld(FSY), ld(FSZ)};
        old.active = ld(ACT);
      }
    }
    in.kn = series_spring(ki, kj);
    in.dt = dtb;
    in.fy = zero;
    in.h = zero;
    if constexpr (F.plasticity) {
      const B rmin = select(in.ri < in.rj, in.ri, in.rj);
      in.fy = sy * pi * rmin * rmin;
      in.h = divide(eta * in.kn, one - eta);
    }
    in.ks = zero;
    in.mu = zero;
    if constexpr (F.friction) {
      in.ks = series_spring(si, sj);
      in.mu = mu;
    }
    const ContactOutput<B> r = contact_law<F>(in, old);
    sums.add(valid, r);
    scatter(k0, nl, r.f, r.ti, r.tj);  // frictionless: the sink adds no moments
    store_history<F>(ItemWriter<B>{k0, nl, fast}, r.hist, pr);
  }
  scatter.finish();
  if constexpr (k_fast_path<B>) _mm_sfence();  // the streamed stores are visible to all
  return sums.stats();
}

// The contact law's constants of a batch of pairs from their radii (in.ri, in.rj) and their
// ends' materials (mat_i(l), mat_j(l) per lane): series normal stiffness, and with the features
// the yield force and hardening (plasticity), series shear stiffness and friction. Computed in
// the batch's number type, lane path and fast path alike.
template <ContactFeatures F, class B, class MatI, class MatJ>
FRACDEM_INLINE void set_contact_constants(const ContactTables& t, MatI mat_i, MatJ mat_j,
                                          ContactInput<B>& in) {
  using Real = typename Lanes<B>::Real;
  const std::size_t nm = t.n_mat;
  const B zero(0), one(1);
  const auto first = [](cspan c) { return B(static_cast<Real>(c[0])); };
  const auto mat_ij = [&](std::size_t l) { return mat_i(l) * nm + mat_j(l); };
  const auto per_i = [&](cspan c) { return nm == 1 ? first(c) : lookup<B>(c, mat_i); };
  const auto per_j = [&](cspan c) { return nm == 1 ? first(c) : lookup<B>(c, mat_j); };
  const auto per_pair = [&](cspan c) { return nm == 1 ? first(c) : lookup<B>(c, mat_ij); };
  in.kn = series_spring(per_i(t.kn_const) + per_i(t.kn_per_r) * in.ri,
                        per_j(t.kn_const) + per_j(t.kn_per_r) * in.rj);
  in.fy = zero;
  in.h = zero;
  if constexpr (F.plasticity) {
    const B rmin = select(in.ri < in.rj, in.ri, in.rj);
    in.fy = per_pair(t.yield_stress) * B(static_cast<Real>(std::numbers::pi)) * rmin * rmin;
    const B eta = per_pair(t.hardening);
    in.h = divide(eta * in.kn, one - eta);
  }
  in.ks = zero;
  in.mu = zero;
  if constexpr (F.friction) {
    in.ks = series_spring(per_i(t.ks_const) + per_i(t.ks_per_r) * in.ri,
                          per_j(t.ks_const) + per_j(t.ks_per_r) * in.rj);
    in.mu = per_pair(t.friction);
  }
}

// Bond k's kernel also runs the contact law of its pair, item k of `pc` (the pair list's bonded
// section, PairList::carried): on the kinematics it has gathered for the bond, with the
// contact features C, its force and moments added to the bond's before the one scatter, its
// history stored like the bond state and its statistics in BondStats::contact. A breaking
// bond's contact acts as every step. The contact pass runs over the unbonded pairs only.
template <class B, BondFeatures F, ContactFeatures C, bool Periodic>
BondStats bond_block(const ParticleView& p, const BondView& b, const PairView& pc,
                     const ForceSink& out, const BondTables& t, const ContactTables& ct, double lx,
                     double ly, double dt, std::size_t begin, std::size_t end) {
  using L = Lanes<B>;
  using Real = typename L::Real;
  constexpr std::size_t W = L::W;
  // clang-format off
  enum : int {
    DX, DY, DZ, RI, RJ, RBAR, VIX, VIY, VIZ, VJX, VJY, VJZ, WIX, WIY, WIZ, WJX, WJY, WJZ, N, SX,
    SY, SZ, T, BX, BY, BZ, UPN, UPS, UPA, VALID, FSX, FSY, FSZ, UPC, ACT, N_IN
  };
  // clang-format on
  // clang-format off
  enum : int {
    KNB, KSB, MOD, RATIO, SIGC, COH, TANPHI, BETA, YT, YC, YS, HARD, DUCT, N_MODEL
  };
  // clang-format on
  alignas(64) Real in_buf[N_IN][W];
  const cspan model_col[N_MODEL] = {t.kn_bar,   t.ks_bar,    t.modulus,  t.ratio,   t.sigma_c,
                                    t.cohesion, t.tan_phi,   t.beta,     t.yield_t, t.yield_c,
                                    t.yield_s,  t.hardening, t.ductility};
  const bool one_model = t.kn_bar.size() == 1;
  B plastic(0), force_sum(0);
  ContactSums<B> contact_sums;  // the carried contacts'
  std::size_t broken = 0;
  Scatter<B> scatter{out, b.i, b.j};
  const B dtb(static_cast<Real>(dt)), zero(0), one(1);
  const B inf(std::numeric_limits<Real>::infinity());
  const LineFetch<10> fetch = kinematic_lines(p);
  for (std::size_t k0 = begin; k0 < end; k0 += W) {
    const std::size_t nl = std::min(W, end - k0);
    fetch.template ahead<W>(b.j, k0);
    BondInput<B> in;
    BondState<B> old;
    B rbar, valid = one;
    B mc[N_MODEL];
    old.up_n = old.up_s = old.up_acc = zero;
    ContactHistory<B> old_c;  // the pair's contact history, as contact_block loads it
    old_c.fs = {zero, zero, zero};
    old_c.up = zero;
    old_c.active = zero;
    bool fast = false;
    if constexpr (k_fast_path<B>) fast = nl == W;
    if constexpr (k_fast_path<B>) {
      if (fast) {
        const FastIo<B> io(b.i, b.j, k0);
        gather_kinematics<Periodic>(io, p, b.sx, b.sy, lx, ly, true, in);
        auto col = [&](const StateSpan& c) { return io.item(c); };
        rbar = io.item(b.rbar);
        old.n = col(b.n_force);
        old.s = {col(b.s_x), col(b.s_y), col(b.s_z)};
        old.t = col(b.t_moment);
        old.b = {col(b.b_x), col(b.b_y), col(b.b_z)};
        if constexpr (F.plasticity) {
          old.up_n = col(b.up_n);
          old.up_s = col(b.up_s);
          old.up_acc = col(b.up_acc);
        }
        for (int c = 0; c < N_MODEL; ++c)
          mc[c] = one_model
                      ? B(model_col[c][0])
                      : lookup<B>(model_col[c], [&](std::size_t l) { return b.model[k0 + l]; });
        if constexpr (C.plasticity) old_c.up = io.item(pc.u_p);
        if constexpr (C.friction) {
          old_c.fs = {io.item(pc.fs_x), io.item(pc.fs_y), io.item(pc.fs_z)};
          old_c.active = io.flag(pc.active);
        }
      }
    }
    if (!fast) {
      alignas(64) Real model_buf[N_MODEL][W];
      for (std::size_t l = 0; l < W; ++l) {
        const std::size_t k = k0 + (l < nl ? l : nl - 1);
        const std::uint32_t i = b.i[k], j = b.j[k], m = b.model[k];
        double dx = p.x[j] - p.x[i], dy = p.y[j] - p.y[i];
        if constexpr (Periodic) {
          dx += b.sx[k] * lx;
          dy += b.sy[k] * ly;
        }
        Real* c = &in_buf[0][0];
        auto put = [&](int f, double v) { c[f * W + l] = static_cast<Real>(v); };
        put(DX, dx);
        put(DY, dy);
        put(DZ, p.z[j] - p.z[i]);
        put(RI, p.radius[i]);
        put(RJ, p.radius[j]);
        put(RBAR, b.rbar.at<Real>(k));
        put(VIX, p.vx[i]);
        put(VIY, p.vy[i]);
        put(VIZ, p.vz[i]);
        put(VJX, p.vx[j]);
        put(VJY, p.vy[j]);
        put(VJZ, p.vz[j]);
        put(WIX, p.wx[i]);
        put(WIY, p.wy[i]);
        put(WIZ, p.wz[i]);
        put(WJX, p.wx[j]);
        put(WJY, p.wy[j]);
        put(WJZ, p.wz[j]);
        put(N, b.n_force.at<Real>(k));
        put(SX, b.s_x.at<Real>(k));
        put(SY, b.s_y.at<Real>(k));
        put(SZ, b.s_z.at<Real>(k));
        put(T, b.t_moment.at<Real>(k));
        put(BX, b.b_x.at<Real>(k));
        put(BY, b.b_y.at<Real>(k));
        put(BZ, b.b_z.at<Real>(k));
        put(VALID, l < nl ? 1.0 : 0.0);
        if constexpr (F.plasticity) {
          put(UPN, b.up_n.at<Real>(k));
          put(UPS, b.up_s.at<Real>(k));
          put(UPA, b.up_acc.at<Real>(k));
        }
        for (int f = 0; f < N_MODEL; ++f) model_buf[f][l] = static_cast<Real>(model_col[f][m]);
        if constexpr (C.plasticity) put(UPC, pc.u_p.at<Real>(k));
        if constexpr (C.friction) {
          put(FSX, pc.fs_x.at<Real>(k));
          put(FSY, pc.fs_y.at<Real>(k));
          put(FSZ, pc.fs_z.at<Real>(k));
          put(ACT, pc.active[k] ? 1.0 : 0.0);
        }
      }
      auto ld = [&](int f) { return L::load(in_buf[f]); };
      in.dx = {ld(DX), ld(DY), ld(DZ)};
      in.ri = ld(RI);
      in.rj = ld(RJ);
      in.vi = {ld(VIX), ld(VIY), ld(VIZ)};
      in.vj = {ld(VJX), ld(VJY), ld(VJZ)};
      in.wi = {ld(WIX), ld(WIY), ld(WIZ)};
      in.wj = {ld(WJX), ld(WJY), ld(WJZ)};
      rbar = ld(RBAR);
      valid = ld(VALID);
      old.n = ld(N);
      old.s = {ld(SX), ld(SY), ld(SZ)};
      old.t = ld(T);
      old.b = {ld(BX), ld(BY), ld(BZ)};
      if constexpr (F.plasticity) {
        old.up_n = ld(UPN);
        old.up_s = ld(UPS);
        old.up_acc = ld(UPA);
      }
      for (int f = 0; f < N_MODEL; ++f) mc[f] = L::load(model_buf[f]);
      if constexpr (C.plasticity) old_c.up = ld(UPC);
      if constexpr (C.friction) {
        old_c.fs = {ld(FSX), ld(FSY), ld(FSZ)};
        old_c.active = ld(ACT);
      }
    }
    in.dt = dtb;
    BondParams<B> bp = make_bond_params(mc[KNB], mc[KSB], mc[MOD], mc[RATIO], rbar, in.ri, in.rj);
    if constexpr (F.plasticity) {
      set_bond_strengths(bp, mc[SIGC], mc[COH], mc[TANPHI], mc[BETA], mc[YT], mc[YC], mc[YS],
                         mc[HARD], mc[DUCT], in.ri, in.rj);
    } else {
      set_bond_strengths(bp, mc[SIGC], mc[COH], mc[TANPHI], mc[BETA], inf, inf, inf, zero, inf,
                         in.ri, in.rj);
    }
    const BondOutput<B> r = bond_law<F>(in, bp, old);
    ContactInput<B> ci;
    ci.dx = in.dx;
    ci.ri = in.ri;
    ci.rj = in.rj;
    ci.vi = in.vi;
    ci.vj = in.vj;
    ci.wi = in.wi;
    ci.wj = in.wj;
    ci.dt = dtb;
    {
      // Lanes past the tail repeat its last item, as the lane buffers do.
      const auto end_mat = [&](std::span<const std::uint32_t> e) {
        return [&p, e, k0, nl](std::size_t l) { return p.material[e[k0 + std::min(l, nl - 1)]]; };
      };
      set_contact_constants<C>(ct, end_mat(b.i), end_mat(b.j), ci);
    }
    const ContactOutput<B> rc = contact_law<C>(ci, old_c);
    contact_sums.add(valid, rc);
    // A broken bond exerts nothing this step and keeps the state of the step before. The caller
    // books its whole loss (released energy and the plastic work of this last step, DESIGN
    // §3.3–3.4) from that state, so its plastic work is not summed here: it would count twice.
    const auto intact = !(r.broken > zero);
    plastic = plastic + valid * select(intact, r.plastic_work, zero);
    const Vec3<B> zero3{zero, zero, zero};
    const Vec3<B> fb = select(intact, r.f, zero3);
    const Vec3<B> f = fb + rc.f, mi = select(intact, r.mi, zero3) + rc.ti,
                  mj = select(intact, r.mj, zero3) + rc.tj;
    const BondState<B> st{
        select(intact, r.state.n, old.n),          select(intact, r.state.s, old.s),
        select(intact, r.state.t, old.t),          select(intact, r.state.b, old.b),
        select(intact, r.state.up_n, old.up_n),    select(intact, r.state.up_s, old.up_s),
        select(intact, r.state.up_acc, old.up_acc)};
    force_sum = force_sum + valid * root(norm2(fb));
    scatter(k0, nl, f, mi, mj);
    const ItemWriter<B> put{k0, nl, fast};
    store_history<C>(put, rc.hist, pc);
    put(st.n, b.n_force);
    put(st.s.x, b.s_x);
    put(st.s.y, b.s_y);
    put(st.s.z, b.s_z);
    put(st.t, b.t_moment);
    put(st.b.x, b.b_x);
    put(st.b.y, b.b_y);
    put(st.b.z, b.b_z);
    if constexpr (F.plasticity) {
      put(st.up_n, b.up_n);
      put(st.up_s, b.up_s);
      put(st.up_acc, b.up_acc);
    }
    broken += put.flags(r.broken, b.broken);
  }
  scatter.finish();
  if constexpr (k_fast_path<B>) _mm_sfence();  // the streamed stores are visible to all
  BondStats s;
  s.plastic_work = lane_sum(plastic);
  s.force_sum = lane_sum(force_sum);
  s.broken = broken;
  s.contact = contact_sums.stats();
  return s;
}

}  // namespace FRACDEM_ISA
}  // namespace fracdem::kernels
