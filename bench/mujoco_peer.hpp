#pragma once
// The hold in MuJoCo, for twin_bench's peer comparison: the same robot (chassis, hinged wheels with
// the rotor's inertia, sprung casters, the bump-stop housings), the hold's fixtures, the containers
// as free bodies and the gripper's clamp (a jaw on the chassis, below), written as MJCF from the
// same parameters the Bullet world is built from (robot::RobotParams, HoldWorld::fixture_boxes, the containers' masses), and stepped
// with the same laws: the robot's drive law (robot::DriveLaw), the casters' spring-damper and ball
// rolling resistance as Robot::caster_forces computes them, and the clamp's stroke as
// HoldWorld::gripper_step drives it.
//
// Frames: MuJoCo's world frame is Bullet's (X = x, Y = -y, Z = z of the hold frame, right-handed);
// body frames are the Bullet bodies' (chassis origin on the floor below the axle midpoint, which is
// also its centre of mass). Hold-frame poses come out of pose().
//
// Only twin_bench includes this (bench/CMakeLists.txt links MuJoCo into twin_bench alone).
#include <mujoco/mujoco.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "hold/gripper.hpp"
#include "hold/hold_world.hpp"
#include "robot/ddr.hpp"
#include "robot/params.hpp"
#include "sim/controller.hpp"

namespace cargotwin::bench {

// a body's state in Bullet's (= MuJoCo's) world frame: origin, orientation (w, x, y, z), linear
// velocity of the origin (the centre of mass), angular velocity (world axes)
struct BodyState {
  double pos[3] = {0, 0, 0};
  double quat[4] = {1, 0, 0, 0};
  double lin[3] = {0, 0, 0};
  double ang[3] = {0, 0, 0};
};

// the hold-frame pose of a robot
struct PoseSample {
  double x = 0, y = 0, yaw = 0;
};

// a container as the peer builds it
struct ContainerSpec {
  double mass_kg = 0;
  double friction = 0;  // its own coefficient (Bullet multiplies it with the other body's)
};

// how MuJoCo's contacts are set: MuJoCo's defaults, or made as stiff as its time step allows (the
// Bullet contacts are hard constraints with split-impulse position correction)
struct MjContact {
  const char* name = "MuJoCo defaults";
  double solref_timeconst = 0.02;  // s
  double solimp_dmin = 0.9, solimp_dmax = 0.95;
  int noslip_iterations = 0;       // > 0: MuJoCo's no-slip post-pass (hard friction, no creep)
};

// the clamp's jaw: a light body whose joints are the clamp's free and servoed directions. Its weld
// to the container is soft in MuJoCo's way: the constraint's compliance scales with the inverse
// inertia it acts on, which the light jaw dominates, so the weld is only as stiff as the jaw is heavy.
// With the stiffest solref the step allows, 0.5 kg and 2 kg give the same strokes to 0.01 cm.
struct MjJaw {
  double mass_kg = 2.0;
  double inertia_kgm2 = 0.02;  // each principal moment (a 2 kg plate about 0.3 m across)
};

// w x y z -> the rotation matrix's row-major elements
inline void mat_of_quat(const double* q, double r[9]) {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  r[0] = 1 - 2 * (y * y + z * z), r[1] = 2 * (x * y - w * z), r[2] = 2 * (x * z + w * y);
  r[3] = 2 * (x * y + w * z), r[4] = 1 - 2 * (x * x + z * z), r[5] = 2 * (y * z - w * x);
  r[6] = 2 * (x * z - w * y), r[7] = 2 * (y * z + w * x), r[8] = 1 - 2 * (x * x + y * y);
}

// b's orientation in a's frame as Bullet's 6-dof joint reads it (RO_XYZ: R = Rx(roll) Ry(pitch)
// Rz(yaw)), in radians: {roll, pitch, yaw}; a and b are w x y z, Bullet's (= MuJoCo's) world frame
inline std::array<double, 3> euler_xyz(const double* qa, const double* qb) {
  double ra[9], rb[9], r[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  mat_of_quat(qa, ra);
  mat_of_quat(qb, rb);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) r[3 * i + j] += ra[3 * k + i] * rb[3 * k + j];
  return {std::atan2(-r[5], r[8]), std::asin(std::clamp(r[2], -1.0, 1.0)), std::atan2(-r[1], r[0])};
}

inline double yaw_of_quat_bt(const double* q) {  // w x y z: the body's x axis projected on the floor, Bullet frame
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  return std::atan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z));
}

