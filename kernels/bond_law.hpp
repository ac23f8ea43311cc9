// Parallel (cement) bond law (DESIGN §3.3, §3.4; Potyondy & Cundall 2004; seed Fig. 1).
// Incremental normal force N (tension +), shear force S, twisting moment T and bending moment B,
// carried into the current plane like the contact shear force; optional elasto-plastic normal
// and shear springs (1D return mapping, linear hardening); peak-stress break test
// (tension-only normal part, Mohr–Coulomb shear). Returns the force on j, moments on i and j
// and the new state. Branch-free (select) so that one source serves scalars and SIMD batches;
// without the plasticity feature the return mappings are compiled out.
// Cost per bond: ~220 flops, five sqrt, eight divisions.
#pragma once

#include "kernels/vec3.hpp"

namespace fracdem::kernels {
inline namespace FRACDEM_ISA {

// Break codes, stored as numbers of T in BondOutput::broken.
enum class BondBreak : int { none = 0, tensile = 1, shear = 2, ductility = 3 };

struct BondFeatures {
  bool plasticity = true;  // normal and shear return mappings, ductility limit
};
inline constexpr BondFeatures k_all_bond_features{true};

template <class T>
struct BondParams {
  T kn_a, ks_a, ks_j, kn_i;      // K̄_n A, K̄_s A, K̄_s J, K̄_n I
  T area, rbar, inertia, polar;  // A, R̄, I, J
  T inv_area, bend_factor;       // 1/A and R̄/I (= 2 R̄/J): peak fibre stress per moment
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
  // Accumulated plastic displacement Σ|Δu_p| over both springs, the ductility measure (DESIGN
  // §3.4): unlike |u_p,n| + u_p,s it never decreases, so tension–compression cycles add up.
  T up_acc;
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
  T broken;      // a BondBreak code
};

// Carries a vector that lies in the old contact plane into the plane normal to n: drop the
// normal component, restore the magnitude, turn by the mean spin about n (DESIGN §3.1 step 1).
template <class T>
FRACDEM_INLINE Vec3<T> rotate_into_plane(const Vec3<T>& v, const Vec3<T>& n, const T& spin) {
  const T m_old2 = norm2(v);
  Vec3<T> r = v - dot(v, n) * n;
  const T m_new2 = norm2(r);
  r = restore_magnitude(m_old2, m_new2) * r;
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
inline PlasticFlow<T> normal_flow(const T& f, const T& k, const T& y0, const T& h, const T& p) {
  const T zero(0);
  const Mask<T> behind = p < zero;
  const T flat = divide(f - y0, k);
  const T du1 = select(behind, select(flat < -p, flat, -p), zero);
  const T w1 = select(behind, du1 * y0, zero);
  const T f2 = f - k * du1;
  const T p2 = p + du1;
  const T hp = max0(h * p2);
  const Mask<T> hardening = f2 > y0 + hp;
  const T du2 = select(hardening, divide(f2 - y0 - hp, k + h), zero);
  const T w2 = select(hardening, du2 * (y0 + hp + T(0.5) * h * du2), zero);
  return {du1 + du2, w1 + w2};
}

template <BondFeatures F = k_all_bond_features, class T>
FRACDEM_INLINE BondOutput<T> bond_law(const BondInput<T>& in, const BondParams<T>& p,
                                      const BondState<T>& old) {
  using std::abs;
  BondOutput<T> out;  // every field is set below
  const T zero(0), half(0.5);
  const RootPair<T> dd = root_and_inverse(norm2(in.dx));
  const T d = dd.d;
  const Vec3<T> n = dd.inv_d * in.dx;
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
  st.s = rotate_into_plane(old.s, n, spin) - (p.ks_a * in.dt) * vt;
  out.plastic_work = zero;
  if constexpr (F.plasticity) {
    const T yt = p.yield_t + p.h_n * max0(st.up_n);
    const T yc = p.yield_c + p.h_n * max0(-st.up_n);
    const Mask<T> tension = st.n > yt, compression = st.n < -yc;
    const PlasticFlow<T> ft = normal_flow(st.n, p.kn_a, p.yield_t, p.h_n, st.up_n);
    const PlasticFlow<T> fc = normal_flow(-st.n, p.kn_a, p.yield_c, p.h_n, -st.up_n);
    const T du = select(tension, ft.du, select(compression, -fc.du, zero));
    out.plastic_work = select(tension, ft.work, select(compression, fc.work, zero));
    st.up_n = st.up_n + du;
    st.up_acc = st.up_acc + abs(du);
    st.n = st.n - p.kn_a * du;
    // Shear spring.
    const T ys = p.yield_s + p.h_s * st.up_s;
    const T s2 = norm2(st.s);
    const Mask<T> sliding = s2 > ys * ys;
    const T m = root(s2);
    const T dus = select(sliding, divide(m - ys, p.ks_a + p.h_s), zero);
    out.plastic_work = out.plastic_work + select(sliding, dus * (ys + half * p.h_s * dus), zero);
    st.up_s = st.up_s + dus;
    st.up_acc = st.up_acc + dus;
    st.s = select(sliding, divide(m - p.ks_a * dus, m), T(1)) * st.s;
  }
  // Moments stay elastic.
  st.t = old.t - p.ks_j * wn * in.dt;
  st.b = rotate_into_plane(old.b, n, spin) - (p.kn_i * in.dt) * wb;

  out.sigma = st.n * p.inv_area + p.beta * root(norm2(st.b)) * p.bend_factor;
  out.tau = root(norm2(st.s)) * p.inv_area + p.beta * abs(st.t) * (half * p.bend_factor);
  const T tau_c = p.cohesion + max0(-st.n) * p.inv_area * p.tan_phi;
  T ductile = zero;
  if constexpr (F.plasticity) ductile = select(st.up_acc > p.ductility_length, T(3), zero);
  out.broken = select(out.sigma >= p.sigma_c, T(1), select(out.tau >= tau_c, T(2), ductile));
  out.state = st;
  out.f = st.s - st.n * n;
  const Vec3<T> m = st.t * n + st.b;
  out.mj = m - lj * cross(n, st.s);
  out.mi = -m - li * cross(n, st.s);
  return out;
}

}  // namespace FRACDEM_ISA
}  // namespace fracdem::kernels
