#pragma once
// led: the hold's warning light, the environment's LED device, as a bus actor named "led".
//
// inputs : dispatch led: led(on|off|blink) from the system under test; any other payload is
//          ignored (and counted, for the report: ignored()).
// outputs: none on the bus; lit(t) is read by the twin and becomes the LED actuator's state.
// period : none (purely reactive). Starts off. Blinking: lit during the first half of every
//          second of simulated time.
#include <string>

#include "sim/bus.hpp"

namespace cargotwin::hold {

enum class LedMode { off, on, blink };
const char* to_string(LedMode m);

class Led : public sim::Actor {
 public:
  const std::string& name() const override { return name_; }
  void on_message(const sim::Message& m, sim::Bus& bus) override;

  LedMode mode() const { return mode_; }
  bool lit(double t) const;
  // how many times the mode really changed (for tests), and how many led dispatches made no sense
  int switches() const { return switches_; }
  int ignored() const { return ignored_; }

 private:
  std::string name_ = "led";
  LedMode mode_ = LedMode::off;
  int switches_ = 0;
  int ignored_ = 0;
};

}  // namespace cargotwin::hold
