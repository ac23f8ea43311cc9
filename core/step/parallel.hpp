// Deterministic block parallelism (DESIGN §6, STYLE.md 9): [0, n) is cut into fixed blocks
// whatever the thread count; blocks run under tbb::parallel_for in any order, each writing
// only its own outputs, and per-block partial results are combined in block order. Results are
// therefore bitwise identical for 1, 2 or N threads.
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstddef>
#include <vector>

namespace fracdem::core {

// Items per block: a multiple of every SIMD width, large enough to amortise scheduling.
inline constexpr std::size_t k_block = 4096;
// Particles per force block (force_blocks.hpp). The SIMD scatter keeps a block's sums as 64 B a
// particle (128 KiB here), which then stays in L2 beside the gathered j-side lines. Measured
// on the 97k bench scenes (AMD EPYC Zen 5 VM, AVX-512, 1 thread, runs side by side,
// 2026-12-25): 2048 over 4096 1.08-1.11x, 1024 0.96-0.99x, 8192 0.86-1.01x.
inline constexpr std::size_t k_force_block = 2048;

// Calls f(b) for every b in [0, nb), in any order and on any thread (tbb::parallel_for).
template <class F>
void for_each_block(std::size_t nb, F&& f) {
  if (nb <= 1) {
    if (nb == 1) f(std::size_t{0});
    return;
  }
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nb, 1), [&](const auto& r) {
    for (std::size_t b = r.begin(); b != r.end(); ++b) f(b);
  });
}

// Calls f(begin, end) for every block; returns the per-block results in block order.
template <class R, class F>
std::vector<R> map_blocks(std::size_t n, F&& f) {
  const std::size_t nb = (n + k_block - 1) / k_block;
  std::vector<R> out(nb);
  for_each_block(nb,
                 [&](std::size_t b) { out[b] = f(b * k_block, std::min(n, (b + 1) * k_block)); });
  return out;
}

template <class F>
void for_blocks(std::size_t n, F&& f) {
  const std::size_t nb = (n + k_block - 1) / k_block;
  for_each_block(nb, [&](std::size_t b) { f(b * k_block, std::min(n, (b + 1) * k_block)); });
}

}  // namespace fracdem::core
