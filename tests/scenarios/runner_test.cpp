// The runner and the cargotwin command, end to end: determinism, every expectation form failing
// with exit 1 and a detail, invalid input with exit 2 and nothing written, a batch with a killed
// run, and a controller loaded from a shared library.
#include <sys/wait.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "scenarios/runner.hpp"
#include "scenarios/scenario.hpp"
#include "cli_fixtures.hpp"

namespace fs = std::filesystem;
using namespace cargotwin::scenarios::testing;
using namespace cargotwin::scenarios;

namespace {

// one load into SLOT1, short; `expect` is spliced in
std::string one_load(const std::string& name, const std::string& expect) {
  return R"({ "name": ")" + name + R"(", "duration_s": 120, "layout": "tf25",
    "products": [ { "productId": 5, "name": "p5", "weight": 50 } ],
    "timeline": [ { "id": "r1", "at": 1.0, "do": "request_load", "pid": 5 },
                  { "id": "d1", "at": 2.0, "do": "deliver_container", "pid": 5 } ],
    "expect": [ )" + expect + " ] }";
}

fs::path write(const fs::path& dir, const std::string& file, const std::string& text) {
  const fs::path p = dir / file;
  std::ofstream(p) << text;
  return p;
}

}  // namespace

TEST_CASE("same scenario and seed give byte-identical events and the same state hash", "[runner][physics]") {
  const auto sc = load_scenario_file(std::string(CARGOTWIN_SOURCE_DIR) + "/scenarios/catalog/sonar-fault-while-carrying.json");
  const auto a = run_scenario(sc);
  const auto b = run_scenario(sc);
  REQUIRE(a.passed);
  CHECK(events_jsonl(a.record) == events_jsonl(b.record));
  CHECK(a.state_hash == b.state_hash);
  CHECK(trace_csv(sc, a.record) == trace_csv(sc, b.record));
  RunOptions other;
  other.seed = sc.seed + 1;
  const auto c = run_scenario(sc, other);
  CHECK(c.state_hash != a.state_hash);  // the seed reaches the sensor noise, hence the motion

  // the text of a shared past (a forked sweep's base, scenarios/fork.cpp) gives the same files;
  // another run's past is not taken for this one's
  const auto half = [](const RunRecord& r, std::size_t n, std::size_t m) {
    OutputsPast p;
    p.extend({r.log.begin(), r.log.begin() + static_cast<std::ptrdiff_t>(n)}, {r.trace.begin(), r.trace.begin() + static_cast<std::ptrdiff_t>(m)});
    return p;
  };
  REQUIRE(a.record.log.size() > 10);
  REQUIRE(a.record.trace.size() > 10);
  OutputsPast p = half(a.record, a.record.log.size() / 3, a.record.trace.size() / 3);
  p.extend({a.record.log.begin(), a.record.log.begin() + static_cast<std::ptrdiff_t>(a.record.log.size() / 2)},
           {a.record.trace.begin(), a.record.trace.begin() + static_cast<std::ptrdiff_t>(a.record.trace.size() / 2)});  // grown
  CHECK(p.log_n == a.record.log.size() / 2);
  CHECK(events_jsonl(a.record, &p) == events_jsonl(a.record));
  CHECK(trace_csv(sc, a.record, &p) == trace_csv(sc, a.record));
  // the other seed's run: a cut where the two logs' lines (and trace rows) differ
  std::size_t n = a.record.log.size() / 2, m = a.record.trace.size() / 2;
  while (n < a.record.log.size() && n < c.record.log.size() && event_line(a.record.log[n - 1]) == event_line(c.record.log[n - 1])) ++n;
  while (m < a.record.trace.size() && m < c.record.trace.size() && a.record.trace[m - 1].x_m == c.record.trace[m - 1].x_m) ++m;
  REQUIRE(n < a.record.log.size());
  REQUIRE(m < a.record.trace.size());
  const OutputsPast other_past = half(c.record, n, m);
  CHECK(events_jsonl(a.record, &other_past) == events_jsonl(a.record));
  CHECK(trace_csv(sc, a.record, &other_past) == trace_csv(sc, a.record));
  const OutputsPast too_long = half(a.record, a.record.log.size(), a.record.trace.size());
  RunRecord shorter = a.record;
  shorter.log.pop_back();
  shorter.trace.pop_back();
  CHECK(events_jsonl(shorter, &too_long) == events_jsonl(shorter));
  CHECK(trace_csv(sc, shorter, &too_long) == trace_csv(sc, shorter));
}

