#include "scenarios/cli.hpp"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <thread>
#include <sstream>

#include "qaksys/command.hpp"
#include "render/renderer.hpp"
#include "scenarios/batch.hpp"
#include "scenarios/media.hpp"
#include "scenarios/runner.hpp"
#include "scenarios/scenario.hpp"
#include "scenarios/sweep.hpp"
#include "scenarios/timeline.hpp"
#include "qakenv/qak_env.hpp"
#include "wire/net.hpp"
#include "wenv/endpoint.hpp"
#include "wenv/hold_env.hpp"

namespace cargotwin::scenarios {

namespace fs = std::filesystem;

namespace {

std::atomic<bool> g_interrupt{false};
void on_signal(int) { g_interrupt.store(true); }

// a scenario from a path, or the default day
ScenarioDef load(const std::string& path) { return path.empty() ? default_scenario() : load_scenario_file(path); }

// the scenario, or nothing after saying on stderr why the input is invalid
std::optional<ScenarioDef> load_or_say(const std::string& path) {
  try {
    return load(path);
  } catch (const hold::InputError& e) {
    std::cerr << "cargotwin: invalid input: " << e.what() << "\n";
    return std::nullopt;
  }
}

// "1280x720" -> width, height; false when it is not WxH with positive numbers
bool parse_size(const std::string& s, int& w, int& h) {
  char x = 0, extra = 0;
  return std::sscanf(s.c_str(), "%d%c%d%c", &w, &x, &h, &extra) == 3 && (x == 'x' || x == 'X') && w > 0 && h > 0;
}

// what the run subcommand's picture options say
struct MediaArgs {
  int fps = 30;
  std::string size = "1280x720";
  std::string camera = "overview";
};

// --- `run --wenv` (docs/WENV.md): the robot driven by a WEnv client instead of the cargo logic ---
struct WenvArgs {
  bool on = false;
  std::string host = "127.0.0.1";
  int ws_port = 8091, http_port = 8090;  // 0 = any free port (printed)
};

// the run stepped at 1x wall time, the WEnv executor in place of the cargo logic, the endpoint's
// sockets on their own threads; ends like any run (duration, Ctrl-C, wall limit)
RunResult run_wenv(const ScenarioDef& sc, RunOptions opt, wenv::Endpoint& ep, const std::shared_ptr<wenv::Link>& link) {
  opt.wheel_controller = [link](const hold::HoldWorld& w) { return wenv::make_hold_executor(link, w); };
  Run run(sc, opt);
  std::printf("cargotwin: %s: WEnv endpoint on %s (Ctrl-C ends the run)\n", sc.name.c_str(), ep.describe().c_str());
  std::fflush(stdout);
  const auto wall0 = std::chrono::steady_clock::now();
  while (run.step()) {
    // simulated time never runs ahead of wall time: a WEnv client's "330 ms" is 330 ms for both
    const auto due = wall0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(run.time()));
    if (std::chrono::steady_clock::now() < due) std::this_thread::sleep_until(due);
  }
  return run.finish();
}
// --- end of `run --wenv` ---

// --- `run --system qak:HOST:PORT` (docs/QAK-WIRE.md §7): an external QAK system under test ---
struct QakArgs {
  std::string listen_host = "127.0.0.1";
  int port_basicrobot = 8020, port_productservice = 8111, port_devices = 8128;  // 0 = any free port (printed)
  std::vector<std::string> sonar_to;
  std::string profile, mqtt;  // --profile FILE, --mqtt HOST:PORT ("" = the scenario's / the profile's)
  std::string handling;  // "" = the scenario's (default auto)
  double speed = 1.0;    // > 1 only for tests whose system's timers tolerate it
};

// the run with the wire's environment; simulated time paced to wall time (x speed) here, by the
// run's owner, and its lag behind the wall clock recorded (report: pacing.max_lag_ms)
RunResult run_qak(const ScenarioDef& sc, RunOptions opt, const qakenv::QakConfig& cfg, double speed) {
  qakenv::QakEnvironment env(cfg);
  for (const auto& [name, port] : env.listening()) std::printf("cargotwin: qak: listening %s %s:%d\n", name.c_str(), cfg.listen_host.c_str(), port);
  std::printf("cargotwin: qak: the test actor connects to %s:%d (actor %s, profile %s), handling %s%s\n", cfg.system.host.c_str(), cfg.system.port,
              cfg.profile.actor.c_str(), cfg.profile.name.c_str(), qakenv::to_string(cfg.handling),
              cfg.mqtt ? (", events over MQTT " + cfg.mqtt->host + ":" + std::to_string(cfg.mqtt->port) + " topic " + cfg.mqtt_topic).c_str() : "");
  std::fflush(stdout);
  opt.system_factory = [&env](const hold::HoldWorld& w) { return env.make_system(w); };
  opt.wheel_controller = [&env](const hold::HoldWorld& w) { return env.make_controller(w); };
  double max_lag = 0, max_lag_t = 0;
  RunResult r;
  {
    Run run(sc, opt);
    const auto wall0 = std::chrono::steady_clock::now();
    while (run.step()) {
      const auto due = wall0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(run.time() / speed));
      const auto now = std::chrono::steady_clock::now();
      if (now < due) std::this_thread::sleep_until(due);
      else if (const double lag = std::chrono::duration<double>(now - due).count(); lag > max_lag) {
        max_lag = lag;
        max_lag_t = run.time();
      }
    }
    r = run.finish();
  }
  for (auto& [t, j] : env.take_events()) r.record.outer_log.emplace_back(t, j.dump());
  r.extra["qak"] = env.summary();
  r.extra["pacing"] = {{"speed", speed}, {"max_lag_ms", std::round(max_lag * 1e4) / 10}, {"max_lag_at_s", std::round(max_lag_t * 1e3) / 1e3}};
  if (max_lag > 0.05)
    r.warnings.push_back("pacing: simulated time fell " + std::to_string(static_cast<int>(max_lag * 1000)) + " ms behind the wall clock (at t=" +
                         std::to_string(max_lag_t) + " s); more than 50 ms: the system under test saw the hold late");
  return r;
}

