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
//
// clips: each child also writes clip.mp4: the overview camera with the HUD, clip_w x clip_h at
// clip_fps frames per simulated second, from clip_before_s before its fault to clip_after_s after
// it (or its horizon). Every what-if gets one, passed or failed: a passed one shows how the fault
// was handled. Bounded cost: at most (clip_before_s + clip_after_s) * clip_fps = 220 small frames a
// child, without shadows or anti-aliasing. A forked child cannot render (serve/clip.hpp): it writes
// the scenes and has clip_program (`serve --render-clip`) render them; without a program, OpenGL
// or ffmpeg there is no clip and clip.txt says why.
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

  static constexpr int clip_w = 480, clip_h = 270, clip_fps = 10;
  static constexpr double clip_before_s = 2, clip_after_s = 20;

  // clip_program: this program's path, run as `clip_program serve --render-clip ...`; "" = no clips
  explicit WhatIfs(std::string out_dir, std::string clip_program = "");
  ~WhatIfs();
  WhatIfs(const WhatIfs&) = delete;
  WhatIfs& operator=(const WhatIfs&) = delete;

  // simulation thread, between two steps: forks the request's children off `run`; "" or why not
  std::string fork_from(scenarios::Run& run, const WhatIf& w);
  // simulation thread: reaps the children that ended, reads their verdicts
  void poll();
  // any thread: {"out_dir", "whatifs": [{batch, k, t_fork, delay_s, do, state, passed, why, dir, ...}]}
  std::string json() const;
  // the clip of what-if k of a batch once it has ended with one; "" otherwise
  std::string clip(int batch, int k) const;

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
    bool has_clip = false;
  };
  void read_verdict(Item& it, int status);

  std::string out_dir_;
  std::string clip_program_;
  int batches_ = 0;
  mutable std::mutex mu_;     // items_ between the simulation thread and the HTTP threads
  std::deque<Item> items_;
};

}  // namespace cargotwin::serve