// the MJCF text. Friction: Bullet multiplies the two bodies' coefficients; MuJoCo takes the geom's
// of higher priority, or the larger of two at equal priority. So the robot's geoms (priority 1)
// carry their product with the floor's coefficient (the only fixture they may touch), the deck its
// product with the container's; the fixtures (priority 0) carry their product with the container's,
// and the containers 0 (the larger of the two is then the fixture's product).
inline std::string mjcf(const hold::HoldWorld& hw, const std::vector<ContainerSpec>& ks, const MjContact& contact, const MjJaw& jaw = {}) {
  const auto& cfg = hw.config();
  const auto& p = cfg.robot;
  const double mu_floor = cfg.floor_friction;
  const double mu_k = ks.empty() ? 0.0 : ks.front().friction;
  const double h = hw.container_height_m(), s = cfg.container_side_m;
  std::ostringstream x;
  x.precision(12);
  x << "<mujoco model=\"cargotwin-hold\">\n"
    << "  <compiler angle=\"radian\" inertiafromgeom=\"false\"/>\n"
    << "  <option timestep=\"" << hw.world().dt() << "\" gravity=\"0 0 " << -sim::WorldConfig{}.gravity << "\" noslip_iterations=\""
    << contact.noslip_iterations << "\"/>\n"
    << "  <size nconmax=\"400\" njmax=\"2400\"/>\n"
    << "  <default><geom solref=\"" << contact.solref_timeconst << " 1\" solimp=\"" << contact.solimp_dmin << " " << contact.solimp_dmax
    << " 0.001\"/></default>\n"
    << "  <worldbody>\n";
  int n = 0;
  for (const auto& b : hw.fixture_boxes())
    x << "    <geom name=\"" << to_string(b.role) << n++ << "\" type=\"box\" size=\"" << b.half[0] << " " << b.half[1] << " " << b.half[2] << "\" pos=\""
      << b.pos[0] << " " << -b.pos[1] << " " << b.pos[2] << "\" friction=\"" << b.friction * mu_k << " 0 0\"/>\n";
  const auto start = hw.world().pose(hw.robot().chassis());
  const double hh = 0.5 * (p.chassis_top_m - p.chassis_bottom_m);
  const double r2 = p.chassis_radius_m * p.chassis_radius_m, hc = 2 * hh, zc = p.chassis_bottom_m + hh;
  // as Robot builds it: a solid cylinder about its centre, shifted to the body origin on the floor
  const double ixx = p.chassis_mass_kg * (3 * r2 + hc * hc) / 12.0 + p.chassis_mass_kg * zc * zc;
  const double izz = 0.5 * p.chassis_mass_kg * r2;
  // the jaw rests at the clamp's frame (Bullet's: above the deck at the container's centre height);
  // the chassis body is Bullet's less the resting jaw, so that the two together are Bullet's chassis
  const double za = p.chassis_top_m + p.deck_thickness_m + h / 2, mj = jaw.mass_kg, ij = jaw.inertia_kgm2;
  const double mc = p.chassis_mass_kg - mj, zcm = -mj * za / mc;
  const double cxx = ixx - ij - mj * za * za - mc * zcm * zcm, czz = izz - ij;
  const double iw = 0.5 * p.wheel_mass_kg * p.wheel_radius_m * p.wheel_radius_m;
  x << "    <body name=\"chassis\" pos=\"" << start.pos[0] << " " << -start.pos[1] << " 0\" euler=\"0 0 " << -start.yaw << "\">\n"
    << "      <freejoint name=\"chassis\"/>\n"
    << "      <inertial pos=\"0 0 " << zcm << "\" mass=\"" << mc << "\" diaginertia=\"" << cxx << " " << cxx << " " << czz << "\"/>\n"
    << "      <geom name=\"body\" type=\"cylinder\" size=\"" << p.chassis_radius_m << " " << hh << "\" pos=\"0 0 " << zc << "\" priority=\"1\" friction=\""
    << p.deck_friction * mu_floor << " 0 0\"/>\n"
    << "      <geom name=\"deck\" type=\"box\" size=\"" << p.deck_half_m << " " << p.deck_half_m << " " << 0.5 * p.deck_thickness_m << "\" pos=\"0 0 "
    << p.chassis_top_m + 0.5 * p.deck_thickness_m << "\" priority=\"1\" friction=\"" << p.deck_friction * mu_k << " 0 0\""
    << (p.deck_friction * mu_k == 0 ? " condim=\"1\"" : "") << "/>\n";
  // (a frictionless deck is condim 1: with a zero coefficient MuJoCo's friction pyramid is four equal
  // rows, on which its solver put 1e8 N in one step of a take and threw the container out of the hold)
  // the casters' housings: rigid spheres caster_lift_m above the floor at the ride height, the bump
  // stops; the sprung balls themselves are forces (MjPeer::caster_forces), as in Bullet
  for (double sx : {1.0, -1.0})
    x << "      <geom name=\"caster_housing" << (sx > 0 ? "_front" : "_back") << "\" type=\"sphere\" size=\"" << p.caster_radius_m << "\" pos=\""
      << sx * p.caster_offset_m << " 0 " << p.caster_radius_m + p.caster_lift_m << "\" priority=\"1\" friction=\"" << p.caster_friction * mu_floor
      << " 0 0\"/>\n";
  for (int i = 0; i < 2; ++i) {
    const double side = i == 0 ? 1.0 : -1.0;
    // the rotor's inertia, which Bullet adds to the wheel's about its axle, is the hinge's armature
    // (MuJoCo wants a body's principal moments to satisfy the triangle inequality)
    x << "      <body name=\"" << (i == 0 ? "wheel_left" : "wheel_right") << "\" pos=\"0 " << side * p.wheel_half_track_m << " " << p.wheel_radius_m
      << "\">\n"
      << "        <joint name=\"" << (i == 0 ? "left" : "right") << "\" type=\"hinge\" axis=\"0 1 0\" armature=\"" << p.rotor_inertia_kgm2 << "\"/>\n"
      << "        <inertial pos=\"0 0 0\" mass=\"" << p.wheel_mass_kg << "\" diaginertia=\"" << iw << " " << iw << " " << iw << "\"/>\n"
      << "        <geom type=\"sphere\" size=\"" << p.wheel_radius_m << "\" priority=\"1\" friction=\"" << p.wheel_friction * mu_floor << " 0 0\"/>\n"
      << "      </body>\n";
  }
  // the clamp's jaw, in the chassis' tree: y and yaw are held by the tree (exactly), the stroke is
  // the x slide (driven by the joint equality lock_jaw_x), and z, roll and pitch are joints that,
  // while a container is clamped, nothing resists but the jaw's own small inertia; the hinges in
  // Bullet's order (roll, then pitch). No geom: it touches nothing. MjPeer puts its y where the
  // container was clamped (body_pos) and welds it to the container's centre.
  x << "      <body name=\"jaw\" pos=\"0 0 " << za << "\">\n"
    << "        <joint name=\"jaw_x\" type=\"slide\" axis=\"1 0 0\"/>\n"
    << "        <joint name=\"jaw_z\" type=\"slide\" axis=\"0 0 1\"/>\n"
    << "        <joint name=\"jaw_roll\" type=\"hinge\" axis=\"1 0 0\"/>\n"
    << "        <joint name=\"jaw_pitch\" type=\"hinge\" axis=\"0 1 0\"/>\n"
    << "        <inertial pos=\"0 0 0\" mass=\"" << mj << "\" diaginertia=\"" << ij << " " << ij << " " << ij << "\"/>\n"
    << "      </body>\n";
  x << "    </body>\n";
  for (std::size_t k = 0; k < ks.size(); ++k) {
    const double m = ks[k].mass_kg;
    const double ixy = m * (s * s + h * h) / 12.0, iz = m * (s * s + s * s) / 12.0;
    // parked outside the hold until delivered (MjPeer::park: no contacts, held still)
    x << "    <body name=\"container" << k << "\" pos=\"" << -10.0 - 2.0 * static_cast<double>(k) << " 0 1\">\n"
      << "      <freejoint/>\n"
      << "      <inertial pos=\"0 0 0\" mass=\"" << m << "\" diaginertia=\"" << ixy << " " << ixy << " " << iz << "\"/>\n"
      << "      <geom name=\"container" << k << "\" type=\"box\" size=\"" << s / 2 << " " << s / 2 << " " << h / 2 << "\" friction=\"0 0 0\"/>\n"
      << "    </body>\n";
  }
  // the clamp: Bullet's is a 6-dof joint between the chassis' frame at the container's centre height
  // above the deck and the container's centre: x a servo, y locked, z free, yaw locked, roll and
  // pitch free (hold/hold_world.hpp). Here the jaw's weld to the container (active while clamped)
  // and the jaw's joints: lock_jaw_x is the stroke (MjPeer moves its target); the locks of jaw_z,
  // jaw_roll and jaw_pitch are active only while nothing is clamped, so that the empty jaw rides
  // still on the chassis (they act on the jaw alone then). Bullet's joints are hard: these are as
  // stiff as the time step allows.
  std::ostringstream stiff;
  stiff.precision(12);
  stiff << " solref=\"" << 2 * hw.world().dt() << " 1\" solimp=\"0.99 0.999 0.001\"";
  x << "  </worldbody>\n  <equality>\n";
  for (std::size_t k = 0; k < ks.size(); ++k)
    x << "    <weld name=\"clamp" << k << "\" body1=\"jaw\" body2=\"container" << k << "\" active=\"false\"" << stiff.str() << "/>\n";
  for (const char* j : {"jaw_x", "jaw_z", "jaw_roll", "jaw_pitch"})
    x << "    <joint name=\"lock_" << j << "\" joint1=\"" << j << "\" polycoef=\"0 0 0 0 0\"" << stiff.str() << "/>\n";
  x << "  </equality>\n"
    << "  <actuator>\n    <motor joint=\"left\" gear=\"1\"/>\n    <motor joint=\"right\" gear=\"1\"/>\n"
    << "  </actuator>\n"
    << "</mujoco>\n";
  return x.str();
}

