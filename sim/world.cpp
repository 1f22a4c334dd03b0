#include "sim/world.hpp"

#include <btBulletDynamicsCommon.h>
#include <BulletDynamics/ConstraintSolver/btGeneric6DofSpring2Constraint.h>

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace cargotwin::sim {

namespace {

// hold frame <-> Bullet frame: (x, y, z) <-> (x, -y, z). Pseudo-vectors (axes, torques, angular
// velocities) pick up the reflection's determinant: (x, y, z) <-> (-x, y, -z).
btVector3 to_bt(const Vec3& v) { return {v[0], -v[1], v[2]}; }
Vec3 from_bt(const btVector3& v) { return {v.x(), -v.y(), v.z()}; }
btVector3 axial_to_bt(const Vec3& v) { return {-v[0], v[1], -v[2]}; }
Vec3 axial_from_bt(const btVector3& v) { return {-v.x(), v.y(), -v.z()}; }
btVector3 local(const Vec3& v) { return {v[0], v[1], v[2]}; }  // body frames are Bullet-style already

struct FilteredClosestRay : btCollisionWorld::ClosestRayResultCallback {
  FilteredClosestRay(const btVector3& a, const btVector3& b, const std::vector<const btCollisionObject*>& ign)
      : ClosestRayResultCallback(a, b), ignore(ign) {}
  bool needsCollision(btBroadphaseProxy* proxy) const override {
    const auto* obj = static_cast<const btCollisionObject*>(proxy->m_clientObject);
    for (const auto* o : ignore)
      if (o == obj) return false;
    return ClosestRayResultCallback::needsCollision(proxy);
  }
  std::vector<const btCollisionObject*> ignore;
};

// per-part friction: a body whose parts differ (a roller deck and ball casters on one chassis)
// carries a table of frictions by child index; Bullet asks here when a contact point is made
bool part_friction(btManifoldPoint& cp, const btCollisionObjectWrapper* w0, int, int i0, const btCollisionObjectWrapper* w1, int,
                   int i1) {
  auto mu = [](const btCollisionObjectWrapper* w, int idx) {
    const auto* table = static_cast<const std::vector<double>*>(w->getCollisionObject()->getUserPointer());
    if (table && idx >= 0 && static_cast<std::size_t>(idx) < table->size() && (*table)[static_cast<std::size_t>(idx)] >= 0)
      return (*table)[static_cast<std::size_t>(idx)];
    return w->getCollisionObject()->getFriction();
  };
  cp.m_combinedFriction = mu(w0, i0) * mu(w1, i1);
  return true;
}

// a sphere whose contact points are matched from step to step within a given distance (BodyDef::contact_cache_m)
struct RollingSphere final : btSphereShape {
  RollingSphere(btScalar r, btScalar cache) : btSphereShape(r), cache_m(cache) {}
  btScalar getContactBreakingThreshold(btScalar factor) const override {
    return btMax(cache_m, btSphereShape::getContactBreakingThreshold(factor));
  }
  btScalar cache_m;
};

}  // namespace

struct World::Impl {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btDiscreteDynamicsWorld world{&dispatcher, &broadphase, &solver, &config};

  struct BodySlot {
    std::unique_ptr<btRigidBody> body;
    std::unique_ptr<btDefaultMotionState> motion;
    std::vector<std::unique_ptr<btCollisionShape>> shapes;  // the compound last
    std::uint32_t generation = 0;
    std::string name;
    double mass = 0;
    std::unique_ptr<std::vector<double>> part_friction;  // by child index, when parts differ
  };
  struct JointSlot {
    std::unique_ptr<btTypedConstraint> joint;
    std::uint32_t generation = 0;
    BodyId a, b;
  };
  std::vector<BodySlot> bodies;
  std::vector<JointSlot> joints;

  BodySlot& get(BodyId id) {
    if (id.index >= bodies.size() || !bodies[id.index].body || bodies[id.index].generation != id.generation)
      throw std::logic_error("world: stale or unknown body id");
    return bodies[id.index];
  }
  const BodySlot& get(BodyId id) const { return const_cast<Impl*>(this)->get(id); }
  JointSlot& get(JointId id) {
    if (id.index >= joints.size() || !joints[id.index].joint || joints[id.index].generation != id.generation)
      throw std::logic_error("world: stale or unknown joint id");
    return joints[id.index];
  }
  JointId add_joint(std::unique_ptr<btTypedConstraint> c, BodyId a, BodyId b, bool collide) {
    // a joint wakes a sleeping body up (a container resting at the port, clamped by the gripper)
    for (BodyId id : {a, b})
      if (!get(id).body->isStaticObject()) get(id).body->activate(true);
    world.addConstraint(c.get(), !collide);
    for (std::uint32_t i = 0; i < joints.size(); ++i)
      if (!joints[i].joint) {
        joints[i].joint = std::move(c);
        joints[i].a = a;
        joints[i].b = b;
        return {i, joints[i].generation};
      }
    joints.push_back({std::move(c), 0, a, b});
    return {static_cast<std::uint32_t>(joints.size() - 1), 0};
  }
};

World::World(const WorldConfig& cfg) : impl_(std::make_unique<Impl>()), dt_(1.0 / cfg.physics_hz) {
  auto& w = impl_->world;
  w.setGravity(btVector3(0, 0, -cfg.gravity));
  w.setForceUpdateAllAabbs(false);  // only moving bodies' AABBs are recomputed each step
  gContactAddedCallback = &part_friction;
  auto& si = w.getSolverInfo();
  si.m_numIterations = cfg.solver_iterations;
  si.m_splitImpulse = 1;
  si.m_splitImpulsePenetrationThreshold = -0.01;
  // a fixed solver order: randomisation would still be deterministic, but we keep it plain
  si.m_solverMode = SOLVER_USE_WARMSTARTING;
  // stop iterating once the impulses have converged (a fixed rule: deterministic)
  si.m_leastSquaresResidualThreshold = cfg.residual_threshold;
  si.m_warmstartingFactor = cfg.warmstart_factor;
}

World::~World() {
  // constraints first, then bodies
  for (auto& j : impl_->joints)
    if (j.joint) impl_->world.removeConstraint(j.joint.get());
  for (auto& b : impl_->bodies)
    if (b.body) impl_->world.removeRigidBody(b.body.get());
}

BodyId World::add_body(const BodyDef& def) {
  Impl::BodySlot slot;
  slot.name = def.name;
  slot.mass = def.mass;
  auto compound = std::make_unique<btCompoundShape>(true, static_cast<int>(def.parts.size()));
  for (const auto& p : def.parts) {
    std::unique_ptr<btCollisionShape> s;
    switch (p.kind) {
      case ShapePart::box: s = std::make_unique<btBoxShape>(local(p.half)); break;
      case ShapePart::cylinder_z: s = std::make_unique<btCylinderShapeZ>(local(p.half)); break;
      case ShapePart::cylinder_y: s = std::make_unique<btCylinderShape>(btVector3(p.half[0], p.half[2], p.half[0])); break;
      case ShapePart::sphere:
        if (def.contact_cache_m > 0)
          s = std::make_unique<RollingSphere>(p.half[0], def.contact_cache_m);
        else
          s = std::make_unique<btSphereShape>(p.half[0]);
        break;
    }
    s->setMargin(std::min(0.004, 0.5 * std::min({p.half[0], p.half[1], p.half[2]})));
    btTransform t;
    t.setIdentity();
    t.setOrigin(local(p.offset));
    compound->addChildShape(t, s.get());
    slot.shapes.push_back(std::move(s));
  }
  btCollisionShape* shape = compound.get();
  if (def.parts.size() == 1 && def.parts[0].offset == Vec3{0, 0, 0}) shape = slot.shapes.front().get();
  btVector3 inertia(0, 0, 0);
  if (def.mass > 0) {
    if (def.inertia)
      inertia = local(*def.inertia);
    else
      shape->calculateLocalInertia(def.mass, inertia);
  }
  btTransform start;
  start.setIdentity();
  start.setOrigin(to_bt(def.pos));
  start.setRotation(btQuaternion(btVector3(0, 0, 1), -def.yaw));
  slot.motion = std::make_unique<btDefaultMotionState>(start);
  btRigidBody::btRigidBodyConstructionInfo info(def.mass, slot.motion.get(), shape, inertia);
  info.m_friction = def.friction;
  info.m_rollingFriction = def.rolling_friction;
  info.m_restitution = def.restitution;
  info.m_linearDamping = def.linear_damping;
  info.m_angularDamping = def.angular_damping;
  slot.body = std::make_unique<btRigidBody>(info);
  // dynamic bodies never sleep (sleeping would freeze a robot waiting for a message) unless
  // allow_sleep says so; static ones keep their AABBs, which need no update (see setForceUpdateAllAabbs)
  if (def.mass > 0) slot.body->setActivationState(DISABLE_DEACTIVATION);
  if (!def.gyroscopic) slot.body->setFlags(slot.body->getFlags() & ~BT_ENABLE_GYROSCOPIC_FORCE_IMPLICIT_BODY);
  // friction anchors: a sticking contact keeps its anchor point, so a held wheel or a resting box
  // does not creep under a steady sideways load (velocity-only friction lets it drift)
  bool own = false;
  for (const auto& p : def.parts) own = own || p.friction >= 0;
  if (own && shape == compound.get()) {
    slot.part_friction = std::make_unique<std::vector<double>>();
    for (const auto& p : def.parts) slot.part_friction->push_back(p.friction);
    slot.body->setUserPointer(slot.part_friction.get());
    slot.body->setCollisionFlags(slot.body->getCollisionFlags() | btCollisionObject::CF_CUSTOM_MATERIAL_CALLBACK);
  }
  if (def.mass > 0 && def.friction_anchor)
    slot.body->setCollisionFlags(slot.body->getCollisionFlags() | btCollisionObject::CF_HAS_FRICTION_ANCHOR);
  slot.shapes.push_back(std::move(compound));

  auto& bodies = impl_->bodies;
  std::uint32_t index = static_cast<std::uint32_t>(bodies.size());
  for (std::uint32_t i = 0; i < bodies.size(); ++i)
    if (!bodies[i].body) {
      index = i;
      break;
    }
  if (index == bodies.size()) bodies.emplace_back();
  slot.generation = bodies[index].generation;
  slot.body->setUserIndex(static_cast<int>(index));
  impl_->world.addRigidBody(slot.body.get());
  bodies[index] = std::move(slot);
  return {index, bodies[index].generation};
}

void World::remove_body(BodyId id) {
  auto& s = impl_->get(id);
  for (std::uint32_t i = 0; i < impl_->joints.size(); ++i) {
    auto& j = impl_->joints[i];
    if (j.joint && (j.a == id || j.b == id)) remove_joint({i, j.generation});
  }
  impl_->world.removeRigidBody(s.body.get());
  s.body.reset();
  s.motion.reset();
  s.shapes.clear();
  ++s.generation;
}

bool World::valid(BodyId id) const {
  return id.index < impl_->bodies.size() && impl_->bodies[id.index].body && impl_->bodies[id.index].generation == id.generation;
}

JointId World::add_hinge(BodyId a, BodyId b, const Vec3& pa, const Vec3& pb, const Vec3& axa, const Vec3& axb) {
  auto c = std::make_unique<btHingeConstraint>(*impl_->get(a).body, *impl_->get(b).body, local(pa), local(pb), local(axa), local(axb));
  return impl_->add_joint(std::move(c), a, b, false);  // a wheel overlaps its chassis
}

JointId World::add_servo_clamp(BodyId a, BodyId b, const Vec3& fa, double yaw_a, const Vec3& fb, double yaw_b) {
  btTransform ta, tb;
  ta.setIdentity();
  ta.setOrigin(local(fa));
  ta.setRotation(btQuaternion(btVector3(0, 0, 1), yaw_a));
  tb.setIdentity();
  tb.setOrigin(local(fb));
  tb.setRotation(btQuaternion(btVector3(0, 0, 1), yaw_b));
  auto c = std::make_unique<btGeneric6DofSpring2Constraint>(*impl_->get(a).body, *impl_->get(b).body, ta, tb);
  c->setLinearLowerLimit(btVector3(-2, -2, 1));  // z: lower > upper = free (the deck carries the weight)
  c->setLinearUpperLimit(btVector3(2, 2, -1));
  // roll and pitch free (lower > upper), yaw locked: locked rigidly, they made a and b one body in
  // pitch, and a container resting on a bed's edge levered the chassis' load off its tyres
  c->setAngularLowerLimit(btVector3(1, 1, 0));
  c->setAngularUpperLimit(btVector3(-1, -1, 0));
  return impl_->add_joint(std::move(c), a, b, true);  // the clamped body still rests on a through contact
}

void World::set_servo(JointId j, int axis, double target, double speed, double max_force) {
  auto* c = static_cast<btGeneric6DofSpring2Constraint*>(impl_->get(j).joint.get());
  c->enableMotor(axis, true);
  c->setServo(axis, true);
  c->setServoTarget(axis, target);
  c->setTargetVelocity(axis, speed);
  c->setMaxMotorForce(axis, max_force);
}

void World::lock_axis(JointId j, int axis, double value) {
  auto* c = static_cast<btGeneric6DofSpring2Constraint*>(impl_->get(j).joint.get());
  c->enableMotor(axis, false);
  c->setLimit(axis, value, value);
}

void World::free_axis(JointId j, int axis, double lo, double hi) {
  auto* c = static_cast<btGeneric6DofSpring2Constraint*>(impl_->get(j).joint.get());
  c->setLimit(axis, lo, hi);
}

double World::servo_position(JointId j, int axis) const {
  auto* c = static_cast<btGeneric6DofSpring2Constraint*>(impl_->get(j).joint.get());
  c->calculateTransforms();
  return c->getRelativePivotPosition(axis);
}

void World::remove_joint(JointId j) {
  auto& s = impl_->get(j);
  impl_->world.removeConstraint(s.joint.get());
  s.joint.reset();
  ++s.generation;
}

bool World::valid(JointId j) const {
  return j.index < impl_->joints.size() && impl_->joints[j.index].joint && impl_->joints[j.index].generation == j.generation;
}

void World::step() {
  impl_->world.stepSimulation(dt_, 0);  // exactly one fixed step, no accumulator
  ++steps_;
  time_ = static_cast<double>(steps_) * dt_;
}

Pose World::pose(BodyId id) const {
  const auto& t = impl_->get(id).body->getWorldTransform();
  Pose p;
  p.pos = from_bt(t.getOrigin());
  const btQuaternion q = t.getRotation();
  p.quat = {-q.x(), q.y(), -q.z(), q.w()};
  const Vec3 x_axis = from_bt(t.getBasis().getColumn(0));
  p.yaw = std::atan2(x_axis[1], x_axis[0]);
  p.up = from_bt(t.getBasis().getColumn(2));
  return p;
}

Vec3 World::linear_velocity(BodyId id) const { return from_bt(impl_->get(id).body->getLinearVelocity()); }
Vec3 World::angular_velocity(BodyId id) const { return axial_from_bt(impl_->get(id).body->getAngularVelocity()); }

Vec3 World::point_velocity(BodyId id, const Vec3& lp) const {
  const auto* b = impl_->get(id).body.get();
  const btVector3 rel = b->getWorldTransform().getBasis() * local(lp);
  return from_bt(b->getVelocityInLocalPoint(rel));
}

Vec3 World::to_world(BodyId id, const Vec3& lp) const { return from_bt(impl_->get(id).body->getWorldTransform() * local(lp)); }
Vec3 World::to_world_dir(BodyId id, const Vec3& ld) const {
  return from_bt(impl_->get(id).body->getWorldTransform().getBasis() * local(ld));
}

double World::mass(BodyId id) const { return impl_->get(id).mass; }
const std::string& World::name(BodyId id) const { return impl_->get(id).name; }

void World::apply_torque(BodyId id, const Vec3& t) { impl_->get(id).body->applyTorque(axial_to_bt(t)); }

void World::apply_torque_in(BodyId id, BodyId frame, const Vec3& t) {
  const auto& basis = impl_->get(frame).body->getWorldTransform().getBasis();
  // as the step's impulse, into the angular velocity now: Bullet's contact and friction rows read
  // a body's angular velocity without the step's external torque (its joints do include it), so a
  // drive torque given as a torque reached the tyre's friction a step late, and the tyre slipped by
  // one step's spin-up, r T dt / J (2 cm/s at the stall torque), for as long as the torque lasted
  impl_->get(id).body->applyTorqueImpulse(basis * local(t) * dt_);
}

Vec3 World::angular_velocity_in(BodyId id, BodyId frame) const {
  const auto& basis = impl_->get(frame).body->getWorldTransform().getBasis();
  const btVector3 w = basis.transpose() * impl_->get(id).body->getAngularVelocity();
  return {w.x(), w.y(), w.z()};
}

void World::apply_force(BodyId id, const Vec3& f, const Vec3& at_local) {
  auto* b = impl_->get(id).body.get();
  b->applyForce(to_bt(f), b->getWorldTransform().getBasis() * local(at_local));
}

void World::apply_impulse(BodyId id, const Vec3& imp) { impl_->get(id).body->applyCentralImpulse(to_bt(imp)); }
void World::set_friction_anchor(BodyId id, bool on) {
  auto* b = impl_->get(id).body.get();
  const int f = b->getCollisionFlags();
  b->setCollisionFlags(on ? (f | btCollisionObject::CF_HAS_FRICTION_ANCHOR) : (f & ~btCollisionObject::CF_HAS_FRICTION_ANCHOR));
}

void World::allow_sleep(BodyId id, bool allowed) {
  auto* b = impl_->get(id).body.get();
  if (b->isStaticObject()) return;
  if (allowed) {
    b->setSleepingThresholds(0.005, 0.01);  // m/s, rad/s; Bullet's defaults (0.8, 1.0) would freeze a slow slide
    b->forceActivationState(ACTIVE_TAG);    // asleep only after 2 s at rest from now on
    b->setDeactivationTime(0);
  } else {
    b->forceActivationState(DISABLE_DEACTIVATION);
  }
}

void World::set_friction(BodyId id, double mu) { impl_->get(id).body->setFriction(mu); }
double World::friction(BodyId id) const { return impl_->get(id).body->getFriction(); }

RayHit World::ray_cast(const Vec3& from, const Vec3& to, const std::vector<BodyId>& ignore) const {
  std::vector<const btCollisionObject*> ign;
  for (const auto& id : ignore)
    if (valid(id)) ign.push_back(impl_->get(id).body.get());
  const btVector3 a = to_bt(from), b = to_bt(to);
  FilteredClosestRay cb(a, b, ign);
  impl_->world.rayTest(a, b, cb);
  RayHit h;
  if (cb.hasHit()) {
    h.hit = true;
    h.distance = cb.m_closestHitFraction * (b - a).length();
    const int idx = cb.m_collisionObject->getUserIndex();
    if (idx >= 0) h.body = {static_cast<std::uint32_t>(idx), impl_->bodies[static_cast<std::size_t>(idx)].generation};
  }
  return h;
}

std::vector<BodyId> World::contacts(BodyId id) const {
  std::vector<BodyId> out;
  contacts(id, out);
  return out;
}

void World::contacts(BodyId id, std::vector<BodyId>& out) const {
  out.clear();
  const auto* me = impl_->get(id).body.get();
  auto& d = impl_->dispatcher;
  for (int i = 0; i < d.getNumManifolds(); ++i) {
    const auto* m = d.getManifoldByIndexInternal(i);
    const btCollisionObject* other = nullptr;
    if (m->getBody0() == me) other = m->getBody1();
    if (m->getBody1() == me) other = m->getBody0();
    if (!other) continue;
    bool touching = false;
    for (int k = 0; k < m->getNumContacts(); ++k)
      if (m->getContactPoint(k).getDistance() < 0.002) touching = true;
    if (!touching) continue;
    const int idx = other->getUserIndex();
    if (idx < 0) continue;
    BodyId o{static_cast<std::uint32_t>(idx), impl_->bodies[static_cast<std::size_t>(idx)].generation};
    bool dup = false;
    for (auto& e : out) dup = dup || e == o;
    if (!dup) out.push_back(o);
  }
}

double World::contact_force(BodyId a, BodyId b) const {
  const auto* pa = impl_->get(a).body.get();
  const auto* pb = impl_->get(b).body.get();
  auto& d = impl_->dispatcher;
  double impulse = 0;
  for (int i = 0; i < d.getNumManifolds(); ++i) {
    const auto* m = d.getManifoldByIndexInternal(i);
    if (!((m->getBody0() == pa && m->getBody1() == pb) || (m->getBody0() == pb && m->getBody1() == pa))) continue;
    for (int k = 0; k < m->getNumContacts(); ++k) impulse += m->getContactPoint(k).getAppliedImpulse();
  }
  return impulse / dt_;
}

std::vector<BodyId> World::bodies() const {
  std::vector<BodyId> out;
  for (std::uint32_t i = 0; i < impl_->bodies.size(); ++i)
    if (impl_->bodies[i].body) out.push_back({i, impl_->bodies[i].generation});
  return out;
}

std::uint64_t World::state_hash() const {
  // FNV-1a over the exact bits of every live body's transform and velocities
  std::uint64_t h = 1469598103934665603ull;
  auto mix = [&](double v) {
    std::uint64_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    for (int i = 0; i < 8; ++i) {
      h ^= (bits >> (8 * i)) & 0xffu;
      h *= 1099511628211ull;
    }
  };
  for (const auto& s : impl_->bodies) {
    if (!s.body) continue;
    const auto& t = s.body->getWorldTransform();
    for (int i = 0; i < 3; ++i) mix(t.getOrigin()[i]);
    const auto q = t.getRotation();
    mix(q.x()); mix(q.y()); mix(q.z()); mix(q.w());
    for (int i = 0; i < 3; ++i) mix(s.body->getLinearVelocity()[i]);
    for (int i = 0; i < 3; ++i) mix(s.body->getAngularVelocity()[i]);
  }
  return h;
}

}  // namespace cargotwin::sim
