// fidelity_bench: the robot's physics against closed-form expectations (docs/FIDELITY.md).
//
// The robot stands in a long corridor (a hold of its own: 30 x 3 cells, the IOPort at its west end,
// the robot at the pickup facing it), empty and with a container taken on board by the gripper, and
// is driven only as every controller drives it: wheel-speed set points and the brake in
// sim::Commands, which its motor drives turn into wheel torques (robot/ddr.hpp). Each figure is
// measured in the Bullet world and compared with the closed form built from robot/params.hpp (read
// from the world's own configuration, never copied), with the tolerance it must meet:
//   static loads   tyres (the solver's normal force), sprung casters, caster housings, the deck
//   sonar          the IOPort sonar, empty port and a container, vs the geometric distance
//   range finder   the robot's forward range vs the geometric distance to the port's face
//   turn in place  yaw rate vs r (wr - wl) / 2b, from the measured wheel speeds
//   acceleration   from 10% to 60% of cruise speed vs F = m a with the torque envelope, wheel and rotor inertia
//   cruise         speed vs the no-load speed less the casters' rolling resistance
//   wheel/chassis  r (wl + wr) / 2 vs the chassis speed, at cruise and while accelerating
//   braking        distance vs v^2 / 2d, d from the brake torque (or the tyres' grip when they lock)
//
// usage: fidelity_bench [--check] [--out FILE]
//   no option : the full sheet (longer windows) as Markdown on stdout, or into FILE
//   --check   : the short version for CTest: prints the sheet, exits 1 when a figure leaves its tolerance
// Exit: 0 every figure within its tolerance, 1 some figure is not, 2 bad command line.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "hold/hold_world.hpp"
#include "hold/layout.hpp"
#include "robot/ddr.hpp"
#include "robot/params.hpp"
#include "sim/controller.hpp"

using namespace cargotwin;

namespace {

constexpr double pi = std::numbers::pi;

// one checked figure: measured against expected, |measured - expected| <= tol
struct Figure {
  std::string what;
  double measured = 0, expected = 0, tol = 0;
  const char* unit = "";
  const char* fmt = "%.4f";
  std::string why;  // the reason for the tolerance (printed once per kind)
  bool pass() const { return std::isfinite(measured) && std::abs(measured - expected) <= tol; }
};

std::string num(const char* fmt, double v) {
  char b[64];
  std::snprintf(b, sizeof b, fmt, v);
  return b;
}

// the corridor: the IOPort in the west edge of the middle row, the robot at its pickup facing it,
// 14.5 m of free floor east of it (the loaded robot needs ~7 m to reach its cruise speed)
hold::LayoutDef corridor() {
  std::string free(30, '1');
  std::string mid = "X" + std::string(29, '1');
  const nlohmann::json j = {{"name", "fidelity-corridor"},
                            {"cell_m", 0.5},
                            {"map", {free, mid, free}},
                            {"home", {{"cell", {1, 1}}, {"facing", "left"}}},
                            {"ioport", {{"cell", {0, 1}}, {"pickup", {1, 1}}, {"facing", "left"}}},
                            {"slots", nlohmann::json::array()}};
  return hold::parse_layout(j, "<fidelity_bench corridor>", "");
}

// the robot in its world, stepped as the engine steps it: commands held between controller ticks
// (50 Hz), sensors read at the ticks
struct Rig {
  hold::HoldWorld hw;
  sim::Commands cmd;
  sim::SensorView view;
  sim::BodyId floor;
  int steps_per_tick;
  long long steps = 0;
  bool trace = std::getenv("FIDELITY_TRACE") != nullptr;  // a line every 12 steps on stderr (debugging)