// The MuJoCo hold in motion: the state set from Bullet's, then stepped with the commands.
class MjPeer {
 public:
  // m: compiled from mjcf() with the same hold and containers (this object changes its run-time
  // fields: equality switches and targets, the jaw's place, the parked containers' contact bits)
  MjPeer(mjModel* m, const hold::HoldWorld& hw, const std::vector<ContainerSpec>& ks) : m_(m), p_(hw.config().robot), ks_(ks) {
    d_ = mj_makeData(m_);
    auto id = [&](mjtObj t, const std::string& n) {
      const int i = mj_name2id(m_, t, n.c_str());
      if (i < 0) throw std::runtime_error("twin_bench: the MJCF model has no " + n);
      return i;
    };
    chassis_ = id(mjOBJ_BODY, "chassis");
    wheel_body_[0] = id(mjOBJ_BODY, "wheel_left");
    wheel_body_[1] = id(mjOBJ_BODY, "wheel_right");
    free_q_ = m_->jnt_qposadr[id(mjOBJ_JOINT, "chassis")];
    free_v_ = m_->jnt_dofadr[id(mjOBJ_JOINT, "chassis")];
    for (int i = 0; i < 2; ++i) {
      const int j = id(mjOBJ_JOINT, i == 0 ? "left" : "right");
      wheel_q_[i] = m_->jnt_qposadr[j];
      wheel_v_[i] = m_->jnt_dofadr[j];
    }
    for (std::size_t k = 0; k < ks_.size(); ++k) {
      const int b = id(mjOBJ_BODY, "container" + std::to_string(k));
      k_body_.push_back(b);
      k_q_.push_back(m_->jnt_qposadr[m_->body_jntadr[b]]);
      k_v_.push_back(m_->jnt_dofadr[m_->body_jntadr[b]]);
      k_geom_.push_back(id(mjOBJ_GEOM, "container" + std::to_string(k)));
      k_weld_.push_back(id(mjOBJ_EQUALITY, "clamp" + std::to_string(k)));
      park_q_.push_back({d_->qpos[k_q_.back()], d_->qpos[k_q_.back() + 1], d_->qpos[k_q_.back() + 2]});
    }
    jaw_ = id(mjOBJ_BODY, "jaw");
    for (int a = 0; a < 4; ++a) {
      const int j = id(mjOBJ_JOINT, jaw_joint[a]);
      jaw_q_[a] = m_->jnt_qposadr[j];
      jaw_v_[a] = m_->jnt_dofadr[j];
      jaw_lock_[a] = id(mjOBJ_EQUALITY, std::string("lock_") + jaw_joint[a]);
    }
    reach_ = hw.layout().cell_m;
    reset();
  }
  ~MjPeer() { mj_deleteData(d_); }
  MjPeer(const MjPeer&) = delete;
  MjPeer& operator=(const MjPeer&) = delete;

