// The timeline on its own (scenarios/timeline.hpp), without physics: a fake clock of controller
// ticks and a hand-written log stand in for the loop and the bus.
#include <catch2/catch.hpp>

#include <stdexcept>
#include <string>
#include <vector>

#include "scenarios/timeline.hpp"

using namespace cargotwin::scenarios;
using cargotwin::sim::Message;

namespace {

ActionDef at(double t, const std::string& id) {
  ActionDef a;
  a.id = id;
  a.at_s = t;
  return a;
}

ActionDef on(const std::string& msg, int nth, double delay, const std::string& id) {
  ActionDef a;
  a.id = id;
  a.on = msg;
  a.nth = nth;
  a.delay_s = delay;
  return a;
}

Message msg(double t, const std::string& id) {
  Message m;
  m.t = t;
  m.id = id;
  return m;
}

// the ids of the actions due at each tick of `clock` up to t_end, as "t:id"
std::vector<std::string> run(Timeline& tl, const TickClock& clock, double t_end, std::vector<Message>& log,
                             const std::vector<Message>& arriving = {}) {
  std::vector<std::string> fired;
  std::size_t next = 0;
  for (std::uint64_t s = 0; clock.time(s) <= t_end + 1e-9; ++s) {
    if (!clock.is_tick(s)) continue;
    const double t = clock.time(s);
    for (const ActionDef* a : tl.tick(t, log)) fired.push_back(std::to_string(t).substr(0, 4) + ":" + a->id);
    // messages "sent" during this tick reach the log after it, as the bus logs them
    for (; next < arriving.size() && arriving[next].t <= t + 1e-9; ++next) log.push_back(arriving[next]);
  }
  return fired;
}

}  // namespace

TEST_CASE("timeline: the controller period is the time resolution", "[timeline]") {
  // 100 Hz physics, 10 Hz controller: a tick every 10 steps
  const TickClock clock(100, 10, 2.0);
  CHECK(clock.per_tick == 10);
  CHECK(clock.total_steps == 200);
  CHECK(clock.is_tick(0));
  CHECK_FALSE(clock.is_tick(5));
  CHECK(clock.is_tick(30));
  // a controller faster than the physics still ticks at every physics step
  CHECK(TickClock(60, 1000, 1).per_tick == 1);

  const std::vector<ActionDef> actions{at(0.13, "a"), at(0.0, "zero"), at(0.2, "b"), at(5.0, "late")};
  Timeline tl(actions);
  std::vector<Message> log;
  // 0.13 s fires at the first tick at or after it (0.2), together with b and in timeline order
  CHECK(run(tl, clock, 1.0, log) == std::vector<std::string>{"0.00:zero", "0.20:a", "0.20:b"});
  CHECK_FALSE(tl.spent());  // "late" has not fired
  CHECK(tl.last_tick() == Approx(1.0));
}

TEST_CASE("timeline: on triggers count the nth message and add the delay", "[timeline]") {
  const TickClock clock(100, 10, 5.0);
  const std::vector<ActionDef> actions{on("loadedProduct", 2, 0.25, "second"), on("loadedProduct", 1, 0, "first"),
                                       on("never", 1, 0, "never")};
  Timeline tl(actions);
  std::vector<Message> log;
  const std::vector<Message> arriving{msg(0.3, "loadedProduct"), msg(0.3, "other"), msg(1.0, "loadedProduct")};
  const auto fired = run(tl, clock, 3.0, log, arriving);
  // the first seen at the tick after it was logged; the second 0.25 s after its message (1.25 -> 1.3)
  CHECK(fired == std::vector<std::string>{"0.40:first", "1.30:second"});
  CHECK_FALSE(tl.spent());
}

TEST_CASE("timeline: injected actions and timed ends", "[timeline]") {
  const TickClock clock(100, 10, 5.0);
  const std::vector<ActionDef> actions{at(0.5, "fault")};
  Timeline tl(actions);
  std::vector<Message> log;
  std::vector<std::string> order;
  CHECK(tl.tick(0.0, log).empty());
  // an end due at 0.25 runs at the tick of 0.3, before that tick's actions are looked at
  tl.end_at(0.25, [&] { order.push_back("end"); });
  CHECK(tl.tick(0.1, log).empty());
  CHECK(tl.tick(0.2, log).empty());
  CHECK(order.empty());
  CHECK_FALSE(tl.spent());
  // injected now (its trigger replaced by "now"): fires at the next tick, after the scenario's
  ActionDef inj = on("whatever", 1, 0, "injected");
  tl.inject(inj, 0.3);
  const auto due = tl.tick(0.3, log);
  REQUIRE(due.size() == 1);
  CHECK(due[0]->id == "injected");
  CHECK(due[0]->at_s == Approx(0.3));
  CHECK_FALSE(due[0]->by_message());
  CHECK(order == std::vector<std::string>{"end"});
  const auto due2 = tl.tick(0.5, log);
  REQUIRE(due2.size() == 1);
  CHECK(due2[0]->id == "fault");
  CHECK(tl.spent());
  CHECK(tl.tick(0.6, log).empty());  // each action once
}

