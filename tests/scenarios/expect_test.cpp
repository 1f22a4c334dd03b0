// tests of scenarios/expect.cpp: each form of expectation, checked against RunRecords built by hand,
// holds when it should and fails when it should, with a detail that names what was seen and when.
#include <catch2/catch.hpp>

#include <cmath>
#include <functional>

#include "scenarios/expect.hpp"

using namespace cargotwin;
using namespace cargotwin::scenarios;
using nlohmann::json;
using Catch::Matchers::Contains;

namespace {

// one expectation, parsed in a scenario whose timeline has the request r1 and the fault f1
ExpectDef expectation(const std::string& text) {
  json j = json::parse(R"({
    "name": "expect-test", "duration_s": 200,
    "products": [ { "productId": 17, "name": "p17", "weight": 170 } ],
    "timeline": [
      { "id": "r1", "at": 1, "do": "request_load", "pid": 17 },
      { "id": "f1", "on": "move_product", "do": "sonar_fault", "mode": "out_of_range", "duration_s": 8 }
    ]})");
  j["expect"] = json::array({json::parse(text)});
  return parse_scenario(j, "").expect.at(0);
}

sim::Message msg(double t, const std::string& id, const std::string& payload) {
  static std::uint64_t seq = 0;
  sim::Message m;
  m.t = t;
  m.seq = ++seq;
  m.type = sim::MsgType::event;
  m.id = id;
  m.from = "test";
  m.to = "none";
  m.payload = payload;
  return m;
}

// controller-tick samples every 0.02 s over [0, t_end] with chassis speed v(t)
std::vector<TraceSample> samples(double t_end, const std::function<double(double)>& v) {
  std::vector<TraceSample> out;
  for (int k = 0; k / 50.0 <= t_end + 1e-9; ++k) {
    TraceSample s;
    s.t = k / 50.0;
    s.v_mps = v(s.t);
    out.push_back(s);
  }
  return out;
}

RequestRecord request(const std::string& outcome, const std::string& reason, const std::string& slot, double t_decided,
                      double t_done) {
  RequestRecord r;
  r.id = "r1";
  r.pid = 17;
  r.outcome = outcome_of(outcome);
  r.reason = reason;
  r.slot = slot;
  r.t_request = 1;
  r.t_decided = t_decided;
  r.t_done = t_done;
  return r;
}

}  // namespace

TEST_CASE("payload_inside takes the text inside the outer parentheses", "[expect]") {
  CHECK(payload_inside("led_changed(on)") == "on");
  CHECK(payload_inside("slot_changed(SLOT1,free)") == "SLOT1,free");
  CHECK(payload_inside("moverobotfailed(a(1),b)") == "a(1),b");
  CHECK(payload_inside("product(17)") == "17");
  CHECK(payload_inside("ok") == "ok");
  CHECK(payload_inside("f()") == "");
}

