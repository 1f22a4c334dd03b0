#pragma once
// basicrobot: the robot's motion layer, with the original message set (docs/SYSTEM.md, "The parts").
//
// inputs (messages, to actor "basicrobot"):
//   request  moverobot: moverobot(X,Y)   -> reply moverobotdone: moverobotdone(ok)  (as the running basicrobot24 sends it)
//                                           or    moverobotfailed: moverobotfailed(PLANDONE,PLANTODO)
//   request  step: step(TIME_MS)         -> reply stepdone: stepdone(ok) | stepfailed: stepfailed(DURATION_MS,CAUSE)
//   dispatch cmd: cmd(M)                 M in w (forward until h/obstacle), s (backward), a|l (turn left 90),
//                                           d|r (turn right 90), h (halt)
//   request/dispatch setdirection: dir(D) D in up|down|left|right -> reply setdirectiondone: dir(D)
//                                           (a request only) or setdirectionfailed: dir(D)
//   request  getrobotstate: getrobotstate(X) -> reply robotstate: robotstate(pos(X,Y),DIR)
//   request  getenvmap: getenvmap(X)     -> reply envmap: envmap(ROWS) rows joined by '/', 'r' = robot
//   request  engage: engage(OWNER,STEPTIME) -> reply engagedone: engagedone(OWNER) | engagerefused: engagerefused(OWNER)
//   dispatch disengage: disengage(OWNER)
//   event    alarm(X)                    halts at once: the running command ends failed, the speed is ramped
//                                        down at the drives' braking rate (1.5 a_dec, yaw at alpha), and
//                                        the holding brake closes once the ramp is down
// PLANDONE / PLANTODO are move strings over w (one cell), l, r (90-deg turns); "n" when empty.
// A blocked cell ahead: the robot waits up to obstacle_wait_s for it to clear, then fails.
// A drive that does not follow its set point (a stalled motor, the chassis pressed against
// something) for drive_fault_s: the robot brakes at once and the running command ends failed
// (moverobotfailed / setdirectionfailed / stepfailed(..,drive_fault)), instead of driving on with
// one wheel and sweeping the hold. So does a turn in place whose centre drifts by turn_drift_m.
// A later command tries again (the fault may have cleared).
//
// tick(view, out): at the controller's period; reads encoders, gyro, localisation fix, the front
// range finder; writes the wheel-speed set points. Pose estimate: encoder odometry with gyro
// heading, corrected by each localisation fix (complementary filter). Units SI; hold frame.
#include <optional>
#include <string>
#include <vector>

#include "robot/params.hpp"
#include "robot/planner.hpp"
#include "sim/bus.hpp"
#include "sim/controller.hpp"

namespace cargotwin::robot {

struct BasicRobotConfig {
  GridMap map;
  GridCell start;
  Dir start_dir = Dir::down;
  RobotParams params;
  double v_max_m_s = 0.5;
  double a_acc_m_s2 = 0.8;
  double a_dec_m_s2 = 0.45;          // within what the drives can brake with a 500 kg load
  double omega_max_rad_s = 1.6;
  double alpha_rad_s2 = 3.0;
  double obstacle_wait_s = 3.0;
  double fix_gain = 0.25;  // share of each localisation fix's innovation taken into the estimate
  // wheel slip: over slip_window_s the encoders' distance and the fixes' distance disagree by more
  // than slip_abs_m + slip_rel * |fix distance|; then for slip_hold_s the robot drives gently
  double slip_window_s = 0.5, slip_abs_m = 0.03, slip_rel = 0.25, slip_hold_s = 3.0;
  double slip_v_max_m_s = 0.15, slip_a_dec_m_s2 = 0.15;
  double stop_margin_m = 0.02;  // emergency stop: anything closer than this in front of the chassis
  // drive fault: a wheel turning at less than drive_follow of a set point above drive_min_rad_s
  // (in the set point's direction) for drive_fault_s. Slip (a wheel spinning faster) is not one.
  double drive_fault_s = 0.5, drive_follow = 0.5, drive_min_rad_s = 1.0;
  // a turn in place whose chassis centre drifts further than this is a drive fault too
  double turn_drift_m = 0.05;
};

class BasicRobot final : public sim::Actor {
 public:
  explicit BasicRobot(BasicRobotConfig cfg);
  const std::string& name() const override { return name_; }
  void on_message(const sim::Message& m, sim::Bus& bus) override;
  void tick(const sim::SensorView& v, double dt, sim::Commands& out, sim::Bus& bus);

  // the estimate (what the robot believes), hold frame
  double x() const { return x_; }
  double y() const { return y_; }
  double yaw() const { return yaw_; }
  GridCell cell() const;
  Dir dir() const;
  bool busy() const { return !prims_.empty() || mode_ != Mode::idle; }
  bool halted() const { return halted_; }
  bool slipping() const { return t_ < slip_until_; }
  int drive_faults() const { return drive_faults_; }  // commands ended by a drive fault so far
  std::string task() const;

 private:
  enum class Mode { idle, moverobot, step, cmd, setdirection };
  struct Prim {
    enum Kind { straight, turn, drive, wait } kind = straight;
    double tx = 0, ty = 0;     // straight: target point
    double dir_yaw = 0;        // straight: the line's heading; turn: the target heading
    int cells = 0;             // straight: cells covered (for PLANDONE)
    double duration = 0;       // drive/wait: s; drive: speed sign in speed
    double speed = 0;
  };
  void start_moverobot(GridCell target, const std::string& requester, sim::Bus& bus);
  void finish(bool ok, const std::string& cause, sim::Bus& bus);
  void halt();
  // a drive that does not do what it is told: the command fails drive_fault and the brake closes now
  void drive_fault(sim::Bus& bus, sim::Commands& out);
  void begin_prim();  // the current primitive starts now, from the estimated pose
  void estimate(const sim::SensorView& v, double dt);
  std::string map_text() const;

  BasicRobotConfig cfg_;
  std::string name_ = "basicrobot";
  // estimate
  bool have_enc_ = false;
  double enc_l_ = 0, enc_r_ = 0;
  double x_, y_, yaw_;
  double v_est_ = 0, w_est_ = 0;
  // command state
  Mode mode_ = Mode::idle;
  std::string requester_;
  std::string request_id_;
  GridCell target_;
  std::string plan_, done_;   // the plan being executed and the moves already done
  std::vector<Prim> prims_;
  double prim_t0_ = 0;        // time the current primitive started
  double prim_x0_ = 0, prim_y0_ = 0;  // and where the robot was then (estimate), m
  double blocked_since_ = -1;
  int settle_ = 0;
  int cells_counted_ = 0;     // cells of the current straight already counted in done_
  double v_cmd_ = 0, w_cmd_ = 0;
  bool halted_ = false;
  bool brake_ = false;
  bool stopping_ = false;     // an alarm's controlled stop is ramping the speed down
  double t_ = 0;
  double step_t0_ = 0;
  std::string engaged_by_;
  // slip detection: recent fixes and the encoder distance at each
  struct FixMark {
    double t, x, y, enc_s;
  };
  std::vector<FixMark> fixes_;
  double enc_s_ = 0;          // accumulated encoder distance, m
  double slip_until_ = -1;
  // drive fault detection: the last set points, the measured wheel speeds, since when one lags
  double sp_l_ = 0, sp_r_ = 0, w_l_ = 0, w_r_ = 0;
  double lag_since_ = -1;
  int drive_faults_ = 0;
};

}  // namespace cargotwin::robot
