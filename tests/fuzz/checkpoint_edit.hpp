// A small scene with every kind of checkpoint state, and edits of a written checkpoint through
// the HDF5 C API: shared by tests/test_checkpoint.cpp and the checkpoint fuzz target. An edit
// either keeps the checksums true (recomputed, so that the validators and not the checksum
// must catch it) or leaves them stale (the checksum must).
#pragma once

#include <hdf5.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <random>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "core/io/checkpoint.hpp"
#include "core/io/h5_util.hpp"
#include "core/step/system.hpp"

namespace fracdem::test::ckpt {

// 5 x 4 x 3 slightly overlapping grains in a periodic box between a floor and a servo roof, two
// bonds of two bond models, friction and damping: pairs with shear history (across the
// periodic faces too), bonds and wall contacts appear within a few hundred steps.
inline core::System scene() {
  const double r = 0.5e-3, a = 1.998 * r;
  const int nx = 5, ny = 4, nz = 3;
  core::Material grain;
  grain.name = "grain";
  grain.density = 2650;
  grain.kn = 1e5;
  grain.ks = 5e4;
  grain.friction = 0.5;
  grain.damping = 0.1;
  core::Material strong = grain, weak = grain;
  strong.name = "strong";
  weak.name = "weak";
  core::System s;
  s.materials.materials = {grain, strong, weak};
  s.neighbors = core::NeighborSearch({0.01 * r, core::ReorderPolicy::every, 1});
  s.domain.lo = {0, 0, -0.01};
  s.domain.hi = {nx * a, ny * a, 0.02};
  s.domain.periodic_x = s.domain.periodic_y = true;
  core::BondModel sb, wb;
  sb.material_a = sb.material_b = 1;
  sb.kn_bar = 2e5 / (M_PI * r * r);
  sb.ks_bar = sb.kn_bar / 2;
  sb.gap_tolerance = 0.05;
  wb = sb;
  wb.material_a = wb.material_b = 2;
  wb.tensile_strength = 5e4;
  wb.cohesion = 5e4;
  s.materials.bond_models = {sb, wb};
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> jitter(-0.05, 0.05);
  for (int iz = 0; iz < nz; ++iz)
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix) {
        std::uint32_t mat = 0;
        if (iz == 0 && iy == 0 && ix <= 1) mat = 1;
        if (iz == 2 && iy == 2 && (ix == 1 || ix == 2)) mat = 2;
        const std::size_t k =
            s.particles.add((ix + 0.5) * a, (iy + 0.5) * a, r + a * iz, r, 2650, mat);
        s.particles.vx[k] = jitter(rng);
        s.particles.vy[k] = jitter(rng);
        s.particles.vz[k] = jitter(rng);
      }
  s.gravity = {0, 0, -9.81};
  core::Wall floor, roof;
  floor.name = "floor";
  floor.normal = {0, 0, 1};
  floor.friction = 0.3;
  roof.name = "roof";
  roof.point = {0, 0, r + a * (nz - 1) + 1.02 * r};
  roof.normal = {0, 0, -1};
  roof.friction = 0.3;
  roof.motion = core::WallMotion::servo;
  roof.area = floor.area = nx * a * ny * a;
  roof.target_stress = 2e3;
  roof.max_speed = 0.05;
  s.walls = {floor, roof};
  core::install_bonds(s);
  return s;
}

// The scene prepared and run for `steps` steps.
inline core::System run_scene(int steps, kernels::Precision precision = kernels::Precision::f64) {
  core::System s = scene();
  s.precision = precision;
  s.prepare();
  s.dt = 0.3 * core::critical_time_step(s);
  for (int k = 0; k < steps; ++k) s.advance();
  return s;
}

class File {
 public:
  explicit File(const std::filesystem::path& p)
      : id_(H5Fopen(p.c_str(), H5F_ACC_RDWR, H5P_DEFAULT)) {
    if (id_ < 0) throw std::runtime_error("cannot open " + p.string());
  }
  ~File() {
    if (id_ >= 0) H5Fclose(id_);
  }
  File(const File&) = delete;
  File& operator=(const File&) = delete;
  operator hid_t() const { return id_; }

 private:
  hid_t id_;
};

template <class T>
hid_t h5_type() {
  if constexpr (std::is_same_v<T, float>)
    return H5T_NATIVE_FLOAT;
  else
    return io::h5::native_type<T>();
}