  // the model's initial state: the robot at HOME at rest, every container parked, the clamp open
  void reset() {
    mj_resetData(m_, d_);
    drive_ = robot::DriveLaw{};
    for (std::size_t k = 0; k < ks_.size(); ++k) park(static_cast<int>(k));
    unclamp();
    stroke_force_peak_ = stroke_force_mean_peak_ = force_sum_ = 0;
    force_ring_.fill(0);
    force_n_ = 0;
    gripper_ = sim::GripperState::empty;
    stroke_.stop();
    steps_ = 0;
    unstable_ = false;
  }

  // the robot's state from Bullet's: chassis pose and velocity, the wheels' angles and speeds
  // relative to the chassis, the drive law's integrators and brake
  void set_robot(const BodyState& c, const double wheel_angle[2], const double wheel_rate[2], const robot::DriveLaw& drive) {
    set_free(free_q_, free_v_, c);
    for (int i = 0; i < 2; ++i) {
      d_->qpos[wheel_q_[i]] = wheel_angle[i];
      d_->qvel[wheel_v_[i]] = wheel_rate[i];
    }
    drive_ = drive;
  }
  void set_time(std::size_t steps) { steps_ = steps; }

  // a container in the hold at this state (delivered, or present when a leg starts)
  void place(int k, const BodyState& s) {
    set_free(k_q_[static_cast<std::size_t>(k)], k_v_[static_cast<std::size_t>(k)], s);
    m_->geom_contype[k_geom_[static_cast<std::size_t>(k)]] = 1;
    m_->geom_conaffinity[k_geom_[static_cast<std::size_t>(k)]] = 1;
    parked_.resize(ks_.size(), true);
    parked_[static_cast<std::size_t>(k)] = false;
  }
  // out of the hold (not yet delivered, or removed at the IOPort): no contacts, held still outside
  void park(int k) {
    const auto u = static_cast<std::size_t>(k);
    BodyState s;
    for (int a = 0; a < 3; ++a) s.pos[a] = park_q_[u][static_cast<std::size_t>(a)];
    set_free(k_q_[u], k_v_[u], s);
    m_->geom_contype[k_geom_[u]] = 0;
    m_->geom_conaffinity[k_geom_[u]] = 0;
    parked_.resize(ks_.size(), true);
    parked_[u] = true;
  }
  // a leg that starts with container k on board: clamped and holding where it is
  void clamp_holding(int k) {
    clamp(k);
    gripper_ = sim::GripperState::holding;
  }

