// Fixed-order force accumulation (DESIGN §6).
//
// Force blocks: particle blocks of `block` particles (k_force_block unless a test asks for more
// blocks), fixed whatever the thread count, own their particles' forces. Block b runs the items
// (pairs or bonds) whose lower endpoint lies in it, a contiguous range when the items are sorted by
// it (the pair list is sorted by i, the bond list by its lower endpoint), and adds straight into
// the particles it owns; what it owes other blocks' particles is kept in item order and added after
// all blocks, block by block. Every particle's total therefore has one summation order: its own
// block's items in item order, then the deferred entries in block order.
#pragma once

#include <algorithm>
#include <cstdint>
#include <span>
#include <vector>

#include "core/step/parallel.hpp"
#include "kernels/views.hpp"

namespace fracdem::core {

// First item of every force block of n particles (and the item count at the end): block b
// runs items [start[b], start[b + 1]). Found by bisection on the lower endpoint (i with
// lower_is_i, else min(i, j)), then moved down to a multiple of 16 items, so that every
// block's per-item stores start on a cache line (streamed stores need whole lines); the few
// items a block takes from the one before are deferred. On an unsorted list the blocks still
// partition the items, only more of their contributions are deferred.
std::vector<std::size_t> force_block_starts(std::size_t n, std::size_t block,
                                            std::span<const std::uint32_t> i,
                                            std::span<const std::uint32_t> j, bool lower_is_i);

// Adds the deferred contributions to `f` (torques with `torques`): each receiving block of
// `block` particles (the lists' bucket size) takes its buckets list by list in order, so every
// particle receives its entries in the order of one serial sweep over the lists, whatever the
// thread count; the receiving blocks run in parallel (before 2026-12-25: one sweep over every
// list, serial below 65 536 entries, on the calling thread while the others waited).
void add_deferred(std::span<const kernels::DeferredForces> deferred,
                  const kernels::ParticleForces& f, bool torques, std::size_t n, std::size_t block);

// Runs kernel(sink, item_begin, item_end) for every force block of the n particles of `f`
// (zeroing the block's particles first with zero_first), then adds the deferred entries.
// Returns the kernels' results in block order. `deferred` is scratch (one list per block).
template <class R, class Kernel>
std::vector<R> run_force_blocks(std::size_t n, std::size_t block, std::span<const std::uint32_t> i,
                                std::span<const std::uint32_t> j, bool lower_is_i,
                                const kernels::ParticleForces& f, bool zero_first, bool torques,
                                std::vector<kernels::DeferredForces>& deferred, Kernel&& kernel) {
  const std::vector<std::size_t> start = force_block_starts(n, block, i, j, lower_is_i);
  const std::size_t nb = start.size() - 1;
  deferred.resize(nb);
  std::vector<R> out(nb);
  auto run = [&](std::size_t b) {
    const std::size_t begin = b * block, end = std::min(n, begin + block);
    if (zero_first)  // the torque columns too, when stored: bonds and walls add to them
      for (const kernels::mspan& c : {f.fx, f.fy, f.fz, f.tx, f.ty, f.tz})
        if (!c.empty()) std::fill(c.begin() + begin, c.begin() + end, 0.0);
    kernels::DeferredForces& d = deferred[b];
    d.clear(block);
    kernels::ForceSink sink{f, begin, end, &d, torques};
    sink.zeroed = zero_first;
    out[b] = kernel(sink, start[b], start[b + 1]);
  };
  for_each_block(nb, run);
  add_deferred(deferred, f, torques, n, block);
  return out;
}

}  // namespace fracdem::core