TEST_CASE("request expectations", "[expect][request]") {
  RunRecord run;
  run.requests.push_back(request("loaded", "", "SLOT1", 1.5, 63.2));

  SECTION("loaded into the slot in time") {
    const auto r = evaluate(expectation(R"({"request": "r1", "outcome": "loaded", "slot": "SLOT1", "by_s": 120})"), run);
    CHECK(r.passed);
    CHECK(r.detail == "loaded into SLOT1 at t=63.2 s");
    CHECK(r.text == "request r1 ends loaded in SLOT1 by t=120 s");
    CHECK(r.index == 0);
  }
  SECTION("loaded too late") {
    const auto r = evaluate(expectation(R"({"request": "r1", "outcome": "loaded", "by_s": 60})"), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("expected it done by t=60 s, but it was done at t=63.2 s"));
  }
  SECTION("loaded into another slot") {
    const auto r = evaluate(expectation(R"({"request": "r1", "outcome": "loaded", "slot": "SLOT2"})"), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("expected slot SLOT2, saw SLOT1"));
  }
  SECTION("another outcome") {
    const auto r = evaluate(expectation(R"({"request": "r1", "outcome": "rejected", "reason": "overweight"})"), run);
    CHECK_FALSE(r.passed);
    CHECK(r.detail == "expected rejected, but it ended loaded into SLOT1 at t=63.2 s");
  }
  SECTION("a rejection's by_s compares the decision time") {
    run.requests[0] = request("rejected", "overweight", "", 5.0, -1);
    const auto ok = evaluate(expectation(R"({"request": "r1", "outcome": "rejected", "reason": "overweight", "by_s": 6})"), run);
    CHECK(ok.passed);
    CHECK(ok.detail == "rejected (overweight) at t=5 s");
    const auto late = evaluate(expectation(R"({"request": "r1", "outcome": "rejected", "by_s": 4})"), run);
    CHECK_FALSE(late.passed);
    CHECK_THAT(late.detail, Contains("expected it decided by t=4 s, but it was decided at t=5 s"));
    const auto reason = evaluate(expectation(R"({"request": "r1", "outcome": "rejected", "reason": "hold_full"})"), run);
    CHECK_FALSE(reason.passed);
    CHECK_THAT(reason.detail, Contains("expected reason hold_full, saw overweight"));
  }
  SECTION("a failed request without an end time") {
    run.requests[0] = request("failed", "blocked", "SLOT1", 2, -1);
    const auto r = evaluate(expectation(R"({"request": "r1", "outcome": "failed", "by_s": 100})"), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("but it was never done"));
  }
  SECTION("still pending") {
    run.requests[0] = request("pending", "container", "SLOT1", 2, -1);
    const auto r = evaluate(expectation(R"({"request": "r1", "outcome": "loaded"})"), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("it is still pending (container)"));
    CHECK(evaluate(expectation(R"({"request": "r1", "outcome": "pending", "reason": "container"})"), run).passed);
  }
  SECTION("never sent") {
    run.requests.clear();
    const auto r = evaluate(expectation(R"({"request": "r1", "outcome": "loaded"})"), run);
    CHECK_FALSE(r.passed);
    CHECK(r.detail == "request r1 was never sent: its action never fired");
  }
}

TEST_CASE("message expectations: payload and counts", "[expect][message]") {
  RunRecord run;
  run.log = {msg(10, "led_changed", "led_changed(on)"), msg(20, "led_changed", "led_changed(off)"),
             msg(5, "stop", "stop(x)"), msg(15, "stop", "stop(x)"), msg(25, "stop", "stop(x)")};

  SECTION("exact count with a payload: holds") {
    const auto r = evaluate(expectation(R"({"message": "led_changed", "payload": "on", "count": 1})"), run);
    CHECK(r.passed);
    CHECK(r.detail == "logged 1 time (t=10 s)");
    CHECK(r.text == "message led_changed(on) logged exactly 1 time");
  }
  SECTION("exact count with a payload: fails") {
    run.log.push_back(msg(30, "led_changed", "led_changed(on)"));
    const auto r = evaluate(expectation(R"({"message": "led_changed", "payload": "on", "count": 1})"), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("expected led_changed(on) exactly 1 time, saw 2 (t=10, 30 s)"));
  }
  SECTION("a payload never seen lists the others") {
    const auto r = evaluate(expectation(R"({"message": "led_changed", "payload": "blink"})"), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("with other payloads: on at t=10 s, off at t=20 s"));
  }
  SECTION("no count: at least once") {
    CHECK(evaluate(expectation(R"({"message": "stop"})"), run).passed);
    const auto r = evaluate(expectation(R"({"message": "sonar_error"})"), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("sonar_error was never logged"));
  }
  SECTION("count 0 holds when it never happened") {
    const auto r = evaluate(expectation(R"({"message": "sonar_error", "count": 0})"), run);
    CHECK(r.passed);
    CHECK(r.detail == "no sonar_error logged");
    CHECK_FALSE(evaluate(expectation(R"({"message": "stop", "count": 0})"), run).passed);
  }
  SECTION("min_count and max_count") {
    CHECK(evaluate(expectation(R"({"message": "stop", "min_count": 3})"), run).passed);
    CHECK(evaluate(expectation(R"({"message": "stop", "max_count": 3})"), run).passed);
    const auto lo = evaluate(expectation(R"({"message": "stop", "min_count": 4})"), run);
    CHECK_FALSE(lo.passed);
    CHECK_THAT(lo.detail, Contains("at least 4 times"));
    const auto hi = evaluate(expectation(R"({"message": "stop", "max_count": 2})"), run);
    CHECK_FALSE(hi.passed);
    CHECK_THAT(hi.detail, Contains("at most 2 times, saw 3 (t=5, 15, 25 s)"));
  }
  SECTION("between_s window") {
    const auto in = evaluate(expectation(R"({"message": "stop", "count": 1, "between_s": [10, 20]})"), run);
    CHECK(in.passed);
    const auto none = evaluate(expectation(R"({"message": "stop", "between_s": [0, 4]})"), run);
    CHECK_FALSE(none.passed);
    CHECK_THAT(none.detail, Contains("between t=0 and 4 s, saw 0"));
    CHECK_THAT(none.detail, Contains("outside the window: t=5, 15, 25 s"));
    // the window is inclusive at both ends
    CHECK(evaluate(expectation(R"({"message": "stop", "count": 2, "between_s": [5, 15]})"), run).passed);
  }
}

