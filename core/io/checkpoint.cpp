#include "core/io/checkpoint.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <optional>
#include <span>
#include <stdexcept>
#include <string_view>
#include <system_error>
#include <type_traits>

#include "core/io/h5_util.hpp"
#include "core/io/input_error.hpp"
#include "core/step/yield_flag.hpp"

namespace fracdem::io {

namespace {

constexpr const char* k_format = "fracdem checkpoint";
// 2: torque outputs interleaved by gather code (tx, ty, tz of length 2 n).
// 3: a checksum on every dataset and over every group's attributes; validated on load.
// 4: force sums instead of per-item outputs.
// 5: no gather index (/pairs and /bonds lose csr_start and csr_entry). Version 4 is still read:
//    its gather datasets are a function of i and j that nothing uses, and are ignored.
constexpr std::int64_t k_format_version = 5;
constexpr std::int64_t k_oldest_read_version = 4;
// Attribute names of the checksums: on each dataset, over the data; on each group, over its
// other attributes.
constexpr const char* k_data_checksum = k_checksum_attribute;
constexpr const char* k_attr_checksum = k_attributes_checksum_attribute;

// Column lists written once for reading and writing; P is const for writing.
template <class P, class F>
void particle_columns(P& p, F&& f) {
  f("x", p.x), f("y", p.y), f("z", p.z);
  f("vx", p.vx), f("vy", p.vy), f("vz", p.vz);
  f("wx", p.wx), f("wy", p.wy), f("wz", p.wz);
  f("fx", p.fx), f("fy", p.fy), f("fz", p.fz);
  f("tx", p.tx), f("ty", p.ty), f("tz", p.tz);
  f("radius", p.radius), f("inv_mass", p.inv_mass), f("inv_inertia", p.inv_inertia);
  f("material", p.material), f("id", p.id), f("flags", p.flags);
}

template <class L, class F>
void pair_columns(L& c, F&& f) {
  f("i", c.i), f("j", c.j), f("sx", c.sx), f("sy", c.sy);
  f("fs_x", c.fs_x), f("fs_y", c.fs_y), f("fs_z", c.fs_z), f("u_p", c.u_p), f("active", c.active);
}

template <class B, class F>
void bond_columns(B& b, F&& f) {
  f("i", b.i), f("j", b.j), f("id_i", b.id_i), f("id_j", b.id_j), f("sx", b.sx), f("sy", b.sy);
  f("model", b.model), f("rbar", b.rbar), f("n_force", b.n_force);
  f("s_x", b.s_x), f("s_y", b.s_y), f("s_z", b.s_z), f("t_moment", b.t_moment);
  f("b_x", b.b_x), f("b_y", b.b_y), f("b_z", b.b_z), f("up_n", b.up_n), f("up_s", b.up_s);
  f("up_acc", b.up_acc);
}

template <class S, class F>
void scratch_columns(S& s, F&& f) {
  f("dfx", s.dfx), f("dfy", s.dfy), f("dfz", s.dfz), f("dtx", s.dtx), f("dty", s.dty),
      f("dtz", s.dtz);
}

// The System's damping columns, read before the System is touched.
struct DampingScratch {
  core::AlignedVector<double> dfx, dfy, dfz, dtx, dty, dtz;
};

template <class E, class F>
void energy_fields(E& e, F&& f) {
  f("kinetic", e.kinetic), f("elastic_contact", e.elastic_contact);
  f("elastic_bond", e.elastic_bond), f("elastic_wall", e.elastic_wall);
  f("work_gravity", e.work_gravity), f("work_walls", e.work_walls);
  f("work_boundary", e.work_boundary), f("damping", e.damping), f("friction", e.friction);
  f("plastic", e.plastic), f("bond_break", e.bond_break);
}

// Scalar and 3-vector fields of a wall; the contact lists are columns.
template <class W, class F, class G>
void wall_fields(W& w, F&& scalar, G&& vec3) {
  vec3("point", w.point), vec3("normal", w.normal);
  scalar("kn", w.kn), scalar("ks", w.ks), scalar("friction", w.friction);
  vec3("velocity", w.velocity);
  scalar("target_stress", w.target_stress), scalar("area", w.area);
  scalar("servo_fraction", w.servo_fraction), scalar("max_speed", w.max_speed);
  vec3("force", w.force), scalar("stress", w.stress);
  scalar("contact_stiffness", w.contact_stiffness);
  vec3("displacement", w.displacement), vec3("moved_since_build", w.moved_since_build);
}

template <class W, class F>
void wall_columns(W& w, F&& f) {
  f("idx", w.idx), f("ids", w.ids), f("fs_x", w.fs_x), f("fs_y", w.fs_y), f("fs_z", w.fs_z);
  f("active", w.active);
}

struct Fnv {
  std::uint64_t h = 1469598103934665603ull;
  void bytes(const void* p, std::size_t n) {
    const auto* c = static_cast<const unsigned char*>(p);
    for (std::size_t k = 0; k < n; ++k) h = (h ^ c[k]) * 1099511628211ull;
  }
  void operator()(double v) { bytes(&v, sizeof v); }
  void operator()(std::uint32_t v) { bytes(&v, sizeof v); }
  void operator()(const std::string& s) {
    const std::uint64_t n = s.size();
    bytes(&n, sizeof n);
    bytes(s.data(), s.size());
  }
};

// The checksum of the stored state: FNV-1a over 8-byte words, then murmur3's finalizer. For a
// given word each step h -> (h ^ w) * P is a bijection of h (P is odd), and so is the
// finalizer, so two inputs of one length that differ within a single aligned word never hash
// alike: one flipped bit or byte is always found. Word by word it runs at several GB/s, a small
// cost beside writing the file.
class Checksum {
 public:
  void bytes(const void* p, std::size_t n) {
    word(n);
    const auto* c = static_cast<const unsigned char*>(p);
    std::size_t k = 0;
    for (; k + 8 <= n; k += 8) {
      std::uint64_t w;
      std::memcpy(&w, c + k, 8);
      word(w);
    }
    if (k < n) {
      std::uint64_t w = 0;
      std::memcpy(&w, c + k, n - k);
      word(w);
    }
  }
  void text(std::string_view s) { bytes(s.data(), s.size()); }
  std::int64_t value() const {
    std::uint64_t h = h_;
    h ^= h >> 33;
    h *= 0xff51afd7ed558ccdull;
    h ^= h >> 33;
    h *= 0xc4ceb9fe1a85ec53ull;
    h ^= h >> 33;
    return std::bit_cast<std::int64_t>(h);
  }

