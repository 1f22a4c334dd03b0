#pragma once
// The physics world: the only place that owns Bullet objects (RAII). Other folders refer to bodies
// and joints by ids, which never dangle: a removed body's id answers valid()==false.
//
// Frames. The hold frame (used everywhere outside this file) is x right, y down (as in the robot's
// map), metres from the hold's top-left inner corner, z up from the floor. Bullet needs a right-handed
// frame, so Bullet's frame is X = x, Y = -y, Z = z; gravity is -Z. Yaw in the hold frame is measured
// from +x towards +y (0 = facing right, 90 deg = facing down); Bullet's yaw about +Z is its negative.
// Vec3 values crossing this API are in the hold frame unless a name says `_bt`.
//
// Time. step(dt) advances exactly one fixed step (stepSimulation(dt, 0)): no hidden accumulator.
// Units: SI (m, kg, s, N, N*m, rad).
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

class btRigidBody;
class btTypedConstraint;
class btCollisionShape;

namespace cargotwin::sim {

using Vec3 = std::array<double, 3>;
using Quat = std::array<double, 4>;  // x, y, z, w (hold frame)

struct BodyId {
  std::uint32_t index = 0, generation = 0;
  bool operator==(const BodyId&) const = default;
};
struct JointId {
  std::uint32_t index = 0, generation = 0;
  bool operator==(const JointId&) const = default;
};

// A collision shape part, in the body's local frame (body frame: x forward, y left, z up).
struct ShapePart {
  enum Kind { box, cylinder_z, cylinder_y, sphere } kind = box;
  Vec3 half{0.5, 0.5, 0.5};   // box half extents; cylinder {r, r, half length}; sphere {r, r, r}
  Vec3 offset{0, 0, 0};       // in the body frame (right-handed, z up)
  double friction = -1;       // this part's own friction coefficient; < 0: the body's
};

struct BodyDef {
  std::string name;            // for messages and the scene
  std::vector<ShapePart> parts;
  double mass = 0;             // 0 = static
  std::optional<Vec3> inertia; // principal moments about the body origin; default from the shapes
  Vec3 pos{0, 0, 0};           // hold frame
  double yaw = 0;              // hold frame, rad
  double friction = 0.5;
  double rolling_friction = 0;
  double restitution = 0;
  double linear_damping = 0, angular_damping = 0;
  bool friction_anchor = true;  // sticking contacts keep their anchor (no creep under a steady load)
  bool gyroscopic = true;       // Bullet's (implicit) gyroscopic torque on the body's own spin
  // > 0: a sphere part's contact points keep their cached impulses (the solver's warm start) while
  // they move by up to this much on the sphere between two steps. Bullet's default is 2% of the
  // radius (1.6 mm for a 75 mm tyre): a tyre rolling faster than 0.38 m/s then got a new contact,
  // solved from zero, at every step (docs/FIDELITY.md)
  double contact_cache_m = 0;
};

struct Pose {
  Vec3 pos{0, 0, 0};     // hold frame
  Quat quat{0, 0, 0, 1}; // hold frame
  double yaw = 0;        // hold-frame yaw of the body's x axis projected on the floor, rad
  Vec3 up{0, 0, 1};      // the body's z axis in the hold frame (tilt checks)
};

struct RayHit {
  bool hit = false;
  double distance = 0;   // m from the ray's origin
  BodyId body;
};

struct WorldConfig {
  double physics_hz = 240;
  int solver_iterations = 20;
  double residual_threshold = 1e-7;  // the solver stops early below this squared residual
  // each contact's impulses start from this share of the last step's (warm start). Bullet's 0.85
  // threw 15% away every step, which a heavy body on a light one (the chassis with 500 kg on its
  // 10 kg wheels, through hinges the solver does not warm-start) did not rebuild in 20 iterations:
  // the axle sagged 0.16 mm and moved 380 N from the tyres to the sprung casters (docs/FIDELITY.md)
  double warmstart_factor = 1.0;
  double gravity = 9.81;
};

class World {
 public:
  explicit World(const WorldConfig& cfg);
  ~World();
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  BodyId add_body(const BodyDef& def);
  void remove_body(BodyId id);   // also removes its joints
  bool valid(BodyId id) const;

