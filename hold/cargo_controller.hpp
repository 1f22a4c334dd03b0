#pragma once
// The cargo logic as the default controller plugin, registered as "cargo": productservice,
// cargoservice, cargorobot, basicrobot, gripper, sonar and led, as actors on the engine's bus.
//
// configure(json): {"layout": <layout object>, "max_load_kg", "dfree_cm", "product_timeout_s",
//                   "controller_hz", "products": [{"productId","name","weight"}...]}
// step(view, out, bus) at 1/controller_hz: the sonar reads its new reading, the basicrobot and the
// gripper turn sensors into commands, cargoservice and cargorobot check their timers, then every
// message is delivered; the LED actuator follows the led actor.
// It sees only SensorView and messages: no ground truth.
#include <memory>

#include "hold/cargorobot.hpp"
#include "hold/cargoservice.hpp"
#include "hold/gripper.hpp"
#include "hold/layout.hpp"
#include "hold/led.hpp"
#include "hold/productservice.hpp"
#include "hold/sonar.hpp"
#include "robot/basicrobot.hpp"
#include "sim/controller.hpp"

namespace cargotwin::hold {

class CargoController final : public sim::Controller {
 public:
  void configure(const nlohmann::json& config) override;
  double period_s() const override { return period_s_; }
  void start(sim::Bus& bus) override;
  void step(const sim::SensorView& view, sim::Commands& out, sim::Bus& bus) override;

  ProductService& productservice() { return *products_; }
  const CargoService& cargoservice() const { return *cargo_; }
  const CargoRobot& cargorobot() const { return *cargorobot_; }
  const robot::BasicRobot& basicrobot() const { return *basic_; }
  const Sonar& sonar() const { return *sonar_; }
  const Led& led() const { return *led_; }
  const LayoutDef& layout() const { return layout_; }

 private:
  LayoutDef layout_;
  double period_s_ = 0.02;
  std::unique_ptr<ProductService> products_;
  std::unique_ptr<CargoService> cargo_;
  std::unique_ptr<CargoRobot> cargorobot_;
  std::unique_ptr<robot::BasicRobot> basic_;
  std::unique_ptr<Gripper> gripper_;
  std::unique_ptr<Sonar> sonar_;
  std::unique_ptr<Led> led_;
};

// registers "cargo" with the engine's controller registry (idempotent)
void register_cargo_controller();

// the grid the robot plans on, from a layout
robot::GridMap grid_of(const LayoutDef& layout);
robot::Dir dir_of(Heading h);

}  // namespace cargotwin::hold