 private:
  void word(std::uint64_t w) { h_ = (h_ ^ w) * 1099511628211ull; }
  std::uint64_t h_ = 1469598103934665603ull;
};

std::string child(const std::string& parent, const std::string& name) {
  return parent == "/" ? "/" + name : parent + "/" + name;
}

// Over the path (a dataset moved elsewhere does not pass for the one it replaces) and the data.
std::int64_t column_checksum(const std::string& path, const void* data, std::size_t bytes) {
  Checksum c;
  c.text(path);
  c.bytes(data, bytes);
  return c.value();
}

// Over the names and stored bytes of every attribute of `obj` but the checksum itself.
std::int64_t attributes_checksum(hid_t obj, const std::string& path, hsize_t max_bytes) {
  Checksum c;
  c.text(path);
  for (const std::string& name : h5::attr_names_by_name(obj)) {
    if (name == k_attr_checksum) continue;
    c.text(name);
    const std::vector<unsigned char> b = h5::read_attr_bytes(obj, name, max_bytes);
    c.bytes(b.data(), b.size());
  }
  return c.value();
}

template <class Vec>
void put_column(hid_t g, const std::string& group, const char* name, const Vec& v) {
  h5::write_column(g, name, v);
  h5::Handle d = h5::open_dataset(g, name);
  h5::write_attr(
      d, k_data_checksum,
      column_checksum(child(group, name), v.data(), v.size() * sizeof(typename Vec::value_type)));
}

// Written after the last attribute of the group.
void seal(hid_t obj, const std::string& path) {
  h5::write_attr(obj, k_attr_checksum,
                 attributes_checksum(obj, path, std::numeric_limits<hsize_t>::max()));
}

std::string wall_group(std::size_t k) {
  char buf[24];  // room for any size_t
  std::snprintf(buf, sizeof buf, "%03zu", k);
  return buf;
}

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}
template <class T>
std::string num(T v) requires std::is_integral_v<T> {
  return std::to_string(+v);
}

template <class T>
const char* type_name() {
  if constexpr (std::is_same_v<T, double>)
    return "float64";
  else if constexpr (std::is_same_v<T, std::uint32_t>)
    return "uint32";
  else if constexpr (std::is_same_v<T, std::int8_t>)
    return "int8";
  else if constexpr (std::is_same_v<T, std::uint8_t>)
    return "uint8";
  else
    static_assert(sizeof(T) == 0, "no name for T");
}

// An open group and its path in the file, for messages.
struct Node {
  h5::Handle h;
  std::string path;
  operator hid_t() const { return h; }
};

// Reads a checkpoint as untrusted input (DESIGN §8): every size is checked against the file
// before it is allocated, every dataset against its checksum, and every refusal is an
// InputError naming the file, the dataset or attribute and the reason.
class Reader {
 public:
  explicit Reader(std::filesystem::path path) : path_(std::move(path)) {}

  [[noreturn]] void refuse(const std::string& where, const std::string& why) const {
    throw core::InputError("checkpoint '" + path_.string() + "': " + where + ": " + why);
  }
  [[noreturn]] void mismatch(const std::string& what) const {
    throw core::InputError("checkpoint '" + path_.string() + "' does not fit this case: " + what);
  }

  // Opens the file, checks its format and version and verifies the root's attributes.
  Node open_file() {
    // Not a FIFO or a device (opening one would block or read garbage): a regular file only.
    const int fd = ::open(path_.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0)
      throw core::InputError("cannot read checkpoint '" + path_.string() +
                             "': " + std::strerror(errno));
    struct stat st {};
    const bool regular = ::fstat(fd, &st) == 0 && S_ISREG(st.st_mode);
    ::close(fd);
    if (!regular)
      throw core::InputError("checkpoint '" + path_.string() + "' is not a regular file");
    Node f{{}, "/"};
    try {
      f.h = h5::open_file_readonly(path_);
      file_size_ = h5::file_size(f);
    } catch (const core::InputError&) {
      throw;
    } catch (const std::runtime_error& e) {
      throw core::InputError("checkpoint '" + path_.string() +
                             "' is not a readable HDF5 file: " + e.what());
    }
    if (!guard("the root group", [&] { return h5::attr_exists(f, "format"); }) ||
        text(f, "format") != k_format)
      throw core::InputError("'" + path_.string() + "' is not a fracdem checkpoint");
    const std::int64_t version = integer(f, "format_version", INT64_MIN, INT64_MAX);
    if (version < k_oldest_read_version || version > k_format_version)
      throw core::InputError("checkpoint '" + path_.string() + "' has format version " +
                             std::to_string(version) + ", this build reads versions " +
                             std::to_string(k_oldest_read_version) + " to " +
                             std::to_string(k_format_version) +
                             " (resume with the build that wrote it, or start the run again)");
    verify_attributes(f);
    return f;
  }

  Node group(const Node& parent, const std::string& name) const {
    Node g{{}, child(parent.path, name)};
    g.h = guard("group " + g.path, [&] { return h5::open_group(parent, name); });
    verify_attributes(g);
    return g;
  }

  void verify_attributes(const Node& g) const {
    const std::string where = (g.path == "/" ? "the root group" : "group " + g.path);
    const std::int64_t saved = integer(g, k_attr_checksum, INT64_MIN, INT64_MAX);
    const std::int64_t now =
        guard(where, [&] { return attributes_checksum(g, g.path, file_size_); });
    if (now != saved)
      refuse(where, "the checksum over its attributes does not match: the file is damaged");
  }

  // The length of a column, after checking its shape, type and that the file holds its data.
  template <class T>
  std::size_t length(const Node& g, const std::string& name) const {
    const std::string where = "dataset " + child(g.path, name);
    const h5::DatasetInfo info =
        guard(where, [&] { return h5::dataset_info(g, name, h5::native_type<T>()); });
    if (info.dims.size() != 1)
      refuse(where, "has rank " + std::to_string(info.dims.size()) + ", expected a column");
    if (!info.type_equal) refuse(where, std::string("is not stored as ") + type_name<T>());
    const hsize_t len = info.dims[0];
    if (len > file_size_ / sizeof(T) || info.storage_bytes != len * sizeof(T))
      refuse(where, "declares " + std::to_string(len) + " entries, but the file holds " +
                        std::to_string(info.storage_bytes) + " bytes of its data");
    return static_cast<std::size_t>(len);
  }

  // A state column is read in double; System::fit_columns stores it as the run needs.
  void column(const Node& g, const std::string& name, core::StateColumn& out,
              std::optional<std::size_t> expected = std::nullopt,
              const std::string& why = "") const {
    out.set_single(false);
    column(g, name, out.doubles(), expected, why);
  }

