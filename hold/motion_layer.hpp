#pragma once
// The environment's given robot components as the built-in wheel-level controller: the basicrobot
// motion layer (robot/basicrobot.hpp, basicrobot24's messages) and the gripper actor, stepped with
// the sensor view, writing wheel and clamp commands. A wheel-level plug-in (sim/controller_c.h)
// replaces this whole layer.
//
// configure(json): {"layout": <layout object>, "controller_hz"}; actors "basicrobot", "gripper".
#include <memory>

#include "hold/gripper.hpp"
#include "hold/layout.hpp"
#include "robot/basicrobot.hpp"
#include "sim/controller.hpp"

namespace cargotwin::hold {

class MotionLayer final : public sim::Controller {
 public:
  void configure(const nlohmann::json& config) override;
  double period_s() const override { return period_s_; }
  void start(sim::Bus& bus) override;
  void step(const sim::SensorView& view, sim::Commands& out, sim::Bus& bus) override;

 private:
  LayoutDef layout_;
  double period_s_ = 0.02;
  std::unique_ptr<robot::BasicRobot> basic_;
  std::unique_ptr<Gripper> gripper_;
};

// the grid the robot plans on, from a layout
robot::GridMap grid_of(const LayoutDef& layout);

}  // namespace cargotwin::hold
