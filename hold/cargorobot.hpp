#pragma once
// cargorobot: turns "load a container into SLOTn" into robot and gripper commands, as a bus actor
// named "cargorobot". It knows the layout (poses, facings); the basicrobot knows where the robot is.
//
// inputs:
//   request move_product: product(SLOT)            from cargoservice (the reply goes to msg.from)
//   reply   moverobotdone: moverobotdone(ok)       from basicrobot (matched by id)
//   reply   moverobotfailed: moverobotfailed(PLANDONE,PLANTODO)   from basicrobot
//   reply   setdirectiondone: dir(D)               from basicrobot
//   reply   setdirectionfailed: dir(D)             from basicrobot (a turn that could not be completed)
//   reply   containertaken: ok(X) | takefailed: fail(CAUSE)             from gripper
//   reply   containerreleased: ok(SLOT) | releasefailed: fail(CAUSE)    from gripper
//   event   stop(X), resume(X)                     from cargoservice
//   tick(t, bus)                                   from the controller, at its period (retry pauses)
// outputs:
//   request moverobot: moverobot(X,Y)              to basicrobot (grid cell; a new moverobot to the same
//                                                  target continues from where the robot really is)
//   request setdirection: dir(D)                   to basicrobot, D in up|down|left|right; it answers
//                                                  setdirectiondone: dir(D) once the robot faces D, or
//                                                  setdirectionfailed: dir(D). (The original framework
//                                                  has setdirection as a dispatch; here it is a request
//                                                  so that the pipeline waits for the turn.)
//   request take_container: take(ioport)           to gripper
//   request release_container: release(SLOT)       to gripper
//   event   alarm(X)                               on stop(X): the basicrobot halts on it
//   reply   movedProduct: result(SLOT) | moveProductFailed: fail(REASON)   to cargoservice
// units  : grid cells; s. period: tick() at the controller's period.
//
// The pipeline, one command at a time, each waiting for its reply, with the phase it belongs to:
//   to_ioport: moverobot(pickup) | taking: setdirection(ioport facing), take_container
//   carrying : moverobot(slot pose) | at_slot: setdirection(slot facing), release_container
//   returning: moverobot(HOME), setdirection(home facing) | then the reply.
//
// Stop and resume: on stop(X) it emits alarm(X) and is suspended. A reply to a command that was
// outstanding when the stop came is never a failure: a failure reply (the robot halted by the alarm)
// leaves that same step to be re-issued; a success reply completes the step. Nothing is sent while
// suspended. On resume(X) it issues the command of its current step (the same moverobot target after
// an interrupted move, the next step after one completed meanwhile); if the interrupted command's
// reply has not come yet, it waits for it first. So no step is skipped, and none is repeated after
// it completed.
//
// Real failures (a failure reply not caused by a stop) end the pipeline: it goes HOME anyway and then
// replies moveProductFailed: fail(REASON), REASON one of
//   path_blocked_to_ioport, turn_failed_at_ioport, no_container_at_ioport,
//   path_blocked_to_slot_carrying, turn_failed_at_slot_carrying, release_failed_carrying.
// "_carrying": the container is still on the robot. It is not dropped: the robot brings it HOME on
// board (carrying() stays true) and the runner can see where it is from the reason.
// A failed move while carrying (the way to the slot blocked, a drive fault) is not given up at once:
// with the container on board, going HOME helps nobody, so up to carry_retries more attempts are
// made, each after retry_pause_s (a crate moved out of the aisle, a motor that recovers). Only then
// the job fails as above. (A failed move to the IOPort fails at once: nothing is on board.)
// A move_product while a container from a failed job is still on board cannot take another one: it
// is answered moveProductFailed: fail(robot_loaded) at once, without moving (someone must unload
// the robot first).
// The way HOME blocked (a failed moverobot to HOME): up to home_retries more attempts, each after
// retry_pause_s; then it replies anyway without the final turn. If the container was already
// released into the slot, the reply is movedProduct (the slot really holds it) and home_blocked() is
// true; otherwise it is moveProductFailed with the reason above.
// A move_product while busy is answered moveProductFailed: fail(busy); one for a slot the layout does
// not have, or has without a pose, fail(unknown_slot); one while loaded, fail(robot_loaded).
#include <optional>
#include <string>
#include <vector>

#include "hold/layout.hpp"
#include "sim/bus.hpp"

namespace cargotwin::hold {

enum class RobotPhase { idle, to_ioport, taking, carrying, at_slot, returning };
const char* to_string(RobotPhase p);

struct CargoRobotConfig {
  std::string basicrobot = "basicrobot";
  std::string gripper = "gripper";
  int home_retries = 3;        // extra attempts after a failed moverobot to HOME
  int carry_retries = 3;       // extra attempts after a failed moverobot with a container on board
  double retry_pause_s = 2.0;  // wait before each of them
};

class CargoRobot : public sim::Actor {
 public:
  // throws std::invalid_argument when home_retries < 0, carry_retries < 0 or retry_pause_s < 0
  explicit CargoRobot(const LayoutDef& layout, CargoRobotConfig cfg = {});

  const std::string& name() const override { return name_; }
  void on_message(const sim::Message& m, sim::Bus& bus) override;
  // issues a HOME retry once its pause is over (t in s)
  void tick(double t, sim::Bus& bus);

  RobotPhase phase() const;
  std::string task() const;                        // e.g. "carrying to SLOT1", "stopped: to IOPort for SLOT1"
  bool busy() const { return !plan_.empty(); }
  bool suspended() const { return suspended_; }
  bool carrying() const { return carrying_; }      // a container on board, as far as the gripper said
  const std::string& slot() const { return slot_; }  // target of the job in progress, "" when idle
  const std::string& failure() const { return reason_; }  // reason of the last failed job ("" none; reset per job)
  bool home_blocked() const { return home_blocked_; }     // the last job ended away from HOME

 private:
  enum class Kind { move, face, take, release };
  struct Step {
    Kind kind;
    RobotPhase phase;
    GridCell target;       // move
    Dir facing;    // face
  };

  void issue(sim::Bus& bus);
  void on_reply(const sim::Message& m, sim::Bus& bus);
  void fail(sim::Bus& bus);
  void go_home(sim::Bus& bus);
  void complete(sim::Bus& bus);
  std::string reason_for(const Step& s) const;

  std::string name_ = "cargorobot";
  LayoutDef layout_;
  CargoRobotConfig cfg_;

  // the job in progress
  std::string client_;            // who sent move_product
  std::string slot_;
  std::vector<Step> plan_;        // empty when idle
  std::size_t step_ = 0;          // the current step in plan_
  bool homing_after_failure_ = false;
  std::string reason_;
  bool carrying_ = false;
  int retries_left_ = 0;
  int carry_retries_left_ = 0;
  bool waiting_retry_ = false;
  double retry_at_ = 0.0;         // s
  bool home_blocked_ = false;

  // suspension
  bool suspended_ = false;
  bool outstanding_ = false;      // a command is out and its reply has not come
  bool interrupted_ = false;      // a stop came while that command was out
};

}  // namespace cargotwin::hold
