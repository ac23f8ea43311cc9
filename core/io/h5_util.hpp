// Thin RAII layer over the HDF5 C API, shared by the result writer and the checkpoints.
// Every failing call becomes std::runtime_error naming what was being done and HDF5's own
// innermost reason; the library's default printing to stderr is switched off so that the
// exception is the one report a user sees.
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "core/model/attribute_list.hpp"

namespace fracdem::io::h5 {

// Owns one hid_t and closes it with the matching H5?close.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  // Throws with `what` when id < 0 (the HDF5 failure convention).
  Handle(hid_t id, Closer close, std::string_view what);
  ~Handle() { reset(); }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle(Handle&& o) noexcept : id_(o.id_), close_(o.close_) { o.id_ = -1; }
  Handle& operator=(Handle&& o) noexcept;

  operator hid_t() const { return id_; }
  bool valid() const { return id_ >= 0; }
  // Closes without checking (a failure is remembered: see h5_util.cpp). For unwinding.
  void reset() noexcept;
  // Closes now and throws (fail) when the close fails: a file's close flushes its metadata, so
  // a full disk may show up only here.
  void close_checked(std::string_view what);
  // Gives up ownership, for a close whose result must be checked.
  hid_t release() noexcept {
    const hid_t id = id_;
    id_ = -1;
    return id;
  }

 private:
  hid_t id_ = -1;
  Closer close_ = nullptr;
};

// Turns off HDF5's automatic error printing (idempotent).
void silence_errors();
// Throws std::runtime_error("<what>: <HDF5 reason>") and clears the HDF5 error stack; when a
// system call failed underneath (the stack holds an errno), core::EnvironmentError("<what>:
// <errno text> [HDF5: <reason>]") instead.
[[noreturn]] void fail(std::string_view what);
inline void check(herr_t r, std::string_view what) {
  if (r < 0) fail(what);
}

// Creates a new file at `path`: whatever stood there (a stale file, a symlink) is unlinked, not
// written through, and the create is exclusive. Throws core::EnvironmentError.
Handle create_file(const std::filesystem::path& path);
Handle open_file_readonly(const std::filesystem::path& path);
// With track_attribute_order, attr_names() lists the group's attributes in the order written
// (key/value lists keep the caller's order).
Handle create_group(hid_t loc, const std::string& name, bool track_attribute_order = false);
Handle open_group(hid_t loc, const std::string& name);
Handle open_dataset(hid_t loc, const std::string& name);
bool exists(hid_t loc, const std::string& name);

template <class T>
hid_t native_type() {
  if constexpr (std::is_same_v<T, double>)
    return H5T_NATIVE_DOUBLE;
  else if constexpr (std::is_same_v<T, std::uint8_t>)
    return H5T_NATIVE_UINT8;
  else if constexpr (std::is_same_v<T, std::int8_t>)
    return H5T_NATIVE_INT8;
  else if constexpr (std::is_same_v<T, std::uint32_t>)
    return H5T_NATIVE_UINT32;
  else if constexpr (std::is_same_v<T, std::int32_t>)
    return H5T_NATIVE_INT32;
  else if constexpr (std::is_same_v<T, std::uint64_t>)
    return H5T_NATIVE_UINT64;
  else if constexpr (std::is_same_v<T, std::int64_t>)
    return H5T_NATIVE_INT64;
  else
    static_assert(sizeof(T) == 0, "no HDF5 type for T");
}

// Writes a contiguous dataset of the given shape (row-major). A zero-size dataset is created
// without a write, since HDF5 refuses a null buffer.
void write_raw(hid_t loc, const std::string& name, hid_t type, const void* data,
               std::span<const hsize_t> dims);

template <class T>
void write_array(hid_t loc, const std::string& name, std::span<const T> data,
                 std::span<const hsize_t> dims) {
  write_raw(loc, name, native_type<T>(), data.data(), dims);
}

template <class Vec>
void write_column(hid_t loc, const std::string& name, const Vec& v) {
  using T = typename Vec::value_type;
  const hsize_t dims[1] = {v.size()};
  write_array<T>(loc, name, std::span<const T>(v.data(), v.size()), dims);
}

// Shape of a dataset.
std::vector<hsize_t> dataset_dims(hid_t loc, const std::string& name);
void read_raw(hid_t loc, const std::string& name, hid_t type, void* data);

// Reads a dataset of any rank into `out` (resized to its element count).
template <class Vec>
void read_column(hid_t loc, const std::string& name, Vec& out) {
  using T = typename Vec::value_type;
  hsize_t count = 1;
  for (hsize_t d : dataset_dims(loc, name)) count *= d;
  out.resize(count);
  if (count > 0) read_raw(loc, name, native_type<T>(), out.data());
}

// A scalar dataset holding a fixed-length string (used for text too long for an attribute).
void write_string_dataset(hid_t loc, const std::string& name, std::string_view text);
std::string read_string_dataset(hid_t loc, const std::string& name);

void write_attr(hid_t obj, const std::string& name, double v);
void write_attr(hid_t obj, const std::string& name, std::int64_t v);
void write_attr(hid_t obj, const std::string& name, std::string_view v);
void write_attr(hid_t obj, const std::string& name, std::span<const double> v);
// Prevents a string literal from choosing the bool-like integer overload.
inline void write_attr(hid_t obj, const std::string& name, const char* v) {
  write_attr(obj, name, std::string_view(v));
}

double read_attr_double(hid_t obj, const std::string& name);
std::int64_t read_attr_int(hid_t obj, const std::string& name);
std::string read_attr_string(hid_t obj, const std::string& name);
std::vector<double> read_attr_doubles(hid_t obj, const std::string& name);
bool attr_exists(hid_t obj, const std::string& name);
// Whether the attribute holds a string, a floating or an integer value.
H5T_class_t attr_class(hid_t obj, const std::string& name);
std::vector<std::string> attr_names(hid_t obj);

// Reading helpers for untrusted files (checkpoints): every size they report can be checked
// against the file before anything is allocated for it.

// Size in bytes of the file holding `obj`.
hsize_t file_size(hid_t obj);

struct DatasetInfo {
  std::vector<hsize_t> dims;
  bool type_equal = false;    // stored exactly as the memory type asked about (no conversion)
  hsize_t storage_bytes = 0;  // bytes of data the file holds for it (0 when never written)
};
DatasetInfo dataset_info(hid_t loc, const std::string& name, hid_t mem_type);

// Attribute names of `obj` in alphabetical order (whatever the group's creation-order index).
std::vector<std::string> attr_names_by_name(hid_t obj);

// The stored bytes of an attribute of a fixed-size type (for strings: the fixed-length text
// with its padding). Throws when the type is variable-length or the value would exceed
// max_bytes, before allocating.
std::vector<unsigned char> read_attr_bytes(hid_t obj, const std::string& name, hsize_t max_bytes);

// Writes `list` as attributes of `obj` (create `obj` with track_attribute_order to keep the
// order); names must be unique.
void write_attribute_list(hid_t obj, const AttributeList& list);
// Reads every attribute of `obj`: strings, floating values as double, integers as int64.
AttributeList read_attribute_list(hid_t obj);

}  // namespace fracdem::io::h5
