#include "core/step/team.hpp"

#include <tbb/task_arena.h>

#include <chrono>
#include <utility>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace fracdem::core {

namespace {

thread_local StepTeam* t_lead = nullptr;  // the team this thread leads
thread_local bool t_in_block = false;     // inside a team block: nested passes run on TBB

// Spin briefly, then give the core away: a helper waits for the leader's next pass only as
// long as the leader's serial work between two passes (microseconds).
void relax(unsigned& spins) {
  if (++spins < 1024) {
#if defined(__x86_64__) || defined(__i386__)
    _mm_pause();
#endif
  } else {
    std::this_thread::yield();
  }
}

// A helper with no pass for this long leaves (a leader busy elsewhere, or a machine with more
// runs than cores); the leader starts it again with its next pass.
constexpr auto k_helper_idle = std::chrono::microseconds(500);

}  // namespace

StepTeam::StepTeam() {
  if (t_lead != nullptr) return;  // a System stepped inside another's block: no nested team
  const int threads = tbb::this_task_arena::max_concurrency();
  if (threads < 2) return;
  helpers_ = threads - 1;
  leader_ = std::this_thread::get_id();
  t_lead = this;
  resume();
}

StepTeam::~StepTeam() {
  if (helpers_ == 0) return;
  pause();
  t_lead = nullptr;
}

StepTeam* StepTeam::current() {
  StepTeam* t = t_lead;
  return t != nullptr && t->running_ && !t_in_block ? t : nullptr;
}

void StepTeam::pause() {
  if (!running_) return;
  stop_.store(true, std::memory_order_seq_cst);
  group_.wait();  // a helper not started yet runs here and returns at once
  stop_.store(false, std::memory_order_relaxed);
  running_ = false;
}

void StepTeam::resume() {
  if (helpers_ == 0 || running_) return;
  running_ = true;
  start_helpers();
}

void StepTeam::start_helpers() {
  while (tasks_.load(std::memory_order_acquire) < helpers_) {
    tasks_.fetch_add(1, std::memory_order_acq_rel);
    group_.run([this] { helper(); });
  }
}

void StepTeam::work() {
  const bool outer = t_in_block;
  t_in_block = true;
  for (;;) {
    const std::size_t b = next_.fetch_add(1, std::memory_order_relaxed);
    if (b >= nb_) break;
    try {
      call_(ctx_, b);
    } catch (...) {
      const std::lock_guard<std::mutex> lock(error_mutex_);
      if (!error_) error_ = std::current_exception();
    }
    done_.fetch_add(1, std::memory_order_release);
  }
  t_in_block = outer;
}

void StepTeam::helper() {
  // The leader waiting inside TBB (e.g. in pause()) may pick up its own helper: nothing to do.
  if (std::this_thread::get_id() != leader_) {
    std::uint64_t seen = 0;
    unsigned spins = 0;
    auto idle_since = std::chrono::steady_clock::now();
    while (!stop_.load(std::memory_order_acquire)) {
      const std::uint64_t e = epoch_.load(std::memory_order_acquire);
      if ((e & 1) == 0 && e != seen) {
        // Announce, then check the pass is still open: the leader closes it before it waits
        // for inside_ to drop to zero, so a helper past this check reads that pass's fields.
        inside_.fetch_add(1, std::memory_order_seq_cst);
        if (epoch_.load(std::memory_order_seq_cst) == e) {
          work();
          seen = e;
        }
        inside_.fetch_sub(1, std::memory_order_seq_cst);
        spins = 0;
        idle_since = std::chrono::steady_clock::now();
        continue;
      }
      relax(spins);
      if ((spins & 63) == 0 && std::chrono::steady_clock::now() - idle_since > k_helper_idle) break;
    }
  }
  tasks_.fetch_sub(1, std::memory_order_acq_rel);
}

void StepTeam::run(std::size_t nb, void (*call)(void*, std::size_t), void* ctx) {
  // No helper reads the fields now: the last pass was closed with inside_ at zero.
  nb_ = nb;
  call_ = call;
  ctx_ = ctx;
  next_.store(0, std::memory_order_relaxed);
  done_.store(0, std::memory_order_relaxed);
  start_helpers();  // those that left while idle
  const std::uint64_t open = epoch_.load(std::memory_order_relaxed) + 1;
  epoch_.store(open, std::memory_order_release);
  work();
  unsigned spins = 0;
  while (done_.load(std::memory_order_acquire) < nb) relax(spins);
  epoch_.store(open + 1, std::memory_order_seq_cst);
  while (inside_.load(std::memory_order_seq_cst) != 0) relax(spins);
  if (error_) {
    std::exception_ptr e = std::exchange(error_, nullptr);
    std::rethrow_exception(e);
  }
}

}  // namespace fracdem::core
