// Small text helpers shared by the readers and writers: the "did you mean" hint of the case and
// sweep readers, and JSON string and number literals for summary.json, sweep.json and the like.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace fracdem::core {

// Levenshtein distance (insertions, deletions, substitutions).
std::size_t edit_distance(std::string_view a, std::string_view b);

// " (did you mean 'x'?)" when a candidate is close enough to be a likely typo, else "".
std::string did_you_mean(std::string_view given, const std::vector<std::string>& candidates);

// `s` as a quoted JSON string.
std::string json_string(std::string_view s);

// `v` as a JSON number with 17 significant digits; null for inf and NaN (JSON has neither).
std::string json_number(double v);

}  // namespace fracdem::core