  // a hinge between two bodies; pivot and axis in each body's local frame
  JointId add_hinge(BodyId a, BodyId b, const Vec3& pivot_a, const Vec3& pivot_b, const Vec3& axis_a, const Vec3& axis_b);
  // a 6-dof joint between a and b (frames given by local offsets and yaws about z), whose linear
  // x and y axes are servo motors (target, speed, max force) and z is free; yaw is locked, roll and
  // pitch are free (b's own contacts set its tilt: a clamp that slides a load, not one that lifts it).
  JointId add_servo_clamp(BodyId a, BodyId b, const Vec3& frame_a, double yaw_a, const Vec3& frame_b, double yaw_b);
  void set_servo(JointId j, int axis, double target, double speed, double max_force);
  void lock_axis(JointId j, int axis, double value);  // a linear axis held at value (no motor)
  void free_axis(JointId j, int axis, double lo, double hi);  // a linear axis free within [lo, hi]
  double servo_position(JointId j, int axis) const;  // current relative offset along that axis
  void remove_joint(JointId j);
  bool valid(JointId j) const;

  void step();                   // one fixed step of 1/physics_hz
  double dt() const { return dt_; }
  double time() const { return time_; }
  std::uint64_t steps() const { return steps_; }

  Pose pose(BodyId id) const;
  Vec3 linear_velocity(BodyId id) const;   // hold frame, m/s
  Vec3 angular_velocity(BodyId id) const;  // hold frame, rad/s (z component: d(yaw)/dt)
  // velocity of a point fixed to the body, given in the body frame
  Vec3 point_velocity(BodyId id, const Vec3& local_point) const;
  Vec3 to_world(BodyId id, const Vec3& local_point) const;
  Vec3 to_world_dir(BodyId id, const Vec3& local_dir) const;
  double mass(BodyId id) const;
  const std::string& name(BodyId id) const;

  void apply_torque(BodyId id, const Vec3& torque_hold);       // for this step
  // torque given in another body's local frame (right-handed, Bullet-style), applied to id for this
  // step (as the step's impulse, at once, so that the step's contacts see it)
  void apply_torque_in(BodyId id, BodyId frame, const Vec3& torque_local);
  // angular velocity of id expressed in frame's local axes (right-handed), rad/s
  Vec3 angular_velocity_in(BodyId id, BodyId frame) const;
  void apply_force(BodyId id, const Vec3& force_hold, const Vec3& at_local);
  void apply_impulse(BodyId id, const Vec3& impulse_hold);     // N*s at the centre of mass
  // Dynamic bodies are created awake for good (a robot waiting for a message must not freeze).
  // allow_sleep(id, true) lets one sleep once left at rest (below 5 mm/s and 0.01 rad/s for 2 s):
  // it then stays where it is and costs the solver nothing until a moving body touches it or a
  // joint is attached to it; allow_sleep(id, false) wakes it up for good again.
  void allow_sleep(BodyId id, bool allowed);
  void set_friction(BodyId id, double mu);
  void set_friction_anchor(BodyId id, bool on);
  double friction(BodyId id) const;

  // closest hit along a segment, ignoring the listed bodies
  RayHit ray_cast(const Vec3& from, const Vec3& to, const std::vector<BodyId>& ignore = {}) const;
  // bodies in contact with id (contact points with non-negative-impulse), by id
  std::vector<BodyId> contacts(BodyId id) const;
  void contacts(BodyId id, std::vector<BodyId>& out) const;  // the same, into out (cleared first)
  // the normal force a and b pressed on each other with in the last step, N (the solver's normal
  // impulses of their contact points over the step; 0 when apart): what a bench weighs contacts with
  double contact_force(BodyId a, BodyId b) const;
  // every live body, in creation order
  std::vector<BodyId> bodies() const;

  // a hash of every body's pose and velocity bits (for determinism checks)
  std::uint64_t state_hash() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  double dt_ = 1.0 / 240.0;
  double time_ = 0;
  std::uint64_t steps_ = 0;
};

// hold-frame helpers
inline Vec3 yaw_dir(double yaw) { return {std::cos(yaw), std::sin(yaw), 0.0}; }

}  // namespace cargotwin::sim
