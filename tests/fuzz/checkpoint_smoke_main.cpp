// A deterministic stand-in for the libFuzzer driver of fuzz_checkpoint.cpp, so that every build
// runs the target a little: the empty input (the valid file must load and run), one edit of
// each kind on a spread of dataset and attribute slots, then `count` inputs of
// random bytes (xorshift, fixed seed).
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s COUNT\n", argv[0]);
    return 2;
  }
  const long count = std::strtol(argv[1], nullptr, 10);
  LLVMFuzzerTestOneInput(nullptr, 0);
  long runs = 1;
  // Every edit kind (op byte) on a spread of targets, with fixed argument bytes.
  for (std::uint8_t op = 0; op < 14; ++op)
    for (int which = 0; which < 256; which += 13, ++runs) {
      const std::uint8_t in[] = {
          0, op, static_cast<std::uint8_t>(which), 5, 0, 3, 0, 9, 1, 2, 3, 4, 5, 6, 7};
      LLVMFuzzerTestOneInput(in, sizeof in);
    }
  std::uint64_t s = 0x9E3779B97F4A7C15ull;
  auto next = [&] {
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    return s;
  };
  std::vector<std::uint8_t> in;
  for (long k = 0; k < count; ++k, ++runs) {
    in.resize(1 + next() % 64);
    for (auto& c : in) c = static_cast<std::uint8_t>(next());
    LLVMFuzzerTestOneInput(in.data(), in.size());
  }
  std::printf("%ld checkpoint edits read, no crash\n", runs);
  return 0;
}
