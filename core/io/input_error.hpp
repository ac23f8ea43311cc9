// The exception types a person is meant to read (DESIGN §8). Their messages are complete: file,
// line, key, the value given and what was expected, or the path and the operating system's
// reason. The driver prints them and exits non-zero with a code that tells them apart.
#pragma once

#include <stdexcept>
#include <string>

namespace fracdem::core {

// Refused input (exit 1); nothing else about the run has started when it is thrown.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The machine refused (exit 5): a full disk, a denied permission, a read-only file system, an
// output folder locked by another run. The message names the path and the errno text; the input
// and the program are fine and the same command may succeed elsewhere or later.
class EnvironmentError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace fracdem::core
