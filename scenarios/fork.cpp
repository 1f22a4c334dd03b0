#include "scenarios/fork.hpp"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include "scenarios/media.hpp"
#include "scenarios/runner.hpp"

namespace cargotwin::scenarios {

namespace fs = std::filesystem;
using clock_type = std::chrono::steady_clock;

std::size_t threads_in_process() {
  std::error_code ec;
  std::size_t n = 0;
  for (fs::directory_iterator it("/proc/self/task", ec), end; !ec && it != end; it.increment(ec)) ++n;
  return ec ? 0 : n;
}

std::string start_difference(const ScenarioDef& base, const ScenarioDef& variant) {
  // what only the document, the expectations or the timeline hold; the seed is the caller's
  static const std::set<std::string> later{"name", "description", "expect", "timeline", "seed"};
  std::set<std::string> keys;
  for (const auto& [k, v] : base.raw.items()) keys.insert(k);
  for (const auto& [k, v] : variant.raw.items()) keys.insert(k);
  for (const auto& k : keys) {
    if (later.count(k)) continue;
    const nlohmann::json a = base.raw.contains(k) ? base.raw[k] : nlohmann::json(), b = variant.raw.contains(k) ? variant.raw[k] : nlohmann::json();
    if (a != b) return "its \"" + k + "\" differs from the base's, and acts from t = 0";
  }
  if (base.timeline.size() != variant.timeline.size())
    return "its timeline has " + std::to_string(variant.timeline.size()) + " actions, the base's " + std::to_string(base.timeline.size());
  return "";
}

std::vector<std::size_t> differing_actions(const ScenarioDef& base, const ScenarioDef& variant) {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < std::min(base.timeline.size(), variant.timeline.size()); ++i)
    if (base.timeline[i].raw != variant.timeline[i].raw) out.push_back(i);
  return out;
}

std::string fork_refusal(const ScenarioDef& base, const ScenarioDef& variant) {
  if (base.seed != variant.seed)
    return "its seed " + std::to_string(variant.seed) + " differs from the base's " + std::to_string(base.seed) +
           " from t = 0 (sweep --same-seed keeps one seed)";
  return start_difference(base, variant);
}

bool DueWatch::due_by(const std::vector<sim::Message>& log, double t) {
  // the runner's own rule (scenarios/runner.cpp, the timeline at a controller tick)
  if (a->at_s) return *a->at_s <= t + 1e-9;
  if (!a->by_message()) return false;
  for (; scanned < log.size(); ++scanned)
    if (due < 0 && log[scanned].id == a->on && ++seen == a->nth) due = log[scanned].t + a->delay_s;
  return due >= 0 && due <= t + 1e-9;
}

namespace {

std::atomic<bool> g_fork_interrupt{false};
extern "C" void on_fork_signal(int) { g_fork_interrupt.store(true); }

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

constexpr int exit_refused = 4;  // a child's Run::rebase refused: the variant goes again from scratch

struct Var {
  ForkVariant def;  // its file, names and loaded scenario (def.sc)
  std::vector<DueWatch> watch;  // its differing actions: the base's and the variant's versions
  bool forkable = false;
  enum class State { waiting, running, done } state = State::waiting;
  pid_t pid = -1;
  clock_type::time_point start;
  BatchRunResult r;
  ForkOutcome o;
};

// the forked child: the rest of the run as the variant's, its outputs as `cargotwin run` writes them
[[noreturn]] void child(Run& run, Media& media, const OutputsPast& past, const Var& v, const sigset_t& mask) {
  pthread_sigmask(SIG_SETMASK, &mask, nullptr);
  int rc = 3;
  std::error_code ec;
  fs::create_directories(v.def.dir, ec);
  if (std::FILE* lf = std::fopen((fs::path(v.def.dir) / "run.log").c_str(), "w")) {
    dup2(fileno(lf), STDOUT_FILENO);
    dup2(fileno(lf), STDERR_FILENO);
    std::fclose(lf);
  }
  try {
    fs::remove(fs::path(v.def.dir) / "report.json", ec);
    try {
      run.rebase(v.def.sc);
    } catch (const std::invalid_argument& e) {
      std::ofstream(fs::path(v.def.dir) / "fork-refused.txt") << e.what();
      std::fflush(nullptr);
      _exit(exit_refused);
    }
    media.rebase(v.def.dir, v.def.sc.name);
    while (run.step()) {
    }
    RunResult r = run.finish();
    write_outputs(v.def.sc, r, v.def.dir, &past);
    const auto pictures = media.finish(v.def.sc, r);
    if (!pictures.empty()) {
      r.media = pictures;
      write_file_atomic((fs::path(v.def.dir) / "report.json").string(), report_json(v.def.sc, r));
    }
    for (const auto& w : media.warnings()) std::fprintf(stderr, "cargotwin: warning: %s\n", w.c_str());
    rc = r.passed ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "cargotwin: internal error in a forked variant: %s\n", e.what());
    rc = 3;
  }
  std::fflush(nullptr);
  _exit(rc);  // no destructors, no atexit: this process's copy of the sweep is not its to tear down
}

}  // namespace

