#pragma once
// The differential-drive robot as hardware: bodies and joints in the World, motor drives, encoders,
// gyro, localisation fix and forward range finder. No logic: the basicrobot layer (basicrobot.hpp)
// reads the sensors through SensorView and writes wheel-speed set points.
//
// physics_step() runs every physics step (the motor drives' own loop): it turns the set points into
// wheel torques (torque limited, falling with speed), applied to each wheel with the reaction on the
// chassis. Nothing else moves the robot.
// sense() fills the robot's part of a SensorView; ground truth (truth()) is for the recorder and
// the invariant monitor only, never for controllers.
#include <cstdint>
#include <random>

#include "robot/params.hpp"
#include "sim/controller.hpp"
#include "sim/world.hpp"

namespace cargotwin::robot {

enum class Wheel { left = 0, right = 1 };

struct RobotTruth {
  double x_m = 0, y_m = 0, yaw_rad = 0;  // hold frame
  double v_mps = 0;                      // chassis speed along its heading (signed)
  double speed_mps = 0;                  // |horizontal velocity|
  double omega_rad_s = 0;                // hold-frame yaw rate
  double wheel_rad_s[2] = {0, 0};        // wheel speeds relative to the chassis, forward positive
  double wheel_torque_nm[2] = {0, 0};    // last applied motor torque
  double tilt_rad = 0;                   // angle between the chassis z axis and vertical
  double caster_load_n[2] = {0, 0};      // front, back: the sprung casters' last floor force
};

// The two wheels' motor drives and holding brakes as a law, with no world in it: from a wheel's
// speed relative to the chassis and the commands, its axle torque for the next step. Robot applies
// it in Bullet; bench/twin_bench applies the same law to its MuJoCo model of the robot.
struct DriveLaw {
  double angle[2] = {0, 0};          // integrated true wheel angle, rad
  double integral[2] = {0, 0};       // drive loop integrators
  bool braking[2] = {false, false};  // the holding brake was closed in the last step
  double brake_angle[2] = {0, 0};    // the angle the brake's spring holds
  // wheel i (0 left, 1 right) turning at w rad/s: a PI speed loop with anti-windup inside the
  // torque envelope (motoring falls linearly with speed, braking may use the stall torque), times
  // scale (a motor fault); with cmd.brake the holding brake instead, a torque-limited spring-damper
  // about the angle where it engaged, independent of the motor and its faults
  double torque(const RobotParams& p, int i, double w, const sim::Commands& cmd, double dt, double scale = 1.0);
};

class Robot {
 public:
  Robot(sim::World& world, const RobotParams& p, double x_m, double y_m, double yaw_rad, std::uint64_t seed);

  void physics_step(const sim::Commands& cmd);
  void sense(sim::SensorView& v);   // call once per controller tick, at v.t
  RobotTruth truth() const;

  // fault injection: tyre friction and motor torque scale of one wheel
  void set_wheel_friction(Wheel w, double mu);
  void restore_wheel_friction(Wheel w);
  void set_torque_scale(Wheel w, double s) { torque_scale_[static_cast<int>(w)] = s; }

  sim::BodyId chassis() const { return chassis_; }
  sim::BodyId wheel(Wheel w) const { return wheels_[static_cast<int>(w)]; }
  double wheel_angle(Wheel w) const { return drive_.angle[static_cast<int>(w)]; }  // true, rad
  const RobotParams& params() const { return p_; }
  double deck_top_m() const { return p_.chassis_top_m + p_.deck_thickness_m; }
  std::vector<sim::BodyId> bodies() const { return {chassis_, wheels_[0], wheels_[1]}; }

 private:
  double wheel_speed(int i) const;  // relative to the chassis, forward positive, rad/s
  void caster_forces();             // the sprung casters' spring-damper and rolling resistance
  sim::World& world_;
  RobotParams p_;
  sim::BodyId chassis_;
  sim::BodyId wheels_[2];
  DriveLaw drive_;
  double torque_[2] = {0, 0};
  double caster_load_[2] = {0, 0};
  double torque_scale_[2] = {1, 1};
  double next_fix_t_ = 0;
  std::mt19937_64 rng_;
  std::normal_distribution<double> unit_{0.0, 1.0};
};

}  // namespace cargotwin::robot
