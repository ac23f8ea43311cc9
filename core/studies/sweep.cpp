#include "core/studies/sweep.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <toml++/toml.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include "core/io/case_file.hpp"
#include "core/io/input_error.hpp"
#include "core/io/text.hpp"

namespace fs = std::filesystem;

namespace fracdem::core {

namespace {

// ---------------------------------------------------------------- sweep file

std::string where(const std::string& file, const toml::source_region& r) {
  if (!r.begin) return file;
  return file + ":" + std::to_string(r.begin.line) + ":" + std::to_string(r.begin.column);
}

// Refuses keys of `t` not in `known`, with a suggestion, so a misspelt key is never ignored.
void known_keys(const toml::table& t, const std::string& file, const std::string& table,
                const std::vector<std::string>& known) {
  for (auto&& [k, v] : t) {
    const std::string key(k.str());
    if (std::find(known.begin(), known.end(), key) != known.end()) continue;
    std::string list;
    for (const auto& c : known) list += (list.empty() ? "" : ", ") + c;
    const std::string hint = did_you_mean(key, known);
    throw InputError(where(file, k.source()) + ": " + table + ": unknown key '" + key + "'" + hint +
                     "; known keys: " + list);
  }
}

// The value as TOML text, as a --set option takes it; a float in its shortest form that reads
// back the same (0.05, not toml++'s 0.050000000000000003), since values become folder names.
std::string toml_text(const toml::node& n) {
  if (const auto* f = n.as_floating_point()) {
    const double v = f->get();
    if (std::isnan(v)) return "nan";
    if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
    char buf[64];
    const auto r = std::to_chars(buf, buf + sizeof buf, v);
    std::string out(buf, r.ptr);
    if (out.find_first_of(".e") == std::string::npos) out += ".0";
    return out;
  }
  if (const auto* a = n.as_array()) {
    std::string out = "[";
    for (std::size_t k = 0; k < a->size(); ++k) out += (k ? ", " : "") + toml_text(*a->get(k));
    return out + "]";
  }
  toml::table t;
  t.insert("v", n);
  std::ostringstream os;
  os << toml::toml_formatter{t, toml::format_flags::none};
  std::string s = os.str();
  if (s.rfind("v = ", 0) == 0) s = s.substr(4);
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  return s;
}

bool valid_name(std::string_view s) {
  if (s.empty() || s.size() > 64 || s.front() == ' ' || s.back() == ' ') return false;
  for (const char c : s)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '-' && c != '.' &&
        c != ' ')
      return false;
  return true;
}

std::string name_of(const toml::table& t, const std::string& file, const std::string& table,
                    const std::string& fallback) {
  const toml::node* n = t.get("name");
  if (!n) return fallback;
  if (!n->is_string() || !valid_name(n->as_string()->get()))
    throw InputError(where(file, n->source()) + ": " + table +
                     ": key 'name': expected a name of 1 to 64 letters, digits, '_', '-', '.' "
                     "and spaces (not first or last)");
  return n->as_string()->get();
}

// `check_keys`: false for a one-axis study, whose table the study's key check covers.
SweepAxis read_axis(const toml::table& t, const std::string& file, const std::string& table,
                    bool check_keys = true) {
  if (check_keys) known_keys(t, file, table, {"key", "values"});
  SweepAxis a;
  const toml::node* key = t.get("key");
  if (!key) throw InputError(where(file, t.source()) + ": " + table + ": missing key 'key'");
  a.key_where = where(file, key->source());
  if (!key->is_string() || key->as_string()->get().empty())
    throw InputError(a.key_where + ": " + table +
                     ": key 'key': expected a case key as a dotted path, e.g. "
                     "\"material.0.youngs_modulus\"");
  a.key = key->as_string()->get();
  for (std::size_t p = 0; p <= a.key.size();) {
    const std::size_t q = std::min(a.key.find('.', p), a.key.size());
    const std::string part = a.key.substr(p, q - p);
    const bool ok = !part.empty() && std::all_of(part.begin(), part.end(), [](char c) {
      return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-';
    });
    if (!ok)
      throw InputError(a.key_where + ": " + table + ": key 'key' = '" + a.key +
                       "': expected a dotted path of names and indices, e.g. "
                       "\"stage.1.target_stress\" (no '=', spaces or empty parts)");
    p = q + 1;
  }
  const toml::node* values = t.get("values");
  if (!values) throw InputError(where(file, t.source()) + ": " + table + ": missing key 'values'");
  const toml::array* arr = values->as_array();
  if (!arr)
    throw InputError(where(file, values->source()) + ": " + table +
                     ": key 'values': expected an array of the values of '" + a.key + "'");
  if (arr->empty())
    throw InputError(where(file, values->source()) + ": " + table + ": key 'values' of '" + a.key +
                     "' is empty: expected at least one value");
  for (const auto& v : *arr) {
    if (v.is_table())
      throw InputError(where(file, v.source()) + ": " + table + ": a value of '" + a.key +
                       "' is a table: expected a number, a string or an array");
    const std::string text = toml_text(v);
    if (std::find(a.values.begin(), a.values.end(), text) != a.values.end())
      throw InputError(where(file, v.source()) + ": " + table + ": value " + text + " of '" +
                       a.key + "' is given twice");
    a.values.push_back(text);
    a.where.push_back(where(file, v.source()));
  }
  return a;
}

bool read_mode(const toml::table& t, const std::string& file, const std::string& table) {
  const toml::node* n = t.get("mode");
  if (!n) return false;
  if (n->is_string() && n->as_string()->get() == "grid") return false;
  if (n->is_string() && n->as_string()->get() == "zip") return true;
  throw InputError(where(file, n->source()) + ": " + table +
                   ": key 'mode': expected \"grid\" (every combination) or \"zip\" (the i-th "
                   "values of every axis together)");
}

void check_study(const SweepStudy& s, const std::string& table) {
  for (std::size_t i = 0; i < s.axes.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (s.axes[i].key == s.axes[j].key)
        throw InputError(s.axes[i].key_where + ": " + table + ": key '" + s.axes[i].key +
                         "' is swept twice (also at " + s.axes[j].key_where + ")");
  if (s.zip)
    for (const auto& a : s.axes)
      if (a.values.size() != s.axes[0].values.size())
        throw InputError(a.key_where + ": " + table + ": mode \"zip\" takes the i-th value of " +
                         "every axis together, but '" + a.key + "' has " +
                         std::to_string(a.values.size()) + " values and '" + s.axes[0].key +
                         "' has " + std::to_string(s.axes[0].values.size()));
}

std::vector<const toml::table*> tables_of(const toml::table& t, const std::string& key,
                                          const std::string& file, const std::string& table) {
  std::vector<const toml::table*> out;
  const toml::node* n = t.get(key);
  if (!n) return out;
  const toml::array* a = n->as_array();
  if (!a || !a->is_array_of_tables())
    throw InputError(where(file, n->source()) + ": " + table + ": key '" + key +
                     "': expected an array of tables, [[" + table.substr(1, table.size() - 2) +
                     "." + key + "]]");
  for (const auto& e : *a) out.push_back(e.as_table());
  return out;
}

// [sweep.set] a.b.c = v (dotted or quoted keys) flattened to "a.b.c=v".
void flatten_set(const toml::table& t, const std::string& prefix, const std::string& file,
                 SweepSpec& spec) {
  for (auto&& [k, v] : t) {
    const std::string key =
        prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (v.is_table()) {
      flatten_set(*v.as_table(), key, file, spec);
      continue;
    }
    spec.sets.push_back(key + "=" + toml_text(v));
    spec.set_where.push_back(where(file, v.source()));
  }
}

std::string hex(std::uint64_t v, int digits) {
  char buf[20];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return std::string(buf + 16 - digits);
}

}  // namespace

std::uint64_t fnv1a(std::string_view text) {
  std::uint64_t h = 14695981039346656037ull;
  for (const char c : text) {
    h ^= static_cast<unsigned char>(c);
    h *= 1099511628211ull;
  }
  return h;
}

SweepSpec read_sweep_text(std::string_view text, const std::string& file) {
  toml::table root;
  try {
    root = toml::parse(text, file);
  } catch (const toml::parse_error& e) {
    throw InputError(where(file, e.source()) +
                     ": TOML syntax error: " + std::string(e.description()));
  }
  const toml::node* sweep_node = root.get("sweep");
  if (!sweep_node || !sweep_node->is_table())
    throw InputError(file +
                     ": a sweep file needs a [sweep] table (case = \"CASE.toml\" and "
                     "[[sweep.axis]] or [[sweep.study]] entries); see profiles/README.md");
  known_keys(root, file, "the top level of a sweep file", {"sweep"});
  const toml::table& sw = *sweep_node->as_table();
  known_keys(sw, file, "[sweep]", {"case", "name", "mode", "set", "axis", "study"});
  SweepSpec spec;
  spec.file = file;
  spec.name = name_of(sw, file, "[sweep]", fs::path(file).stem().string());
  if (spec.name.empty()) spec.name = "sweep";
  const toml::node* c = sw.get("case");
  if (!c || !c->is_string() || c->as_string()->get().empty())
    throw InputError((c ? where(file, c->source()) : where(file, sw.source())) +
                     ": [sweep]: key 'case': expected the base case file, relative to the sweep "
                     "file, e.g. case = \"impact.toml\"");
  spec.case_path = fs::path(c->as_string()->get());
  if (spec.case_path.is_relative())
    spec.case_path = (fs::path(file).parent_path() / spec.case_path).lexically_normal();
  if (const toml::node* s = sw.get("set")) {
    if (!s->is_table())
      throw InputError(where(file, s->source()) +
                       ": [sweep]: key 'set': expected a table of case keys, [sweep.set] with "
                       "e.g. \"stage.0.steps\" = 200");
    flatten_set(*s->as_table(), "", file, spec);
  }
  const auto axes = tables_of(sw, "axis", file, "[sweep]");
  const auto studies = tables_of(sw, "study", file, "[sweep]");
  if (!axes.empty() && !studies.empty())
    throw InputError(where(file, sw.source()) +
                     ": [sweep]: give either [[sweep.axis]] entries (one grid) or "
                     "[[sweep.study]] entries (several), not both");
  if (axes.empty() && studies.empty())
    throw InputError(where(file, sw.source()) +
                     ": [sweep]: nothing is swept; add [[sweep.axis]] key = \"...\", values = "
                     "[...] (or [[sweep.study]] entries)");
  if (!axes.empty()) {
    SweepStudy s;
    s.name = spec.name;
    s.zip = read_mode(sw, file, "[sweep]");
    s.where = where(file, sw.source());
    for (std::size_t k = 0; k < axes.size(); ++k)
      s.axes.push_back(read_axis(*axes[k], file, "[[sweep.axis]] #" + std::to_string(k + 1)));
    check_study(s, "[sweep]");
    spec.studies.push_back(std::move(s));
  } else {
    if (const toml::node* m = sw.get("mode"))
      throw InputError(where(file, m->source()) +
                       ": [sweep]: key 'mode' applies to [[sweep.axis]]; with studies give it "
                       "in each [[sweep.study]]");
    for (std::size_t k = 0; k < studies.size(); ++k) {
      const toml::table& t = *studies[k];
      const std::string table = "[[sweep.study]] #" + std::to_string(k + 1);
      known_keys(t, file, table, {"name", "mode", "key", "values", "axis"});
      SweepStudy s;
      s.name = name_of(t, file, table, "study" + std::to_string(k + 1));
      const std::string named = table + " '" + s.name + "'";
      s.zip = read_mode(t, file, named);
      s.where = where(file, t.source());
      const auto sub = tables_of(t, "axis", file, "[sweep.study]");
      if (t.contains("key") || t.contains("values")) {
        if (!sub.empty())
          throw InputError(s.where + ": " + named +
                           ": give either key and values (one axis) or [[sweep.study.axis]] "
                           "entries, not both");
        s.axes.push_back(read_axis(t, file, named, false));
      } else {
        if (sub.empty())
          throw InputError(s.where + ": " + named +
                           ": nothing is swept; give key = \"...\" and values = [...]");
        for (std::size_t a = 0; a < sub.size(); ++a)
          s.axes.push_back(
              read_axis(*sub[a], file, named + " [[sweep.study.axis]] #" + std::to_string(a + 1)));
      }
      check_study(s, named);
      for (const auto& o : spec.studies)
        if (o.name == s.name)
          throw InputError(s.where + ": " + named + ": a study of this name comes earlier");
      spec.studies.push_back(std::move(s));
    }
  }
  // Rows: study by study; a grid's first axis varies slowest, as nested loops in file order.
  for (std::size_t si = 0; si < spec.studies.size(); ++si) {
    const SweepStudy& s = spec.studies[si];
    std::size_t n = s.zip ? s.axes[0].values.size() : 1;
    if (!s.zip)
      for (const auto& a : s.axes) {
        n *= a.values.size();
        if (n > k_max_sweep_cases) break;
      }
    if (n + spec.rows.size() > k_max_sweep_cases)
      throw InputError(s.where + ": study '" + s.name + "' expands to more than " +
                       std::to_string(k_max_sweep_cases) +
                       " cases with the ones before it; split the sweep or use mode = \"zip\"");
    for (std::size_t r = 0; r < n; ++r) {
      SweepRow row;
      row.study = si;
      std::size_t rest = r;
      std::vector<std::size_t> pick(s.axes.size());
      for (std::size_t a = s.axes.size(); a-- > 0;) {
        pick[a] = s.zip ? r : rest % s.axes[a].values.size();
        if (!s.zip) rest /= s.axes[a].values.size();
      }
      for (std::size_t a = 0; a < s.axes.size(); ++a)
        row.values.emplace_back(s.axes[a].key, s.axes[a].values[pick[a]]);
      spec.rows.push_back(std::move(row));
    }
  }
  return spec;
}

std::string sweep_case_name(const std::vector<std::pair<std::string, std::string>>& values,
                            std::uint64_t hash) {
  std::string name;
  for (const auto& [key, value] : values) {
    // The last segment that is a name, not an index: generate.1.sieve -> sieve.
    std::string label = key;
    for (std::size_t end = key.size(); end > 0;) {
      const std::size_t dot = key.rfind('.', end - 1);
      const std::size_t begin = dot == std::string::npos ? 0 : dot + 1;
      label = key.substr(begin, end - begin);
      if (!std::all_of(label.begin(), label.end(), ::isdigit) || begin == 0) break;
      end = begin - 1;
    }
    std::string part = label + "-";
    for (const char c : value) {
      if (std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '+' || c == '-' ||
          c == '_')
        part += c;
      else if (c == ' ' || c == '"' || c == '\'')
        continue;
      else if (part.back() != '-')
        part += '-';
    }
    while (part.size() > 1 && part.back() == '-') part.pop_back();
    name += (name.empty() ? "" : "_") + part;
  }
  if (name.size() > 60) name.resize(60);
  while (!name.empty() && (name.back() == '-' || name.back() == '_' || name.back() == '.'))
    name.pop_back();
  if (name.empty() || name.front() == '.' || name.front() == '-') name = "case" + name;
  return name + "-" + hex(hash, 8);
}

void resolve_sweep_cases(SweepSpec& spec) {
  const std::string case_file = spec.case_path.string();
  {
    std::error_code ec;
    if (!fs::is_regular_file(spec.case_path, ec))
      throw InputError(spec.file + ": [sweep]: key 'case': '" + case_file +
                       "' is no case file (paths are relative to the sweep file)");
  }
  // The base case with [sweep.set]: its resolved text is what the fingerprint keeps of it.
  try {
    spec.case_fingerprint = hex(fnv1a(read_case_file(spec.case_path, spec.sets).resolved_text), 16);
  } catch (const InputError& e) {
    std::string at;
    for (std::size_t k = 0; k < spec.sets.size(); ++k)
      if (std::string(e.what()).find("--set " + spec.sets[k]) != std::string::npos)
        at = spec.set_where[k] + ": [sweep.set]: ";
    throw InputError(at + "the base case '" + case_file + "' with [sweep.set]: " + e.what());
  }
  std::map<std::uint64_t, std::size_t> by_hash;
  std::set<std::string> names;
  spec.cases.clear();
  for (auto& row : spec.rows) {
    std::vector<std::string> overrides = spec.sets;
    for (const auto& [k, v] : row.values) overrides.push_back(k + "=" + v);
    CaseSpec c;
    try {
      c = read_case_file(spec.case_path, overrides);
    } catch (const InputError& e) {
      // Name the sweep file's line of the value that the case reader refused.
      const SweepStudy& s = spec.studies[row.study];
      const std::string msg = e.what();
      std::string at = s.where, which;
      for (std::size_t a = 0; a < s.axes.size(); ++a) {
        const auto& [key, value] = row.values[a];
        if (msg.find("--set " + key + "=") == std::string::npos) continue;
        const auto& vals = s.axes[a].values;
        at = s.axes[a].where[std::find(vals.begin(), vals.end(), value) - vals.begin()];
        which = " key '" + key + "' value " + value;
      }
      throw InputError(at + ": study '" + s.name + "'" + which + ": the case '" + case_file +
                       "' refuses it: " + msg);
    }
    const std::uint64_t h = fnv1a(c.resolved_text);
    if (const auto it = by_hash.find(h); it != by_hash.end()) {
      row.case_index = it->second;
      continue;
    }
    SweepCase sc;
    sc.hash = h;
    sc.overrides = std::move(overrides);
    sc.resolved_text = std::move(c.resolved_text);
    sc.name = sweep_case_name(row.values, h);
    // Two texts with the same 32 low hash bits and the same values cannot share a folder.
    while (names.count(sc.name)) sc.name += "x";
    names.insert(sc.name);
    row.case_index = spec.cases.size();
    by_hash.emplace(h, spec.cases.size());
    spec.cases.push_back(std::move(sc));
  }
  std::string grid = "fracdem sweep 1\n";
  for (const auto& s : spec.studies) {
    grid += "study " + s.name + (s.zip ? " zip\n" : " grid\n");
    for (const auto& a : s.axes) {
      grid += "  " + a.key + " =";
      for (const auto& v : a.values) grid += " " + v + " |";
      grid += "\n";
    }
  }
  spec.grid_fingerprint = hex(fnv1a(grid), 16);
}

SweepSpec read_sweep_file(const fs::path& file) {
  SweepSpec spec = read_sweep_text(read_regular_file(file, "sweep file"), file.string());
  resolve_sweep_cases(spec);
  return spec;
}

// ---------------------------------------------------------------- JSON

namespace {

struct Json {
  enum Kind { null, boolean, number, string, array, object } kind = null;
  double num = 0;
  std::string str;
  std::vector<Json> items;
  std::vector<std::pair<std::string, Json>> members;
};

class JsonParser {
 public:
  JsonParser(std::string_view t, const std::string& file) : t_(t), file_(file) {}

