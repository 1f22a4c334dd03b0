#include "robot/ddr.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace cargotwin::robot {

namespace {
constexpr double pi = std::numbers::pi;
}

Robot::Robot(sim::World& world, const RobotParams& p, double x, double y, double yaw, std::uint64_t seed)
    : world_(world), p_(p), rng_(seed) {
  // chassis: body origin on the floor below the axle midpoint; the body's mass centre is there too
  // (Bullet puts the centre of mass at the body origin), which is low, as batteries make it.
  sim::BodyDef c;
  c.name = "robot.chassis";
  const double body_half_h = 0.5 * (p.chassis_top_m - p.chassis_bottom_m);
  c.parts.push_back({sim::ShapePart::cylinder_z, {p.chassis_radius_m, p.chassis_radius_m, body_half_h},
                     {0, 0, p.chassis_bottom_m + body_half_h}});
  c.parts.push_back({sim::ShapePart::box, {p.deck_half_m, p.deck_half_m, 0.5 * p.deck_thickness_m},
                     {0, 0, p.chassis_top_m + 0.5 * p.deck_thickness_m}});
  c.parts.push_back({sim::ShapePart::sphere, {p.caster_radius_m, p.caster_radius_m, p.caster_radius_m},
                     {p.caster_offset_m, 0, p.caster_radius_m + p.caster_lift_m}, p.caster_friction});
  c.parts.push_back({sim::ShapePart::sphere, {p.caster_radius_m, p.caster_radius_m, p.caster_radius_m},
                     {-p.caster_offset_m, 0, p.caster_radius_m + p.caster_lift_m}, p.caster_friction});
  c.mass = p.chassis_mass_kg;
  // solid cylinder about its own centre, shifted to the body origin on the floor (parallel axes)
  const double r2 = p.chassis_radius_m * p.chassis_radius_m;
  const double h = 2 * body_half_h;
  const double zc = p.chassis_bottom_m + body_half_h;
  const double ixx = p.chassis_mass_kg * (3 * r2 + h * h) / 12.0 + p.chassis_mass_kg * zc * zc;
  c.inertia = sim::Vec3{ixx, ixx, 0.5 * p.chassis_mass_kg * r2};
  c.pos = {x, y, 0.0};
  c.yaw = yaw;
  c.friction = p.deck_friction;  // the deck: rollers (the casters have their own friction)
  chassis_ = world.add_body(c);

  // wheels, hinged to the chassis about the body's y axis
  for (int i = 0; i < 2; ++i) {
    const double side = i == 0 ? 1.0 : -1.0;  // left wheel at +y (body frame)
    sim::BodyDef w;
    w.name = i == 0 ? "robot.wheel_left" : "robot.wheel_right";
    w.parts.push_back({sim::ShapePart::sphere, {p.wheel_radius_m, p.wheel_radius_m, p.wheel_radius_m}, {0, 0, 0}});
    w.mass = p.wheel_mass_kg;
    const double iw = 0.5 * p.wheel_mass_kg * p.wheel_radius_m * p.wheel_radius_m;
    w.inertia = sim::Vec3{iw, iw + p.rotor_inertia_kgm2, iw};
    // place the wheel: chassis origin + yaw-rotated lateral offset (hold frame has y down: the
    // body's +y (left) is the hold's -y rotated by yaw)
    const double ly = side * p.wheel_half_track_m;
    w.pos = {x + std::sin(yaw) * ly, y - std::cos(yaw) * ly, p.wheel_radius_m};
    w.yaw = yaw;
    w.friction = p.wheel_friction;
    // no friction anchor, braked or not: an anchored point stays where the brake closed while the
    // sphere rolls on under the braked robot's pitch; a second point joins it, the two fight, and
    // when the old one is dropped the strain kicks the chassis (1-3 cm/s, seen in the manifold's impulses)
    w.friction_anchor = false;
    // no gyroscopic term: most of the wheel's spin inertia is the rotor's reflected through the gearbox,
    // which resists the spin relative to the chassis only, and a wheel's gyroscopic torque is internal (the
    // axle carries it); Bullet's implicit gyroscopic step on this hinged body (axial inertia 10x the
    // others) slipped the tyres by 12% in a turn in place at 6 rad/s (bench/fidelity_bench)
    w.gyroscopic = false;
    // a tyre at 12 rad/s turns 3.75 mm on its crown per 240 Hz step: its contact keeps its warm start
    // over that (by Bullet's default of 1.6 mm it was new, and solved from zero, at every step above
    // 0.38 m/s: the loaded robot's floor load swung 2.9-8.5 kN at cruise and the casters' damping and
    // rolling resistance slowed it by 3%)
    w.contact_cache_m = 0.005;
    wheels_[i] = world.add_body(w);
    world.add_hinge(chassis_, wheels_[i], {0, side * p.wheel_half_track_m, p.wheel_radius_m}, {0, 0, 0}, {0, 1, 0}, {0, 1, 0});
  }
}

