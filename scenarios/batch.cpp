#include "scenarios/batch.hpp"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "scenarios/runner.hpp"
#include "scenarios/scenario.hpp"

namespace cargotwin::scenarios {

namespace fs = std::filesystem;

std::vector<std::string> expand_paths(const std::vector<std::string>& paths) {
  std::vector<std::string> out;
  for (const auto& p : paths) {
    if (fs::is_directory(p)) {
      std::vector<std::string> found;
      for (const auto& e : fs::recursive_directory_iterator(p))
        if (e.is_regular_file() && e.path().extension() == ".json") found.push_back(e.path().string());
      std::sort(found.begin(), found.end());
      out.insert(out.end(), found.begin(), found.end());
    } else {
      out.push_back(p);
    }
  }
  return out;
}

namespace {

struct Job {
  std::string file, name, dir;
  pid_t pid = -1;
  std::chrono::steady_clock::time_point start;
  double wall_s = 0;
  int exit_code = -1;
  std::string problem;  // crash / timeout
  bool done = false;
};

std::string read_file(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// the <testsuite> elements of a junit file
std::string suites_of(const std::string& xml) {
  const auto a = xml.find("<testsuite ");
  const auto b = xml.rfind("</testsuite>");
  if (a == std::string::npos || b == std::string::npos) return "";
  return xml.substr(a, b + 12 - a) + "\n";
}

}  // namespace

int run_batch(const BatchOptions& opt) {
  const auto files = expand_paths(opt.paths);
  if (files.empty()) {
    std::fprintf(stderr, "cargotwin batch: no scenario files in the given paths\n");
    return 2;
  }
  // validate everything first: an invalid file means nothing is simulated
  std::vector<Job> jobs;
  std::set<std::string> names;
  int invalid = 0;
  for (const auto& f : files) {
    try {
      const auto sc = load_scenario_file(f);
      std::string name = sc.name;
      for (int k = 2; names.count(name); ++k) name = sc.name + "-" + std::to_string(k);
      names.insert(name);
      Job j;
      j.file = f;
      j.name = name;
      j.dir = (fs::path(opt.out_dir) / name).string();
      jobs.push_back(j);
    } catch (const hold::InputError& e) {
      std::fprintf(stderr, "invalid  %s\n", e.what());
      ++invalid;
    }
  }
  if (invalid) {
    std::fprintf(stderr, "cargotwin batch: %d invalid file(s); nothing was run\n", invalid);
    return 2;
  }
  fs::create_directories(opt.out_dir);
  fs::remove(fs::path(opt.out_dir) / "summary.json");
  const std::string self = fs::read_symlink(opt.self).string();
  const bool tty = opt.progress && isatty(STDERR_FILENO);
  const auto t0 = std::chrono::steady_clock::now();
  std::size_t next = 0, running = 0, finished = 0, failed = 0;
  std::map<pid_t, std::size_t> by_pid;

  auto show = [&]() {
    const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double eta = finished ? el / static_cast<double>(finished) * static_cast<double>(jobs.size() - finished) : 0;
    if (tty) {
      const int width = 30;
      const int fill = static_cast<int>(width * finished / jobs.size());
      std::fprintf(stderr, "\r[%s%s] %zu/%zu done, %zu failed, ~%.0f s left ", std::string(static_cast<std::size_t>(fill), '#').c_str(),
                   std::string(static_cast<std::size_t>(width - fill), '.').c_str(), finished, jobs.size(), failed, eta);
    }
  };

  while (finished < jobs.size()) {
    // start as many as allowed
    while (running < static_cast<std::size_t>(std::max(1, opt.jobs)) && next < jobs.size()) {
      auto& j = jobs[next];
      fs::create_directories(j.dir);
      const std::string log = (fs::path(j.dir) / "run.log").string();
      const pid_t pid = fork();
      if (pid == 0) {
        // the child: cargotwin run FILE --out DIR --quiet, its output into run.log
        std::FILE* lf = std::fopen(log.c_str(), "w");
        if (lf) {
          dup2(fileno(lf), STDOUT_FILENO);
          dup2(fileno(lf), STDERR_FILENO);
        }
        execl(self.c_str(), self.c_str(), "run", j.file.c_str(), "--out", j.dir.c_str(), "--quiet", static_cast<char*>(nullptr));
        _exit(3);
      }
      j.pid = pid;
      j.start = std::chrono::steady_clock::now();
      by_pid[pid] = next;
      ++running;
      ++next;
    }
    // reap, or kill the ones over their limit
    int status = 0;
    const pid_t p = waitpid(-1, &status, WNOHANG);
    if (p > 0 && by_pid.count(p)) {
      auto& j = jobs[by_pid[p]];
      j.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - j.start).count();
      if (WIFEXITED(status)) {
        j.exit_code = WEXITSTATUS(status);
        if (j.exit_code == 3) j.problem = "internal error (see run.log)";
      } else if (WIFSIGNALED(status)) {
        j.exit_code = 128 + WTERMSIG(status);
        if (j.problem.empty()) j.problem = "crashed: signal " + std::to_string(WTERMSIG(status));
      }
      j.done = true;
      --running;
      ++finished;
      if (j.exit_code != 0) ++failed;
      if (!tty)
        std::fprintf(stderr, "%s %s (%.1f s)%s%s\n", j.exit_code == 0 ? "passed" : "FAILED", j.name.c_str(), j.wall_s,
                     j.problem.empty() ? "" : ": ", j.problem.c_str());
      show();
      continue;
    }
    for (auto& j : jobs)
      if (j.pid > 0 && !j.done && std::chrono::duration<double>(std::chrono::steady_clock::now() - j.start).count() > opt.timeout_s &&
          j.problem.empty()) {
        j.problem = "wall-clock limit of " + std::to_string(static_cast<int>(opt.timeout_s)) + " s exceeded: killed";
        kill(j.pid, SIGKILL);
      }
    show();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (tty) std::fprintf(stderr, "\n");

  // summary and merged junit
  nlohmann::ordered_json sum;
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  sum["total"] = jobs.size();
  sum["passed"] = jobs.size() - failed;
  sum["failed"] = failed;
  sum["jobs"] = opt.jobs;
  sum["wall_time_s"] = std::round(wall * 1000) / 1000;
  sum["runs"] = nlohmann::ordered_json::array();
  std::string suites;
  for (const auto& j : jobs) {
    nlohmann::ordered_json r;
    r["name"] = j.name;
    r["file"] = j.file;
    r["passed"] = j.exit_code == 0;
    r["exit_code"] = j.exit_code;
    r["wall_time_s"] = std::round(j.wall_s * 1000) / 1000;
    if (!j.problem.empty()) r["problem"] = j.problem;
    const auto rep = fs::path(j.dir) / "report.json";
    const auto ju = fs::path(j.dir) / "junit.xml";
    if (j.problem.empty() && fs::exists(rep)) {
      try {
        const auto report = nlohmann::json::parse(read_file(rep.string()));
        r["sim_time_s"] = report.value("sim_time_s", 0.0);
        r["end_reason"] = report.value("end_reason", "");
        r["state_hash"] = report.value("state_hash", "");
        int bad = 0;
        for (const auto& e : report["expectations"]) bad += e.value("passed", false) ? 0 : 1;
        r["failed_expectations"] = bad;
        r["invariant_violations"] = report["invariant_violations"].size();
      } catch (const std::exception& e) {
        r["problem"] = std::string("unreadable report: ") + e.what();
      }
    }
    sum["runs"].push_back(r);
    if (j.problem.empty() && fs::exists(ju)) {
      suites += suites_of(read_file(ju.string()));
    } else {
      const std::string why = j.problem.empty() ? "no junit.xml (exit " + std::to_string(j.exit_code) + ")" : j.problem;
      suites += "  <testsuite name=\"" + xml_escape(j.name) + "\" tests=\"1\" failures=\"1\" errors=\"0\">\n    <testcase classname=\"" +
                xml_escape(j.name) + "\" name=\"run\" time=\"" + std::to_string(j.wall_s) + "\"><failure message=\"" + xml_escape(why) +
                "\"/></testcase>\n  </testsuite>\n";
    }
  }
  const std::string junit = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites>\n" + suites + "</testsuites>\n";
  write_file_atomic((fs::path(opt.out_dir) / "junit.xml").string(), junit);
  if (!opt.junit.empty()) write_file_atomic(opt.junit, junit);
  write_file_atomic((fs::path(opt.out_dir) / "summary.json").string(), sum.dump(2) + "\n");
  std::printf("batch: %zu run, %zu passed, %zu failed in %.1f s (-j%d); %s/summary.json\n", jobs.size(), jobs.size() - failed, failed, wall,
              opt.jobs, opt.out_dir.c_str());
  return failed ? 1 : 0;
}

}  // namespace cargotwin::scenarios
