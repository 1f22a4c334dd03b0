// twin_bench: what the twin costs over its physics, and how it compares with a peer engine.
//
// 1. record : the default day runs once in the full twin (scenarios::Run); before every physics step
//             the runner hands over the commands about to act (wheel-speed set points, brake,
//             gripper) and the bench notes the containers the timeline delivered or removed, and
//             where each `moverobot` leg starts and ends (the request and its reply on the bus). At a
//             leg's start it keeps the Bullet state: the chassis' pose and velocity, the wheels'
//             angles and speeds, the drive law's integrators, every container's pose and velocity,
//             and the one in the clamp.
// 2. twin   : the default day in the full twin (run_scenario), REPEATS times: wall time, steps/s.
// 3. bare   : the same hold world stepped by HoldWorld::physics_step alone with the recorded
//             commands and deliveries (no bus, controllers, recorder or invariant monitor). Its state
//             hash before the last step must equal the twin's; the bench says whether it did.
// 4. peer   : the same hold in MuJoCo (bench/mujoco_peer.hpp: the robot with its sprung casters,
//             the fixtures, the containers as free bodies, the clamp), driven by the same recorded
//             commands, wheels and gripper, through the same drive law:
//             - the whole day from HOME, against the bare replay (the same work in both engines):
//               steps/s of both and how far apart the robots end up;
//             - leg by leg: MuJoCo starts each leg from Bullet's state at the leg's start and
//               replays that leg's commands; the end-pose difference of every leg, and how far each
//               engine ends from the no-slip model (the pose dead-reckoned from its own wheel angles:
//               the closed forms of docs/FIDELITY.md, v = r(wl + wr)/2, yaw rate r(wl - wr)/2b);
//             - stroke by stroke: each take and release of the clamp the same way (the container's
//               and the chassis' end poses, the strokes' durations), and a take held with its
//               container across the IOPort bed's edge (its pitch relative to the chassis: the
//               clamp's free roll and pitch).
//
// Timed figures are Markdown table rows on stdout (bench/run.sh puts them into BENCH.md); the leg
// and stroke tables depend on simulated time only and go to PEER_MD (docs/PEER.md).
//
// usage: twin_bench [REPEATS] [MJCF_OUT] [POSES_CSV] [PEER_MD]
//   REPEATS default 5; MJCF_OUT: where to write the MuJoCo model; POSES_CSV: both robots' poses, per
//   second of the day; PEER_MD: the leg-by-leg comparison as a Markdown page.
//        twin_bench --check    (CTest: one repeat, the model in the working folder, nothing else kept;
//                               exit 77 when built without MuJoCo, 1 then if CI is set)
// exit: 0; 1 when the comparison could not be made (MuJoCo refused the model, or diverged), or the
//   bench's own checks failed (the replay's hash, the drive law's copy); with --check also when a leg
//   or a stroke ends outside its bound.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "bench/bench_stats.hpp"
#include "hold/hold_world.hpp"
#include "robot/ddr.hpp"
#include "scenarios/runner.hpp"
#include "scenarios/scenario.hpp"
#include "sim/bus.hpp"

#ifdef CARGOTWIN_HAVE_MUJOCO
#include "bench/mujoco_peer.hpp"
#else
namespace cargotwin::bench {
struct BodyState {
  double pos[3] = {0, 0, 0}, quat[4] = {1, 0, 0, 0}, lin[3] = {0, 0, 0}, ang[3] = {0, 0, 0};
};
struct PoseSample {
  double x = 0, y = 0, yaw = 0;
};
struct ContainerSpec {
  double mass_kg = 0, friction = 0;
};
}  // namespace cargotwin::bench
#endif

using namespace cargotwin;
using namespace cargotwin::bench;

