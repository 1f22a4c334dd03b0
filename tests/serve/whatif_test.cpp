// The what-ifs of `cargotwin serve` (serve/whatif.cpp) without a browser: POST /api/whatif's
// validation, and N headless children forked off a run that go on, fire their fault after their
// delay and leave a report each, while the run they were forked off is untouched.
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include "hold/hold_world.hpp"
#include "scenarios/runner.hpp"
#include "serve/api.hpp"
#include "serve/clip.hpp"
#include "serve/whatif.hpp"

using namespace cargotwin;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

const scenarios::ScenarioDef& scenario() {
  static const auto sc = scenarios::parse_scenario(
      json::parse(R"({"name": "wi", "duration_s": 100, "products": [{"productId": 17, "name": "p17", "weight": 170}],
        "timeline": [ { "at": 0.5, "do": "request_load", "pid": 17 }, { "at": 1, "do": "deliver_container", "pid": 17 } ]})"),
      "<test>");
  return sc;
}

std::variant<serve::Control, serve::Response> parse(const std::string& body) {
  return serve::parse_control("/api/whatif", "application/json", body, scenario());
}

}  // namespace

TEST_CASE("POST /api/whatif: a fault, N, a range of delays and a horizon; bad input says what is allowed", "[serve][whatif]") {
  const auto ok = parse(R"({"action": {"do": "motor_fault", "wheel": "left", "torque_scale": 0.2, "duration_s": 5}, "n": 3, "delay": [0, 4], "horizon_s": 20})");
  REQUIRE(std::holds_alternative<serve::Control>(ok));
  const auto& w = std::get<serve::WhatIf>(std::get<serve::Control>(ok));
  CHECK(w.n == 3);
  CHECK(w.delay_hi == 4.0);
  CHECK(w.horizon_s == 20.0);
  CHECK(w.action.kind == scenarios::ActionKind::motor_fault);
  struct Case {
    const char* body;
    const char* where;
  };
  for (const Case c : {Case{R"({"action": {"do": "motor_fault"}, "n": 9})", "/n"}, Case{R"({"action": {"do": "motor_fault"}, "delay": [5, 1]})", "/delay"},
                       Case{R"({"action": {"do": "motor_fault"}, "delay": [0, 10], "horizon_s": 5})", "/horizon_s"},
                       Case{R"({"action": {"do": "motor_fault", "at": 3}})", "/action/at"}, Case{R"({"action": {"do": "fly"}})", "/action/do"},
                       Case{R"({"n": 2})", "/action"}, Case{R"({"action": {"do": "motor_fault"}, "seed": 2})", "/seed"}}) {
    INFO(c.body);
    const auto r = parse(c.body);
    REQUIRE(std::holds_alternative<serve::Response>(r));
    const auto& resp = std::get<serve::Response>(r);
    CHECK(resp.status == 400);
    const auto j = json::parse(resp.body);
    CHECK(j["where"] == c.where);
    CHECK(!j["allowed"].get<std::string>().empty());
  }
}

TEST_CASE("what-ifs forked off a run: each fires its fault after its delay and leaves a verdict; the run goes on untouched", "[serve][whatif]") {
  const fs::path dir = fs::path(CARGOTWIN_BINARY_DIR) / "test-scratch" / "whatif";
  fs::remove_all(dir);
  scenarios::RunOptions ro;
  ro.record_samples = false;
  scenarios::Run run(scenario(), ro), twin(scenario(), ro);
  while (run.time() < 2.0) {
    run.step();
    twin.step();
  }
  serve::WhatIfs wi(dir.string());
  const auto c = parse(R"({"action": {"do": "motor_fault", "wheel": "both", "torque_scale": 0.0, "duration_s": 2}, "n": 2, "delay": [0.5, 1.5], "horizon_s": 4})");
  REQUIRE(wi.fork_from(run, std::get<serve::WhatIf>(std::get<serve::Control>(c))) == "");
  // the run itself: as if nothing had been forked (compared with a run that forked nothing)
  while (run.time() < 6.0) {
    run.step();
    twin.step();
  }
  CHECK(run.world().world().state_hash() == twin.world().world().state_hash());
  json j;
  const auto t0 = std::chrono::steady_clock::now();
  do {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    wi.poll();
    j = json::parse(wi.json());
  } while ((j["whatifs"][0]["state"] == "running" || j["whatifs"][1]["state"] == "running") &&
           std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120));
  REQUIRE(j["whatifs"].size() == 2);
  for (const auto& w : j["whatifs"]) {
    INFO(w.dump());
    CHECK((w["state"] == "passed" || w["state"] == "failed"));
    CHECK(w["do"] == "motor_fault");
    const fs::path d = w["dir"].get<std::string>();
    REQUIRE(fs::exists(d / "report.json"));
    const auto rep = json::parse(std::ifstream(d / "report.json"));
    CHECK(rep["sim_time_s"].get<double>() >= 2.0 + 4.0 - 0.05);
    // the fault fired at t_fork + delay (at the next controller tick)
    CHECK(std::abs(w["t_fault"].get<double>() - (2.0 + (w["k"] == 0 ? 0.5 : 1.5))) < 0.03);
  }
  CHECK(j["whatifs"][0]["t_fault"] != j["whatifs"][1]["t_fault"]);
}

