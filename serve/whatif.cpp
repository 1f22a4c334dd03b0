#include "serve/whatif.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "scenarios/run_record.hpp"
#include "serve/clip.hpp"

namespace cargotwin::serve {

namespace fs = std::filesystem;


namespace {

double r3(double v) { return std::round(v * 1000) / 1000; }

// the child: only this thread exists; see the header for what it must not touch
// the clip of one child (serve/whatif.hpp): the scenes between from_s and to_s of the run's time,
// written as they come; rendered at the end by a fresh process (serve/clip.hpp says why)
struct Clip {
  std::string program, dir, why;  // why there is no clip
  double from_s = 0, to_s = 0, next_s = 0;
  std::ofstream scenes;
  int frames = 0;

  Clip(const std::string& prog, double from, double to, const std::string& d) : program(prog), dir(d), from_s(from), to_s(to), next_s(from) {
    if (program.empty()) {
      why = "no clips: the camera is off (--no-camera)";
      return;
    }
    scenes.open(fs::path(dir) / "clip-scenes.jsonl");
    if (!scenes) why = "cannot write " + (fs::path(dir) / "clip-scenes.jsonl").string();
  }
  // after each step: a scene when one is due
  void frame(const scenarios::Run& run) {
    if (!why.empty()) return;
    const double t = run.time();
    if (t + 1e-9 < next_s || t > to_s + 1e-9) return;
    next_s += 1.0 / WhatIfs::clip_fps;
    scenes << scene_line(run.scene());
    ++frames;
  }
  // renders the clip: `PROGRAM serve --render-clip SCENES CLIP`, its stderr into clip.txt
  void close() {
    const auto list = fs::path(dir) / "clip-scenes.jsonl", txt = fs::path(dir) / "clip.txt";
    if (why.empty()) {
      scenes.close();
      if (!scenes || frames == 0) why = "no scenes written";
    }
    std::error_code ec;
    if (why.empty()) {
      const std::string mp4 = (fs::path(dir) / "clip.mp4").string(), l = list.string(), t = txt.string();
      posix_spawn_file_actions_t fa;
      posix_spawn_file_actions_init(&fa);
      posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
      posix_spawn_file_actions_addopen(&fa, 2, t.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      // this child blocks every signal; the renderer must not inherit that
      posix_spawnattr_t at;
      posix_spawnattr_init(&at);
      sigset_t none;
      sigemptyset(&none);
      posix_spawnattr_setsigmask(&at, &none);
      posix_spawnattr_setflags(&at, POSIX_SPAWN_SETSIGMASK);
      std::vector<std::string> args{program, "serve", "--render-clip", l, mp4};
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      pid_t pid = -1;
      const int e = posix_spawn(&pid, program.c_str(), &fa, &at, argv.data(), environ);
      posix_spawn_file_actions_destroy(&fa);
      posix_spawnattr_destroy(&at);
      int status = 0;
      if (e != 0) {
        why = "cannot start " + program + ": " + std::strerror(e);
      } else if (waitpid(pid, &status, 0) != pid || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        std::ifstream f(txt);
        std::getline(f, why);
        if (why.empty()) why = "the clip's renderer failed (status " + std::to_string(status) + ")";
      } else {
        fs::remove(txt, ec);
      }
      fs::remove(list, ec);
    }
    if (!why.empty()) std::ofstream(txt) << why << "\n";
  }
};

[[noreturn]] void what_if(scenarios::Run& run, scenarios::ActionDef a, double delay_s, double horizon_s, const std::string& dir,
                          const std::string& clip_program) {
  sigset_t all;
  sigfillset(&all);
  pthread_sigmask(SIG_SETMASK, &all, nullptr);  // the server's SIGINT handler is not this process's
  // the server's listening and client sockets: a child holding them would keep the port busy
  const long max_fd = std::min(sysconf(_SC_OPEN_MAX), 65536L);
  for (int fd = 3; fd < max_fd; ++fd) close(fd);
  if (setpriority(PRIO_PROCESS, 0, 10) != 0) {
    // a what-if at the live session's priority is slower for it, not wrong
  }
  int rc = 3;
  try {
    const double t0 = run.time();
    Clip clip(clip_program, t0 + std::max(0.0, delay_s - WhatIfs::clip_before_s), t0 + std::min(horizon_s, delay_s + WhatIfs::clip_after_s), dir);
    clip.frame(run);
    while (run.time() + 1e-9 < t0 + delay_s && run.step()) clip.frame(run);
    run.inject(std::move(a));
    while (run.time() + 1e-9 < t0 + horizon_s && run.step()) clip.frame(run);
    clip.close();
    const auto r = run.finish();
    scenarios::write_outputs(run.scenario(), r, dir);
    rc = r.passed ? 0 : 1;
  } catch (...) {
    rc = 3;
  }
  _exit(rc);
}

const char* state_text(int s) { return s == 0 ? "running" : s == 1 ? "passed" : s == 2 ? "failed" : "error"; }

}  // namespace

WhatIfs::WhatIfs(std::string out_dir, std::string clip_program) : out_dir_(std::move(out_dir)), clip_program_(std::move(clip_program)) {}

WhatIfs::~WhatIfs() {
  std::lock_guard<std::mutex> lk(mu_);
  for (auto& it : items_)
    if (it.state == Item::State::running && it.pid > 0) {
      kill(it.pid, SIGKILL);
      waitpid(it.pid, nullptr, 0);
    }
}

std::string WhatIfs::fork_from(scenarios::Run& run, const WhatIf& w) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    int running = 0;
    for (const auto& it : items_) running += it.state == Item::State::running ? 1 : 0;
    if (running + w.n > max_running)
      return std::to_string(running) + " what-ifs are running; at most " + std::to_string(max_running) + " at once";
  }
  if (run.done()) return "the live run has ended (reset to start again)";
  const int batch = ++batches_;
  std::error_code ec;
  std::vector<Item> fresh;
  for (int k = 0; k < w.n; ++k) {
    Item it;
    it.batch = batch;
    it.k = k;
    it.t_fork = run.time();
    it.delay_s = w.n > 1 ? w.delay_lo + (w.delay_hi - w.delay_lo) * k / (w.n - 1) : w.delay_lo;
    it.delay_s = std::round(it.delay_s * 1000) / 1000;
    it.horizon_s = std::max(w.horizon_s, it.delay_s + 1);
    it.action = w.action;
    it.dir = (fs::path(out_dir_) / (std::to_string(batch) + "-" + std::to_string(k))).string();
    fs::remove_all(it.dir, ec);
    fs::create_directories(it.dir, ec);
    const pid_t pid = fork();
    if (pid == 0) what_if(run, it.action, it.delay_s, it.horizon_s, it.dir, clip_program_);
    if (pid < 0) {
      it.state = Item::State::error;
      it.verdict = {{"why", std::string("fork() failed: ") + std::strerror(errno)}};
    }
    it.pid = pid;
    it.start = std::chrono::steady_clock::now();
    fresh.push_back(std::move(it));
  }
  std::lock_guard<std::mutex> lk(mu_);
  for (auto& it : fresh) items_.push_back(std::move(it));
  while (items_.size() > kept && items_.front().state != Item::State::running) items_.pop_front();
  return "";
}

