#pragma once
// The differential-drive robot's parameters, in one place. SI units. Body frame: x forward, y left,
// z up, origin on the floor below the midpoint of the wheel axle.
//
// Why rigid bodies + hinges (not btMultiBody): the container must sit on the deck as a separate
// body whose weight loads the chassis through contact, and the gripper is a joint between two free
// bodies; rigid bodies keep every piece (chassis, wheels, container, fixtures) in one solver with
// one contact model, and 20 solver iterations at 240 Hz hold the 5:1 container/robot mass ratio.
// The tyre contact is a sphere of the wheel's radius (the crown of a round tyre): a stable single
// contact point, the same rolling radius as a cylinder.
namespace cargotwin::robot {

struct RobotParams {
  // chassis: a round body (it turns in place inside its cell) with a square roller deck on top
  double chassis_radius_m = 0.20;
  double chassis_bottom_m = 0.04;     // ground clearance
  double chassis_top_m = 0.20;
  double chassis_mass_kg = 120;       // frame, batteries, drives
  double deck_half_m = 0.14;          // square deck plate, half side (its corners stay inside the round body)
  double deck_thickness_m = 0.02;     // deck top = chassis_top + thickness = 0.22 m
  double deck_friction = 0.0;         // roller deck: the gripper, not friction, holds the load sideways
  // drive wheels (hub motors with solid tyres)
  double wheel_radius_m = 0.075;
  double wheel_half_track_m = 0.12;   // wheel centre to robot centre line
  double wheel_mass_kg = 10;
  double rotor_inertia_kgm2 = 0.25;   // the motor's rotor seen through its gearbox, added about the axle
  double wheel_friction = 1.0;        // combined with the floor's friction by product
  // casters: ball transfer units front and back, each on a sprung mount (a caster with a
  // preloaded spring and a damper, as sprung AGV casters are built), so the robot stands on four
  // contacts at any payload. The drive wheels stay on rigid axles: they set the ride height, and the
  // casters' springs only hold pitch, which an unsprung caster 3 mm above the floor let a top-heavy
  // (loaded) robot rock in: it fell onto a caster and off it again during a halt (1-2.5 cm/s kicks).
  // The caster ball is massless: its spring-damper force on the chassis is computed each step
  // (Robot::physics_step) against the hold's flat floor (z = 0), like a ray-cast wheel; a stiff spring
  // on a light body inside the solver rang (session 4's sprung axles).
  double caster_radius_m = 0.025;
  double caster_offset_m = 0.15;      // along x, front and back
  double caster_friction = 0.02;      // ball transfer units: a little rolling resistance
  // preload: each caster presses on the floor with this at the ride height, empty or loaded; the
  // empty robot's 1373 N then leaves 2 x 437 N on the drive wheels, whose grip 0.8 x 437 = 349 N stays
  // above the motor's stall force (20 N*m / 0.075 m = 267 N): a full-torque start does not spin them
  double caster_preload_n = 250;
  // stiffness: pitch about the axle is held by 2 k L^2 = 54 kN*m/rad (L = caster_offset_m); a
  // 500 kg container's centre 0.295 m above the axle tips it with m g h = 1.45 kN*m/rad. A softer
  // mount (300-600 N/mm) stored the stop's pitch and gave it back as a roll of the braked robot at
  // 1-3 cm/s (the wheels turn with the chassis); at 1200 N/mm a 1 m/s^2 stop at 500 kg (185 N*m)
  // pitches it 3.5 mrad, 0.5 mm at a caster. Explicit at 240 Hz: the empty chassis' pitch
  // (3.5 kg*m^2) at 124 rad/s is 0.52 rad a step
  double caster_spring_n_per_m = 1.2e6;
  // damping: the empty robot's pitch at a damping ratio of 0.78 (2 c L^2 = 675 N*m*s/rad against
  // 2 sqrt(K I) = 870), the loaded one's (51 kg*m^2) at 0.2; explicit, c dt / I = 0.8 (< 1: no
  // step-to-step sign flip)
  double caster_damping_n_s_per_m = 15000;
  // the bump stop: the caster's housing (the rigid sphere of the caster's radius) this far above the
  // floor at the ride height, as before the suspension; it carries load only past the spring's
  // travel (a heavy container at the deck's edge during a gripper stroke). 5 mm let the deck's edge
  // dip below the slot's roller bed (6 mm lower) and jam a 460 kg release
  double caster_lift_m = 0.003;
  // the ball's rolling resistance (caster_friction x load) is Coulomb, opposing the contact's
  // velocity, with a linear ramp below this speed (a force computed outside the solver has no
  // sticking state; the ramp keeps it from flipping sign every step at rest)
  double caster_roll_ramp_m_s = 0.01;
  // motors: torque limit at stall, falling linearly to zero at no-load speed (motoring quadrant);
  // braking may use the full stall torque at any speed
  double motor_stall_torque_nm = 20;
  double motor_noload_speed_rad_s = 12;  // 0.9 m/s at the tyre
  double brake_torque_nm = 60;         // the fail-safe holding brake of each wheel
  double brake_stiffness = 600;        // N*m/rad about the angle where it engaged
  double brake_damping = 60;           // N*m per rad/s (20 let a braked 500 kg robot ring at 1-2 cm/s)
  double drive_kp = 30;                  // wheel-speed loop, N*m per rad/s
  double drive_ki = 90;                  // N*m per rad
  // wheel encoders
  int encoder_ticks_per_rev = 4096;
  // gyro and localisation fix (an indoor positioning system + IMU heading)
  double gyro_noise_rad_s = 0.002;
  double fix_hz = 10;
  double fix_pos_sigma_m = 0.004;
  double fix_yaw_sigma_rad = 0.003;
  // forward range finder, at bumper height
  double front_range_height_m = 0.12;
  double front_range_max_m = 1.5;
  double front_range_sigma_m = 0.003;
  // the gripper: a 2-axis servo clamp that slides a container along the deck's rollers
  double gripper_reach_m = 0.5;        // from the deck centre to the cell in front (one cell)
  // the stroke is a rest-to-rest quintic (minimum-jerk shape: its acceleration, and so the force on the
  // braked chassis, starts and ends at zero), whose peak speed is this; its mean is 0.53 of it, and a
  // 0.5 m stroke takes 2.7 s (about what the former 0.25 m/s trapezoid with its slow approach took)
  double gripper_speed_m_s = 0.35;
  // the stroke's peak acceleration, and the deceleration of a stroke stopped by a hold: at most this,
  // and at most the drive's thrust over the container's mass (225 N, half the servo's force: 0.45 m/s^2
  // at 500 kg; the bed's rolling resistance, 2% of the weight, stays within the servo's force on top)
  double gripper_accel_m_s2 = 1.0;
  double gripper_thrust_n = 225;
  // holds 500 kg through the hardest stop (1.5 a_dec = 0.675 m/s^2 needs 340 N; at 250 N a heavy
  // container slid in the clamp and jolted the braked robot), a third of the braked wheels' grip.
  // That grip is only there because the clamp leaves the container's pitch and roll free
  // (hold/hold_world.hpp): a rigid pitch lock let a container resting across a bed's edge lever the
  // chassis onto a caster and take the tyres' load, and so their grip, down to 180 N
  double gripper_max_force_n = 450;
};

}  // namespace cargotwin::robot
