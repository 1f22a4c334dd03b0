// The guard rails of `cargotwin run`, for real: the binary is started as a child process and
// stopped by a signal (SIGINT, SIGTERM, a terminal's Ctrl-C to the whole process group while a
// video is being encoded), by its wall-clock limit, or by a controller that drives the physics
// into NaN. Each time the run must end cleanly: a complete report that says why, and no file left
// half-written (no *.tmp, no *.part.mp4). And libOSMesa: loaded only by a run that draws, and a
// run without it still completes.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cli_fixtures.hpp"

namespace fs = std::filesystem;
using namespace cargotwin::scenarios::testing;
using nlohmann::json;

namespace {

// a long, uneventful day: it would run for minutes if nothing stopped it (unless, with
// stop_when_idle, it goes idle)
fs::path long_scenario(const fs::path& dir, bool stop_when_idle = false) {
  const fs::path p = dir / "long.json";
  std::ofstream(p) << R"({ "name": "long", "duration_s": 5000, "stop_when_idle": )" << (stop_when_idle ? "true" : "false") << R"(,
    "products": [ { "productId": 5, "name": "p5", "weight": 50 } ],
    "timeline": [ { "id": "r1", "at": 1.0, "do": "request_load", "pid": 5 },
                  { "at": 2.0, "do": "deliver_container", "pid": 5 } ] })";
  return p;
}

// starts the binary with stdout/stderr to files; in a process group of its own when own_group
pid_t start(const std::vector<std::string>& args, const fs::path& err, bool own_group) {
  const pid_t pid = fork();
  if (pid == 0) {
    if (own_group) setpgid(0, 0);
    std::freopen("/dev/null", "w", stdout);
    std::freopen(err.c_str(), "w", stderr);
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(bin.c_str()));
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(bin.c_str(), argv.data());
    _exit(127);
  }
  if (own_group) setpgid(pid, pid);  // either side may win the race; both set the same group
  return pid;
}

// waits until the run's progress line appears on stderr (the run loop is going: the signal
// handlers are in place); false after timeout_s
bool wait_running(const fs::path& err, double timeout_s) {
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < timeout_s) {
    if (slurp(err).find("real time") != std::string::npos) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return false;
}

// exit status of the child (-signal when a signal killed it), waiting at most timeout_s
int finish(pid_t pid, double timeout_s) {
  const auto t0 = std::chrono::steady_clock::now();
  int status = 0;
  while (waitpid(pid, &status, WNOHANG) == 0) {
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > timeout_s) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      return -1000;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
}

// every file of dir, recursively, whose name says it was never finished
std::vector<std::string> half_written(const fs::path& dir) {
  std::vector<std::string> v;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (n.ends_with(".tmp") || n.ends_with(".part.mp4")) v.push_back(n);
  }
  return v;
}

// the report of an interrupted run: complete, marked interrupted, events readable line by line
void check_interrupted(const fs::path& out) {
  REQUIRE(fs::exists(out / "report.json"));
  const json r = json::parse(slurp(out / "report.json"));
  CHECK(r.at("interrupted") == true);
  CHECK(r.at("end_reason") == "interrupted");
  CHECK(r.at("passed") == false);
  CHECK(r.at("sim_time_s").get<double>() < 5000);
  // every event line whole (how many depends on how far the run got)
  REQUIRE(fs::exists(out / "events.jsonl"));
  std::istringstream ev(slurp(out / "events.jsonl"));
  for (std::string line; std::getline(ev, line);) CHECK_NOTHROW(json::parse(line));
  CHECK(half_written(out).empty());
}

}  // namespace

TEST_CASE("SIGINT and SIGTERM end a run cleanly with a report marked interrupted", "[cli][signals][physics]") {
  for (const int sig : {SIGINT, SIGTERM}) {
    DYNAMIC_SECTION("signal " << sig) {
      const fs::path dir = scratch("cli/signal-" + std::to_string(sig));
      const fs::path out = dir / "out", err = dir / "stderr.txt";
      const pid_t pid = start({"run", long_scenario(dir).string(), "--out", out.string()}, err, false);
      REQUIRE(wait_running(err, 120));
      std::this_thread::sleep_for(std::chrono::milliseconds(500));  // some simulated time
      kill(pid, sig);
      const int rc = finish(pid, 120);
      INFO(slurp(err));
      CHECK(rc == 1);  // the run did not pass: it was cut short
      check_interrupted(out);
    }
  }
}