// the qak configuration from --system qak:HOST:PORT or the scenario's "system", and the options;
// "" when there is none, else the error text
std::string qak_config(const ScenarioDef& sc, const std::string& system, const QakArgs& qa, qakenv::QakConfig& cfg, bool& on) {
  if (std::string e = qakenv::configure(sc.raw, sc.file, {system, qa.profile, qa.mqtt}, cfg, on); !e.empty() || !on) return e;
  std::string why;
  cfg.listen_host = qa.listen_host;
  cfg.port_basicrobot = qa.port_basicrobot;
  cfg.port_productservice = qa.port_productservice;
  cfg.port_devices = qa.port_devices;
  for (const auto& s : qa.sonar_to) {
    const auto hp = qakenv::parse_host_port(s, why);
    if (!hp) return "--sonar-to " + s + ": " + why;
    cfg.sonar_to.push_back(*hp);
  }
  if (!qa.handling.empty()) cfg.handling = qakenv::handling_from(qa.handling).value_or(qakenv::Handling::automatic);
  return "";
}
// --- end of `run --system qak:` ---

int do_run(const std::string& file, const std::string& out_arg, std::optional<std::uint64_t> seed, bool video, bool snapshots,
           const std::string& controller, const std::string& system, bool quiet, const MediaArgs& ma, double wall_limit_s,
           const WenvArgs& wa = {}, const QakArgs& qa = {}) {
  const auto loaded = load_or_say(file);
  if (!loaded) return 2;
  ScenarioDef sc = *loaded;
  // a WEnv client decides when it is over: no idle stop (the robot at HOME with nothing to do)
  if (wa.on) sc.stop_when_idle = false;
  const std::string out = out_arg.empty() ? (fs::path("out") / sc.name).string() : out_arg;
  qakenv::QakConfig qcfg;
  bool qak = false;
  if (const std::string e = qak_config(sc, system, qa, qcfg, qak); !e.empty()) {
    std::cerr << "cargotwin: invalid input: " << e << "\n";
    return 2;
  }
  if (qak && (wa.on || !controller.empty())) {
    std::cerr << "cargotwin: invalid input: a qak system drives the twin's own motion layer; --wenv and --controller do not go with it\n";
    return 2;
  }
  // what the wire cannot show: a trigger on it would silently never fire (refused), an expectation
  // on it is judged blind (a warning, in the report too)
  std::vector<std::string> blind_warnings;
  if (qak) {
    const auto blind = blind_uses(sc, qakenv::bus_ids(qcfg));
    for (const auto& t : blind.triggers)
      std::cerr << "cargotwin: invalid input: " << sc.file << ": " << t << " with a qak system; allowed: \"at\", a message that crosses the wire ("
                << "docs/QAK-WIRE.md §7) or a physical event (container_stored)\n";
    if (!blind.triggers.empty()) return 2;
    for (const auto& e : blind.expectations) {
      blind_warnings.push_back("qak: " + e);
      std::cerr << "cargotwin: warning: " << sc.file << ": " << e << " (a qak system)\n";
    }
  }
  RunOptions opt;
  opt.seed = seed;
  opt.controller_path = controller;
  opt.system_path = qak ? "" : system;
  opt.progress = !quiet;
  opt.interrupt = &g_interrupt;
  opt.wall_limit_s = wall_limit_s;
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  // pictures: video and snapshots when asked for; failure evidence always
  MediaOptions mo;
  mo.out_dir = out;
  mo.video = video;
  mo.snapshots = snapshots;
  mo.fps = ma.fps;
  if (!parse_size(ma.size, mo.width, mo.height)) {
    std::cerr << "cargotwin: invalid input: --size '" << ma.size << "' is not WxH (e.g. 1280x720)\n";
    return 2;
  }
  std::optional<Media> media;
  try {
    mo.camera = render::parse_camera(ma.camera);
    media.emplace(mo);
  } catch (const std::invalid_argument& e) {
    std::cerr << "cargotwin: invalid input: " << e.what() << "\n";
    return 2;
  }
  RunResult r;
  try {
    // a report from an earlier run must not look like this one's if this one is cut short
    fs::remove(fs::path(out) / "report.json");
    media->hook(opt);
    if (wa.on) {
      if (!controller.empty()) {
        std::cerr << "cargotwin: invalid input: --wenv and --controller exclude each other (the WEnv client drives the robot)\n";
        return 2;
      }
      auto link = std::make_shared<wenv::Link>();
      wenv::EndpointOptions eo;
      eo.host = wa.host;
      eo.ws_port = wa.ws_port;
      eo.http_port = wa.http_port;
      wenv::Endpoint ep(link, eo);
      try {
        ep.start();
      } catch (const std::runtime_error& e) {
        std::cerr << "cargotwin: " << e.what() << "\n";
        return 3;
      }
      r = run_wenv(sc, opt, ep, link);
    } else if (qak) {
      try {
        r = run_qak(sc, opt, qcfg, qa.speed);
        r.warnings.insert(r.warnings.end(), blind_warnings.begin(), blind_warnings.end());
      } catch (const wire::NetError& e) {
        std::cerr << "cargotwin: " << e.what() << "\n";
        return 3;
      }
    } else {
      r = run_scenario(sc, opt);
    }
  } catch (const std::runtime_error& e) {
    if (!controller.empty() || !system.empty()) {
      std::cerr << "cargotwin: invalid input: " << e.what() << "\n";
      return 2;
    }
    throw;
  }
  write_outputs(sc, r, out);
  const auto pictures = media->finish(sc, r);
  if (!pictures.empty()) {
    // the report points at the pictures (and at the evidence of a failure)
    r.media = pictures;
    write_file_atomic((fs::path(out) / "report.json").string(), report_json(sc, r));
  }
  for (const auto& w : media->warnings()) std::cerr << "cargotwin: warning: " << w << "\n";
  if (!quiet) {
    std::printf("%s: %s  (%s at t=%.1f s, %.2f s wall, %.0fx real time)\n", sc.name.c_str(), r.passed ? "PASSED" : "FAILED",
                to_string(r.record.end_reason), r.record.sim_time_s, r.wall_time_s, r.record.sim_time_s / std::max(r.wall_time_s, 1e-9));
    for (const auto& e : r.expectations) std::printf("  [%s] %s — %s\n", e.passed ? " ok " : "FAIL", e.text.c_str(), e.detail.c_str());
    for (const auto& v : r.record.violations) std::printf("  [FAIL] invariant at t=%.2f: %s\n", v.t, v.what.c_str());
    if (!r.failure.empty()) std::printf("  [FAIL] %s\n", r.failure.c_str());
    for (const auto& w : r.warnings) std::printf("  warning: %s\n", w.c_str());
    if (media->failure_time() >= 0 && std::find(pictures.begin(), pictures.end(), "evidence/index.txt") != pictures.end())
      std::printf("  evidence of the first failure (t=%.2f s): %s/evidence/\n", media->failure_time(), out.c_str());
    std::printf("  outputs: %s/\n", out.c_str());
  }
  return r.passed ? 0 : 1;
}