  Json document() {
    Json v = value(0);
    space();
    if (p_ != t_.size()) fail("text after the JSON value");
    return v;
  }

 private:
  std::string_view t_;
  const std::string& file_;
  std::size_t p_ = 0;

  [[noreturn]] void fail(const std::string& what) {
    throw InputError(file_ + ": not the JSON fracdem writes (" + what + " at byte " +
                     std::to_string(p_) + ")");
  }
  void space() {
    while (p_ < t_.size() && std::isspace(static_cast<unsigned char>(t_[p_]))) ++p_;
  }
  bool eat(char c) {
    space();
    if (p_ < t_.size() && t_[p_] == c) return ++p_, true;
    return false;
  }
  std::string text() {
    if (!eat('"')) fail("expected a string");
    std::string out;
    while (p_ < t_.size() && t_[p_] != '"') {
      char c = t_[p_++];
      if (c == '\\') {
        if (p_ >= t_.size()) break;
        c = t_[p_++];
        if (c == 'n')
          c = '\n';
        else if (c == 't')
          c = '\t';
        else if (c == 'u') {
          if (p_ + 4 > t_.size()) fail("a short \\u escape");
          c = static_cast<char>(std::stoi(std::string(t_.substr(p_, 4)), nullptr, 16));
          p_ += 4;
        }
      }
      out += c;
    }
    if (p_ >= t_.size()) fail("an unterminated string");
    ++p_;
    return out;
  }
  Json value(int depth) {
    if (depth > 64) fail("nesting deeper than 64");
    space();
    if (p_ >= t_.size()) fail("the text ends early");
    Json v;
    const char c = t_[p_];
    if (c == '{') {
      ++p_;
      v.kind = Json::object;
      if (eat('}')) return v;
      do {
        std::string k = text();
        if (!eat(':')) fail("expected ':'");
        v.members.emplace_back(std::move(k), value(depth + 1));
      } while (eat(','));
      if (!eat('}')) fail("expected '}'");
    } else if (c == '[') {
      ++p_;
      v.kind = Json::array;
      if (eat(']')) return v;
      do v.items.push_back(value(depth + 1));
      while (eat(','));
      if (!eat(']')) fail("expected ']'");
    } else if (c == '"') {
      v.kind = Json::string;
      v.str = text();
    } else if (t_.substr(p_, 4) == "true" || t_.substr(p_, 5) == "false") {
      v.kind = Json::boolean;
      v.num = t_[p_] == 't';
      p_ += t_[p_] == 't' ? 4 : 5;
    } else if (t_.substr(p_, 4) == "null") {
      p_ += 4;
    } else {
      const std::size_t start = p_;
      while (p_ < t_.size() && std::strchr("+-0123456789.eE", t_[p_])) ++p_;
      if (p_ == start) fail("an unexpected character");
      v.kind = Json::number;
      try {
        v.num = std::stod(std::string(t_.substr(start, p_ - start)));
      } catch (const std::exception&) {
        fail("a malformed number");
      }
    }
    return v;
  }
};

void flatten(const Json& v, const std::string& path,
             std::vector<std::pair<std::string, double>>& out) {
  switch (v.kind) {
    case Json::number:
      out.emplace_back(path, v.num);
      break;
    case Json::null:
      out.emplace_back(path, NAN);
      break;
    case Json::object:
      for (const auto& [k, m] : v.members) flatten(m, path.empty() ? k : path + "." + k, out);
      break;
    case Json::array:
      for (std::size_t k = 0; k < v.items.size(); ++k) {
        std::string label = std::to_string(k);
        for (const auto& [mk, mv] : v.items[k].members)
          if (mk == "name" && mv.kind == Json::string) label = mv.str;
        flatten(v.items[k], path + "[" + label + "]", out);
      }
      break;
    default:
      break;  // strings and booleans are no results to tabulate
  }
}

}  // namespace

SummaryFields flatten_summary(std::string_view json, const std::string& file) {
  const Json doc = JsonParser(json, file).document();
  if (doc.kind != Json::object) throw InputError(file + ": expected a JSON object");
  SummaryFields f;
  for (const auto& [k, v] : doc.members) {
    if (k == "status" && v.kind == Json::string) {
      f.status = v.str;
    } else if (k == "overrides" && v.kind == Json::array) {
      for (const auto& o : v.items)
        if (o.kind == Json::string) f.overrides.push_back(o.str);
    } else {
      flatten(v, k, f.numbers);
    }
  }
  return f;
}

SweepCaseResult read_sweep_case(const fs::path& case_dir, const SweepCase& c) {
  SweepCaseResult r;
  const fs::path summary = case_dir / "summary.json";
  std::error_code ec;
  if (!fs::is_regular_file(summary, ec)) {
    r.status = "missing";
    return r;
  }
  SummaryFields f;
  try {
    f = flatten_summary(read_regular_file(summary, "summary"), summary.string());
  } catch (const InputError&) {
    r.status = "unreadable summary.json";
    return r;
  }
  if (f.overrides != c.overrides) {
    r.status = "other overrides in summary.json";
    return r;
  }
  r.status = f.status.empty() ? "no status" : f.status;
  r.completed = f.status == "completed";
  r.numbers = std::move(f.numbers);
  return r;
}

std::string sweep_manifest(const SweepSpec& spec) {
  std::ostringstream j;
  j << "{\n  \"fracdem_sweep\": 1,\n";
  j << "  \"name\": " << json_string(spec.name) << ",\n";
  j << "  \"sweep_file\": " << json_string(spec.file) << ",\n";
  j << "  \"case\": " << json_string(fs::absolute(spec.case_path).lexically_normal().string())
    << ",\n";
  j << "  \"fingerprint\": " << json_string(spec.fingerprint()) << ",\n";
  j << "  \"case_fingerprint\": " << json_string(spec.case_fingerprint) << ",\n";
  j << "  \"grid_fingerprint\": " << json_string(spec.grid_fingerprint) << ",\n";
  j << "  \"set\": [";
  for (std::size_t k = 0; k < spec.sets.size(); ++k)
    j << (k ? ", " : "") << json_string(spec.sets[k]);
  j << "],\n  \"studies\": [";
  for (std::size_t s = 0; s < spec.studies.size(); ++s) {
    const auto& st = spec.studies[s];
    j << (s ? "," : "") << "\n    {\"name\": " << json_string(st.name)
      << ", \"mode\": " << json_string(st.zip ? "zip" : "grid") << ", \"axes\": [";
    for (std::size_t a = 0; a < st.axes.size(); ++a) {
      j << (a ? ", " : "") << "{\"key\": " << json_string(st.axes[a].key) << ", \"values\": [";
      for (std::size_t v = 0; v < st.axes[a].values.size(); ++v)
        j << (v ? ", " : "") << json_string(st.axes[a].values[v]);
      j << "]}";
    }
    j << "]}";
  }
  j << "\n  ],\n  \"cases\": [";
  for (std::size_t k = 0; k < spec.cases.size(); ++k) {
    const auto& c = spec.cases[k];
    j << (k ? "," : "") << "\n    {\"name\": " << json_string(c.name) << ", \"overrides\": [";
    for (std::size_t o = 0; o < c.overrides.size(); ++o)
      j << (o ? ", " : "") << json_string(c.overrides[o]);
    j << "]}";
  }
  j << "\n  ]\n}\n";
  return j.str();
}

void check_sweep_manifest(const fs::path& dir, const SweepSpec& spec, bool required) {
  const fs::path m = dir / "sweep.json";
  std::error_code ec;
  if (!fs::exists(m, ec)) {
    if (required)
      throw InputError(m.string() +
                       " does not exist: the folder holds no sweep (run `fracdem sweep " +
                       spec.file + "` or `--emit slurm` with this --out first)");
    return;
  }
  const std::string text = read_regular_file(m, "sweep manifest");
  const Json doc = JsonParser(text, m.string()).document();
  std::string fp, case_fp, grid_fp, name, file;
  for (const auto& [k, v] : doc.members) {
    if (v.kind != Json::string) continue;
    if (k == "fingerprint") fp = v.str;
    if (k == "case_fingerprint") case_fp = v.str;
    if (k == "grid_fingerprint") grid_fp = v.str;
    if (k == "name") name = v.str;
    if (k == "sweep_file") file = v.str;
  }
  if (fp == spec.fingerprint()) return;
  std::string what;
  if (case_fp != spec.case_fingerprint) what = "the base case (as resolved with [sweep.set])";
  if (grid_fp != spec.grid_fingerprint)
    what += std::string(what.empty() ? "" : " and ") + "the studies, keys or values";
  if (what.empty()) what = "its fingerprint";
  throw InputError(m.string() + ": the folder holds another sweep ('" + name + "' from " + file +
                   "): " + what + " differ from " + spec.file +
                   "; give another --out, or remove the folder to start this sweep afresh");
}

// ---------------------------------------------------------------- tables

namespace {

std::vector<std::string> swept_keys(const SweepSpec& spec) {
  std::vector<std::string> keys;
  for (const auto& s : spec.studies)
    for (const auto& a : s.axes)
      if (std::find(keys.begin(), keys.end(), a.key) == keys.end()) keys.push_back(a.key);
  return keys;
}

std::vector<std::string> result_columns(const std::vector<SweepCaseResult>& results,
                                        bool headline_only) {
  std::vector<std::string> cols;
  std::set<std::string> seen;
  for (const auto& r : results)
    for (const auto& [k, v] : r.numbers)
      if ((!headline_only || is_headline_column(k)) && seen.insert(k).second) cols.push_back(k);
  return cols;
}

std::string number_text(double v) {
  if (!std::isfinite(v)) return "";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

std::string csv_cell(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (const char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

// A value as a table shows it: strings without their quotes.
std::string plain(const std::string& toml_value) {
  if (toml_value.size() >= 2 && toml_value.front() == '"' && toml_value.back() == '"')
    return toml_value.substr(1, toml_value.size() - 2);
  return toml_value;
}

template <class Cell>
std::string table(const SweepSpec& spec, const std::vector<SweepCaseResult>& results,
                  bool headline_only, Cell cell, const std::string& sep, const std::string& open,
                  const std::string& close, bool rule) {
  const auto keys = swept_keys(spec);
  const auto cols = result_columns(results, headline_only);
  std::vector<std::string> head{"study", "case"};
  head.insert(head.end(), keys.begin(), keys.end());
  head.push_back("status");
  head.insert(head.end(), cols.begin(), cols.end());
  std::string out;
  auto line = [&](const std::vector<std::string>& cells) {
    out += open;
    for (std::size_t k = 0; k < cells.size(); ++k) out += (k ? sep : "") + cell(cells[k]);
    out += close + "\n";
  };
  line(head);
  if (rule) line(std::vector<std::string>(head.size(), "---"));
  for (const auto& row : spec.rows) {
    const SweepCaseResult& r = results[row.case_index];
    std::vector<std::string> cells{spec.studies[row.study].name, spec.cases[row.case_index].name};
    for (const auto& k : keys) {
      std::string v;
      for (const auto& [rk, rv] : row.values)
        if (rk == k) v = plain(rv);
      cells.push_back(v);
    }
    cells.push_back(r.status);
    for (const auto& c : cols) {
      std::string v;
      for (const auto& [rk, rv] : r.numbers)
        if (rk == c) v = number_text(rv);
      cells.push_back(v);
    }
    line(cells);
  }
  return out;
}

// The level entries of a flattened summary ("levels[<label>].<field>", fields outside further
// arrays), in their order: a closure-stress study is the levels of one run, not extra cases.
std::vector<std::pair<std::string, std::vector<std::pair<std::string, double>>>> level_entries(
    const SweepCaseResult& r) {
  std::vector<std::pair<std::string, std::vector<std::pair<std::string, double>>>> out;
  const std::string_view prefix = "levels[";
  for (const auto& [name, v] : r.numbers) {
    if (name.compare(0, prefix.size(), prefix) != 0) continue;
    const auto close = name.find("].", prefix.size());
    if (close == std::string::npos) continue;
    const std::string label = name.substr(prefix.size(), close - prefix.size());
    const std::string field = name.substr(close + 2);
    if (!is_headline_column(field)) continue;
    if (out.empty() || out.back().first != label) out.push_back({label, {}});
    out.back().second.emplace_back(field, v);
  }
  return out;
}

// sweep.md's "Per level" table: one line per row and level of its case (completed cases only).
template <class Cell>
std::string levels_table(const SweepSpec& spec, const std::vector<SweepCaseResult>& results,
                         Cell cell) {
  std::vector<std::string> fields;
  std::set<std::string> seen;
  for (const auto& r : results)
    for (const auto& [label, values] : level_entries(r))
      for (const auto& [f, v] : values)
        if (seen.insert(f).second) fields.push_back(f);
  if (fields.empty()) return "";
  const auto keys = swept_keys(spec);
  std::vector<std::string> head{"study", "case"};
  head.insert(head.end(), keys.begin(), keys.end());
  head.push_back("level");
  head.insert(head.end(), fields.begin(), fields.end());
  std::string out =
      "\n## Per level\n\nThe `levels` of each completed case's summary.json (one per loading "
      "level, in order): every case is also a study over its levels.\n\n";
  auto line = [&](const std::vector<std::string>& cells) {
    out += "| ";
    for (std::size_t k = 0; k < cells.size(); ++k) out += (k ? " | " : "") + cell(cells[k]);
    out += " |\n";
  };
  line(head);
  line(std::vector<std::string>(head.size(), "---"));
  for (const auto& row : spec.rows) {
    const SweepCaseResult& r = results[row.case_index];
    if (!r.completed) continue;
    for (const auto& [label, values] : level_entries(r)) {
      std::vector<std::string> cells{spec.studies[row.study].name, spec.cases[row.case_index].name};
      for (const auto& k : keys) {
        std::string v;
        for (const auto& [rk, rv] : row.values)
          if (rk == k) v = plain(rv);
        cells.push_back(v);
      }
      cells.push_back(label);
      for (const auto& f : fields) {
        std::string v;
        for (const auto& [fk, fv] : values)
          if (fk == f) v = number_text(fv);
        cells.push_back(v);
      }
      line(cells);
    }
  }
  return out;
}

}  // namespace

bool is_headline_column(std::string_view name) { return name.find('[') == std::string_view::npos; }

std::string sweep_csv(const SweepSpec& spec, const std::vector<SweepCaseResult>& results) {
  return table(spec, results, false, csv_cell, ",", "", "", false);
}

std::string sweep_markdown(const SweepSpec& spec, const std::vector<SweepCaseResult>& results) {
  auto cell = [](const std::string& s) {
    std::string out;
    for (const char c : s) out += c == '|' ? std::string("\\|") : std::string(1, c);
    return out;
  };
  std::size_t done = 0;
  for (const auto& r : results) done += r.completed;
  std::string out = "# Sweep " + spec.name + "\n\nBase case `" + spec.case_path.string() + "`, " +
                    std::to_string(spec.cases.size()) + " cases (" + std::to_string(done) +
                    " completed), " + std::to_string(spec.rows.size()) + " rows in " +
                    std::to_string(spec.studies.size()) +
                    " studies. Every number per case: sweep.csv.\n\n";
  out += table(spec, results, true, cell, " | ", "| ", " |", true);
  return out + levels_table(spec, results, cell);
}

// ---------------------------------------------------------------- SLURM

std::string shell_quote(std::string_view s) {
  std::string out = "'";
  for (const char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string sweep_case_list(const SweepSpec& spec) {
  std::string out = "# fracdem sweep '" + spec.name +
                    "': task index, case folder (under cases/), then the " +
                    "--set options of `fracdem run " + spec.case_path.string() + "`\n";
  for (std::size_t k = 0; k < spec.cases.size(); ++k) {
    out += std::to_string(k) + "\t" + spec.cases[k].name;
    for (const auto& o : spec.cases[k].overrides) out += "\t--set " + shell_quote(o);
    out += "\n";
  }
  return out;
}

std::string sweep_slurm_script(const SweepSpec& spec, const fs::path& dir,
                               const std::string& fracdem_exe) {
  const std::string n = std::to_string(spec.cases.size());
  const fs::path abs_dir = fs::absolute(dir).lexically_normal();
  std::ostringstream s;
  s << "#!/usr/bin/env bash\n"
    << "# fracdem sweep '" << spec.name << "' (" << spec.file << "): " << n
    << " cases as a SLURM job array, one case per task, each `fracdem run` on its case.\n"
    << "# Submit: sbatch " << (abs_dir / "sweep.slurm").string() << "\n"
    << "# Merge the finished cases: fracdem sweep " << spec.file << " --collect --out "
    << abs_dir.string() << "\n"
    << "# Without SLURM, one task: SLURM_ARRAY_TASK_ID=0 bash sweep.slurm (the #SBATCH lines are\n"
    << "# comments to bash). A task whose case completed does nothing; an interrupted one\n"
    << "# resumes from its latest checkpoint. Edit the resource lines for your cluster.\n"
    << "#SBATCH --job-name=fracdem-" << spec.name.substr(0, 40) << "\n"
    << "#SBATCH --array=0-" << spec.cases.size() - 1 << "\n"
    << "#SBATCH --cpus-per-task=1\n"
    << "#SBATCH --time=01:00:00\n"
    << "#SBATCH --output=" << (abs_dir / "cases" / "slurm-%A_%a.out").string() << "\n"
    << "##SBATCH --mem=2G\n"
    << "##SBATCH --partition=CHANGE_ME\n"
    << "##SBATCH --account=CHANGE_ME\n"
    << "# SIGTERM 120 s before the time limit: the run writes a checkpoint and the next\n"
    << "# submission resumes it.\n"
    << "#SBATCH --signal=TERM@120\n"
    << "set -euo pipefail\n"
    << "FRACDEM=${FRACDEM:-" << shell_quote(fracdem_exe) << "}\n"
    << "CASE=" << shell_quote(fs::absolute(spec.case_path).lexically_normal().string()) << "\n"
    << "DIR=" << shell_quote(abs_dir.string()) << "\n"
    << "task=${SLURM_ARRAY_TASK_ID:?set SLURM_ARRAY_TASK_ID to a task 0.." << spec.cases.size() - 1
    << "}\n"
    << "threads=()\n"
    << "if [ -n \"${SLURM_CPUS_PER_TASK:-}\" ]; then threads=(--threads \"$SLURM_CPUS_PER_TASK\"); "
       "fi\n"
    << "case $task in\n";
  for (std::size_t k = 0; k < spec.cases.size(); ++k) {
    s << "  " << k << ") name=" << spec.cases[k].name << "; sets=(";
    for (std::size_t o = 0; o < spec.cases[k].overrides.size(); ++o)
      s << (o ? " " : "") << "--set " << shell_quote(spec.cases[k].overrides[o]);
    s << ") ;;\n";
  }
  s << "  *) echo \"sweep.slurm: no task $task (0.." << spec.cases.size() - 1
    << ")\" >&2; exit 1 ;;\n"
    << "esac\n"
    << "out=$DIR/cases/$name\n"
    << "if grep -qs '\"status\": \"completed\"' \"$out/summary.json\"; then\n"
    << "  echo \"task $task: $name completed earlier, skipped\"\n"
    << "  exit 0\n"
    << "fi\n"
    << "mkdir -p \"$out\"\n"
    << "last=$(ls \"$out\"/checkpoint_*.h5 2>/dev/null | sort | tail -n 1 || true)\n"
    << "if [ -n \"$last\" ]; then\n"
    << "  echo \"task $task: $name resumes from $last\"\n"
    << "  rc=0\n"
    << "  \"$FRACDEM\" run \"$CASE\" --out \"$out\" \"${sets[@]}\" ${threads[@]+\"${threads[@]}\"} "
       "--resume \"$last\" || rc=$?\n"
    << "  # 1: the checkpoint is refused (e.g. written at the end of a run): run afresh.\n"
    << "  [ \"$rc\" -ne 1 ] && exit \"$rc\"\n"
    << "  echo \"task $task: resume refused, $name runs afresh\" >&2\n"
    << "fi\n"
    << "echo \"task $task: $name\"\n"
    << "exec \"$FRACDEM\" run \"$CASE\" --out \"$out\" \"${sets[@]}\" "
       "${threads[@]+\"${threads[@]}\"}\n";
  return s.str();
}

// ---------------------------------------------------------------- runner

namespace {

constexpr int k_stop_signals[] = {SIGINT, SIGTERM, SIGHUP};

const char* signal_text(int sig) {
  return sig == SIGINT    ? "SIGINT"
         : sig == SIGTERM ? "SIGTERM"
         : sig == SIGHUP  ? "SIGHUP"
                          : strsignal(sig);
}

// The newest checkpoint of a case folder: checkpoint_final.h5 sorts after the numbered ones.
std::optional<fs::path> latest_checkpoint(const fs::path& dir) {
  std::optional<fs::path> best;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string n = it->path().filename().string();
    if (!n.starts_with("checkpoint_") || !n.ends_with(".h5") || !it->is_regular_file(ec)) continue;
    if (!best || n > best->filename().string()) best = it->path();
  }
  return best;
}

struct Running {
  pid_t pid;
  std::size_t index;
  bool resumed;
  std::chrono::steady_clock::time_point start;
};

std::string now_text() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

}  // namespace

SweepRunReport run_sweep(const SweepSpec& spec, const SweepRunOptions& opt) {
  SweepRunReport rep;
  const std::size_t n = spec.cases.size();
  rep.results.resize(n);
  const std::size_t jobs = std::max<std::size_t>(1, std::min(opt.jobs, n));
  const std::size_t threads =
      opt.threads > 0 ? opt.threads
                      : std::max<std::size_t>(1, std::thread::hardware_concurrency() / jobs);
  // The stop signals and SIGCHLD are taken synchronously (sigtimedwait), so a signal can never
  // fall between a check and a wait. One ignored at the start (nohup) stays ignored.
  sigset_t wait_set, old_mask;
  sigemptyset(&wait_set);
  sigaddset(&wait_set, SIGCHLD);
  for (const int s : k_stop_signals) {
    struct sigaction old {};
    if (sigaction(s, nullptr, &old) == 0 && old.sa_handler != SIG_IGN) sigaddset(&wait_set, s);
  }
  pthread_sigmask(SIG_BLOCK, &wait_set, &old_mask);

  std::vector<std::size_t> todo;
  for (std::size_t k = 0; k < n; ++k) {
    rep.results[k] = read_sweep_case(opt.dir / "cases" / spec.cases[k].name, spec.cases[k]);
    if (rep.results[k].completed) {
      ++rep.skipped;
      std::printf("case %zu/%zu %s: completed earlier, skipped\n", k + 1, n,
                  spec.cases[k].name.c_str());
    } else {
      todo.push_back(k);
    }
  }
  std::fflush(stdout);
  std::vector<Running> running;
  std::vector<bool> fresh_retry(n, false);
  std::size_t next = 0;

  auto launch = [&](std::size_t k, bool allow_resume) {
    const SweepCase& c = spec.cases[k];
    const fs::path dir = opt.dir / "cases" / c.name;
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec)
      throw EnvironmentError("cannot create the case folder " + dir.string() + ": " + ec.message());
    const auto ckpt = allow_resume ? latest_checkpoint(dir) : std::nullopt;
    std::vector<std::string> args{opt.fracdem_exe, "run",       spec.case_path.string(), "--out",
                                  dir.string(),    "--threads", std::to_string(threads)};
    for (const auto& o : c.overrides) {
      args.push_back("--set");
      args.push_back(o);
    }
    if (ckpt) {
      args.push_back("--resume");
      args.push_back(ckpt->string());
    }
    const fs::path log = dir / "sweep.log";
    const int fd =
        ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC | O_NOFOLLOW, 0644);
    if (fd < 0) throw EnvironmentError("cannot open " + log.string() + ": " + std::strerror(errno));
    std::string head = "=== fracdem sweep " + now_text() + ":";
    for (const auto& a : args) head += " " + shell_quote(a);
    head += "\n";
    if (::write(fd, head.data(), head.size()) < 0) {
      const int e = errno;
      ::close(fd);
      throw EnvironmentError("cannot write " + log.string() + ": " + std::strerror(e));
    }
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    std::fflush(stdout);
    const pid_t pid = fork();
    if (pid < 0) {
      const int e = errno;
      ::close(fd);
      throw EnvironmentError(std::string("cannot start a case (fork): ") + std::strerror(e));
    }
    if (pid == 0) {
      // Its own process group: a Ctrl-C at the terminal reaches the sweep only, which forwards
      // it once (a second one would end the case at once, without its checkpoint).
      setpgid(0, 0);
      const int null = ::open("/dev/null", O_RDONLY);
      if (null >= 0) dup2(null, 0);
      dup2(fd, 1);
      dup2(fd, 2);
      pthread_sigmask(SIG_SETMASK, &old_mask, nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
    ::close(fd);
    running.push_back({pid, k, ckpt.has_value(), std::chrono::steady_clock::now()});
    std::printf("case %zu/%zu %s: %s (%zu thread%s, log %s)\n", k + 1, n, c.name.c_str(),
                ckpt ? ("resumes from " + ckpt->filename().string()).c_str() : "started", threads,
                threads == 1 ? "" : "s", log.string().c_str());
    std::fflush(stdout);
  };

  auto reap = [&](pid_t pid, int wstatus) {
    const auto it = std::find_if(running.begin(), running.end(),
                                 [&](const Running& r) { return r.pid == pid; });
    if (it == running.end()) return;
    const Running r = *it;
    running.erase(it);
    const SweepCase& c = spec.cases[r.index];
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - r.start).count();
    SweepCaseResult res = read_sweep_case(opt.dir / "cases" / c.name, c);
    const int code = WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : -1;
    if (r.resumed && code == 1 && !rep.signal && !fresh_retry[r.index]) {
      // A refused checkpoint (one written at the very end of a run, a damaged one): afresh.
      fresh_retry[r.index] = true;
      std::printf("case %zu/%zu %s: resume refused (see its sweep.log), runs afresh\n", r.index + 1,
                  n, c.name.c_str());
      launch(r.index, false);
      return;
    }
    if (!res.completed) {
      if (WIFSIGNALED(wstatus))
        res.status = std::string("crashed: ") + signal_text(WTERMSIG(wstatus));
      else if (res.status == "missing" || code == 127)
        res.status = "failed: exit " + std::to_string(code) +
                     (code == 127 ? " (could not start)" : " (no summary.json)");
      if (code != 128 + SIGINT && code != 128 + SIGTERM && code != 128 + SIGHUP) ++rep.failed;
    }
    ++rep.ran;
    std::printf(
        "case %zu/%zu %s: %s after %.1f s%s\n", r.index + 1, n, c.name.c_str(), res.status.c_str(),
        secs,
        res.completed
            ? ""
            : (" (log " + (opt.dir / "cases" / c.name / "sweep.log").string() + ")").c_str());
    std::fflush(stdout);
    rep.results[r.index] = std::move(res);
  };

  try {
    while (true) {
      while (!rep.signal && running.size() < jobs && next < todo.size()) launch(todo[next++], true);
      if (running.empty()) break;
      const timespec timeout{0, 200'000'000};
      siginfo_t info{};
      const int sig = sigtimedwait(&wait_set, &info, &timeout);
      if (sig > 0 && sig != SIGCHLD) {
        if (!rep.signal)
          std::printf(
              "sweep: %s: stopping the %zu running case%s (they write checkpoints); "
              "no further case starts\n",
              signal_text(sig), running.size(), running.size() == 1 ? "" : "s");
        std::fflush(stdout);
        rep.signal = rep.signal ? rep.signal : sig;
        for (const auto& r : running) kill(r.pid, sig);
      }
      int wstatus = 0;
      pid_t pid;
      while ((pid = waitpid(-1, &wstatus, WNOHANG)) > 0) reap(pid, wstatus);
    }
  } catch (...) {
    for (const auto& r : running) kill(r.pid, SIGTERM);
    for (const auto& r : running) waitpid(r.pid, nullptr, 0);
    pthread_sigmask(SIG_SETMASK, &old_mask, nullptr);
    throw;
  }
  pthread_sigmask(SIG_SETMASK, &old_mask, nullptr);
  return rep;
}

}  // namespace fracdem::core
