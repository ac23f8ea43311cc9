#include "core/io/run_folder.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <string>
#include <system_error>

#include "core/io/h5_util.hpp"
#include "core/io/input_error.hpp"

namespace fracdem::core {

namespace fs = std::filesystem;

namespace {

[[noreturn]] void fail_errno(const std::string& what, int err) {
  throw EnvironmentError(what + ": " + std::strerror(err));
}

std::string quoted(const fs::path& p) {
  std::string s(1, '\'');  // built up, not "'" + ...: GCC 12 warns wrongly (-Wrestrict) on that
  s += p.string();
  s += '\'';
  return s;
}

std::string read_all(int fd) {
  std::string text;
  char buf[512];
  off_t at = 0;
  for (;;) {
    const ssize_t n = pread(fd, buf, sizeof buf, at);
    if (n <= 0) break;
    text.append(buf, static_cast<std::size_t>(n));
    at += n;
    if (text.size() > 4096) break;  // a lock file is three short lines
  }
  return text;
}

void write_all(int fd, std::string_view text, const fs::path& path) {
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      fail_errno("cannot write " + quoted(path), errno);
    }
    done += static_cast<std::size_t>(n);
  }
}

// The value after `key ` on its own line of a lock file, or "".
std::string field(const std::string& text, const std::string& key) {
  std::size_t at = 0;
  while (at < text.size()) {
    const std::size_t end = std::min(text.find('\n', at), text.size());
    const std::string line = text.substr(at, end - at);
    if (line.rfind(key + " ", 0) == 0) return line.substr(key.size() + 1);
    at = end + 1;
  }
  return "";
}

std::string holder_text(const std::string& lock_text) {
  const std::string pid = field(lock_text, "pid");
  if (pid.empty()) return "PID unknown: its lock file is empty or unreadable";
  std::string s = "PID " + pid;
  const std::string host = field(lock_text, "host"), started = field(lock_text, "started");
  if (!host.empty()) s += " on " + host;
  if (!started.empty()) s += ", started " + started;
  return s;
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string host_name() {
  char buf[256] = {};
  if (gethostname(buf, sizeof buf - 1) != 0) return "";
  return buf;
}

bool has_suffix(const std::string& s, std::string_view suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// Names of the series in an earlier result.h5: the plot script wrote one <name>.png for each.
// An unreadable file names none (its PNGs, if any, are then left; energies.png still goes).
std::vector<std::string> series_names(const fs::path& result) {
  std::vector<std::string> names;
  try {
    const io::h5::Handle file = io::h5::open_file_readonly(result);
    if (!io::h5::exists(file, "series")) return names;
    const io::h5::Handle g = io::h5::open_group(file, "series");
    H5G_info_t info;
    io::h5::check(H5Gget_info(g, &info), "listing /series");
    for (hsize_t k = 0; k < info.nlinks; ++k) {
      char name[256] = {};
      if (H5Lget_name_by_idx(g, ".", H5_INDEX_NAME, H5_ITER_INC, k, name, sizeof name,
                             H5P_DEFAULT) > 0)
        names.emplace_back(name);
    }
  } catch (const std::exception&) {
    H5Eclear2(H5E_DEFAULT);
  }
  return names;
}

}  // namespace

RunFolder::RunFolder(fs::path dir) : dir_(std::move(dir)) {
  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (ec)
    throw EnvironmentError("cannot create the output folder " + quoted(dir_) + ": " + ec.message());
  if (!fs::is_directory(dir_, ec))
    throw EnvironmentError("the output folder " + quoted(dir_) + " is not a folder");
  const fs::path lock = dir_ / k_lock_name;
  // A run that releases its lock unlinks the file first; one that locked the unlinked file would
  // hold a lock nobody else sees, hence the check that the locked file is still the one at the
  // path, and the retry.
  for (int attempt = 0; attempt < 20 && fd_ < 0; ++attempt) {
    int fd = ::open(lock.c_str(), O_RDWR | O_CREAT | O_NOFOLLOW | O_CLOEXEC, 0644);
    if (fd < 0 && errno == ELOOP) {
      // fracdem never makes the lock file a symlink: a planted one is removed, not followed.
      remove_entry(lock);
      continue;
    }
    if (fd < 0) fail_errno("cannot create the lock file " + quoted(lock), errno);
    if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const int err = errno;
      if (err != EWOULDBLOCK) {
        ::close(fd);
        fail_errno("cannot lock " + quoted(lock), err);
      }
      // The holder writes its PID right after taking the lock; give it a moment to appear.
      std::string text = read_all(fd);
      for (int k = 0; k < 20 && field(text, "pid").empty(); ++k) {
        usleep(10000);
        text = read_all(fd);
      }
      ::close(fd);
      throw EnvironmentError("the output folder " + quoted(dir_) + " is in use by another run (" +
                             holder_text(text) +
                             "); two runs must not write into one folder: wait for it to end or "
                             "give another --out");
    }
    struct stat held {
    }, at_path{};
    if (fstat(fd, &held) != 0 || lstat(lock.c_str(), &at_path) != 0 ||
        held.st_ino != at_path.st_ino || held.st_dev != at_path.st_dev) {
      ::close(fd);
      continue;
    }
    const std::string earlier = read_all(fd);
    if (!earlier.empty()) {
      note_ = "took over the stale lock of " + holder_text(earlier) +
              ": that run ended without releasing it";
      const std::string pid = field(earlier, "pid");
      const long p = pid.empty() ? 0 : std::strtol(pid.c_str(), nullptr, 10);
      if (p > 0 && field(earlier, "host") == host_name() && ::kill(static_cast<pid_t>(p), 0) == 0)
        note_ += " (a process with that PID exists but holds no lock: the PID was reused)";
    }
    const std::string mine = "pid " + std::to_string(getpid()) + "\nstarted " + utc_now() +
                             "\nhost " + host_name() + "\n";
    if (ftruncate(fd, 0) != 0) {
      const int err = errno;
      ::close(fd);
      fail_errno("cannot write the lock file " + quoted(lock), err);
    }
    try {
      write_all(fd, mine, lock);
    } catch (...) {
      ::unlink(lock.c_str());
      ::close(fd);
      throw;
    }
    fd_ = fd;
  }
  if (fd_ < 0)
    throw EnvironmentError("cannot lock " + quoted(lock) +
                           ": the lock file kept being replaced by other runs");
}

