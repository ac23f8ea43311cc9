#include "core/io/h5_util.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <variant>

#include "core/io/input_error.hpp"

namespace fracdem::io::h5 {

namespace {

// HDF5 1.10 keeps the id of a file whose H5Fclose failed (a full disk while flushing) but frees
// the file itself; H5_term_library, which HDF5 runs at exit, then closes that id again and
// crashes in H5F__close_cb. So the library's own exit hook is turned off (this runs before any
// HDF5 call can initialise it) and ours skips the termination once a close has failed: every
// file a run keeps is closed explicitly before, and the process is ending. Hence every close of
// this code goes through Handle (reset or close_checked), which notes a failure.
std::atomic<bool> g_close_failed{false};

void terminate_library() {
  if (!g_close_failed.load()) H5close();
}

[[maybe_unused]] const bool g_exit_hook = [] {
  H5dont_atexit();
  return std::atexit(terminate_library) == 0;
}();

}  // namespace

Handle::Handle(hid_t id, Closer close, std::string_view what) : id_(id), close_(close) {
  if (id < 0) fail(what);
}

Handle& Handle::operator=(Handle&& o) noexcept {
  if (this != &o) {
    reset();
    id_ = o.id_;
    close_ = o.close_;
    o.id_ = -1;
  }
  return *this;
}

void Handle::reset() noexcept {
  if (id_ >= 0 && close_ && close_(id_) < 0) {
    // Nothing can be thrown here (this runs while unwinding); the caller's own error is the one
    // reported, and the library must not touch the half-closed object again at exit.
    g_close_failed = true;
    H5Eclear2(H5E_DEFAULT);
  }
  id_ = -1;
}

void Handle::close_checked(std::string_view what) {
  if (id_ < 0) return;
  const hid_t id = id_;
  id_ = -1;
  if (close_ && close_(id) < 0) {
    g_close_failed = true;
    fail(what);
  }
}

void silence_errors() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

namespace {

// What the HDF5 error stack says: the innermost two descriptions (the innermost says what went
// wrong at the bottom, e.g. "unable to open file", the next one which call it came from) and the
// errno of a failed system call, which the file driver writes into its description as
// "errno = N" (the description itself, with time, descriptor and buffer address, is cut short).
struct ErrorStack {
  std::string text;
  int errno_value = 0;
  unsigned seen = 0;
};

herr_t collect(unsigned, const H5E_error2_t* e, void* out) {
  auto& s = *static_cast<ErrorStack*>(out);
  std::string desc = e->desc ? e->desc : "unknown error";
  if (const std::size_t at = desc.find("errno = "); at != std::string::npos) {
    if (s.errno_value == 0) s.errno_value = std::atoi(desc.c_str() + at + 8);
    desc = desc.substr(0, desc.find(':'));
  }
  if (s.seen++ >= 2) return 0;
  if (!s.text.empty()) s.text += "; ";
  s.text += desc;
  if (e->func_name) {
    s.text += " (";
    s.text += e->func_name;
    s.text += ")";
  }
  return 0;
}

ErrorStack error_stack() {
  ErrorStack s;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, collect, &s);
  H5Eclear2(H5E_DEFAULT);
  return s;
}

Handle string_type(std::size_t len) {
  Handle t(H5Tcopy(H5T_C_S1), H5Tclose, "copying the string type");
  // HDF5 refuses a zero-size string type; an empty string is one NUL of padding.
  check(H5Tset_size(t, len > 0 ? len : 1), "setting a string size");
  check(H5Tset_strpad(t, H5T_STR_NULLPAD), "setting string padding");
  check(H5Tset_cset(t, H5T_CSET_UTF8), "setting a string character set");
  return t;
}

std::string read_string(hid_t obj, hid_t type, bool attribute) {
  if (H5Tget_class(type) != H5T_STRING) fail("value is not a string");
  if (H5Tis_variable_str(type) > 0) {
    // Written by another tool (h5py writes variable-length strings by default).
    Handle mem(H5Tcopy(H5T_C_S1), H5Tclose, "copying the string type");
    check(H5Tset_size(mem, H5T_VARIABLE), "setting a variable string size");
    char* p = nullptr;
    check(attribute ? H5Aread(obj, mem, &p) : H5Dread(obj, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, &p),
          "reading a variable-length string");
    std::string s = p ? p : "";
    H5free_memory(p);
    return s;
  }
  const std::size_t size = H5Tget_size(type);
  std::string s(size, '\0');
  Handle mem = string_type(size);
  check(attribute ? H5Aread(obj, mem, s.data())
                  : H5Dread(obj, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, s.data()),
        "reading a string");
  s.resize(s.find_last_not_of('\0') + 1);
  return s;
}

Handle open_attr(hid_t obj, const std::string& name) {
  return Handle(H5Aopen(obj, name.c_str(), H5P_DEFAULT), H5Aclose,
                "opening attribute '" + name + "'");
}

void write_attr_raw(hid_t obj, const std::string& name, hid_t type, const void* data, hsize_t count,
                    bool scalar) {
  if (H5Aexists(obj, name.c_str()) > 0) check(H5Adelete(obj, name.c_str()), "replacing " + name);
  Handle space(scalar ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &count, nullptr), H5Sclose,
               "creating a dataspace");
  Handle a(H5Acreate2(obj, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
           "creating attribute '" + name + "'");
  check(H5Awrite(a, type, data), "writing attribute '" + name + "'");
}

hssize_t attr_elements(hid_t a, const std::string& name) {
  Handle space(H5Aget_space(a), H5Sclose, "reading the shape of attribute '" + name + "'");
  return H5Sget_simple_extent_npoints(space);
}

}  // namespace