TEST_CASE("the command: a passing run exits 0 and writes every output", "[runner][cli][physics]") {
  const auto dir = scratch("pass");
  const auto f = write(dir, "s.json", one_load("pass", R"({ "request": "r1", "outcome": "loaded", "slot": "SLOT1" })"));
  REQUIRE(exit_status(bin + " run " + f.string() + " --quiet --out " + (dir / "out").string()) == 0);
  for (const char* o : {"report.json", "events.jsonl", "trace.csv", "junit.xml"}) CHECK(fs::exists(dir / "out" / o));
  const auto rep = nlohmann::json::parse(slurp(dir / "out" / "report.json"));
  for (const char* k : {"scenario", "file", "seed", "passed", "end_reason", "sim_time_s", "wall_time_s", "steps", "expectations",
                        "requests", "final", "invariant_violations", "state_hash", "manifest"})
    CHECK(rep.contains(k));
  CHECK(rep["manifest"]["scenario_sha256"].get<std::string>().size() == 64);
  CHECK(rep["requests"][0]["outcome"] == "loaded");
  CHECK(rep["final"]["robot"]["cell"] == nlohmann::json::array({0, 0}));
  // events.jsonl: one object a line with every field, and the qak form
  std::istringstream ev(slurp(dir / "out" / "events.jsonl"));
  std::string line;
  std::getline(ev, line);
  // the first message is the sonar device's first reading, at t = 0
  const auto first = nlohmann::json::parse(line);
  CHECK(first["qak"].get<std::string>().rfind("msg(sonardata,event,sonar,none,distance(", 0) == 0);
  nlohmann::json load;
  while (std::getline(ev, line) && load.is_null()) {
    const auto m = nlohmann::json::parse(line);
    if (m["id"] == "load_product") load = m;
  }
  REQUIRE(!load.is_null());
  CHECK(load["qak"] == "msg(load_product,request,client,cargoservice,product(5)," + std::to_string(load["seq"].get<long>()) + ")");
  CHECK(slurp(dir / "out" / "trace.csv").rfind("t,x_m,y_m,yaw_deg,v_mps,omega_dps,wheel_left_rad_s,wheel_right_rad_s,carrying,sonar_cm,led\n", 0) == 0);
}

TEST_CASE("every expectation form can fail: exit 1 and a detail saying what was seen", "[runner][cli][physics]") {
  struct Case {
    const char* name;
    const char* expect;
    const char* detail_fragment;
  };
  const Case cases[] = {
      {"bad-slot", R"({ "request": "r1", "outcome": "loaded", "slot": "SLOT2" })", "SLOT1"},
      {"bad-outcome", R"({ "request": "r1", "outcome": "rejected" })", "loaded"},
      {"too-late", R"({ "request": "r1", "outcome": "loaded", "by_s": 5 })", "t="},
      {"bad-count", R"({ "message": "movedProduct", "count": 2 })", "1"},
      {"bad-payload", R"({ "message": "slot_changed", "payload": "SLOT3,occupied" })", "saw"},
      {"bad-window", R"({ "message": "movedProduct", "after": "d1", "within_s": 5 })", "movedProduct"},
      {"never-halts", R"({ "robot_halts": { "after": "moverobot", "within_s": 0.5, "until": "moverobotdone" } })", "moved"},
      {"bad-final", R"({ "final": { "slots": { "SLOT1": 6 }, "load_kg": 60, "robot_cell": [1, 1] } })", "50"},
  };
  for (const auto& c : cases) {
    DYNAMIC_SECTION(c.name) {
      const auto dir = scratch(std::string("fail-") + c.name);
      const auto f = write(dir, "s.json", one_load(c.name, c.expect));
      CHECK(exit_status(bin + " run " + f.string() + " --quiet --out " + (dir / "out").string()) == 1);
      const auto rep = nlohmann::json::parse(slurp(dir / "out" / "report.json"));
      REQUIRE(rep["expectations"].size() == 1);
      CHECK_FALSE(rep["expectations"][0]["passed"].get<bool>());
      const std::string detail = rep["expectations"][0]["detail"];
      INFO(detail);
      CHECK(detail.find(c.detail_fragment) != std::string::npos);
      CHECK(rep["passed"] == false);
      CHECK(slurp(dir / "out" / "junit.xml").find("<failure") != std::string::npos);
    }
  }
}

