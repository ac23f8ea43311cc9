// A step team (DESIGN §6): the threads of the current task arena kept inside one step, so that
// its short passes over the blocks (kick and drift, force blocks, deferred adds) do not each
// wait for sleeping TBB workers to wake up. The thread that forms the team (the leader) posts a
// pass; the helpers, TBB tasks that spin between passes, and the leader claim its blocks one at
// a time. Which thread runs a block never changes what the block writes, so results stay those
// of the serial order (parallel.hpp). A helper that never starts costs nothing: the leader then
// runs every block itself.
#pragma once

#include <tbb/task_group.h>

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <mutex>
#include <thread>

namespace fracdem::core {

class StepTeam {
 public:
  // Forms a team of the arena's threads when it has more than one and this thread leads none;
  // otherwise the team is empty and every pass runs on tbb::parallel_for as before.
  StepTeam();
  ~StepTeam();
  StepTeam(const StepTeam&) = delete;
  StepTeam& operator=(const StepTeam&) = delete;

  // Lets the helpers go (before code that calls TBB itself, e.g. the neighbour rebuild), and
  // takes them back. Both are no-ops on an empty team.
  void pause();
  void resume();

  // The team this thread leads and may post to now (not from inside one of its blocks), or null.
  static StepTeam* current();

  // Runs call(ctx, b) for every b in [0, nb) on the team; returns when all have run. Rethrows
  // the first exception a block threw (the other blocks still run).
  void run(std::size_t nb, void (*call)(void*, std::size_t), void* ctx);

 private:
  void helper();
  void work();  // claims and runs the open pass's blocks
  void start_helpers();  // up to helpers_ helper tasks alive or queued

  int helpers_ = 0;  // arena threads - 1; 0 for an empty team
  bool running_ = false;
  std::thread::id leader_;
  tbb::task_group group_;
  std::atomic<int> tasks_{0};  // helper tasks queued or running

  // The open pass: epoch_ is even while one is open, odd while closed (or stopping).
  std::atomic<std::uint64_t> epoch_{1};
  std::atomic<bool> stop_{false};
  std::atomic<int> inside_{0};        // helpers reading the open pass
  std::atomic<std::size_t> next_{0};  // next unclaimed block
  std::atomic<std::size_t> done_{0};  // blocks finished
  std::size_t nb_ = 0;
  void (*call_)(void*, std::size_t) = nullptr;
  void* ctx_ = nullptr;
  std::mutex error_mutex_;
  std::exception_ptr error_;
};

}  // namespace fracdem::core
