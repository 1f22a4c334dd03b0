// The two plug-in levels end to end, through the cargotwin command: a cargo-level system written from
// the headers alone (tests/plugins/simple_system.c) judged by the twin from the wire and the physics,
// and a wheel-level controller of version 2 (tests/sim/plugin_controller_v2.c).
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli_fixtures.hpp"

namespace fs = std::filesystem;
using namespace cargotwin::scenarios::testing;

namespace {

fs::path write(const fs::path& dir, const std::string& file, const std::string& text) {
  const fs::path p = dir / file;
  std::ofstream(p) << text;
  return p;
}

// three requests; a container for the first
const char* three_requests = R"({ "name": "simple-system", "duration_s": 120, "layout": "tf25",
    "products": [ { "productId": 5, "name": "p5", "weight": 50 }, { "productId": 6, "name": "p6", "weight": 60 },
                  { "productId": 7, "name": "p7", "weight": 70 } ],
    "timeline": [ { "id": "r1", "at": 1.0, "do": "request_load", "pid": 5 },
                  { "id": "d1", "at": 2.0, "do": "deliver_container", "pid": 5 },
                  { "id": "r2", "at": 3.0, "do": "request_load", "pid": 6 },
                  { "id": "r3", "at": 4.0, "do": "request_load", "pid": 7 } ],
    "expect": [ { "request": "r1", "outcome": "loaded", "slot": "SLOT4" },
                { "request": "r2", "outcome": "failed", "reason": "not_stored", "slot": "SLOT3" },
                { "request": "r3", "outcome": "rejected", "reason": "hold_full" },
                { "final": { "slots": { "SLOT1": null, "SLOT2": null, "SLOT3": null, "SLOT4": 5 }, "load_kg": 50, "robot_cell": [0, 0] } } ] })";

}  // namespace

TEST_CASE("a cargo-level system written from the headers alone is judged from the wire and the physics", "[plugin][physics]") {
  const auto dir = scratch("plugins/simple");
  const auto f = write(dir, "s.json", three_requests);
  const std::string lib = std::string(CARGOTWIN_BINARY_DIR) + "/libtest_simple_system.so";
  REQUIRE(fs::exists(lib));
  const int rc = exit_status(bin + " run " + f.string() + " --quiet --system " + lib + " --out " + (dir / "out").string());
  const auto rep = nlohmann::json::parse(slurp(dir / "out" / "report.json"));
  INFO(rep.dump(2));
  CHECK(rc == 0);
  CHECK(rep["passed"] == true);
  CHECK(rep["invariant_violations"].empty());
  // the request it accepted and never stored ends failed, with the slot it had been given
  CHECK(rep["requests"][1]["outcome"] == "failed");
  CHECK(rep["requests"][1]["slot"] == "SLOT3");
  // the same scenario with the built-in logic is judged differently: its policy fills SLOT1 first
  const int rc_builtin = exit_status(bin + " run " + f.string() + " --quiet --out " + (dir / "builtin").string());
  CHECK(rc_builtin == 1);
  const auto b = nlohmann::json::parse(slurp(dir / "builtin" / "report.json"));
  CHECK(b["requests"][0]["slot"] == "SLOT1");
}

TEST_CASE("a cargo-level library that cannot be used is an input error naming the file and the reason", "[plugin]") {
  const auto dir = scratch("plugins/bad");
  const auto f = write(dir, "s.json", three_requests);
  const fs::path err = dir / "err.txt";
  // a wheel-level library is not a cargo-level one
  const std::string wheel = std::string(CARGOTWIN_BINARY_DIR) + "/libtest_plugin_controller.so";
  CHECK(exit_status(bin + " run " + f.string() + " --quiet --system " + wheel + " --out " + (dir / "o").string() + " 2> " + err.string()) == 2);
  CHECK(slurp(err).find("no symbol cargotwin_system_v1") != std::string::npos);
  CHECK(exit_status(bin + " run " + f.string() + " --quiet --system /nonexistent.so --out " + (dir / "o").string() + " 2> " + err.string()) == 2);
  CHECK(slurp(err).find("/nonexistent.so") != std::string::npos);
}

TEST_CASE("a wheel-level controller of version 2: its period, its actor name, send from on_message, the full view", "[plugin][physics]") {
  const auto dir = scratch("plugins/v2");
  const auto f = write(dir, "s.json", R"({ "name": "v2", "duration_s": 25, "layout": "tf25",
    "products": [ { "productId": 5, "name": "p5", "weight": 50 } ],
    "timeline": [ { "id": "r1", "at": 0.5, "do": "request_load", "pid": 5 },
                  { "id": "d1", "at": 0.6, "do": "deliver_container", "pid": 5 } ],
    "expect": [ { "message": "moverobotfailed", "min_count": 1 },
                { "request": "r1", "outcome": "failed", "reason": "path_blocked_to_ioport" } ] })");
  const std::string lib = std::string(CARGOTWIN_BINARY_DIR) + "/libtest_plugin_controller_v2.so";
  REQUIRE(fs::exists(lib));
  CHECK(exit_status(bin + " run " + f.string() + " --quiet --controller " + lib + " --out " + (dir / "out").string()) == 0);
  // the first moverobot was answered in the same delivery, and the steps counted by then match the
  // declared 0.01 s (2 physics steps at 240 Hz: the period is rounded to whole physics steps), not
  // the scenario's controller_hz (5 steps)
  std::ifstream ev(dir / "out" / "events.jsonl");
  std::string line;
  bool seen = false;
  while (std::getline(ev, line)) {
    const auto m = nlohmann::json::parse(line);
    if (m["id"] != "moverobotfailed" || seen) continue;
    seen = true;
    const double t = m["t"].get<double>();
    const std::string p = m["payload"].get<std::string>();
    const long steps = std::stol(p.substr(p.find("steps") + 5));
    INFO(line);
    CHECK(std::abs(static_cast<double>(steps) - t / (2.0 / 240)) <= 2.0);
  }
  CHECK(seen);
  const auto rep = nlohmann::json::parse(slurp(dir / "out" / "report.json"));
  CHECK(rep["final"]["robot"]["y_m"].get<double>() > 0.25 + 0.3);  // it drove forward (down) through the physics
}
