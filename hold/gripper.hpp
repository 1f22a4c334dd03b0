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