  // one physics step: casters, drives, clamp, then MuJoCo's step (mj_step1/mj_step2, so that the
  // forces are computed from the state the step starts from, as Bullet's are)
  void step(const sim::Commands& cmd) {
    for (std::size_t k = 0; k < parked_.size(); ++k)
      if (parked_[k]) park(static_cast<int>(k));
    mj_step1(m_, d_);
    for (int i = 0; i < 2; ++i) wheel_z_[i] = d_->xpos[3 * wheel_body_[i] + 2];
    mju_zero(d_->qfrc_applied, m_->nv);
    caster_forces();
    const double dt = m_->opt.timestep;
    for (int i = 0; i < 2; ++i) d_->ctrl[i] = drive_.torque(p_, i, d_->qvel[wheel_v_[i]], cmd, dt);
    gripper(cmd);
    mj_step2(m_, d_);
    // the force the stroke's drive needed (Bullet's servo is limited to gripper_max_force_n): the
    // largest in one step, and the largest mean over force_window steps (0.1 s)
    if (gripper_ == sim::GripperState::taking || gripper_ == sim::GripperState::releasing) {
      double f = 0;
      for (int r = 0; r < d_->nefc; ++r)
        if (d_->efc_type[r] == mjCNSTR_EQUALITY && d_->efc_id[r] == jaw_lock_[0]) f = std::abs(d_->efc_force[r]);
      stroke_force_peak_ = std::max(stroke_force_peak_, f);
      force_sum_ += f - force_ring_[force_n_ % force_window];
      force_ring_[force_n_++ % force_window] = f;
      if (force_n_ >= force_window) stroke_force_mean_peak_ = std::max(stroke_force_mean_peak_, force_sum_ / force_window);
    }
    // MuJoCo resets the data when an acceleration blows up (and counts it): that run is void
    if (d_->warning[mjWARN_BADQACC].number > 0) unstable_ = true;
    ++steps_;
  }

  PoseSample pose() const {
    const double* q = d_->qpos + free_q_;
    return {q[0], -q[1], -yaw_of_quat_bt(q + 3)};
  }
  // container k's centre in the hold frame, and whether it is in the hold
  std::array<double, 3> container_pos(int k) const {
    const double* q = d_->qpos + k_q_[static_cast<std::size_t>(k)];
    return {q[0], -q[1], q[2]};
  }
  bool container_parked(int k) const { return parked_[static_cast<std::size_t>(k)]; }
  // the run since reset() stayed finite and stable
  bool finite() const { return !unstable_ && std::isfinite(d_->qpos[free_q_]) && std::isfinite(d_->qpos[free_q_ + 1]); }
  double wheel_rate(int i) const { return d_->qvel[wheel_v_[i]]; }
  // the wheel centres' height above the floor at the start of the last step
  double wheel_height(int i) const { return wheel_z_[i]; }
  sim::GripperState gripper_state() const { return gripper_; }
  const mjModel* model() const { return m_; }
  const mjData* data() const { return d_; }
  int clamped() const { return clamped_; }
  // the largest force along the stroke since reset(), N: in one step, and as a mean over 0.1 s
  double stroke_force_peak() const { return stroke_force_peak_; }
  double stroke_force_mean_peak() const { return stroke_force_mean_peak_; }
  // the chassis' and container k's orientations (w x y z, Bullet's world frame)
  const double* chassis_quat() const { return d_->qpos + free_q_ + 3; }
  const double* container_quat(int k) const { return d_->qpos + k_q_[static_cast<std::size_t>(k)] + 3; }
  // the chassis' and container k's poses (Bullet's world frame; velocities left at zero)
  BodyState chassis_pose() const { return pose_at(free_q_); }
  BodyState container_pose(int k) const { return pose_at(k_q_[static_cast<std::size_t>(k)]); }
  // container k's centre in the chassis' frame (Bullet's frame axes, from the chassis' origin)
  std::array<double, 3> container_in_chassis(int k) const { return relative(k); }

