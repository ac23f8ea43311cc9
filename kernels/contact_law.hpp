// Grain contact law (DESIGN §3.1, §3.2; seed eqs. 2–3): linear normal spring with 1D
// elasto-plastic return mapping and linear hardening, incremental shear spring with history,
// rotated into the current contact plane, Coulomb slip. Returns the force on j and the torques
// on i and j, and the updated history. Branch-free (select), so that the same source runs on
// scalars and on SIMD batches. Features switched off at compile time cost nothing: without
// friction there is no shear spring (and rotation cannot be excited by contacts), without
// plasticity no return mapping. Cost per pair (all on): ~150 flops, two sqrt, four divisions.
#pragma once

#include "kernels/vec3.hpp"

namespace fracdem::kernels {
inline namespace FRACDEM_ISA {

struct ContactFeatures {
  bool friction = true;    // shear spring, Coulomb slip, torques, spin terms
  bool plasticity = true;  // normal return mapping
};
inline constexpr ContactFeatures k_all_contact_features{true, true};

template <class T>
struct ContactInput {
  Vec3<T> dx;      // x_j (+ image shift) - x_i
  T ri, rj;        // radii
  Vec3<T> vi, vj;  // translational velocities
  Vec3<T> wi, wj;  // angular velocities
  T kn, ks;        // series stiffnesses K_n, K_s
  T mu;            // friction
  T fy, h;         // yield force F_y and hardening modulus H (F_y = inf: elastic)
  T dt;
};

template <class T>
struct ContactHistory {
  Vec3<T> fs;  // shear force on j
  T up;        // plastic overlap
  T active;    // 1 while the pair overlaps (history meaningful), else 0
};

template <class T>
struct ContactOutput {
  Vec3<T> f;       // force on j (i receives -f)
  Vec3<T> ti, tj;  // torques on i and j
  ContactHistory<T> hist;
  T slip_work;     // energy dissipated by Coulomb slip (incl. shear energy lost at separation)
  T plastic_work;  // energy dissipated by normal plasticity
  T slipped;       // 1 where the contact slid this step
  // 1 where the pair carries force (U_n > U_p): a contact in every count and ratio. A dented
  // pair (0 < U_n <= U_p) keeps its history but is no contact (DESIGN §3.2).
  T loaded;
};

template <ContactFeatures F = k_all_contact_features, class T>
FRACDEM_INLINE ContactOutput<T> contact_law(const ContactInput<T>& in,
                                            const ContactHistory<T>& old) {
  ContactOutput<T> out;  // every field is set below
  const T zero(0), half(0.5), one(1);
  const Vec3<T> zero3{zero, zero, zero};
  const RootPair<T> dd = root_and_inverse(norm2(in.dx));
  const T d = dd.d;
  const T un = in.ri + in.rj - d;
  // The pair carries history while it overlaps geometrically. Between U_p and 0 (a dent left
  // by plastic loading) it transmits no force but remembers U_p, so reloading resumes from the
  // dent instead of forgetting it (DESIGN §3.2: the contact "ends" at U_n <= U_p).
  const Mask<T> touching = un > zero;
  const Vec3<T> n = dd.inv_d * in.dx;

  // Normal: elastic trial, return mapping onto F_y + H U_p when it exceeds the yield force.
  T up = old.up;
  T fn;
  if constexpr (F.plasticity) {
    const T trial = in.kn * (un - up);
    const T yield = in.fy + in.h * up;
    const Mask<T> yielding = trial > yield;
    const T dup = select(yielding, divide(trial - yield, in.kn + in.h), zero);
    // Work along the hardening line from U_p to U_p + dU_p.
    out.plastic_work = select(yielding, dup * (in.fy + in.h * (up + half * dup)), zero);
    up = up + dup;
    fn = max0(in.kn * (un - up));
  } else {
    out.plastic_work = zero;
    fn = max0(in.kn * un);
  }

  const Mask<T> loaded = mask_and(touching, fn > zero);
  out.loaded = select(loaded, one, zero);

  Vec3<T> fs = zero3;
  if constexpr (F.friction) {
    const T li = in.ri - half * un, lj = in.rj - half * un;
    const Vec3<T> vrel = (in.vj - in.vi) - cross(in.wj, lj * n) - cross(in.wi, li * n);
    const Vec3<T> vt = vrel - dot(vrel, n) * n;
    // Carry the old force into the current plane, keep its magnitude, turn it with the pair's
    // mean spin about n, then add the increment and cap at Coulomb.
    fs = old.fs;
    const T m_old2 = norm2(fs);
    fs = fs - dot(fs, n) * n;
    const T m_new2 = norm2(fs);
    fs = restore_magnitude(m_old2, m_new2) * fs;
    const T spin = half * dot(in.wi + in.wj, n) * in.dt;
    fs = fs - spin * cross(fs, n);
    const Vec3<T> carried = fs;  // a: the step's start force in the current plane
    fs = fs - (in.ks * in.dt) * vt;
    const T cap = in.mu * fn;
    const T fs2 = norm2(fs);
    const Mask<T> slipping = fs2 > cap * cap;
    const T m = root(fs2);
    // Dissipated by slip: what the particles did on the spring over the step by the trapezoid
    // (the rule velocity Verlet's kinetic energy follows), ½(a + c)·(-v_t Δt), less the change of
    // its energy (|c|² - |a|²)/(2K_s); with the trial t = a - K_s v_t Δt and the capped c = cap t/m
    // that is (m - cap)(a·t/m + cap)/(2K_s). Booking cap (m - cap)/K_s instead (the final force
    // over the slip length) is off by (m - cap)(cap - a·t/m)/(2K_s) whenever the cap moves while
    // sliding: an O(Δt) drift of the account in frictional runs.
    const T at = dot(carried, fs);
    out.slip_work = select(mask_and(slipping, in.ks > zero),
                           divide((m - cap) * (divide(at, m) + cap), (one + one) * in.ks), zero);
    fs = select(slipping, divide(cap, m), one) * fs;
    out.slipped = select(mask_and(slipping, loaded), one, zero);
    out.ti = -(li * cross(n, fs));
    out.tj = -(lj * cross(n, fs));
    // Separation drops the history. The particles felt the stored force only in the step's first
    // half-kick, so the same trapezoid with c = 0 gives the energy lost: a·t/(2K_s), i.e. the
    // stored |a|²/(2K_s) less the work ½a·v_t Δt they still received from it.
    const T released =
        select(mask_and(old.active > zero, in.ks > zero), divide(half * at, in.ks), zero);
    out.slip_work = select(touching, out.slip_work, released);
    out.ti = select(touching, out.ti, zero3);
    out.tj = select(touching, out.tj, zero3);
  } else {
    out.slip_work = zero;
    out.slipped = zero;
    out.ti = out.tj = zero3;
  }
  out.f = select(touching, fn * n + fs, zero3);
  out.plastic_work = select(touching, out.plastic_work, zero);
  out.hist = {select(touching, fs, zero3), select(touching, up, zero), select(touching, one, zero)};
  return out;
}

// A pair clearly apart (|d|² above (R_i + R_j)² by a margin that covers the rounding of the
// law's root, so that its U_n is negative) and without history (`active` 0): the law's result
// for it is all zeros (no force, no torques, no history, no released shear energy), and
// contact_apart() gives exactly those bits without the law. The scalar twin takes it per pair,
// as LAMMPS's pair loop skips a pair after its distance test; the SIMD kernels run the law on
// every lane. Pairs within the margin run the law, which gives the same zeros
// (tests/test_bonds.cpp, ContactLaw.ApartPairsGetTheLawsZeros).
template <class T>
FRACDEM_INLINE bool contact_is_apart(const ContactInput<T>& in, const ContactHistory<T>& old) {
  const T s = in.ri + in.rj;
  return norm2(in.dx) > s * s * T(1 + 1e-6) && !(old.active > T(0));
}
template <class T>
FRACDEM_INLINE ContactOutput<T> contact_apart() {
  const T zero(0);
  const Vec3<T> zero3{zero, zero, zero};
  ContactOutput<T> out;
  out.f = out.ti = out.tj = zero3;
  out.hist = {zero3, zero, zero};
  out.slip_work = out.plastic_work = out.slipped = out.loaded = zero;
  return out;
}

}  // namespace FRACDEM_ISA
}  // namespace fracdem::kernels
