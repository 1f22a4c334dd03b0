#include "scenarios/batch.hpp"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <stdexcept>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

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

struct Job : BatchRunResult {
  pid_t pid = -1;
  std::chrono::steady_clock::time_point start;
  bool done = false;
};

std::string read_file(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// SIGINT or SIGTERM while a batch runs: set by the handler, acted on by the loop
std::atomic<bool> g_batch_interrupt{false};
extern "C" void on_batch_signal(int) { g_batch_interrupt.store(true); }

// the <testsuite> elements of a junit file
std::string suites_of(const std::string& xml) {
  const auto a = xml.find("<testsuite ");
  const auto b = xml.rfind("</testsuite>");
  if (a == std::string::npos || b == std::string::npos) return "";
  return "  " + xml.substr(a, b + 12 - a) + "\n";
}

}  // namespace

std::size_t write_batch_summary(const BatchOptions& opt, const std::vector<BatchRunResult>& runs, double wall, bool interrupted,
                                std::size_t files_total) {
  std::size_t failed = 0;
  for (const auto& j : runs) failed += j.exit_code != 0 ? 1 : 0;
  // summary and merged junit
  nlohmann::ordered_json sum;
  sum["total"] = runs.size();
  sum["passed"] = runs.size() - failed;
  sum["failed"] = failed;
  sum["jobs"] = opt.jobs;
  if (interrupted) sum["interrupted"] = true;
  if (opt.shard_n > 0) sum["shard"] = {{"k", opt.shard_k}, {"n", opt.shard_n}, {"files", files_total}};
  sum["wall_time_s"] = std::round(wall * 1000) / 1000;
  sum["runs"] = nlohmann::ordered_json::array();
  std::string suites;
  for (const auto& j : runs) {
    nlohmann::ordered_json r;
    r["index"] = j.index;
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
  return failed;
}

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
      j.index = jobs.size() + static_cast<std::size_t>(invalid);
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
  // this machine's shard: file i goes to shard i % N + 1
  const std::size_t files_total = jobs.size();
  if (opt.shard_n > 0) {
    std::vector<Job> mine;
    for (const auto& j : jobs)
      if (static_cast<int>(j.index % static_cast<std::size_t>(opt.shard_n)) + 1 == opt.shard_k) mine.push_back(j);
    jobs = std::move(mine);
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

  // a child's exit wakes the loop at once (SIGCHLD, blocked and taken with sigtimedwait) instead
  // of at the next poll: 42 short runs lost ~10 ms each to a 20 ms poll; the 20 ms timeout remains
  // for the wall-clock limits. The children get the mask the batch started with.
  sigset_t chld, old_mask;
  sigemptyset(&chld);
  sigaddset(&chld, SIGCHLD);
  pthread_sigmask(SIG_BLOCK, &chld, &old_mask);
  // SIGINT / SIGTERM: the running scenarios are told (each ends with its report marked
  // interrupted), none is started any more, and the batch waits for them and writes its summary
  g_batch_interrupt.store(false);
  struct sigaction sa {}, old_int {}, old_term {};
  sa.sa_handler = on_batch_signal;
  sigaction(SIGINT, &sa, &old_int);
  sigaction(SIGTERM, &sa, &old_term);
  bool interrupted = false;
  while (true) {
    if (!interrupted && g_batch_interrupt.load()) {
      interrupted = true;
      for (const auto& j : jobs)
        if (j.pid > 0 && !j.done) kill(j.pid, SIGINT);
      for (; next < jobs.size(); ++next) {
        jobs[next].problem = "not run: the batch was interrupted";
        ++finished;
        ++failed;
      }
    }
    if (finished >= jobs.size()) break;
    // start as many as allowed
    while (running < static_cast<std::size_t>(std::max(1, opt.jobs)) && next < jobs.size() && !g_batch_interrupt.load()) {
      auto& j = jobs[next];
      fs::create_directories(j.dir);
      const std::string log = (fs::path(j.dir) / "run.log").string();
      const pid_t pid = fork();
      if (pid == 0) {
        // the child: cargotwin run FILE --out DIR --quiet, its output into run.log
        pthread_sigmask(SIG_SETMASK, &old_mask, nullptr);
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
    const timespec poll{0, 20'000'000};
    sigtimedwait(&chld, nullptr, &poll);  // a child ended, or 20 ms passed, or another signal came
  }
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);
  pthread_sigmask(SIG_SETMASK, &old_mask, nullptr);
  if (tty) std::fprintf(stderr, "\n");

  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  write_batch_summary(opt, std::vector<BatchRunResult>(jobs.begin(), jobs.end()), wall, interrupted, files_total);
  const std::string shard = opt.shard_n > 0 ? " (shard " + std::to_string(opt.shard_k) + "/" + std::to_string(opt.shard_n) + " of " +
                                                  std::to_string(files_total) + " files)"
                                            : "";
  std::printf("batch: %s%zu run%s, %zu passed, %zu failed in %.1f s (-j%d); %s/summary.json\n", interrupted ? "interrupted: " : "",
              jobs.size(), shard.c_str(), jobs.size() - failed, failed, wall, opt.jobs, opt.out_dir.c_str());
  return failed || interrupted ? 1 : 0;
}

std::pair<int, int> parse_shard(const std::string& text) {
  const auto slash = text.find('/');
  int k = 0, n = 0;
  try {
    if (slash == std::string::npos) throw std::invalid_argument("");
    std::size_t used = 0;
    k = std::stoi(text.substr(0, slash), &used);
    if (used != slash) throw std::invalid_argument("");
    n = std::stoi(text.substr(slash + 1), &used);
    if (used != text.size() - slash - 1) throw std::invalid_argument("");
  } catch (const std::exception&) {
    throw std::invalid_argument("--shard " + text + ": expected K/N with integers, e.g. 2/4");
  }
  if (n < 1 || k < 1 || k > n) throw std::invalid_argument("--shard " + text + ": expected 1 <= K <= N, e.g. 2/4");
  return {k, n};
}

namespace {

// the value of attribute `name` in the first tag of `xml` ("" when absent)
std::string attribute(const std::string& tag, const std::string& name) {
  const std::string key = " " + name + "=\"";
  const auto a = tag.find(key);
  if (a == std::string::npos) return "";
  const auto b = tag.find('"', a + key.size());
  return b == std::string::npos ? "" : tag.substr(a + key.size(), b - a - key.size());
}

// every <testsuite ...>...</testsuite> element of a junit file, in order
std::vector<std::string> suite_elements(const std::string& xml) {
  std::vector<std::string> out;
  for (std::size_t at = xml.find("<testsuite "); at != std::string::npos; at = xml.find("<testsuite ", at)) {
    const auto end = xml.find("</testsuite>", at);
    if (end == std::string::npos) break;
    out.push_back(xml.substr(at, end + 12 - at));
    at = end + 12;
  }
  return out;
}

// the XML-escaped form of a name, as it appears in an attribute
std::string unescape(std::string s) {
  const std::pair<const char*, const char*> ents[] = {{"&lt;", "<"}, {"&gt;", ">"}, {"&quot;", "\""}, {"&apos;", "'"}, {"&amp;", "&"}};
  for (const auto& [e, c] : ents)
    for (std::size_t p = s.find(e); p != std::string::npos; p = s.find(e, p + 1)) s.replace(p, std::strlen(e), c);
  return s;
}

}  // namespace

int run_merge(const MergeOptions& opt) {
  auto refuse = [](const std::string& why) {
    std::fprintf(stderr, "cargotwin merge: %s; nothing was written\n", why.c_str());
    return 2;
  };
  if (opt.dirs.empty()) return refuse("no folders given");
  struct Part {
    std::string dir;
    nlohmann::ordered_json sum;
    std::vector<std::string> suites;
  };
  std::vector<Part> parts;
  for (const auto& d : opt.dirs) {
    const auto sp = fs::path(d) / "summary.json", jp = fs::path(d) / "junit.xml";
    if (!fs::exists(sp)) return refuse(sp.string() + " does not exist (is " + d + " a batch output folder?)");
    Part p;
    p.dir = d;
    try {
      p.sum = nlohmann::ordered_json::parse(read_file(sp.string()));
    } catch (const std::exception& e) {
      return refuse(sp.string() + " is not JSON: " + e.what());
    }
    if (!p.sum.contains("runs") || !p.sum["runs"].is_array()) return refuse(sp.string() + " has no runs list");
    if (fs::exists(jp)) p.suites = suite_elements(read_file(jp.string()));
    parts.push_back(std::move(p));
  }
  // shards: the same N and file count, every K once
  const bool sharded = parts.front().sum.contains("shard");
  int n = 0;
  std::size_t files = 0;
  if (sharded) {
    n = parts.front().sum["shard"].value("n", 0);
    files = parts.front().sum["shard"].value("files", std::size_t{0});
    std::set<int> ks;
    for (const auto& p : parts) {
      if (!p.sum.contains("shard")) return refuse(p.dir + " is not a shard output (no \"shard\" in its summary.json)");
      const auto& sh = p.sum["shard"];
      if (sh.value("n", 0) != n || sh.value("files", std::size_t{0}) != files)
        return refuse(p.dir + " is shard " + std::to_string(sh.value("k", 0)) + "/" + std::to_string(sh.value("n", 0)) + " of " +
                      std::to_string(sh.value("files", 0)) + " files, the first folder's is of N=" + std::to_string(n) + " and " +
                      std::to_string(files) + " files");
      if (!ks.insert(sh.value("k", 0)).second) return refuse("shard " + std::to_string(sh.value("k", 0)) + "/" + std::to_string(n) + " given twice");
    }
    for (int k = 1; k <= n; ++k)
      if (!ks.count(k)) return refuse("shard " + std::to_string(k) + "/" + std::to_string(n) + " is missing");
  }
  // the runs, in the whole list's order; each index exactly once
  std::vector<nlohmann::ordered_json> runs;
  std::map<std::string, std::size_t> index_of_name;
  std::set<std::size_t> seen;
  std::size_t passed = 0, failed = 0;
  int jobs = 0;
  double wall = 0;
  nlohmann::ordered_json from = nlohmann::ordered_json::array();
  bool interrupted = false;  // a part whose batch was interrupted makes the whole one so
  for (const auto& p : parts) {
    jobs += p.sum.value("jobs", 0);
    wall = std::max(wall, p.sum.value("wall_time_s", 0.0));
    nlohmann::ordered_json f{{"dir", p.dir}, {"runs", p.sum["runs"].size()}, {"wall_time_s", p.sum.value("wall_time_s", 0.0)}};
    if (sharded) f["shard"] = p.sum["shard"];
    if (p.sum.value("interrupted", false)) {
      f["interrupted"] = true;
      interrupted = true;
    }
    from.push_back(f);
    for (auto r : p.sum["runs"]) {
      // batches without indices (older outputs): in the order given
      if (!r.contains("index")) r["index"] = runs.size();
      const auto i = r["index"].get<std::size_t>();
      if (!seen.insert(i).second) return refuse("run index " + std::to_string(i) + " (" + r.value("name", "") + ") appears twice");
      index_of_name[r.value("name", "")] = i;
      (r.value("passed", false) ? passed : failed)++;
      runs.push_back(r);
    }
  }
  if (sharded && runs.size() != files)
    return refuse(std::to_string(runs.size()) + " runs in the shards, but their file list has " + std::to_string(files));
  std::sort(runs.begin(), runs.end(), [](const auto& a, const auto& b) { return a["index"].template get<std::size_t>() < b["index"].template get<std::size_t>(); });

  nlohmann::ordered_json sum;
  sum["total"] = runs.size();
  sum["passed"] = passed;
  sum["failed"] = failed;
  sum["jobs"] = jobs;
  if (interrupted) sum["interrupted"] = true;
  sum["wall_time_s"] = wall;  // the shards ran side by side: the slowest one's
  sum["runs"] = runs;
  sum["merged"] = {{"shards", sharded ? n : static_cast<int>(parts.size())}, {"from", from}};

  // the test suites, in the runs' order (a suite is named after its run)
  std::vector<std::pair<std::size_t, std::string>> suites;
  std::size_t unknown = runs.size();
  for (const auto& p : parts)
    for (const auto& el : p.suites) {
      const auto it = index_of_name.find(unescape(attribute(el.substr(0, el.find('>')), "name")));
      suites.emplace_back(it != index_of_name.end() ? it->second : unknown++, el);
    }
  std::stable_sort(suites.begin(), suites.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::string junit = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites>\n";
  for (const auto& [i, el] : suites) junit += "  " + el + "\n";
  junit += "</testsuites>\n";

  fs::create_directories(opt.out_dir);
  write_file_atomic((fs::path(opt.out_dir) / "junit.xml").string(), junit);
  if (!opt.junit.empty()) write_file_atomic(opt.junit, junit);
  write_file_atomic((fs::path(opt.out_dir) / "summary.json").string(), sum.dump(2) + "\n");
  std::printf("merge: %zu part(s), %zu run, %zu passed, %zu failed; %s/summary.json\n", parts.size(), runs.size(), passed, failed,
              opt.out_dir.c_str());
  return failed ? 1 : 0;
}

}  // namespace cargotwin::scenarios
