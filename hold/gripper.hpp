#pragma once
// gripper: the actor that runs the robot's container clamp (docs/SYSTEM.md, "The parts", "takes the container",
// "deposits the container into it").
//
// inputs : request take_container: take(WHERE)      from cargorobot
//          request release_container: release(SLOT) from cargorobot
//          tick(view, out): at the controller's period; reads the clamp's state from the sensor
//          view (empty | taking | holding | releasing | failed) and writes the clamp command.
// outputs: reply containertaken: ok(WHERE)  | takefailed: fail(CAUSE)
//          reply containerreleased: ok(SLOT) | releasefailed: fail(CAUSE)
//          CAUSE: no_container_in_reach, jammed_taking, jammed_releasing, nothing_to_release,
//          already_holding, busy.
//          event alarm(X) / resume(X): between them the clamp is held where it is (a take or release
//          stroke in progress stops and goes on after the resume; the container stays clamped), as
//          part of "the system interrupts every activity". The reply comes when the stroke is done.
// The clamp does the physical work (hold/hold_world.hpp); this actor only commands and waits.
#include <string>

#include "sim/bus.hpp"
#include "sim/controller.hpp"

namespace cargotwin::hold {

// The clamp's stroke along its axis, as a motion plan and the servo speed that follows it; a pure
// calculation, so that HoldWorld::gripper_step (Bullet's servo) and bench/mujoco_peer.hpp (the
// MuJoCo peer's clamp) drive the same stroke. The plan is a rest-to-rest quintic (its acceleration
// starts and ends at zero and stays within a_max); while held (an alarm) a cubic speed ramp from
// the plan's speed and acceleration down to rest; after the hold a new quintic from there.
class ClampStroke {
 public:
  // one physics step of a stroke towards `end`, the clamp at x at time t (step dt), held =
  // Commands::gripper_hold; v_peak is the quintic's peak speed, a_max the stroke's acceleration
  // limit. Returns the speed (>= 0) to drive the clamp at towards end. held_s: how long a hold
  // lasted when it ends on this step, else 0 (time held is not jamming time).
  double step(double x, double end, double t, double dt, bool held, double v_peak, double a_max, double& held_s);
  void restart(double x, double end, double t, double v_peak, double a_max);  // from rest at x to end
  void stop();                   // no stroke (the clamp closed, let go or failed)
  bool held() const { return held_; }
  bool done(double t) const;     // the quintic ran its course: at rest at its end

 private:
  // s = the distance covered from x0 towards the stroke's end: a quintic over D in T (moving), or
  // the cubic ramp from v0, a0 to rest in T (stopping)
  bool live_ = false, stopping_ = false, held_ = false;
  double t0_ = 0, T_ = 0, x0_ = 0, dir_ = 1, D_ = 0, v0_ = 0, a0_ = 0, held_since_ = 0;
  double s(double t) const;  // planned distance at time t
  double v(double t) const;  // planned speed at time t (>= 0 while moving)
  double a(double t) const;
};

class Gripper final : public sim::Actor {
 public:
  const std::string& name() const override { return name_; }
  void on_message(const sim::Message& m, sim::Bus& bus) override;
  void tick(const sim::SensorView& v, sim::Commands& out, sim::Bus& bus);
  bool holding() const { return last_ == sim::GripperState::holding; }

 private:
  enum class Op { none, take, release };
  std::string name_ = "gripper";
  Op op_ = Op::none;
  bool commanded_ = false;   // the command was sent to the clamp
  int ticks_ = 0;            // ticks since the command
  std::string requester_, arg_;
  sim::GripperState last_ = sim::GripperState::empty;
  bool hold_ = false;        // between an alarm and the resume
};

}  // namespace cargotwin::hold
