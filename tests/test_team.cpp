// The step team (core/step/team.hpp): the passes posted to it run every block exactly once and
// give the bits of the serial order, on 1, 2 and 4 threads, through many passes, nested passes,
// exceptions, pauses, and teams formed inside TBB tasks (as a sweep steps several systems at
// once). System-level bitwise checks over 1/2/4 threads are the Threads.* tests.
#include <gtest/gtest.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>
#include <vector>

#include "core/step/parallel.hpp"
#include "core/step/team.hpp"

namespace fracdem {
namespace {

using core::k_block;

// Values whose sum depends on the order it is taken in (magnitudes 1e-8..1e8, both signs).
std::vector<double> ragged(std::size_t n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<double> v(n);
  for (double& x : v) x = u(rng) * std::pow(10.0, 8 * u(rng));
  return v;
}

// Per-block sums of v in index order, as the serial loop takes them.
std::vector<double> block_sums(const std::vector<double>& v) {
  std::vector<double> s((v.size() + k_block - 1) / k_block, 0.0);
  for (std::size_t k = 0; k < v.size(); ++k) s[k / k_block] += v[k];
  return s;
}

// Many passes of map_blocks and for_blocks (sizes not multiples of the block, one of one
// block, an empty one): bitwise the serial per-block results, every block run once.
void check_passes(int passes) {
  for (const std::size_t n : {3 * k_block + 123, std::size_t{1000}, std::size_t{0},
                              11 * k_block + 4095}) {
    const std::vector<double> v = ragged(n, static_cast<unsigned>(n));
    const std::vector<double> want = block_sums(v);
    for (int pass = 0; pass < passes; ++pass) {
      const std::vector<double> got = core::map_blocks<double>(n, [&](std::size_t b, std::size_t e) {
        double s = 0.0;
        for (std::size_t k = b; k < e; ++k) s += v[k];
        return s;
      });
      ASSERT_EQ(got.size(), want.size());
      ASSERT_EQ(std::memcmp(got.data(), want.data(), want.size() * sizeof(double)), 0)
          << "n " << n << ", pass " << pass;
      std::vector<std::atomic<int>> runs(n);
      core::for_blocks(n, [&](std::size_t b, std::size_t e) {
        for (std::size_t k = b; k < e; ++k) runs[k].fetch_add(1);
      });
      for (std::size_t k = 0; k < n; ++k) ASSERT_EQ(runs[k].load(), 1) << "item " << k;
    }
  }
}

TEST(StepTeam, PassesGiveTheSerialBitsAndRunEveryBlockOnce) {
  for (const int threads : {1, 2, 4}) {
    tbb::task_arena arena(threads);
    arena.execute([&] {
      core::StepTeam team;
      EXPECT_EQ(core::StepTeam::current() != nullptr, threads > 1) << threads << " threads";
      check_passes(60);
    });
  }
}

// A pass posted from inside a block (a nested one) runs on TBB, the outer pass on the team.
TEST(StepTeam, NestedPassesRunAndGiveTheSerialBits) {
  const std::size_t n = 5 * k_block + 17, inner = 3 * k_block + 5;
  const std::vector<double> v = ragged(inner, 3);
  const std::vector<double> want = block_sums(v);
  for (const int threads : {2, 4}) {
    tbb::task_arena arena(threads);
    arena.execute([&] {
      core::StepTeam team;
      const auto got = core::map_blocks<int>(n, [&](std::size_t, std::size_t) {
        EXPECT_EQ(core::StepTeam::current(), nullptr) << "no team inside its own block";
        const auto s = core::map_blocks<double>(inner, [&](std::size_t b, std::size_t e) {
          double t = 0.0;
          for (std::size_t k = b; k < e; ++k) t += v[k];
          return t;
        });
        return std::memcmp(s.data(), want.data(), want.size() * sizeof(double)) == 0 ? 1 : 0;
      });
      for (int ok : got) EXPECT_EQ(ok, 1) << threads << " threads";
    });
  }
}

// A block's exception reaches the leader after the pass; the team takes the next pass.
TEST(StepTeam, ABlocksExceptionReachesTheLeaderAndTheTeamGoesOn) {
  tbb::task_arena arena(2);
  arena.execute([&] {
    core::StepTeam team;
    std::atomic<int> ran{0};
    EXPECT_THROW(core::for_each_block(40,
                                      [&](std::size_t b) {
                                        ran.fetch_add(1);
                                        if (b == 7) throw std::runtime_error("block 7");
                                      }),
                 std::runtime_error);
    EXPECT_EQ(ran.load(), 40) << "the other blocks still run";
    check_passes(5);
  });
}

// Paused, TBB has the arena's threads (the rebuild's parallel sort); resumed, the team is back.
TEST(StepTeam, PauseLeavesTbbTheThreadsAndResumeTakesThemBack) {
  tbb::task_arena arena(2);
  arena.execute([&] {
    core::StepTeam team;
    check_passes(3);
    team.pause();
    EXPECT_EQ(core::StepTeam::current(), nullptr);
    std::vector<double> v = ragged(200000, 5), w = v;
    tbb::parallel_sort(v.begin(), v.end());
    std::sort(w.begin(), w.end());
    EXPECT_EQ(v, w);
    check_passes(3);  // on tbb::parallel_for
    team.resume();
    EXPECT_NE(core::StepTeam::current(), nullptr);
    check_passes(3);
  });
}

// Several systems stepped at once, each in a TBB task with its own team (a sweep): no team
// waits for a helper that is busy elsewhere, and every result is the serial one.
TEST(StepTeam, TeamsFormedInsideTbbTasksFinish) {
  for (const int threads : {2, 4}) {
    tbb::task_arena arena(threads);
    arena.execute([&] {
      tbb::parallel_for(0, 8, [&](int) {
        core::StepTeam team;
        check_passes(10);
      });
    });
  }
}

}  // namespace
}  // namespace fracdem
