#pragma once
// led: the hold's warning light, as a bus actor named "led".
//
// inputs : event led_changed(on|off) (published by cargoservice); any other payload is ignored.
// outputs: none on the bus; on() is read by the controller and turned into the LED actuator command.
// period : none (purely reactive). Starts off.
#include <string>

#include "sim/bus.hpp"

namespace cargotwin::hold {

class Led : public sim::Actor {
 public:
  const std::string& name() const override { return name_; }
  void on_message(const sim::Message& m, sim::Bus& bus) override;

  bool on() const { return on_; }
  // how many times the light really changed state (for the HUD and tests)
  int switches() const { return switches_; }

 private:
  std::string name_ = "led";
  bool on_ = false;
  int switches_ = 0;
};

}  // namespace cargotwin::hold
