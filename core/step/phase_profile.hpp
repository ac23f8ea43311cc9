// TEMPORARY (threads2 measurement, removed before the last commit): wall time per phase of
// System::advance and busy time per arena slot inside the parallel blocks, with
// FRACDEM_PHASES=1; printed at exit.
#pragma once

#include <tbb/task_arena.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>

namespace fracdem::core::prof {

enum Phase : int {
  none, kick_drift, rebuild, contacts, contacts_deferred, bonds_run, bonds_deferred, walls_loads,
  damp_kick, rest, rb_record, rb_grid, rb_morton, rb_find, rb_restore, rb_sys, n_phase
};
inline const char* k_names[n_phase] = {"none",           "kick_drift", "rebuild",
                                       "contacts",       "contacts_deferred", "bonds",
                                       "bonds_deferred", "walls_loads", "damp_kick", "rest", "rb_record", "rb_grid", "rb_morton", "rb_find", "rb_restore", "rb_sys"};

inline long now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

struct Table {
  bool on = std::getenv("FRACDEM_PHASES") != nullptr;
  std::atomic<int> current{none};
  std::atomic<long> wall[n_phase] = {};
  std::atomic<long> calls[n_phase] = {};
  std::atomic<long> busy[n_phase][4] = {};
  ~Table() {
    if (!on) return;
    long total = 0;
    for (int p = 1; p < n_phase; ++p) total += wall[p];
    std::fprintf(stderr, "phase wall_ms calls busy_slot0 busy_slot1 busy_slot2\n");
    for (int p = 1; p < n_phase; ++p)
      std::fprintf(stderr, "%-18s %10.3f %8ld %10.3f %10.3f %10.3f\n", k_names[p], wall[p] * 1e-6,
                   calls[p].load(), busy[p][0] * 1e-6, busy[p][1] * 1e-6, busy[p][2] * 1e-6);
    std::fprintf(stderr, "%-18s %10.3f\n", "total", total * 1e-6);
  }
};
inline Table table;

// Sets the phase for its lifetime (main thread); the wall time goes to that phase.
struct Scope {
  int prev;
  long t0;
  int p;
  bool active;
  explicit Scope(Phase ph)
      : prev(table.current.load()), t0(now_ns()), p(ph),
        active(table.on && (ph == rest || prev != none)) {
    if (active) {
      // the time so far belongs to the enclosing phase
      if (prev != none) table.wall[prev] += t0 - start_of_enclosing();
      table.current = ph;
      enclosing_start() = t0;
    }
  }
  ~Scope() {
    if (!active) return;
    const long t = now_ns();
    table.wall[p] += t - enclosing_start();
    ++table.calls[p];
    table.current = prev;
    enclosing_start() = t;
  }
  static long& enclosing_start() {
    static long s = 0;
    return s;
  }
  static long start_of_enclosing() { return enclosing_start(); }
};

// Busy time of one block range on whichever slot runs it.
struct Busy {
  long t0 = table.on ? now_ns() : 0;
  ~Busy() {
    if (!table.on) return;
    int s = tbb::this_task_arena::current_thread_index();
    if (s < 0 || s > 3) s = 3;
    table.busy[table.current.load()][s] += now_ns() - t0;
  }
};

}  // namespace fracdem::core::prof
