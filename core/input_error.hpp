// The one exception type for refused input (DESIGN §8). Its message is complete and meant for a
// person: file, line, key, the value given and what was expected. The driver prints it and exits
// non-zero; nothing else about the run has started when it is thrown.
#pragma once

#include <stdexcept>
#include <string>

namespace fracdem::core {

class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace fracdem::core