double Robot::wheel_speed(int i) const {
  // rolling forward (+x) is a positive rotation about the body's +y axis: v = R * w_y
  const sim::Vec3 ww = world_.angular_velocity_in(wheels_[i], chassis_);
  const sim::Vec3 wc = world_.angular_velocity_in(chassis_, chassis_);
  return ww[1] - wc[1];
}

double DriveLaw::torque(const RobotParams& p, int i, double w, const sim::Commands& cmd, double dt, double scale) {
  const double set = cmd.brake ? 0.0 : (i == 0 ? cmd.wheel_left_rad_s : cmd.wheel_right_rad_s);
  angle[i] += w * dt;
  // PI speed loop with anti-windup
  const double e = set - w;
  const double i_lim = p.motor_stall_torque_nm / std::max(p.drive_ki, 1e-9);
  integral[i] = std::clamp(integral[i] + e * dt, -i_lim, i_lim);
  double t = p.drive_kp * e + p.drive_ki * integral[i];
  // torque envelope: motoring falls linearly with speed; braking may use the stall torque
  const bool motoring = (t > 0) == (w > 0) && std::abs(w) > 1e-6;
  double t_max = motoring ? p.motor_stall_torque_nm * std::max(0.0, 1.0 - std::abs(w) / p.motor_noload_speed_rad_s)
                          : p.motor_stall_torque_nm;
  t = std::clamp(t, -t_max, t_max) * scale;
  if (cmd.brake) {
    // the holding brake: a friction brake on the axle, modelled as a stiff spring-damper about the
    // angle where it engaged, torque-limited
    if (!braking[i]) brake_angle[i] = angle[i];
    integral[i] = 0;
    t_max = p.brake_torque_nm;
    t = std::clamp(-p.brake_damping * w - p.brake_stiffness * (angle[i] - brake_angle[i]), -t_max, t_max);
    if (std::abs(t) >= t_max) brake_angle[i] = angle[i] + t / p.brake_stiffness;  // slipping brake: the spring does not wind up
  }
  braking[i] = cmd.brake;
  return t;
}

void Robot::caster_forces() {
  for (int i = 0; i < 2; ++i) {
    const double x = i == 0 ? p_.caster_offset_m : -p_.caster_offset_m;
    // the ball's centre at the ride height, on the chassis; the ball itself stays on the floor, so
    // the spring's compression grows as that point sinks below the ball's radius
    const sim::Vec3 c = world_.to_world(chassis_, {x, 0, p_.caster_radius_m});
    const sim::Vec3 v = world_.point_velocity(chassis_, {x, 0, p_.caster_radius_m});
    const double squeeze = p_.caster_preload_n / p_.caster_spring_n_per_m + p_.caster_radius_m - c[2];
    double n = 0;
    // the damper's force grows with the squeeze up to the preload's (as in a Hunt-Crossley contact):
    // a landing caster takes load smoothly instead of the damper's full force in one step
    const double ramp = std::min(1.0, squeeze * p_.caster_spring_n_per_m / p_.caster_preload_n);
    if (squeeze > 0) n = std::max(0.0, p_.caster_spring_n_per_m * squeeze - p_.caster_damping_n_s_per_m * ramp * v[2]);
    caster_load_[i] = n;
    if (n <= 0) continue;
    const double vh = std::hypot(v[0], v[1]);
    const double f = p_.caster_friction * n / std::max(vh, p_.caster_roll_ramp_m_s);
    // the floor pushes up under the ball and resists its rolling, at the contact point
    world_.apply_force(chassis_, {-f * v[0], -f * v[1], n}, {x, 0, 0});
  }
}

