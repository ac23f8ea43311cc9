// Fuzz target for the case-file reader (issue Step 3, DESIGN §8): any input either parses or is
// refused with an InputError; every other exception, crash or sanitizer report is a defect.
// Built as a libFuzzer target with clang (-DFRACDEM_FUZZ=ON), and with smoke_main.cpp as a short
// deterministic run in the ordinary test suite.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "core/io/case_file.hpp"
#include "core/io/input_error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    fracdem::core::read_case_text(text, "fuzz.toml");
  } catch (const fracdem::core::InputError&) {
  }
  // The --set path parses values through the same reader; feed the first line as an override.
  const std::string override_text(text.substr(0, text.find('\n')));
  try {
    fracdem::core::read_case_text("[[stage]]\nsteps = 1\n", "fuzz.toml", {override_text});
  } catch (const fracdem::core::InputError&) {
  }
  return 0;
}
