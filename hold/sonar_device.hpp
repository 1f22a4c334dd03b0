#pragma once
// The environment's sonar device at the IOPort, as a bus actor named "sonar": every reading the
// simulated sensor produced becomes the event
//     sonardata: distance(D)        msg(sonardata,event,sonar,none,distance(D),N)
// D in cm, with at most one decimal ("12.3", "30"). A silent sensor (a reading with valid = false)
// sends nothing, as a dead device would: the system under test notices the silence itself.
// It handles no message.
#include <string>

#include "sim/bus.hpp"

namespace cargotwin::hold {

class SonarDevice final : public sim::Actor {
 public:
  const std::string& name() const override { return name_; }
  void on_message(const sim::Message&, sim::Bus&) override {}
  void on_reading(double d_cm, bool valid, sim::Bus& bus);
  static std::string distance_text(double d_cm);

 private:
  std::string name_ = "sonar";
};

}  // namespace cargotwin::hold