TEST_CASE("invalid input: exit 2, the file and the JSON pointer named, nothing written", "[runner][cli]") {
  const auto dir = scratch("invalid");
  const auto f = write(dir, "bad.json", R"({ "name": "bad", "duration_s": 10, "timeline": [ { "at": "soon", "do": "request_load", "pid": 1 } ] })");
  const auto err = dir / "stderr.txt";
  CHECK(exit_status(bin + " run " + f.string() + " --quiet --out " + (dir / "out").string() + " 2> " + err.string()) == 2);
  const std::string msg = slurp(err);
  CHECK(msg.find("bad.json") != std::string::npos);
  CHECK(msg.find("/timeline/0/at") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "out"));
  CHECK(exit_status(bin + " validate " + f.string() + " 2> " + err.string()) == 2);
  CHECK(exit_status(bin + " validate " + std::string(CARGOTWIN_SOURCE_DIR) + "/scenarios/catalog > " + err.string()) == 0);
}

TEST_CASE("batch: runs in parallel, a killed run is a failed case, the batch goes on", "[runner][cli][physics]") {
  const auto dir = scratch("batch");
  write(dir, "a.json", one_load("a", R"({ "request": "r1", "outcome": "loaded" })"));
  write(dir, "b.json", one_load("b", R"({ "request": "r1", "outcome": "rejected" })"));
  // a long one that the wall-clock limit kills (the limit leaves the short ones room on a loaded machine)
  write(dir, "c.json", R"({ "name": "c", "duration_s": 100000, "stop_when_idle": false, "layout": "tf25", "products": [], "timeline": [], "expect": [] })");
  const auto out = dir / "out";
  CHECK(exit_status(bin + " batch " + dir.string() + " -j2 --timeout 12 --out " + out.string() + " --junit " + (dir / "merged.xml").string() +
           " 2> /dev/null > /dev/null") == 1);
  const auto sum = nlohmann::json::parse(slurp(out / "summary.json"));
  CHECK(sum["total"] == 3);
  CHECK(sum["passed"] == 1);
  CHECK(sum["failed"] == 2);
  bool killed = false;
  for (const auto& r : sum["runs"])
    if (r["name"] == "c") killed = r.value("problem", "").find("wall-clock") != std::string::npos;
  CHECK(killed);
  const std::string junit = slurp(dir / "merged.xml");
  CHECK(junit == slurp(out / "junit.xml"));
  CHECK(junit.find("testsuite name=\"a\"") != std::string::npos);
  CHECK(junit.find("wall-clock limit") != std::string::npos);
}

TEST_CASE("a wheel-level controller of version 1 still runs in the twin in place of the motion layer", "[runner][plugin][physics]") {
  const auto dir = scratch("plugin");
  // the built-in cargo logic asks the plug-in (now "basicrobot") to move; it refuses every request
  const auto f = write(dir, "s.json", R"({ "name": "plugin", "duration_s": 30, "layout": "tf25",
    "products": [ { "productId": 5, "name": "p5", "weight": 50 } ],
    "timeline": [ { "id": "r1", "at": 0.5, "do": "request_load", "pid": 5 },
                  { "id": "d1", "at": 0.6, "do": "deliver_container", "pid": 5 } ],
    "expect": [ { "message": "moverobotfailed", "payload": "n,plugin_says_no", "min_count": 1 },
                { "request": "r1", "outcome": "failed", "reason": "path_blocked_to_ioport" } ] })");
  const std::string lib = std::string(CARGOTWIN_BINARY_DIR) + "/libtest_plugin_controller.so";
  REQUIRE(fs::exists(lib));
  CHECK(exit_status(bin + " run " + f.string() + " --quiet --controller " + lib + " --out " + (dir / "out").string()) == 0);
  // the plugin's wheel commands moved the robot through the physics: it left HOME's centre forward (down)
  const auto rep = nlohmann::json::parse(slurp(dir / "out" / "report.json"));
  CHECK(rep["final"]["robot"]["y_m"].get<double>() > 0.25 + 0.3);
  CHECK(exit_status(bin + " run " + f.string() + " --quiet --controller /nonexistent.so --out " + (dir / "out2").string() + " 2>/dev/null") == 2);
}