TEST_CASE("message expectations after an action", "[expect][message]") {
  RunRecord run;
  run.action_times["f1"] = 9.0;
  run.log = {msg(4, "sonar_error", "sonar_error(x)"), msg(12.3, "sonar_error", "sonar_error(out_of_range)")};

  SECTION("within the time") {
    const auto r = evaluate(expectation(R"({"message": "sonar_error", "after": "f1", "within_s": 3.5})"), run);
    CHECK(r.passed);
    CHECK(r.detail == "first at t=12.3 s, 3.3 s after f1 fired at t=9 s");
    CHECK(r.text == "message sonar_error within 3.5 s after f1");
  }
  SECTION("too late") {
    const auto r = evaluate(expectation(R"({"message": "sonar_error", "after": "f1", "within_s": 3})"), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("after f1 (fired at t=9 s) within 3 s, saw 0"));
    CHECK_THAT(r.detail, Contains("the first after f1 came at t=12.3 s, 3.3 s after it"));
  }
  SECTION("one before the action does not count") {
    run.log.pop_back();
    const auto r = evaluate(expectation(R"({"message": "sonar_error", "after": "f1"})"), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("outside the window: t=4 s"));
  }
  SECTION("the action never fired") {
    run.action_times.clear();
    const auto r = evaluate(expectation(R"({"message": "sonar_error", "after": "f1", "within_s": 3.5})"), run);
    CHECK_FALSE(r.passed);
    CHECK(r.detail == "action f1 never fired, so no sonar_error can follow it");
  }
  SECTION("a count after the action") {
    run.log.push_back(msg(14, "sonar_error", "sonar_error(x)"));
    CHECK(evaluate(expectation(R"({"message": "sonar_error", "after": "f1", "count": 2})"), run).passed);
    CHECK_FALSE(evaluate(expectation(R"({"message": "sonar_error", "after": "f1", "within_s": 4, "count": 2})"), run).passed);
  }
}

