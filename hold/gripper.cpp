#include "hold/gripper.hpp"

#include <algorithm>
#include <cmath>

#include "sim/term.hpp"

namespace cargotwin::hold {

double ClampStroke::step(double x, double end, double t, double dt, bool held, double v_peak, double a_max, double& held_s) {
  held_s = 0;
  if (held && !held_) {
    held_since_ = t;
    // from the plan's own speed and acceleration (continuous force on the container), down to rest
    const double v0 = std::max(0.0, v(t)), a0 = a(t);
    if (live_) {
      x0_ += dir_ * s(t);
    } else {
      x0_ = x;
      dir_ = end >= x ? 1.0 : -1.0;
    }
    t0_ = t;
    stopping_ = true;
    v0_ = v0;
    a0_ = a0;
    // the cubic's largest deceleration is 1.5 v0 / T (from a0 = 0)
    T_ = std::max(1.5 * v0 / a_max, 0.05);
    live_ = true;
  }
  if (!held && held_) {
    held_s = t - held_since_;
    restart(x, end, t, v_peak, a_max);
  }
  held_ = held;
  if (!live_) restart(x, end, t, v_peak, a_max);
  // the plan's speed with a little of its position error
  const double s_now = (x - x0_) * dir_;
  return std::max(0.0, v(t + 0.5 * dt) + 10.0 * (s(t + dt) - s_now));
}

void ClampStroke::restart(double x, double end, double t, double v_peak, double a_max) {
  live_ = true;
  stopping_ = false;
  t0_ = t;
  x0_ = x;
  dir_ = end >= x ? 1.0 : -1.0;
  D_ = std::abs(end - x);
  // the quintic's peak speed is 1.875 D / T and its peak acceleration 5.77 D / T^2
  T_ = std::max({1.875 * D_ / v_peak, std::sqrt(5.7735 * D_ / a_max), 0.2});
}

void ClampStroke::stop() {
  live_ = false;
  held_ = false;
}

bool ClampStroke::done(double t) const { return live_ && !stopping_ && t + 1e-9 >= t0_ + T_; }

double ClampStroke::s(double t) const {
  if (!live_) return 0;
  const double u = std::clamp((t - t0_) / T_, 0.0, 1.0);
  if (stopping_) return T_ * (v0_ * u + a0_ * T_ * u * u / 2 + (-3 * v0_ - 2 * a0_ * T_) * u * u * u / 3 + (2 * v0_ + a0_ * T_) * u * u * u * u / 4);
  return D_ * u * u * u * (10 - 15 * u + 6 * u * u);
}

double ClampStroke::v(double t) const {
  if (!live_) return 0;
  const double u = std::clamp((t - t0_) / T_, 0.0, 1.0);
  if (stopping_) return v0_ + a0_ * T_ * u + (-3 * v0_ - 2 * a0_ * T_) * u * u + (2 * v0_ + a0_ * T_) * u * u * u;
  return D_ / T_ * 30 * u * u * (1 - u) * (1 - u);
}

double ClampStroke::a(double t) const {
  if (!live_) return 0;
  const double u = std::clamp((t - t0_) / T_, 0.0, 1.0);
  if (stopping_) return a0_ + (2 * (-3 * v0_ - 2 * a0_ * T_) * u + 3 * (2 * v0_ + a0_ * T_) * u * u) / T_;
  return D_ / (T_ * T_) * 60 * u * (1 - u) * (1 - 2 * u);
}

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
