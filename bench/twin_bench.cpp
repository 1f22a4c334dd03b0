// twin_bench: what the twin costs over its physics, and how it compares with a peer engine.
//
// 1. record : the default day runs once in the full twin; before every physics step the runner hands
//             over the commands about to act (wheel-speed set points, brake, gripper) and the bench
//             notes the containers the timeline delivered or removed at that step.
// 2. twin   : the default day in the full twin (run_scenario: bus, controllers, timeline, recorder,
//             invariant monitor), REPEATS times: wall time, physics steps/s, real-time factor.
// 3. bare   : the same hold world, stepped by HoldWorld::physics_step alone with the recorded commands
//             and deliveries replayed (no bus, no controllers, no recorder, no invariant monitor): the
//             robot's motor drives and the gripper's servo turn the commands into torques, and Bullet
//             steps. The world's state hash before the last step must equal the twin's (same world,
//             same commands, same trajectory); the bench says whether it did.
// 4. peer   : the robot alone in the hold (no containers) driven by the same recorded wheel commands,
//             in Bullet (HoldWorld) and in MuJoCo (an MJCF model written from the same layout and
//             robot parameters: masses, inertias, wheel radius, friction, time step), each through
//             the same drive law; steps/s of both, and how far apart the two robots end up.
//
// Each timed figure is measured REPEATS times; median, min and max are printed as Markdown table rows
// (the bench/run.sh script puts them into BENCH.md).
//
// usage: twin_bench [REPEATS] [MJCF_OUT] [POSES_CSV]
//   REPEATS default 5; MJCF_OUT: where to write the MuJoCo model; POSES_CSV: both robots' poses, per second
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "bench/bench_stats.hpp"
#include "hold/hold_world.hpp"
#include "robot/ddr.hpp"
#include "scenarios/runner.hpp"
#include "scenarios/scenario.hpp"

#ifdef CARGOTWIN_HAVE_MUJOCO
#include <mujoco/mujoco.h>
#endif

using namespace cargotwin;
using namespace cargotwin::bench;

