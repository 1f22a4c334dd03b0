#pragma once
// What-ifs from the live view (`cargotwin serve`): "fork N what-ifs from now". The live run is
// forked (POSIX fork(), scenarios/fork.hpp for why that is exact) N times at the moment the
// request reaches the simulation thread; child k goes on headless at full speed, fires the fault
// after delay_k = lo + k (hi - lo) / (N - 1) simulated seconds, runs until horizon_s after the fork
// and writes its outputs (report.json, events.jsonl, ...) into out_dir/<batch>-<k>/; the live
// session goes on meanwhile. The verdict of a what-if: passed when no invariant broke and the run
// did not fail (a live scenario has no expectations); its first violation says why not.
//
// threads: the process has other threads (the HTTP server's), and only the forking thread lives on
// in a child: a lock another thread held at fork() stays locked there forever. So fork() is called
// from the simulation thread between two steps, and a child takes no lock of the parent's (no
// stdio, no LiveTwin state): it steps its copy of the run, writes files with fresh streams, closes
// the inherited sockets first, blocks every signal, and leaves with _exit. Children run at a
// lower priority (nice 10), so that the live session keeps its pace; at most max_running at once
// (a request beyond that is refused); the destructor kills those still running.
#include <sys/types.h>

#include <chrono>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "scenarios/runner.hpp"
#include "serve/api.hpp"

namespace cargotwin::serve {

class WhatIfs {
 public:
  static constexpr int max_running = 16;   // children at once
  static constexpr std::size_t kept = 64;  // what-ifs listed (the oldest finished ones go)

  explicit WhatIfs(std::string out_dir);
  ~WhatIfs();
  WhatIfs(const WhatIfs&) = delete;
  WhatIfs& operator=(const WhatIfs&) = delete;

  // simulation thread, between two steps: forks the request's children off `run`; "" or why not
  std::string fork_from(scenarios::Run& run, const WhatIf& w);
  // simulation thread: reaps the children that ended, reads their verdicts
  void poll();
  // any thread: {"out_dir", "whatifs": [{batch, k, t_fork, delay_s, do, state, passed, why, dir, ...}]}
  std::string json() const;

 private:
  struct Item {
    int batch = 0, k = 0;
    double t_fork = 0, delay_s = 0, horizon_s = 0;
    scenarios::ActionDef action;
    std::string dir;
    enum class State { running, passed, failed, error } state = State::running;
    pid_t pid = -1;
    std::chrono::steady_clock::time_point start;
    double wall_s = 0;
    nlohmann::json verdict;  // from its report.json
  };
  void read_verdict(Item& it, int status);

  std::string out_dir_;
  int batches_ = 0;
  mutable std::mutex mu_;     // items_ between the simulation thread and the HTTP threads
  std::deque<Item> items_;
};

}  // namespace cargotwin::serve