namespace {

constexpr double pi = std::numbers::pi;
double deg(double a) { return a * 180.0 / pi; }
double wrap(double a) { return std::remainder(a, 2 * pi); }

// one Markdown table row: what | median | min | max | unit
void row(const std::string& what, const std::vector<double>& v, const char* unit, const char* fmt = "%.1f") {
  const Stats s = stats(v);
  char m[32], lo[32], hi[32];
  std::snprintf(m, sizeof m, fmt, s.median);
  std::snprintf(lo, sizeof lo, fmt, s.min);
  std::snprintf(hi, sizeof hi, fmt, s.max);
  std::printf("| %s | %s | %s | %s | %s |\n", what.c_str(), m, lo, hi, unit);
  std::fflush(stdout);
}

// a body's state in Bullet's frame (the World API speaks the hold frame: y and the pseudo-vectors'
// x and z change sign; sim/world.hpp)
BodyState body_state(const sim::World& w, sim::BodyId id) {
  const auto p = w.pose(id);
  const auto v = w.linear_velocity(id);
  const auto a = w.angular_velocity(id);
  BodyState s;
  const double pos[3] = {p.pos[0], -p.pos[1], p.pos[2]};
  const double quat[4] = {p.quat[3], -p.quat[0], p.quat[1], -p.quat[2]};
  const double lin[3] = {v[0], -v[1], v[2]};
  const double ang[3] = {-a[0], a[1], -a[2]};
  std::copy(pos, pos + 3, s.pos);
  std::copy(quat, quat + 4, s.quat);
  std::copy(lin, lin + 3, s.lin);
  std::copy(ang, ang + 3, s.ang);
  return s;
}

// the wheel's rotation relative to the chassis about the axle (Bullet frame quaternions, w x y z)
double wheel_angle(const BodyState& chassis, const BodyState& wheel) {
  const double* a = chassis.quat;  // conj(a) * b
  const double* b = wheel.quat;
  const double w = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
  const double y = a[0] * b[2] - a[2] * b[0] + a[3] * b[1] - a[1] * b[3];
  return 2 * std::atan2(y, w);
}

// Robot::wheel_speed, from outside: the wheel's spin relative to the chassis, forward positive
double wheel_speed(const sim::World& w, const robot::Robot& r, int i) {
  const auto wheel = r.wheel(i == 0 ? robot::Wheel::left : robot::Wheel::right);
  return w.angular_velocity_in(wheel, r.chassis())[1] - w.angular_velocity_in(r.chassis(), r.chassis())[1];
}

PoseSample pose_of(const robot::RobotTruth& t) { return {t.x_m, t.y_m, t.yaw_rad}; }

// the no-slip model of a differential drive (docs/FIDELITY.md's closed forms), dead-reckoned from
// the true wheel angles: what a rigid robot on rigid ground would do with the wheels' turns
struct NoSlip {
  PoseSample p;
  void step(const robot::RobotParams& rp, double wl, double wr, double dt) {
    const double ds = rp.wheel_radius_m * 0.5 * (wl + wr) * dt;
    const double dpsi = rp.wheel_radius_m * (wl - wr) / (2 * rp.wheel_half_track_m) * dt;  // hold frame: + turns right
    p.x += ds * std::cos(p.yaw + 0.5 * dpsi);
    p.y += ds * std::sin(p.yaw + 0.5 * dpsi);
    p.yaw += dpsi;
  }
};

// what the timeline did to the world before a physics step
struct WorldEvent {
  std::size_t step;
  bool deliver;      // else: the container was removed (at the IOPort)
  int index;         // into HoldWorld::containers()
  int pid;
  double mass_kg;
  BodyState state;   // where it was delivered
};

// Bullet's state before a physics step: what the peer starts a leg or a stroke from
struct StartState {
  BodyState chassis;
  double wheel_angle[2] = {0, 0}, wheel_rate[2] = {0, 0};
  robot::DriveLaw drive;
  std::vector<std::pair<int, BodyState>> present;  // the containers in the hold
  int clamped = -1;                                // the container in the clamp (holding), or -1
  sim::GripperState gripper = sim::GripperState::empty;
  double payload_kg = 0;
};

// a `moverobot` leg of the recorded day: Bullet's state at its start and its end
struct Leg {
  std::size_t start = 0, end = 0;  // physics steps [start, end)
  std::string what;                // the request's payload
  bool done = false;               // moverobotdone (else moverobotfailed)
  StartState s;
  PoseSample b_start, b_end;
  NoSlip b_noslip;
  double b_wheel_z = 0;  // Bullet's wheel centres' height, summed over the leg's steps and wheels
};

// a stroke of the clamp in the recorded day: from the take or release command that starts it to the
// step after which the gripper is no longer taking or releasing
struct Stroke {
  std::size_t start = 0, end = 0;  // physics steps [start, end)
  bool take = true;
  int container = -1;              // the one in the clamp (-1: a take that found none)
  sim::GripperState outcome = sim::GripperState::empty;  // Bullet's state after it
  StartState s;
  BodyState b_chassis, b_container;  // Bullet's at the end
  std::vector<std::pair<BodyState, BodyState>> b_track;  // Bullet's chassis and container before each step, once clamped
};

struct Recording {
  std::vector<sim::Commands> cmds;  // one per physics step
  std::vector<WorldEvent> events;
  std::vector<ContainerSpec> specs;  // by container index
  std::vector<Leg> legs;
  std::vector<Stroke> strokes;
  std::vector<PoseSample> poses;     // at each whole second (before that second's first step)
  std::uint64_t last_hash = 0;       // the world's state hash before the last physics step
  bool drive_copy_exact = true;      // the bench's copy of the drive law followed the robot's bit for bit
  std::vector<std::pair<bool, sim::Vec3>> final_containers;  // by index: in the hold, centre (hold frame) after the last step
  int unfinished_legs = 0;
  int legs_in_stroke = 0;            // legs that started with the clamp in a stroke (not replayable as holding)
};

// the hold world exactly as the runner builds it
hold::HoldWorldConfig world_config(const scenarios::ScenarioDef& sc) { return scenarios::world_config(sc, sc.seed); }

// Bullet's state now, as StartState keeps it (wr: the wheels' speeds, drive: the drive law's copy)
StartState capture(const hold::HoldWorld& hw, const double wr[2], const robot::DriveLaw& drive) {
  const auto& w = hw.world();
  const auto& rb = hw.robot();
  const auto& ks = hw.containers();
  StartState st;
  st.chassis = body_state(w, rb.chassis());
  for (int i = 0; i < 2; ++i) {
    st.wheel_angle[i] = wheel_angle(st.chassis, body_state(w, rb.wheel(i == 0 ? robot::Wheel::left : robot::Wheel::right)));
    st.wheel_rate[i] = wr[i];
  }
  st.drive = drive;
  for (std::size_t i = 0; i < ks.size(); ++i)
    if (ks[i].present) {
      st.present.push_back({static_cast<int>(i), body_state(w, ks[i].body)});
      if (hw.carrying() && hw.place(ks[i]).where == hold::ContainerPlace::robot) {
        st.clamped = static_cast<int>(i);
        st.payload_kg = ks[i].mass_kg;
      }
    }
  st.gripper = hw.gripper_state();
  return st;
}

bool in_stroke(sim::GripperState g) { return g == sim::GripperState::taking || g == sim::GripperState::releasing; }

Recording record(const scenarios::ScenarioDef& sc) {
  Recording rec;
  std::vector<bool> present;
  std::size_t seen = 0;
  const sim::Bus* bus = nullptr;
  robot::DriveLaw copy;  // the robot's drive law, run alongside it: its state at any leg's start
  Leg open;
  bool is_open = false;
  Stroke stroke;
  bool stroke_open = false;
  const std::size_t per_s = static_cast<std::size_t>(std::lround(sc.config.physics_hz));
  scenarios::RunOptions opt;
  opt.on_physics_step = [&](const hold::HoldWorld& hw, const sim::Commands& cmd) {
    const std::size_t k = rec.cmds.size();
    const auto& w = hw.world();
    const auto& rb = hw.robot();
    const auto& rp = rb.params();
    const auto& ks = hw.containers();
    for (std::size_t i = present.size(); i < ks.size(); ++i) {
      rec.specs.push_back({ks[i].mass_kg, w.friction(ks[i].body)});
      rec.events.push_back({k, true, static_cast<int>(i), ks[i].pid, ks[i].mass_kg, body_state(w, ks[i].body)});
      present.push_back(true);
    }
    for (std::size_t i = 0; i < ks.size(); ++i)
      if (present[i] && !ks[i].present) {
        rec.events.push_back({k, false, static_cast<int>(i), ks[i].pid, ks[i].mass_kg, {}});
        present[i] = false;
      }
    double wr[2];
    for (int i = 0; i < 2; ++i) {
      wr[i] = wheel_speed(w, rb, i);
      if (copy.angle[i] != rb.wheel_angle(i == 0 ? robot::Wheel::left : robot::Wheel::right)) rec.drive_copy_exact = false;
    }
    // legs: the request opens one, its reply closes it (the state before this step's physics)
    const auto& log = bus->log();
    for (; seen < log.size(); ++seen) {
      const sim::Message& m = log[seen];
      if (is_open && (m.id == "moverobotdone" || m.id == "moverobotfailed")) {
        open.end = k;
        open.done = m.id == "moverobotdone";
        open.b_end = pose_of(rb.truth());
        rec.legs.push_back(open);
        is_open = false;
      } else if (!is_open && m.id == "moverobot" && m.type == sim::MsgType::request) {
        open = Leg{};
        open.start = k;
        open.what = m.payload;
        open.s = capture(hw, wr, copy);
        if (in_stroke(open.s.gripper)) ++rec.legs_in_stroke;
        open.b_start = pose_of(rb.truth());
        open.b_noslip.p = open.b_start;
        is_open = true;
      }
    }
    // strokes: closed when the gripper is seen out of its stroke (after the last step's physics),
    // opened by the command that starts one (HoldWorld::gripper_step's conditions)
    const auto gs = hw.gripper_state();
    if (stroke_open) {
      for (std::size_t i = 0; i < ks.size() && stroke.container < 0; ++i)
        if (ks[i].present && hw.place(ks[i]).where == hold::ContainerPlace::moving) stroke.container = static_cast<int>(i);
      if (stroke.container >= 0 && in_stroke(gs))
        stroke.b_track.push_back({body_state(w, rb.chassis()), body_state(w, ks[static_cast<std::size_t>(stroke.container)].body)});
      if (!in_stroke(gs)) {
        stroke.end = k;
        stroke.outcome = gs;
        stroke.b_chassis = body_state(w, rb.chassis());
        if (stroke.container >= 0 && ks[static_cast<std::size_t>(stroke.container)].present)
          stroke.b_container = body_state(w, ks[static_cast<std::size_t>(stroke.container)].body);
        rec.strokes.push_back(stroke);
        stroke_open = false;
      }
    }
    const bool clamp_open = !in_stroke(gs) && gs != sim::GripperState::holding;
    if (!stroke_open && ((cmd.gripper == sim::GripperCommand::take && clamp_open) ||
                         (cmd.gripper == sim::GripperCommand::release && gs == sim::GripperState::holding))) {
      stroke = Stroke{};
      stroke.start = k;
      stroke.take = cmd.gripper == sim::GripperCommand::take;
      stroke.s = capture(hw, wr, copy);
      stroke.container = stroke.s.clamped;
      stroke_open = true;
    }
    if (is_open) {
      open.b_noslip.step(rp, wr[0], wr[1], w.dt());
      for (auto wh : {robot::Wheel::left, robot::Wheel::right}) open.b_wheel_z += w.pose(rb.wheel(wh)).pos[2];
    }
    for (int i = 0; i < 2; ++i) copy.torque(rp, i, wr[i], cmd, w.dt());
    if (k % per_s == 0) rec.poses.push_back(pose_of(rb.truth()));
    rec.cmds.push_back(cmd);
    rec.last_hash = w.state_hash();
  };
  scenarios::Run run(sc, opt);
  bus = &run.bus();
  while (run.step()) {
  }
  for (const auto& k : run.world().containers())
    rec.final_containers.push_back({k.present, k.present ? run.world().world().pose(k.body).pos : sim::Vec3{0, 0, 0}});
  const auto r = run.finish();
  if (is_open) ++rec.unfinished_legs;
  if (!r.passed) std::fprintf(stderr, "twin_bench: warning: the recorded run of %s did not pass\n", sc.name.c_str());
  return rec;
}

// the bare replay: the hold world and the recorded commands, nothing else; returns the hash before the last step
std::uint64_t replay(const scenarios::ScenarioDef& sc, const Recording& rec) {
  hold::HoldWorld hw(world_config(sc));
  std::size_t e = 0;
  std::uint64_t h = 0;
  for (std::size_t s = 0; s < rec.cmds.size(); ++s) {
    for (; e < rec.events.size() && rec.events[e].step == s; ++e) {
      if (rec.events[e].deliver) hw.deliver_container(rec.events[e].pid, rec.events[e].mass_kg);
      else hw.remove_container_at_ioport();
    }
    if (s + 1 == rec.cmds.size()) h = hw.world().state_hash();
    hw.physics_step(rec.cmds[s]);
  }
  return h;
}

struct Fig {
  double cm = 0, deg = 0;
};
Fig gap(const PoseSample& a, const PoseSample& b) { return {100 * std::hypot(a.x - b.x, a.y - b.y), deg(std::abs(wrap(a.yaw - b.yaw)))}; }

#ifdef CARGOTWIN_HAVE_MUJOCO

// the whole day in MuJoCo from HOME: the same commands and deliveries; poses at whole seconds
std::vector<PoseSample> mujoco_day(MjPeer& peer, const Recording& rec, std::size_t per_s, bool& ok) {
  std::vector<PoseSample> out;
  peer.reset();
  std::size_t e = 0;
  for (std::size_t s = 0; s < rec.cmds.size(); ++s) {
    for (; e < rec.events.size() && rec.events[e].step == s; ++e) {
      if (rec.events[e].deliver) peer.place(rec.events[e].index, rec.events[e].state);
      else peer.park(rec.events[e].index);
    }
    if (s % per_s == 0) out.push_back(peer.pose());
    peer.step(rec.cmds[s]);
  }
  ok = peer.finite();
  return out;
}

// the peer at Bullet's state before physics step `step`
void start_peer(MjPeer& peer, const StartState& st, std::size_t step) {
  peer.reset();
  peer.set_robot(st.chassis, st.wheel_angle, st.wheel_rate, st.drive);
  for (const auto& [k, s] : st.present) peer.place(k, s);
  if (st.clamped >= 0) peer.clamp_holding(st.clamped);
  peer.set_time(step);
}

// the deliveries and removals of step s (not those of `first`: they are in its start state already)
void apply_events(MjPeer& peer, const Recording& rec, std::size_t s, std::size_t first) {
  if (s == first) return;
  for (const auto& e : rec.events)
    if (e.step == s) {
      if (e.deliver) peer.place(e.index, e.state);
      else peer.park(e.index);
    }
}

// the strokes' bounds (twin_bench --check), each well inside what would change the outcome:
// the container's place 5 mm (the clamp closes anywhere within 8 mm of its end); its tilt 0.1 deg
// (0.26 mm at a 0.3 m container's edge, a sixth of the IOPort bed's 1.5 mm step, whose tip is 0.28
// deg in the held take); the braked chassis 2 mm and 0.1 deg (a stroke jolts it by mm: with roll and
// pitch locked in the jaw a release moved it 4 mm otherwise); the duration 0.05 s (12 steps: the
// plans are the same, only the step the container enters the 8 mm window may differ)
constexpr double stroke_cm_bound = 0.5, stroke_deg_bound = 0.1;
constexpr double stroke_chassis_cm_bound = 0.2, stroke_chassis_deg_bound = 0.1;
constexpr double stroke_s_bound = 0.05;
constexpr double held_pitch_bound_deg = 0.1;  // the held take's tilt, 0.28 deg in Bullet
// the largest pitch to the chassis during a stroke, 0.5 deg on a take (the IOPort bed's 1.5 mm
// step) and 1.5-1.7 on a release (the slot bed's 6 mm): under half the smaller, so that a clamp
// that locks pitch (a weld, 0.02 deg) fails by far
constexpr double stroke_tilt_bound_deg = 0.2;

struct LegResult {
  PoseSample end;
  NoSlip noslip;
  double wheel_z = 0;  // summed over steps and wheels
  bool ok = true;
};

// one leg in MuJoCo from Bullet's state at its start, with that leg's commands and deliveries
LegResult mujoco_leg(MjPeer& peer, const Recording& rec, const Leg& leg, const robot::RobotParams& rp) {
  LegResult out;
  start_peer(peer, leg.s, leg.start);
  out.noslip.p = leg.b_start;
  const double dt = peer.model()->opt.timestep;
  for (std::size_t s = leg.start; s < leg.end; ++s) {
    apply_events(peer, rec, s, leg.start);
    out.noslip.step(rp, peer.wheel_rate(0), peer.wheel_rate(1), dt);
    peer.step(rec.cmds[s]);
    out.wheel_z += peer.wheel_height(0) + peer.wheel_height(1);
  }
  out.end = peer.pose();
  out.ok = peer.finite();
  return out;
}

// The peer's contacts: Bullet's are hard (a tyre on the floor does not sink or creep), so MuJoCo's
// are made as hard as it allows: the shortest time constant it accepts (two steps) and a high
// impedance. Its defaults (20 ms, 0.9..0.95) let a loaded tyre sink 0.13 mm and creep, which is
// another robot; they are measured beside as the alternative. (MuJoCo's no-slip pass on top of the
// stiff contacts, 20 iterations, made the day diverge at once.)
MjContact hard_contact(double dt) {
  MjContact stiff;
  stiff.name = "stiff";
  stiff.solref_timeconst = 2 * dt;
  stiff.solimp_dmin = 0.99;
  stiff.solimp_dmax = 0.999;
  return stiff;
}
std::vector<MjContact> alternative_contacts(double) { return {MjContact{}}; }

struct Model {
  mjModel* m = nullptr;
  std::string path;
  ~Model() {
    if (m) mj_deleteModel(m);
  }
};

bool load(Model& out, const hold::HoldWorld& hw, const Recording& rec, const MjContact& c, const std::string& path) {
  std::ofstream(path) << mjcf(hw, rec.specs, c);
  char err[1000] = "";
  out.m = mj_loadXML(path.c_str(), nullptr, err, sizeof err);
  out.path = path;
  if (!out.m) std::printf("\nMuJoCo could not load the model %s: %s\n", path.c_str(), err);
  return out.m != nullptr;
}

// the leg table for one contact setting, and its summary
struct LegTable {
  std::vector<Fig> diff, b_slip, m_slip, turns;  // turns: the two engines' no-slip poses apart (their wheels turned differently)
  std::vector<LegResult> res;
  double m_sink_mm = 0, b_sink_mm = 0;
  bool ok = true;
};

LegTable run_legs(MjPeer& peer, const Recording& rec, const robot::RobotParams& rp) {
  LegTable t;
  double bz = 0, mz = 0, n = 0;
  for (const auto& leg : rec.legs) {
    const LegResult r = mujoco_leg(peer, rec, leg, rp);
    t.ok = t.ok && r.ok;
    t.res.push_back(r);
    t.diff.push_back(gap(leg.b_end, r.end));
    t.b_slip.push_back(gap(leg.b_end, leg.b_noslip.p));
    t.m_slip.push_back(gap(r.end, r.noslip.p));
    t.turns.push_back(gap(leg.b_noslip.p, r.noslip.p));
    bz += leg.b_wheel_z;
    mz += r.wheel_z;
    n += 2.0 * static_cast<double>(leg.end - leg.start);
  }
  if (n > 0) {
    t.b_sink_mm = 1000 * (rp.wheel_radius_m - bz / n);
    t.m_sink_mm = 1000 * (rp.wheel_radius_m - mz / n);
  }
  return t;
}

std::vector<double> cm_of(const std::vector<Fig>& v) {
  std::vector<double> o;
  for (const auto& f : v) o.push_back(f.cm);
  return o;
}
std::vector<double> deg_of(const std::vector<Fig>& v) {
  std::vector<double> o;
  for (const auto& f : v) o.push_back(f.deg);
  return o;
}
std::size_t worst(const std::vector<double>& v) { return static_cast<std::size_t>(std::max_element(v.begin(), v.end()) - v.begin()); }

// b's centre in a's frame (Bullet's frame axes)
std::array<double, 3> in_frame(const BodyState& a, const BodyState& b) {
  double r[9];
  mat_of_quat(a.quat, r);
  std::array<double, 3> o{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) o[static_cast<std::size_t>(i)] += r[3 * j + i] * (b.pos[j] - a.pos[j]);
  return o;
}

// two poses of one body apart: the centres (cm) and the rotation between them (deg: roll, pitch,
// yaw in Bullet's frame, as euler_xyz reads them)
struct PoseGap {
  double cm = 0, roll = 0, pitch = 0, yaw = 0;
};
PoseGap pose_gap(const BodyState& a, const BodyState& b) {
  const auto e = euler_xyz(a.quat, b.quat);
  return {100 * std::hypot(a.pos[0] - b.pos[0], a.pos[1] - b.pos[1], a.pos[2] - b.pos[2]), deg(e[0]), deg(e[1]), deg(e[2])};
}

// one stroke in MuJoCo from Bullet's state at its start, with the recorded commands: the poses at
// Bullet's end step, and when MuJoCo's own stroke ended (it runs on past Bullet's end, up to 3 s,
// to find that)
struct StrokeResult {
  std::size_t end = 0;  // 0: still in its stroke 3 s after Bullet's ended
  sim::GripperState outcome = sim::GripperState::empty;
  int container = -1;
  BodyState chassis, container_pose;
  double force_peak_n = 0, force_mean_peak_n = 0;
  double pitch_extreme_deg = 0;  // the container's pitch to the chassis farthest from 0 before Bullet's end
  bool ok = true;
};

// the container's pitch to the chassis; the one of two values farther from 0
double pitch_to_chassis_deg(const BodyState& c, const BodyState& k) { return deg(euler_xyz(c.quat, k.quat)[1]); }
double extreme(double a, double b) { return std::abs(b) > std::abs(a) ? b : a; }

StrokeResult mujoco_stroke(MjPeer& peer, const Recording& rec, const Stroke& st, double hz) {
  StrokeResult out;
  start_peer(peer, st.s, st.start);
  const std::size_t cap = std::min(rec.cmds.size(), st.end + static_cast<std::size_t>(std::lround(3 * hz)));
  for (std::size_t s = st.start;; ++s) {
    if (s == st.end) {
      out.chassis = peer.chassis_pose();
      if (st.container >= 0) out.container_pose = peer.container_pose(st.container);
    }
    if (s > st.start && out.end == 0 && !in_stroke(peer.gripper_state())) {
      out.end = s;
      out.outcome = peer.gripper_state();
    }
    if ((s >= st.end && out.end) || s >= cap) break;
    if (s == st.start + 1) out.container = peer.clamped();
    if (s > st.start && s < st.end && st.container >= 0 && peer.clamped() == st.container && in_stroke(peer.gripper_state()))
      out.pitch_extreme_deg = extreme(out.pitch_extreme_deg, pitch_to_chassis_deg(peer.chassis_pose(), peer.container_pose(st.container)));
    apply_events(peer, rec, s, st.start);
    peer.step(rec.cmds[s]);
  }
  out.force_peak_n = peer.stroke_force_peak();
  out.force_mean_peak_n = peer.stroke_force_mean_peak();
  out.ok = peer.finite();
  return out;
}

// The clamp's roll and pitch, shown free: a take stopped by a hold (Commands::gripper_hold) when
// the container's centre has passed the IOPort bed's edge by 5 cm, then held still for 1.5 s. The
// bed is 1.5 mm above the deck; a container whose tilt is its own tips onto the deck's edge, one
// whose tilt the clamp locks stays level on the bed's edge. Each engine holds on its own state.
struct HeldTake {
  double x_m = 0;            // the container's centre ahead of the chassis' origin, at the end
  double pitch_deg = 0;      // the container's pitch relative to the chassis (Bullet's frame: + nose down)
  double roll_deg = 0;
  double chassis_pitch_deg = 0;
  bool held = false;         // the hold point was reached
};

constexpr double held_settle_s = 1.5;

// the commands of the held take: the stroke's own (the robot braked), the last of them after its
// end, and the hold from the step the container's centre passes `at`
sim::Commands held_cmd(const Recording& rec, const Stroke& st, std::size_t i, bool hold) {
  sim::Commands c = rec.cmds[std::min(st.start + i, st.end - 1)];
  if (st.start + i >= st.end) c.gripper = sim::GripperCommand::none;
  c.gripper_hold = hold;
  return c;
}

// the held take in one engine: poses() gives (chassis, container), gripper() the gripper's state,
// step(commands) one physics step of dt seconds
template <class Poses, class Gripper, class Step>
HeldTake held_take_loop(const Recording& rec, const Stroke& st, double at_m, double dt, Poses poses, Gripper gripper, Step step) {
  HeldTake out;
  std::size_t held_at = 0;
  const std::size_t settle = static_cast<std::size_t>(std::lround(held_settle_s / dt));
  for (std::size_t i = 0; i < 100000; ++i) {
    const auto [c, k] = poses();
    out.x_m = in_frame(c, k)[0];
    if (!out.held && i > 0 && out.x_m <= at_m) {
      out.held = true;
      held_at = i;
    }
    if (out.held && i >= held_at + settle) {
      const auto r = euler_xyz(c.quat, k.quat);
      out.roll_deg = deg(r[0]);
      out.pitch_deg = deg(r[1]);
      const BodyState level;
      out.chassis_pitch_deg = deg(euler_xyz(level.quat, c.quat)[1]);
      break;
    }
    if (!out.held && !in_stroke(gripper()) && i > 0) break;  // the stroke ended first
    step(held_cmd(rec, st, i, out.held));
  }
  return out;
}

HeldTake held_take_bullet(const scenarios::ScenarioDef& sc, const Recording& rec, const Stroke& st, double at_m) {
  hold::HoldWorld hw(world_config(sc));
  std::size_t e = 0;
  auto events = [&](std::size_t s) {
    for (; e < rec.events.size() && rec.events[e].step == s; ++e) {
      if (rec.events[e].deliver) hw.deliver_container(rec.events[e].pid, rec.events[e].mass_kg);
      else hw.remove_container_at_ioport();
    }
  };
  for (std::size_t s = 0; s < st.start; ++s) {
    events(s);
    hw.physics_step(rec.cmds[s]);
  }
  events(st.start);
  const auto body = hw.containers()[static_cast<std::size_t>(st.container)].body;
  return held_take_loop(
      rec, st, at_m, hw.world().dt(),
      [&] { return std::pair{body_state(hw.world(), hw.robot().chassis()), body_state(hw.world(), body)}; },
      [&] { return hw.gripper_state(); }, [&](const sim::Commands& cmd) { hw.physics_step(cmd); });
}

HeldTake held_take_mujoco(MjPeer& peer, const Recording& rec, const Stroke& st, double at_m, bool& ok) {
  start_peer(peer, st.s, st.start);
  HeldTake out = held_take_loop(
      rec, st, at_m, peer.model()->opt.timestep, [&] { return std::pair{peer.chassis_pose(), peer.container_pose(st.container)}; },
      [&] { return peer.gripper_state(); }, [&](const sim::Commands& cmd) { peer.step(cmd); });
  ok = peer.finite();
  return out;
}

#endif

}  // namespace