  // Reads a column of `expected` entries (any length when not given) and verifies its checksum.
  template <class Vec>
  void column(const Node& g, const std::string& name, Vec& out,
              std::optional<std::size_t> expected = std::nullopt,
              const std::string& why = "") const {
    using T = typename Vec::value_type;
    const std::string path = child(g.path, name), where = "dataset " + path;
    const std::size_t len = length<T>(g, name);
    if (expected && len != *expected)
      refuse(where, "has " + std::to_string(len) + " entries, expected " +
                        std::to_string(*expected) + why);
    out.resize(len);
    const std::int64_t saved = guard(where, [&] {
      if (len > 0) h5::read_raw(g, name, h5::native_type<T>(), out.data());
      h5::Handle d = h5::open_dataset(g, name);
      if (!h5::attr_exists(d, k_data_checksum))
        throw std::runtime_error("it has no checksum attribute");
      if (h5::attr_class(d, k_data_checksum) != H5T_INTEGER)
        throw std::runtime_error("its checksum attribute is not an integer");
      return h5::read_attr_int(d, k_data_checksum);
    });
    if (column_checksum(path, out.data(), len * sizeof(T)) != saved)
      refuse(where, "the checksum over its data does not match: the file is damaged");
  }

  std::int64_t integer(const Node& g, const std::string& name, std::int64_t lo,
                       std::int64_t hi) const {
    const std::string where = "attribute " + child(g.path, name);
    const std::int64_t v = guard(where, [&] {
      if (h5::attr_class(g, name) != H5T_INTEGER) throw std::runtime_error("not an integer");
      return h5::read_attr_int(g, name);
    });
    if (v < lo || v > hi)
      refuse(where, "= " + std::to_string(v) + " is out of range [" + std::to_string(lo) + ", " +
                        std::to_string(hi) + "]");
    return v;
  }

  // A finite number (or +infinity too with allow_inf: "no limit" values such as a wall's k_n).
  double real(const Node& g, const std::string& name, bool allow_inf = false) const {
    const std::string where = "attribute " + child(g.path, name);
    const double v = guard(where, [&] {
      if (h5::attr_class(g, name) != H5T_FLOAT) throw std::runtime_error("not a number");
      return h5::read_attr_double(g, name);
    });
    if (!(std::isfinite(v) || (allow_inf && v == core::k_inf)))
      refuse(where, "= " + num(v) + " is not finite");
    return v;
  }

  std::array<double, 3> vec3(const Node& g, const std::string& name) const {
    const std::string where = "attribute " + child(g.path, name);
    const std::vector<double> v = guard(where, [&] {
      if (h5::attr_class(g, name) != H5T_FLOAT) throw std::runtime_error("not a number");
      return h5::read_attr_doubles(g, name);
    });
    if (v.size() != 3) refuse(where, "has " + std::to_string(v.size()) + " values, expected 3");
    for (double c : v)
      if (!std::isfinite(c)) refuse(where, "holds " + num(c) + ", not a finite number");
    return {v[0], v[1], v[2]};
  }

  std::string text(const Node& g, const std::string& name) const {
    const std::string where = "attribute " + child(g.path, name);
    const std::vector<unsigned char> b = guard(where, [&] {
      if (h5::attr_class(g, name) != H5T_STRING) throw std::runtime_error("not a string");
      return h5::read_attr_bytes(g, name, file_size_);
    });
    std::string s(b.begin(), b.end());
    s.resize(s.find_last_not_of('\0') + 1);
    return s;
  }

  // The group's attributes but its checksum.
  AttributeList attributes(const Node& g) const {
    AttributeList list = guard("group " + g.path, [&] { return h5::read_attribute_list(g); });
    std::erase_if(list, [](const auto& kv) { return kv.first == k_attr_checksum; });
    return list;
  }

  // Runs f, turning a library failure into a refusal naming `where`.
  template <class F>
  auto guard(const std::string& where, F&& f) const -> decltype(f()) {
    try {
      return f();
    } catch (const core::InputError&) {
      throw;
    } catch (const std::runtime_error& e) {
      refuse(where, e.what());
    }
  }

