// Run::inject (the actions `cargotwin serve` sends) goes through the timeline's own code: a run
// whose actions are injected while it steps logs exactly what the same actions in its timeline log.
#include <catch2/catch.hpp>

#include "scenarios/runner.hpp"

using namespace cargotwin::scenarios;
using nlohmann::json;

TEST_CASE("runner: injected actions fire as timeline actions do", "[runner][inject]") {
  const json base = json::parse(R"({
    "name": "inject", "seed": 5, "duration_s": 90, "stop_when_idle": false,
    "products": [{"productId": 17, "name": "p17", "weight": 170}]
  })");
  const json actions = json::parse(R"([
    {"at": 1.0, "do": "create_product", "product": {"productId": 23, "name": "p23", "weight": 40}},
    {"at": 1.5, "do": "request_load", "pid": 23},
    {"at": 3.01, "do": "deliver_container"},
    {"at": 9.0, "do": "sonar_fault", "mode": "out_of_range", "duration_s": 5}
  ])");
  json with_timeline = base;
  with_timeline["timeline"] = actions;
  const auto a = run_scenario(parse_scenario(with_timeline, "<a>"));

  const auto sc = parse_scenario(base, "<b>");
  Run run(sc);
  std::size_t next = 0;
  while (!run.done()) {
    // each action injected at the first step at or after its time, validated as the page's are
    // (the run does not stop when idle: without a timeline it would be idle at once)
    while (next < actions.size() && run.time() + 1e-9 >= actions[next]["at"].get<double>()) {
      json act = actions[next];
      run.inject(parse_action(act, sc, "<test>", ""));
      ++next;
    }
    run.step();
  }
  const auto b = run.finish();
  REQUIRE(next == actions.size());
  CHECK(events_jsonl(b.record) == events_jsonl(a.record));
  CHECK(b.state_hash == a.state_hash);
  // and it did something: the product was loaded and the fault stopped the hold
  bool loaded = false, fault = false;
  for (const auto& m : b.record.log) {
    loaded = loaded || m.id == "movedProduct";
    fault = fault || m.id == "sonar_error";
  }
  CHECK(loaded);
  CHECK(fault);
}