void WhatIfs::read_verdict(Item& it, int status) {
  it.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - it.start).count();
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  nlohmann::json v;
  const auto rep = fs::path(it.dir) / "report.json";
  if ((code == 0 || code == 1) && fs::exists(rep)) {
    try {
      std::ifstream f(rep);
      const nlohmann::json r = nlohmann::json::parse(f);
      v["sim_time_s"] = r.value("sim_time_s", 0.0);
      v["end_reason"] = r.value("end_reason", "");
      v["state_hash"] = r.value("state_hash", "");
      if (r.contains("failure")) v["why"] = r["failure"];
      else if (!r["invariant_violations"].empty())
        v["why"] = "t=" + std::to_string(r["invariant_violations"][0].value("t", 0.0)) + " " + r["invariant_violations"][0].value("what", "");
      v["violations"] = r["invariant_violations"].size();
      v["incidents"] = r["incidents"].size();
      v["loaded"] = 0;
      for (const auto& q : r["requests"]) v["loaded"] = v["loaded"].get<int>() + (scenarios::outcome_of(q.value("outcome", "")) == scenarios::Outcome::loaded ? 1 : 0);
      it.state = code == 0 ? Item::State::passed : Item::State::failed;
    } catch (const std::exception& e) {
      it.state = Item::State::error;
      v["why"] = std::string("unreadable report: ") + e.what();
    }
  } else {
    it.state = Item::State::error;
    v["why"] = WIFSIGNALED(status) ? "ended by signal " + std::to_string(WTERMSIG(status)) : "exit status " + std::to_string(code);
  }
  std::error_code ec;
  it.has_clip = fs::is_regular_file(fs::path(it.dir) / "clip.mp4", ec);
  if (!it.has_clip) {
    std::ifstream f(fs::path(it.dir) / "clip.txt");
    std::string why;
    std::getline(f, why);
    v["clip_note"] = why.empty() ? "no clip" : why;
  }
  it.verdict = v;
}

std::string WhatIfs::clip(int batch, int k) const {
  std::lock_guard<std::mutex> lk(mu_);
  for (const auto& it : items_)
    if (it.batch == batch && it.k == k && it.has_clip) return (fs::path(it.dir) / "clip.mp4").string();
  return "";
}

void WhatIfs::poll() {
  std::lock_guard<std::mutex> lk(mu_);
  for (auto& it : items_) {
    if (it.state != Item::State::running || it.pid <= 0) continue;
    int status = 0;
    if (waitpid(it.pid, &status, WNOHANG) == it.pid) read_verdict(it, status);
  }
}

std::string WhatIfs::json() const {
  nlohmann::json j;
  j["out_dir"] = out_dir_;
  j["max_running"] = max_running;
  j["whatifs"] = nlohmann::json::array();
  std::lock_guard<std::mutex> lk(mu_);
  for (const auto& it : items_) {
    nlohmann::json o{{"batch", it.batch},
                     {"k", it.k},
                     {"t_fork", r3(it.t_fork)},
                     {"delay_s", it.delay_s},
                     {"t_fault", r3(it.t_fork + it.delay_s)},
                     {"horizon_s", it.horizon_s},
                     {"do", scenarios::to_string(it.action.kind)},
                     {"action", it.action.raw},
                     {"state", state_text(static_cast<int>(it.state))},
                     {"dir", it.dir}};
    if (it.state != Item::State::running) o["wall_s"] = r3(it.wall_s);
    if (it.has_clip) o["clip"] = "/api/whatif/" + std::to_string(it.batch) + "-" + std::to_string(it.k) + "/clip.mp4";
    for (const auto& [k, v] : it.verdict.items()) o[k] = v;
    j["whatifs"].push_back(o);
  }
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace cargotwin::serve