 private:
  std::filesystem::path path_;
  hsize_t file_size_ = 0;
};

std::string ds(const Node& g, const std::string& name) { return "dataset " + child(g.path, name); }

template <class Vec>
void check_finite(const Reader& r, const std::string& where, const Vec& c) {
  for (std::size_t k = 0; k < c.size(); ++k)
    if (!std::isfinite(c[k]))
      r.refuse(where, "entry " + std::to_string(k) + " = " + num(c[k]) + " is not finite");
}

template <class Vec>
void check_below(const Reader& r, const std::string& where, const Vec& c, std::uint64_t limit) {
  for (std::size_t k = 0; k < c.size(); ++k)
    if (!(static_cast<std::uint64_t>(c[k]) < limit))
      r.refuse(where, "entry " + std::to_string(k) + " = " + num(c[k]) + " is out of range [0, " +
                          std::to_string(limit) + ")");
}

// Image shifts are -1, 0 or +1 box lengths, and 0 along a bounded axis.
template <class Vec>
void check_shift(const Reader& r, const std::string& where, const Vec& c, bool periodic) {
  for (std::size_t k = 0; k < c.size(); ++k)
    if (periodic ? (c[k] < -1 || c[k] > 1) : c[k] != 0)
      r.refuse(where, "entry " + std::to_string(k) + " = " + num(c[k]) + " is not an image shift" +
                          (periodic ? " (-1, 0 or 1)" : " (0: the axis is not periodic)"));
}

template <class Vec>
void check_flag(const Reader& r, const std::string& where, const Vec& c) {
  for (std::size_t k = 0; k < c.size(); ++k)
    if (c[k] > 1)
      r.refuse(where, "entry " + std::to_string(k) + " = " + num(c[k]) + ", not 0 or 1");
}

// Particles are never removed (ParticleStore has no removal), so the ids of a saved store are
// exactly 0 .. n-1 and next_id is n. Index columns are uint32 and id 0xffffffff marks padding.
constexpr std::int64_t k_max_particles = 0xfffffffe;

core::ParticleStore read_particles(const Reader& r, const Node& file, const core::System& s,
                                   std::size_t n_materials) {
  const Node g = r.group(file, "particles");
  const auto n = static_cast<std::size_t>(r.integer(g, "count", 0, k_max_particles));
  const std::size_t padded = core::padded_size(n);
  const std::int64_t padded_saved = r.integer(g, "padded_size", 0, INT64_MAX);
  if (padded_saved != static_cast<std::int64_t>(padded))
    r.refuse("attribute " + child(g.path, "padded_size"),
             "= " + std::to_string(padded_saved) + ", but " + std::to_string(n) +
                 " particles pad to " + std::to_string(padded));
  // Against the file's real data before anything is sized by the count.
  const std::size_t len = r.length<double>(g, "x");
  if (len != padded)
    r.refuse("attribute " + child(g.path, "count"),
             "= " + std::to_string(n) + " particles, but dataset " + child(g.path, "x") +
                 " holds " + std::to_string(len) + " entries (expected " + std::to_string(padded) +
                 ")");
  if (s.particles.size() != 0 && s.particles.size() != n)
    r.mismatch("it holds " + std::to_string(n) + " particles, the scene " +
               std::to_string(s.particles.size()));
  const std::int64_t next_id = r.integer(g, "next_id", 0, k_max_particles);
  if (next_id != static_cast<std::int64_t>(n))
    r.refuse("attribute " + child(g.path, "next_id"),
             "= " + std::to_string(next_id) + ", expected the particle count " + std::to_string(n));

  core::ParticleStore p;
  // add() is the only way to size the store; every column it fills is overwritten below.
  for (std::size_t k = 0; k < n; ++k) p.add(0.0, 0.0, 0.0, 1.0, 1.0, 0);
  particle_columns(p, [&](const char* name, auto& col) {
    r.column(g, name, col, padded, " (the padded particle count)");
  });
  p.set_next_id(static_cast<core::ParticleId>(n));

  particle_columns(p, [&](const char* name, const auto& col) {
    if constexpr (std::is_same_v<typename std::decay_t<decltype(col)>::value_type, double>)
      check_finite(r, ds(g, name), col);
  });
  constexpr std::uint32_t known = core::k_fixed | core::k_prescribed_velocity | core::k_wall_owned |
                                  core::k_padding | core::k_yielded;
  // Only shale (a material in some bond model) can be in the plastic zone (DESIGN §5); the
  // roles are known once the case's material table is finalized.
  const std::vector<std::uint8_t> shale = s.materials.n == s.materials.materials.size()
                                              ? core::shale_materials(s.materials)
                                              : std::vector<std::uint8_t>{};
  std::vector<std::uint8_t> seen(n, 0);
  const auto at = [](std::size_t k) { return "entry " + std::to_string(k) + " = "; };
  const core::Domain& d = s.domain;
  // Where a run can take a particle: the stability guard stops one beyond a box length along
  // a bounded axis at every neighbour rebuild, and between rebuilds it moves less than
  // skin / 2; periodic coordinates are wrapped into the box at rebuilds.
  const double skin = s.neighbors.settings().skin;
  for (std::size_t k = 0; k < n; ++k) {
    if (!(p.radius[k] > 0)) r.refuse(ds(g, "radius"), at(k) + num(p.radius[k]) + " is not > 0");
    if (!(p.inv_mass[k] >= 0))
      r.refuse(ds(g, "inv_mass"), at(k) + num(p.inv_mass[k]) + " is negative");
    if (!(p.inv_inertia[k] >= 0))
      r.refuse(ds(g, "inv_inertia"), at(k) + num(p.inv_inertia[k]) + " is negative");
    if (p.material[k] >= n_materials)
      r.refuse(ds(g, "material"), at(k) + num(p.material[k]) + " is out of range [0, " +
                                      std::to_string(n_materials) + ")");
    if ((p.flags[k] & ~known) != 0 || (p.flags[k] & core::k_padding) != 0)
      r.refuse(ds(g, "flags"),
               at(k) + num(p.flags[k]) + " has unknown bits or the padding bit on a particle");
    if ((p.flags[k] & core::k_yielded) != 0 && p.material[k] < shale.size() &&
        !shale[p.material[k]])
      r.refuse(ds(g, "flags"), at(k) + num(p.flags[k]) +
                                   " marks a particle of a material that bonds with nothing "
                                   "(proppant) as yielded");
    if (p.id[k] >= n)
      r.refuse(ds(g, "id"),
               at(k) + num(p.id[k]) + " is out of range [0, " + std::to_string(n) + ")");
    if (seen[p.id[k]]++) r.refuse(ds(g, "id"), at(k) + num(p.id[k]) + " is given twice");
    const double c[3] = {p.x[k], p.y[k], p.z[k]};
    for (int a = 0; a < 3; ++a) {
      const double slack = d.length(a) + (d.periodic(a) ? 0.0 : skin);
      if (c[a] < d.lo[a] - slack || c[a] > d.hi[a] + slack)
        r.refuse(ds(g, a == 0   ? "x"
                       : a == 1 ? "y"
                                : "z"),
                 at(k) + num(c[a]) + " lies far outside the domain [" + num(d.lo[a]) + ", " +
                     num(d.hi[a]) + "]");
    }
  }
  for (std::size_t k = n; k < padded; ++k) {
    // Padding is inert (core/model/particles.hpp): the kernels run over it.
    if (p.flags[k] != (core::k_padding | core::k_fixed) || p.radius[k] != 0 || p.inv_mass[k] != 0 ||
        p.inv_inertia[k] != 0 || p.id[k] != 0xffffffffu || p.material[k] != 0)
      r.refuse("group " + g.path, "padding entry " + std::to_string(k) +
                                      " is not inert (flags, radius, inverse mass and inertia, "
                                      "id, material)");
  }
  // The case built the same particles, and nothing in a run changes a particle's radius, mass,
  // material or flags: each id must have the case's, bit for bit.
  if (s.particles.size() == n && s.particles.next_id() == n) {
    const core::ParticleStore& c = s.particles;
    std::vector<std::uint32_t> index_of(n);
    for (std::size_t k = 0; k < n; ++k) index_of[c.id[k]] = static_cast<std::uint32_t>(k);
    for (std::size_t k = 0; k < n; ++k) {
      const std::size_t q = index_of[p.id[k]];
      const char* what = nullptr;
      if (std::bit_cast<std::uint64_t>(p.radius[k]) != std::bit_cast<std::uint64_t>(c.radius[q]))
        what = "radius";
      else if (std::bit_cast<std::uint64_t>(p.inv_mass[k]) !=
               std::bit_cast<std::uint64_t>(c.inv_mass[q]))
        what = "inv_mass";
      else if (std::bit_cast<std::uint64_t>(p.inv_inertia[k]) !=
               std::bit_cast<std::uint64_t>(c.inv_inertia[q]))
        what = "inv_inertia";
      else if (p.material[k] != c.material[q])
        what = "material";
      // The yielded bit is state the run adds (the plastic zone), not a property of the case.
      else if ((p.flags[k] & ~core::k_yielded) != (c.flags[q] & ~core::k_yielded))
        what = "flags";
      if (what)
        r.mismatch("particle id " + std::to_string(p.id[k]) + " (dataset " + child(g.path, what) +
                   ", entry " + std::to_string(k) + ") has another " + what + " than in the case");
    }
  }
  return p;
}

}  // namespace

std::int64_t dataset_checksum(const std::string& path, const void* data, std::size_t bytes) {
  return column_checksum(path, data, bytes);
}