 private:
  void set_free(int qa, int va, const BodyState& s) {
    for (int a = 0; a < 3; ++a) d_->qpos[qa + a] = s.pos[a];
    for (int a = 0; a < 4; ++a) d_->qpos[qa + 3 + a] = s.quat[a];
    for (int a = 0; a < 3; ++a) d_->qvel[va + a] = s.lin[a];
    // a free joint's angular velocity is in the body's own axes
    double r[9];
    mju_quat2Mat(r, s.quat);
    for (int a = 0; a < 3; ++a) d_->qvel[va + 3 + a] = r[a] * s.ang[0] + r[3 + a] * s.ang[1] + r[6 + a] * s.ang[2];
  }
  BodyState pose_at(int qa) const {
    BodyState b;
    for (int a = 0; a < 3; ++a) b.pos[a] = d_->qpos[qa + a];
    for (int a = 0; a < 4; ++a) b.quat[a] = d_->qpos[qa + 3 + a];
    return b;
  }
  // container k's centre in the chassis' frame, from the positions (no kinematics needed)
  std::array<double, 3> relative(int k) const {
    const double* c = d_->qpos + free_q_;
    const double* q = d_->qpos + k_q_[static_cast<std::size_t>(k)];
    double r[9];
    mju_quat2Mat(r, c + 3);
    std::array<double, 3> out{};
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) out[static_cast<std::size_t>(a)] += r[3 * b + a] * (q[b] - c[b]);
    return out;
  }
  // the stroke's drive: the jaw's x held at stroke_x_ (the container's centre in the chassis' frame)
  void stroke_target() { m_->eq_data[mjNEQDATA * jaw_lock_[0]] = stroke_x_; }
  const double* chassis_rot() const { return d_->xmat + 9 * chassis_; }

  // Robot::caster_forces on this model: each caster's ball stays on the floor (z = 0); its spring,
  // preloaded, and its damper (ramped in over the preload's squeeze) push the chassis up at the
  // caster, and the ball's rolling resistance (Coulomb, ramped below caster_roll_ramp_m_s) opposes
  // the contact's horizontal velocity
  void caster_forces() {
    const double* c0 = d_->xpos + 3 * chassis_;
    const double* r = chassis_rot();
    const double* v0 = d_->qvel + free_v_;
    double w[3];  // world-frame angular velocity
    for (int a = 0; a < 3; ++a) w[a] = r[3 * a] * v0[3] + r[3 * a + 1] * v0[4] + r[3 * a + 2] * v0[5];
    for (int i = 0; i < 2; ++i) {
      const double lx = i == 0 ? p_.caster_offset_m : -p_.caster_offset_m;
      const double loc[3] = {lx, 0, p_.caster_radius_m};
      double c[3], arm[3];
      for (int a = 0; a < 3; ++a) {
        arm[a] = r[3 * a] * loc[0] + r[3 * a + 1] * loc[1] + r[3 * a + 2] * loc[2];
        c[a] = c0[a] + arm[a];
      }
      const double v[3] = {v0[0] + w[1] * arm[2] - w[2] * arm[1], v0[1] + w[2] * arm[0] - w[0] * arm[2], v0[2] + w[0] * arm[1] - w[1] * arm[0]};
      const double squeeze = p_.caster_preload_n / p_.caster_spring_n_per_m + p_.caster_radius_m - c[2];
      const double ramp = std::min(1.0, squeeze * p_.caster_spring_n_per_m / p_.caster_preload_n);
      double n = 0;
      if (squeeze > 0) n = std::max(0.0, p_.caster_spring_n_per_m * squeeze - p_.caster_damping_n_s_per_m * ramp * v[2]);
      if (n <= 0) continue;
      const double vh = std::hypot(v[0], v[1]);
      const double f = p_.caster_friction * n / std::max(vh, p_.caster_roll_ramp_m_s);
      const double force[3] = {-f * v[0], -f * v[1], n}, torque[3] = {0, 0, 0};
      // at the contact point below the caster, on the floor plane of the chassis' frame (x, 0, 0)
      double at[3];
      for (int a = 0; a < 3; ++a) at[a] = c0[a] + r[3 * a] * lx;
      mj_applyFT(m_, d_, force, torque, at, chassis_, d_->qfrc_applied);
    }
  }

  // container k in the clamp, where it is: the jaw is put at the container's centre, with its
  // roll and pitch relative to the chassis and its velocity (the jaw stands for Bullet's clamp frame,
  // which is where the container is when the joint is made), and welded to it with the yaw between
  // them (Bullet's clamp keeps the relative yaw and the lateral place it found)
  void clamp(int k) {
    const auto u = static_cast<std::size_t>(k);
    const auto rel = relative(k);
    const auto rpy = euler_xyz(d_->qpos + free_q_ + 3, d_->qpos + k_q_[u] + 3);
    m_->body_pos[3 * jaw_ + 1] = rel[1];
    const double q[4] = {rel[0], rel[2] - m_->body_pos[3 * jaw_ + 2], rpy[0], rpy[1]};
    // the container's velocity relative to the chassis, in the chassis' axes
    double rc[9], rk[9], wc[3], wk[3], v[3], w[3];
    mju_quat2Mat(rc, d_->qpos + free_q_ + 3);
    mju_quat2Mat(rk, d_->qpos + k_q_[u] + 3);
    mju_rotVecMat(wc, d_->qvel + free_v_ + 3, rc);  // world axes
    mju_rotVecMat(wk, d_->qvel + k_v_[u] + 3, rk);
    const double* pc = d_->qpos + free_q_;
    const double* pk = d_->qpos + k_q_[u];
    const double arm[3] = {pk[0] - pc[0], pk[1] - pc[1], pk[2] - pc[2]};
    double dv[3], dw[3], wxr[3];
    mju_cross(wxr, wc, arm);
    for (int a = 0; a < 3; ++a) {
      dv[a] = d_->qvel[k_v_[u] + a] - d_->qvel[free_v_ + a] - wxr[a];
      dw[a] = wk[a] - wc[a];
    }
    mju_rotVecMatT(v, dv, rc);
    mju_rotVecMatT(w, dw, rc);
    const double qd[4] = {v[0], v[2], w[0], w[1] * std::cos(rpy[0]) + w[2] * std::sin(rpy[0])};
    for (int a = 0; a < 4; ++a) {
      d_->qpos[jaw_q_[a]] = q[a];
      d_->qvel[jaw_v_[a]] = qd[a];
    }
    mjtNum* e = m_->eq_data + mjNEQDATA * k_weld_[u];
    for (int a = 0; a < 6; ++a) e[a] = 0;  // the anchor and the place: the jaw at the container's centre
    e[6] = std::cos(rpy[2] / 2);
    e[7] = 0;
    e[8] = 0;
    e[9] = std::sin(rpy[2] / 2);
    e[10] = 1;  // torquescale
    m_->eq_active[k_weld_[u]] = 1;
    for (int a = 1; a < 4; ++a) m_->eq_active[jaw_lock_[a]] = 0;  // z, roll, pitch free
    clamped_ = k;
    stroke_x_ = rel[0];
    stroke_target();
  }
  // nothing in the clamp: the jaw back at rest on the chassis, its joints locked there (the resting
  // jaw and the chassis body are together Bullet's chassis: mjcf()). While clamped its mass rides
  // with the container, so the chassis is 2 kg lighter and the container 2 kg heavier than Bullet's.
  void unclamp() {
    if (clamped_ >= 0) m_->eq_active[k_weld_[static_cast<std::size_t>(clamped_)]] = 0;
    clamped_ = -1;
    m_->body_pos[3 * jaw_ + 1] = 0;
    for (int a = 0; a < 4; ++a) {
      d_->qpos[jaw_q_[a]] = 0;
      d_->qvel[jaw_v_[a]] = 0;
      m_->eq_data[mjNEQDATA * jaw_lock_[a]] = 0;
      m_->eq_active[jaw_lock_[a]] = 1;
    }
    stroke_x_ = 0;
  }

  // HoldWorld::gripper_step on this model
  void gripper(const sim::Commands& cmd) {
    const double t = static_cast<double>(steps_) * m_->opt.timestep;
    const double dt = m_->opt.timestep;
    if (cmd.gripper == sim::GripperCommand::take && clamped_ < 0) {
      const PoseSample rp = pose();
      int found = -1;
      for (std::size_t k = 0; k < ks_.size(); ++k) {
        if (parked_[k]) continue;
        const double* kp = d_->qpos + k_q_[k];
        const double ddx = kp[0] - rp.x, ddy = -kp[1] - rp.y;
        const double fwd = ddx * std::cos(rp.yaw) + ddy * std::sin(rp.yaw);
        const double lat = -ddx * std::sin(rp.yaw) + ddy * std::cos(rp.yaw);
        if (std::abs(fwd - reach_) < 0.15 && std::abs(lat) < 0.12 && kp[2] > 0.0 && kp[2] < 1.0) found = static_cast<int>(k);
      }
      if (found < 0) {
        gripper_ = sim::GripperState::failed;
        return;
      }
      clamp(found);
      gripper_ = sim::GripperState::taking;
      t0_ = t;
    } else if (cmd.gripper == sim::GripperCommand::release && clamped_ >= 0 && gripper_ == sim::GripperState::holding) {
      gripper_ = sim::GripperState::releasing;
      t0_ = t;
    } else if (cmd.gripper == sim::GripperCommand::release && clamped_ < 0) {
      gripper_ = sim::GripperState::failed;
    }
    if (clamped_ < 0) return;
    const double x = relative(clamped_)[0];
    const double limit_s = 2.0 * reach_ / p_.gripper_speed_m_s + 3.0;
    const bool stroke = gripper_ == sim::GripperState::taking || gripper_ == sim::GripperState::releasing;
    // HoldWorld's stroke: the same plan (hold::ClampStroke) with the same limits, the drive's
    // thrust over the container's mass
    const double a_max = std::min(p_.gripper_accel_m_s2, p_.gripper_thrust_n / std::max(ks_[static_cast<std::size_t>(clamped_)].mass_kg, 1e-6));
    if (stroke) {
      const double end = gripper_ == sim::GripperState::taking ? 0.0 : reach_;
      double held_s = 0;
      const double v_cmd = stroke_.step(x, end, t, dt, cmd.gripper_hold, p_.gripper_speed_m_s, a_max, held_s);
      t0_ += held_s;
      // Bullet's servo drives the axis at that speed towards its end, slowed in the last step so as
      // not to pass it (btGeneric6DofSpring2Constraint: motor ERP 0.9). Here the jaw's x target
      // moves at that speed and the constraint solver pulls the jaw, and through the weld the
      // container, along (an explicit velocity servo would be unstable at the gain of Bullet's hard
      // motor); a soft constraint follows a moving target 2 solref time constants behind (3.5 mm at
      // 0.2 m/s), and the plan's done test reads the container itself. No force limit:
      // stroke_force_peak() measures what the strokes needed, against Bullet's 450 N.
      const double v = std::min(v_cmd, std::abs(end - stroke_x_) * 0.9 / dt);
      stroke_x_ += (end > stroke_x_ ? v : -v) * dt;
      stroke_target();
    } else {
      stroke_.stop();
    }
    if (stroke_.held()) return;
    const bool done = stroke_.done(t);
    if (gripper_ == sim::GripperState::taking) {
      if (done && std::abs(x) < 0.008) {
        gripper_ = sim::GripperState::holding;  // at rest on board: the axis held where it is
        stroke_x_ = x;
        stroke_target();
        stroke_.stop();
      } else if (t - t0_ > limit_s) {
        unclamp();
        gripper_ = sim::GripperState::failed;
        stroke_.stop();
      }
    } else if (gripper_ == sim::GripperState::releasing) {
      if (done && x > reach_ - 0.008) {
        unclamp();
        gripper_ = sim::GripperState::empty;
        stroke_.stop();
      } else if (t - t0_ > limit_s) {
        gripper_ = sim::GripperState::taking;
        t0_ = t;
        stroke_.restart(x, 0.0, t, p_.gripper_speed_m_s, a_max);
      }
    }
  }

  mjModel* m_;
  mjData* d_ = nullptr;
  robot::RobotParams p_;
  std::vector<ContainerSpec> ks_;
  static constexpr const char* jaw_joint[4] = {"jaw_x", "jaw_z", "jaw_roll", "jaw_pitch"};
  int jaw_ = -1, jaw_q_[4] = {0, 0, 0, 0}, jaw_v_[4] = {0, 0, 0, 0}, jaw_lock_[4] = {-1, -1, -1, -1};
  static constexpr std::size_t force_window = 24;
  double stroke_force_peak_ = 0, stroke_force_mean_peak_ = 0, force_sum_ = 0;
  std::array<double, force_window> force_ring_{};
  std::size_t force_n_ = 0;
  int chassis_ = -1, wheel_body_[2] = {-1, -1}, free_q_ = 0, free_v_ = 0, wheel_q_[2] = {0, 0}, wheel_v_[2] = {0, 0};
  std::vector<int> k_body_, k_q_, k_v_, k_geom_, k_weld_;
  std::vector<std::array<double, 3>> park_q_;
  std::vector<bool> parked_;
  double reach_ = 0;
  robot::DriveLaw drive_;
  int clamped_ = -1;
  sim::GripperState gripper_ = sim::GripperState::empty;
  hold::ClampStroke stroke_;
  double stroke_x_ = 0, t0_ = 0;
  std::size_t steps_ = 0;
  double wheel_z_[2] = {0, 0};
  bool unstable_ = false;
};

}  // namespace cargotwin::bench
