#include "hold/gripper.hpp"

#include "sim/term.hpp"

namespace cargotwin::hold {

void Gripper::on_message(const sim::Message& m, sim::Bus& bus) {
  if (m.type == sim::MsgType::event) {
    if (m.id == "alarm") hold_ = true;
    else if (m.id == "resume") hold_ = false;
    return;
  }
  if (m.to != name_ || m.type != sim::MsgType::request) return;
  const std::string arg = sim::first_arg(m.payload);
  const bool take = m.id == "take_container", release = m.id == "release_container";
  if (!take && !release) return;
  if (op_ != Op::none) {
    bus.reply(take ? "takefailed" : "releasefailed", name_, m.from, "fail(busy)");
    return;
  }
  if (take && last_ == sim::GripperState::holding) {
    bus.reply("takefailed", name_, m.from, "fail(already_holding)");
    return;
  }
  op_ = take ? Op::take : Op::release;
  commanded_ = false;
  ticks_ = 0;
  requester_ = m.from;
  arg_ = arg;
}

void Gripper::tick(const sim::SensorView& v, sim::Commands& out, sim::Bus& bus) {
  last_ = v.gripper;
  out.gripper = sim::GripperCommand::none;
  out.gripper_hold = hold_;
  if (op_ == Op::none) return;
  if (!commanded_) {
    out.gripper = op_ == Op::take ? sim::GripperCommand::take : sim::GripperCommand::release;
    commanded_ = true;
    ticks_ = 0;
    return;
  }
  ++ticks_;
  if (ticks_ < 2) return;  // the clamp reacts on the next physics steps
  const std::string to = requester_;
  if (op_ == Op::take) {
    if (v.gripper == sim::GripperState::holding) {
      op_ = Op::none;
      bus.reply("containertaken", name_, to, "ok(" + arg_ + ")");
    } else if (v.gripper == sim::GripperState::failed || v.gripper == sim::GripperState::empty) {
      op_ = Op::none;
      const auto cause = v.gripper_fault == sim::GripperFault::none ? sim::GripperFault::no_container_in_reach : v.gripper_fault;
      bus.reply("takefailed", name_, to, std::string("fail(") + to_string(cause) + ")");
    }
  } else {
    if (v.gripper == sim::GripperState::empty) {
      op_ = Op::none;
      bus.reply("containerreleased", name_, to, "ok(" + arg_ + ")");
    } else if (v.gripper == sim::GripperState::failed ||
               (v.gripper == sim::GripperState::taking && v.gripper_fault == sim::GripperFault::jammed_releasing)) {
      op_ = Op::none;
      const auto cause = v.gripper_fault == sim::GripperFault::none ? sim::GripperFault::nothing_to_release : v.gripper_fault;
      bus.reply("releasefailed", name_, to, std::string("fail(") + to_string(cause) + ")");
    }
  }
}

}  // namespace cargotwin::hold