inline std::vector<hsize_t> dims_of(hid_t f, const std::string& path) {
  const hid_t d = H5Dopen2(f, path.c_str(), H5P_DEFAULT);
  if (d < 0) throw std::runtime_error("no dataset " + path);
  const hid_t sp = H5Dget_space(d);
  const int rank = H5Sget_simple_extent_ndims(sp);
  std::vector<hsize_t> dims(rank > 0 ? static_cast<std::size_t>(rank) : 0);
  if (rank > 0) H5Sget_simple_extent_dims(sp, dims.data(), nullptr);
  H5Sclose(sp);
  H5Dclose(d);
  return dims;
}

template <class T>
std::vector<T> read(hid_t f, const std::string& path) {
  const std::vector<hsize_t> dims = dims_of(f, path);
  hsize_t n = 1;
  for (hsize_t d : dims) n *= d;
  std::vector<T> v(n);
  const hid_t d = H5Dopen2(f, path.c_str(), H5P_DEFAULT);
  if (n > 0 && H5Dread(d, h5_type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0) {
    H5Dclose(d);
    throw std::runtime_error("cannot read " + path);
  }
  H5Dclose(d);
  return v;
}

inline void write_i64_attr(hid_t obj, const char* name, std::int64_t v) {
  if (H5Aexists(obj, name) > 0) H5Adelete(obj, name);
  const hid_t sp = H5Screate(H5S_SCALAR);
  const hid_t a = H5Acreate2(obj, name, H5T_NATIVE_INT64, sp, H5P_DEFAULT, H5P_DEFAULT);
  H5Awrite(a, H5T_NATIVE_INT64, &v);
  H5Aclose(a);
  H5Sclose(sp);
}

inline std::string parent_of(const std::string& path) {
  const auto slash = path.rfind('/');
  return slash == 0 ? "/" : path.substr(0, slash);
}

// Recomputes the checksum over the attributes of the group at `group`.
inline void reseal_group(hid_t f, const std::string& group) {
  const hid_t g = H5Oopen(f, group.c_str(), H5P_DEFAULT);
  if (g < 0) throw std::runtime_error("no group " + group);
  write_i64_attr(g, io::k_attributes_checksum_attribute, io::attributes_checksum(g, group));
  H5Oclose(g);
}

// Replaces the dataset at `path` by `v` (recreated when its length or type changes), with its
// checksum recomputed when `reseal`, else kept as it was.
template <class T>
void write(hid_t f, const std::string& path, const std::vector<T>& v, bool reseal = true) {
  std::int64_t old_sum = 0;
  hid_t d = H5Dopen2(f, path.c_str(), H5P_DEFAULT);
  if (d < 0) throw std::runtime_error("no dataset " + path);
  if (H5Aexists(d, io::k_checksum_attribute) > 0) {
    const hid_t a = H5Aopen(d, io::k_checksum_attribute, H5P_DEFAULT);
    H5Aread(a, H5T_NATIVE_INT64, &old_sum);
    H5Aclose(a);
  }
  const hid_t type = H5Dget_type(d);
  const bool same_type = H5Tequal(type, h5_type<T>()) > 0;
  H5Tclose(type);
  const std::vector<hsize_t> dims = dims_of(f, path);
  if (!same_type || dims.size() != 1 || dims[0] != v.size()) {
    H5Dclose(d);
    H5Ldelete(f, path.c_str(), H5P_DEFAULT);
    const hsize_t n = v.size();
    const hid_t sp = H5Screate_simple(1, &n, nullptr);
    d = H5Dcreate2(f, path.c_str(), h5_type<T>(), sp, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    H5Sclose(sp);
  }
  if (!v.empty()) H5Dwrite(d, h5_type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  write_i64_attr(d, io::k_checksum_attribute,
                 reseal ? io::dataset_checksum(path, v.data(), v.size() * sizeof(T)) : old_sum);
  H5Dclose(d);
}

template <class T>
void set(hid_t f, const std::string& path, std::size_t index, T value, bool reseal = true) {
  std::vector<T> v = read<T>(f, path);
  if (index >= v.size()) throw std::runtime_error(path + " has no entry " + std::to_string(index));
  v[index] = value;
  write(f, path, v, reseal);
}

// Sets a scalar (or 3-vector) attribute of the object at `obj` and recomputes the group's
// attribute checksum.
inline void set_attr(hid_t f, const std::string& obj, const char* name, std::int64_t v) {
  const hid_t o = H5Oopen(f, obj.c_str(), H5P_DEFAULT);
  write_i64_attr(o, name, v);
  H5Oclose(o);
  reseal_group(f, obj);
}

inline void set_attr(hid_t f, const std::string& obj, const char* name,
                     const std::vector<double>& v) {
  const hid_t o = H5Oopen(f, obj.c_str(), H5P_DEFAULT);
  if (H5Aexists(o, name) > 0) H5Adelete(o, name);
  const hsize_t n = v.size();
  const hid_t sp = n == 1 ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr);
  const hid_t a = H5Acreate2(o, name, H5T_NATIVE_DOUBLE, sp, H5P_DEFAULT, H5P_DEFAULT);
  H5Awrite(a, H5T_NATIVE_DOUBLE, v.data());
  H5Aclose(a);
  H5Sclose(sp);
  H5Oclose(o);
  reseal_group(f, obj);
}

// Turns a checkpoint of format 5 into the format-4 layout: format 4 also held the gather index
// of the pairs and of the bonds (/pairs|bonds/csr_start, csr_entry: for particle q, entries
// [start[q], start[q + 1]) name 2 k + side of every item k touching q, side 0 for i, in
// ascending k), built here from i and j as version 4 built it, with its checksums.
inline void to_format_4(hid_t f) {
  std::int64_t count = 0;
  {
    const hid_t g = H5Gopen2(f, "/particles", H5P_DEFAULT);
    const hid_t a = H5Aopen(g, "count", H5P_DEFAULT);
    H5Aread(a, H5T_NATIVE_INT64, &count);
    H5Aclose(a);
    H5Gclose(g);
  }
  for (const std::string group : {"/pairs", "/bonds"}) {
    const std::vector<std::uint32_t> a = read<std::uint32_t>(f, group + "/i"),
                                     b = read<std::uint32_t>(f, group + "/j");
    std::vector<std::uint32_t> start(static_cast<std::size_t>(count) + 1, 0), entry(2 * a.size());
    for (std::size_t k = 0; k < a.size(); ++k) ++start[a[k] + 1], ++start[b[k] + 1];
    for (std::size_t q = 0; q + 1 < start.size(); ++q) start[q + 1] += start[q];
    std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
    for (std::size_t k = 0; k < a.size(); ++k) {
      entry[fill[a[k]]++] = static_cast<std::uint32_t>(2 * k);
      entry[fill[b[k]]++] = static_cast<std::uint32_t>(2 * k + 1);
    }
    for (const auto& [name, v] : {std::pair{"/csr_start", &start}, std::pair{"/csr_entry", &entry}}) {
      const std::string path = group + name;
      const hsize_t len = v->size();
      const hid_t sp = H5Screate_simple(1, &len, nullptr);
      H5Dclose(H5Dcreate2(f, path.c_str(), h5_type<std::uint32_t>(), sp, H5P_DEFAULT, H5P_DEFAULT,
                          H5P_DEFAULT));
      H5Sclose(sp);
      write(f, path, *v);
    }
  }
  set_attr(f, "/", "format_version", std::int64_t{4});
}

// File offset of the contiguous data of the dataset at `path` (HADDR_UNDEF when none).
inline haddr_t data_offset(const std::filesystem::path& file, const std::string& path) {
  File f(file);
  const hid_t d = H5Dopen2(f, path.c_str(), H5P_DEFAULT);
  const haddr_t at = H5Dget_offset(d);
  H5Dclose(d);
  return at;
}

// XORs the byte at `byte` of the dataset's data in the raw file with `mask`.
inline void flip_byte(const std::filesystem::path& file, const std::string& path, std::size_t byte,
                      unsigned char mask) {
  const haddr_t at = data_offset(file, path);
  if (at == HADDR_UNDEF) throw std::runtime_error(path + " has no data in the file");
  std::fstream io(file, std::ios::in | std::ios::out | std::ios::binary);
  io.seekg(static_cast<std::streamoff>(at + byte));
  char c = 0;
  io.read(&c, 1);
  c = static_cast<char>(c ^ static_cast<char>(mask));
  io.seekp(static_cast<std::streamoff>(at + byte));
  io.write(&c, 1);
}

}  // namespace fracdem::test::ckpt
