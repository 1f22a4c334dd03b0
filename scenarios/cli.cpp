#include "scenarios/cli.hpp"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <thread>
#include <sstream>

#include "scenarios/batch.hpp"
#include "scenarios/runner.hpp"
#include "scenarios/scenario.hpp"

namespace cargotwin::scenarios {

namespace fs = std::filesystem;

namespace {

std::atomic<bool> g_interrupt{false};
void on_signal(int) { g_interrupt.store(true); }

// a scenario from a path, or the default day
ScenarioDef load(const std::string& path) { return path.empty() ? default_scenario() : load_scenario_file(path); }

int do_run(const std::string& file, const std::string& out_arg, std::optional<std::uint64_t> seed, bool video, bool snapshots,
           const std::string& controller, bool quiet) {
  ScenarioDef sc;
  try {
    sc = load(file);
  } catch (const hold::InputError& e) {
    std::cerr << "cargotwin: invalid input: " << e.what() << "\n";
    return 2;
  }
  const std::string out = out_arg.empty() ? (fs::path("out") / sc.name).string() : out_arg;
  RunOptions opt;
  opt.seed = seed;
  opt.controller_path = controller;
  opt.progress = !quiet;
  opt.interrupt = &g_interrupt;
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  (void)video;
  (void)snapshots;
  RunResult r;
  try {
    // a report from an earlier run must not look like this one's if this one is cut short
    fs::remove(fs::path(out) / "report.json");
    r = run_scenario(sc, opt);
  } catch (const std::runtime_error& e) {
    if (!controller.empty()) {
      std::cerr << "cargotwin: invalid input: " << e.what() << "\n";
      return 2;
    }
    throw;
  }
  write_outputs(sc, r, out);
  if (!quiet) {
    std::printf("%s: %s  (%s at t=%.1f s, %.2f s wall, %.0fx real time)\n", sc.name.c_str(), r.passed ? "PASSED" : "FAILED",
                r.record.end_reason.c_str(), r.record.sim_time_s, r.wall_time_s, r.record.sim_time_s / std::max(r.wall_time_s, 1e-9));
    for (const auto& e : r.expectations) std::printf("  [%s] %s — %s\n", e.passed ? " ok " : "FAIL", e.text.c_str(), e.detail.c_str());
    for (const auto& v : r.record.violations) std::printf("  [FAIL] invariant at t=%.2f: %s\n", v.t, v.what.c_str());
    if (!r.failure.empty()) std::printf("  [FAIL] %s\n", r.failure.c_str());
    for (const auto& w : r.warnings) std::printf("  warning: %s\n", w.c_str());
    std::printf("  outputs: %s/\n", out.c_str());
  }
  return r.passed ? 0 : 1;
}

int do_validate(const std::vector<std::string>& paths) {
  int bad = 0, good = 0;
  for (const auto& f : expand_paths(paths)) {
    try {
      const auto sc = load_scenario_file(f);
      std::printf("ok       %s (%s: %zu actions, %zu expectations)\n", f.c_str(), sc.name.c_str(), sc.timeline.size(), sc.expect.size());
      ++good;
    } catch (const hold::InputError& e) {
      std::fprintf(stderr, "invalid  %s\n", e.what());
      ++bad;
    }
  }
  if (good + bad == 0) {
    std::fprintf(stderr, "cargotwin validate: no scenario files found\n");
    return 2;
  }
  return bad ? 2 : 0;
}

}  // namespace

int cli_main(int argc, char** argv) {
  CLI::App app{"cargotwin: a physics-backed digital twin of the cargoservice hold"};
  app.require_subcommand(1);
  std::string file, out, controller, junit;
  std::optional<std::uint64_t> seed;
  bool video = false, snapshots = false, quiet = false;
  auto* run = app.add_subcommand("run", "run one scenario (without a file: the built-in default day)");
  run->add_option("scenario", file, "scenario file (.json)");
  run->add_option("--out", out, "output folder (default out/<scenario name>/)");
  run->add_option("--seed", seed, "overrides the scenario's seed");
  run->add_flag("--video", video, "write video.mp4");
  run->add_flag("--snapshots", snapshots, "write snapshots/*.png at every message that changes the hold");
  run->add_option("--controller", controller, "a controller shared library (.so) instead of the built-in cargo logic");
  run->add_flag("-q,--quiet", quiet, "no progress and no summary");

  std::vector<std::string> paths;
  int jobs = 0;
  double timeout = 600;
  auto* batch = app.add_subcommand("batch", "run many scenarios in parallel processes (a folder means every *.json in it)");
  batch->add_option("paths", paths, "scenario files or folders")->required();
  batch->add_option("--out", out, "output folder (default out/batch/)");
  batch->add_option("-j,--jobs", jobs, "parallel runs (default: the number of cores)");
  batch->add_option("--junit", junit, "also write the merged junit.xml here");
  batch->add_option("--timeout", timeout, "wall-clock limit per run, s (default 600)");

  std::vector<std::string> vpaths;
  auto* validate = app.add_subcommand("validate", "check scenario files without running them");
  validate->add_option("paths", vpaths, "scenario files or folders")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  try {
    if (run->parsed()) return do_run(file, out, seed, video, snapshots, controller, quiet);
    if (validate->parsed()) return do_validate(vpaths);
    if (batch->parsed()) {
      BatchOptions bo;
      bo.paths = paths;
      bo.out_dir = out.empty() ? "out/batch" : out;
      bo.jobs = jobs > 0 ? jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
      bo.junit = junit;
      bo.timeout_s = timeout;
      bo.self = "/proc/self/exe";
      return run_batch(bo);
    }
  } catch (const hold::InputError& e) {
    std::cerr << "cargotwin: invalid input: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "cargotwin: internal error: " << e.what() << "\n";
    return 3;
  }
  return 3;
}

}  // namespace cargotwin::scenarios
