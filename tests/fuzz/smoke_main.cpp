// A deterministic stand-in for the libFuzzer driver so that every build runs the fuzz target a
// little: each seed file given on the command line, then `mutations` variants of it made by
// flipping, deleting, duplicating and inserting bytes and TOML/unit tokens (xorshift, fixed seed).
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace {

std::uint64_t next(std::uint64_t& s) {
  s ^= s << 13;
  s ^= s >> 7;
  s ^= s << 17;
  return s;
}

void run(const std::string& t) {
  LLVMFuzzerTestOneInput(reinterpret_cast<const std::uint8_t*>(t.data()), t.size());
}

const char* const k_tokens[] = {
    "=",      "[",        "]",    "[[",       "]]",   "\"",         "\n",   "nan",     "inf",
    "-inf",   "1e308",    "-0",   " mm",      " MPa", "^",          "/",    "*",       "kind",
    "radius", "stage",    "wall", "generate", "{",    "}",          ",",    "'''",     "\\u0000",
    "#",      "material", ".",    "0x7f",     "true", "1979-05-27", "\xff", "\xce\xbc"};

std::string mutate(std::string t, std::uint64_t& s) {
  const int edits = 1 + static_cast<int>(next(s) % 4);
  for (int e = 0; e < edits; ++e) {
    const std::size_t at = t.empty() ? 0 : next(s) % (t.size() + 1);
    switch (next(s) % 5) {
      case 0:
        if (at < t.size()) t[at] = static_cast<char>(next(s));
        break;
      case 1:
        t.erase(at, next(s) % 16);
        break;
      case 2:
        t.insert(at, t.substr(next(s) % (t.size() + 1), next(s) % 32));
        break;
      default:
        t.insert(at, k_tokens[next(s) % (sizeof k_tokens / sizeof *k_tokens)]);
    }
  }
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s MUTATIONS SEED_FILE...\n", argv[0]);
    return 2;
  }
  const long mutations = std::strtol(argv[1], nullptr, 10);
  std::uint64_t state = 0x9E3779B97F4A7C15ull;
  long runs = 0;
  for (int a = 2; a < argc; ++a) {
    std::ifstream in(argv[a], std::ios::binary);
    if (!in) {
      std::fprintf(stderr, "cannot read %s\n", argv[a]);
      return 2;
    }
    std::ostringstream ss;
    ss << in.rdbuf();
    const std::string seed = ss.str();
    run(seed);
    for (long m = 0; m < mutations; ++m, ++runs) run(mutate(seed, state));
  }
  std::printf("%ld mutated inputs, no crash\n", runs);
  return 0;
}
