// The kernel loops, written once around the force laws (STYLE.md 2) and instantiated per
// instruction set: B = double / float gives the scalar reference, B = xsimd::batch<Real, Arch>
// the SIMD variant. Each block call handles items [begin, end): gather W items into aligned
// lane buffers (positions differenced in double, then converted to Real), run the law on
// batches, scatter the valid lanes. The tail repeats the last item in the unused lanes and
// masks them out of stores and statistics, so any count works. Per-item outputs only: no two
// items write the same memory, so blocks may run on any thread in any order.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <numbers>

#include "kernels/bond_law.hpp"
#include "kernels/contact_law.hpp"
#include "kernels/lanes.hpp"
#include "kernels/views.hpp"

namespace fracdem::kernels {
inline namespace FRACDEM_ISA {

// Series spring k_i k_j / (k_i + k_j); zero when both are zero (no shear spring).
template <class T>
inline T series_spring(const T& a, const T& b) {
  const T sum = a + b;
  return select(sum > T(0), a * b / sum, T(0));
}

template <class T>
inline BondParams<T> make_bond_params(const T& kn_bar, const T& ks_bar, const T& modulus,
                                      const T& ratio, const T& rbar, const T& ri, const T& rj) {
  BondParams<T> bp;
  const T pi(std::numbers::pi);
  const Mask<T> by_modulus = modulus > T(0);
  const T knb = select(by_modulus, modulus / (ri + rj), kn_bar);
  const T ksb = select(by_modulus, modulus / (ri + rj) / ratio, ks_bar);
  bp.rbar = rbar;
  bp.area = pi * rbar * rbar;
  bp.inertia = T(0.25) * pi * rbar * rbar * rbar * rbar;
  bp.polar = T(2) * bp.inertia;
  bp.kn_a = knb * bp.area;
  bp.ks_a = ksb * bp.area;
  bp.ks_j = ksb * bp.polar;
  bp.kn_i = knb * bp.inertia;
  return bp;
}

template <class T>
inline void set_bond_strengths(BondParams<T>& bp, const T& sigma_c, const T& cohesion,
                               const T& tan_phi, const T& beta, const T& yield_t, const T& yield_c,
                               const T& yield_s, const T& hardening, const T& ductility,
                               const T& ri, const T& rj) {
  bp.sigma_c = sigma_c;
  bp.cohesion = cohesion;
  bp.tan_phi = tan_phi;
  bp.beta = beta;
  bp.yield_t = yield_t * bp.area;
  bp.yield_c = yield_c * bp.area;
  bp.yield_s = yield_s * bp.area;
  bp.h_n = hardening * bp.kn_a / (T(1) - hardening);
  bp.h_s = hardening * bp.ks_a / (T(1) - hardening);
  bp.ductility_length = ductility * (ri + rj);
}

template <class B, ContactFeatures F, bool Periodic>
ContactStats contact_block(const ParticleView& p, const PairView& pr, const ItemOut& out,
                           const ContactTables& t, double lx, double ly, double dt,
                           std::size_t begin, std::size_t end) {
  using L = Lanes<B>;
  using Real = typename L::Real;
  constexpr std::size_t W = L::W;
  enum : int {
    DX,
    DY,
    DZ,
    RI,
    RJ,
    KI,
    KJ,
    SI,
    SJ,
    MU,
    SY,
    ETA,
    VIX,
    VIY,
    VIZ,
    VJX,
    VJY,
    VJZ,
    WIX,
    WIY,
    WIZ,
    WJX,
    WJY,
    WJZ,
    FSX,
    FSY,
    FSZ,
    UP,
    ACT,
    VALID,
    N_IN
  };
  enum : int { OFX, OFY, OFZ, OTIX, OTIY, OTIZ, OTJX, OTJY, OTJZ, HFX, HFY, HFZ, HUP, HACT, N_OUT };
  alignas(64) Real in_buf[N_IN][W];
  alignas(64) Real out_buf[N_OUT][W];
  const std::size_t nm = t.n_mat;
  B slip(0), plastic(0), touching(0), sliding(0);
  const B dtb(static_cast<Real>(dt)), pi(static_cast<Real>(std::numbers::pi));
  for (std::size_t k0 = begin; k0 < end; k0 += W) {
    const std::size_t nl = std::min(W, end - k0);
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
      const std::uint32_t mi = p.material[i], mj = p.material[j];
      in_buf[RI][l] = static_cast<Real>(ri);
      in_buf[RJ][l] = static_cast<Real>(rj);
      in_buf[KI][l] = static_cast<Real>(t.kn_const[mi] + t.kn_per_r[mi] * ri);
      in_buf[KJ][l] = static_cast<Real>(t.kn_const[mj] + t.kn_per_r[mj] * rj);
      in_buf[VALID][l] = l < nl ? Real(1) : Real(0);
      if constexpr (F.plasticity) {
        in_buf[SY][l] = static_cast<Real>(t.yield_stress[mi * nm + mj]);
        in_buf[ETA][l] = static_cast<Real>(t.hardening[mi * nm + mj]);
        in_buf[UP][l] = static_cast<Real>(pr.u_p[k]);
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
        in_buf[FSX][l] = static_cast<Real>(pr.fs_x[k]);
        in_buf[FSY][l] = static_cast<Real>(pr.fs_y[k]);
        in_buf[FSZ][l] = static_cast<Real>(pr.fs_z[k]);
        in_buf[ACT][l] = pr.active[k] ? Real(1) : Real(0);
      }
    }
    auto ld = [&](int f) { return L::load(in_buf[f]); };
    ContactInput<B> in;
    ContactHistory<B> old;
    const B zero(0), one(1);
    in.dx = {ld(DX), ld(DY), ld(DZ)};
    in.ri = ld(RI);
    in.rj = ld(RJ);
    in.kn = series_spring(ld(KI), ld(KJ));
    in.dt = dtb;
    old.up = zero;
    in.fy = zero;
    in.h = zero;
    if constexpr (F.plasticity) {
      const B rmin = select(in.ri < in.rj, in.ri, in.rj);
      const B eta = ld(ETA);
      in.fy = ld(SY) * pi * rmin * rmin;
      in.h = eta * in.kn / (one - eta);
      old.up = ld(UP);
    }
    const Vec3<B> zero3{zero, zero, zero};
    in.vi = in.vj = in.wi = in.wj = old.fs = zero3;
    in.ks = in.mu = old.active = zero;
    if constexpr (F.friction) {
      in.ks = series_spring(ld(SI), ld(SJ));
      in.mu = ld(MU);
      in.vi = {ld(VIX), ld(VIY), ld(VIZ)};
      in.vj = {ld(VJX), ld(VJY), ld(VJZ)};
      in.wi = {ld(WIX), ld(WIY), ld(WIZ)};
      in.wj = {ld(WJX), ld(WJY), ld(WJZ)};
      old.fs = {ld(FSX), ld(FSY), ld(FSZ)};
      old.active = ld(ACT);
    }
    const ContactOutput<B> r = contact_law<F>(in, old);
    const B valid = ld(VALID);
    slip = slip + valid * r.slip_work;
    plastic = plastic + valid * r.plastic_work;
    touching = touching + valid * r.hist.active;
    sliding = sliding + valid * r.slipped;
    L::store(r.f.x, out_buf[OFX]);
    L::store(r.f.y, out_buf[OFY]);
    L::store(r.f.z, out_buf[OFZ]);
    L::store(r.ti.x, out_buf[OTIX]);
    L::store(r.ti.y, out_buf[OTIY]);
    L::store(r.ti.z, out_buf[OTIZ]);
    L::store(r.tj.x, out_buf[OTJX]);
    L::store(r.tj.y, out_buf[OTJY]);
    L::store(r.tj.z, out_buf[OTJZ]);
    L::store(r.hist.fs.x, out_buf[HFX]);
    L::store(r.hist.fs.y, out_buf[HFY]);
    L::store(r.hist.fs.z, out_buf[HFZ]);
    L::store(r.hist.up, out_buf[HUP]);
    L::store(r.hist.active, out_buf[HACT]);
    for (std::size_t l = 0; l < nl; ++l) {
      const std::size_t k = k0 + l;
      out.fx[k] = out_buf[OFX][l];
      out.fy[k] = out_buf[OFY][l];
      out.fz[k] = out_buf[OFZ][l];
      out.tix[k] = out_buf[OTIX][l];
      out.tiy[k] = out_buf[OTIY][l];
      out.tiz[k] = out_buf[OTIZ][l];
      out.tjx[k] = out_buf[OTJX][l];
      out.tjy[k] = out_buf[OTJY][l];
      out.tjz[k] = out_buf[OTJZ][l];
      pr.fs_x[k] = out_buf[HFX][l];
      pr.fs_y[k] = out_buf[HFY][l];
      pr.fs_z[k] = out_buf[HFZ][l];
      pr.u_p[k] = out_buf[HUP][l];
      pr.active[k] = out_buf[HACT][l] > Real(0);
    }
  }
  alignas(64) Real acc[4][W];
  L::store(slip, acc[0]);
  L::store(plastic, acc[1]);
  L::store(touching, acc[2]);
  L::store(sliding, acc[3]);
  ContactStats s;
  double in_contact = 0, slid = 0;
  for (std::size_t l = 0; l < W; ++l) {
    s.slip_work += acc[0][l];
    s.plastic_work += acc[1][l];
    in_contact += acc[2][l];
    slid += acc[3][l];
  }
  s.in_contact = static_cast<std::size_t>(in_contact + 0.5);
  s.sliding = static_cast<std::size_t>(slid + 0.5);
  return s;
}

template <class B, BondFeatures F, bool Periodic>
BondStats bond_block(const ParticleView& p, const BondView& b, const ItemOut& out,
                     const BondTables& t, double lx, double ly, double dt, std::size_t begin,
                     std::size_t end) {
  using L = Lanes<B>;
  using Real = typename L::Real;
  constexpr std::size_t W = L::W;
  enum : int {
    DX,
    DY,
    DZ,
    RI,
    RJ,
    RBAR,
    VIX,
    VIY,
    VIZ,
    VJX,
    VJY,
    VJZ,
    WIX,
    WIY,
    WIZ,
    WJX,
    WJY,
    WJZ,
    N,
    SX,
    SY,
    SZ,
    T,
    BX,
    BY,
    BZ,
    UPN,
    UPS,
    KNB,
    KSB,
    MOD,
    RATIO,
    SIGC,
    COH,
    TANPHI,
    BETA,
    YT,
    YC,
    YS,
    HARD,
    DUCT,
    VALID,
    N_IN
  };
  enum : int {
    OFX,
    OFY,
    OFZ,
    OTIX,
    OTIY,
    OTIZ,
    OTJX,
    OTJY,
    OTJZ,
    SN,
    SSX,
    SSY,
    SSZ,
    ST,
    SBX,
    SBY,
    SBZ,
    SUPN,
    SUPS,
    BRK,
    N_OUT
  };
  alignas(64) Real in_buf[N_IN][W];
  alignas(64) Real out_buf[N_OUT][W];
  B plastic(0);
  std::size_t broken = 0;
  const B dtb(static_cast<Real>(dt));
  for (std::size_t k0 = begin; k0 < end; k0 += W) {
    const std::size_t nl = std::min(W, end - k0);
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
      put(RBAR, b.rbar[k]);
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
      put(N, b.n_force[k]);
      put(SX, b.s_x[k]);
      put(SY, b.s_y[k]);
      put(SZ, b.s_z[k]);
      put(T, b.t_moment[k]);
      put(BX, b.b_x[k]);
      put(BY, b.b_y[k]);
      put(BZ, b.b_z[k]);
      put(KNB, t.kn_bar[m]);
      put(KSB, t.ks_bar[m]);
      put(MOD, t.modulus[m]);
      put(RATIO, t.ratio[m]);
      put(SIGC, t.sigma_c[m]);
      put(COH, t.cohesion[m]);
      put(TANPHI, t.tan_phi[m]);
      put(BETA, t.beta[m]);
      put(VALID, l < nl ? 1.0 : 0.0);
      if constexpr (F.plasticity) {
        put(UPN, b.up_n[k]);
        put(UPS, b.up_s[k]);
        put(YT, t.yield_t[m]);
        put(YC, t.yield_c[m]);
        put(YS, t.yield_s[m]);
        put(HARD, t.hardening[m]);
        put(DUCT, t.ductility[m]);
      }
    }
    auto ld = [&](int f) { return L::load(in_buf[f]); };
    BondInput<B> in;
    in.dx = {ld(DX), ld(DY), ld(DZ)};
    in.ri = ld(RI);
    in.rj = ld(RJ);
    in.vi = {ld(VIX), ld(VIY), ld(VIZ)};
    in.vj = {ld(VJX), ld(VJY), ld(VJZ)};
    in.wi = {ld(WIX), ld(WIY), ld(WIZ)};
    in.wj = {ld(WJX), ld(WJY), ld(WJZ)};
    in.dt = dtb;
    const B zero(0), inf(std::numeric_limits<Real>::infinity());
    BondParams<B> bp =
        make_bond_params(ld(KNB), ld(KSB), ld(MOD), ld(RATIO), ld(RBAR), in.ri, in.rj);
    if constexpr (F.plasticity) {
      set_bond_strengths(bp, ld(SIGC), ld(COH), ld(TANPHI), ld(BETA), ld(YT), ld(YC), ld(YS),
                         ld(HARD), ld(DUCT), in.ri, in.rj);
    } else {
      set_bond_strengths(bp, ld(SIGC), ld(COH), ld(TANPHI), ld(BETA), inf, inf, inf, zero, inf,
                         in.ri, in.rj);
    }
    BondState<B> old;
    old.n = ld(N);
    old.s = {ld(SX), ld(SY), ld(SZ)};
    old.t = ld(T);
    old.b = {ld(BX), ld(BY), ld(BZ)};
    old.up_n = old.up_s = zero;
    if constexpr (F.plasticity) {
      old.up_n = ld(UPN);
      old.up_s = ld(UPS);
    }
    const BondOutput<B> r = bond_law<F>(in, bp, old);
    plastic = plastic + ld(VALID) * r.plastic_work;
    const B intact = select(r.broken > zero, zero, B(1));
    L::store(intact * r.f.x, out_buf[OFX]);
    L::store(intact * r.f.y, out_buf[OFY]);
    L::store(intact * r.f.z, out_buf[OFZ]);
    L::store(intact * r.mi.x, out_buf[OTIX]);
    L::store(intact * r.mi.y, out_buf[OTIY]);
    L::store(intact * r.mi.z, out_buf[OTIZ]);
    L::store(intact * r.mj.x, out_buf[OTJX]);
    L::store(intact * r.mj.y, out_buf[OTJY]);
    L::store(intact * r.mj.z, out_buf[OTJZ]);
    L::store(r.state.n, out_buf[SN]);
    L::store(r.state.s.x, out_buf[SSX]);
    L::store(r.state.s.y, out_buf[SSY]);
    L::store(r.state.s.z, out_buf[SSZ]);
    L::store(r.state.t, out_buf[ST]);
    L::store(r.state.b.x, out_buf[SBX]);
    L::store(r.state.b.y, out_buf[SBY]);
    L::store(r.state.b.z, out_buf[SBZ]);
    L::store(r.state.up_n, out_buf[SUPN]);
    L::store(r.state.up_s, out_buf[SUPS]);
    L::store(r.broken, out_buf[BRK]);
    for (std::size_t l = 0; l < nl; ++l) {
      const std::size_t k = k0 + l;
      out.fx[k] = out_buf[OFX][l];
      out.fy[k] = out_buf[OFY][l];
      out.fz[k] = out_buf[OFZ][l];
      out.tix[k] = out_buf[OTIX][l];
      out.tiy[k] = out_buf[OTIY][l];
      out.tiz[k] = out_buf[OTIZ][l];
      out.tjx[k] = out_buf[OTJX][l];
      out.tjy[k] = out_buf[OTJY][l];
      out.tjz[k] = out_buf[OTJZ][l];
      const auto code = static_cast<std::uint8_t>(out_buf[BRK][l]);
      b.broken[k] = code;
      if (code) {
        // A broken bond keeps the state of the step before, whose energy is then released.
        ++broken;
        continue;
      }
      b.n_force[k] = out_buf[SN][l];
      b.s_x[k] = out_buf[SSX][l];
      b.s_y[k] = out_buf[SSY][l];
      b.s_z[k] = out_buf[SSZ][l];
      b.t_moment[k] = out_buf[ST][l];
      b.b_x[k] = out_buf[SBX][l];
      b.b_y[k] = out_buf[SBY][l];
      b.b_z[k] = out_buf[SBZ][l];
      if constexpr (F.plasticity) {
        b.up_n[k] = out_buf[SUPN][l];
        b.up_s[k] = out_buf[SUPS][l];
      }
    }
  }
  alignas(64) Real acc[W];
  L::store(plastic, acc);
  BondStats s;
  for (std::size_t l = 0; l < W; ++l) s.plastic_work += acc[l];
  s.broken = broken;
  return s;
}

}  // namespace FRACDEM_ISA
}  // namespace fracdem::kernels