void Robot::physics_step(const sim::Commands& cmd) {
  caster_forces();
  // both wheels' speeds at the step's start, before either drive's impulse: an impulse moves the
  // chassis at once, so reading the second wheel after the first one's reaction would give it
  // another speed than the one the step starts with
  const double w[2] = {wheel_speed(0), wheel_speed(1)};
  for (int i = 0; i < 2; ++i) {
    const double t = drive_.torque(p_, i, w[i], cmd, world_.dt(), torque_scale_[i]);
    torque_[i] = t;
    // forward torque = about +y on the wheel, the reaction about -y on the chassis
    world_.apply_torque_in(wheels_[i], chassis_, {0, t, 0});
    world_.apply_torque_in(chassis_, chassis_, {0, -t, 0});
  }
}

void Robot::sense(sim::SensorView& v) {
  const double tick = 2 * pi / p_.encoder_ticks_per_rev;
  const auto l = static_cast<long long>(std::floor(drive_.angle[0] / tick));
  const auto r = static_cast<long long>(std::floor(drive_.angle[1] / tick));
  v.enc_left_ticks = l;
  v.enc_right_ticks = r;
  v.enc_left_rad = static_cast<double>(l) * tick;
  v.enc_right_rad = static_cast<double>(r) * tick;
  const auto tr = truth();
  v.gyro_z_rad_s = tr.omega_rad_s + p_.gyro_noise_rad_s * unit_(rng_);
  v.fix_fresh = false;
  if (v.t + 1e-9 >= next_fix_t_) {
    next_fix_t_ += 1.0 / p_.fix_hz;
    v.fix_fresh = true;
    v.fix_x_m = tr.x_m + p_.fix_pos_sigma_m * unit_(rng_);
    v.fix_y_m = tr.y_m + p_.fix_pos_sigma_m * unit_(rng_);
    v.fix_yaw_rad = tr.yaw_rad + p_.fix_yaw_sigma_rad * unit_(rng_);
  }
  // forward range finder at the chassis front, distance reported from the robot's centre
  const sim::Vec3 from = world_.to_world(chassis_, {p_.chassis_radius_m + 0.005, 0, p_.front_range_height_m});
  const sim::Vec3 dir = world_.to_world_dir(chassis_, {1, 0, 0});
  const double reach = p_.front_range_max_m - p_.chassis_radius_m;
  const sim::Vec3 to{from[0] + dir[0] * reach, from[1] + dir[1] * reach, from[2] + dir[2] * reach};
  const auto hit = world_.ray_cast(from, to, bodies());
  v.front_range_max_m = p_.front_range_max_m;
  v.front_range_m = hit.hit ? std::min(p_.front_range_max_m, p_.chassis_radius_m + 0.005 + hit.distance + p_.front_range_sigma_m * unit_(rng_))
                            : p_.front_range_max_m;
}

RobotTruth Robot::truth() const {
  RobotTruth t;
  const auto pose = world_.pose(chassis_);
  t.x_m = pose.pos[0];
  t.y_m = pose.pos[1];
  t.yaw_rad = pose.yaw;
  const auto v = world_.linear_velocity(chassis_);
  t.v_mps = v[0] * std::cos(pose.yaw) + v[1] * std::sin(pose.yaw);
  t.speed_mps = std::hypot(v[0], v[1]);
  t.omega_rad_s = world_.angular_velocity(chassis_)[2];
  for (int i = 0; i < 2; ++i) {
    t.wheel_rad_s[i] = wheel_speed(i);
    t.wheel_torque_nm[i] = torque_[i];
  }
  t.tilt_rad = std::acos(std::clamp(pose.up[2], -1.0, 1.0));
  for (int i = 0; i < 2; ++i) t.caster_load_n[i] = caster_load_[i];
  return t;
}

void Robot::set_wheel_friction(Wheel w, double mu) { world_.set_friction(wheels_[static_cast<int>(w)], mu); }
void Robot::restore_wheel_friction(Wheel w) { world_.set_friction(wheels_[static_cast<int>(w)], p_.wheel_friction); }

}  // namespace cargotwin::robot
