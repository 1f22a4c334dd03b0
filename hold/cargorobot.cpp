#include "hold/cargorobot.hpp"

#include <stdexcept>

#include "sim/term.hpp"

namespace cargotwin::hold {

namespace {

constexpr double time_eps = 1e-9;  // s


}  // namespace

const char* to_string(RobotPhase p) {
  switch (p) {
    case RobotPhase::idle: return "idle";
    case RobotPhase::to_ioport: return "to_ioport";
    case RobotPhase::taking: return "taking";
    case RobotPhase::carrying: return "carrying";
    case RobotPhase::at_slot: return "at_slot";
    case RobotPhase::returning: return "returning";
  }
  return "idle";
}

CargoRobot::CargoRobot(const LayoutDef& layout, CargoRobotConfig cfg) : layout_(layout), cfg_(std::move(cfg)) {
  if (cfg_.home_retries < 0) throw std::invalid_argument("cargorobot: home_retries must be >= 0");
  if (cfg_.carry_retries < 0) throw std::invalid_argument("cargorobot: carry_retries must be >= 0");
  if (cfg_.retry_pause_s < 0.0) throw std::invalid_argument("cargorobot: retry_pause_s must be >= 0 s");
}

RobotPhase CargoRobot::phase() const {
  if (plan_.empty()) return RobotPhase::idle;
  return plan_[step_ < plan_.size() ? step_ : plan_.size() - 1].phase;
}

std::string CargoRobot::task() const {
  std::string s;
  switch (phase()) {
    case RobotPhase::idle: return suspended_ ? "stopped: idle" : "idle";
    case RobotPhase::to_ioport: s = "to IOPort for " + slot_; break;
    case RobotPhase::taking: s = "taking container at IOPort for " + slot_; break;
    case RobotPhase::carrying:
      s = "carrying to " + slot_;
      if (waiting_retry_) s += " (way blocked, retrying)";
      break;
    case RobotPhase::at_slot: s = "releasing into " + slot_; break;
    case RobotPhase::returning:
      s = homing_after_failure_ ? "returning HOME after " + reason_ : "returning HOME from " + slot_;
      if (waiting_retry_) s += " (way blocked, retrying)";
      break;
  }
  return suspended_ ? "stopped: " + s : s;
}

void CargoRobot::on_message(const sim::Message& m, sim::Bus& bus) {
  if (m.type == sim::MsgType::event) {
    if (m.id == "stop") {
      if (suspended_) return;
      suspended_ = true;
      if (outstanding_) interrupted_ = true;
      bus.emit("alarm", name_, sim::make_term("alarm", {sim::first_arg(m.payload)}));
    } else if (m.id == "resume") {
      if (!suspended_) return;
      suspended_ = false;
      // the current step goes on, unless its command is still out (its reply decides) or a retry
      // pause is running (tick() issues it)
      if (busy() && !outstanding_ && !waiting_retry_) issue(bus);
    }
    return;
  }
  if (m.type == sim::MsgType::request && m.id == "move_product") {
    const std::string slot = sim::first_arg(m.payload);
    if (busy()) {
      bus.reply("moveProductFailed", name_, m.from, sim::make_term("fail", {"busy"}));
      return;
    }
    const SlotDef* def = nullptr;
    for (const auto& s : layout_.slots)
      if (s.name == slot) def = &s;
    if (!def || !def->pose || def->permanently_full) {
      bus.reply("moveProductFailed", name_, m.from, sim::make_term("fail", {"unknown_slot"}));
      return;
    }
    // a container from a failed job is still on board: no room for another one
    if (carrying_) {
      bus.reply("moveProductFailed", name_, m.from, sim::make_term("fail", {"robot_loaded"}));
      return;
    }
    // a new job: the whole pipeline, from the first step
    client_ = m.from;
    slot_ = slot;
    reason_.clear();
    homing_after_failure_ = false;
    home_blocked_ = false;
    waiting_retry_ = false;
    retries_left_ = cfg_.home_retries;
    carry_retries_left_ = cfg_.carry_retries;
    interrupted_ = false;
    step_ = 0;
    plan_ = {
        {Kind::move, RobotPhase::to_ioport, layout_.ioport_pickup, layout_.ioport_facing},
        {Kind::face, RobotPhase::taking, layout_.ioport_pickup, layout_.ioport_facing},
        {Kind::take, RobotPhase::taking, layout_.ioport_pickup, layout_.ioport_facing},
        {Kind::move, RobotPhase::carrying, *def->pose, def->facing},
        {Kind::face, RobotPhase::at_slot, *def->pose, def->facing},
        {Kind::release, RobotPhase::at_slot, *def->pose, def->facing},
        {Kind::move, RobotPhase::returning, layout_.home, layout_.home_facing},
        {Kind::face, RobotPhase::returning, layout_.home, layout_.home_facing},
    };
    if (!suspended_) issue(bus);  // while stopped the job waits for resume
    return;
  }
  if (m.type == sim::MsgType::reply) on_reply(m, bus);
}

void CargoRobot::issue(sim::Bus& bus) {
  if (step_ >= plan_.size()) return complete(bus);
  const Step& s = plan_[step_];
  outstanding_ = true;
  interrupted_ = false;
  switch (s.kind) {
    case Kind::move:
      bus.request("moverobot", name_, cfg_.basicrobot,
                  sim::make_term("moverobot", {std::to_string(s.target.x), std::to_string(s.target.y)}));
      break;
    case Kind::face:
      bus.request("setdirection", name_, cfg_.basicrobot, sim::make_term("dir", {to_string(s.facing)}));
      break;
    case Kind::take:
      bus.request("take_container", name_, cfg_.gripper, sim::make_term("take", {"ioport"}));
      break;
    case Kind::release:
      bus.request("release_container", name_, cfg_.gripper, sim::make_term("release", {slot_}));
      break;
  }
}

void CargoRobot::on_reply(const sim::Message& m, sim::Bus& bus) {
  if (!busy() || !outstanding_ || step_ >= plan_.size()) return;
  const Step& s = plan_[step_];
  // which replies answer the current command, and from whom
  const char* ok_id = "";
  const char* fail_id = "";
  const std::string* peer = &cfg_.basicrobot;
  switch (s.kind) {
    case Kind::move: ok_id = "moverobotdone"; fail_id = "moverobotfailed"; break;
    case Kind::face: ok_id = "setdirectiondone"; fail_id = "setdirectionfailed"; break;
    case Kind::take: ok_id = "containertaken"; fail_id = "takefailed"; peer = &cfg_.gripper; break;
    case Kind::release: ok_id = "containerreleased"; fail_id = "releasefailed"; peer = &cfg_.gripper; break;
  }
  if (m.from != *peer || (m.id != ok_id && m.id != fail_id)) return;  // not for this step
  outstanding_ = false;
  const bool interrupted = interrupted_ || suspended_;
  interrupted_ = false;

  if (m.id == ok_id) {
    // the step is done, even if a stop came meanwhile: it is never repeated
    if (s.kind == Kind::take) carrying_ = true;
    if (s.kind == Kind::release) carrying_ = false;
    ++step_;
    if (!suspended_) issue(bus);
    return;
  }
  // a failure caused by the alarm: the same step again, now or at resume
  if (interrupted) {
    if (!suspended_) issue(bus);
    return;
  }
  fail(bus);
}

std::string CargoRobot::reason_for(const Step& s) const {
  std::string r;
  switch (s.kind) {
    case Kind::move: r = s.phase == RobotPhase::to_ioport ? "path_blocked_to_ioport" : "path_blocked_to_slot"; break;
    case Kind::face: r = s.phase == RobotPhase::taking ? "turn_failed_at_ioport" : "turn_failed_at_slot"; break;
    case Kind::take: r = "no_container_at_ioport"; break;
    case Kind::release: r = "release_failed"; break;
  }
  if (carrying_) r += "_carrying";
  return r;
}

void CargoRobot::fail(sim::Bus& bus) {
  const Step& s = plan_[step_];
  if (s.phase == RobotPhase::returning) {
    // the way HOME: a few more tries, then give up where the robot is
    if (s.kind == Kind::move && retries_left_ > 0) {
      --retries_left_;
      waiting_retry_ = true;
      retry_at_ = bus.now() + cfg_.retry_pause_s;
      return;
    }
    if (s.kind == Kind::move) home_blocked_ = true;
    return complete(bus);
  }
  // the way to the slot with the container on board: a few more tries before giving up
  if (s.kind == Kind::move && s.phase == RobotPhase::carrying && carrying_ && carry_retries_left_ > 0) {
    --carry_retries_left_;
    waiting_retry_ = true;
    retry_at_ = bus.now() + cfg_.retry_pause_s;
    return;
  }
  // a real failure before the container is in its slot: HOME anyway, then report
  reason_ = reason_for(s);
  go_home(bus);
}

void CargoRobot::go_home(sim::Bus& bus) {
  homing_after_failure_ = true;
  plan_ = {
      {Kind::move, RobotPhase::returning, layout_.home, layout_.home_facing},
      {Kind::face, RobotPhase::returning, layout_.home, layout_.home_facing},
  };
  step_ = 0;
  if (!suspended_) issue(bus);
}

void CargoRobot::tick(double t, sim::Bus& bus) {
  if (!waiting_retry_ || suspended_ || t < retry_at_ - time_eps) return;
  waiting_retry_ = false;
  issue(bus);
}

void CargoRobot::complete(sim::Bus& bus) {
  // the reply: stored (released into the slot) or not
  const std::string client = client_;
  const std::string slot = slot_;
  const bool failed = homing_after_failure_;
  const std::string reason = reason_;
  plan_.clear();
  step_ = 0;
  outstanding_ = false;
  waiting_retry_ = false;
  slot_.clear();
  if (failed)
    bus.reply("moveProductFailed", name_, client, sim::make_term("fail", {reason}));
  else
    bus.reply("movedProduct", name_, client, sim::make_term("result", {slot}));
}

}  // namespace cargotwin::hold