TEST_CASE("SIGINT or SIGTERM to batch: the running scenarios end with their reports, no more start, the summary says so",
          "[cli][signals][physics]") {
  for (const int sig : {SIGINT, SIGTERM}) {
    DYNAMIC_SECTION("signal " << sig) {
      const fs::path dir = scratch("cli/batch-signal-" + std::to_string(sig));
      const fs::path in = dir / "in", out = dir / "out", err = dir / "stderr.txt";
      fs::create_directories(in);
      // three long days, a, b and c; -j2 starts a and b
      const std::string day = slurp(long_scenario(dir));
      for (const std::string n : {"a", "b", "c"}) {
        std::string text = day;
        text.replace(text.find("\"long\""), 6, "\"long-" + n + "\"");
        std::ofstream(in / ("long-" + n + ".json")) << text;
      }
      const auto t0 = std::chrono::steady_clock::now();
      const pid_t pid = start({"batch", in.string(), "-j2", "--out", out.string()}, err, false);
      // both runs started (their logs exist), then time for them to be well into their loops
      for (int i = 0; i < 600 && !(fs::exists(out / "long-a" / "run.log") && fs::exists(out / "long-b" / "run.log")); ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      std::this_thread::sleep_for(std::chrono::seconds(3));
      kill(pid, sig);
      const int rc = finish(pid, 120);
      INFO(slurp(err));
      CHECK(rc == 1);
      CHECK(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < 100);  // not the hours of three 5000 s days
      const json sum = json::parse(slurp(out / "summary.json"));
      CHECK(sum.at("interrupted") == true);
      CHECK(sum.at("total") == 3);
      CHECK(sum.at("passed") == 0);
      REQUIRE(sum.at("runs").size() == 3);
      // the two that ran were told and ended cleanly (the batch waited for their reports)
      for (int i : {0, 1}) {
        CHECK_FALSE(sum["runs"][i].contains("problem"));
        CHECK(sum["runs"][i].at("end_reason") == "interrupted");
      }
      check_interrupted(out / "long-a");
      check_interrupted(out / "long-b");
      CHECK(sum["runs"][2].at("problem") == "not run: the batch was interrupted");
      CHECK_FALSE(fs::exists(out / "long-c" / "report.json"));
      CHECK(slurp(out / "junit.xml").find("not run: the batch was interrupted") != std::string::npos);
      // merged with others (here alone), the interrupted batch keeps the mark
      CHECK(sh_quiet(bin + " merge " + out.string() + " --out " + (dir / "merged").string()) == 1);
      const json merged = json::parse(slurp(dir / "merged" / "summary.json"));
      CHECK(merged.at("interrupted") == true);
      CHECK(merged.at("merged").at("from").at(0).at("interrupted") == true);
    }
  }
}

TEST_CASE("Ctrl-C to the whole process group during a video: the report and the video are complete", "[cli][signals][render]") {
  const fs::path dir = scratch("cli/ctrl-c-video");
  const fs::path out = dir / "out", err = dir / "stderr.txt";
  const pid_t pid = start({"run", long_scenario(dir).string(), "--out", out.string(), "--video", "--size", "160x90", "--fps", "5"},
                          err, true);
  REQUIRE(wait_running(err, 120));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // a few frames into the pipe
  kill(-pid, SIGINT);  // as a terminal does: every process of the foreground group, ffmpeg too
  const int rc = finish(pid, 120);
  INFO(slurp(err));
  CHECK(rc == 1);
  check_interrupted(out);
  // the encoder was not killed with the run: the video of what ran is there, under its final name
  REQUIRE(fs::exists(out / "video.mp4"));
  CHECK(fs::file_size(out / "video.mp4") > 0);
}

TEST_CASE("the wall-clock limit of a run ends it as failed, with the reason", "[cli][physics]") {
  const fs::path dir = scratch("cli/wall-limit");
  const fs::path out = dir / "out", err = dir / "stderr.txt";
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = start({"run", long_scenario(dir).string(), "--out", out.string(), "--quiet", "--wall-limit", "2"}, err, false);
  const int rc = finish(pid, 120);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  INFO(slurp(err));
  CHECK(rc == 1);
  CHECK(wall < 60);  // far less than the 5000 s scenario would take
  const json r = json::parse(slurp(out / "report.json"));
  CHECK(r.at("end_reason") == "wall_limit");
  CHECK(r.at("failure").get<std::string>().find("wall-clock limit") != std::string::npos);
  CHECK(r.at("sim_time_s").get<double>() < 5000);
  CHECK(half_written(out).empty());
}

TEST_CASE("a controller that commands NaN wheel speeds: refused at the boundary, the run fails with the reason, no hang, no crash", "[cli][physics][plugin]") {
  const fs::path dir = scratch("cli/nan");
  const fs::path out = dir / "out", err = dir / "stderr.txt";
  const std::string so = std::string(CARGOTWIN_BINARY_DIR) + "/libtest_nan_controller.so";
  const pid_t pid = start({"run", long_scenario(dir, true).string(), "--out", out.string(), "--quiet", "--controller", so}, err, false);
  const int rc = finish(pid, 120);
  INFO(slurp(err));
  CHECK(rc == 1);
  const json r = json::parse(slurp(out / "report.json"));
  CHECK(r.at("passed") == false);
  CHECK(r.at("end_reason") == "failed");
  // named at the boundary, before Bullet saw it: the field, the value, the limit
  const std::string why = r.at("failure").get<std::string>();
  CHECK(why.find("wheel_left_rad_s = nan") != std::string::npos);
  CHECK(why.find("allowed: a finite number within +-12") != std::string::npos);
  CHECK(r.at("sim_time_s").get<double>() < 1.1);  // at the first NaN (t = 1 s)
}

// libOSMesa (and with it Mesa's libLLVM) is loaded only by a run that draws: what the dynamic
// loader says it opened (LD_DEBUG=files, glibc) for `--help`, a run without pictures and one with
// snapshots
TEST_CASE("only a run that draws loads libOSMesa", "[cli][render]") {
  const fs::path dir = scratch("cli/lazy-gl");
  auto loader_log = [&](const std::string& name, const std::string& args) {
    const fs::path log = dir / (name + ".txt");
    const int rc = exit_status("LD_DEBUG=files " + bin + " " + args + " > /dev/null 2> " + log.string());
    INFO(name << ": " << slurp(log));
    CHECK(rc == 0);
    const std::string s = slurp(log);
    CHECK(s.find("file=libc.so.6") != std::string::npos);  // the loader did report
    return s;
  };
  for (const std::string& s : {loader_log("help", "--help"), loader_log("headless", "run --quiet --out " + (dir / "headless").string())}) {
    CHECK(s.find("libOSMesa") == std::string::npos);
    CHECK(s.find("libLLVM") == std::string::npos);
  }
  const std::string drawn =
      loader_log("snapshots", "run --quiet --snapshots --size 160x90 --out " + (dir / "snapshots").string());
  if (drawn.find("the renderer is not available") != std::string::npos) {
    WARN("no OSMesa renderer here: " << drawn.substr(drawn.find("the renderer is not available")));
    return;
  }
  CHECK(drawn.find("file=libOSMesa.so.8") != std::string::npos);
  CHECK(drawn.find("file=libLLVM") != std::string::npos);
}

// a libOSMesa that cannot be loaded ($CARGOTWIN_OSMESA_LIB: a library that is not there, one that
// is not OSMesa): the run still completes, saying why there are no pictures
TEST_CASE("without a loadable libOSMesa a run completes and says why it has no pictures", "[cli][render]") {
  const fs::path dir = scratch("cli/no-osmesa");
  const std::pair<std::string, std::string> cases[] = {
      {"libcargotwin-no-such-osmesa.so.8", "(OpenGL: cannot load libcargotwin-no-such-osmesa.so.8: "},
      {"libm.so.6", "(OpenGL: libm.so.6 has no OSMesaCreateContextAttribs: "}};
  for (const auto& [lib, says] : cases) {
    const fs::path out = dir / lib, err = dir / (lib + ".stderr.txt");
    const int rc = exit_status("CARGOTWIN_OSMESA_LIB=" + lib + " " + bin + " run --quiet --snapshots --size 160x90 --out " +
                               out.string() + " > /dev/null 2> " + err.string());
    const std::string e = slurp(err);
    INFO(lib << ": " << e);
    if (e.find("CARGOTWIN_WITH_RENDER=OFF") != std::string::npos) {
      WARN("built without OpenGL: nothing is loaded");
      return;
    }
    CHECK(rc == 0);
    CHECK(e.find("warning: no pictures: the renderer is not available " + says) != std::string::npos);
    CHECK(fs::exists(out / "report.json"));
  }
}