TEST_CASE("robot_halts", "[expect][halts]") {
  RunRecord run;
  run.sim_time_s = 30;
  // moving at 0.3 m/s, but still from t=10.4 s to t=20 s
  auto halted = [](double t) { return t >= 10.4 && t < 20.0 ? 0.0 : 0.3; };
  run.samples = samples(30, halted);
  run.log = {msg(10, "sonar_error", "sonar_error(x)"), msg(20, "problem_solved", "problem_solved(x)")};
  const std::string contract = R"({"robot_halts": {"after": "sonar_error", "within_s": 1.0, "until": "problem_solved"}})";

  SECTION("halts in time and stays still until the recovery") {
    const auto r = evaluate(expectation(contract), run);
    CHECK(r.passed);
    CHECK_THAT(r.detail, Contains("halted within 0.4 s of each of 1 sonar_error (t=10 s)"));
    CHECK(r.text == "robot halts within 1 s after each sonar_error until the next problem_solved");
  }
  SECTION("halts too late") {
    const auto r = evaluate(expectation(R"({"robot_halts": {"after": "sonar_error", "within_s": 0.2, "until": "problem_solved"}})"), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("after sonar_error at t=10 s the robot was still moving at t=10.2 s (|v| = 0.3 m/s)"));
  }
  SECTION("moves again before the recovery") {
    run.samples = samples(30, [&](double t) { return t >= 15 && t < 15.1 ? -0.05 : halted(t); });
    const auto r = evaluate(expectation(contract), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("halted at t=10.4 s but moved again at t=15 s (|v| = 0.05 m/s) before problem_solved at t=20 s"));
  }
  SECTION("without until it must stay still to the end") {
    const auto r = evaluate(expectation(R"({"robot_halts": {"after": "sonar_error", "within_s": 1.0}})"), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("moved again at t=20 s"));
    CHECK_THAT(r.detail, Contains("before the end of the run"));
  }
  SECTION("every occurrence is checked") {
    run.log.push_back(msg(25, "sonar_error", "sonar_error(x)"));
    run.log.push_back(msg(28, "problem_solved", "problem_solved(x)"));
    const auto r = evaluate(expectation(contract), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("after sonar_error at t=25 s the robot was still moving"));
  }
  SECTION("a recovery before the deadline needs no halt") {
    run.samples = samples(30, [](double) { return 0.3; });
    run.log = {msg(10, "sonar_error", "sonar_error(x)"), msg(10.1, "problem_solved", "problem_solved(x)")};
    CHECK(evaluate(expectation(contract), run).passed);
  }
  SECTION("nothing to check when M never happened") {
    run.log.clear();
    const auto r = evaluate(expectation(contract), run);
    CHECK(r.passed);
    CHECK(r.detail == "sonar_error was never logged: nothing to check");
  }
  SECTION("no samples after M") {
    run.samples = samples(9, halted);
    const auto r = evaluate(expectation(contract), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("no speed sample within 1 s"));
  }
}

