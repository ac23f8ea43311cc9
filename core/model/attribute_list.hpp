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

}  // namespace fracdem::io
