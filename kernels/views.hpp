// Span views of the SoA columns that the force and integration kernels read and write
// (STYLE.md 2: kernels see spans, never containers).
#pragma once

#include <bit>
#include <cstdint>
#include <span>
#include <type_traits>
#include <vector>

#include "core/model/materials.hpp"

namespace fracdem::kernels {

using cspan = std::span<const double>;
using mspan = std::span<double>;

struct ParticleView {
  cspan x, y, z, vx, vy, vz, wx, wy, wz, radius;
  std::span<const std::uint32_t> material;
};

// A per-item state column (core/model/state_column.hpp): double for the double kernels, float
// for the float ones (the other span is empty). The kernels read and write the span of their
// own number type, as<Real>(); a column a kernel does not use may be empty.
struct StateSpan {
  std::span<double> d;
  std::span<float> f;
  template <class Real>
  std::span<Real> as() const {
    if constexpr (std::is_same_v<Real, float>)
      return f;
    else
      return d;
  }
  template <class Real>
  Real at(std::size_t k) const {
    return as<Real>()[k];
  }
  // Entries [begin, begin + n) (an empty span stays empty).
  StateSpan sub(std::size_t begin, std::size_t n) const {
    return {d.empty() ? d : d.subspan(begin, n), f.empty() ? f : f.subspan(begin, n)};
  }
};

struct PairView {
  std::span<const std::uint32_t> i, j;
  std::span<const std::int8_t> sx, sy;
  StateSpan fs_x, fs_y, fs_z, u_p;
  std::span<std::uint8_t> active;
};

// Per-particle force and torque columns.
struct ParticleForces {
  mspan fx, fy, fz, tx, ty, tz;
  // Particle q's force += v[0..3) and, with `torques`, its torque += v[3..6).
  void add(std::size_t q, const double* v, bool torques) const {
    fx[q] += v[0];
    fy[q] += v[1];
    fz[q] += v[2];
    if (!torques) return;
    tx[q] += v[3];
    ty[q] += v[4];
    tz[q] += v[5];
  }
};

// Contributions of one block's items to particles the block does not own, in the order the
// block made them (item order; end i, then end j), kept apart by the receiving particle's
// block (q / block): a bucket per receiving block, each in that order. The caller adds them
// after every block has run, receiving block by receiving block (in parallel), each from the
// lists in block order, so each particle's sum has one order whatever the thread count, and a
// receiving block's force lines stay in cache while it takes its entries.
struct DeferredForces {
  struct Entry {
    std::uint32_t q;  // the receiving particle
    double v[6];      // force x y z, torque x y z
  };
  struct Bucket {
    std::uint32_t block = 0;  // the receiving block
    std::vector<Entry> entries;
  };
  // Starts an empty list for receiving blocks of `block_size` particles; keeps the buckets'
  // storage for the next step.
  void clear(std::size_t block_size) {
    block_ = block_size;
    shift_ = std::has_single_bit(block_size) ? std::countr_zero(block_size) : -1;
    for (std::size_t b = 0; b < used_; ++b) buckets_[b].entries.clear();
    used_ = 0;
    last_ = 0;
  }
  // Appends an entry to its receiving block's bucket: the last one used, else found by a
  // linear search (a block of a Morton-ordered list feeds a handful of receiving blocks).
  // The six values by value: a pointer version (88e5773, reverted) changed the kernels'
  // inlining, +13 % instructions in the scalar bond kernel and 3x the AVX2 scatter's code.
  void push(std::uint32_t q, double f0, double f1, double f2, double m0, double m1, double m2) {
    // Nothing to find while q stays in the last bucket's block (unsigned: q below it too).
    if (used_ == 0 || q - last_first_ >= block_) {
      const std::size_t rb = shift_ >= 0 ? q >> shift_ : q / block_;
      last_ = find(static_cast<std::uint32_t>(rb));
      last_first_ = rb * block_;
    }
    buckets_[last_].entries.push_back({q, {f0, f1, f2, m0, m1, m2}});
  }
  std::span<const Bucket> buckets() const { return {buckets_.data(), used_}; }
  std::size_t size() const {
    std::size_t n = 0;
    for (const Bucket& b : buckets()) n += b.entries.size();
    return n;
  }

 private:
  std::size_t find(std::uint32_t rb) {
    for (std::size_t b = 0; b < used_; ++b)
      if (buckets_[b].block == rb) return b;
    if (used_ == buckets_.size()) buckets_.emplace_back();
    buckets_[used_].block = rb;
    return used_++;
  }
  std::vector<Bucket> buckets_;
  std::size_t used_ = 0, last_ = 0;
  std::size_t last_first_ = 0;                // first particle of bucket last_'s block
  std::size_t block_ = ~std::size_t{0} >> 1;  // one bucket unless clear() says otherwise
  int shift_ = -1;                            // log2(block_) when a power of two
};

// Where a force kernel adds its items' forces and moments (DESIGN §6): straight into the
// particle columns for the particles [own_begin, own_end) its block owns, item by item in item
// order (i receives -f and its moment, then j receives f and its moment), and to `deferred`
// for every other particle. Without `torques` (contacts without friction) no moment is added.
struct ForceSink {
  ParticleForces f;
  std::size_t own_begin = 0, own_end = 0;
  DeferredForces* deferred = nullptr;
  bool torques = true;
  // A full (both-direction) list, each item stored once per end: add only end self_side[k]
  // (0: i, 1: j) of item k (empty: both ends). Measured against the half list (bench).
  std::span<const std::uint8_t> self_side = {};
  // The owned particles' sums are zero when the kernel starts (the step's first list).
  bool zeroed = false;
};

// Per-material stiffness (k = k_const + k_per_r * R) and per-pair mixed constants.
struct ContactTables {
  cspan kn_const, kn_per_r, ks_const, ks_per_r;
  cspan friction, yield_stress, hardening;  // n_mat x n_mat
  std::size_t n_mat = 1;
};

// Per bond-model constants (DESIGN §3.3–3.4), one entry per model, as the kernels need them:
// stiffness given directly (kn_bar, ks_bar) or through a modulus (kn_bar = E/(R_i+R_j),
// ks_bar = kn_bar/ratio when modulus > 0); strengths in Pa; tan of the friction angle.
struct BondTables {
  cspan kn_bar, ks_bar, modulus, ratio;
  cspan sigma_c, cohesion, tan_phi, beta;
  cspan yield_t, yield_c, yield_s, hardening, ductility;
};

struct BondView {
  std::span<const std::uint32_t> i, j;
  std::span<const std::int8_t> sx, sy;
  std::span<const std::uint32_t> model;
  StateSpan rbar;  // stored like the state: in float with precision "float"
  StateSpan n_force, s_x, s_y, s_z, t_moment, b_x, b_y, b_z, up_n, up_s, up_acc;
  std::span<std::uint8_t> broken;  // out: BondBreak code per bond
};

// force_sum: the sum of |F| over the loaded contacts (intact bonds), for the mean contact force
// of the unbalanced-force ratio (core/measure/measure.hpp).
struct ContactStats {
  double slip_work = 0, plastic_work = 0, force_sum = 0;
  std::size_t in_contact = 0, sliding = 0;
};

// contact: the contact statistics of the bonded pairs, whose law the bond kernel runs.
struct BondStats {
  double plastic_work = 0, force_sum = 0;
  std::size_t broken = 0;
  ContactStats contact;
};

}  // namespace fracdem::kernels
