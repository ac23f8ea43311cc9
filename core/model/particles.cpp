#include "core/model/particles.hpp"

#include <algorithm>
#include <numbers>
#include <stdexcept>
#include <type_traits>

#include "core/step/parallel.hpp"

namespace fracdem::core {

void ParticleStore::resize_padded(std::size_t n) {
  const std::size_t np = core::padded_size(n);
  for_each_column([&](auto& c) { c.resize(np, 0.0); }, [&](auto& c) { c.resize(np, 0u); });
  // New padding slots (and slots freed by a shrink) become inert.
  for (std::size_t k = n; k < np; ++k) {
    flags[k] = k_padding | k_fixed;
    radius[k] = inv_mass[k] = inv_inertia[k] = 0.0;
    id[k] = 0xffffffffu;
  }
  n_ = n;
}

std::size_t ParticleStore::add(double px, double py, double pz, double r, double density,
                               std::uint32_t mat, std::uint32_t particle_flags) {
  if (!(r > 0.0)) throw std::invalid_argument("particle radius must be > 0");
  if (!(density > 0.0)) throw std::invalid_argument("particle density must be > 0");
  const std::size_t k = n_;
  resize_padded(n_ + 1);
  x[k] = px;
  y[k] = py;
  z[k] = pz;
  vx[k] = vy[k] = vz[k] = 0.0;
  fx[k] = fy[k] = fz[k] = 0.0;
  if (rotation_) wx[k] = wy[k] = wz[k] = tx[k] = ty[k] = tz[k] = 0.0;
  radius[k] = r;
  const double mass = density * 4.0 / 3.0 * std::numbers::pi * r * r * r;
  inv_mass[k] = 1.0 / mass;
  inv_inertia[k] = 1.0 / (0.4 * mass * r * r);
  material[k] = mat;
  id[k] = next_id_++;
  flags[k] = particle_flags;
  return k;
}

void ParticleStore::set_rotation(bool with_rotation) {
  rotation_ = with_rotation;
  for (auto* c : {&wx, &wy, &wz, &tx, &ty, &tz}) {
    if (rotation_)
      c->resize(padded_size(), 0.0);
    else
      AlignedVector<double>().swap(*c);
  }
}

void ParticleStore::clear() {
  resize_padded(0);
  next_id_ = 0;
}

void ParticleStore::permute(std::span<const std::uint32_t> perm) {
  if (perm.size() != n_)
    throw std::invalid_argument("permutation size differs from particle count");
  // One scratch column per type, swapped with each column in turn: every column after the
  // first reuses the buffer the one before it gave up (a fresh buffer per column would fault in
  // its pages at every reorder, ~21 x 16 MB at 2M particles). A buffer of another capacity is
  // not passed on: every column keeps its own capacity, so what a scene allocates does not
  // depend on which columns it stores or in which order they are visited.
  AlignedVector<double> tmp_d;
  AlignedVector<std::uint32_t> tmp_u;
  auto apply = [&](auto& col, auto& tmp) {
    if (tmp.capacity() != col.capacity()) {
      std::remove_reference_t<decltype(tmp)> fresh;
      fresh.reserve(col.capacity());
      tmp.swap(fresh);
    }
    tmp.resize(col.size());
    for_blocks(n_, [&](std::size_t b, std::size_t e) {
      for (std::size_t k = b; k < e; ++k) tmp[k] = col[perm[k]];
    });
    std::copy(col.begin() + n_, col.end(), tmp.begin() + n_);  // the padding entries
    col.swap(tmp);
  };
  for_each_column([&](auto& c) { apply(c, tmp_d); }, [&](auto& c) { apply(c, tmp_u); });
}

}  // namespace fracdem::core