int main(int argc, char** argv) {
  // --check (CTest): one repeat, no files kept, and the exit status says whether the comparison held
  const bool check = argc > 1 && std::string(argv[1]) == "--check";
  const int repeats = check ? 1 : argc > 1 ? std::atoi(argv[1]) : 5;
  const std::string mjcf_out = !check && argc > 2 ? argv[2] : "";
  const std::string poses_csv = !check && argc > 3 ? argv[3] : "";
  const std::string peer_md = !check && argc > 4 ? argv[4] : "";
#ifndef CARGOTWIN_HAVE_MUJOCO
  if (check) {
    // a missing peer is a skip on a developer's machine, a failure in CI (scripts/setup.sh installs it)
    std::printf("twin_bench: built without MuJoCo (libmujoco-dev was not found when configuring)\n");
    return std::getenv("CI") ? 1 : 77;
  }
#endif
  if (repeats < 1) {
    std::fprintf(stderr, "twin_bench: usage: twin_bench [REPEATS >= 1] [MJCF_OUT] [POSES_CSV] [PEER_MD]\n");
    return 2;
  }
  const scenarios::ScenarioDef sc = scenarios::default_scenario();
  int status = 0;

  // 1. the recording
  const Recording rec = record(sc);
  const double steps = static_cast<double>(rec.cmds.size());
  const double sim_s = steps / sc.config.physics_hz;
  const std::size_t per_s = static_cast<std::size_t>(std::lround(sc.config.physics_hz));
  std::printf("<!-- twin_bench: %s, %.0f physics steps (%.2f s simulated at %.0f Hz), %zu container events, %zu moverobot legs, %d repeats -->\n",
              sc.name.c_str(), steps, sim_s, sc.config.physics_hz, rec.events.size(), rec.legs.size(), repeats);
  if (!rec.drive_copy_exact) {
    std::printf("\nThe bench's copy of the drive law did not follow the robot's: the legs' start states are not Bullet's.\n");
    status = 1;
  }

  // 2. the full twin and 3. the bare replay, interleaved so that a change of load hits both alike
  std::vector<double> twin_wall, bare_wall, twin_sps, bare_sps, twin_rtf, bare_rtf, ratio;
  bool same = true;
  for (int i = 0; i < repeats; ++i) {
    const auto t0 = Clock::now();
    const auto r = scenarios::run_scenario(sc);
    const double tw = seconds(Clock::now() - t0);
    const auto t1 = Clock::now();
    const std::uint64_t h = replay(sc, rec);
    const double bw = seconds(Clock::now() - t1);
    same = same && h == rec.last_hash;
    twin_wall.push_back(tw);
    bare_wall.push_back(bw);
    twin_sps.push_back(static_cast<double>(r.steps) / tw);
    bare_sps.push_back(steps / bw);
    twin_rtf.push_back(r.record.sim_time_s / tw);
    bare_rtf.push_back(sim_s / bw);
    ratio.push_back(tw / bw);
  }
  std::printf("\n### twin vs bare world\n\n| figure | median | min | max | unit |\n|---|---|---|---|---|\n");
  row("default day, full twin (run_scenario), wall", twin_wall, "s", "%.3f");
  row("default day, bare replay (HoldWorld::physics_step only), wall", bare_wall, "s", "%.3f");
  row("full twin, physics steps/s", twin_sps, "steps/s", "%.0f");
  row("bare replay, physics steps/s", bare_sps, "steps/s", "%.0f");
  row("full twin, real-time factor", twin_rtf, "x", "%.0f");
  row("bare replay, real-time factor", bare_rtf, "x", "%.0f");
  row("twin wall / bare wall (same run)", ratio, "", "%.3f");
  std::printf("\nReplay trajectory identical to the twin's (world state hash before the last step): **%s**\n", same ? "yes" : "NO");
  if (!same) status = 1;

#ifdef CARGOTWIN_HAVE_MUJOCO
  // 4. the peer: the same hold, the same commands, Bullet (the bare replay) and MuJoCo
  // (MuJoCo's warnings, such as the reset of a run that blew up, go to stderr, not into the tables;
  // a run that blew up is marked "diverged")
  mju_user_warning = [](const char* msg) { std::fprintf(stderr, "MuJoCo: %s\n", msg); };
  const hold::HoldWorld model_src(world_config(sc));
  const auto& rp = model_src.config().robot;
  const MjContact contact = hard_contact(model_src.world().dt());  // as hard as Bullet's (hard_contact)
  Model model;
  if (!load(model, model_src, rec, contact, mjcf_out.empty() ? "twin_bench_hold.xml" : mjcf_out)) return 1;
  MjPeer peer(model.m, model_src, rec.specs);

  std::vector<double> bt_sps, mj_sps, sp_ratio, cpu_ratio;
  std::vector<PoseSample> mj_poses;
  bool day_ok = true;
  for (int i = 0; i < repeats; ++i) {
    // wall time, and the process' CPU time beside it (what other programs on the machine change less)
    const auto t0 = Clock::now();
    const std::clock_t c0 = std::clock();
    (void)replay(sc, rec);
    const std::clock_t c1 = std::clock();
    bt_sps.push_back(steps / seconds(Clock::now() - t0));
    const auto t1 = Clock::now();
    mj_poses = mujoco_day(peer, rec, per_s, day_ok);
    const std::clock_t c2 = std::clock();
    mj_sps.push_back(steps / seconds(Clock::now() - t1));
    sp_ratio.push_back(bt_sps.back() / mj_sps.back());
    cpu_ratio.push_back(static_cast<double>(c2 - c1) / static_cast<double>(std::max<std::clock_t>(c1 - c0, 1)));
  }
  std::vector<std::pair<bool, std::array<double, 3>>> mj_final;  // the containers after the day in MuJoCo: parked, centre
  for (std::size_t k = 0; k < rec.specs.size(); ++k) mj_final.push_back({peer.container_parked(static_cast<int>(k)), peer.container_pos(static_cast<int>(k))});
  std::printf("\n### peer: the same hold in MuJoCo (robot, sprung casters, containers, clamp), the same recorded commands\n\n");
  std::printf("| figure | median | min | max | unit |\n|---|---|---|---|---|\n");
  row("Bullet 3.24 (HoldWorld, bare replay of the day), physics steps/s", bt_sps, "steps/s", "%.0f");
  row(std::string("MuJoCo ") + mj_versionString() + " (the same hold in MJCF, the same day), physics steps/s", mj_sps, "steps/s", "%.0f");
  row("Bullet steps/s / MuJoCo steps/s", sp_ratio, "", "%.2f");
  row("the same, from CPU time (MuJoCo's CPU time / Bullet's)", cpu_ratio, "", "%.2f");

  // the whole day, open loop from HOME
  const std::size_t n = std::min(rec.poses.size(), mj_poses.size());
  if (!poses_csv.empty()) {
    std::ofstream f(poses_csv);
    f << "t_s,bullet_x_m,bullet_y_m,bullet_yaw_deg,mujoco_x_m,mujoco_y_m,mujoco_yaw_deg\n";
    for (std::size_t i = 0; i < n; ++i)
      f << i << "," << rec.poses[i].x << "," << rec.poses[i].y << "," << deg(rec.poses[i].yaw) << "," << mj_poses[i].x << "," << mj_poses[i].y
        << "," << deg(mj_poses[i].yaw) << "\n";
  }
  const Fig day_end = gap(rec.poses[n - 1], mj_poses[n - 1]);

  // leg by leg
  const LegTable legs = run_legs(peer, rec, rp);
  const auto dcm = cm_of(legs.diff), ddeg = deg_of(legs.diff);
  std::ostringstream md;
  char buf[4096];
  auto put = [&](const char* fmt, auto... a) {
    std::snprintf(buf, sizeof buf, fmt, a...);
    md << buf;
  };
  const std::size_t nl = rec.legs.size();
  std::size_t within = 0;
  for (const auto& f : legs.diff) within += (f.cm <= 1.0 && f.deg <= 1.0) ? 1 : 0;
  const std::size_t wc = nl ? worst(dcm) : 0, wd = nl ? worst(ddeg) : 0;
  put("The whole day, open loop from HOME (%.0f s): the two robots end %.2f cm and %.2f deg apart. An open-loop replay adds up "
      "every leg's difference, and a robot a few centimetres off its track meets the bays' walls with its container; how the gap "
      "grows:\n\n| after | apart (cm) | yaw difference (deg) |\n|---|---|---|\n",
      static_cast<double>(n - 1), day_end.cm, day_end.deg);
  for (double frac : {0.1, 0.25, 0.5, 0.75, 1.0}) {
    const std::size_t i = std::min(n - 1, static_cast<std::size_t>(std::lround(frac * static_cast<double>(n - 1))));
    const Fig f = gap(rec.poses[i], mj_poses[i]);
    put("| %zu s | %.2f | %.2f |\n", i, f.cm, f.deg);
  }
  md << "\n";
  if (nl) {
    const Stats sc_ = stats(dcm), sd = stats(ddeg);
    put("Legs: %zu `moverobot` legs; %zu within 1 cm and 1 deg. End-pose difference: median %.2f cm and %.2f deg; worst %.2f cm (leg %zu) "
        "and %.2f deg (leg %zu).\n\n",
        nl, within, sc_.median, sd.median, sc_.max, wc + 1, sd.max, wd + 1);
    const Stats bs = stats(cm_of(legs.b_slip)), ms = stats(cm_of(legs.m_slip));
    const Stats bsd = stats(deg_of(legs.b_slip)), msd = stats(deg_of(legs.m_slip));
    put("Against the no-slip model (each engine's end pose against the pose dead-reckoned from its own wheel angles): Bullet median %.2f cm / "
        "%.2f deg, worst %.2f cm / %.2f deg; MuJoCo median %.2f cm / %.2f deg, worst %.2f cm / %.2f deg.\n\n",
        bs.median, bsd.median, bs.max, bsd.max, ms.median, msd.median, ms.max, msd.max);
    put("Wheel sinkage (the wheel radius less the wheel centre's mean height over the legs): Bullet %.3f mm, MuJoCo %.3f mm.\n\n", legs.b_sink_mm,
        legs.m_sink_mm);
    const Stats tc = stats(cm_of(legs.turns)), td = stats(deg_of(legs.turns));
    put("Where the difference comes from: Bullet - MuJoCo = (Bullet - its no-slip pose) - (MuJoCo - its no-slip pose) + (the two no-slip poses "
        "apart). The no-slip poses, which differ only by how far the wheels turned under the same commands, are apart by median %.2f cm / "
        "%.2f deg, worst %.2f cm / %.2f deg, against %.2f cm / %.2f deg between the engines' end poses; the tyres slip on the floor more in "
        "%s (median %.2f cm against %.2f cm), and %s is the closer to the no-slip model.\n\n",
        tc.median, td.median, tc.max, td.max, sc_.median, sd.median, bs.median >= ms.median ? "Bullet" : "MuJoCo", std::max(bs.median, ms.median),
        std::min(bs.median, ms.median), bs.median >= ms.median ? "MuJoCo" : "Bullet");
  }
  // stroke by stroke: each take and release from Bullet's state at its start
  const double hz = sc.config.physics_hz;
  std::vector<StrokeResult> strokes;
  bool strokes_ok = true;
  for (const auto& st : rec.strokes) {
    strokes.push_back(mujoco_stroke(peer, rec, st, hz));
    strokes_ok = strokes_ok && strokes.back().ok;
  }
  std::vector<std::string> stroke_fail;  // the check's complaints
  if (!rec.strokes.empty()) {
    put("Strokes: %zu takes and releases of the clamp (from the command that starts one to the step after which the gripper is no longer "
        "taking or releasing). MuJoCo starts each from Bullet's state at its start (chassis, wheels, drive law, every container, the one "
        "in the clamp) and replays the same commands; the poses are compared at Bullet's end step, the container's rotation between the "
        "engines as roll, pitch and yaw (Bullet's frame: pitch + is nose down), and MuJoCo's stroke runs on to its own end for its "
        "duration. Bounds (the check): container %.1f cm and %.2f deg in each angle, chassis %.1f cm and %.2f deg, durations %.2f s "
        "apart, the same outcome, the largest pitch to the chassis during the stroke (the container crossing a bed's edge) %.2f deg.\n\n",
        rec.strokes.size(), stroke_cm_bound, stroke_deg_bound, stroke_chassis_cm_bound, stroke_chassis_deg_bound, stroke_s_bound,
        stroke_tilt_bound_deg);
    md << "| stroke | start (s) | kind | container (kg) | Bullet (s) | MuJoCo (s) | container apart (cm) | roll, pitch, yaw (deg) | "
          "Bullet pitch, roll to chassis (deg) | largest pitch to chassis during the stroke, Bullet, MuJoCo (deg) | chassis apart (cm, deg) | "
          "MuJoCo stroke force: peak, 0.1 s mean peak (N) |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (std::size_t i = 0; i < rec.strokes.size(); ++i) {
      const Stroke& st = rec.strokes[i];
      const StrokeResult& r = strokes[i];
      const double tb = static_cast<double>(st.end - st.start) / hz;
      const double tm = r.end ? static_cast<double>(r.end - st.start) / hz : -1;
      const PoseGap ch = pose_gap(st.b_chassis, r.chassis);
      const Fig chf{ch.cm, std::abs(ch.yaw)};
      const double mass = st.container >= 0 ? rec.specs[static_cast<std::size_t>(st.container)].mass_kg : 0;
      PoseGap kg;
      double bp = 0, br = 0;
      if (st.container >= 0) {
        kg = pose_gap(st.b_container, r.container_pose);
        const auto e = euler_xyz(st.b_chassis.quat, st.b_container.quat);
        br = deg(e[0]);
        bp = deg(e[1]);
      }
      double bx = 0;
      for (const auto& [c, k] : st.b_track) bx = extreme(bx, pitch_to_chassis_deg(c, k));
      char tm_s[32];
      if (r.end) std::snprintf(tm_s, sizeof tm_s, "%.3f", tm);
      else std::snprintf(tm_s, sizeof tm_s, "> %.3f", tb + 3);
      put("| %zu | %.2f | %s%s | %d (%.0f) | %.3f | %s%s | %.2f | %.2f, %.2f, %.2f | %.2f, %.2f | %.2f, %.2f | %.2f, %.2f | %.0f, %.0f |\n", i + 1,
          static_cast<double>(st.start) / hz, st.take ? "take" : "release", st.outcome == sim::GripperState::failed ? " (failed)" : "",
          st.container + 1, mass, tb, tm_s, r.outcome != st.outcome ? " (other outcome)" : "", kg.cm, kg.roll, kg.pitch, kg.yaw, bp, br,
          bx, r.pitch_extreme_deg, chf.cm, chf.deg, r.force_peak_n, r.force_mean_peak_n);
      char why[256] = "";
      if (!r.ok) std::snprintf(why, sizeof why, "MuJoCo diverged");
      else if (r.outcome != st.outcome || r.container != (st.take ? st.container : st.s.clamped)) std::snprintf(why, sizeof why, "another outcome or container");
      else if (!r.end || std::abs(tm - tb) > stroke_s_bound) std::snprintf(why, sizeof why, "durations %.3f s and %s s", tb, tm_s);
      else if (kg.cm > stroke_cm_bound || std::max({std::abs(kg.roll), std::abs(kg.pitch), std::abs(kg.yaw)}) > stroke_deg_bound)
        std::snprintf(why, sizeof why, "the container ends %.2f cm and %.2f, %.2f, %.2f deg apart", kg.cm, kg.roll, kg.pitch, kg.yaw);
      else if (chf.cm > stroke_chassis_cm_bound || chf.deg > stroke_chassis_deg_bound)
        std::snprintf(why, sizeof why, "the chassis ends %.2f cm and %.2f deg apart", chf.cm, chf.deg);
      else if (std::abs(bx - r.pitch_extreme_deg) > stroke_tilt_bound_deg)
        std::snprintf(why, sizeof why, "the largest pitch to the chassis %.2f deg in Bullet, %.2f in MuJoCo", bx, r.pitch_extreme_deg);
      if (why[0]) stroke_fail.push_back("stroke " + std::to_string(i + 1) + " (" + (st.take ? "take" : "release") + "): " + why);
    }
    md << "\n";
  }
  // the held take (HeldTake): the heaviest container's take from the IOPort
  int held_i = -1;
  for (std::size_t i = 0; i < rec.strokes.size(); ++i) {
    const Stroke& st = rec.strokes[i];
    if (st.take && st.outcome == sim::GripperState::holding && st.container >= 0 &&
        (held_i < 0 || rec.specs[static_cast<std::size_t>(st.container)].mass_kg >
                           rec.specs[static_cast<std::size_t>(rec.strokes[static_cast<std::size_t>(held_i)].container)].mass_kg))
      held_i = static_cast<int>(i);
  }
  if (held_i >= 0) {
    const Stroke& st = rec.strokes[static_cast<std::size_t>(held_i)];
    const double at = 0.5 * model_src.layout().cell_m - 0.05;  // the bed's edge is the cells' border, half a cell ahead
    const HeldTake hb = held_take_bullet(sc, rec, st, at);
    bool hok = true;
    const HeldTake hm = held_take_mujoco(peer, rec, st, at, hok);
    put("The clamp's roll and pitch (free in Bullet's clamp): stroke %d, the take of container %d (%.0f kg), stopped by a hold when its centre "
        "is %.2f m ahead of the chassis' origin (5 cm past the IOPort bed's edge, which is %.1f mm above the deck), then held %.1f s. A "
        "container whose tilt is its own tips onto the deck's edge; a clamp that locks its pitch keeps it level on the bed's edge.\n\n"
        "| engine | centre ahead (m) | container pitch, roll to the chassis (deg) | chassis pitch (deg) |\n|---|---|---|---|\n"
        "| Bullet | %.3f | %.3f, %.3f | %.3f |\n| MuJoCo | %.3f | %.3f, %.3f | %.3f |\n\n"
        "Bound (the check): the two pitches within %.2f deg of each other.\n\n",
        held_i + 1, st.container + 1, rec.specs[static_cast<std::size_t>(st.container)].mass_kg, at, 1000 * (model_src.ioport_bed_top_m() - model_src.deck_top_m()),
        held_settle_s, hb.x_m, hb.pitch_deg, hb.roll_deg, hb.chassis_pitch_deg, hm.x_m, hm.pitch_deg, hm.roll_deg, hm.chassis_pitch_deg,
        held_pitch_bound_deg);
    if (!hb.held || !hm.held || !hok) stroke_fail.push_back("the held take did not reach its hold point in both engines, or MuJoCo diverged");
    else if (std::abs(hb.pitch_deg - hm.pitch_deg) > held_pitch_bound_deg || std::abs(hb.roll_deg - hm.roll_deg) > held_pitch_bound_deg)
      stroke_fail.push_back("the held take: the container's pitch to the chassis " + std::to_string(hb.pitch_deg) + " deg in Bullet, " +
                            std::to_string(hm.pitch_deg) + " deg in MuJoCo");
  } else {
    stroke_fail.push_back("no take onto the deck was recorded");
  }
  // where the containers ended (the day replayed in MuJoCo above, last repeat)
  md << "Containers after the day (hold frame):\n\n| container | mass (kg) | Bullet x, y, z (m) | MuJoCo x, y, z (m) | apart (cm) |\n|---|---|---|---|---|\n";
  for (std::size_t k = 0; k < rec.final_containers.size() && k < rec.specs.size(); ++k) {
    const auto& [in, b] = rec.final_containers[k];
    const auto& [parked, q] = mj_final[k];
    if (!in || parked) {
      put("| %zu | %.0f | %s | %s | |\n", k + 1, rec.specs[k].mass_kg, in ? "in the hold" : "removed", parked ? "removed" : "in the hold");
      continue;
    }
    put("| %zu | %.0f | %.3f, %.3f, %.3f | %.3f, %.3f, %.3f | %.2f |\n", k + 1, rec.specs[k].mass_kg, b[0], b[1], b[2], q[0], q[1], q[2],
        100 * std::hypot(b[0] - q[0], b[1] - q[1], b[2] - q[2]));
  }
  md << "\n";

  // the same legs with MuJoCo's contacts set otherwise: how much of the difference is theirs
  std::vector<std::string> other_lines;
  for (const MjContact& alt : check ? std::vector<MjContact>{} : alternative_contacts(model.m->opt.timestep)) {  // (not in the check: its bound is on the first)
    Model am;
    if (!load(am, model_src, rec, alt, model.path + "." + std::to_string(other_lines.size() + 1) + ".xml")) return 1;
    MjPeer ap(am.m, model_src, rec.specs);
    const LegTable t = run_legs(ap, rec, rp);
    bool aok = true;
    const auto ad = mujoco_day(ap, rec, per_s, aok);
    const Fig ae = gap(rec.poses[n - 1], ad[std::min(n, ad.size()) - 1]);
    const Stats c = stats(cm_of(t.diff)), g = stats(deg_of(t.diff)), ms = stats(cm_of(t.m_slip)), msd = stats(deg_of(t.m_slip));
    std::size_t in = 0;
    for (const auto& f : t.diff) in += (f.cm <= 1.0 && f.deg <= 1.0) ? 1 : 0;
    std::snprintf(buf, sizeof buf,
                  "| %s (solref %.4g s, solimp %.3g..%.3g, noslip %d) | %zu / %zu | %.2f, %.2f | %.2f, %.2f | %.2f, %.2f | %.3f | %.2f, %.2f%s |\n",
                  alt.name, alt.solref_timeconst, alt.solimp_dmin, alt.solimp_dmax, alt.noslip_iterations, in, t.diff.size(), c.median, g.median, c.max,
                  g.max, ms.median, msd.median, t.m_sink_mm, ae.cm, ae.deg, (t.ok && aok) ? "" : " (diverged)");
    other_lines.push_back(buf);
  }
  if (!other_lines.empty() && nl) {
    const Stats c = stats(dcm), g = stats(ddeg), ms = stats(cm_of(legs.m_slip)), msd = stats(deg_of(legs.m_slip));
    put("MuJoCo's contact settings and the legs (Bullet's own figures are those above; its sinkage %.3f mm):\n\n", legs.b_sink_mm);
    md << "| MuJoCo contacts | legs within 1 cm, 1 deg | Bullet - MuJoCo median (cm, deg) | worst (cm, deg) | MuJoCo vs no-slip median (cm, deg) | "
          "MuJoCo sinkage (mm) | day end (cm, deg) |\n|---|---|---|---|---|---|---|\n";
    put("| %s (solref %.4g s, solimp %.3g..%.3g, noslip %d) | %zu / %zu | %.2f, %.2f | %.2f, %.2f | %.2f, %.2f | %.3f | %.2f, %.2f |\n", contact.name,
        contact.solref_timeconst, contact.solimp_dmin, contact.solimp_dmax, contact.noslip_iterations, within, nl, c.median, g.median, c.max, g.max,
        ms.median, msd.median, legs.m_sink_mm, day_end.cm, day_end.deg);
    for (const auto& l : other_lines) md << l;
    md << "\n";
  }
  std::printf("\n%s", md.str().c_str());
  if (!day_ok || !legs.ok || !strokes_ok) {
    std::printf("MuJoCo diverged (NaN, or an acceleration it reset the run for) in the %s.\n", !day_ok ? "day's replay" : !legs.ok ? "legs" : "strokes");
    status = 1;
  }
  // the check (CTest): every leg within the target, 1 cm and 1 deg (issue 17), and every stroke
  // within its bounds (stroke_cm_bound ...)
  constexpr double leg_cm_bound = 1.0, leg_deg_bound = 1.0;
  if (check) {
    for (const auto& f : stroke_fail) {
      std::printf("%s\n", f.c_str());
      status = 1;
    }
    for (std::size_t i = 0; i < nl; ++i)
      if (legs.diff[i].cm > leg_cm_bound || legs.diff[i].deg > leg_deg_bound) {
        std::printf("leg %zu (%s): Bullet and MuJoCo end %.2f cm and %.2f deg apart (bound %.1f cm, %.1f deg)\n", i + 1, rec.legs[i].what.c_str(),
                    legs.diff[i].cm, legs.diff[i].deg, leg_cm_bound, leg_deg_bound);
        status = 1;
      }
    if (nl == 0) {
      std::printf("no moverobot leg was recorded\n");
      status = 1;
    }
    std::printf("twin_bench --check: %s\n", status == 0 ? "passed" : "FAILED");
  }

  if (!peer_md.empty()) {
    std::ostringstream page;
    page << "# The MuJoCo peer, leg by leg\n\n"
         << "Written by `bench/twin_bench` (bench/run.sh; simulated time only, so the figures do not depend on the machine's load). "
         << "Do not edit by hand.\n\n"
         << "The default day runs once in the twin (Bullet). Each `moverobot` leg (from the request to its reply) is then replayed in MuJoCo "
         << "from Bullet's state at the leg's start: the chassis' pose and velocity, the wheels' angles and speeds, the drive law's "
         << "integrators and brake, every container's pose and velocity, and the one in the clamp. Both engines get the same recorded "
         << "wheel and gripper commands through the same drive law (`robot::DriveLaw`); the MuJoCo model (`bench/mujoco_peer.hpp`) is "
         << "written from the same robot parameters and hold fixtures as the Bullet world: chassis, hinged wheels with the rotor's "
         << "inertia, the sprung casters' spring-damper and rolling resistance (as `Robot` computes them), their bump-stop housings, the "
         << "containers as free bodies and the clamp (x stroke servo, y locked, z free, yaw locked, roll and pitch free, as Bullet's: a "
         << "jaw in the chassis' tree whose joints are the stroke, z, roll and pitch, welded to the container while clamped).\n\n"
         << "The no-slip columns compare each engine with the closed forms of docs/FIDELITY.md: the pose dead-reckoned from that engine's "
         << "own wheel angles (v = r(wl + wr)/2, yaw rate r(wl - wr)/2b) against where its chassis really ended.\n\n";
    std::snprintf(buf, sizeof buf, "MuJoCo %s, contacts: %s (solref %.4g s, solimp %.3g..%.3g, noslip iterations %d); %d bodies, %d geoms; time step %.6f s.\n\n",
                  mj_versionString(), contact.name, contact.solref_timeconst, contact.solimp_dmin, contact.solimp_dmax, contact.noslip_iterations,
                  model.m->nbody, model.m->ngeom, model.m->opt.timestep);
    page << buf;
    page << md.str();
    page << "| leg | start (s) | steps | request | payload (kg) | Bullet: moved (cm, deg) | Bullet - MuJoCo (cm) | (deg) | Bullet vs no-slip (cm, deg) | "
            "MuJoCo vs no-slip (cm, deg) | no-slip poses apart (cm, deg) |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (std::size_t i = 0; i < nl; ++i) {
      const Leg& L = rec.legs[i];
      const Fig moved = gap(L.b_start, L.b_end);
      std::snprintf(buf, sizeof buf, "| %zu | %.2f | %zu | %s%s | %.0f | %.1f, %.1f | %.2f | %.2f | %.2f, %.2f | %.2f, %.2f | %.2f, %.2f |\n", i + 1,
                    static_cast<double>(L.start) / sc.config.physics_hz, L.end - L.start, L.what.c_str(), L.done ? "" : " (failed)", L.s.payload_kg,
                    moved.cm, moved.deg, legs.diff[i].cm, legs.diff[i].deg, legs.b_slip[i].cm, legs.b_slip[i].deg, legs.m_slip[i].cm,
                    legs.m_slip[i].deg, legs.turns[i].cm, legs.turns[i].deg);
      page << buf;
    }
    if (rec.legs_in_stroke) page << "\n" << rec.legs_in_stroke << " legs started during a gripper stroke (replayed with the clamp open).\n";
    page << "\nWhat still differs between the two models (bench/mujoco_peer.hpp says why each is as it is):\n\n"
         << "- Contacts: Bullet's are hard (sequential impulses, 20 iterations, split-impulse position correction); MuJoCo's are soft "
            "(a reference acceleration with solref and solimp, its Newton solver), here set as stiff as its time step allows. With MuJoCo's "
            "defaults the wheels sink into the floor and a loaded tyre creeps: the contact table's second row measures that.\n"
         << "- Friction: Bullet multiplies the two bodies' coefficients; the MJCF reproduces the products through geom priorities, exactly "
            "for the pairs that touch in the day (tyres, casters' housings and floor; containers on beds, deck and floor).\n"
         << "- The wheels: Bullet's wheel bodies have no gyroscopic term (robot/ddr.cpp); MuJoCo keeps the wheel body's own (its "
            "rotor inertia is the hinge's armature, without one).\n"
         << "- The clamp: Bullet's is a 6-dof joint (x a force-limited servo, y and yaw locked, z, roll and pitch free); MuJoCo's is a "
            "2 kg jaw on the chassis with the joints x (the stroke), z, roll and pitch, welded to the container while clamped, so y and "
            "yaw are held by the kinematic tree and z, roll and pitch meet only the jaw's inertia (its mass is taken from the chassis' "
            "so that the empty robot is Bullet's; while clamped it rides with the container, 1.3 to 2.1 % of the day's containers' masses). The stroke drives the jaw's x by a joint equality whose target moves at the planned "
            "speed: no force limit (the stroke table gives the forces MuJoCo needed: over 0.1 s they stay well inside Bullet's 450 N; "
            "the one-step peak of the heaviest take is the step its rear leaves the IOPort bed's edge and drops onto the deck, where "
            "Bullet's servo would clip it) and, being soft, it follows the target 3.5 mm behind at 0.2 m/s. The stroke's plan is "
            "HoldWorld::gripper_step's: both follow hold::ClampStroke (hold/gripper.hpp) with the same limits.\n"
         << "- The deck is frictionless in both (rollers); in MuJoCo it is condim 1, since a zero-friction pyramid (condim 3) is four "
            "equal rows on which MuJoCo's solver put 1e8 N in one step of a take.\n"
         << "- The casters: the same force law in both (Robot::caster_forces, applied before each step from the step's starting state).\n"
         << "- Bullet lets a container set down in its bay sleep; MuJoCo 2.2.2 steps it (part of MuJoCo's time in the steps/s ratio).\n";
    std::ofstream(peer_md) << page.str();
  }
#else
  (void)poses_csv;
  (void)peer_md;
  (void)per_s;
  std::printf("\nMuJoCo: not built (libmujoco-dev was not found when configuring; scripts/setup.sh installs it).\n");
#endif
  return status;
}