std::int64_t attributes_checksum(hid_t obj, const std::string& path) {
  return attributes_checksum(obj, path, std::numeric_limits<hsize_t>::max());
}

std::uint64_t materials_fingerprint(const core::System& s) {
  Fnv f;
  for (const core::Material& m : s.materials.materials) {
    f(m.name);
    for (double v : {m.density, m.kn, m.ks, m.youngs_modulus, m.stiffness_ratio, m.friction,
                     m.damping, m.yield_stress, m.hardening})
      f(v);
  }
  for (const core::BondModel& b : s.materials.bond_models) {
    f(b.material_a);
    f(b.material_b);
    for (double v :
         {b.radius_multiplier, b.gap_tolerance, b.kn_bar, b.ks_bar, b.bond_modulus,
          b.stiffness_ratio, b.tensile_strength, b.cohesion, b.friction_angle, b.moment_factor,
          b.yield_tension, b.yield_compression, b.yield_shear, b.hardening, b.ductility})
      f(v);
  }
  return f.h;
}

void write_checkpoint(const std::filesystem::path& path, const core::System& s,
                      const AttributeList& extras) {
  const std::filesystem::path tmp(path.string() + ".tmp");
  try {
    h5::Handle file = h5::create_file(tmp);
    h5::write_attr(file, "format", k_format);
    h5::write_attr(file, "format_version", k_format_version);
    h5::write_attr(file, "n_materials", static_cast<std::int64_t>(s.materials.materials.size()));
    h5::write_attr(file, "n_bond_models",
                   static_cast<std::int64_t>(s.materials.bond_models.size()));
    h5::write_attr(file, "materials_fingerprint",
                   std::bit_cast<std::int64_t>(materials_fingerprint(s)));
    h5::write_attr(file, "domain_lo", std::span<const double>(s.domain.lo));
    h5::write_attr(file, "domain_hi", std::span<const double>(s.domain.hi));
    h5::write_attr(file, "periodic_x", std::int64_t{s.domain.periodic_x});
    h5::write_attr(file, "periodic_y", std::int64_t{s.domain.periodic_y});
    const core::NeighborSettings& ns = s.neighbors.settings();
    h5::write_attr(file, "skin", ns.skin);
    h5::write_attr(file, "reorder", static_cast<std::int64_t>(ns.reorder));
    h5::write_attr(file, "reorder_interval", std::int64_t{ns.reorder_interval});

    h5::write_attr(file, "time", s.time);
    h5::write_attr(file, "step", std::bit_cast<std::int64_t>(s.step));
    h5::write_attr(file, "dt", s.dt);
    h5::write_attr(file, "gravity", std::span<const double>(s.gravity));
    h5::write_attr(file, "track_energy", std::int64_t{s.track_energy});
    h5::write_attr(file, "bonds_broken", static_cast<std::int64_t>(s.bonds_broken));
    h5::write_attr(file, "contacts", static_cast<std::int64_t>(s.counters.contacts));
    h5::write_attr(file, "sliding", static_cast<std::int64_t>(s.counters.sliding));
    h5::write_attr(file, "bonds_broken_step",
                   static_cast<std::int64_t>(s.counters.bonds_broken_step));
    // The last force pass's sums of |F|: the step recomputes them, but the stage runner's
    // unbalanced-force ratio reads them between steps, so a resumed system keeps them too.
    h5::write_attr(file, "force_sum_contact", s.force_sums.contact);
    h5::write_attr(file, "force_sum_bond", s.force_sums.bond);
    h5::write_attr(file, "force_count_contact", static_cast<std::int64_t>(s.force_sums.contacts));
    h5::write_attr(file, "force_count_bond", static_cast<std::int64_t>(s.force_sums.bonds));
    seal(file, "/");

    auto columns = [](hid_t g, const std::string& group) {
      return [g, group](const char* name, const auto& col) { put_column(g, group, name, col); };
    };
    // A column the system does not store (System::fit_columns: it holds zeros) is written as
    // zeros of the list's length, so that the file's layout does not depend on the scene.
    // State columns are written in double whatever they are stored in (float widens exactly):
    // one layout for both precisions.
    auto list_columns = [](hid_t g, const std::string& group, std::size_t len) {
      return [g, group, len](const char* name, const auto& col) {
        if constexpr (std::is_same_v<std::decay_t<decltype(col)>, core::StateColumn>)
          put_column(g, group, name, col.widened(len));
        else if (col.empty() && len > 0)
          put_column(g, group, name, std::decay_t<decltype(col)>(len));
        else
          put_column(g, group, name, col);
      };
    };
    {
      h5::Handle g = h5::create_group(file, "particles");
      h5::write_attr(g, "count", static_cast<std::int64_t>(s.particles.size()));
      h5::write_attr(g, "padded_size", static_cast<std::int64_t>(s.particles.padded_size()));
      h5::write_attr(g, "next_id", std::int64_t{s.particles.next_id()});
      seal(g, "/particles");
      // Without rotation the spin and torque columns are written as zeros (padded length).
      particle_columns(s.particles, list_columns(g, "/particles", s.particles.padded_size()));
    }
    {
      h5::Handle g = h5::create_group(file, "scratch");
      seal(g, "/scratch");
      scratch_columns(s, list_columns(g, "/scratch", s.dfx.size()));  // dtx.. like the spins
    }
    {
      h5::Handle g = h5::create_group(file, "pairs");
      seal(g, "/pairs");
      // Without the bonded section (PairList::carried), in the (i, j) order the reader checks;
      // the restart carries the bonded pairs again, into the same list.
      const core::PairList plain = core::plain_pairs(s.pairs);
      pair_columns(plain, list_columns(g, "/pairs", plain.size()));
    }
    {
      h5::Handle g = h5::create_group(file, "bonds");
      seal(g, "/bonds");
      bond_columns(s.bonds, list_columns(g, "/bonds", s.bonds.size()));
    }
    {
      h5::Handle g = h5::create_group(file, "walls");
      h5::write_attr(g, "count", static_cast<std::int64_t>(s.walls.size()));
      seal(g, "/walls");
      for (std::size_t k = 0; k < s.walls.size(); ++k) {
        const core::Wall& w = s.walls[k];
        const std::string wpath = "/walls/" + wall_group(k);
        h5::Handle wg = h5::create_group(g, wall_group(k));
        h5::write_attr(wg, "name", w.name);
        h5::write_attr(wg, "motion", static_cast<std::int64_t>(w.motion));
        wall_fields(
            w, [&](const char* name, double v) { h5::write_attr(wg, name, v); },
            [&](const char* name, const std::array<double, 3>& v) {
              h5::write_attr(wg, name, std::span<const double>(v));
            });
        seal(wg, wpath);
        wall_columns(w, columns(wg, wpath));
      }
    }
    {
      h5::Handle g = h5::create_group(file, "energy");
      energy_fields(s.energy, [&](const char* name, double v) { h5::write_attr(g, name, v); });
      seal(g, "/energy");
    }
    {
      h5::Handle g = h5::create_group(file, "cracks");
      seal(g, "/cracks");
      const std::size_t nc = s.cracks.size();
      std::vector<double> t(nc), px(nc), py(nc), pz(nc);
      std::vector<std::uint8_t> mode(nc);
      std::vector<std::uint32_t> ii(nc), jj(nc);
      for (std::size_t k = 0; k < nc; ++k) {
        const core::Crack& c = s.cracks[k];
        t[k] = c.time;
        px[k] = c.position[0];
        py[k] = c.position[1];
        pz[k] = c.position[2];
        mode[k] = static_cast<std::uint8_t>(c.mode);
        ii[k] = c.id_i;
        jj[k] = c.id_j;
      }
      put_column(g, "/cracks", "time", t);
      put_column(g, "/cracks", "x", px);
      put_column(g, "/cracks", "y", py);
      put_column(g, "/cracks", "z", pz);
      put_column(g, "/cracks", "mode", mode);
      put_column(g, "/cracks", "id_i", ii);
      put_column(g, "/cracks", "id_j", jj);
    }
    {
      h5::Handle g = h5::create_group(file, "neighbors");
      const core::NeighborSearch::BuildState st = s.neighbors.build_state();
      h5::write_attr(g, "builds", static_cast<std::int64_t>(st.builds));
      h5::write_attr(g, "n_built", static_cast<std::int64_t>(st.n_built));
      h5::write_attr(g, "valid", std::int64_t{st.valid});
      seal(g, "/neighbors");
      put_column(g, "/neighbors", "x0", st.x0);
      put_column(g, "/neighbors", "y0", st.y0);
      put_column(g, "/neighbors", "z0", st.z0);
    }
    {
      h5::Handle g = h5::create_group(file, "extras", true);
      h5::write_attribute_list(g, extras);
      seal(g, "/extras");
    }
    file.close_checked("closing checkpoint '" + tmp.string() + "'");
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw;
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec)
    throw std::runtime_error("cannot rename checkpoint '" + tmp.string() + "' to '" +
                             path.string() + "': " + ec.message());
}

