// Cement (parallel) bonds, structure of arrays (DESIGN §3.3, §6).
// Bond k joins particles i[k] and j[k] (storage indices, remapped at every reorder; the ids are
// the persistent record). Orientation is fixed at installation: n points from i to j, forces in
// the state are those on j. State: normal force N (tension +), shear force S, twisting moment T,
// bending moment B, plastic normal and shear displacements (DESIGN §3.4).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "core/model/aligned.hpp"
#include "core/model/domain.hpp"
#include "core/model/particles.hpp"
#include "core/model/state_column.hpp"

namespace fracdem::core {

struct BondList {
  AlignedVector<std::uint32_t> i, j;
  AlignedVector<ParticleId> id_i, id_j;
  AlignedVector<std::int8_t> sx, sy;
  AlignedVector<std::uint32_t> model;  // index into the bond-model table
  // The bond radius R̄ = λ̄ min(R_i, R_j) and the state, in float with precision "float"
  // (set_single), else in double: the float kernels compute with R̄ in float, so storing it so
  // changes none of their results (the double-side readers, Δt bound and energy, see the same
  // rounded R̄).
  StateColumn rbar;
  StateColumn n_force, s_x, s_y, s_z, t_moment, b_x, b_y, b_z;
  StateColumn up_n, up_s;
  StateColumn up_acc;  // Σ|Δu_p| of both springs, the ductility measure (§3.4)
  // Without bond plasticity (`plastic` false) up_n, up_s and up_acc are not stored: they are
  // empty, and read as 0.
  bool plastic = true;

  // Stores the plastic columns (zeros) or frees them (System::select_kernels decides).
  void set_plastic(bool with_plastic);
  // Stores the state in float (rounding it) or in double (System::fit_columns decides).
  void set_single(bool with_float);
  // The columns as the bond kernels see them; `broken` receives each bond's BondBreak code.
  kernels::BondView view(std::span<std::uint8_t> broken) {
    return {i,
            j,
            sx,
            sy,
            model,
            rbar.view(),
            n_force.view(),
            s_x.view(),
            s_y.view(),
            s_z.view(),
            t_moment.view(),
            b_x.view(),
            b_y.view(),
            b_z.view(),
            up_n.view(),
            up_s.view(),
            up_acc.view(),
            broken};
  }

  std::size_t size() const { return i.size(); }
  void add(std::uint32_t bi, std::uint32_t bj, const ParticleStore& p, std::uint32_t model_index,
           double bond_radius);
  // Keeps bond k where keep[k] != 0, preserving order.
  void compact(std::span<const std::uint8_t> keep);
  // Follows a particle reorder: new_of_old[old index] = new index.
  void remap(std::span<const std::uint32_t> new_of_old);
  // Sorts bonds by (min(i,j), max(i,j)) so that a bond sweep walks particles in memory order.
  void sort_for_locality();
  // Sets each bond's image shift to the minimum image (bonds are far shorter than half a box).
  void update_shifts(const ParticleStore& p, const Domain& d);

  template <class F, class G, class H>
  void for_each_column(F&& f_u32, G&& g_i8, H&& h_f64) {
    each_column(*this, f_u32, g_i8, h_f64);
  }
  template <class F, class G, class H>
  void for_each_column(F&& f_u32, G&& g_i8, H&& h_f64) const {
    each_column(*this, f_u32, g_i8, h_f64);
  }

 private:
  template <class Self, class F, class G, class H>
  static void each_column(Self& b, F& f_u32, G& g_i8, H& h_f64) {
    for (auto* c : {&b.i, &b.j, &b.id_i, &b.id_j, &b.model}) f_u32(*c);
    for (auto* c : {&b.sx, &b.sy}) g_i8(*c);
    for (auto* c : {&b.rbar, &b.n_force, &b.s_x, &b.s_y, &b.s_z, &b.t_moment, &b.b_x, &b.b_y,
                    &b.b_z, &b.up_n, &b.up_s, &b.up_acc})
      c->visit(h_f64);  // the stored vector, double or float; the plastic columns may be empty
  }
};

}  // namespace fracdem::core