TEST_CASE("a live session's run forgets the start of its log, and its message triggers still count every message", "[serve][log]") {
  // the 300th sonar reading (20 a second: t = 15 s) fires a request, counted across a forget at t = 5 s
  const auto sc = scenarios::parse_scenario(
      json::parse(R"({"name": "fl", "duration_s": 100, "products": [{"productId": 17, "name": "p17", "weight": 170}],
        "timeline": [ { "on": "sonardata", "nth": 300, "do": "request_load", "pid": 17 } ]})"),
      "<test>");
  scenarios::Run ref(sc);
  while (ref.time() < 20) ref.step();
  scenarios::Run run(sc);
  while (run.time() < 5) run.step();
  const auto before = run.bus().log().size();
  const auto dropped = run.forget_log(10);
  CHECK(dropped == before - 10);
  CHECK(run.bus().forgotten() == dropped);
  CHECK(run.bus().log().size() == 10);
  CHECK(run.bus().log().front().seq == dropped + 1);
  while (run.time() < 20) run.step();
  auto request_t = [](const sim::Bus& b) {
    for (const auto& m : b.log())
      if (m.id == "load_product") return m.t;
    return -1.0;
  };
  CHECK(request_t(ref.bus()) > 14.9);
  CHECK(request_t(run.bus()) == request_t(ref.bus()));
  CHECK(run.bus().log().back().seq == ref.bus().log().back().seq);
  CHECK_THROWS_WITH(run.rebase(sc), Catch::Contains("forgot the start of its log"));
}

TEST_CASE("a what-if's clip: the scenes a forked child writes read back as the same scenes, and a bad line names its key", "[serve][clip]") {
  scenarios::Run run(scenario());
  while (run.time() < 2) run.step();
  const auto line = serve::scene_line(run.scene());
  const auto back = serve::scene_from_json(json::parse(line));
  CHECK(serve::scene_line(back) == line);
  CHECK(back.bodies.size() == run.scene().bodies.size());
  auto j = json::parse(line);
  j["hud"].erase("led_on");
  CHECK_THROWS_WITH(serve::scene_from_json(j), Catch::Contains("led_on"));
  j = json::parse(line);
  j["bodies"][0]["shape"] = 7;
  CHECK_THROWS_WITH(serve::scene_from_json(j), Catch::Contains("shape"));
  j = json::parse(line);
  j["robot"] = "here";
  CHECK_THROWS_WITH(serve::scene_from_json(j), Catch::Contains("robot"));
  // a file that is not scenes: exit 2, nothing written
  const auto dir = fs::temp_directory_path() / ("cargotwin-clip-" + std::to_string(getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "bad.jsonl") << "{\"nope\": 1}\n";
  CHECK(serve::render_clip((dir / "bad.jsonl").string(), (dir / "c.mp4").string()) == 2);
  CHECK(serve::render_clip((dir / "missing.jsonl").string(), (dir / "c.mp4").string()) == 2);
  CHECK_FALSE(fs::exists(dir / "c.mp4"));
  fs::remove_all(dir);
}