AttributeList read_checkpoint_extras(const std::filesystem::path& path) {
  Reader r(path);
  const Node file = r.open_file();
  return r.attributes(r.group(file, "extras"));
}

AttributeList read_checkpoint(const std::filesystem::path& path, core::System& s) {
  Reader r(path);
  const Node file = r.open_file();
  const std::size_t n_materials = s.materials.materials.size();
  const std::size_t n_bond_models = s.materials.bond_models.size();

  // The case must be the one the checkpoint was written from.
  auto count_matches = [&](const char* key, std::size_t have, const char* what) {
    const std::int64_t saved = r.integer(file, key, 0, INT64_MAX);
    if (saved != static_cast<std::int64_t>(have))
      r.mismatch("it was written with " + std::to_string(saved) + " " + what + ", the case has " +
                 std::to_string(have));
  };
  count_matches("n_materials", n_materials, "materials");
  count_matches("n_bond_models", n_bond_models, "bond models");
  if (r.integer(file, "materials_fingerprint", INT64_MIN, INT64_MAX) !=
      std::bit_cast<std::int64_t>(materials_fingerprint(s)))
    r.mismatch("material or bond-model parameters differ");
  if (r.vec3(file, "domain_lo") != s.domain.lo || r.vec3(file, "domain_hi") != s.domain.hi ||
      r.integer(file, "periodic_x", 0, 1) != std::int64_t{s.domain.periodic_x} ||
      r.integer(file, "periodic_y", 0, 1) != std::int64_t{s.domain.periodic_y})
    r.mismatch("the domain differs");
  const core::NeighborSettings& ns = s.neighbors.settings();
  if (r.real(file, "skin") != ns.skin ||
      r.integer(file, "reorder", 0, 3) != static_cast<std::int64_t>(ns.reorder) ||
      r.integer(file, "reorder_interval", 1, UINT32_MAX) != ns.reorder_interval)
    r.mismatch("the neighbour settings (skin, reorder) differ");
  const bool periodic[2] = {s.domain.periodic_x, s.domain.periodic_y};
  const auto at = [](std::size_t k) { return "entry " + std::to_string(k) + " = "; };

  // Scalars of the root. No run has more steps than a double counts exactly.
  const double time = r.real(file, "time");
  if (time < 0) r.refuse("attribute /time", "= " + num(time) + " is negative");
  const auto step = static_cast<std::uint64_t>(r.integer(file, "step", 0, std::int64_t{1} << 53));
  const double dt = r.real(file, "dt");
  if (!(dt > 0)) r.refuse("attribute /dt", "= " + num(dt) + " is not > 0");
  const std::array<double, 3> gravity = r.vec3(file, "gravity");
  const bool track_energy = r.integer(file, "track_energy", 0, 1) != 0;
  const auto bonds_broken = static_cast<std::size_t>(r.integer(file, "bonds_broken", 0, INT64_MAX));
  core::StepCounters counters;
  counters.contacts = static_cast<std::size_t>(r.integer(file, "contacts", 0, INT64_MAX));
  counters.sliding = static_cast<std::size_t>(
      r.integer(file, "sliding", 0, static_cast<std::int64_t>(counters.contacts)));
  counters.bonds_broken_step = static_cast<std::size_t>(
      r.integer(file, "bonds_broken_step", 0, static_cast<std::int64_t>(bonds_broken)));
  core::ForceSums force_sums;
  force_sums.contact = r.real(file, "force_sum_contact");
  force_sums.bond = r.real(file, "force_sum_bond");
  for (const char* a : {"force_sum_contact", "force_sum_bond"})
    if (!(r.real(file, a) >= 0))
      r.refuse(std::string("attribute /") + a, "= " + num(r.real(file, a)) + " is not >= 0");
  force_sums.contacts = static_cast<std::size_t>(
      r.integer(file, "force_count_contact", 0, static_cast<std::int64_t>(counters.contacts)));
  force_sums.bonds = static_cast<std::size_t>(r.integer(file, "force_count_bond", 0, INT64_MAX));

  core::ParticleStore particles = read_particles(r, file, s, n_materials);
  const std::size_t n = particles.size();
  const std::size_t padded = particles.padded_size();

  std::vector<core::Wall> walls = s.walls;
  {
    const Node g = r.group(file, "walls");
    const auto nw = static_cast<std::size_t>(r.integer(g, "count", 0, INT64_MAX));
    if (nw != walls.size())
      r.mismatch("it has " + std::to_string(nw) + " walls, the case " +
                 std::to_string(walls.size()));
    for (std::size_t k = 0; k < nw; ++k) {
      core::Wall& w = walls[k];
      const Node wg = r.group(g, wall_group(k));
      const std::string name = r.text(wg, "name");
      if (name != w.name)
        r.mismatch("wall " + std::to_string(k) + " is '" + name + "' there, '" + w.name +
                   "' in the case");
      w.motion = static_cast<core::WallMotion>(r.integer(wg, "motion", 0, 2));
      wall_fields(
          w,
          [&](const char* field, double& v) {
            const std::string f = field;
            v = r.real(wg, field, f == "kn" || f == "ks");
          },
          [&](const char* field, std::array<double, 3>& v) { v = r.vec3(wg, field); });
      auto sign = [&](const char* field, double v, bool strict) {
        if (strict ? !(v > 0) : !(v >= 0))
          r.refuse("attribute " + child(wg.path, field),
                   "= " + num(v) + (strict ? " is not > 0" : " is negative"));
      };
      sign("kn", w.kn, true);
      sign("ks", w.ks, false);
      sign("friction", w.friction, false);
      sign("area", w.area, true);
      sign("servo_fraction", w.servo_fraction, false);
      sign("max_speed", w.max_speed, false);
      sign("contact_stiffness", w.contact_stiffness, false);
      // The case normalizes the normal; its length is 1 to a few ulp.
      const double len = std::hypot(w.normal[0], w.normal[1], w.normal[2]);
      if (!(std::abs(len - 1.0) <= 1e-9))
        r.refuse("attribute " + child(wg.path, "normal"),
                 "has length " + num(len) + ", expected a unit vector");
      const std::size_t nc = r.length<std::uint32_t>(wg, "idx");
      const std::string why = " (as many as " + child(wg.path, "idx") + ")";
      wall_columns(w, [&](const char* field, auto& col) { r.column(wg, field, col, nc, why); });
      check_below(r, ds(wg, "idx"), w.idx, n);
      std::vector<std::uint8_t> listed(n, 0);
      for (std::size_t c = 0; c < nc; ++c) {
        if (listed[w.idx[c]]++) r.refuse(ds(wg, "idx"), at(c) + num(w.idx[c]) + " is listed twice");
        if (w.ids[c] != particles.id[w.idx[c]])
          r.refuse(ds(wg, "ids"), at(c) + num(w.ids[c]) + ", but particle " + num(w.idx[c]) +
                                      " has id " + num(particles.id[w.idx[c]]));
      }
      check_flag(r, ds(wg, "active"), w.active);
      check_finite(r, ds(wg, "fs_x"), w.fs_x);
      check_finite(r, ds(wg, "fs_y"), w.fs_y);
      check_finite(r, ds(wg, "fs_z"), w.fs_z);
    }
  }

  core::NeighborSearch::BuildState build;
  {
    const Node g = r.group(file, "neighbors");
    build.builds = static_cast<std::size_t>(r.integer(g, "builds", 0, INT64_MAX));
    build.n_built =
        static_cast<std::size_t>(r.integer(g, "n_built", 0, static_cast<std::int64_t>(n)));
    build.valid = r.integer(g, "valid", 0, 1) != 0;
    if (build.valid && build.n_built != n)
      r.refuse("attribute " + child(g.path, "n_built"), "= " + std::to_string(build.n_built) +
                                                            " in a valid build of " +
                                                            std::to_string(n) + " particles");
    const std::string why = " (n_built)";
    r.column(g, "x0", build.x0, build.n_built, why);
    r.column(g, "y0", build.y0, build.n_built, why);
    r.column(g, "z0", build.z0, build.n_built, why);
    check_finite(r, ds(g, "x0"), build.x0);
    check_finite(r, ds(g, "y0"), build.y0);
    check_finite(r, ds(g, "z0"), build.z0);
  }

  // Everything is read and checked before `s` is touched, so a damaged file leaves the
  // caller's system as it was.
  core::PairList pairs;
  {
    const Node g = r.group(file, "pairs");
    const std::size_t np = r.length<std::uint32_t>(g, "i");
    pair_columns(pairs, [&](const char* name, auto& col) {
      r.column(g, name, col, np, " (as many as /pairs/i)");
    });
    check_below(r, ds(g, "i"), pairs.i, n);
    check_below(r, ds(g, "j"), pairs.j, n);
    for (std::size_t k = 0; k < np; ++k) {
      if (pairs.i[k] >= pairs.j[k])
        r.refuse(ds(g, "j"), at(k) + num(pairs.j[k]) + " is not above i = " + num(pairs.i[k]));
      // find_pairs lists pairs in ascending (i, j); one (i, j) more than once only with other
      // image shifts.
      if (k > 0 && std::pair(pairs.i[k], pairs.j[k]) < std::pair(pairs.i[k - 1], pairs.j[k - 1]))
        r.refuse(ds(g, "i"), "pair " + std::to_string(k) + " is out of the ascending (i, j) order");
      for (std::size_t q = k; q-- > 0 && pairs.i[q] == pairs.i[k] && pairs.j[q] == pairs.j[k];)
        if (pairs.sx[q] == pairs.sx[k] && pairs.sy[q] == pairs.sy[k])
          r.refuse("group " + g.path,
                   "pair " + std::to_string(k) + " repeats pair " + std::to_string(q));
    }
    check_shift(r, ds(g, "sx"), pairs.sx, periodic[0]);
    check_shift(r, ds(g, "sy"), pairs.sy, periodic[1]);
    check_flag(r, ds(g, "active"), pairs.active);
    for (const auto& [name, col] : {std::pair{"fs_x", &pairs.fs_x}, std::pair{"fs_y", &pairs.fs_y},
                                    std::pair{"fs_z", &pairs.fs_z}, std::pair{"u_p", &pairs.u_p}})
      check_finite(r, ds(g, name), *col);
  }
  core::BondList bonds;
  {
    const Node g = r.group(file, "bonds");
    const std::size_t nb = r.length<std::uint32_t>(g, "i");
    bond_columns(bonds, [&](const char* name, auto& col) {
      r.column(g, name, col, nb, " (as many as /bonds/i)");
    });
    check_below(r, ds(g, "i"), bonds.i, n);
    check_below(r, ds(g, "j"), bonds.j, n);
    check_below(r, ds(g, "model"), bonds.model, n_bond_models);
    std::vector<std::uint64_t> keys(nb);
    for (std::size_t k = 0; k < nb; ++k) {
      const std::uint32_t i = bonds.i[k], j = bonds.j[k];
      if (i == j) r.refuse(ds(g, "j"), at(k) + num(j) + " is i: a bond joins two particles");
      if (bonds.id_i[k] != particles.id[i])
        r.refuse(ds(g, "id_i"), at(k) + num(bonds.id_i[k]) + ", but particle i = " + num(i) +
                                    " has id " + num(particles.id[i]));
      if (bonds.id_j[k] != particles.id[j])
        r.refuse(ds(g, "id_j"), at(k) + num(bonds.id_j[k]) + ", but particle j = " + num(j) +
                                    " has id " + num(particles.id[j]));
      if (!(bonds.rbar[k] > 0) || !std::isfinite(bonds.rbar[k]))
        r.refuse(ds(g, "rbar"), at(k) + num(bonds.rbar[k]) + " is not a radius > 0");
      keys[k] = core::pair_key(bonds.id_i[k], bonds.id_j[k]);
    }
    std::sort(keys.begin(), keys.end());
    if (const auto dup = std::adjacent_find(keys.begin(), keys.end()); dup != keys.end())
      r.refuse("group " + g.path, "particles " + std::to_string(*dup >> 32) + " and " +
                                      std::to_string(*dup & 0xffffffffu) + " are bonded twice");
    check_shift(r, ds(g, "sx"), bonds.sx, periodic[0]);
    check_shift(r, ds(g, "sy"), bonds.sy, periodic[1]);
    bond_columns(bonds, [&](const char* name, const auto& col) {
      if constexpr (std::is_same_v<typename std::decay_t<decltype(col)>::value_type, double>)
        check_finite(r, ds(g, name), col);
    });
  }

  DampingScratch scratch;
  {
    const Node g = r.group(file, "scratch");
    // The damping columns span the padded store, like every column the kick reads.
    scratch_columns(scratch, [&](const char* name, auto& col) {
      r.column(g, name, col, padded, " (the padded particle count)");
      check_finite(r, ds(g, name), col);
    });
  }
  core::Energy energy;
  {
    const Node g = r.group(file, "energy");
    energy_fields(energy, [&](const char* name, double& v) { v = r.real(g, name); });
    if (energy.kinetic < 0)
      r.refuse("attribute /energy/kinetic", "= " + num(energy.kinetic) + " is negative");
  }
  std::vector<core::Crack> cracks;
  {
    const Node g = r.group(file, "cracks");
    std::vector<double> t, px, py, pz;
    std::vector<std::uint8_t> mode;
    std::vector<std::uint32_t> ii, jj;
    const std::size_t nc = r.length<double>(g, "time");
    if (nc > bonds_broken)
      r.refuse(ds(g, "time"), "lists " + std::to_string(nc) + " cracks, more than the " +
                                  std::to_string(bonds_broken) + " bonds broken");
    const std::string why = " (as many as /cracks/time)";
    r.column(g, "time", t, nc, why);
    r.column(g, "x", px, nc, why);
    r.column(g, "y", py, nc, why);
    r.column(g, "z", pz, nc, why);
    r.column(g, "mode", mode, nc, why);
    r.column(g, "id_i", ii, nc, why);
    r.column(g, "id_j", jj, nc, why);
    for (const auto& [name, col] :
         {std::pair{"time", &t}, std::pair{"x", &px}, std::pair{"y", &py}, std::pair{"z", &pz}})
      check_finite(r, ds(g, name), *col);
    check_below(r, ds(g, "id_i"), ii, n);
    check_below(r, ds(g, "id_j"), jj, n);
    for (std::size_t k = 0; k < nc; ++k) {
      if (mode[k] < 1 || mode[k] > 3)
        r.refuse(ds(g, "mode"), at(k) + num(mode[k]) + " is not a crack mode (1, 2 or 3)");
      cracks.push_back(
          {t[k], {px[k], py[k], pz[k]}, static_cast<core::CrackMode>(mode[k]), ii[k], jj[k]});
    }
  }
  const AttributeList extras = r.attributes(r.group(file, "extras"));

  // What prepare() below would stop on, found before `s` is touched: a particle the stability
  // guard refuses at the positions of the rebuild, a periodic axis too short for the largest
  // particle's neighbour cells (both only from values no run produces).
  core::ParticleStore at_build = particles;
  const bool at_saved_build = build.x0.size() == n;
  if (at_saved_build) {
    std::copy(build.x0.begin(), build.x0.end(), at_build.x.begin());
    std::copy(build.y0.begin(), build.y0.end(), at_build.y.begin());
    std::copy(build.z0.begin(), build.z0.end(), at_build.z.begin());
  }
  try {
    core::check_stability(at_build, s.domain, step);
  } catch (const core::InstabilityError& e) {
    r.refuse(at_saved_build ? "dataset /neighbors/x0" : "dataset /particles/x", e.what());
  }
  {
    const double cell = 2.0 * core::max_radius(particles) + s.neighbors.settings().skin;
    for (int a = 0; a < 2; ++a)
      if (s.domain.periodic(a) && !(3.0 * cell <= s.domain.length(a)))
        r.mismatch("its largest radius needs neighbour cells of " + num(cell) +
                   " m, and the periodic axis " + "xy"[a] + " is shorter than three of them");
  }

  // prepare() derives the kernel tables and marks the system ready, but it also rebuilds the
  // neighbours, and the System's private id -> index map (for external loads) is made at that
  // rebuild. Run it on the positions of the saved build, with a build count (1) at which an
  // every_kth or first-only policy does not reorder, and an every-rebuild policy reorders into
  // the Morton order (ties broken by id) the saved build made: either way the order is exactly
  // the saved one, so that map is the one the saved run had. Everything prepare() computes is
  // replaced below.
  {
    s.particles = std::move(at_build);
    s.pairs.clear();
    s.bonds = core::BondList{};
    s.walls = walls;
    s.neighbors.restore_build_state({{}, {}, {}, 1, 0, false});
    s.prepare();
  }

  s.particles = std::move(particles);
  s.walls = std::move(walls);
  s.neighbors.restore_build_state(std::move(build));
  s.dfx = std::move(scratch.dfx);
  s.dfy = std::move(scratch.dfy);
  s.dfz = std::move(scratch.dfz);
  s.dtx = std::move(scratch.dtx);
  s.dty = std::move(scratch.dty);
  s.dtz = std::move(scratch.dtz);
  s.pairs = std::move(pairs);
  s.bonds = std::move(bonds);
  core::carry_bonded(s.pairs, s.bonds);
  s.force_sums = force_sums;
  s.energy = energy;
  s.cracks = std::move(cracks);
  s.time = time;
  s.step = step;
  s.dt = dt;
  s.gravity = gravity;
  s.track_energy = track_energy;
  s.bonds_broken = bonds_broken;
  s.counters = counters;
  // The lists and particles were read with every column, and prepare() above saw neither the
  // bonds nor the spins: choose the kernels (and so the columns) for the restored state.
  s.select_kernels();
  return extras;
}

}  // namespace fracdem::io