int do_snapshot(const std::string& file, double at, const std::string& camera, const std::string& size, const std::string& png,
                std::optional<std::uint64_t> seed) {
  const auto loaded = load_or_say(file);
  if (!loaded) return 2;
  const ScenarioDef& sc = *loaded;
  SnapshotOptions so;
  so.at_s = at;
  so.png = png;
  if (!parse_size(size, so.width, so.height)) {
    std::cerr << "cargotwin: invalid input: --size '" << size << "' is not WxH (e.g. 1280x720)\n";
    return 2;
  }
  RunOptions opt;
  opt.seed = seed;
  SnapshotResult res;
  try {
    so.camera = render::parse_camera(camera);
    res = snapshot(sc, so, opt);
  } catch (const std::invalid_argument& e) {
    std::cerr << "cargotwin: invalid input: " << e.what() << "\n";
    return 2;
  }
  if (!res.note.empty()) std::cerr << "cargotwin: note: " << res.note << "\n";
  if (!res.ok) {
    std::cerr << "cargotwin: snapshot not written: " << res.error << "\n";
    return 3;
  }
  std::printf("%s: t=%.2f s (%s camera) -> %s\n", sc.name.c_str(), res.t, camera.c_str(), png.c_str());
  return 0;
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

int cli_main(int argc, char** argv, const std::vector<ExtraCommand>& extra) {
  CLI::App app{"cargotwin: a physics-backed digital twin of the cargoservice hold"};
  app.require_subcommand(1);
  std::string file, out, controller, system, junit;
  std::optional<std::uint64_t> seed;
  bool video = false, snapshots = false, quiet = false;
  auto* run = app.add_subcommand("run", "run one scenario (without a file: the built-in default day)");
  run->add_option("scenario", file, "scenario file (.json)");
  run->add_option("--out", out, "output folder (default out/<scenario name>/)");
  run->add_option("--seed", seed, "overrides the scenario's seed");
  run->add_flag("--video", video, "write video.mp4");
  run->add_flag("--snapshots", snapshots, "write snapshots/*.png at every message that changes the hold");
  run->add_option("--controller", controller, "a wheel-level plug-in (.so, sim/controller_c.h) instead of the built-in motion layer");
  run->add_option("--system", system, "a cargo-level plug-in (.so, sim/system_c.h), or qak:HOST:PORT (an external QAK system's context, docs/QAK-WIRE.md): the system under test instead of the built-in cargo logic");
  run->add_flag("-q,--quiet", quiet, "no progress and no summary");
  MediaArgs ma;
  run->add_option("--fps", ma.fps, "video frames per simulated second (default 30)");
  run->add_option("--size", ma.size, "picture size WxH for the video, snapshots and evidence (default 1280x720)");
  run->add_option("--camera", ma.camera, "overview | top | follow (default overview)");
  double wall_limit = 0;
  run->add_option("--wall-limit", wall_limit, "wall-clock limit, s: the run ends as failed when it is reached (default: none)")
      ->check(CLI::NonNegativeNumber);
  WenvArgs wa;
  run->add_flag("--wenv", wa.on, "a WEnv client drives the robot (WebSocket and HTTP, docs/WENV.md), in real time");
  run->add_option("--wenv-host", wa.host, "address the WEnv endpoint listens on (default 127.0.0.1)");
  run->add_option("--wenv-ws-port", wa.ws_port, "WEnv WebSocket port (default 8091; 0 = any free port, printed)")->check(CLI::Range(0, 65535));
  run->add_option("--wenv-http-port", wa.http_port, "WEnv HTTP port (default 8090; 0 = any free port, printed)")->check(CLI::Range(0, 65535));

  QakArgs qa;
  run->add_option("--qak-listen", qa.listen_host, "with a qak: system: the address the twin's contexts listen on (default 127.0.0.1)");
  run->add_option("--port-basicrobot", qa.port_basicrobot, "with a qak: system: the basicrobot24 context's port (default 8020; 0 = any free port, printed)")->check(CLI::Range(0, 65535));
  run->add_option("--port-productservice", qa.port_productservice, "with a qak: system: the productservice context's port (default 8111; 0 = any, printed)")->check(CLI::Range(0, 65535));
  run->add_option("--port-devices", qa.port_devices, "with a qak: system: the sonar+LED context's port (default 8128; 0 = any, printed)")->check(CLI::Range(0, 65535));
  run->add_option("--sonar-to", qa.sonar_to, "with a qak: system: one more context HOST:PORT the sonar's events go to (repeatable)");
  run->add_option("--profile", qa.profile, "with a qak: system: the system's profile (docs/PROFILES.md; also names the system's context): its names on the wire");
  run->add_option("--mqtt", qa.mqtt, "with a qak: system: an MQTT broker HOST:PORT: the twin's events go there, the system's are read there (default: the profile's)");
  run->add_option("--handling", qa.handling, "with a qak: system: auto | commanded (default: the scenario's, else auto)")->check(CLI::IsMember({"auto", "commanded"}));
  run->add_option("--speed", qa.speed, "with a qak: system: simulated seconds per wall second (default 1; more only for a system whose timers tolerate it, e.g. tests)")
      ->check(CLI::Range(0.1, 50.0));

  std::string snap_file, snap_png, snap_camera = "overview", snap_size = "1280x720";
  double snap_at = 0;
  auto* snap = app.add_subcommand("snapshot", "run a scenario headless up to a time and render that moment into a PNG");
  snap->add_option("scenario", snap_file, "scenario file (.json; without it: the built-in default day)");
  snap->add_option("--at", snap_at, "simulated time, s")->required();
  snap->add_option("--camera", snap_camera, "overview | top | follow (default overview)");
  snap->add_option("--size", snap_size, "WxH (default 1280x720)");
  snap->add_option("--seed", seed, "overrides the scenario's seed");
  snap->add_option("-o,--output", snap_png, "the PNG to write")->required();

  std::vector<std::string> paths;
  int jobs = 0;
  double timeout = 600;
  auto* batch = app.add_subcommand("batch", "run many scenarios in parallel processes (a folder means every *.json in it)");
  batch->add_option("paths", paths, "scenario files or folders")->required();
  batch->add_option("--out", out, "output folder (default out/batch/)");
  batch->add_option("-j,--jobs", jobs, "parallel runs (default: the number of cores)");
  batch->add_option("--junit", junit, "also write the merged junit.xml here");
  batch->add_option("--timeout", timeout, "wall-clock limit per run, s (default 600)");
  std::string shard;
  batch->add_option("--shard", shard, "run only shard K of N (K/N, 1-based): file i of the sorted list goes to shard i % N + 1");

  // sweep: seeded variants of one scenario; merge: shard outputs into one summary and junit
  std::string sweep_file;
  int sweep_runs = 10;
  std::vector<std::string> vary;
  std::optional<std::uint64_t> base_seed;
  auto* sweep = app.add_subcommand("sweep", "run N seeded, randomized variants of one scenario in parallel; pass rate and worst cases");
  sweep->add_option("scenario", sweep_file, "scenario file (.json)")->required();
  sweep->add_option("--runs", sweep_runs, "number of variants (default 10); variant i has seed base + i");
  sweep->add_option("--vary", vary, "PATH=LO:HI: the value at JSON pointer PATH drawn uniformly in [LO, HI] per variant (repeatable)");
  sweep->add_option("--seed", base_seed, "base seed (default: the scenario's seed)");
  sweep->add_option("-j,--jobs", jobs, "parallel runs (default: the number of cores)");
  sweep->add_option("--out", out, "output folder (default out/sweep/<scenario name>/)");
  sweep->add_option("--timeout", timeout, "wall-clock limit per run, s (default 600)");
  bool sweep_fork = false, sweep_no_fork = false, same_seed = false;
  sweep->add_flag("--fork", sweep_fork, "run the base once and fork each variant off it where their pasts part (default when every variant can)");
  sweep->add_flag("--no-fork", sweep_no_fork, "run every variant from scratch")->excludes("--fork");
  sweep->add_flag("--same-seed", same_seed, "every variant keeps the base seed (the values are still drawn with seed base + i)");
  std::vector<std::string> merge_dirs;
  auto* merge = app.add_subcommand("merge", "join batch shard outputs (summary.json, junit.xml) into one");
  merge->add_option("dirs", merge_dirs, "the shards' --out folders")->required();
  merge->add_option("--out", out, "output folder (default out/merged/)");
  merge->add_option("--junit", junit, "also write the merged junit.xml here");

  std::vector<std::string> vpaths;
  auto* validate = app.add_subcommand("validate", "check scenario files without running them");
  validate->add_option("paths", vpaths, "scenario files or folders")->required();

  // the reference external system (qaksys/): the built-in cargo logic as a QAK context of its own
  qaksys::Command qak_system;
  auto* qak = qak_system.add(app);

  // subcommands of the folders above this one (serve)
  std::vector<CLI::App*> extra_apps;
  for (const auto& e : extra) extra_apps.push_back(e.add(app));

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  try {
    if (run->parsed()) return do_run(file, out, seed, video, snapshots, controller, system, quiet, ma, wall_limit, wa, qa);
    if (snap->parsed()) return do_snapshot(snap_file, snap_at, snap_camera, snap_size, snap_png, seed);
    if (validate->parsed()) return do_validate(vpaths);
    if (qak->parsed()) return qak_system.run();
    for (std::size_t i = 0; i < extra.size(); ++i)
      if (extra_apps[i]->parsed()) return extra[i].run();
    if (batch->parsed()) {
      BatchOptions bo;
      bo.paths = paths;
      bo.out_dir = out.empty() ? "out/batch" : out;
      bo.jobs = jobs > 0 ? jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
      bo.junit = junit;
      bo.timeout_s = timeout;
      bo.self = "/proc/self/exe";
      if (!shard.empty()) {
        try {
          std::tie(bo.shard_k, bo.shard_n) = parse_shard(shard);
        } catch (const std::invalid_argument& e) {
          std::cerr << "cargotwin: invalid input: " << e.what() << "\n";
          return 2;
        }
      }
      return run_batch(bo);
    }
    if (sweep->parsed()) {
      SweepOptions so;
      so.scenario = sweep_file;
      so.runs = sweep_runs;
      try {
        for (const auto& v : vary) so.vary.push_back(parse_vary(v));
      } catch (const std::invalid_argument& e) {
        std::cerr << "cargotwin: invalid input: " << e.what() << "\n";
        return 2;
      }
      so.base_seed = base_seed;
      so.jobs = jobs > 0 ? jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
      so.out_dir = out;
      so.timeout_s = timeout;
      so.self = "/proc/self/exe";
      so.fork = sweep_fork ? SweepOptions::Fork::on : sweep_no_fork ? SweepOptions::Fork::off : SweepOptions::Fork::automatic;
      so.same_seed = same_seed;
      return run_sweep(so);
    }
    if (merge->parsed()) {
      MergeOptions mo;
      mo.dirs = merge_dirs;
      if (!out.empty()) mo.out_dir = out;
      mo.junit = junit;
      return run_merge(mo);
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