TEST_CASE("timeline: rebase takes a variant's differing actions that have not fired", "[timeline][fork]") {
  const std::vector<ActionDef> base{at(0.1, "early"), at(3.0, "later"), on("m", 1, 0, "by_message")};
  Timeline tl(base);
  std::vector<Message> log{msg(0.05, "m")};
  CHECK(tl.tick(0.0, log).empty());
  CHECK(tl.tick(0.1, log).size() == 2);  // early, and by_message (its message was logged at 0.05)

  // a differing action that fired already: refused
  std::vector<ActionDef> v1 = base;
  v1[0].at_s = 0.2;
  CHECK_THROWS_AS(tl.plan_rebase(v1, {0}, log), std::invalid_argument);
  // one whose variant would have fired by now: refused
  std::vector<ActionDef> v2 = base;
  v2[1].at_s = 0.05;
  CHECK_THROWS_AS(tl.plan_rebase(v2, {1}, log), std::invalid_argument);
  // one still to come: taken; it fires at its new time, the others keep their state
  std::vector<ActionDef> v3 = base;
  v3[1].at_s = 0.5;
  v3[1].id = "moved";
  const auto plan = tl.plan_rebase(v3, {1}, log);
  tl.apply_rebase(v3, plan);
  CHECK(tl.tick(0.4, log).empty());
  const auto due = tl.tick(0.5, log);
  REQUIRE(due.size() == 1);
  CHECK(due[0]->id == "moved");
  CHECK(tl.spent());
}

TEST_CASE("timeline: world events count for on triggers like messages, and are kept for a rebase", "[timeline]") {
  std::vector<ActionDef> acts{on("container_stored", 2, 1.0, "r6"), on("loadRefused", 1, 0.5, "x")};
  Timeline tl(acts);
  std::vector<Message> log;
  CHECK(tl.tick(0.0, log, {{"container_stored", 0.0}}).empty());
  // a message with another id does not count, nor does a world event count for a message trigger
  log.push_back(msg(0.4, "movedProduct"));
  CHECK(tl.tick(0.5, log, {{"container_stored", 0.5}}).empty());
  const auto due = tl.tick(1.5, log);
  REQUIRE(due.size() == 1);
  CHECK(due[0]->id == "r6");
  CHECK(!tl.spent());

  // a rebase counts the world events seen so far: a variant's action on the first stored container
  // would have fired at 1.0, before this run's last tick
  std::vector<ActionDef> variant{on("container_stored", 2, 1.0, "r6"), on("container_stored", 1, 1.0, "x")};
  CHECK_THROWS_AS(tl.plan_rebase(variant, {1}, log), std::invalid_argument);
  std::vector<ActionDef> later{on("container_stored", 2, 1.0, "r6"), on("container_stored", 2, 5.0, "x")};
  const auto plan = tl.plan_rebase(later, {1}, log);
  REQUIRE(plan.fresh.size() == 1);
  CHECK(plan.fresh[0].due == Approx(5.5));
}

TEST_CASE("timeline: blind_uses names what a system over a wire cannot show", "[timeline]") {
  ScenarioDef sc;
  sc.timeline = {on("movedProduct", 2, 1.0, "r6"), on("container_stored", 4, 2.0, "r7"), on("loadRefused", 3, 2.0, "r8"), at(1.0, "r1")};
  for (std::size_t i = 0; i < sc.timeline.size(); ++i) sc.timeline[i].index = i;
  ExpectDef e1, e2, e3;
  e1.index = 0;
  e1.kind = ExpectKind::message;
  e1.message.message = "led_changed";
  e2.index = 1;
  e2.kind = ExpectKind::robot_halts;
  e2.halts.after = "sonar_error";
  e2.halts.until = "problem_solved";
  e3.index = 2;
  e3.kind = ExpectKind::message;
  e3.message.message = "led";
  sc.expect = {e1, e2, e3};
  const auto b = blind_uses(sc, {"loadRefused", "loadedProduct", "led"});
  REQUIRE(b.triggers.size() == 1);
  CHECK_THAT(b.triggers[0], Catch::Matchers::Contains("/timeline/0 (r6)") && Catch::Matchers::Contains("movedProduct"));
  REQUIRE(b.expectations.size() == 3);
  CHECK_THAT(b.expectations[0], Catch::Matchers::Contains("/expect/0") && Catch::Matchers::Contains("led_changed"));
  CHECK_THAT(b.expectations[1], Catch::Matchers::Contains("/expect/1") && Catch::Matchers::Contains("sonar_error"));
  CHECK_THAT(b.expectations[2], Catch::Matchers::Contains("/expect/1") && Catch::Matchers::Contains("problem_solved"));
}