namespace {

constexpr double pi = std::numbers::pi;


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

// what the timeline did to the world before a physics step
struct WorldEvent {
  std::size_t step;
  bool deliver;  // else: the container at the IOPort was removed
  int pid;
  double mass_kg;
};

struct Recording {
  std::vector<sim::Commands> cmds;  // one per physics step
  std::vector<WorldEvent> events;
  std::uint64_t last_hash = 0;      // the world's state hash before the last physics step
  double sim_time_s = 0;
};

// the hold world exactly as the runner builds it
hold::HoldWorldConfig world_config(const scenarios::ScenarioDef& sc) { return scenarios::world_config(sc, sc.seed); }

Recording record(const scenarios::ScenarioDef& sc) {
  Recording rec;
  std::size_t present = 0, known = 0;
  scenarios::RunOptions opt;
  opt.on_physics_step = [&](const hold::HoldWorld& hw, const sim::Commands& cmd) {
    const auto& ks = hw.containers();
    for (; known < ks.size(); ++known) {
      rec.events.push_back({rec.cmds.size(), true, ks[known].pid, ks[known].mass_kg});
      ++present;
    }
    std::size_t now = 0;
    for (const auto& k : ks) now += k.present ? 1 : 0;
    for (; present > now; --present) rec.events.push_back({rec.cmds.size(), false, 0, 0});
    rec.cmds.push_back(cmd);
    rec.last_hash = hw.world().state_hash();
  };
  const auto r = scenarios::run_scenario(sc, opt);
  rec.sim_time_s = r.record.sim_time_s;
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

// the robot's pose in the hold frame, sampled once per simulated second
struct PoseSample {
  double x, y, yaw;
};

// the wheel commands alone (no gripper): what the peer comparison replays
sim::Commands wheels_only(sim::Commands c) {
  c.gripper = sim::GripperCommand::none;
  c.gripper_hold = false;
  return c;
}

std::vector<PoseSample> robot_only_bullet(const scenarios::ScenarioDef& sc, const Recording& rec) {
  hold::HoldWorld hw(world_config(sc));
  std::vector<PoseSample> out;
  const std::size_t per_s = static_cast<std::size_t>(std::lround(sc.config.physics_hz));
  for (std::size_t s = 0; s < rec.cmds.size(); ++s) {
    hw.physics_step(wheels_only(rec.cmds[s]));
    if ((s + 1) % per_s == 0 || s + 1 == rec.cmds.size()) {
      const auto t = hw.robot().truth();
      out.push_back({t.x_m, t.y_m, t.yaw_rad});
    }
  }
  return out;
}

#ifdef CARGOTWIN_HAVE_MUJOCO

// the MJCF model of the same hold and robot, in Bullet's frame (X = x, Y = -y, Z = z: right-handed,
// z up). Static fixtures are the hold world's own boxes and frictions (HoldWorld::fixture_boxes).
// Friction: Bullet multiplies the two bodies' coefficients; MuJoCo takes the higher-priority geom's,
// so the robot's geoms carry priority 1 and the product with the floor's coefficient. The motor's
// rotor inertia, which Bullet adds to the wheel's inertia about its axle, is the hinge's armature here
// (MuJoCo requires a body's principal moments to satisfy the triangle inequality).
std::string mjcf(const hold::HoldWorld& hw) {
  const auto& cfg = hw.config();
  const auto& p = cfg.robot;
  const double mu_floor = cfg.floor_friction;
  std::ostringstream x;
  x.precision(9);
  x << "<mujoco model=\"cargotwin-hold\">\n"
    << "  <compiler angle=\"radian\" inertiafromgeom=\"false\"/>\n"
    << "  <option timestep=\"" << hw.world().dt() << "\" gravity=\"0 0 -9.81\"/>\n"
    << "  <worldbody>\n";
  int n = 0;
  for (const auto& b : hw.fixture_boxes()) {
    x << "    <geom name=\"" << to_string(b.role) << n++ << "\" type=\"box\" size=\"" << b.half[0] << " " << b.half[1] << " " << b.half[2]
      << "\" pos=\"" << b.pos[0] << " " << -b.pos[1] << " " << b.pos[2] << "\" friction=\"" << b.friction << " 0 0\"/>\n";
  }
  const auto start = hw.world().pose(hw.robot().chassis());
  const double hh = 0.5 * (p.chassis_top_m - p.chassis_bottom_m);
  const double r2 = p.chassis_radius_m * p.chassis_radius_m, h = 2 * hh, zc = p.chassis_bottom_m + hh;
  const double ixx = p.chassis_mass_kg * (3 * r2 + h * h) / 12.0 + p.chassis_mass_kg * zc * zc;
  const double izz = 0.5 * p.chassis_mass_kg * r2;
  const double iw = 0.5 * p.wheel_mass_kg * p.wheel_radius_m * p.wheel_radius_m;
  x << "    <body name=\"chassis\" pos=\"" << start.pos[0] << " " << -start.pos[1] << " 0\" euler=\"0 0 " << -start.yaw << "\">\n"
    << "      <freejoint/>\n"
    << "      <inertial pos=\"0 0 0\" mass=\"" << p.chassis_mass_kg << "\" diaginertia=\"" << ixx << " " << ixx << " " << izz << "\"/>\n"
    << "      <geom type=\"cylinder\" size=\"" << p.chassis_radius_m << " " << hh << "\" pos=\"0 0 " << zc << "\" priority=\"1\" friction=\""
    << p.deck_friction * mu_floor << " 0 0\"/>\n"
    << "      <geom type=\"box\" size=\"" << p.deck_half_m << " " << p.deck_half_m << " " << 0.5 * p.deck_thickness_m << "\" pos=\"0 0 "
    << p.chassis_top_m + 0.5 * p.deck_thickness_m << "\" priority=\"1\" friction=\"" << p.deck_friction * mu_floor << " 0 0\"/>\n";
  for (double s : {1.0, -1.0})
    x << "      <geom type=\"sphere\" size=\"" << p.caster_radius_m << "\" pos=\"" << s * p.caster_offset_m << " 0 "
      << p.caster_radius_m + p.caster_lift_m << "\" priority=\"1\" friction=\"" << p.caster_friction * mu_floor << " 0 0\"/>\n";
  for (int i = 0; i < 2; ++i) {
    const double side = i == 0 ? 1.0 : -1.0;
    x << "      <body name=\"" << (i == 0 ? "wheel_left" : "wheel_right") << "\" pos=\"0 " << side * p.wheel_half_track_m << " "
      << p.wheel_radius_m << "\">\n"
      << "        <joint name=\"" << (i == 0 ? "left" : "right") << "\" type=\"hinge\" axis=\"0 1 0\" armature=\""
      << p.rotor_inertia_kgm2 << "\"/>\n"
      << "        <inertial pos=\"0 0 0\" mass=\"" << p.wheel_mass_kg << "\" diaginertia=\"" << iw << " " << iw << " " << iw << "\"/>\n"
      << "        <geom type=\"sphere\" size=\"" << p.wheel_radius_m << "\" priority=\"1\" friction=\"" << p.wheel_friction * mu_floor
      << " 0 0\"/>\n"
      << "      </body>\n";
  }
  x << "    </body>\n  </worldbody>\n"
    << "  <actuator>\n    <motor joint=\"left\" gear=\"1\"/>\n    <motor joint=\"right\" gear=\"1\"/>\n  </actuator>\n"
    << "</mujoco>\n";
  return x.str();
}

struct MjRun {
  std::vector<PoseSample> poses;
  bool ok = true;
};

MjRun robot_only_mujoco(const mjModel* m, const Recording& rec, const robot::RobotParams& p, double physics_hz) {
  MjRun out;
  mjData* d = mj_makeData(m);
  const int body = mj_name2id(m, mjOBJ_BODY, "chassis");
  const int dof[2] = {m->jnt_dofadr[mj_name2id(m, mjOBJ_JOINT, "left")], m->jnt_dofadr[mj_name2id(m, mjOBJ_JOINT, "right")]};
  robot::DriveLaw drive;  // the robot's own drive law (robot/ddr.hpp), applied to the MuJoCo model
  const double dt = m->opt.timestep;
  const std::size_t per_s = static_cast<std::size_t>(std::lround(physics_hz));
  for (std::size_t s = 0; s < rec.cmds.size(); ++s) {
    for (int i = 0; i < 2; ++i) d->ctrl[i] = drive.torque(p, i, d->qvel[dof[i]], rec.cmds[s], dt);
    mj_step(m, d);
    if ((s + 1) % per_s == 0 || s + 1 == rec.cmds.size()) {
      const mjtNum* xp = d->xpos + 3 * body;
      const mjtNum* xm = d->xmat + 9 * body;
      // Bullet's frame back to the hold's: y and the yaw change sign
      out.poses.push_back({xp[0], -xp[1], -std::atan2(xm[3], xm[0])});
      if (!std::isfinite(xp[0])) out.ok = false;
    }
  }
  mj_deleteData(d);
  return out;
}

#endif

}  // namespace

int main(int argc, char** argv) {
  const int repeats = argc > 1 ? std::atoi(argv[1]) : 5;
  const std::string mjcf_out = argc > 2 ? argv[2] : "";
  const std::string poses_csv = argc > 3 ? argv[3] : "";
  if (repeats < 1) {
    std::fprintf(stderr, "twin_bench: usage: twin_bench [REPEATS >= 1] [MJCF_OUT]\n");
    return 2;
  }
  const scenarios::ScenarioDef sc = scenarios::default_scenario();

  // 1. the recording
  const Recording rec = record(sc);
  const double steps = static_cast<double>(rec.cmds.size());
  const double sim_s = steps / sc.config.physics_hz;
  std::printf("<!-- twin_bench: %s, %.0f physics steps (%.2f s simulated at %.0f Hz), %zu container events, %d repeats -->\n",
              sc.name.c_str(), steps, sim_s, sc.config.physics_hz, rec.events.size(), repeats);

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

  // 4. the peer: the robot alone, the same wheel commands, Bullet and MuJoCo
  std::vector<double> bt_sps;
  std::vector<PoseSample> bt_poses;
  for (int i = 0; i < repeats; ++i) {
    const auto t0 = Clock::now();
    bt_poses = robot_only_bullet(sc, rec);
    bt_sps.push_back(steps / seconds(Clock::now() - t0));
  }
  std::printf("\n### peer: the robot alone in the hold, the same recorded wheel commands\n\n");
  std::printf("| figure | median | min | max | unit |\n|---|---|---|---|---|\n");
  row("Bullet 3.24 (HoldWorld, robot only), physics steps/s", bt_sps, "steps/s", "%.0f");
#ifdef CARGOTWIN_HAVE_MUJOCO
  const hold::HoldWorld model_src(world_config(sc));
  const std::string xml = mjcf(model_src);
  const std::string path = mjcf_out.empty() ? "twin_bench_hold.xml" : mjcf_out;
  std::ofstream(path) << xml;
  char err[1000] = "";
  mjModel* m = mj_loadXML(path.c_str(), nullptr, err, sizeof err);
  if (!m) {
    std::printf("\nMuJoCo could not load the model %s: %s\n", path.c_str(), err);
    return 1;
  }
  std::vector<double> mj_sps, sp_ratio;
  MjRun mj;
  for (int i = 0; i < repeats; ++i) {
    const auto t0 = Clock::now();
    mj = robot_only_mujoco(m, rec, model_src.config().robot, sc.config.physics_hz);
    mj_sps.push_back(steps / seconds(Clock::now() - t0));
    sp_ratio.push_back(bt_sps[static_cast<std::size_t>(i)] / mj_sps.back());
  }
  row(std::string("MuJoCo ") + mj_versionString() + " (same model in MJCF), physics steps/s", mj_sps, "steps/s", "%.0f");
  row("Bullet steps/s / MuJoCo steps/s", sp_ratio, "", "%.2f");
  // how close: the two robots' poses, second by second and at the end
  double max_d = 0, at = 0;
  const std::size_t n = std::min(bt_poses.size(), mj.poses.size());
  for (std::size_t i = 0; i < n; ++i) {
    const double dd = std::hypot(bt_poses[i].x - mj.poses[i].x, bt_poses[i].y - mj.poses[i].y);
    if (dd > max_d) {
      max_d = dd;
      at = static_cast<double>(i + 1);
    }
  }
  auto deg = [](double a) { return a * 180.0 / pi; };
  if (!poses_csv.empty()) {
    std::ofstream f(poses_csv);
    f << "t_s,bullet_x_m,bullet_y_m,bullet_yaw_deg,mujoco_x_m,mujoco_y_m,mujoco_yaw_deg\n";
    for (std::size_t i = 0; i < n; ++i)
      f << i + 1 << "," << bt_poses[i].x << "," << bt_poses[i].y << "," << deg(bt_poses[i].yaw) << "," << mj.poses[i].x << ","
        << mj.poses[i].y << "," << deg(mj.poses[i].yaw) << "\n";
  }
  auto wrap = [](double a) { return std::remainder(a, 2 * pi); };
  const auto& b = bt_poses.back();
  const auto& q = mj.poses.back();
  std::printf("\nModel: `%s` (ngeom %d, nbody %d, timestep %.6f s, MuJoCo's default solver). Final pose after the same %.0f commands "
              "(hold frame):\n\n",
              path.c_str(), m->ngeom, m->nbody, m->opt.timestep, steps);
  std::printf("| engine | x (m) | y (m) | yaw (deg) |\n|---|---|---|---|\n");
  std::printf("| Bullet | %.4f | %.4f | %.2f |\n| MuJoCo | %.4f | %.4f | %.2f |\n", b.x, b.y, deg(wrap(b.yaw)), q.x, q.y, deg(wrap(q.yaw)));
  // open-loop replay: differences in each turn add up; the table shows how they grow along the run
  std::printf("\n| after | distance between the two robots (m) | yaw difference (deg) |\n|---|---|---|\n");
  for (double frac : {0.05, 0.1, 0.25, 0.5, 1.0}) {
    const std::size_t i = std::min(n - 1, static_cast<std::size_t>(std::ceil(frac * static_cast<double>(n))) - 1);
    std::printf("| %.0f s (%.0f%%) | %.4f | %.2f |\n", static_cast<double>(i + 1), 100 * frac,
                std::hypot(bt_poses[i].x - mj.poses[i].x, bt_poses[i].y - mj.poses[i].y), deg(std::abs(wrap(bt_poses[i].yaw - mj.poses[i].yaw))));
  }
  std::printf("\nFinal distance %.4f m, yaw difference %.2f deg; largest distance along the way %.4f m (at t=%.0f s)%s.\n",
              std::hypot(b.x - q.x, b.y - q.y), deg(std::abs(wrap(b.yaw - q.yaw))), max_d, at, mj.ok ? "" : " (MuJoCo diverged: NaN)");
  mj_deleteModel(m);
#else
  std::printf("\nMuJoCo: not built (libmujoco-dev was not found when configuring; scripts/setup.sh installs it).\n");
#endif
  return 0;
}
