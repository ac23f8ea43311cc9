// The output folder of one run, and the way files get into it (issue 9, items 3 and 5).
//
// One run per folder: RunFolder takes an exclusive flock on `<folder>/.fracdem.lock` (which holds
// the owner's PID, start time and host) for its whole lifetime, so a second run into the same
// folder is refused naming the first one's PID instead of mixing or deleting its files. A lock
// file that nobody holds is what a killed run leaves; it is taken over with a note.
//
// Safe files: every temporary is a new file this process created (O_CREAT|O_EXCL|O_NOFOLLOW);
// whatever stood at its name before (a stale temporary, a planted symlink) is unlinked, never
// followed, so a link to a file outside the folder cannot make a run overwrite that file.
// Unlinking a stale temporary is safe only because the folder lock says no other run is writing.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace fracdem::core {

class RunFolder {
 public:
  static constexpr const char* k_lock_name = ".fracdem.lock";

  // Creates `dir` (and its parents) and locks it. Throws EnvironmentError naming the path and the
  // errno text when the folder or its lock file cannot be made, and naming the holder's PID when
  // another run holds the lock.
  explicit RunFolder(std::filesystem::path dir);
  // Removes the lock file and releases the lock.
  ~RunFolder();
  RunFolder(const RunFolder&) = delete;
  RunFolder& operator=(const RunFolder&) = delete;

  const std::filesystem::path& path() const { return dir_; }
  // Says that a stale lock (its run is gone) was taken over; empty otherwise.
  const std::string& note() const { return note_; }

  // Removes every file of an earlier run that this run's files could be mistaken for or mixed
  // with: checkpoint_*.h5 (whichever case wrote them), result.h5, result.xmf, summary.json,
  // series.csv, case.toml, the plot PNGs (energies.png and <series>.png for each series of the
  // earlier result.h5) and left-over temporaries of all of these. `keep` (the checkpoint a run
  // resumes from) survives. Returns the names removed, sorted. Throws EnvironmentError.
  std::vector<std::string> clear_earlier_outputs(const std::filesystem::path& keep = {});

 private:
  std::filesystem::path dir_;
  int fd_ = -1;
  std::string note_;
};

// Unlinks `path` unless it is a directory; a symlink is removed, its target left alone. A
// missing entry is fine. Throws EnvironmentError with the errno text.
void remove_entry(const std::filesystem::path& path);

// Creates `path` as a new file of this process (after remove_entry) and returns its descriptor,
// open for writing. A link planted between the unlink and the create makes it fail rather than be
// followed. Throws EnvironmentError with the errno text.
int create_exclusive(const std::filesystem::path& path);

// Writes `text` into a new file `path` (create_exclusive), syncs and closes it, checking every
// step: a full disk shows up here, not later. Throws EnvironmentError; the partial file is removed.
void write_new_file(const std::filesystem::path& path, std::string_view text);

// Writes `text` to `path`.tmp (write_new_file) and renames it to `path`, so that a reader sees
// the earlier file or the whole new one, never a part. Throws EnvironmentError.
void write_file_atomically(const std::filesystem::path& path, std::string_view text);

// rename(2) that throws EnvironmentError naming both paths and the errno text.
void rename_file(const std::filesystem::path& from, const std::filesystem::path& to);

}  // namespace fracdem::core