void fail(std::string_view what) {
  const ErrorStack stack = error_stack();
  std::string msg(what);
  // A refused system call (full disk, permission, read-only file system) is the machine's
  // doing, not the program's: the errno text leads and the HDF5 detail follows.
  if (stack.errno_value != 0)
    throw core::EnvironmentError(msg + ": " + std::strerror(stack.errno_value) +
                                 " [HDF5: " + stack.text + "]");
  if (!stack.text.empty()) msg += ": " + stack.text;
  throw std::runtime_error(msg);
}

Handle create_file(const std::filesystem::path& path) {
  silence_errors();
  const std::string what = "cannot create HDF5 file '" + path.string() + "'";
  // Whatever is at the name (a stale temporary, a planted symlink) is unlinked, not truncated
  // through, and the create is exclusive (O_CREAT|O_EXCL, which follows no link).
  struct stat st {};
  if (lstat(path.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode)) throw core::EnvironmentError(what + ": a folder has that name");
    if (unlink(path.c_str()) != 0 && errno != ENOENT)
      throw core::EnvironmentError(what +
                                   ": cannot remove the file there: " + std::strerror(errno));
  }
  Handle file(H5Fcreate(path.c_str(), H5F_ACC_EXCL, H5P_DEFAULT, H5P_DEFAULT), H5Fclose, what);
  // HDF5 first opens the name without O_CREAT to look for a file it has open already; a link
  // planted after the unlink would make that open follow it (harmlessly: read-only use, then
  // "file exists"). Check that what HDF5 holds is the regular file at the path.
  void* handle = nullptr;
  struct stat held {};
  if (H5Fget_vfd_handle(file, H5P_DEFAULT, &handle) < 0 || handle == nullptr ||
      fstat(*static_cast<int*>(handle), &held) != 0 || lstat(path.c_str(), &st) != 0 ||
      !S_ISREG(st.st_mode) || st.st_ino != held.st_ino || st.st_dev != held.st_dev) {
    H5Eclear2(H5E_DEFAULT);
    throw core::EnvironmentError(what + ": the name was replaced while the file was created");
  }
  return file;
}

