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
  // casters: frictionless ball transfer units front and back
  double caster_radius_m = 0.025;
  double caster_offset_m = 0.15;      // along x, front and back
  double caster_friction = 0.02;      // ball transfer units: a little rolling resistance
  double caster_lift_m = 0.003;       // casters ride just above the floor: the drive wheels carry the
                                      // weight (traction) and the casters only catch a pitch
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
  double gripper_speed_m_s = 0.25;
  // holds 500 kg through the hardest stop (1.5 a_dec = 0.675 m/s^2 needs 340 N; at 250 N a heavy
  // container slid in the clamp and jolted the braked robot), a third of the braked wheels' grip
  double gripper_max_force_n = 450;
};

}  // namespace cargotwin::robot
