#pragma once
// Containers handled by the environment itself, for a robot driven over a wire that has no gripper
// command (WEnv, and later the QAK wire): when the robot has come to rest at a handling pose, the
// clamp acts on its own.
//   - at the IOPort's pick-up pose, facing the port, with a container on the port and nothing aboard:
//     take it;
//   - at a slot's pose, facing its bay, with a container aboard and the bay empty: set it down.
// It reads the physical world (it is the environment, not the system under test) and commands the
// clamp through Commands::gripper, the same edge-triggered command the cargo logic's gripper uses.
// A pose counts when the robot's centre is within along_tol_m (along the facing) and lateral_tol_m
// (across it) of the pose cell's centre and its heading within yaw_tol_rad of the facing, and the
// robot has been at rest for rest_s. The tolerances keep what the clamp reaches (HoldWorld takes a
// container 0.15 m along and 0.12 m across from where it expects it) and what a bay admits (0.07 m of
// play each side of a 0.30 m container) with room to spare. After acting it waits until the robot
// has left the pose before acting there again (a failed take is not retried in place).
#include <optional>
#include <string>

#include "hold/hold_world.hpp"
#include "sim/bus.hpp"
#include "sim/controller.hpp"

namespace cargotwin::hold {

struct AutoHandlingConfig {
  double along_tol_m = 0.08;
  double lateral_tol_m = 0.05;
  double yaw_tol_rad = 0.07;        // 4 degrees: 0.035 m across at the clamp's reach of one cell
  double rest_speed_m_s = 0.01;
  double rest_omega_rad_s = 0.02;
  double rest_s = 0.5;
};

class AutoHandling {
 public:
  explicit AutoHandling(const HoldWorld& w, AutoHandlingConfig cfg = {});
  // at a controller tick (sim time t): may set out.gripper. robot_idle: the robot's motion layer
  // runs no move and has none waiting. Logs what it does on the bus as auto_take / auto_release.
  void step(double t, bool robot_idle, sim::Commands& out, sim::Bus& bus);
  bool busy() const;  // a take or release stroke is in progress
  // the robot is at a handling pose where the clamp will act once it has rested (a container to
  // take, or one aboard and the bay empty), and it has not acted there yet: whoever reports the end
  // of the move that brought it there waits for the stroke (the QAK wire's moverobotdone)
  bool pending() const;
  // the handling pose the robot is at now: the IOPort's pickup, a slot's pose, or none
  enum class PoseKind { none, ioport, slot };
  struct Pose {
    PoseKind kind = PoseKind::none;
    std::string slot;  // kind slot: the slot's name
  };
  Pose pose() const;
  // its name for outputs: "ioport", a slot's name, or "" (for the state and tests)
  std::string pose_here() const;

 private:
  const HoldWorld& w_;
  AutoHandlingConfig cfg_;
  double rest_since_ = -1;
  bool armed_ = true;
  // a command went out at the last tick: the clamp's state shows the stroke only once the physics
  // has stepped, and until then the stroke counts as busy (a reply waiting for it must not go early)
  bool commanded_ = false;
};

}  // namespace cargotwin::hold