Handle open_file_readonly(const std::filesystem::path& path) {
  silence_errors();
  return Handle(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose,
                "cannot open HDF5 file '" + path.string() + "'");
}

Handle create_group(hid_t loc, const std::string& name, bool track_attribute_order) {
  Handle gcpl(H5Pcreate(H5P_GROUP_CREATE), H5Pclose, "creating a group property list");
  if (track_attribute_order)
    check(H5Pset_attr_creation_order(gcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
          "asking for attribute creation order");
  return Handle(H5Gcreate2(loc, name.c_str(), H5P_DEFAULT, gcpl, H5P_DEFAULT), H5Gclose,
                "creating group '" + name + "'");
}

Handle open_group(hid_t loc, const std::string& name) {
  return Handle(H5Gopen2(loc, name.c_str(), H5P_DEFAULT), H5Gclose, "opening group '" + name + "'");
}

Handle open_dataset(hid_t loc, const std::string& name) {
  return Handle(H5Dopen2(loc, name.c_str(), H5P_DEFAULT), H5Dclose,
                "opening dataset '" + name + "'");
}

bool exists(hid_t loc, const std::string& name) {
  const htri_t r = H5Lexists(loc, name.c_str(), H5P_DEFAULT);
  if (r < 0) fail("looking up '" + name + "'");
  return r > 0;
}

void write_raw(hid_t loc, const std::string& name, hid_t type, const void* data,
               std::span<const hsize_t> dims) {
  Handle space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose,
               "creating the dataspace of '" + name + "'");
  Handle d(H5Dcreate2(loc, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
           H5Dclose, "creating dataset '" + name + "'");
  hsize_t count = 1;
  for (hsize_t n : dims) count *= n;
  if (count > 0)
    check(H5Dwrite(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "writing dataset '" + name + "'");
}

std::vector<hsize_t> dataset_dims(hid_t loc, const std::string& name) {
  Handle d = open_dataset(loc, name);
  Handle space(H5Dget_space(d), H5Sclose, "reading the shape of '" + name + "'");
  const int rank = H5Sget_simple_extent_ndims(space);
  if (rank < 0) fail("reading the rank of '" + name + "'");
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  if (rank > 0) check(H5Sget_simple_extent_dims(space, dims.data(), nullptr), "reading dims");
  return dims;
}

void read_raw(hid_t loc, const std::string& name, hid_t type, void* data) {
  Handle d = open_dataset(loc, name);
  check(H5Dread(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "reading dataset '" + name + "'");
}

void write_string_dataset(hid_t loc, const std::string& name, std::string_view text) {
  Handle type = string_type(text.size());
  Handle space(H5Screate(H5S_SCALAR), H5Sclose, "creating a scalar dataspace");
  Handle d(H5Dcreate2(loc, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
           H5Dclose, "creating dataset '" + name + "'");
  const std::string buf = text.empty() ? std::string(1, '\0') : std::string(text);
  check(H5Dwrite(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()),
        "writing dataset '" + name + "'");
}

std::string read_string_dataset(hid_t loc, const std::string& name) {
  Handle d = open_dataset(loc, name);
  Handle type(H5Dget_type(d), H5Tclose, "reading the type of '" + name + "'");
  return read_string(d, type, false);
}

void write_attr(hid_t obj, const std::string& name, double v) {
  write_attr_raw(obj, name, H5T_NATIVE_DOUBLE, &v, 1, true);
}

void write_attr(hid_t obj, const std::string& name, std::int64_t v) {
  write_attr_raw(obj, name, H5T_NATIVE_INT64, &v, 1, true);
}

void write_attr(hid_t obj, const std::string& name, std::string_view v) {
  Handle type = string_type(v.size());
  const std::string buf = v.empty() ? std::string(1, '\0') : std::string(v);
  write_attr_raw(obj, name, type, buf.data(), 1, true);
}

void write_attr(hid_t obj, const std::string& name, std::span<const double> v) {
  write_attr_raw(obj, name, H5T_NATIVE_DOUBLE, v.data(), v.size(), false);
}

double read_attr_double(hid_t obj, const std::string& name) {
  Handle a = open_attr(obj, name);
  if (attr_elements(a, name) != 1) fail("attribute '" + name + "' is not a single value");
  double v = 0;
  check(H5Aread(a, H5T_NATIVE_DOUBLE, &v), "reading attribute '" + name + "'");
  return v;
}

std::int64_t read_attr_int(hid_t obj, const std::string& name) {
  Handle a = open_attr(obj, name);
  if (attr_elements(a, name) != 1) fail("attribute '" + name + "' is not a single value");
  std::int64_t v = 0;
  check(H5Aread(a, H5T_NATIVE_INT64, &v), "reading attribute '" + name + "'");
  return v;
}

std::string read_attr_string(hid_t obj, const std::string& name) {
  Handle a = open_attr(obj, name);
  Handle type(H5Aget_type(a), H5Tclose, "reading the type of attribute '" + name + "'");
  return read_string(a, type, true);
}

std::vector<double> read_attr_doubles(hid_t obj, const std::string& name) {
  Handle a = open_attr(obj, name);
  const hssize_t n = attr_elements(a, name);
  if (n < 0) fail("reading the size of attribute '" + name + "'");
  std::vector<double> v(static_cast<std::size_t>(n));
  if (n > 0) check(H5Aread(a, H5T_NATIVE_DOUBLE, v.data()), "reading attribute '" + name + "'");
  return v;
}

bool attr_exists(hid_t obj, const std::string& name) {
  const htri_t r = H5Aexists(obj, name.c_str());
  if (r < 0) fail("looking up attribute '" + name + "'");
  return r > 0;
}

H5T_class_t attr_class(hid_t obj, const std::string& name) {
  Handle a = open_attr(obj, name);
  Handle type(H5Aget_type(a), H5Tclose, "reading the type of attribute '" + name + "'");
  return H5Tget_class(type);
}

std::vector<std::string> attr_names(hid_t obj) {
  H5O_info_t info;
  check(H5Oget_info2(obj, &info, H5O_INFO_NUM_ATTRS), "counting attributes");
  // Creation order is indexed only in groups made with track_attribute_order; elsewhere the
  // names come in alphabetical order.
  H5_index_t index = H5_INDEX_CRT_ORDER;
  if (info.num_attrs > 0 &&
      H5Aget_name_by_idx(obj, ".", index, H5_ITER_INC, 0, nullptr, 0, H5P_DEFAULT) < 0) {
    H5Eclear2(H5E_DEFAULT);
    index = H5_INDEX_NAME;
  }
  std::vector<std::string> names;
  for (hsize_t k = 0; k < info.num_attrs; ++k) {
    const ssize_t n = H5Aget_name_by_idx(obj, ".", index, H5_ITER_INC, k, nullptr, 0, H5P_DEFAULT);
    if (n < 0) fail("reading an attribute name");
    std::string s(static_cast<std::size_t>(n) + 1, '\0');
    if (H5Aget_name_by_idx(obj, ".", index, H5_ITER_INC, k, s.data(), s.size(), H5P_DEFAULT) < 0)
      fail("reading an attribute name");
    s.resize(static_cast<std::size_t>(n));
    names.push_back(std::move(s));
  }
  return names;
}

hsize_t file_size(hid_t obj) {
  Handle f(H5Iget_file_id(obj), H5Fclose, "finding the file of an object");
  hsize_t size = 0;
  check(H5Fget_filesize(f, &size), "reading the file size");
  return size;
}

DatasetInfo dataset_info(hid_t loc, const std::string& name, hid_t mem_type) {
  Handle d = open_dataset(loc, name);
  Handle space(H5Dget_space(d), H5Sclose, "reading the shape of '" + name + "'");
  const int rank = H5Sget_simple_extent_ndims(space);
  if (rank < 0) fail("reading the rank of '" + name + "'");
  DatasetInfo info;
  info.dims.resize(static_cast<std::size_t>(rank));
  if (rank > 0) check(H5Sget_simple_extent_dims(space, info.dims.data(), nullptr), "reading dims");
  Handle type(H5Dget_type(d), H5Tclose, "reading the type of '" + name + "'");
  const htri_t eq = H5Tequal(type, mem_type);
  if (eq < 0) fail("comparing the type of '" + name + "'");
  info.type_equal = eq > 0;
  info.storage_bytes = H5Dget_storage_size(d);
  return info;
}

std::vector<std::string> attr_names_by_name(hid_t obj) {
  H5O_info_t info;
  check(H5Oget_info2(obj, &info, H5O_INFO_NUM_ATTRS), "counting attributes");
  std::vector<std::string> names;
  for (hsize_t k = 0; k < info.num_attrs; ++k) {
    const ssize_t n =
        H5Aget_name_by_idx(obj, ".", H5_INDEX_NAME, H5_ITER_INC, k, nullptr, 0, H5P_DEFAULT);
    if (n < 0) fail("reading an attribute name");
    std::string s(static_cast<std::size_t>(n) + 1, '\0');
    if (H5Aget_name_by_idx(obj, ".", H5_INDEX_NAME, H5_ITER_INC, k, s.data(), s.size(),
                           H5P_DEFAULT) < 0)
      fail("reading an attribute name");
    s.resize(static_cast<std::size_t>(n));
    names.push_back(std::move(s));
  }
  return names;
}

std::vector<unsigned char> read_attr_bytes(hid_t obj, const std::string& name, hsize_t max_bytes) {
  Handle a = open_attr(obj, name);
  Handle type(H5Aget_type(a), H5Tclose, "reading the type of attribute '" + name + "'");
  if (H5Tdetect_class(type, H5T_VLEN) != 0 || H5Tis_variable_str(type) != 0)
    throw std::runtime_error("attribute '" + name + "' holds variable-length data");
  const hssize_t n = attr_elements(a, name);
  const std::size_t size = H5Tget_size(type);
  if (n < 0 || size == 0) fail("reading the size of attribute '" + name + "'");
  const auto count = static_cast<hsize_t>(n);
  if (count > max_bytes / size)
    throw std::runtime_error("attribute '" + name + "' claims " + std::to_string(count) + " x " +
                             std::to_string(size) + " bytes, more than the file holds");
  std::vector<unsigned char> bytes(count * size);
  if (!bytes.empty()) check(H5Aread(a, type, bytes.data()), "reading attribute '" + name + "'");
  return bytes;
}

void write_attribute_list(hid_t obj, const AttributeList& list) {
  for (const auto& [key, value] : list) {
    if (key.empty()) throw std::invalid_argument("an attribute needs a non-empty name");
    if (attr_exists(obj, key)) throw std::invalid_argument("attribute '" + key + "' given twice");
    std::visit([&, &k = key](const auto& v) { write_attr(obj, k, v); }, value);
  }
}

AttributeList read_attribute_list(hid_t obj) {
  AttributeList list;
  for (const std::string& name : attr_names(obj)) {
    switch (attr_class(obj, name)) {
      case H5T_STRING:
        list.emplace_back(name, read_attr_string(obj, name));
        break;
      case H5T_INTEGER:
        list.emplace_back(name, read_attr_int(obj, name));
        break;
      case H5T_FLOAT:
        list.emplace_back(name, read_attr_double(obj, name));
        break;
      default:
        throw std::runtime_error("attribute '" + name + "' is neither a string nor a number");
    }
  }
  return list;
}

}  // namespace fracdem::io::h5
