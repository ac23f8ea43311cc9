// Grain contact law (DESIGN §3.1, §3.2; seed eqs. 2–3): linear normal spring with 1D
// elasto-plastic return mapping and linear hardening, incremental shear spring with history,
// rotated into the current contact plane, Coulomb slip. Returns the force on j and the torques
// on i and j, and the updated history. Cost per pair: ~120 flops, one sqrt, one division.
// Pure: no state, no I/O; T is double or float (or a SIMD batch with the same operators).
#pragma once

#include "kernels/vec3.hpp"

namespace fracdem::kernels {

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
  Vec3<T> fs;   // shear force on j
  T up;         // plastic overlap
  bool active;  // in contact at the end of the previous step
};

template <class T>
struct ContactOutput {
  Vec3<T> f;       // force on j (i receives -f)
  Vec3<T> ti, tj;  // torques on i and j
  ContactHistory<T> hist;
  T slip_work;     // energy dissipated by Coulomb slip this step (incl. shear energy lost at
                   // separation)
  T plastic_work;  // energy dissipated by normal plasticity this step
  bool slipped;
};

template <class T>
inline ContactOutput<T> contact_law(const ContactInput<T>& in, const ContactHistory<T>& old) {
  using std::sqrt;
  ContactOutput<T> out{};
  const T zero(0), half(0.5);
  const T d = sqrt(norm2(in.dx));
  const T un = in.ri + in.rj - d;
  // The pair carries history while it overlaps geometrically. Between U_p and 0 (a dent left
  // by plastic loading) it transmits no force but remembers U_p, so reloading resumes from the
  // dent instead of forgetting it (DESIGN §3.2: the contact "ends" at U_n <= U_p).
  if (!(un > zero)) {
    // Separation: the stored shear energy is released (dissipated), the history dropped.
    out.slip_work = old.active && in.ks > zero ? half * norm2(old.fs) / in.ks : zero;
    out.hist = {{zero, zero, zero}, zero, false};
    out.f = out.ti = out.tj = {zero, zero, zero};
    return out;
  }
  const Vec3<T> n = (T(1) / d) * in.dx;
  const T li = in.ri - half * un, lj = in.rj - half * un;
  const Vec3<T> vrel = (in.vj - in.vi) - cross(in.wj, lj * n) - cross(in.wi, li * n);
  const Vec3<T> vt = vrel - dot(vrel, n) * n;

  // Normal: elastic trial, return mapping onto F_y + H U_p when it exceeds the yield force.
  T up = old.up;
  T fn = in.kn * (un - up);
  const T yield = in.fy + in.h * up;
  if (fn > yield) {
    const T dup = (fn - yield) / (in.kn + in.h);
    // Work along the hardening line from U_p to U_p + dU_p.
    out.plastic_work = dup * (in.fy + in.h * (up + half * dup));
    up = up + dup;
    fn = in.kn * (un - up);
  }
  if (fn < zero) fn = zero;

  // Shear: carry the old force into the current plane, keep its magnitude, turn it with the
  // pair's mean spin about n, then add the increment and cap at Coulomb.
  Vec3<T> fs = old.fs;
  const T m_old2 = norm2(fs);
  fs = fs - dot(fs, n) * n;
  const T m_new2 = norm2(fs);
  if (m_new2 > zero) fs = sqrt(m_old2 / m_new2) * fs;
  const T spin = half * dot(in.wi + in.wj, n) * in.dt;
  fs = fs - spin * cross(fs, n);
  fs = fs - (in.ks * in.dt) * vt;
  const T cap = in.mu * fn;
  const T fs2 = norm2(fs);
  if (fs2 > cap * cap) {
    const T m = sqrt(fs2);
    const T scale = cap / m;
    // The sliding force cap acts over the slip length (m - cap) / K_s.
    out.slip_work = in.ks > zero ? cap * (m - cap) / in.ks : zero;
    fs = scale * fs;
    out.slipped = true;
  }
  out.f = fn * n + fs;
  out.ti = -(li * cross(n, fs));
  out.tj = -(lj * cross(n, fs));
  out.hist = {fs, up, true};
  return out;
}

}  // namespace fracdem::kernels
