// Parallel (cement) bond law (DESIGN §3.3, §3.4; Potyondy & Cundall 2004; seed Fig. 1).
// Incremental normal force N (tension +), shear force S, twisting moment T and bending moment B,
// carried into the current plane like the contact shear force; optional elasto-plastic normal
// and shear springs (1D return mapping, linear hardening); peak-stress break test
// (tension-only normal part, Mohr–Coulomb shear). Returns the force on j, moments on i and j
// and the new state. Cost per bond: ~200 flops, two sqrt, three divisions.
#pragma once

#include "kernels/vec3.hpp"

namespace fracdem::kernels {

enum class BondBreak : int { none = 0, tensile = 1, shear = 2, ductility = 3 };

template <class T>
struct BondParams {
  T kn_a, ks_a, ks_j, kn_i;      // K̄_n A, K̄_s A, K̄_s J, K̄_n I
  T area, rbar, inertia, polar;  // A, R̄, I, J
  T sigma_c, cohesion, tan_phi, beta;
  T yield_t, yield_c, yield_s;  // yield forces σ̄_y,t A, σ̄_y,c A, τ̄_y A (inf: elastic)
  T h_n, h_s;                   // hardening moduli for the normal and shear springs
  T ductility_length;           // ε̄_p,max (R_i + R_j)
};

template <class T>
struct BondState {
  T n;           // normal force, tension positive
  Vec3<T> s;     // shear force on j
  T t;           // twisting moment on j about n
  Vec3<T> b;     // bending moment on j
  T up_n, up_s;  // plastic normal (signed, + = stretch) and shear (accumulated) displacements
};

template <class T>
struct BondInput {
  Vec3<T> dx;
  T ri, rj;
  Vec3<T> vi, vj, wi, wj;
  T dt;
};

template <class T>
struct BondOutput {
  Vec3<T> f;       // force on j
  Vec3<T> mi, mj;  // moments on i and j
  BondState<T> state;
  T plastic_work;
  T sigma, tau;  // peak stresses at the end of the step
  BondBreak broken;
};

// Carries a vector that lies in the old contact plane into the plane normal to n: drop the
// normal component, restore the magnitude, turn by the mean spin about n (DESIGN §3.1 step 1).
template <class T>
inline Vec3<T> rotate_into_plane(const Vec3<T>& v, const Vec3<T>& n, const T& spin) {
  using std::sqrt;
  const T m_old2 = norm2(v);
  Vec3<T> r = v - dot(v, n) * n;
  const T m_new2 = norm2(r);
  if (m_new2 > T(0)) r = sqrt(m_old2 / m_new2) * r;
  return r - spin * cross(r, n);
}

// Return mapping of one side (tension or compression) of the bond's normal spring K: yield force
// y0 + h max(p, 0), p the plastic displacement towards this side. With p < 0 (plastic
// displacement left by the other side) the surface is flat at y0 until p reaches 0, so that part
// of the flow is perfectly plastic; only the rest hardens. f > y0 + h max(p, 0) is the trial
// force magnitude. Returns the plastic increment du >= 0 and its work.
template <class T>
struct PlasticFlow {
  T du, work;
};

template <class T>
inline PlasticFlow<T> normal_flow(T f, const T& k, const T& y0, const T& h, T p) {
  const T zero(0);
  PlasticFlow<T> r{zero, zero};
  if (p < zero) {
    const T flat = (f - y0) / k;
    r.du = flat < -p ? flat : -p;
    r.work = r.du * y0;
    f = f - k * r.du;
    p = p + r.du;
  }
  const T hp = p > zero ? h * p : zero;
  if (f > y0 + hp) {
    const T du = (f - y0 - hp) / (k + h);
    r.work = r.work + du * (y0 + hp + T(0.5) * h * du);
    r.du = r.du + du;
  }
  return r;
}

template <class T>
inline BondOutput<T> bond_law(const BondInput<T>& in, const BondParams<T>& p,
                              const BondState<T>& old) {
  using std::abs;
  using std::sqrt;
  BondOutput<T> out{};
  const T zero(0), half(0.5);
  const T d = sqrt(norm2(in.dx));
  const Vec3<T> n = (T(1) / d) * in.dx;
  const T un = in.ri + in.rj - d;
  const T li = in.ri - half * un, lj = in.rj - half * un;
  const Vec3<T> vrel = (in.vj - in.vi) - cross(in.wj, lj * n) - cross(in.wi, li * n);
  const T vn = dot(vrel, n);
  const Vec3<T> vt = vrel - vn * n;
  const Vec3<T> wrel = in.wj - in.wi;
  const T wn = dot(wrel, n);
  const Vec3<T> wb = wrel - wn * n;
  const T spin = half * dot(in.wi + in.wj, n) * in.dt;

  BondState<T> st = old;
  // Normal spring, elastic trial then return mapping in tension or compression.
  st.n = old.n + p.kn_a * vn * in.dt;
  const T yt = p.yield_t + p.h_n * (st.up_n > zero ? st.up_n : zero);
  const T yc = p.yield_c + p.h_n * (st.up_n < zero ? -st.up_n : zero);
  if (st.n > yt) {
    const PlasticFlow<T> fl = normal_flow(st.n, p.kn_a, p.yield_t, p.h_n, st.up_n);
    out.plastic_work = out.plastic_work + fl.work;
    st.up_n = st.up_n + fl.du;
    st.n = st.n - p.kn_a * fl.du;
  } else if (st.n < -yc) {
    const PlasticFlow<T> fl = normal_flow(-st.n, p.kn_a, p.yield_c, p.h_n, -st.up_n);
    out.plastic_work = out.plastic_work + fl.work;
    st.up_n = st.up_n - fl.du;
    st.n = st.n + p.kn_a * fl.du;
  }
  // Shear spring.
  st.s = rotate_into_plane(old.s, n, spin) - (p.ks_a * in.dt) * vt;
  const T ys = p.yield_s + p.h_s * st.up_s;
  const T s2 = norm2(st.s);
  if (s2 > ys * ys) {
    const T m = sqrt(s2);
    const T du = (m - ys) / (p.ks_a + p.h_s);
    out.plastic_work = out.plastic_work + du * (ys + half * p.h_s * du);
    st.up_s = st.up_s + du;
    st.s = ((m - p.ks_a * du) / m) * st.s;
  }
  // Moments stay elastic.
  st.t = old.t - p.ks_j * wn * in.dt;
  st.b = rotate_into_plane(old.b, n, spin) - (p.kn_i * in.dt) * wb;

  out.sigma = st.n / p.area + p.beta * sqrt(norm2(st.b)) * p.rbar / p.inertia;
  out.tau = sqrt(norm2(st.s)) / p.area + p.beta * abs(st.t) * p.rbar / p.polar;
  const T compression = st.n < zero ? -st.n : zero;
  const T tau_c = p.cohesion + compression / p.area * p.tan_phi;
  out.broken = out.sigma >= p.sigma_c                        ? BondBreak::tensile
               : out.tau >= tau_c                            ? BondBreak::shear
               : abs(st.up_n) + st.up_s > p.ductility_length ? BondBreak::ductility
                                                             : BondBreak::none;
  out.state = st;
  out.f = st.s - st.n * n;
  const Vec3<T> m = st.t * n + st.b;
  out.mj = m - lj * cross(n, st.s);
  out.mi = -m - li * cross(n, st.s);
  return out;
}

}  // namespace fracdem::kernels