RunFolder::~RunFolder() {
  if (fd_ < 0) return;
  // Unlink while still holding the lock, so that no other run can lock this file and then find
  // it gone (the constructor's inode check sends such a run back to the new file).
  ::unlink((dir_ / k_lock_name).c_str());
  ::close(fd_);
}

std::vector<std::string> RunFolder::clear_earlier_outputs(const fs::path& keep) {
  // The figures of `fracdem plot` (apps/fracdem_plot.py, fracdem_paraview.py) are outputs too:
  // an earlier run's must not pass for this one's.
  static constexpr std::string_view fixed[] = {
      "result.h5",         "result.xmf",  "summary.json",     "series.csv",       "case.toml",
      "energies.png",      "energy.png",  "walls.png",        "bonds.png",        "convergence.png",
      "stress_strain.png", "closure.png", "aperture_map.png", "cell_section.png", "paraview.png"};
  std::vector<std::string> pngs;
  if (fs::exists(fs::symlink_status(dir_ / "result.h5")))
    for (const std::string& s : series_names(dir_ / "result.h5")) pngs.push_back(s + ".png");
  auto is_output = [&](std::string name) {
    if (has_suffix(name, ".tmp")) name.resize(name.size() - 4);
    if (std::find(std::begin(fixed), std::end(fixed), name) != std::end(fixed)) return true;
    if (name.rfind("checkpoint_", 0) == 0 && has_suffix(name, ".h5")) return true;
    return std::find(pngs.begin(), pngs.end(), name) != pngs.end();
  };
  std::error_code ec;
  std::vector<std::string> removed;
  for (fs::directory_iterator it(dir_, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    std::error_code entry_ec;  // an entry that vanished meanwhile is simply not there
    if (!is_output(name) || it->symlink_status(entry_ec).type() == fs::file_type::directory)
      continue;
    if (!keep.empty() && fs::equivalent(it->path(), keep, entry_ec)) continue;
    removed.push_back(name);
  }
  if (ec)
    throw EnvironmentError("cannot list the output folder " + quoted(dir_) + ": " + ec.message());
  for (const std::string& name : removed) remove_entry(dir_ / name);
  std::sort(removed.begin(), removed.end());
  return removed;
}

void remove_entry(const fs::path& path) {
  struct stat st {};
  if (lstat(path.c_str(), &st) != 0) {
    if (errno == ENOENT) return;
    fail_errno("cannot inspect " + quoted(path), errno);
  }
  if (S_ISDIR(st.st_mode))
    throw EnvironmentError(quoted(path) + " is a folder where fracdem writes a file; move it away");
  if (::unlink(path.c_str()) != 0 && errno != ENOENT)
    fail_errno("cannot remove " + quoted(path), errno);
}

int create_exclusive(const fs::path& path) {
  remove_entry(path);
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd < 0) fail_errno("cannot create " + quoted(path), errno);
  return fd;
}

void write_new_file(const fs::path& path, std::string_view text) {
  const int fd = create_exclusive(path);
  try {
    write_all(fd, text, path);
    // Delayed allocation may report a full disk only here.
    if (fsync(fd) != 0) fail_errno("cannot write " + quoted(path), errno);
  } catch (...) {
    ::close(fd);
    ::unlink(path.c_str());
    throw;
  }
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(path.c_str());
    fail_errno("cannot write " + quoted(path), err);
  }
}

void write_file_atomically(const fs::path& path, std::string_view text) {
  const fs::path tmp = path.string() + ".tmp";
  write_new_file(tmp, text);
  try {
    rename_file(tmp, path);
  } catch (...) {
    ::unlink(tmp.c_str());
    throw;
  }
}

void rename_file(const fs::path& from, const fs::path& to) {
  if (std::rename(from.c_str(), to.c_str()) != 0)
    fail_errno("cannot rename " + quoted(from) + " to " + quoted(to), errno);
}

}  // namespace fracdem::core
