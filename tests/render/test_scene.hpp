#pragma once
// A hand-built tf25-like SceneView for the render tests: 7 x 6 cells of 0.5 m, walls with the
// IOPort opening at cell (0, 5), five slot boxes, HOME at (0, 0), a sonar with its beam, an LED,
// a container waiting at the IOPort and the robot (chassis, two wheels, a caster).
#include <cmath>
#include <numbers>
#include <string>

#include "sim/scene.hpp"

namespace cargotwin::render::test {

inline sim::VisualBody box(sim::BodyRole role, double cx, double cy, double cz, double hx, double hy, double hz,
                           sim::Rgba c, const std::string& label = "") {
  sim::VisualBody b;
  b.shape = sim::Shape::box;
  b.role = role;
  b.pos = {cx, cy, cz};
  b.half = {hx, hy, hz};
  b.color = c;
  b.label = label;
  return b;
}

// quaternion (x, y, z, w) of a rotation by angle a about the unit axis (ax, ay, az)
inline std::array<double, 4> axis_angle(double ax, double ay, double az, double a) {
  const double s = std::sin(a / 2);
  return {ax * s, ay * s, az * s, std::cos(a / 2)};
}

inline std::array<double, 4> qmul(const std::array<double, 4>& p, const std::array<double, 4>& q) {
  return {p[3] * q[0] + p[0] * q[3] + p[1] * q[2] - p[2] * q[1], p[3] * q[1] - p[0] * q[2] + p[1] * q[3] + p[2] * q[0],
          p[3] * q[2] + p[0] * q[1] - p[1] * q[0] + p[2] * q[3], p[3] * q[3] - p[0] * q[0] - p[1] * q[1] - p[2] * q[2]};
}

struct SceneParams {
  double robot_col = 0, robot_row = 0;  // cell coordinates (fractions allowed)
  double robot_yaw = 0;                 // rad, hold frame (0 = facing +x)
  double wheel_angle = 0;               // rad, spin of both wheels
  sim::Rgba chassis{0.88f, 0.90f, 0.95f, 1};
  sim::Rgba slot_color{0.27f, 0.50f, 0.22f, 1};
  sim::Rgba slot1_color{0.27f, 0.50f, 0.22f, 1};
  bool slot_labels = true;
  bool led_on = true;
  enum class Container { none, ioport, robot } container = Container::robot;  // where PID 17 is
};

inline sim::SceneView tf25_scene(const SceneParams& p = {}) {
  sim::SceneView s;
  s.cols = 7;
  s.rows = 6;
  s.cell_m = 0.5;
  s.hold_w_m = 3.5;
  s.hold_h_m = 3.0;
  const double t = 0.1, wh = 0.4;  // wall thickness and height, m
  const sim::Rgba floor_c{0.66f, 0.72f, 0.40f, 1}, wall_c{0.38f, 0.60f, 0.29f, 1};
  s.bodies.push_back(box(sim::BodyRole::floor, 1.75, 1.5, -0.025, 1.75 + t, 1.5 + t, 0.025, floor_c));
  // walls: back, left, right, and the front wall with the IOPort opening at column 0
  s.bodies.push_back(box(sim::BodyRole::wall, 1.75, -t / 2, wh / 2, 1.75 + t, t / 2, wh / 2, wall_c));
  s.bodies.push_back(box(sim::BodyRole::wall, -t / 2, 1.5, wh / 2, t / 2, 1.5 + t, wh / 2, wall_c));
  s.bodies.push_back(box(sim::BodyRole::wall, 3.5 + t / 2, 1.5, wh / 2, t / 2, 1.5 + t, wh / 2, wall_c));
  s.bodies.push_back(box(sim::BodyRole::wall, (0.5 + 3.5) / 2, 3.0 + t / 2, wh / 2, 1.5, t / 2, wh / 2, wall_c));
  // HOME and IOPort floor marks
  s.bodies.push_back(box(sim::BodyRole::home, 0.25, 0.25, 0.002, 0.23, 0.23, 0.002, {0.93f, 0.86f, 0.50f, 1}, "HOME"));
  s.bodies.push_back(box(sim::BodyRole::ioport, 0.25, 2.75 + t / 2, 0.002, 0.23, 0.25 + t / 2, 0.002, {0.90f, 0.86f, 0.62f, 1}, "IOPORT"));
  // slot boxes
  // named as in the tf25 picture: SLOT1, SLOT2 at the back, SLOT5 on the right, SLOT3, SLOT4 in front
  const int cells[5][2] = {{2, 1}, {3, 1}, {2, 3}, {3, 3}, {4, 2}};
  for (int i = 0; i < 5; ++i) {
    const double cx = (cells[i][0] + 0.5) * 0.5, cy = (cells[i][1] + 0.5) * 0.5;
    s.bodies.push_back(box(sim::BodyRole::slot, cx, cy, 0.25, 0.22, 0.22, 0.25, i == 0 ? p.slot1_color : p.slot_color,
                           p.slot_labels ? "SLOT" + std::to_string(i + 1) : ""));
  }
  // sonar on the back wall above column 1, its beam down the column, and the LED
  s.bodies.push_back(box(sim::BodyRole::sonar, 0.75, -0.02, 0.3, 0.09, 0.04, 0.06, {0.95f, 0.50f, 0.20f, 1}));
  sim::Beam beam;
  beam.from = {0.75, 0.02, 0.3};
  beam.to = {0.75, 1.45, 0.3};
  beam.color = {1.0f, 0.2f, 0.15f, 0.9f};
  s.beams.push_back(beam);
  sim::VisualBody led;
  led.shape = sim::Shape::sphere;
  led.role = sim::BodyRole::led;
  led.pos = {3.1, -0.05, wh + 0.05};
  led.half = {0.05, 0.05, 0.05};
  led.emissive = p.led_on;
  led.color = p.led_on ? sim::Rgba{1.0f, 0.25f, 0.1f, 1} : sim::Rgba{0.35f, 0.12f, 0.1f, 1};
  s.bodies.push_back(led);
  if (p.container == SceneParams::Container::ioport)
    s.bodies.push_back(box(sim::BodyRole::container, 0.25, 2.75, 0.15, 0.15, 0.15, 0.15, {0.90f, 0.48f, 0.14f, 1}, "17"));

  // the robot: chassis, two driven wheels (axis along the robot's y), a front caster
  const double rx = (p.robot_col + 0.5) * 0.5, ry = (p.robot_row + 0.5) * 0.5;
  const double c = std::cos(p.robot_yaw), sn = std::sin(p.robot_yaw);
  const auto yaw_q = axis_angle(0, 0, 1, p.robot_yaw);
  auto at = [&](double lx, double ly) { return std::array<double, 2>{rx + c * lx - sn * ly, ry + sn * lx + c * ly}; };
  sim::VisualBody chassis = box(sim::BodyRole::chassis, rx, ry, 0.1, 0.16, 0.11, 0.05, p.chassis);
  chassis.quat = yaw_q;
  s.bodies.push_back(chassis);
  for (int side = -1; side <= 1; side += 2) {
    const auto w = at(-0.03, side * 0.14);
    sim::VisualBody wheel;
    wheel.shape = sim::Shape::cylinder;
    wheel.role = sim::BodyRole::wheel;
    wheel.pos = {w[0], w[1], 0.06};
    wheel.half = {0.06, 0.06, 0.02};
    // local z -> the robot's y axis, then the spin about it
    wheel.quat = qmul(yaw_q, qmul(axis_angle(1, 0, 0, -std::numbers::pi / 2), axis_angle(0, 0, 1, p.wheel_angle)));
    wheel.color = {0.12f, 0.12f, 0.13f, 1};
    s.bodies.push_back(wheel);
  }
  if (p.container == SceneParams::Container::robot) {
    sim::VisualBody load = box(sim::BodyRole::container, rx, ry, 0.15 + 0.1, 0.1, 0.1, 0.1, {0.90f, 0.48f, 0.14f, 1}, "17");
    load.quat = yaw_q;
    s.bodies.push_back(load);
  }
  sim::VisualBody caster;
  caster.shape = sim::Shape::sphere;
  caster.role = sim::BodyRole::caster;
  const auto cp = at(0.12, 0);
  caster.pos = {cp[0], cp[1], 0.025};
  caster.half = {0.025, 0.025, 0.025};
  caster.color = {0.55f, 0.55f, 0.6f, 1};
  s.bodies.push_back(caster);
  s.robot_x = rx;
  s.robot_y = ry;
  s.robot_yaw_rad = p.robot_yaw;

  // the HUD model
  sim::Hud& h = s.hud;
  h.t = 42.5;
  h.scenario = "tf25 demo";
  h.load_kg = 145;
  h.max_load_kg = 500;
  using sim::SlotStatus;
  h.slots = {{"SLOT1", SlotStatus::occupied, 17, 40.0}, {"SLOT2", SlotStatus::free, 0, 0}, {"SLOT3", SlotStatus::reserved, 0, 0},
             {"SLOT4", SlotStatus::occupied, 9, 105.0}, {"SLOT5", SlotStatus::full, 0, 0}};
  h.led_on = p.led_on;
  h.sonar_cm = 143.0;
  h.dfree_cm = 30;
  h.robot_task = "carrying PID 17 to SLOT1";
  h.last_messages = {"msg(load_product,request,client,cargoservice,product(17),41)",
                     "msg(slot_reserved,reply,cargoservice,client,slot(SLOT1),42)",
                     "msg(moverobot,request,cargorobot,basicrobot,moverobot(0,5),43)",
                     "msg(moverobotdone,reply,basicrobot,cargorobot,done(0,5),44)",
                     "msg(sonardata,event,sonar,none,distance(143),45)"};
  return s;
}

}  // namespace cargotwin::render::test
