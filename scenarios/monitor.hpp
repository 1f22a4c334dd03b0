#pragma once
// The invariant monitor (docs/SYSTEM.md, "The invariants"): checks the physical hold at every
// physics step against what must always hold, and what the system claims against it.
//
// inputs : the world (ground truth), the observer (what the system claimed: slot_changed, and the
//          logical violations it found in the messages), the layout and MaxLoad.
// outputs: violations (at most 3 of each kind) and incidents (what a push_robot caused) into the
//          run's record; numerical trouble (NaN, a body out of the hold) as the run's failure text.
#include <cstdint>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "hold/hold_world.hpp"
#include "scenarios/run_record.hpp"

namespace cargotwin::scenarios {

class Observer;

// the grid column (row) of a coordinate in m; -1 for one no cell holds (NaN after a blow-up:
// casting it to int would be undefined behaviour, found by the sanitizer build)
int cell_of(double m, double cell_m);

class Monitor {
 public:
  // rec and failure are the run's; they and the others outlive the monitor
  Monitor(const hold::HoldWorld& hw, const Observer& obs, double max_load_kg, RunRecord& rec, std::string& failure);

  // a push_robot fired at t: from then on a container knocked off or tipped over is the scenario's
  // doing, and so is the robot touching a fixture within push_grace_s of the latest push
  void pushed(double t);
  static constexpr double push_grace_s = 2.0;

  // the robot's state broken (NaN) or out of the hold: sets the failure. Checked right after every
  // physics step, before a sensor, a controller or the idle check reads a NaN pose
  bool robot_blown_up(double t);
  // every invariant at time t (first_step: robot_blown_up has not run yet); false = numerical trouble
  bool check(double t, bool first_step);
  // after a physics step that began at t: the robot's new contacts with fixtures
  void after_physics_step(double t);
  // the end of the run at t: requests left pending with nothing to wait for, and the contacts
  void finish(double t, const std::vector<RequestRecord>& requests);

  void violate(double t, const std::string& what);

 private:
  bool escaped(const sim::Vec3& p) const;
  void incident(double t, int pid, const std::string& what);

  const hold::HoldWorld& hw_;
  const Observer& obs_;
  double max_load_kg_;
  RunRecord& rec_;
  std::string& failure_;
  double W_ = 0, H_ = 0;
  std::size_t obs_violations_seen_ = 0;
  std::map<std::string, int> violation_count_;
  std::set<int> reported_;                    // containers already listed as incidents
  std::vector<hold::ContainerPlace> places_;  // by container index, reused from step to step
  bool pushed_ = false;
  double last_push_t_ = 0;
  struct Contacts {
    int steps = 0;
    double t = 0;      // the first one, s
    std::string what;  // what it touched then
  };
  Contacts own_contacts_, pushed_contacts_;
  int contacts_seen_ = 0;
};

}  // namespace cargotwin::scenarios
