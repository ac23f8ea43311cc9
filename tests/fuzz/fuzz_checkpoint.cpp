// Fuzz target for the checkpoint reader (issue Step 5, item 1; DESIGN §8). The input is a list
// of edits applied through the HDF5 C API to a valid checkpoint of a small scene
// (tests/fuzz/checkpoint_edit.hpp): set, resize, retype, swap, copy, nudge or delete a dataset
// element or an attribute, most with the checksums recomputed so that the validators behind
// them are reached, some without (and raw bit flips in the data) so that the checksums are.
// The file is then read into the scene; an accepted state is stepped a few times. Refusals
// (core::InputError) and a run found unstable (core::InstabilityError) are the documented
// outcomes; any other exception, a crash or a sanitizer report is a defect.
// Built as a libFuzzer target with clang (-DFRACDEM_FUZZ=ON), and with
// checkpoint_smoke_main.cpp as a short deterministic run in the ordinary test suite.
#include <hdf5.h>
#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include "core/io/checkpoint.hpp"
#include "core/io/input_error.hpp"
#include "tests/fuzz/checkpoint_edit.hpp"

namespace {

namespace fs = std::filesystem;
namespace ck = fracdem::test::ckpt;
using fracdem::core::System;

struct Target {
  std::string path;  // dataset, or object of the attribute
  std::string attr;  // empty for a dataset
  H5T_class_t cls = H5T_NO_CLASS;
  std::size_t size = 0;  // bytes per element
  bool is_signed = false;
  bool is_group = false;  // the attribute belongs to a group (resealed there)
};

struct Base {
  fs::path file;
  std::string bytes;  // the valid checkpoint
  System scene;       // the unprepared scene the checkpoint is read into
  std::vector<Target> datasets, attributes;
};

herr_t visit_attr(hid_t obj, const char* name, const H5A_info_t*, void* data) {
  auto& out = *static_cast<std::vector<std::string>*>(data);
  (void)obj;
  out.emplace_back(name);
  return 0;
}

herr_t visit(hid_t root, const char* name, const H5O_info_t* info, void* data) {
  auto& b = *static_cast<Base*>(data);
  const std::string path = std::string(name) == "." ? "/" : "/" + std::string(name);
  const hid_t o = H5Oopen(root, name, H5P_DEFAULT);
  if (info->type == H5O_TYPE_DATASET) {
    const hid_t t = H5Dget_type(o);
    b.datasets.push_back(
        {path, "", H5Tget_class(t), H5Tget_size(t), H5Tget_sign(t) == H5T_SGN_2, false});
    H5Tclose(t);
  }
  std::vector<std::string> names;
  hsize_t idx = 0;
  H5Aiterate2(o, H5_INDEX_NAME, H5_ITER_INC, &idx, visit_attr, &names);
  for (const std::string& a : names) {
    const hid_t at = H5Aopen(o, a.c_str(), H5P_DEFAULT);
    const hid_t t = H5Aget_type(at);
    b.attributes.push_back(
        {path, a, H5Tget_class(t), H5Tget_size(t), false, info->type == H5O_TYPE_GROUP});
    H5Tclose(t);
    H5Aclose(at);
  }
  H5Oclose(o);
  return 0;
}

Base& base() {
  static Base b = [] {
    Base x;
    const fs::path dir = fs::exists("/dev/shm") ? fs::path("/dev/shm") : fs::temp_directory_path();
    x.file = dir / ("fracdem_fuzz_checkpoint_" + std::to_string(::getpid()) + ".h5");
    const System s = ck::run_scene(150);
    fracdem::io::write_checkpoint(x.file, s,
                                  {{"stage", std::int64_t{0}}, {"stage_steps", std::int64_t{150}}});
    std::ifstream in(x.file, std::ios::binary);
    x.bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    x.scene = ck::scene();
    const hid_t f = H5Fopen(x.file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    H5Ovisit2(f, H5_INDEX_NAME, H5_ITER_INC, visit, &x, H5O_INFO_BASIC);
    H5Fclose(f);
    return x;
  }();
  return b;
}

// Reads the input as a little stream; past its end everything is zero.
class Input {
 public:
  Input(const std::uint8_t* d, std::size_t n) : d_(d), n_(n) {}
  bool more() const { return k_ < n_; }
  std::uint8_t byte() { return k_ < n_ ? d_[k_++] : 0; }
  std::uint64_t bytes(int count) {
    std::uint64_t v = 0;
    for (int c = 0; c < count; ++c) v |= std::uint64_t{byte()} << (8 * c);
    return v;
  }

 private:
  const std::uint8_t* d_;
  std::size_t n_, k_ = 0;
};

// Values that sit on the validators' edges.
const double k_reals[] = {0.0,   -0.0,   1.0,    -1.0,   std::nan(""), INFINITY, -INFINITY,
                          1e300, -1e300, 1e-300, 5e-324, 0.5,          60.0,     59.0,
                          64.0,  2e9,    4.3e9,  1e12,   -1e-7,        1e-3,     0.02};
const std::int64_t k_ints[] = {0,          1,          -1,         2,          3,
                               59,         60,         61,         63,         64,
                               0x7fffffff, 0x80000000, 0xfffffffe, 0xffffffff, 1000000000000,
                               INT64_MIN,  INT64_MAX,  16,         -2,         1 << 20};

// The edits work on a dataset as int64 or double, whatever its stored type, and write it back
// in that type.
template <class T>
void apply_to(hid_t f, const Target& t, Input& in, int op) {
  std::vector<T> v = ck::read<T>(f, t.path);
  const bool reseal = op != 1;
  const std::size_t n = v.size();
  const std::size_t i = n ? in.bytes(2) % n : 0, j = n ? in.bytes(2) % n : 0;
  auto pick = [&]() -> T {
    const std::uint8_t c = in.byte();
    if constexpr (std::is_floating_point_v<T>)
      return static_cast<T>(k_reals[c % std::size(k_reals)]);
    else
      return static_cast<T>(k_ints[c % std::size(k_ints)]);
  };
  switch (op) {
    case 0:
    case 1: {  // raw bits
      const std::uint64_t raw = in.bytes(8);
      if (n) std::memcpy(&v[i], &raw, sizeof(T));
      break;
    }
    case 2:
      if (n) v[i] = pick();
      break;
    case 3: {  // resize
      const std::size_t len = in.bytes(2) % (n + 4);
      v.resize(len, n ? v[n - 1] : T{});
      break;
    }
    case 8:
      if (n) std::swap(v[i], v[j]);
      break;
    case 9:
      if (n) v[i] = v[j];
      break;
    case 11:  // nudge
      if (n) {
        if constexpr (std::is_floating_point_v<T>)
          v[i] = std::nextafter(v[i], in.byte() & 1 ? T(INFINITY) : T(-INFINITY));
        else
          v[i] = static_cast<T>(v[i] + (in.byte() & 1 ? 1 : -1));
      }
      break;
    default:
      break;
  }
  ck::write(f, t.path, v, reseal);
}

void edit_dataset(hid_t f, const Target& t, Input& in, int op) {
  if (op == 10) {  // retype: the reader must refuse the stored type, not convert it
    if (t.cls == H5T_FLOAT)
      ck::write(f, t.path, [&] {
        const std::vector<double> v = ck::read<double>(f, t.path);
        return std::vector<float>(v.begin(), v.end());
      }());
    else
      ck::write(f, t.path, [&] {
        const std::vector<std::int64_t> v = ck::read<std::int64_t>(f, t.path);
        return std::vector<std::uint32_t>(v.begin(), v.end());
      }());
    return;
  }
  if (t.cls == H5T_FLOAT) return apply_to<double>(f, t, in, op);
  switch (t.size) {
    case 1:
      return t.is_signed ? apply_to<std::int8_t>(f, t, in, op)
                         : apply_to<std::uint8_t>(f, t, in, op);
    case 4:
      return apply_to<std::uint32_t>(f, t, in, op);
    default:
      return apply_to<std::int64_t>(f, t, in, op);
  }
}

// Rewrites one value of a numeric attribute in its own class and shape; the group's checksum
// over its attributes is recomputed when `reseal`.
void edit_attribute(hid_t f, const Target& t, Input& in, bool reseal) {
  if (t.cls != H5T_INTEGER && t.cls != H5T_FLOAT) return;
  const hid_t o = H5Oopen(f, t.path.c_str(), H5P_DEFAULT);
  if (o < 0) return;
  if (H5Aexists(o, t.attr.c_str()) <= 0) {
    H5Oclose(o);
    return;
  }
  const hid_t a = H5Aopen(o, t.attr.c_str(), H5P_DEFAULT);
  const hid_t sp = H5Aget_space(a);
  const hssize_t n = H5Sget_simple_extent_npoints(sp);
  const bool scalar = H5Sget_simple_extent_type(sp) == H5S_SCALAR;
  const std::size_t count = static_cast<std::size_t>(std::max<hssize_t>(n, 1));
  const std::uint8_t c = in.byte();
  const std::size_t at = in.byte() % count;
  const hid_t mem = t.cls == H5T_FLOAT ? H5T_NATIVE_DOUBLE : H5T_NATIVE_INT64;
  std::vector<double> r(count);
  std::vector<std::int64_t> i(count);
  void* buf = t.cls == H5T_FLOAT ? static_cast<void*>(r.data()) : static_cast<void*>(i.data());
  H5Aread(a, mem, buf);
  H5Aclose(a);
  if (t.cls == H5T_FLOAT)
    r[at] = k_reals[c % std::size(k_reals)];
  else
    i[at] = k_ints[c % std::size(k_ints)];
  H5Adelete(o, t.attr.c_str());
  const hsize_t dims = count;
  const hid_t sp2 = scalar ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &dims, nullptr);
  const hid_t a2 = H5Acreate2(o, t.attr.c_str(), mem, sp2, H5P_DEFAULT, H5P_DEFAULT);
  H5Awrite(a2, mem, buf);
  H5Aclose(a2);
  H5Sclose(sp2);
  H5Sclose(sp);
  H5Oclose(o);
  if (reseal && t.is_group) ck::reseal_group(f, t.path);
}

void remove(hid_t f, const Target& t) {
  if (t.attr.empty()) {
    H5Ldelete(f, t.path.c_str(), H5P_DEFAULT);
  } else {
    const hid_t o = H5Oopen(f, t.path.c_str(), H5P_DEFAULT);
    if (o < 0) return;
    H5Adelete(o, t.attr.c_str());
    H5Oclose(o);
  }
}

// With FRACDEM_FUZZ_STATS set, the outcomes are counted and the refusal reasons printed, to
// see that the edits reach the validators and not only the checksums.
struct Stats {
  long refused = 0, by_checksum = 0, accepted = 0, unstable = 0;
  bool on = std::getenv("FRACDEM_FUZZ_STATS") != nullptr;
  ~Stats() {
    if (on)
      std::fprintf(stderr, "refused %ld (%ld by a checksum), accepted %ld (%ld then unstable)\n",
                   refused, by_checksum, accepted, unstable);
  }
};
Stats stats;

struct Flip {
  std::string dataset;
  std::size_t byte;
  std::uint8_t mask;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Base& b = base();
  {
    std::ofstream out(b.file, std::ios::binary | std::ios::trunc);
    out.write(b.bytes.data(), static_cast<std::streamsize>(b.bytes.size()));
  }
  Input in(data, size);
  std::vector<Flip> flips;
  {
    ck::File f(b.file);
    // The first byte is the number of edits (1 to 8), then each is an op byte, a target byte
    // and the op's own bytes.
    const int n_edits = 1 + in.byte() % 8;
    for (int edits = 0; in.more() && edits < n_edits; ++edits) try {
        const int op = in.byte() % 14;
        const std::uint8_t which = in.byte();
        const Target& d = b.datasets[which % b.datasets.size()];
        const Target& a = b.attributes[which % b.attributes.size()];
        // A target an earlier edit deleted is skipped.
        if (op <= 3 || (op >= 8 && op <= 11)) {
          if (H5Lexists(f, d.path.c_str(), H5P_DEFAULT) > 0) edit_dataset(f, d, in, op);
        } else if (op == 4 || op == 5) {
          edit_attribute(f, a, in, op == 4);
        } else if (op == 6) {
          remove(f, in.byte() & 1 ? a : d);
        } else if (op == 7 || op == 12) {
          flips.push_back({d.path, static_cast<std::size_t>(in.bytes(3)),
                           static_cast<std::uint8_t>(1u << (in.byte() % 8))});
        } else {
          // Nothing: the valid file (op 13) must load and run.
        }
      } catch (const std::runtime_error&) {
        // An edit the file no longer allows (e.g. of a deleted dataset): the next one.
      }
    H5Eclear2(H5E_DEFAULT);
  }
  for (const Flip& fl : flips) {
    try {
      hsize_t bytes = 0;
      {
        ck::File f(b.file);
        const hid_t d = H5Dopen2(f, fl.dataset.c_str(), H5P_DEFAULT);
        if (d < 0) continue;
        bytes = H5Dget_storage_size(d);
        H5Dclose(d);
      }
      if (bytes > 0) ck::flip_byte(b.file, fl.dataset, fl.byte % bytes, fl.mask);
    } catch (const std::runtime_error&) {
    }
  }
  H5Eclear2(H5E_DEFAULT);

  if (stats.on && H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL) != 0)
    std::fprintf(stderr, "LEAK %zd open objects\n", H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL));
  System s = b.scene;
  try {
    fracdem::io::read_checkpoint(b.file, s);
  } catch (const fracdem::core::InputError& e) {
    if (stats.on) {
      ++stats.refused;
      const bool checksum = std::strstr(e.what(), "checksum") != nullptr;
      stats.by_checksum += checksum;
      if (!checksum) std::fprintf(stderr, "%s\n", e.what());
    }
    return 0;
  }
  stats.accepted += stats.on;
  try {
    for (int k = 0; k < 3; ++k) s.advance();
  } catch (const fracdem::core::InstabilityError&) {
    stats.unstable += stats.on;
  }
  return 0;
}
