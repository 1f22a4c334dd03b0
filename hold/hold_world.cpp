#include "hold/hold_world.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace cargotwin::hold {

namespace {
constexpr double pi = std::numbers::pi;
constexpr double wall_t = 0.10;   // perimeter wall thickness, m
constexpr double wall_h = 0.50;   // wall and block height, m
constexpr double bay_t = 0.03;    // slot bay wall thickness, m
// roller beds (IOPort and bays): with the container's 0.5, a rolling resistance of 2% of the weight
constexpr double roller_friction = 0.04;

// a shape part centred at the body origin; fixtures are unrotated, so only the origin matters
sim::ShapePart box(double hx, double hy, double hz) { return {sim::ShapePart::box, {hx, hy, hz}, {0, 0, 0}}; }

sim::Quat qmul(const sim::Quat& a, const sim::Quat& b) {
  return {a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1], a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0],
          a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3], a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2]};
}

const sim::Rgba wall_green{0.33f, 0.52f, 0.28f, 1};
const sim::Rgba block_green{0.30f, 0.47f, 0.25f, 1};
const sim::Rgba floor_olive{0.66f, 0.71f, 0.42f, 1};
}  // namespace

std::string FixtureContact::text() const {
  if (crate) return "block." + std::to_string(crate->x) + "_" + std::to_string(crate->y);
  return to_string(role) + (slot.empty() ? std::string() : "." + slot);
}

