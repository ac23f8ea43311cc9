// The whole simulated state and the time-step loop (DESIGN §3.6, §6): particles, pair list
// with contact history, bonds, walls, materials, and the running energy account.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <vector>

#include "core/model/aligned.hpp"
#include "core/model/bonds.hpp"
#include "core/model/domain.hpp"
#include "core/model/materials.hpp"
#include "core/model/pairs.hpp"
#include "core/model/particles.hpp"
#include "core/model/walls.hpp"
#include "core/step/neighbor_search.hpp"
#include "core/step/parallel.hpp"
#include "kernels/dispatch.hpp"
#include "kernels/forces_scalar.hpp"

namespace fracdem::core {

// A run that went unstable: names the step and the particle, with a hint (DESIGN §8).
struct InstabilityError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Throws InstabilityError when a particle has a non-finite position or velocity, or has left
// the domain along any axis by more than one box length.
void check_stability(const ParticleStore& p, const Domain& d, std::uint64_t step);

enum class CrackMode : std::uint8_t { tensile = 1, shear = 2, ductile = 3 };

struct Crack {
  double time;
  std::array<double, 3> position;  // bond centre at the break
  CrackMode mode;
  ParticleId id_i, id_j;
};

// Running energy account [J]. Balance: initial total + work_in = total + dissipated.
struct Energy {
  double kinetic = 0, elastic_contact = 0, elastic_bond = 0, elastic_wall = 0;
  double work_gravity = 0, work_walls = 0, work_boundary = 0;
  double damping = 0, friction = 0, plastic = 0, bond_break = 0;

  double total() const { return kinetic + elastic_contact + elastic_bond + elastic_wall; }
  double work_in() const { return work_gravity + work_walls + work_boundary; }
  double dissipated() const { return damping + friction + plastic + bond_break; }
};

// What the last force pass summed for the mean contact force (core/measure/measure.hpp): |F| over
// the loaded contacts and the intact bonds, and their counts.
struct ForceSums {
  double contact = 0, bond = 0;
  std::size_t contacts = 0, bonds = 0;
};

// A constant external force and moment on one particle, named by its stable id (indices change
// at reorders). Added to the unbalanced force before damping, as a boundary load (e.g. a tip
// load on a beam); its work is counted in Energy::work_boundary.
struct ExternalLoad {
  ParticleId id;
  std::array<double, 3> force{0, 0, 0};
  std::array<double, 3> moment{0, 0, 0};
};

struct StepCounters {
  std::size_t contacts = 0, sliding = 0, bonds_broken_step = 0;
};

struct System {
  Domain domain;
  ParticleStore particles;
  MaterialTable materials;
  BondList bonds;
  PairList pairs;
  std::vector<Wall> walls;
  std::vector<ExternalLoad> loads;
  NeighborSearch neighbors{NeighborSettings{}};
  std::array<double, 3> gravity{0, 0, 0};
  double dt = 0.0;
  double time = 0.0;
  std::uint64_t step = 0;
  bool track_energy = true;
  // Keep the sticky yielded flag of shale particles (core/step/yield_flag.hpp). Costs one scan of
  // the contact plastic overlaps per step when contacts can yield, of the bond plastic
  // displacements when bonds can yield or break; nothing in a scene without shale.
  bool track_plastic_zone = true;
  // Store the spin and torque columns and integrate the rotational degrees of freedom even in a
  // scene where nothing can make a torque or a spin (scene_features), as every scene did before
  // those columns were dropped: for tests that compare the two ways bit for bit.
  bool keep_rotation = false;
  // Store the pairs' shear history (F_s, zeros) even without friction, as every scene did before
  // it was dropped: for tests that compare the two ways bit for bit.
  bool keep_shear_history = false;
  Energy energy;
  std::vector<Crack> cracks;
  std::size_t bonds_broken = 0;
  StepCounters counters;

  // Kernel choice: "" takes $FRACDEM_KERNEL, else the widest instruction set the CPU has;
  // "scalar", "avx2", "avx512" or "auto" force it. Precision of the force kernels.
  std::string kernel_request;
  kernels::Precision precision = kernels::Precision::f64;
  kernels::KernelSet kernel_set;  // chosen by prepare() from the scene's features
  kernels::BondTableStore bond_tables;