TEST_CASE("robot_halts between timeline marks", "[expect][halts]") {
  // f1 (an 8 s sonar fault) fired at t=6: it lasts until t=14
  RunRecord run;
  run.sim_time_s = 30;
  run.action_times["f1"] = 6;
  auto halted = [](double t) { return t >= 9.5 && t < 14.2 ? 0.0 : 0.3; };
  run.samples = samples(30, halted);
  const std::string marks = R"({"robot_halts": {"after": {"action": "f1"}, "within_s": 4, "until": {"action": "f1", "at": "end"}}})";

  SECTION("halts within 4 s of the start and stays still until the end") {
    const auto r = evaluate(expectation(marks), run);
    CHECK(r.passed);
    CHECK(r.text == "robot halts within 4 s after the start of f1 until the end of f1");
    CHECK_THAT(r.detail, Contains("halted within 3.5 s of the start of f1 at t=6 s and stayed still until the end of f1 at t=14 s"));
  }
  SECTION("an offset moves the mark") {
    const auto r = evaluate(
        expectation(R"({"robot_halts": {"after": {"action": "f1"}, "within_s": 4, "until": {"action": "f1", "at": "end", "offset_s": 1}}})"), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("moved again at t=14.2 s (|v| = 0.3 m/s) before 1 s after the end of f1 at t=15 s"));
    CHECK(r.t_fail == Approx(14.2));
    // an offset on after: the window opens 3 s after the start, so 1 s is enough
    CHECK(evaluate(expectation(R"({"robot_halts": {"after": {"action": "f1", "offset_s": 3}, "within_s": 1, "until": {"action": "f1", "at": "end"}}})"),
                   run)
              .passed);
  }
  SECTION("halts too late") {
    const auto r = evaluate(expectation(R"({"robot_halts": {"after": {"action": "f1"}, "within_s": 3, "until": {"action": "f1", "at": "end"}}})"), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("after the start of f1 at t=6 s the robot was still moving at t=9 s"));
  }
  SECTION("a pause before the halt is not the halt") {
    // still at 6.0-6.5 (a turn's end), driving again, then at rest from 9.5
    run.samples = samples(30, [&](double t) { return t >= 6 && t < 6.5 ? 0.0 : halted(t); });
    const auto r = evaluate(expectation(marks), run);
    CHECK(r.passed);
    CHECK_THAT(r.detail, Contains("halted within 3.5 s of the start of f1"));
    // but moving again after the deadline breaks it
    run.samples = samples(30, [&](double t) { return t >= 6 && t < 6.5 ? 0.0 : t >= 9.5 && t < 12 ? 0.0 : 0.3; });
    const auto r2 = evaluate(expectation(marks), run);
    CHECK_FALSE(r2.passed);
    CHECK_THAT(r2.detail, Contains("the robot halted at t=6 s but moved again at t=12 s"));
  }
  SECTION("an after mark whose action never fired fails") {
    run.action_times.clear();
    const auto r = evaluate(expectation(marks), run);
    CHECK_FALSE(r.passed);
    CHECK(r.detail == "action f1 never fired, so there is no halt after the start of f1 to check");
  }
  SECTION("a message opens the windows, a mark closes them") {
    run.log = {msg(9, "sonar_error", "sonar_error(x)")};
    CHECK(evaluate(expectation(R"({"robot_halts": {"after": "sonar_error", "within_s": 1, "until": {"action": "f1", "at": "end"}}})"), run).passed);
  }
}