HoldWorld::HoldWorld(const HoldWorldConfig& cfg) : cfg_(cfg), rng_(cfg.seed * 7919 + 17) {
  sim::WorldConfig wc;
  wc.physics_hz = cfg.physics_hz;
  world_ = std::make_unique<sim::World>(wc);
  const auto& L = cfg_.layout;
  const double c = L.cell_m;
  const double W = L.cols * c, H = L.rows * c;

  // floor: a thick box whose top is z = 0
  add_fixture(sim::BodyRole::floor, "", {box(W / 2 + wall_t * 2, H / 2 + wall_t * 2, 0.05)}, {W / 2, H / 2, -0.05}, cfg.floor_friction, floor_olive);
  // perimeter walls
  add_fixture(sim::BodyRole::wall, "", {box(wall_t / 2, H / 2 + wall_t, wall_h / 2)}, {-wall_t / 2, H / 2, wall_h / 2}, 0.5, wall_green);
  add_fixture(sim::BodyRole::wall, "", {box(wall_t / 2, H / 2 + wall_t, wall_h / 2)}, {W + wall_t / 2, H / 2, wall_h / 2}, 0.5, wall_green);
  add_fixture(sim::BodyRole::wall, "", {box(W / 2 + wall_t, wall_t / 2, wall_h / 2)}, {W / 2, -wall_t / 2, wall_h / 2}, 0.5, wall_green);
  add_fixture(sim::BodyRole::wall, "", {box(W / 2 + wall_t, wall_t / 2, wall_h / 2)}, {W / 2, H + wall_t / 2, wall_h / 2}, 0.5, wall_green);

  auto centre = [&](const GridCell& k) { return sim::Vec3{(k.x + 0.5) * c, (k.y + 0.5) * c, 0}; };
  auto is_slot_cell = [&](const GridCell& k) -> const SlotDef* {
    for (const auto& s : L.slots)
      if (s.cell == k) return &s;
    return nullptr;
  };

  // obstacle cells: slot bays, the full SLOT5, the IOPort, or plain blocks (the wall row)
  for (int y = 0; y < L.rows; ++y)
    for (int x = 0; x < L.cols; ++x) {
      const GridCell k{x, y};
      if (L.map[static_cast<std::size_t>(y)][static_cast<std::size_t>(x)] != 'X') continue;
      const sim::Vec3 m = centre(k);
      if (k == L.ioport_cell) continue;  // built below
      const SlotDef* s = is_slot_cell(k);
      if (!s) {
        add_fixture(sim::BodyRole::block, "", {box(c / 2, c / 2, wall_h / 2)}, {m[0], m[1], wall_h / 2}, 0.5, block_green);
        continue;
      }
      if (s->permanently_full || !s->pose) {
        add_fixture(sim::BodyRole::slot_full, s->name, {box(c / 2, c / 2, wall_h / 2)}, {m[0], m[1], wall_h / 2}, 0.5, block_green);
        continue;
      }
      // a bay: a roller bed and three walls, open towards the robot's pose
      const double bed = slot_bed_top_m();
      add_fixture(sim::BodyRole::slot, s->name, {box(c / 2, c / 2, bed / 2)}, {m[0], m[1], bed / 2}, roller_friction, block_green);
      const int ox = s->pose->x - k.x, oy = s->pose->y - k.y;  // the open side
      const int sides[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
      for (const auto& sd : sides) {
        if (sd[0] == ox && sd[1] == oy) continue;
        const double hx = sd[0] != 0 ? bay_t / 2 : c / 2, hy = sd[1] != 0 ? bay_t / 2 : c / 2;
        add_fixture(sim::BodyRole::slot, s->name, {box(hx, hy, wall_h / 2)},
                    {m[0] + sd[0] * (c / 2 - bay_t / 2), m[1] + sd[1] * (c / 2 - bay_t / 2), wall_h / 2}, 0.5, block_green);
      }
    }

  // the IOPort: a roller bed in the opening, the sonar on an arm over it
  {
    const sim::Vec3 m = centre(L.ioport_cell);
    const double bed = ioport_bed_top_m();
    add_fixture(sim::BodyRole::ioport, "", {box(c / 2, c / 2, bed / 2)}, {m[0], m[1], bed / 2}, roller_friction, {0.55f, 0.6f, 0.35f, 1});
    const double ddx = L.ioport_cell.x - L.ioport_pickup.x, ddy = L.ioport_cell.y - L.ioport_pickup.y;  // outwards
    const double sonar_z = bed + 0.75 * cfg_.dfree_cm / 100.0;
    const double arm_len = c / 2;
    // the arm runs from the port's outer edge to its centre, above the sonar head
    const sim::Vec3 arm{m[0] + ddx * arm_len / 2, m[1] + ddy * arm_len / 2, sonar_z + 0.035};
    add_fixture(sim::BodyRole::sonar, "", {box(std::abs(ddx) > 0 ? arm_len / 2 : 0.015, std::abs(ddy) > 0 ? arm_len / 2 : 0.015, 0.01)}, arm, 0.5,
                {0.9f, 0.45f, 0.2f, 1});
    add_fixture(sim::BodyRole::sonar, "", {box(0.025, 0.025, 0.0125)}, {m[0], m[1], sonar_z + 0.0125}, 0.5, {0.95f, 0.5f, 0.2f, 1});
    sonar_pos_ = {m[0], m[1], sonar_z};
    // the post holding the arm, at the port's outer edge
    add_fixture(sim::BodyRole::sonar, "", {box(0.02, 0.02, (sonar_z + 0.045) / 2)},
                {m[0] + ddx * (c / 2 - 0.02), m[1] + ddy * (c / 2 - 0.02), (sonar_z + 0.045) / 2}, 0.5, {0.9f, 0.45f, 0.2f, 1});
  }

  // the robot at HOME
  robot_ = std::make_unique<robot::Robot>(*world_, cfg_.robot, (L.home.x + 0.5) * c, (L.home.y + 0.5) * c,
                                          robot::dir_yaw(L.home_facing),
                                          cfg_.seed);
}

HoldWorld::~HoldWorld() = default;

sim::BodyId HoldWorld::add_fixture(sim::BodyRole role, const std::string& slot, std::vector<sim::ShapePart> parts,
                                   sim::Vec3 pos, double friction, sim::Rgba color) {
  sim::BodyDef d;
  d.name = to_string(role) + (slot.empty() ? std::string() : "." + slot);
  d.parts = parts;
  d.mass = 0;
  d.pos = pos;
  d.friction = friction;
  const auto id = world_->add_body(d);
  fixtures_.push_back({id, role, slot, color, std::move(parts), pos});
  return id;
}

std::vector<HoldWorld::FixtureBox> HoldWorld::fixture_boxes() const {
  std::vector<FixtureBox> out;
  for (const auto& f : fixtures_)
    for (const auto& part : f.parts)
      out.push_back({f.role, {f.pos[0] + part.offset[0], f.pos[1] + part.offset[1], f.pos[2] + part.offset[2]}, part.half,
                     world_->friction(f.body)});
  return out;
}

robot::GridMap HoldWorld::grid() const {
  robot::GridMap g;
  g.cols = cfg_.layout.cols;
  g.rows = cfg_.layout.rows;
  g.cell_m = cfg_.layout.cell_m;
  g.free.resize(static_cast<std::size_t>(g.cols * g.rows));
  for (int y = 0; y < g.rows; ++y)
    for (int x = 0; x < g.cols; ++x) g.free[static_cast<std::size_t>(y * g.cols + x)] = cfg_.layout.free({x, y});
  return g;
}

void HoldWorld::physics_step(const sim::Commands& cmd) {
  robot_->physics_step(cmd);
  gripper_step(cmd);
  world_->step();
  // the robot must never touch a fixture (walls, blocks, bays, the port), nor the crates a scenario
  // put in the way; what was touched is remembered for the report
  auto touched = [&](FixtureContact what) {
    last_contact_ = std::move(what);
    ++fixture_contacts_;
  };
  // each robot body's contacts, asked once (the floor is always among them: a wheel stands on it)
  const sim::BodyId parts[3] = {robot_->chassis(), robot_->wheel(robot::Wheel::left), robot_->wheel(robot::Wheel::right)};
  for (int i = 0; i < 3; ++i) world_->contacts(parts[i], touching_[i]);
  for (const auto& list : touching_)
    for (const auto& o : list)
      for (const auto& f : fixtures_)
        if (f.body == o && f.role != sim::BodyRole::floor) touched({f.role, f.slot, std::nullopt});
  for (const auto& list : touching_)
    for (const auto& o : list)
      for (const auto& [cell, id] : blocks_)
        if (id == o) touched({sim::BodyRole::block, "", cell});
}

void HoldWorld::gripper_step(const sim::Commands& cmd) {
  const auto& p = cfg_.robot;
  const double reach = cfg_.layout.cell_m;
  const double t = world_->time();
  if (cmd.gripper == sim::GripperCommand::take && !clamp_) {
    // find a container in front of the deck, one cell ahead
    int found = -1;
    for (std::size_t i = 0; i < containers_.size(); ++i) {
      if (!containers_[i].present) continue;
      const auto cp = world_->pose(containers_[i].body).pos;
      const auto rp = world_->pose(robot_->chassis());
      const double ddx = cp[0] - rp.pos[0], ddy = cp[1] - rp.pos[1];
      const double fwd = ddx * std::cos(rp.yaw) + ddy * std::sin(rp.yaw);
      const double lat = -ddx * std::sin(rp.yaw) + ddy * std::cos(rp.yaw);
      if (std::abs(fwd - reach) < 0.15 && std::abs(lat) < 0.12 && cp[2] > 0.0 && cp[2] < 1.0) found = static_cast<int>(i);
    }
    if (found < 0) {
      gripper_state_ = sim::GripperState::failed;
      gripper_fault_ = sim::GripperFault::no_container_in_reach;
      return;
    }
    const double yaw_c = world_->pose(containers_[static_cast<std::size_t>(found)].body).yaw;
    const double yaw_r = world_->pose(robot_->chassis()).yaw;
    clamp_ = world_->add_servo_clamp(robot_->chassis(), containers_[static_cast<std::size_t>(found)].body,
                                     {0, 0, deck_top_m() + container_height_m() / 2}, 0, {0, 0, 0}, yaw_c - yaw_r);
    // pull along the robot's axis; sideways the clamp holds the container where it was found, and
    // its heading; its tilt is its own (hold_world.hpp: a locked pitch levered the braked tyres' load)
    world_->set_servo(*clamp_, 0, 0.0, p.gripper_speed_m_s, p.gripper_max_force_n);
    world_->lock_axis(*clamp_, 1, world_->servo_position(*clamp_, 1));
    world_->allow_sleep(containers_[static_cast<std::size_t>(found)].body, false);  // awake while handled
    clamped_ = found;
    gripper_state_ = sim::GripperState::taking;
    gripper_fault_ = sim::GripperFault::none;
    gripper_t0_ = t;
  } else if (cmd.gripper == sim::GripperCommand::release && clamp_ && gripper_state_ == sim::GripperState::holding) {
    world_->free_axis(*clamp_, 0, -2.0, 2.0);
    world_->set_servo(*clamp_, 0, reach, p.gripper_speed_m_s, p.gripper_max_force_n);
    gripper_state_ = sim::GripperState::releasing;
    gripper_t0_ = t;
  } else if (cmd.gripper == sim::GripperCommand::release && !clamp_) {
    gripper_state_ = sim::GripperState::failed;
    gripper_fault_ = sim::GripperFault::nothing_to_release;
  }
  if (!clamp_) return;
  const double x = world_->servo_position(*clamp_, 0);
  const double limit_s = 2.0 * reach / p.gripper_speed_m_s + 3.0;
  // the stroke follows a plan (ClampStroke, hold/gripper.hpp): a rest-to-rest quintic, whose
  // acceleration starts and ends at zero and stays within what the drive's thrust gives the
  // container; while held (an alarm) a cubic speed ramp down to rest, where the clamp keeps the
  // container; after the hold a new quintic from there. (A stroke whose acceleration stepped, 1 m/s^2
  // at any mass, and that locked while still moving at 3 cm/s, jolted the braked chassis: a 226 kg
  // container held back with ~200 N pulled it to 1.6 cm/s within 40 ms.)
  const bool stroke = gripper_state_ == sim::GripperState::taking || gripper_state_ == sim::GripperState::releasing;
  const double end = gripper_state_ == sim::GripperState::taking ? 0.0 : reach;
  if (stroke) {
    double held_s = 0;
    const double v_cmd = stroke_.step(x, end, t, world_->dt(), cmd.gripper_hold, p.gripper_speed_m_s, stroke_accel_limit(), held_s);
    gripper_t0_ += held_s;  // time held is not jamming time
    world_->set_servo(*clamp_, 0, end, v_cmd, p.gripper_max_force_n);
  } else {
    stroke_.stop();
  }
  if (stroke_.held()) return;
  const bool plan_done = stroke_.done(t);
  if (gripper_state_ == sim::GripperState::taking) {
    if (plan_done && std::abs(x) < 0.008) {
      // on board, at rest: the clamp closes (the axis is held where it is, rigidly)
      gripper_state_ = sim::GripperState::holding;
      world_->lock_axis(*clamp_, 0, x);
      stroke_.stop();
    } else if (t - gripper_t0_ > limit_s) {
      world_->remove_joint(*clamp_);
      clamp_.reset();
      clamped_ = -1;
      gripper_state_ = sim::GripperState::failed;
      gripper_fault_ = sim::GripperFault::jammed_taking;
      stroke_.stop();
    }
  } else if (gripper_state_ == sim::GripperState::releasing) {
    if (plan_done && x > reach - 0.008) {
      // set down in its bay, at rest: once still it may sleep (out of the solver until something touches it)
      world_->allow_sleep(containers_[static_cast<std::size_t>(clamped_)].body, true);
      world_->remove_joint(*clamp_);
      clamp_.reset();
      clamped_ = -1;
      gripper_state_ = sim::GripperState::empty;
      stroke_.stop();
    } else if (t - gripper_t0_ > limit_s) {
      // jammed on the way out: pull it back on board and say so
      gripper_state_ = sim::GripperState::taking;
      gripper_fault_ = sim::GripperFault::jammed_releasing;
      gripper_t0_ = t;
      stroke_.restart(x, 0.0, t, p.gripper_speed_m_s, stroke_accel_limit());
    }
  }
}

double HoldWorld::stroke_accel_limit() const {
  const auto& p = cfg_.robot;
  const double m = clamped_ >= 0 ? containers_[static_cast<std::size_t>(clamped_)].mass_kg : 0.0;
  return std::min(p.gripper_accel_m_s2, p.gripper_thrust_n / std::max(m, 1e-6));
}

double HoldWorld::sonar_reading() {
  const sim::Vec3 from = sonar_pos_;
  const sim::Vec3 to{from[0], from[1], 0.0};
  const auto hit = world_->ray_cast(from, to);
  const double d_cm = (hit.hit ? hit.distance : from[2]) * 100.0;
  return d_cm + cfg_.sonar_sigma_cm * unit_(rng_);
}

void HoldWorld::sense(sim::SensorView& v) {
  robot_->sense(v);
  v.sonar_fresh = false;
  if (v.t + 1e-9 >= next_sonar_t_) {
    next_sonar_t_ += 1.0 / cfg_.sonar_hz;
    v.sonar_fresh = true;
    const double truth = sonar_reading();
    v.sonar_valid = true;
    switch (sonar_fault_) {
      case SonarFault::none: v.sonar_cm = truth; sonar_good_cm_ = truth; break;
      case SonarFault::out_of_range: v.sonar_cm = 3.0 * cfg_.dfree_cm + 2.0 * unit_(rng_); break;
      case SonarFault::stuck: v.sonar_cm = sonar_good_cm_; break;
      case SonarFault::noise: v.sonar_cm = std::max(0.0, truth + sonar_sigma_fault_ * unit_(rng_)); break;
      case SonarFault::silent: v.sonar_valid = false; v.sonar_cm = 0; break;
    }
    sonar_cm_ = v.sonar_cm;
    sonar_valid_ = v.sonar_valid;
  } else {
    v.sonar_cm = sonar_cm_;
    v.sonar_valid = sonar_valid_;
  }
  v.gripper = gripper_state_;
  v.gripper_fault = gripper_fault_;
}

int HoldWorld::deliver_container(int pid, double mass_kg) {
  if (container_at_ioport() >= 0) return -1;
  const auto& L = cfg_.layout;
  const double c = L.cell_m;
  const double h = container_height_m(), s = cfg_.container_side_m;
  sim::BodyDef d;
  d.name = "container." + std::to_string(pid);
  d.parts.push_back(box(s / 2, s / 2, h / 2));
  d.mass = mass_kg;
  d.pos = {(L.ioport_cell.x + 0.5) * c, (L.ioport_cell.y + 0.5) * c, ioport_bed_top_m() + h / 2 + 0.0005};
  d.yaw = 0;
  d.friction = 0.5;
  containers_.push_back({pid, mass_kg, world_->add_body(d), true});
  return static_cast<int>(containers_.size() - 1);
}

bool HoldWorld::remove_container_at_ioport() {
  const int i = container_at_ioport();
  if (i < 0) return false;
  world_->remove_body(containers_[static_cast<std::size_t>(i)].body);
  containers_[static_cast<std::size_t>(i)].present = false;
  return true;
}

int HoldWorld::container_at_ioport() const {
  for (std::size_t i = 0; i < containers_.size(); ++i)
    if (containers_[i].present && static_cast<int>(i) != clamped_ && place(containers_[i]).where == ContainerPlace::ioport)
      return static_cast<int>(i);
  return -1;
}

ContainerPlace HoldWorld::place(const Container& k) const {
  ContainerPlace pl;
  if (!k.present) return pl;
  // the position and the body's z axis only (pose() also works out a quaternion and a yaw): the
  // monitor asks this for every container at every physics step
  const sim::Vec3 pos = world_->to_world(k.body, {0, 0, 0});
  pl.tipped = world_->to_world_dir(k.body, {0, 0, 1})[2] < std::cos(25.0 * pi / 180);
  const auto& L = cfg_.layout;
  const double c = L.cell_m, h = container_height_m();
  auto in_cell = [&](const GridCell& cell) {
    return pos[0] > cell.x * c && pos[0] < (cell.x + 1) * c && pos[1] > cell.y * c && pos[1] < (cell.y + 1) * c;
  };
  const std::size_t idx = static_cast<std::size_t>(&k - containers_.data());
  if (clamped_ >= 0 && idx == static_cast<std::size_t>(clamped_)) {
    pl.where = gripper_state_ == sim::GripperState::holding ? ContainerPlace::robot : ContainerPlace::moving;
    return pl;
  }
  if (in_cell(L.ioport_cell) && std::abs(pos[2] - (ioport_bed_top_m() + h / 2)) < 0.03) {
    pl.where = ContainerPlace::ioport;
    return pl;
  }
  for (const auto& s : L.slots)
    if (!s.permanently_full && in_cell(s.cell) && std::abs(pos[2] - (slot_bed_top_m() + h / 2)) < 0.03) {
      pl.where = ContainerPlace::in_slot;
      pl.slot_name = s.name;
      return pl;
    }
  const auto rp = world_->to_world(robot_->chassis(), {0, 0, 0});
  if (std::hypot(pos[0] - rp[0], pos[1] - rp[1]) < 0.2 && pos[2] > deck_top_m()) {
    pl.where = ContainerPlace::robot;
    return pl;
  }
  pl.where = ContainerPlace::floor;
  return pl;
}

void HoldWorld::block_cell(robot::GridCell cell, bool on) {
  for (auto it = blocks_.begin(); it != blocks_.end(); ++it)
    if (it->first == cell) {
      if (!on) {
        world_->remove_body(it->second);
        blocks_.erase(it);
      }
      return;
    }
  if (!on) return;
  const double c = cfg_.layout.cell_m;
  sim::BodyDef d;
  d.name = "block." + std::to_string(cell.x) + "_" + std::to_string(cell.y);
  d.parts.push_back(box(0.35 * c, 0.35 * c, 0.2));
  d.mass = 0;  // a crate someone left there: it does not move when touched
  d.pos = {(cell.x + 0.5) * c, (cell.y + 0.5) * c, 0.2};
  blocks_.push_back({cell, world_->add_body(d)});
}

void HoldWorld::set_sonar_fault(SonarFault f, double sigma_cm) {
  sonar_fault_ = f;
  sonar_sigma_fault_ = sigma_cm;
}

void HoldWorld::push_robot(double ix, double iy) { world_->apply_impulse(robot_->chassis(), {ix, iy, 0}); }

bool HoldWorld::robot_cell_free() const {
  const auto p = world_->to_world(robot_->chassis(), {0, 0, 0});
  const double c = cfg_.layout.cell_m;
  return cfg_.layout.free({static_cast<int>(std::floor(p[0] / c)), static_cast<int>(std::floor(p[1] / c))});
}

sim::SceneView HoldWorld::scene(const sim::Hud& hud) const {
  sim::SceneView s;
  const auto& L = cfg_.layout;
  s.cell_m = L.cell_m;
  s.cols = L.cols;
  s.rows = L.rows;
  s.hold_w_m = L.cols * L.cell_m;
  s.hold_h_m = L.rows * L.cell_m;
  s.hud = hud;
  auto status_of = [&](const std::string& slot) {
    for (const auto& h : hud.slots)
      if (h.name == slot) return h.status;
    return sim::SlotStatus::free;
  };
  for (const auto& f : fixtures_) {
    for (const auto& p : f.parts) {
      sim::VisualBody b;
      b.shape = sim::Shape::box;
      b.half = p.half;
      b.pos = f.pos;
      b.role = f.role;
      b.color = f.color;
      if (f.role == sim::BodyRole::slot || f.role == sim::BodyRole::slot_full) {
        b.label = f.slot;
        const sim::SlotStatus st = f.role == sim::BodyRole::slot_full ? sim::SlotStatus::full : status_of(f.slot);
        if (st == sim::SlotStatus::reserved) b.color = {0.85f, 0.65f, 0.2f, 1};
        else if (st == sim::SlotStatus::occupied) b.color = {0.25f, 0.45f, 0.75f, 1};
        else if (st == sim::SlotStatus::full) b.color = {0.45f, 0.3f, 0.3f, 1};
      }
      s.bodies.push_back(b);
    }
  }
  // HOME marked on the floor
  {
    sim::VisualBody b;
    b.half = {0.4 * L.cell_m, 0.4 * L.cell_m, 0.001};
    b.pos = {(L.home.x + 0.5) * L.cell_m, (L.home.y + 0.5) * L.cell_m, 0.001};
    b.color = {0.95f, 0.85f, 0.4f, 1};
    b.role = sim::BodyRole::home;
    b.label = "HOME";
    s.bodies.push_back(b);
  }
  for (const auto& [cell, id] : blocks_) {
    sim::VisualBody b;
    b.half = {0.35 * L.cell_m, 0.35 * L.cell_m, 0.2};
    b.pos = world_->pose(id).pos;
    b.color = {0.55f, 0.35f, 0.2f, 1};
    b.role = sim::BodyRole::block;
    s.bodies.push_back(b);
  }
  for (const auto& k : containers_) {
    if (!k.present) continue;
    const auto p = world_->pose(k.body);
    sim::VisualBody b;
    b.half = {cfg_.container_side_m / 2, cfg_.container_side_m / 2, container_height_m() / 2};
    b.pos = p.pos;
    b.quat = p.quat;
    b.color = {0.80f, 0.45f, 0.18f, 1};
    b.role = sim::BodyRole::container;
    b.label = std::to_string(k.pid);
    s.bodies.push_back(b);
  }
  // the robot: chassis, deck, wheels (a cylinder about the axle, turned with the wheel)
  const auto& rp = cfg_.robot;
  const auto cp = world_->pose(robot_->chassis());
  {
    sim::VisualBody b;
    b.shape = sim::Shape::cylinder;
    const double hh = 0.5 * (rp.chassis_top_m - rp.chassis_bottom_m);
    b.half = {rp.chassis_radius_m, rp.chassis_radius_m, hh};
    b.pos = world_->to_world(robot_->chassis(), {0, 0, rp.chassis_bottom_m + hh});
    b.quat = cp.quat;
    b.color = {0.92f, 0.92f, 0.95f, 1};
    b.role = sim::BodyRole::chassis;
    s.bodies.push_back(b);
    sim::VisualBody d;
    d.half = {rp.deck_half_m, rp.deck_half_m, rp.deck_thickness_m / 2};
    d.pos = world_->to_world(robot_->chassis(), {0, 0, rp.chassis_top_m + rp.deck_thickness_m / 2});
    d.quat = cp.quat;
    d.color = {0.30f, 0.38f, 0.85f, 1};
    d.role = sim::BodyRole::chassis;
    s.bodies.push_back(d);
    // a front marker so heading is visible
    sim::VisualBody f;
    f.half = {0.02, 0.06, 0.03};
    f.pos = world_->to_world(robot_->chassis(), {rp.chassis_radius_m - 0.02, 0, rp.chassis_top_m - 0.03});
    f.quat = cp.quat;
    f.color = {0.1f, 0.1f, 0.12f, 1};
    f.role = sim::BodyRole::chassis;
    s.bodies.push_back(f);
  }
  const sim::Quat rx90{std::sin(pi / 4), 0, 0, std::cos(pi / 4)};
  for (auto w : {robot::Wheel::left, robot::Wheel::right}) {
    sim::VisualBody b;
    b.shape = sim::Shape::cylinder;
    b.half = {rp.wheel_radius_m, rp.wheel_radius_m, 0.02};
    const auto wp = world_->pose(robot_->wheel(w));
    b.pos = wp.pos;
    b.quat = qmul(wp.quat, rx90);
    b.color = {0.12f, 0.12f, 0.12f, 1};
    b.role = sim::BodyRole::wheel;
    s.bodies.push_back(b);
  }
  // the LED, on the sonar's post
  {
    sim::VisualBody b;
    b.shape = sim::Shape::sphere;
    b.half = {0.03, 0.03, 0.03};
    b.pos = {sonar_pos_[0], sonar_pos_[1], sonar_pos_[2] + 0.09};
    b.color = hud.led_on ? sim::Rgba{1.0f, 0.1f, 0.05f, 1} : sim::Rgba{0.35f, 0.1f, 0.1f, 1};
    b.emissive = hud.led_on;
    b.role = sim::BodyRole::led;
    s.bodies.push_back(b);
  }
  // the sonar beam down to what it sees, coloured by what it reports
  {
    sim::Beam beam;
    beam.from = sonar_pos_;
    const double d = sonar_valid_ ? std::clamp(sonar_cm_ / 100.0, 0.0, sonar_pos_[2]) : 0.0;
    beam.to = {sonar_pos_[0], sonar_pos_[1], sonar_pos_[2] - d};
    const double df = cfg_.dfree_cm;
    if (!sonar_valid_ || sonar_cm_ > df) beam.color = {1.0f, 0.15f, 0.1f, 0.9f};
    else if (sonar_cm_ < df / 2) beam.color = {0.2f, 0.5f, 1.0f, 0.9f};
    else beam.color = {0.2f, 1.0f, 0.3f, 0.9f};
    s.beams.push_back(beam);
  }
  s.robot_x = cp.pos[0];
  s.robot_y = cp.pos[1];
  s.robot_yaw_rad = cp.yaw;
  return s;
}

}  // namespace cargotwin::hold
