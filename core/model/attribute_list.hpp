// A key/value list stored as HDF5 attributes (the result's /summary, a checkpoint's extras).
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace fracdem::io {

// Integers need an explicit std::int64_t{...}: a bare literal converts equally well to double.
using AttributeValue = std::variant<double, std::int64_t, std::string>;
using AttributeList = std::vector<std::pair<std::string, AttributeValue>>;

// The value stored under `key`, or nullptr.
inline const AttributeValue* find_attribute(const AttributeList& list, const std::string& key) {
  for (const auto& [k, v] : list)
    if (k == key) return &v;
  return nullptr;
}

}  // namespace fracdem::io