TEST_CASE("robot_halts marks are validated", "[expect][halts]") {
  auto error_of = [](const std::string& text) {
    try {
      expectation(text);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  CHECK_THAT(error_of(R"({"robot_halts": {"after": "f1", "within_s": 4}})"),
             Contains("/expect/0/robot_halts/after: \"f1\" is a timeline action, not a message id; allowed: a message id, or {\"action\": \"f1\"}"));
  CHECK_THAT(error_of(R"({"robot_halts": {"after": {"action": "f2"}, "within_s": 4}})"),
             Contains("/expect/0/robot_halts/after/action: no action in /timeline has id \"f2\" (did you mean \"f1\"?)"));
  CHECK_THAT(error_of(R"({"robot_halts": {"after": {"action": "r1", "at": "end"}, "within_s": 4}})"),
             Contains("/expect/0/robot_halts/after/at: action \"r1\" (request_load) has no duration_s, so it has no end"));
  CHECK_THAT(error_of(R"({"robot_halts": {"after": {"action": "f1", "at": "middle"}, "within_s": 4}})"), Contains("/expect/0/robot_halts/after/at"));
  CHECK_THAT(error_of(R"({"robot_halts": {"after": {"action": "f1", "offset": 1}, "within_s": 4}})"),
             Contains("/expect/0/robot_halts/after/offset"));
  CHECK_THAT(error_of(R"({"robot_halts": {"after": {"action": "f1", "offset_s": -1}, "within_s": 4}})"), Contains("/expect/0/robot_halts/after/offset_s"));
  CHECK_THAT(error_of(R"({"robot_halts": {"after": {"action": "f1", "at": "end"}, "within_s": 4, "until": {"action": "f1"}}})"),
             Contains("/expect/0/robot_halts/until: the window closes at 0 s, not after it opens (8 s, /after)"));
}

TEST_CASE("final state", "[expect][final]") {
  RunRecord run;
  run.final.slots = {{"SLOT1", 17}, {"SLOT2", std::nullopt}, {"SLOT3", std::nullopt}, {"SLOT4", std::nullopt}};
  run.final.load_kg = 170.0004;
  run.final.led = false;
  run.final.cell_x = 0;
  run.final.cell_y = 0;
  const std::string contract =
      R"({"final": {"slots": {"SLOT1": 17, "SLOT2": null}, "load_kg": 170, "led": "off", "robot_cell": [0, 0]}})";

  SECTION("holds, with a confirmation of each part") {
    const auto r = evaluate(expectation(contract), run);
    CHECK(r.passed);
    CHECK(r.detail == "SLOT1=17; SLOT2=empty; load 170 kg; led off; robot at [0, 0]");
    CHECK(r.text == "final: SLOT1=17, SLOT2=null, load 170 kg, led off, robot at [0, 0]");
  }
  SECTION("a slot differs") {
    run.final.slots["SLOT1"] = std::nullopt;
    run.final.slots["SLOT2"] = 17;
    const auto r = evaluate(expectation(contract), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("SLOT1: expected 17, saw empty"));
    CHECK_THAT(r.detail, Contains("SLOT2: expected empty, saw 17"));
  }
  SECTION("the load is compared within 0.001 kg") {
    run.final.load_kg = 170.002;
    const auto r = evaluate(expectation(contract), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("load: expected 170 kg, saw 170.002 kg"));
  }
  SECTION("the led differs") {
    run.final.led = true;
    const auto r = evaluate(expectation(contract), run);
    CHECK_FALSE(r.passed);
    CHECK(r.detail == "led: expected off, saw on");
  }
  SECTION("the robot is elsewhere") {
    run.final.cell_x = 0;
    run.final.cell_y = 4;
    const auto r = evaluate(expectation(contract), run);
    CHECK_FALSE(r.passed);
    CHECK(r.detail == "robot: expected at [0, 0], saw at [0, 4]");
  }
  SECTION("a slot the run did not report") {
    run.final.slots.erase("SLOT2");
    const auto r = evaluate(expectation(contract), run);
    CHECK_FALSE(r.passed);
    CHECK_THAT(r.detail, Contains("SLOT2: expected empty, but the run reports no such slot"));
  }
}

TEST_CASE("final state: where the containers are (IOPort, robot)", "[expect][final]") {
  RunRecord run;
  run.final.ioport = 17;
  const std::string text = R"({"final": {"ioport": 17, "carrying": null}})";
  SECTION("holds") {
    const auto r = evaluate(expectation(text), run);
    CHECK(r.passed);
    CHECK(r.detail == "ioport 17; carrying empty");
    CHECK(r.text == "final: ioport=17, carrying=null");
  }
  SECTION("the container went onto the robot instead") {
    run.final.ioport.reset();
    run.final.carrying = 17;
    const auto r = evaluate(expectation(text), run);
    CHECK_FALSE(r.passed);
    CHECK(r.detail == "ioport: expected 17, saw empty; carrying: expected empty, saw 17");
  }
  SECTION("not given: not checked") {
    run.final.carrying = 5;
    CHECK(evaluate(expectation(R"({"final": {"ioport": 17}})"), run).passed);
  }
}

TEST_CASE("evaluate_all keeps the order and the indices", "[expect]") {
  json j = json::parse(R"({
    "name": "all", "duration_s": 50,
    "expect": [ { "message": "stop", "count": 0 }, { "final": { "led": "on" } } ]})");
  const ScenarioDef s = parse_scenario(j, "");
  RunRecord run;
  const auto results = evaluate_all(s.expect, run);
  REQUIRE(results.size() == 2);
  CHECK(results[0].index == 0);
  CHECK(results[0].passed);
  CHECK(results[1].index == 1);
  CHECK_FALSE(results[1].passed);
  CHECK(results[1].text == "final: led on");
}
