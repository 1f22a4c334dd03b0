#pragma once
// A test harness that drives the basicrobot in the physical hold, the way the engine does:
// every controller tick (50 Hz) it senses, ticks the basicrobot, delivers the bus; every physics
// step (240 Hz) it steps the hold's world with the last commands. A client actor ("client")
// records the replies it gets. Hooks run at every tick and every physics step, so a test can
// sample ground truth (hw.robot().truth()) while the robot moves. Truth is for the test only:
// the controller never sees it.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "hold/hold_world.hpp"
#include "hold/layout.hpp"
#include "robot/basicrobot.hpp"
#include "robot/planner.hpp"
#include "sim/bus.hpp"
#include "sim/controller.hpp"
#include "sim/term.hpp"

namespace cargotwin::robot::testing {

// an actor that records every message addressed to it, with the time it got it
class Client final : public sim::Actor {
 public:
  const std::string& name() const override { return name_; }
  void on_message(const sim::Message& m, sim::Bus& bus) override {
    if (m.to == name_) got.push_back({m, bus.now()});
  }
  struct Got {
    sim::Message msg;
    double t_received = 0;
  };
  std::vector<Got> got;

 private:
  std::string name_ = "client";
};

// the wrapped angle a - b, rad, in (-pi, pi]
inline double angle_diff(double a, double b) { return std::remainder(a - b, 2.0 * std::numbers::pi); }
inline double deg(double rad) { return rad * 180.0 / std::numbers::pi; }

struct Harness {
  static constexpr double ctrl_hz = 50;

  hold::HoldWorldConfig hc;
  std::unique_ptr<hold::HoldWorld> hw;
  std::unique_ptr<BasicRobot> br;
  sim::Bus bus;
  Client client;
  sim::Commands cmd;        // the last commands of the basicrobot, held between ticks
  sim::SensorView view;     // the last sensor view
  sim::GripperCommand pending_gripper = sim::GripperCommand::none;  // sent with the next physics step
  int steps_per_tick = 0;
  std::vector<std::function<void(Harness&)>> on_tick;  // after each controller tick
  std::vector<std::function<void(Harness&)>> on_step;  // after each physics step

  // the tf25 hold (or another built-in layout), robot at HOME
  explicit Harness(const std::string& layout = "tf25", std::uint64_t seed = 1) {
    hc.layout = hold::builtin_layout(layout);
    hc.seed = seed;
    hw = std::make_unique<hold::HoldWorld>(hc);
    BasicRobotConfig bc;
    bc.map = hw->grid();
    bc.start = hc.layout.home;
    bc.start_dir = hc.layout.home_facing;
    bc.params = hc.robot;
    br = std::make_unique<BasicRobot>(bc);
    bus.attach(br.get());
    bus.attach(&client);
    steps_per_tick = static_cast<int>(std::lround(hc.physics_hz / ctrl_hz));
  }

  double t() const { return hw->world().time(); }
  RobotTruth truth() const { return hw->robot().truth(); }
  GridMap grid() const { return hw->grid(); }

  // one controller tick, then the physics steps up to the next tick
  void tick() {
    const double dt = 1.0 / ctrl_hz;
    bus.set_now(t());
    view = {};
    view.t = t();
    hw->sense(view);
    sim::Commands c = cmd;
    c.gripper = sim::GripperCommand::none;
    br->tick(view, dt, c, bus);
    cmd = c;
    bus.deliver();
    for (auto& f : on_tick) f(*this);
    for (int i = 0; i < steps_per_tick; ++i) {
      sim::Commands pc = cmd;
      pc.gripper = pending_gripper;
      pending_gripper = sim::GripperCommand::none;
      hw->physics_step(pc);
      for (auto& f : on_step) f(*this);
    }
  }

  // run ticks until pred() holds (checked after each tick) or timeout_s of simulated time pass;
  // returns whether pred held
  bool run_until(const std::function<bool()>& pred, double timeout_s) {
    const double end = t() + timeout_s;
    while (t() < end) {
      tick();
      if (pred()) return true;
    }
    return false;
  }
  void run_for(double s) {
    run_until([] { return false; }, s);
  }

  // a request from the client to the basicrobot; returns its sequence number
  std::uint64_t request(const std::string& id, const std::string& payload) {
    bus.set_now(t());
    reply_from_ = client.got.size();
    return bus.request(id, "client", "basicrobot", payload);
  }
  void emit(const std::string& id, const std::string& payload) {
    bus.set_now(t());
    bus.emit(id, "client", payload);
  }
  // the first reply received since the last request, if any
  std::optional<sim::Message> reply() const {
    if (client.got.size() > reply_from_) return client.got[reply_from_].msg;
    return std::nullopt;
  }
  // run until the last request is answered; the reply, or nullopt on timeout
  std::optional<sim::Message> await_reply(double timeout_s) {
    run_until([&] { return reply().has_value(); }, timeout_s);
    return reply();
  }

  // moverobot(X,Y) and wait for its reply
  std::optional<sim::Message> moverobot(int x, int y, double timeout_s = 60) {
    request("moverobot", "moverobot(" + std::to_string(x) + "," + std::to_string(y) + ")");
    return await_reply(timeout_s);
  }
  std::optional<sim::Message> setdirection(Dir d, double timeout_s = 20) {
    request("setdirection", std::string("dir(") + to_string(d) + ")");
    return await_reply(timeout_s);
  }

  // ground-truth distance of the chassis from a cell's centre, m, and heading error, rad
  double pos_error(int x, int y) const {
    const auto tr = truth();
    const auto g = hw->grid();
    return std::hypot(tr.x_m - g.cx(x), tr.y_m - g.cy(y));
  }
  double yaw_error(Dir d) const { return angle_diff(truth().yaw_rad, dir_yaw(d)); }
  // the grid cell the chassis centre is in (ground truth)
  GridCell truth_cell() const {
    const auto tr = truth();
    const double c = hc.layout.cell_m;
    return {static_cast<int>(std::floor(tr.x_m / c)), static_cast<int>(std::floor(tr.y_m / c))};
  }

  // names of the bodies the robot's bodies touch now (floor excluded), e.g. "block.0_2"
  std::vector<std::string> touching() const {
    std::vector<std::string> out;
    const auto& w = hw->world();
    for (const auto& b : hw->robot().bodies())
      for (const auto& o : w.contacts(b)) {
        const std::string& n = w.name(o);
        if (n == "floor") continue;
        if (std::find(out.begin(), out.end(), n) == out.end()) out.push_back(n);
      }
    return out;
  }

 private:
  std::size_t reply_from_ = 0;
};

// the arguments of a moverobotfailed(PLANDONE,PLANTODO) payload, "n" read as empty
struct PlanSplit {
  std::string done, todo;
};
inline std::optional<PlanSplit> plan_split(const std::string& payload) {
  const auto t = sim::parse_term(payload);
  if (!t || t->functor != "moverobotfailed" || t->args.size() != 2) return std::nullopt;
  auto un = [](const std::string& s) { return s == "n" ? std::string() : s; };
  return PlanSplit{un(t->args[0]), un(t->args[1])};
}

}  // namespace cargotwin::robot::testing
