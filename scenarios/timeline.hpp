#pragma once
// The scenario's timeline on its own: when each action fires. Pure: no physics, no bus, no world;
// the runner feeds it the controller ticks and the log, and does what the due actions say
// (tests/scenarios/timeline_test.cpp runs it on a fake clock and fake messages).
//
// inputs : the scenario's actions (`at`, or `on` + nth + delay), actions injected while it runs
//          (`serve`), the timed ends of faults; at every controller tick its time, the log so far
//          and the physical events the runner saw in the world since the last tick (WorldEvent).
// outputs: the actions due at that tick, each once, in timeline order (injected ones after).
// Resolution: an action fires at the first controller tick at or after its due time; TickClock says
//          which physics steps are controller ticks (the controller period, in physics steps).
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <string>
#include <vector>

#include "scenarios/scenario.hpp"
#include "sim/bus.hpp"

namespace cargotwin::scenarios {

// the loop's clock: a fixed physics step, and a controller tick every per_tick of them
struct TickClock {
  double dt = 0;                  // physics step, s
  std::uint64_t per_tick = 1;     // physics steps per controller tick (>= 1)
  std::uint64_t total_steps = 0;  // physics steps of the whole duration
  TickClock(double physics_hz, double controller_hz, double duration_s);
  bool is_tick(std::uint64_t step) const { return step % per_tick == 0; }
  double time(std::uint64_t step) const { return static_cast<double>(step) * dt; }
};

// a physical event of the hold (scenario::world_event_ids: container_stored), seen by the runner in
// the world, not logged by anyone: an `on` trigger that holds with any system under test, in-process
// or over a wire, because it needs no message of the system
struct WorldEvent {
  std::string id;
  double t = 0;
};

class Timeline {
 public:
  // the actions must stay where they are while the timeline refers to them (a ScenarioDef's)
  explicit Timeline(const std::vector<ActionDef>& actions);

  // an action for the next tick (its trigger becomes `at` now); the timeline keeps a copy
  void inject(ActionDef a, double now);
  // something to do at time t (a fault's end); run at the first tick at or after it, in the order added
  void end_at(double t, std::function<void()> undo);

  // a controller tick at t: runs the ends that are due, counts the log's new messages and the new
  // world events for `on` triggers, and returns the actions due now (marked fired)
  std::vector<const ActionDef*> tick(double t, const std::vector<sim::Message>& log, const std::vector<WorldEvent>& world = {});

  bool spent() const;                   // every action fired and no end left
  // nothing left that fires by the clock alone: no end left, and every action not fired waits for
  // a message (or world event) it has not seen its nth of yet
  bool waits_only_on_messages() const;
  // the log's messages counted so far; after the log's owner dropped its n oldest (Run::forget_log,
  // never ones not yet counted), log_forgotten(n) keeps the count pointing at the same message
  std::size_t log_seen() const { return log_seen_; }
  void log_forgotten(std::size_t n) { log_seen_ -= n; }
  double last_tick() const { return last_tick_t_; }  // -1 before the first tick

  // rebase (Run::rebase): the variant's differing actions, counted on the shared log as tick()
  // would have counted them. plan_rebase throws std::invalid_argument for one that has fired or
  // would have by the last tick; apply_rebase then points the timeline at `actions` (the variant's,
  // at their final addresses)
  struct Rebase {
    std::vector<std::size_t> differ;
    struct Fresh {
      double due = -1;
      int seen = 0;
    };
    std::vector<Fresh> fresh;
  };
  Rebase plan_rebase(const std::vector<ActionDef>& variant, const std::vector<std::size_t>& differ,
                     const std::vector<sim::Message>& log) const;
  void apply_rebase(const std::vector<ActionDef>& actions, const Rebase& plan);

 private:
  struct Pending {
    const ActionDef* a = nullptr;
    bool fired = false;
    double due = -1;  // for message triggers once the message was seen
    int seen = 0;
  };
  struct TimedEnd {
    double t;
    std::function<void()> f;
  };
  std::size_t scenario_actions_ = 0;  // the first entries of pend_ are the scenario's, in order
  std::vector<Pending> pend_;
  std::deque<ActionDef> live_;  // injected actions (stable addresses)
  std::vector<TimedEnd> ends_;
  std::size_t log_seen_ = 0;
  std::vector<WorldEvent> world_seen_;  // every world event so far (a rebase counts them again)
  double last_tick_t_ = -1;
};

// what of a scenario a system under test over a wire cannot show: `visible` are the message ids its
// run logs on the bus (qakenv::bus_ids for a qak system); the world's events are always visible.
// triggers: "/timeline/K" texts of `on` actions that would never fire (an error: the day would not
// be the day written); expectations: "/expect/K" texts of message and robot_halts expectations on an
// id never logged (a warning: they are judged, and fail, or hold trivially with a count of 0)
struct BlindUses {
  std::vector<std::string> triggers, expectations;
};
BlindUses blind_uses(const ScenarioDef& sc, const std::vector<std::string>& visible);

}  // namespace cargotwin::scenarios