ForkSweepResult run_fork_sweep(const ScenarioDef& base_sc, std::vector<ForkVariant> variants, const ForkSweepOptions& opt) {
  const auto t0 = clock_type::now();
  ForkSweepResult res;
  std::vector<Var> vars(variants.size());
  for (std::size_t i = 0; i < variants.size(); ++i) {
    Var& v = vars[i];
    v.def = std::move(variants[i]);
    v.r.index = v.def.index;
    v.r.file = v.def.file;
    v.r.name = v.def.name;
    v.r.dir = v.def.dir;
    v.o.why_not = opt.scratch_all ? "--no-fork" : fork_refusal(base_sc, v.def.sc);
    v.forkable = v.o.why_not.empty();
  }
  // the watchers point into vars and base_sc: set once vars no longer moves
  for (auto& v : vars)
    if (v.forkable)
      for (const std::size_t i : differing_actions(base_sc, v.def.sc)) {
        v.watch.push_back({&base_sc.timeline[i]});
        v.watch.push_back({&v.def.sc.timeline[i]});
      }

  const std::string self = opt.self.empty() ? "" : fs::read_symlink(opt.self).string();
  const bool tty = opt.progress && isatty(STDERR_FILENO);
  std::size_t running = 0, finished = 0, failed = 0;
  std::map<pid_t, std::size_t> by_pid;
  auto show = [&](const Var* v) {
    if (!opt.progress) return;
    if (tty) {
      std::fprintf(stderr, "\r%zu/%zu done, %zu failed, %zu running ", finished, vars.size(), failed, running);
    } else if (v) {
      std::fprintf(stderr, "%s %s (%.1f s%s)%s%s\n", v->r.exit_code == 0 ? "passed" : "FAILED", v->r.name.c_str(), v->r.wall_s,
                   v->o.forked ? ", forked" : "", v->r.problem.empty() ? "" : ": ", v->r.problem.c_str());
    }
  };

  sigset_t chld, old_mask;
  sigemptyset(&chld);
  sigaddset(&chld, SIGCHLD);
  pthread_sigmask(SIG_BLOCK, &chld, &old_mask);
  g_fork_interrupt.store(false);
  struct sigaction sa {}, old_int {}, old_term {};
  sa.sa_handler = on_fork_signal;
  sigaction(SIGINT, &sa, &old_int);
  sigaction(SIGTERM, &sa, &old_term);

  auto reap = [&] {
    int status = 0;
    pid_t p;
    while ((p = waitpid(-1, &status, WNOHANG)) > 0) {
      const auto it = by_pid.find(p);
      if (it == by_pid.end()) continue;
      Var& v = vars[it->second];
      by_pid.erase(it);
      --running;
      v.r.wall_s = std::chrono::duration<double>(clock_type::now() - v.start).count();
      if (WIFEXITED(status)) {
        v.r.exit_code = WEXITSTATUS(status);
        if (v.r.exit_code == 3) v.r.problem = "internal error (see run.log)";
      } else if (WIFSIGNALED(status)) {
        v.r.exit_code = 128 + WTERMSIG(status);
        if (v.r.problem.empty()) v.r.problem = "crashed: signal " + std::to_string(WTERMSIG(status));
      }
      if (v.o.forked && v.r.exit_code == exit_refused) {
        // too late after all (a trigger message of the very tick): from scratch, saying why
        const auto why = fs::path(v.def.dir) / "fork-refused.txt";
        v.o.why_not = "forked at t=" + std::to_string(v.o.fork_t) + ", but " + slurp(why) + "; run from scratch";
        std::error_code ec;
        fs::remove(why, ec);
        v.o.forked = false;
        v.forkable = false;
        v.r.exit_code = -1;
        v.r.problem.clear();
        v.state = Var::State::waiting;
        continue;
      }
      v.state = Var::State::done;
      ++finished;
      if (v.r.exit_code != 0) ++failed;
      show(&v);
    }
    for (auto& v : vars)
      if (v.state == Var::State::running && v.r.problem.empty() &&
          std::chrono::duration<double>(clock_type::now() - v.start).count() > opt.timeout_s) {
        v.r.problem = "wall-clock limit of " + std::to_string(static_cast<int>(opt.timeout_s)) + " s exceeded: killed";
        kill(v.pid, SIGKILL);
      }
  };
  auto pause = [&] {
    const timespec poll{0, 20'000'000};
    sigtimedwait(&chld, nullptr, &poll);
  };
  auto started = [&](Var& v, pid_t pid) {
    v.pid = pid;
    v.start = clock_type::now();
    v.state = Var::State::running;
    by_pid[pid] = static_cast<std::size_t>(&v - vars.data());
    ++running;
  };
  auto start_scratch = [&](Var& v) {
    std::error_code ec;
    fs::create_directories(v.def.dir, ec);
    const std::string log = (fs::path(v.def.dir) / "run.log").string();
    std::fflush(nullptr);
    const pid_t pid = fork();
    if (pid == 0) {
      pthread_sigmask(SIG_SETMASK, &old_mask, nullptr);
      if (std::FILE* lf = std::fopen(log.c_str(), "w")) {
        dup2(fileno(lf), STDOUT_FILENO);
        dup2(fileno(lf), STDERR_FILENO);
      }
      execl(self.c_str(), self.c_str(), "run", v.def.file.c_str(), "--out", v.def.dir.c_str(), "--quiet", static_cast<char*>(nullptr));
      _exit(3);
    }
    if (pid < 0) {
      v.r.problem = std::string("fork() failed: ") + std::strerror(errno);
      v.state = Var::State::done;
      ++finished;
      ++failed;
      return;
    }
    started(v, pid);
  };

  // the base, with the evidence frames a `cargotwin run` keeps (so that a child's failure evidence
  // is the same); its own pictures are not made
  const bool any_fork = std::any_of(vars.begin(), vars.end(), [](const Var& v) { return v.forkable; });
  const auto base_dir = (fs::path(opt.out_dir) / "base").string();
  MediaOptions mo;
  mo.out_dir = base_dir;
  Media media(mo);
  if (any_fork) media.prepare_fork();
  RunOptions ro;
  ro.interrupt = &g_fork_interrupt;
  media.hook(ro);
  std::optional<Run> base;
  if (any_fork) base.emplace(base_sc, ro);
  OutputsPast past;
  const int per_tick = std::max(1, static_cast<int>(std::lround(base_sc.config.physics_hz / base_sc.config.controller_hz)));
  const auto base_t0 = clock_type::now();
  bool base_alive = base.has_value();
  EndReason base_end = EndReason::duration;
  double base_end_t = 0;
  // the base waits (without using a core) while `jobs` children run, and steps only the short
  // stretch to the next fork between two of them: children, not the base, fill the cores
  const std::size_t child_limit = static_cast<std::size_t>(std::max(1, opt.jobs));

  while (true) {
    reap();
    if (g_fork_interrupt.load()) {
      res.interrupted = true;
      for (auto& v : vars) {
        if (v.state == Var::State::running) kill(v.pid, SIGINT);
        if (v.state == Var::State::waiting) {
          v.state = Var::State::done;
          v.r.problem = "not run: the sweep was interrupted";
          ++finished;
          ++failed;
        }
      }
    }
    if (base_alive) {
      const std::uint64_t k = static_cast<std::uint64_t>(std::llround(base->time() * base_sc.config.physics_hz));
      const bool tick = k % static_cast<std::uint64_t>(per_tick) == 0;
      if (tick || base->done()) {
        const auto& log = base->bus().log();
        const double t = base->time();
        for (auto& v : vars) {
          if (!v.forkable || v.state != Var::State::waiting) continue;
          // at the base's end every variant not forked yet goes on from there, but for an end that
          // depends on the base's own expectations (quiet_after_failure): those run from scratch
          bool due = base->done() && base->end_reason() != EndReason::quiet_after_failure;
          for (auto& w : v.watch) due = w.due_by(log, t) || due;
          if (!due) continue;
          while (running >= child_limit) {
            reap();
            if (running >= child_limit) pause();
          }
          if (g_fork_interrupt.load()) break;
          media.before_first_fork();  // its renderer's thread joined: from here the process has one
          if (const std::size_t n = threads_in_process(); n != 1) {
            v.forkable = false;
            v.o.why_not = "the sweep's process has " + (n ? std::to_string(n) + " threads" : std::string("threads that cannot be counted")) +
                          ", and fork() would copy only one";
            continue;
          }
          // the shared past's text, made here once instead of in every child
          past.extend(base->bus().log(), base->record().trace);
          std::fflush(nullptr);  // else both would write what is buffered
          const pid_t pid = fork();
          if (pid == 0) child(*base, media, past, v, old_mask);
          if (pid < 0) {
            v.forkable = false;
            v.o.why_not = std::string("fork() failed: ") + std::strerror(errno);
            continue;
          }
          v.o.forked = true;
          v.o.fork_t = t;
          v.o.why_not.clear();
          started(v, pid);
        }
      }
      if (base->done()) {
        // every forkable variant has been forked by now (at the end at the latest)
        base_end = base->end_reason();
        base_end_t = base->time();
        RunResult r = base->finish();
        res.base_wall_s = std::chrono::duration<double>(clock_type::now() - base_t0).count();
        write_outputs(base_sc, r, base_dir, &past);
        base_alive = false;
      } else {
        // to the next tick (the forks happen at tick boundaries only)
        for (int s = 0; s < per_tick && base->step(); ++s) {
          if (std::llround(base->time() * base_sc.config.physics_hz) % per_tick == 0) break;
        }
      }
      continue;
    }
    // the variants that cannot fork (or came too late), from scratch
    for (auto& v : vars)
      if (v.state == Var::State::waiting && running < static_cast<std::size_t>(std::max(1, opt.jobs)) && !g_fork_interrupt.load()) {
        if (v.forkable) {  // never due before the base ended after its own failure (quiet_after_failure)
          v.forkable = false;
          v.o.why_not = "the base ended (" + std::string(to_string(base_end)) + ") at t=" + std::to_string(base_end_t) +
                        " before this variant's differing action was due";
        }
        start_scratch(v);
      }
    if (finished >= vars.size()) break;
    pause();
  }
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);
  pthread_sigmask(SIG_SETMASK, &old_mask, nullptr);
  if (tty) std::fprintf(stderr, "\n");
  for (auto& v : vars) {
    res.runs.push_back(v.r);
    res.outcomes.push_back(v.o);
  }
  res.wall_s = std::chrono::duration<double>(clock_type::now() - t0).count();
  return res;
}

}  // namespace cargotwin::scenarios
