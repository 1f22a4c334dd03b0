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

// what a sonar_fault does to the sensor (docs/FAULTS.md); none = a working sensor. The one sonar-fault
// kind of the twin: the scenario's `mode` parses into it and the world's sensor model acts on it
enum class SonarFault { none, out_of_range, stuck, noise, silent };
const char* to_string(SonarFault f);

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