  // Per-material tables derived from `materials` for the kernels.
  std::vector<double> kn_const, kn_per_r, ks_const, ks_per_r, damping;
  // The contact kernels' view of those tables and the material table.
  kernels::ContactTables contact_tables() const {
    return {kn_const,
            kn_per_r,
            ks_const,
            ks_per_r,
            materials.friction,
            materials.yield_stress,
            materials.hardening,
            materials.n};
  }

  ForceSums force_sums;
  // Particles per force block (core/step/force_blocks.hpp). Any fixed value gives results
  // independent of the thread count; tests lower it to exercise many blocks on small scenes.
  std::size_t force_block = k_force_block;

  // Scratch, sized by prepare()/step().
  AlignedVector<std::uint8_t> bond_broken;
  AlignedVector<double> dfx, dfy, dfz, dtx, dty, dtz;

  // Finalizes materials, derives the kernel tables, builds neighbours and computes the first
  // forces, so that step() can start with a half-kick. Call after the scene is assembled.
  void prepare();
  // Derives the scene's features and picks the kernels (prepare() does it; call it again when
  // a material changes between stages, e.g. friction switched on).
  void select_kernels();
  // Stores only the state columns the chosen kernels use (select_kernels() does it; a restored
  // checkpoint, read with every column, calls it again): no pair shear history without
  // friction, no plastic columns without plasticity, no spin, torque or rotational damping
  // columns without rotation.
  void fit_columns();
  // Whether prepare() has run.
  bool prepared() const { return prepared_; }
  // Bytes held by the particle, pair and bond columns and the damping scratch (capacity), the
  // state that grows with the scene.
  std::size_t column_bytes() const;
  // Up to `steps` velocity-Verlet steps (DESIGN §3.6), bitwise the same as as many calls of
  // advance(1); between two of them the end of one step and the start of the next run in one
  // pass over the particles (nothing may change the system in between). With `stop`, it is
  // asked after each step's forces, with time and step already those at the step's end, and a
  // true answer makes that step the last; it may read time, step, the walls and the bond
  // counts, which are final there, but not the particles' velocities (half a kick behind).
  // Returns the number of steps taken.
  std::uint64_t advance(std::uint64_t steps = 1, const std::function<bool(const System&)>& stop = {});
  // Recomputes kinetic and elastic energies into `energy` from the current state.
  void update_energy();

 private:
  void compute_forces();
  std::vector<kernels::DeferredForces> deferred_;  // scratch of the force blocks
  void damp_all();
  kernels::KickWork kick_all(double h);
  kernels::KickWork kick_drift_all(double h, const kernels::DriftView& dv);
  kernels::KickWork damp_kick_all(double h);
  kernels::FusedWork fused_all(double h, const kernels::DriftView& dv);
  template <class Pass>
  kernels::KickWork integration_pass(Pass&& pass);
  bool has_damping() const;
  void rebuild_neighbors();
  bool walls_need_rebuild() const;
  // Index of each load's particle; refreshed at every neighbour rebuild (the only reorder).
  std::uint32_t load_index(ParticleId id) const;
  std::vector<std::uint32_t> index_of_id_;
  bool prepared_ = false;
  bool has_prescribed_ = false;      // any prescribed-velocity particle (set by prepare())
  std::vector<std::uint8_t> shale_;  // per material: takes part in a bond model
  bool any_shale_ = false;
};

// Read-only kernel view of the real particles' columns.
kernels::ParticleView particle_view(const ParticleStore& p);

// The kernel features a scene needs (DESIGN §6): friction if any material has it, plasticity
// if any yield stress is finite, periodic if the domain is; rotation if anything can make a
// torque or a spin: friction (of the grains, which a wall's friction needs too: it takes the
// smaller), a bond, an external moment, a particle with a spin (initial or prescribed), or
// keep_rotation.
kernels::SceneFeatures scene_features(const System& s);

// Installs bonds between particle pairs whose materials have a bond model and whose gap is at
// most g_tol * min(R_i, R_j) (DESIGN §3.3). Returns the number installed. On a prepared
// system it chooses the kernels again (bonds need the rotation columns).
std::size_t install_bonds(System& s);

// Critical time step 2/√λ, λ a node-split (scaled Gershgorin) bound on ω_max² of the mass-scaled
// stiffness (DESIGN §3.7) over the bonds, the pair list (touching or within the skin) and the
// wall contacts, and at least each grain's worst single contact with any grain group or wall.
double critical_time_step(const System& s);

}  // namespace fracdem::core
