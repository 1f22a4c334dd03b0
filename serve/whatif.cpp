#include "serve/whatif.hpp"

#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace cargotwin::serve {

namespace fs = std::filesystem;


namespace {

double r3(double v) { return std::round(v * 1000) / 1000; }

// the child: only this thread exists; see the header for what it must not touch
[[noreturn]] void what_if(scenarios::Run& run, scenarios::ActionDef a, double delay_s, double horizon_s, const std::string& dir) {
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
    while (run.time() + 1e-9 < t0 + delay_s && run.step()) {
    }
    run.inject(std::move(a));
    while (run.time() + 1e-9 < t0 + horizon_s && run.step()) {
    }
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

WhatIfs::WhatIfs(std::string out_dir) : out_dir_(std::move(out_dir)) {}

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
    if (pid == 0) what_if(run, it.action, it.delay_s, it.horizon_s, it.dir);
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
      for (const auto& q : r["requests"]) v["loaded"] = v["loaded"].get<int>() + (q.value("outcome", "") == "loaded" ? 1 : 0);
      it.state = code == 0 ? Item::State::passed : Item::State::failed;
    } catch (const std::exception& e) {
      it.state = Item::State::error;
      v["why"] = std::string("unreadable report: ") + e.what();
    }
  } else {
    it.state = Item::State::error;
    v["why"] = WIFSIGNALED(status) ? "ended by signal " + std::to_string(WTERMSIG(status)) : "exit status " + std::to_string(code);
  }
  it.verdict = v;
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
    for (const auto& [k, v] : it.verdict.items()) o[k] = v;
    j["whatifs"].push_back(o);
  }
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace cargotwin::serve