namespace {

// the pickup pose blocked for good before the move: the request fails path_blocked_to_ioport and
// the robot goes HOME. An `on` action that never fires keeps the timeline from being spent (so the
// run is never idle); `expect` is spliced in
std::string blocked_pickup(bool stop_when_idle, const std::string& expect) {
  return std::string(R"({ "name": "blocked", "duration_s": 120, "stop_when_idle": )") + (stop_when_idle ? "true" : "false") +
         R"(, "layout": "tf25",
    "products": [ { "productId": 31, "name": "pallet-31", "weight": 120 } ],
    "timeline": [ { "id": "b1", "at": 0.2, "do": "block_cell", "cell": [0, 4] },
                  { "id": "r1", "at": 0.5, "do": "request_load", "pid": 31 },
                  { "id": "d1", "at": 0.5, "do": "deliver_container", "pid": 31 },
                  { "id": "r2", "on": "movedProduct", "nth": 1, "delay": 1, "do": "request_load", "pid": 31 } ],
    "expect": [ )" + expect + " ] }";
}

}  // namespace

TEST_CASE("a run that has failed for good ends once the twin is quiet (quiet_after_failure), with the verdict it would have had", "[runner][physics]") {
  const std::string fails = R"({ "request": "r1", "outcome": "loaded", "slot": "SLOT1" }, { "message": "slot_changed", "payload": "SLOT1,free", "count": 1 })";
  const auto early = run_scenario(parse_scenario(nlohmann::json::parse(blocked_pickup(true, fails)), "blocked.json"));
  const auto full = run_scenario(parse_scenario(nlohmann::json::parse(blocked_pickup(false, fails)), "blocked.json"));
  REQUIRE_FALSE(full.passed);
  CHECK(full.record.end_reason == EndReason::duration);
  CHECK_FALSE(early.passed);
  CHECK(early.record.end_reason == EndReason::quiet_after_failure);
  INFO("ended at t=" << early.record.sim_time_s);
  CHECK(early.record.sim_time_s < 60);
  // the request's failure is older than the quiet stretch (10 s at least), on a whole 5 s
  REQUIRE(early.record.requests.size() == 1);
  CHECK(early.record.requests[0].outcome == Outcome::failed);
  CHECK(early.record.sim_time_s >= early.record.requests[0].t_done + 10);
  CHECK(std::fmod(early.record.sim_time_s, 5.0) == Approx(0).margin(1e-6));
  // the same past: its events are the first lines of the full run's, and every expectation is judged alike
  const std::string e = events_jsonl(early.record), f = events_jsonl(full.record);
  CHECK(f.compare(0, e.size(), e) == 0);
  REQUIRE(early.expectations.size() == full.expectations.size());
  for (std::size_t i = 0; i < early.expectations.size(); ++i) {
    CHECK(early.expectations[i].passed == full.expectations[i].passed);
    CHECK(early.expectations[i].detail == full.expectations[i].detail);
  }
  CHECK(report_json(parse_scenario(nlohmann::json::parse(blocked_pickup(true, fails)), "blocked.json"), early).find("\"end_reason\": \"quiet_after_failure\"") !=
        std::string::npos);
}

TEST_CASE("a run that has not failed goes on while quiet, to its duration (quiet_after_failure never ends a passing run)", "[runner][physics]") {
  // the same day, expected as it goes: nothing has failed, and r2's trigger never comes
  const auto r = run_scenario(parse_scenario(
      nlohmann::json::parse(blocked_pickup(true, R"({ "request": "r1", "outcome": "failed", "reason": "path_blocked_to_ioport" })")), "blocked.json"));
  CHECK(r.passed);
  CHECK(r.record.end_reason == EndReason::duration);
  CHECK(r.record.sim_time_s == Approx(120));
}
