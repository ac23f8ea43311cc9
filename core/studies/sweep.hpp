// Parameter sweeps (issue 11 item 5): a base case and grids over any case keys, each case run as
// `fracdem run BASE --out DIR/cases/<name> --set key=value...` in its own process, so a crash or
// a guard stop in one case does not end the sweep.
//
// A sweep file holds one [sweep] table (format: profiles/README.md, "Sweeps"). It is read into
// studies (one-axis or several-axis grids, product or zip), expanded into rows (study, case),
// and every case is validated by reading the base case with its overrides (read_case_file)
// before anything is written. Cases with the same resolved case text are one case, run once and
// shared by every study that names it (the base point of one-key-at-a-time studies).
//
// The sweep folder holds sweep.json (the manifest: a fingerprint of the base case as resolved
// and of the studies; a folder of another sweep is refused), cases/<name>/ (one run folder per
// case), sweep.csv and sweep.md (one row per study and case) and the trend plots.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace fracdem::core {

struct SweepAxis {
  std::string key;                  // a --set path: material.0.youngs_modulus, stage.1.steps
  std::vector<std::string> values;  // each as TOML text: 0.5, "30 MPa", [0, 0, 1]
  std::vector<std::string> where;   // file:line:column of each value, for messages
  std::string key_where;            // file:line:column of the key
};

struct SweepStudy {
  std::string name;
  bool zip = false;  // false: every combination (product); true: the i-th values together
  std::vector<SweepAxis> axes;
  std::string where;
};

struct SweepCase {
  std::string name;                    // folder under cases/: sanitised key values + a hash
  std::vector<std::string> overrides;  // the [sweep.set] ones, then key=value per axis
  std::string resolved_text;           // the base case after the overrides
  std::uint64_t hash = 0;              // of resolved_text: its identity
};

struct SweepRow {
  std::size_t study = 0, case_index = 0;
  std::vector<std::pair<std::string, std::string>> values;  // this study's keys and values
};

struct SweepSpec {
  std::string file;                    // the sweep file as given
  std::string name;                    // [sweep] name, default the file's stem
  std::filesystem::path case_path;     // the base case (relative paths: to the sweep file)
  std::vector<std::string> sets;       // [sweep.set] as key=value, applied to every case
  std::vector<std::string> set_where;  // their locations
  std::vector<SweepStudy> studies;
  std::vector<SweepCase> cases;  // unique, in first-row order
  std::vector<SweepRow> rows;    // study by study
  std::string case_fingerprint;  // 16 hex digits of the base case as resolved
  std::string grid_fingerprint;  // of the studies, axes and values
  std::string fingerprint() const { return case_fingerprint + grid_fingerprint; }
};

// Most cases one sweep may expand to; beyond it a sweep file is refused as a likely mistake.
constexpr std::size_t k_max_sweep_cases = 10000;

// Parses the sweep text and expands its rows; cases are not yet read (no SweepCase exists).
// Throws InputError naming file:line:column, the table, the key and what was expected.
SweepSpec read_sweep_text(std::string_view text, const std::string& file);
// read_sweep_text on the file, then resolve_sweep_cases.
SweepSpec read_sweep_file(const std::filesystem::path& file);
// Reads the base case once per row with its overrides (every key and value checked by the case
// reader: a key the case lacks or a value of the wrong unit is refused, naming the sweep file's
// line of the value and the case reader's message), merges rows whose cases resolve to the same
// text, names the cases and fingerprints the sweep.
void resolve_sweep_cases(SweepSpec& spec);

// Folder name of a case: for each (key, value) the key's last name segment and the value,
// sanitised to [A-Za-z0-9.+-], at most 60 characters, then '-' and 8 hex digits of `hash`.
std::string sweep_case_name(const std::vector<std::pair<std::string, std::string>>& values,
                            std::uint64_t hash);
// FNV-1a, 64 bit: a fingerprint of the text, not a secret.
std::uint64_t fnv1a(std::string_view text);

// sweep.json: fingerprints, the studies and the cases with their overrides.
std::string sweep_manifest(const SweepSpec& spec);
// Refuses (InputError) a folder whose sweep.json is of another sweep, saying whether the base
// case or the studies differ; `required`: a missing sweep.json is refused too (--collect).
void check_sweep_manifest(const std::filesystem::path& dir, const SweepSpec& spec, bool required);

// What a case's folder holds.
struct SweepCaseResult {
  std::string status;  // summary.json's status, or "missing", or a failure the runner saw
  bool completed = false;
  std::vector<std::pair<std::string, double>> numbers;  // the summary, flattened
};

// Every number of a summary.json: top-level keys as they are, objects joined with '.', array
// entries in brackets by their "name" when they have one, else by index (energy.kinetic,
// walls[top].stress, stages[load].steps, levels[2].aperture_mean_m). Non-finite values were written
// as null and come back as NaN. Throws InputError naming `file` when the text is no JSON.
struct SummaryFields {
  std::string status;
  std::vector<std::string> overrides;
  std::vector<std::pair<std::string, double>> numbers;
};
SummaryFields flatten_summary(std::string_view json, const std::string& file);

// The case's state on disk: completed only when summary.json says so and records exactly the
// case's overrides.
SweepCaseResult read_sweep_case(const std::filesystem::path& case_dir, const SweepCase& c);

// The table of rows: study, case, every swept key, status, then every number found in any case
// (csv) or the headline ones (md and plots: those outside arrays, e.g. aperture_mean_m,
// energy.kinetic, results.x; not walls[top].stress). When cases have `levels` (the fracture
// cell: one per closure stress), sweep.md adds a "Per level" table, one line per row and level
// of a completed case: a closure-stress study read off the levels instead of extra cases.
std::string sweep_csv(const SweepSpec& spec, const std::vector<SweepCaseResult>& results);
std::string sweep_markdown(const SweepSpec& spec, const std::vector<SweepCaseResult>& results);
bool is_headline_column(std::string_view name);

// The SLURM job-array script (one case per task, each `fracdem run` on its case; runnable by
// plain bash with SLURM_ARRAY_TASK_ID set) and the case list.
std::string sweep_slurm_script(const SweepSpec& spec, const std::filesystem::path& dir,
                               const std::string& fracdem_exe);
std::string sweep_case_list(const SweepSpec& spec);
// Quotes an argument for a POSIX shell.
std::string shell_quote(std::string_view s);

struct SweepRunOptions {
  std::filesystem::path dir;
  std::size_t jobs = 1;
  std::size_t threads = 0;  // per case; 0: hardware threads / jobs
  std::string fracdem_exe;  // the program the cases run with
};

struct SweepRunReport {
  std::vector<SweepCaseResult> results;  // per case
  std::size_t ran = 0, skipped = 0, failed = 0;
  int signal = 0;  // the stop signal, 0 when none came
};

// Runs every case not yet completed, `jobs` at a time. A case interrupted earlier resumes from
// its latest checkpoint (fresh when the resume is refused); SIGINT/SIGTERM/SIGHUP are forwarded
// to the running cases, which write their checkpoints; no further case starts. Prints one line
// per case event on stdout. The sweep folder must be locked by the caller.
SweepRunReport run_sweep(const SweepSpec& spec, const SweepRunOptions& options);

}  // namespace fracdem::core