  explicit Rig(const hold::HoldWorldConfig& hc) : hw(hc), steps_per_tick(static_cast<int>(std::lround(hc.physics_hz / 50.0))) {
    for (const auto& b : hw.world().bodies())
      if (hw.world().name(b) == "floor") floor = b;
  }
  const robot::RobotParams& p() const { return hw.config().robot; }
  double t() const { return hw.world().time(); }
  robot::RobotTruth truth() const { return hw.robot().truth(); }
  // one physics step (a sensor reading first when a controller tick falls on it); a gripper command
  // is edge-triggered: sent with one step only
  void step() {
    if (steps % steps_per_tick == 0) {
      view = {};
      view.t = t();
      hw.sense(view);
    }
    hw.physics_step(cmd);
    cmd.gripper = sim::GripperCommand::none;
    ++steps;
    if (trace && steps % 12 == 0) {
      const auto tr = truth();
      std::string touch;
      for (const auto& b : hw.world().contacts(hw.robot().chassis())) touch += hw.world().name(b) + " ";
      std::fprintf(stderr, "t=%.3f x=%.4f y=%.4f yaw=%.2f v=%.4f om=%.3f w=%.2f,%.2f T=%.1f,%.1f c=%.0f,%.0f tyre=%.0f,%.0f tilt=%.4f g=%s [%s]\n", t(), tr.x_m, tr.y_m,
                   tr.yaw_rad * 180 / pi, tr.v_mps, tr.omega_rad_s, tr.wheel_rad_s[0], tr.wheel_rad_s[1], tr.wheel_torque_nm[0], tr.wheel_torque_nm[1],
                   tr.caster_load_n[0], tr.caster_load_n[1], hw.world().contact_force(hw.robot().wheel(robot::Wheel::left), floor),
                   hw.world().contact_force(hw.robot().wheel(robot::Wheel::right), floor), tr.tilt_rad, sim::to_string(hw.gripper_state()), touch.c_str());
    }
  }
  void run(double s) {
    const long long n = std::llround(s * hw.config().physics_hz);
    for (long long i = 0; i < n; ++i) step();
  }
  void set_wheels(double l, double r, bool brake = false) {
    cmd.wheel_left_rad_s = l;
    cmd.wheel_right_rad_s = r;
    cmd.brake = brake;
  }
};

struct Options {
  bool check = false;
  std::string out;
};

// what each run measures, with its windows (the short version has shorter ones)
struct Windows {
  double settle_s, sonar_s, cruise_s;
};

// the masses and the closed forms' ingredients, read from the parameters
struct Design {
  double m_robot, m_total, J, M_eff, W, P, L, mu, rr, v0, v_ss, tau;
};

Design design(const robot::RobotParams& p, double payload_kg, double floor_friction, double g) {
  Design d{};
  d.m_robot = p.chassis_mass_kg + 2 * p.wheel_mass_kg;
  d.m_total = d.m_robot + payload_kg;
  const double r = p.wheel_radius_m;
  d.J = 0.5 * p.wheel_mass_kg * r * r + p.rotor_inertia_kgm2;  // one wheel about its axle, with the rotor
  d.M_eff = d.m_total + 2 * d.J / (r * r);                      // the wheels' and rotors' spin as mass
  d.W = d.m_total * g;
  d.P = p.caster_preload_n;
  d.L = p.caster_offset_m;
  d.mu = p.wheel_friction * floor_friction;
  d.rr = p.caster_friction * 2 * d.P;  // the casters' rolling resistance at their design load
  d.v0 = p.motor_noload_speed_rad_s * r;
  // M dv/dt = (2 Ts / r)(1 - v / v0) - rr: exponential approach to v_ss with time constant tau
  d.v_ss = d.v0 * (1 - d.rr * r / (2 * p.motor_stall_torque_nm));
  d.tau = r * d.M_eff * d.v0 / (2 * p.motor_stall_torque_nm);
  return d;
}

// the sonar head's face and the IOPort bed's top and east face, from the hold's fixtures
struct PortGeometry {
  double sonar_z = 0, bed_top = 0, bed_face_x = 0;
};
PortGeometry port_geometry(const hold::HoldWorld& hw) {
  PortGeometry g;
  const auto& L = hw.layout();
  const double cx = (L.ioport_cell.x + 0.5) * L.cell_m, cy = (L.ioport_cell.y + 0.5) * L.cell_m;
  g.sonar_z = 1e9;
  for (const auto& b : hw.fixture_boxes()) {
    const bool over = std::abs(b.pos[0] - cx) < 1e-6 && std::abs(b.pos[1] - cy) < 1e-6;
    if (b.role == sim::BodyRole::sonar && over) g.sonar_z = std::min(g.sonar_z, b.pos[2] - b.half[2]);
    if (b.role == sim::BodyRole::ioport && over) {
      g.bed_top = b.pos[2] + b.half[2];
      g.bed_face_x = b.pos[0] + b.half[0];
    }
  }
  return g;
}

struct Sheet {
  std::vector<std::pair<std::string, std::vector<Figure>>> runs;
  std::vector<std::string> notes;
  bool pass() const {
    for (const auto& [_, fs] : runs)
      for (const auto& f : fs)
        if (!f.pass()) return false;
    return true;
  }
};

// the mean of the fresh sonar readings and of the range finder over s seconds at rest
struct Readings {
  double sonar_cm = 0, range_m = 0;
  int n_sonar = 0, n_range = 0;
};
Readings read_sensors(Rig& rig, double s) {
  Readings r;
  const long long n = std::llround(s * rig.hw.config().physics_hz);
  for (long long i = 0; i < n; ++i) {
    const bool tick = rig.steps % rig.steps_per_tick == 0;
    rig.step();
    if (!tick) continue;
    if (rig.view.sonar_fresh && rig.view.sonar_valid) {
      r.sonar_cm += rig.view.sonar_cm;
      ++r.n_sonar;
    }
    r.range_m += rig.view.front_range_m;
    ++r.n_range;
  }
  r.sonar_cm /= std::max(1, r.n_sonar);
  r.range_m /= std::max(1, r.n_range);
  return r;
}

// the static loads over s seconds at rest (mean of every step)
struct Loads {
  double tyre[2] = {0, 0}, caster[2] = {0, 0}, housing = 0, deck = 0;
  double sink = 0;  // how far the chassis' axle is below its design height r (tyre sink + the axle joints' sag)
};
Loads weigh(Rig& rig, double s, std::optional<sim::BodyId> container) {
  Loads l;
  auto& w = rig.hw.world();
  const auto& rb = rig.hw.robot();
  const long long n = std::llround(s * rig.hw.config().physics_hz);
  for (long long i = 0; i < n; ++i) {
    rig.step();
    for (int k = 0; k < 2; ++k) {
      l.tyre[k] += w.contact_force(rb.wheel(static_cast<robot::Wheel>(k)), rig.floor);
      l.caster[k] += rig.truth().caster_load_n[k];
    }
    l.housing += w.contact_force(rb.chassis(), rig.floor);
    if (container) l.deck += w.contact_force(*container, rb.chassis());
    l.sink += rig.p().wheel_radius_m - w.to_world(rb.chassis(), {0, 0, rig.p().wheel_radius_m})[2];
  }
  l.sink /= static_cast<double>(n);
  const double dn = static_cast<double>(n);
  for (int k = 0; k < 2; ++k) {
    l.tyre[k] /= dn;
    l.caster[k] /= dn;
  }
  l.housing /= dn;
  l.deck /= dn;
  return l;
}

const char* why_load =
    "the tyres and the housings are rigid contacts, the casters springs at the ride height the tyres and axles set: a "
    "chassis lower by s (a tyre's sink, an axle joint's sag) moves k s of load from the tyres to each caster; 2% of the "
    "weight on a contact (0.02 mm empty, 0.1 mm loaded) covers the solver's residue, and the contacts' sum must be the "
    "weight within 0.5%";

std::vector<Figure> static_figures(Rig& rig, const Design& d, double payload_kg, std::optional<sim::BodyId> container,
                                   const Windows& win) {
  std::vector<Figure> f;
  const Loads l = weigh(rig, win.settle_s, container);
  const auto& w = rig.hw.world();
  const double g = 9.81;
  // the payload's moment about the axle shifts load between the casters (their springs hold pitch):
  // front - back = m g x / L, where x is the container's centre ahead of the axle
  double x_c = 0;
  if (container) {
    const auto cp = w.pose(*container).pos;
    const auto rp = w.pose(rig.hw.robot().chassis());
    x_c = (cp[0] - rp.pos[0]) * std::cos(rp.yaw) + (cp[1] - rp.pos[1]) * std::sin(rp.yaw);
  }
  const double shift = payload_kg * g * x_c / (2 * d.L);
  const double caster_exp[2] = {d.P + shift, d.P - shift};
  const double tyre_exp = (d.W - 2 * d.P) / 2;
  const double tol = 0.02 * d.W;
  const char* side[2] = {"left", "right"};
  const char* end[2] = {"front", "back"};
  for (int k = 0; k < 2; ++k)
    f.push_back({std::string("static load, ") + side[k] + " tyre", l.tyre[k], tyre_exp, tol, "N", "%.1f", why_load});
  for (int k = 0; k < 2; ++k)
    f.push_back({std::string("static load, ") + end[k] + " caster (spring)", l.caster[k], caster_exp[k], tol, "N", "%.1f", why_load});
  f.push_back({"static load, caster housings (bump stops)", l.housing, 0.0, tol, "N", "%.1f", why_load});
  const double sum = l.tyre[0] + l.tyre[1] + l.caster[0] + l.caster[1] + l.housing;
  f.push_back({"static load, sum of the floor contacts vs the weight", sum, d.W, 0.005 * d.W, "N", "%.1f", why_load});
  // the ride height the casters' preload was set for: the tyres on the floor's surface
  f.push_back({"ride height: the chassis' axle below its design height (tyres' sink + axle joints' sag)", l.sink * 1000, 0.0,
               0.02 * d.W / rig.p().caster_spring_n_per_m * 1000, "mm", "%.4f",
               "the design's statics hold at the ride height where each caster's spring carries its preload; a chassis lower "
               "by s moves k s from the tyres to each caster: the height that moves 2% of the weight"});
  if (container)
    f.push_back({"static load, the container on the deck", l.deck, payload_kg * g, 0.005 * payload_kg * g, "N", "%.1f",
                 "a rigid contact carrying the container's weight alone; 0.5% for the solver's convergence"});
  return f;
}

std::vector<Figure> sensor_figures(Rig& rig, std::optional<sim::BodyId> container, const Windows& win) {
  std::vector<Figure> f;
  const PortGeometry pg = port_geometry(rig.hw);
  const Readings r = read_sensors(rig, win.sonar_s);
  const auto& cfg = rig.hw.config();
  const auto& p = rig.p();
  // the face the sonar sees: the container's top (from its true pose) or the bed's
  double face = pg.bed_top;
  if (container) face = rig.hw.world().to_world(*container, {0, 0, rig.hw.container_height_m() / 2})[2];
  const double sonar_tol = 4 * cfg.sonar_sigma_cm / std::sqrt(std::max(1, r.n_sonar)) + 0.05;
  f.push_back({container ? "IOPort sonar, container present (mean of " + std::to_string(r.n_sonar) + " readings)"
                         : "IOPort sonar, empty port (mean of " + std::to_string(r.n_sonar) + " readings)",
               r.sonar_cm, (pg.sonar_z - face) * 100, sonar_tol, "cm", "%.3f",
               "the reading's noise (sigma " + num("%.1f", cfg.sonar_sigma_cm) +
                   " cm): 4 standard errors of the mean, + 0.5 mm for the face's rest on its soft contact"});
  // the range finder: from the robot's centre along its heading to the bed's face
  const auto tr = rig.truth();
  const double range_exp = (pg.bed_face_x - tr.x_m) / std::cos(tr.yaw_rad);
  f.push_back({"forward range finder to the IOPort bed's face (mean of " + std::to_string(r.n_range) + " readings)", r.range_m,
               range_exp, 4 * p.front_range_sigma_m / std::sqrt(std::max(1, r.n_range)) + 0.0005, "m", "%.4f",
               "the reading's noise (sigma " + num("%.1f", p.front_range_sigma_m * 1000) +
                   " mm): 4 standard errors of the mean, + 0.5 mm for the chassis' pitch on its casters"});
  return f;
}

// turn in place by a turn and a half at half the no-load wheel speed (the loaded robot needs a third
// of a turn to spin up); the yaw rate vs the wheels' kinematics while both wheels hold their set
// points; then back to the corridor's heading (east) with a proportional law on the heading error
std::vector<Figure> turn_figures(Rig& rig) {
  std::vector<Figure> f;
  const auto& p = rig.p();
  const double w = 0.5 * p.motor_noload_speed_rad_s;
  const double r = p.wheel_radius_m, b = p.wheel_half_track_m;
  rig.set_wheels(-w, w);
  double yaw_prev = rig.truth().yaw_rad, turned = 0;
  double sum_meas = 0, sum_kin = 0;
  int n = 0;
  const double t_end = rig.t() + 30;
  while (std::abs(turned) < 3 * pi && rig.t() < t_end) {
    rig.step();
    const auto tr = rig.truth();
    turned += std::remainder(tr.yaw_rad - yaw_prev, 2 * pi);
    yaw_prev = tr.yaw_rad;
    // the steady part: both wheels within 2% of their set points
    if (std::abs(tr.wheel_rad_s[1] - w) < 0.02 * w && std::abs(tr.wheel_rad_s[0] + w) < 0.02 * w) {
      // the body's left turn (wr > wl) is a negative yaw in the hold frame (y down)
      const double kin = -r * (tr.wheel_rad_s[1] - tr.wheel_rad_s[0]) / (2 * b);
      sum_meas += tr.omega_rad_s;
      sum_kin += kin;
      ++n;
    }
  }
  // align with the corridor: wheel set points proportional to the heading error (6 rad/s per rad)
  // until within 0.1 deg and still for half a second
  double still = 0;
  const double t_align = rig.t() + 30;
  while (still < 0.5 && rig.t() < t_align) {
    const auto tr = rig.truth();
    const double err = std::remainder(0.0 - tr.yaw_rad, 2 * pi);
    // a positive hold-frame yaw error needs a right turn of the body (wl > wr)
    const double u = std::clamp(6.0 * err, -w, w);
    rig.set_wheels(u, -u);
    rig.step();
    still = (std::abs(err) < 0.1 * pi / 180 && std::abs(tr.omega_rad_s) < 0.002) ? still + rig.hw.world().dt() : 0;
  }
  rig.set_wheels(0, 0);
  rig.run(0.5);
  const double kin = sum_kin / std::max(1, n);
  const char* why =
      "a point contact at each tyre's crown rolls without scrub; what may differ is the tyres' creep against "
      "the casters' rolling resistance about the centre (a few N) and the track's change as the chassis rolls: 1%";
  f.push_back({"turn in place at +-" + num("%.1f", w) + " rad/s: yaw rate vs r (wr - wl) / 2b (mean of " + std::to_string(n) +
                   " steps)",
               n ? sum_meas / n : NAN, kin, 0.01 * std::abs(kin), "rad/s", "%.4f", why});
  return f;
}

// drive straight at the no-load set point, cruise, then brake
std::vector<Figure> straight_figures(Rig& rig, const Design& d, const Windows& win, std::vector<std::string>& notes, const std::string& who) {
  std::vector<Figure> f;
  const auto& p = rig.p();
  const double r = p.wheel_radius_m, dt = rig.hw.world().dt();
  const double w0 = p.motor_noload_speed_rad_s;
  rig.set_wheels(w0, w0);
  const double v1 = 0.1 * d.v_ss, v2 = 0.6 * d.v_ss;
  double t_start = rig.t(), t1 = -1, t2 = -1, v_prev = 0, t_prev = t_start;
  double worst_slip = 0;
  // run until 8 time constants (the remaining approach e^-8 = 0.03%), then the cruise window
  const double accel_s = 8 * d.tau;
  while (rig.t() - t_start < accel_s) {
    rig.step();
    const auto tr = rig.truth();
    if (t1 < 0 && tr.v_mps >= v1) t1 = t_prev + dt * (v1 - v_prev) / (tr.v_mps - v_prev);
    if (t2 < 0 && tr.v_mps >= v2) t2 = t_prev + dt * (v2 - v_prev) / (tr.v_mps - v_prev);
    if (tr.v_mps > v1) {
      const double vw = r * (tr.wheel_rad_s[0] + tr.wheel_rad_s[1]) / 2;
      worst_slip = std::max(worst_slip, std::abs(vw - tr.v_mps) / tr.v_mps);
    }
    v_prev = tr.v_mps;
    t_prev = rig.t();
  }
  double sum_v = 0, sum_vw = 0, min_sum = 1e18, max_sum = 0;
  int n = 0;
  auto& w = rig.hw.world();
  const auto& rb = rig.hw.robot();
  const long long cruise_steps = std::llround(win.cruise_s * rig.hw.config().physics_hz);
  for (long long i = 0; i < cruise_steps; ++i) {
    rig.step();
    const auto tr = rig.truth();
    sum_v += tr.v_mps;
    sum_vw += r * (tr.wheel_rad_s[0] + tr.wheel_rad_s[1]) / 2;
    const double floor_sum = w.contact_force(rb.wheel(robot::Wheel::left), rig.floor) + w.contact_force(rb.wheel(robot::Wheel::right), rig.floor) +
                             w.contact_force(rb.chassis(), rig.floor) + tr.caster_load_n[0] + tr.caster_load_n[1];
    min_sum = std::min(min_sum, floor_sum);
    max_sum = std::max(max_sum, floor_sum);
    ++n;
  }
  const char* why_bounce =
      "on a flat floor at constant speed nothing accelerates vertically: the floor carries the weight at every step; "
      "5% allows the casters' pitch oscillation after the start";
  f.push_back({"cruise: the floor contacts' sum, the smallest step, vs the weight", min_sum, d.W, 0.05 * d.W, "N", "%.1f", why_bounce});
  f.push_back({"cruise: the floor contacts' sum, the largest step, vs the weight", max_sum, d.W, 0.05 * d.W, "N", "%.1f", why_bounce});
  const double a_meas = (v2 - v1) / (t2 - t1);
  const double a_exp = (v2 - v1) / (d.tau * std::log((d.v_ss - v1) / (d.v_ss - v2)));
  f.push_back({"acceleration from 10% to 60% of cruise speed vs (2 T(v) / r - rr) / (m + 2 J / r^2)", a_meas, a_exp, 0.02 * a_exp,
               "m/s^2", "%.4f",
               "the motor torque is exact (the drive loop saturates on the envelope); the chassis pitches back on its "
               "sprung casters as it starts, and a tyre creeps a little under traction: 2%"});
  const double v_cruise = sum_v / n;
  f.push_back({"cruise speed vs no-load speed less the casters' rolling resistance", v_cruise, d.v_ss, 0.005 * d.v_ss, "m/s", "%.4f",
               "the approach to cruise is complete to 0.03% after 8 time constants; the caster loads may differ from the "
               "design's by a few %, which moves the speed by 0.02%: 0.5%"});
  const char* why_w =
      "a sticking tyre does not creep in Bullet's friction model beyond the solver's convergence: 0.5% (a slipping "
      "wheel, as in the wheel_slip fault, shows tens of %)";
  f.push_back({"wheel vs chassis speed at cruise: r (wl + wr) / 2 vs v", sum_vw / n, v_cruise, 0.005 * v_cruise, "m/s", "%.4f", why_w});
  f.push_back({"wheel vs chassis speed while accelerating (above 10% of cruise): the worst step's slip (r w - v) / v", worst_slip, 0.0, 0.05, "",
               "%.4f",
               "a solid tyre pulling with less than half its grip slips by a few % (the traction here is at most 0.5 of "
               "mu N): 5%"});

  // the brake: its torque (or the tyres' grip, when that is smaller) against the whole robot's inertia
  const double vb = rig.truth().v_mps;
  const auto pos0 = rig.truth();
  rig.set_wheels(0, 0, true);
  double dist = 0;
  const double brake_s = 3.0;
  for (long long i = 0; i < std::llround(brake_s * rig.hw.config().physics_hz); ++i) {
    rig.step();
    const auto tr = rig.truth();
    dist = std::max(dist, (tr.x_m - pos0.x_m) * std::cos(pos0.yaw_rad) + (tr.y_m - pos0.y_m) * std::sin(pos0.yaw_rad));
  }
  const double Tb = p.brake_torque_nm;
  double dec = (2 * Tb / r + d.rr) / d.M_eff;
  const double f_tyre = (Tb - d.J * dec / r) / r;      // the floor's force on one tyre while the brake holds the wheel's spin
  const double grip = d.mu * (d.W - 2 * d.P) / 2;      // a tyre's grip at its design load
  const bool skid = f_tyre > grip;
  if (skid) dec = (2 * grip + d.rr) / d.m_total;      // locked wheels: the tyres slide at their grip
  notes.push_back(who + ": braking from " + num("%.3f", vb) + " m/s needs " + num("%.0f", f_tyre) + " N at each tyre, its grip is " +
                  num("%.0f", grip) + " N: " +
                  (skid ? "the wheels lock and the tyres slide (the deceleration is the grip's, " + num("%.2f", dec) + " m/s^2)"
                        : "the tyres roll, the brakes decelerate the robot and the wheels' spin (" + num("%.2f", dec) + " m/s^2)"));
  const double d_exp = vb * vb / (2 * dec);
  f.push_back({std::string("braking distance from cruise vs v^2 / 2d (") + (skid ? "tyres sliding at their grip" : "brake torque") + ")",
               dist, d_exp, 0.03 * d_exp + 0.005, "m", "%.4f",
               "the brake's torque is exact while it slips; at the end its spring-damper holds the wheel (a few mm), the "
               "command acts from the next step (v dt = 4 mm) and the chassis pitches onto its front caster: 3% + 5 mm"});
  return f;
}

std::vector<Figure> one_run(double payload_kg, const Windows& win, std::vector<std::string>& notes, const std::string& who) {
  hold::HoldWorldConfig hc;
  hc.layout = corridor();
  Rig rig(hc);
  const Design d = design(rig.p(), payload_kg, hc.floor_friction, 9.81);
  std::vector<Figure> f;
  // parked (brake closed) while the world settles
  rig.set_wheels(0, 0, true);
  rig.run(win.settle_s);
  std::optional<sim::BodyId> container;
  if (payload_kg > 0) {
    const int k = rig.hw.deliver_container(1, payload_kg);
    container = rig.hw.containers()[static_cast<std::size_t>(k)].body;
    rig.run(win.settle_s);
    for (auto& x : sensor_figures(rig, container, win)) f.push_back(x);
    rig.cmd.gripper = sim::GripperCommand::take;
    while (rig.hw.gripper_state() != sim::GripperState::holding && rig.t() < 60) rig.step();
    if (rig.hw.gripper_state() != sim::GripperState::holding) {
      std::fprintf(stderr, "fidelity_bench: the gripper did not take the %.0f kg container (state %s)\n", payload_kg,
                   sim::to_string(rig.hw.gripper_state()));
      f.push_back({"gripper takes the container", 0, 1, 0, "", "%.0f", "it must"});
      return f;
    }
    rig.run(win.settle_s);
  }
  for (auto& x : sensor_figures(rig, std::nullopt, win)) f.push_back(x);
  for (auto& x : static_figures(rig, d, payload_kg, container, win)) f.push_back(x);
  rig.set_wheels(0, 0, false);
  for (auto& x : turn_figures(rig)) f.push_back(x);
  for (auto& x : straight_figures(rig, d, win, notes, who)) f.push_back(x);
  return f;
}

std::string markdown(const Sheet& s, const Options& o, const robot::RobotParams& p, double floor_mu) {
  std::ostringstream m;
  m << "# FIDELITY: the robot's physics against closed-form expectations\n\n"
    << "Written by `build/fidelity_bench --out docs/FIDELITY.md` (bench/fidelity_bench.cpp; `bench/run.sh` runs it); every figure "
       "below was measured by it in the Bullet world. CTest runs its short version (`fidelity_bench --check`, test "
       "`bench/fidelity-check`), which fails when a figure leaves its tolerance.\n\n"
    << "The robot stands in a corridor of its own (30 x 3 cells of 0.5 m, the IOPort at the west end of the middle row, the "
       "robot at its pickup facing it). It is driven only as every controller drives it: wheel-speed set points and the "
       "brake (`sim::Commands`), which its motor drives turn into wheel torques within their envelope. The sequence: parked "
       "(brake closed); with a payload, a container delivered to the IOPort and taken on board by the gripper; the sensors "
       "and the static loads read at rest; half a turn in place at half the no-load wheel speed; straight ahead at the "
       "no-load set point until cruising; the brake.\n\n"
    << "The expectations are closed forms of `robot/params.hpp` (read from the bench's world, not copied): chassis "
    << p.chassis_mass_kg << " kg, two wheels of " << p.wheel_mass_kg << " kg, radius r = " << p.wheel_radius_m
    << " m, half track b = " << p.wheel_half_track_m << " m, rotor inertia " << p.rotor_inertia_kgm2
    << " kg m^2 (J = m r^2 / 2 + rotor about each axle), stall torque Ts = " << p.motor_stall_torque_nm
    << " N m falling linearly to zero at the no-load speed w0 = " << p.motor_noload_speed_rad_s << " rad/s, brake torque Tb = "
    << p.brake_torque_nm << " N m, casters at +-L = " << p.caster_offset_m << " m preloaded with P = " << p.caster_preload_n
    << " N (spring " << p.caster_spring_n_per_m << " N/m), caster rolling resistance " << p.caster_friction
    << " of their load, tyre-floor friction mu = " << p.wheel_friction * floor_mu << ".\n\n"
    << "- static loads: each tyre (W - 2P) / 2, the casters P +- m g x / 2L (x: the payload's centre ahead of the axle), the "
       "housings 0; the tyres' and housings' loads are the solver's normal forces, the casters' their spring-damper force. "
       "Four contacts on a flat floor against three equations of equilibrium (vertical force, pitch, and roll, which the "
       "symmetry settles) are statically indeterminate; the missing equation is the contacts' compatibility. The tyres are "
       "rigid contacts on rigid axle hinges, so the axle stays at height r, and each caster's spring is squeezed by P / k at "
       "that ride height plus L theta (theta: the chassis' pitch, nose down): F_front,back = P + k (s +- L theta) with the "
       "axle's sink s = 0. Vertical: 2 N + F_front + F_back = W; pitch about the axle: L (F_front - F_back) = m g x. Hence "
       "theta = m g x / 2 k L^2, F_front,back = P +- m g x / 2L and N = (W - 2P) / 2, at any payload. A chassis lower by s "
       "moves k s from the tyres onto each caster: the ride-height row\n"
    << "- acceleration: M dv/dt = 2 Ts (1 - v / v0) / r - rr with M = m + 2 J / r^2 and rr = 2 P x rolling resistance: the speed "
       "approaches v_ss = v0 (1 - rr r / 2 Ts) with tau = r M v0 / 2 Ts; the mean acceleration from 10% to 60% of v_ss is "
       "0.5 v_ss / (tau ln((v_ss - v1) / (v_ss - v2)))\n"
    << "- turn in place: yaw rate r (wr - wl) / 2b from the measured wheel speeds (negative in the hold frame, whose y points down)\n"
    << "- braking: d = (2 Tb / r + rr) / M while the tyres roll; when that needs more than a tyre's grip mu (W - 2P) / 2, the "
       "wheels lock and d = (2 mu (W - 2P) / 2 + rr) / m; distance v^2 / 2d\n\n";
  for (const auto& [name, fs] : s.runs) {
    m << "## " << name << "\n\n| figure | measured | expected | tolerance | unit | verdict |\n|---|---|---|---|---|---|\n";
    for (const auto& f : fs)
      m << "| " << f.what << " | " << num(f.fmt, f.measured) << " | " << num(f.fmt, f.expected) << " | +-" << num(f.fmt, f.tol) << " | "
        << f.unit << " | " << (f.pass() ? "PASS" : "**FAIL**") << " |\n";
    m << "\n";
  }
  m << "## Notes\n\n";
  for (const auto& n : s.notes) m << "- " << n << "\n";
  m << "\n## Why each tolerance\n\n";
  std::vector<std::string> seen;
  for (const auto& [_, fs] : s.runs)
    for (const auto& f : fs) {
      const std::string kind = f.what.substr(0, f.what.find_first_of(",:("));
      if (std::find(seen.begin(), seen.end(), kind) != seen.end()) continue;
      seen.push_back(kind);
      m << "- **" << kind << "**: " << f.why << "\n";
    }
  m << "\n" << (s.pass() ? "Every figure is within its tolerance." : "**Some figures are outside their tolerance (FAIL above).**")
    << (o.check ? " (short version)" : "") << "\n";
  return m.str();
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--check") o.check = true;
    else if (a == "--out" && i + 1 < argc) o.out = argv[++i];
    else {
      std::fprintf(stderr, "fidelity_bench: unknown argument \"%s\"; usage: fidelity_bench [--check] [--out FILE]\n", a.c_str());
      return 2;
    }
  }
  const Windows win = o.check ? Windows{1.0, 1.0, 0.5} : Windows{2.0, 4.0, 2.0};
  Sheet s;
  for (double kg : {0.0, 500.0}) {
    const std::string who = kg > 0 ? "with " + num("%.0f", kg) + " kg on board" : "empty";
    s.runs.push_back({"The robot " + who, one_run(kg, win, s.notes, who)});
  }
  hold::HoldWorldConfig hc;
  const std::string md = markdown(s, o, hc.robot, hc.floor_friction);
  if (o.out.empty()) std::fputs(md.c_str(), stdout);
  else {
    std::ofstream f(o.out);
    f << md;
    if (!f) {
      std::fprintf(stderr, "fidelity_bench: cannot write %s\n", o.out.c_str());
      return 2;
    }
    std::fputs(md.c_str(), stdout);
  }
  return s.pass() ? 0 : 1;
}
