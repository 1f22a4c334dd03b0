#pragma once
// sonarwatcher: the rules of the IOPort's range sensor (docs/SYSTEM.md, the sonar rules), as the
// system-under-test actor named "sonarwatcher" that turns the sonar device's readings into events.
//
// inputs : event sonardata: distance(D) from the sonar device (one per reading, D in cm); each is
//          on_reading(m.t, D, true). tick(t, bus) at the controller's period: a sensor that sends
//          nothing is noticed there (see silent below). on_reading(t, d, valid, bus) can also be
//          called directly (valid = false: the sensor sent nothing this period).
// outputs: events, all with from = "sonarwatcher":
//   container_trigger(D)      D < DFREE/2 continuously for hold_s (once per presence)
//   container_absence(D)      DFREE/2 <= D <= DFREE after a trigger (once per presence)
//   sonar_error(out_of_range) D > DFREE continuously for hold_s
//   sonar_error(silent)       no valid reading continuously for silent_s (a dead sensor)
//   problem_solved(ok)        the first valid reading with D <= DFREE after a sonar_error
// units  : distances in cm (the requirement's unit, hence the _cm names), times in s.
//          D in payloads is printed with at most one decimal ("12.3", "7").
//
// "continuously for 3 s" is measured from the first reading in the condition to the current one:
// readings at t0, t0+dt, ... fire at the first reading with t - t0 >= hold_s - 1e-9. So a burst whose
// readings span 2.9 s fires nothing and one spanning 3.0 s fires. Any reading out of the condition
// restarts the count; so does a missing reading (valid = false), which breaks "continuously".
//
// A silent sensor (choice, not in the requirement): valid = false means the sensor gave nothing this
// period. A sensor silent for silent_s is treated as a fault like an out-of-range one, with cause
// `silent`, so the robot is not left working blind; it recovers the same way, on the first valid
// reading with D <= DFREE.
//
// While in fault, presence is frozen: a container seen before the fault is still present after the
// recovery unless a reading in the free band then says it is gone.
#include <optional>
#include <string>

#include "sim/bus.hpp"

namespace cargotwin::hold {

struct SonarConfig {
  double dfree_cm = 30.0;   // distance across the empty port, cm
  double hold_s = 3.0;      // how long a condition must last before it counts
  double silent_s = 3.0;    // how long without readings before the sensor is faulty
};

class Sonar : public sim::Actor {
 public:
  // throws std::invalid_argument when dfree_cm, hold_s or silent_s is not > 0
  explicit Sonar(SonarConfig cfg = {});

  const std::string& name() const override { return name_; }
  void on_message(const sim::Message& m, sim::Bus& bus) override;
  // no reading for silent_s after the one that was due (the last interval between two readings
  // after the last reading, or from the first tick when none ever came): the same fault as a run
  // of invalid readings
  void tick(double t, sim::Bus& bus);

  // one reading; emits the events above on bus (stamped with bus.now(): the controller sets it to t)
  void on_reading(double t, double d_cm, bool valid, sim::Bus& bus);

  // for the HUD and the trace
  double last_cm() const { return last_cm_; }
  bool last_valid() const { return last_valid_; }
  double last_t() const { return last_t_; }
  bool fault() const { return fault_; }
  const std::string& fault_cause() const { return cause_; }  // "" when ok
  const char* status() const { return fault_ ? "fault" : "ok"; }
  bool present() const { return present_; }
  const SonarConfig& config() const { return cfg_; }

 private:
  bool lasted(std::optional<double> since, double t, double need) const;

  std::string name_ = "sonarwatcher";
  std::optional<double> first_tick_, last_reading_t_;
  double interval_ = 0.0;  // between the last two readings, s
  SonarConfig cfg_;
  double last_cm_ = 0.0;
  bool last_valid_ = false;
  double last_t_ = 0.0;
  bool present_ = false;  // a container_trigger was sent and no container_absence since
  bool fault_ = false;
  std::string cause_;
  // the first reading of the current run of each condition (none when not in it)
  std::optional<double> near_since_, far_since_, silent_since_;
};

}  // namespace cargotwin::hold
