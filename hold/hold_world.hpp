#pragma once
// The hold as a physical world: floor, perimeter walls, obstacle blocks, the slot bays (roller beds
// with three walls, open towards the robot's pose), SLOT5, the IOPort (a roller bed in the wall's
// opening, room for one container) with the sonar on its mount, the robot, and the containers.
//
// Built from a LayoutDef: every size comes from the layout (cell_m) or the robot's parameters.
// Heights: the deck of the robot is at deck_top; the IOPort bed is 1.5 mm above it (a container slides
// off it onto the deck), the slot beds 6 mm below it (a container slides off the deck into them). The
// steps go down in the direction of the stroke, so that a container's leading edge never meets a face.
// Each is as small as the deck's travel allows: a loaded deck dips at its front edge (the casters are
// springs, up to their 3 mm bump stops) while a heavy container leaves it for a slot, hence 6 mm there;
// the empty robot's deck, which receives a container from the IOPort, is at its ride height to a tenth
// of a millimetre, and a smaller step is a smaller drop: with 6 mm the container, then held level by
// the clamp, was cantilevered off the bed's edge and fell 6 mm onto the deck as its rear left the bed
// (9.5 cm/s at the braked chassis for 500 kg, 9.3 for 300 kg); with 1.5 mm, 2.2 and 2.3 cm/s. Since
// the clamp leaves pitch and roll free (below), the container tips the 1.5 mm onto the deck as its
// centre passes the bed's edge (8 mrad at 500 kg) and its rear slides off the edge: the chassis' peak
// speed during a take without a fault is 2.9, 3.2 and 1.6 cm/s at 500, 300 and 100 kg (with the
// rotations locked, 2.9, 2.4, 2.4), during a release into a bay 6.8, 2.4 and 0.9 cm/s (locked: 9.7,
// 6.8, 4.0; every physics step of the stroke, scenario faults/sonar-during-take-heavy without its fault).
// The sonar looks down on the IOPort bed from 0.75*DFREE above it, so an empty port reads 0.75*DFREE
// (between DFREE/2 and DFREE) and a container (0.5*DFREE tall) reads 0.25*DFREE (below DFREE/2).
//
// The gripper: a servo clamp (a joint with force-limited motors) between the chassis and the
// container that slides the container along the rollers from the cell in front onto the deck, and
// back out into a bay. The container is a real body; on the deck its weight rests on the chassis.
// The clamp pulls along the stroke (a servo of gripper_max_force_n), holds the container sideways and
// keeps its heading (yaw); it leaves pitch and roll free, as a gripper that slides a load along
// rollers does: the container's tilt is set by what it rests on, and its weight reaches the chassis
// only through the deck. With pitch locked rigidly, a heavy container stopped by a hold across the
// IOPort bed's edge (its centre 5 cm short of the edge, so it would tip onto the deck) stayed on the
// edge with 4.7 of its 4.86 kN and levered the chassis through the lock with 200 N*m: nose up 5.8 mrad
// on its caster springs, the front caster off the floor, 1.3 kN on the back one, 225 N left on the
// braked tyres (grip 180 N). When the stroke went on, its pull (125-180 N: the bed's rolling
// resistance and the container's acceleration) dragged the robot on its tyres and ball caster, 5.7 cm
// and 23 degrees into the IOPort (issue #17, sweep of faults/sonar-during-take-heavy, variant 29). Free,
// it tips onto the deck: 3.7 kN on the bed's edge, 1.1 kN on the deck, 1.96 kN on the tyres.
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "hold/gripper.hpp"
#include "hold/layout.hpp"
#include "hold/sonar_device.hpp"
#include "robot/ddr.hpp"
#include "robot/planner.hpp"
#include "sim/controller.hpp"
#include "sim/scene.hpp"
#include "sim/world.hpp"

namespace cargotwin::hold {

// what the robot touched of the hold's fixed bodies: a fixture by its role (a bay also by its slot),
// or a crate a scenario put in the way (role block, with its cell)
struct FixtureContact {
  sim::BodyRole role = sim::BodyRole::wall;  // wall, block, slot, slot_full, ioport or sonar
  std::string slot;                          // slot, slot_full: the slot's name
  std::optional<robot::GridCell> crate;      // a crate's cell
  // as the report says it: "wall", "slot.SLOT1", "ioport", "block.0_2" (a crate), ...
  std::string text() const;
};

struct HoldWorldConfig {
  LayoutDef layout;
  double floor_friction = 0.8;
  double dfree_cm = 30;
  double sonar_hz = 20;
  double physics_hz = 240;
  std::uint64_t seed = 1;
  robot::RobotParams robot;
  double sonar_sigma_cm = 0.3;   // the sonar's reading noise
  double container_side_m = 0.30;
};

struct Container {
  int pid = 0;
  double mass_kg = 0;
  sim::BodyId body;
  bool present = true;   // false once removed from the world
};

// where a container is, judged from ground truth (for the invariant monitor and the final state)
struct ContainerPlace {
  enum Where { ioport, robot, in_slot, floor, moving } where = floor;
  std::string slot_name;  // when where == in_slot
  bool tipped = false;
};

class HoldWorld {
 public:
  explicit HoldWorld(const HoldWorldConfig& cfg);
  ~HoldWorld();

  // one physics step: motor drives, gripper servo, then the world
  void physics_step(const sim::Commands& cmd);
  // the sensor view at a controller tick (robot sensors, the sonar at its own rate, the gripper)
  void sense(sim::SensorView& v);

  // the environment (scenario actions)
  int deliver_container(int pid, double mass_kg);  // index, or -1 when the port is occupied
  bool remove_container_at_ioport();                // false when the port was empty
  void block_cell(robot::GridCell c, bool on);      // a crate standing in a cell (or taken away)
  void set_sonar_fault(SonarFault f, double sigma_cm);
  void push_robot(double ix, double iy);            // N*s, hold frame

  // ground truth for the monitor, the recorder and the renderer; never for controllers
  const std::vector<Container>& containers() const { return containers_; }
  ContainerPlace place(const Container& c) const;
  int container_at_ioport() const;                  // index or -1
  bool carrying() const { return clamp_.has_value() && gripper_state_ == sim::GripperState::holding; }
  sim::GripperState gripper_state() const { return gripper_state_; }
  double last_sonar_cm() const { return sonar_cm_; }
  bool last_sonar_valid() const { return sonar_valid_; }
  // bodies that the robot must never touch (walls, blocks, slot bays) and how often it did
  int fixture_contacts() const { return fixture_contacts_; }
  // what the latest such contact touched
  const FixtureContact& last_contact() const { return last_contact_; }
  bool robot_cell_free() const;
  // the fixed boxes of the hold (floor, walls, blocks, bays, the IOPort, the sonar) as Bullet
  // collides with them: what a model of the same hold in another engine needs
  struct FixtureBox {
    sim::BodyRole role;  // floor, wall, block, slot, slot_full, ioport or sonar
    sim::Vec3 pos, half;  // hold frame, m (no rotation)
    double friction = 0;
  };
  std::vector<FixtureBox> fixture_boxes() const;

  sim::World& world() { return *world_; }
  const sim::World& world() const { return *world_; }
  robot::Robot& robot() { return *robot_; }
  const robot::Robot& robot() const { return *robot_; }
  const LayoutDef& layout() const { return cfg_.layout; }
  const HoldWorldConfig& config() const { return cfg_; }
  robot::GridMap grid() const;
  double deck_top_m() const { return cfg_.robot.chassis_top_m + cfg_.robot.deck_thickness_m; }
  double ioport_bed_top_m() const { return deck_top_m() + 0.0015; }
  double slot_bed_top_m() const { return deck_top_m() - 0.006; }
  double container_height_m() const { return 0.5 * cfg_.dfree_cm / 100.0; }

  // the scene for renderers; slot statuses and HUD come from the caller (the cargo logic's view)
  sim::SceneView scene(const sim::Hud& hud) const;

 private:
  struct Fixture {
    sim::BodyId body;
    sim::BodyRole role;    // floor, wall, block, slot, slot_full, ioport or sonar
    std::string slot;      // slot name for slot parts
    sim::Rgba color;
    std::vector<sim::ShapePart> parts;
    sim::Vec3 pos;
  };
  sim::BodyId add_fixture(sim::BodyRole role, const std::string& slot, std::vector<sim::ShapePart> parts,
                          sim::Vec3 pos, double friction, sim::Rgba color);
  void gripper_step(const sim::Commands& cmd);
  double sonar_reading();

  HoldWorldConfig cfg_;
  std::unique_ptr<sim::World> world_;
  std::unique_ptr<robot::Robot> robot_;
  std::vector<Fixture> fixtures_;
  std::vector<Container> containers_;
  std::vector<std::pair<robot::GridCell, sim::BodyId>> blocks_;
  // gripper
  std::optional<sim::JointId> clamp_;
  int clamped_ = -1;
  sim::GripperState gripper_state_ = sim::GripperState::empty;
  sim::GripperFault gripper_fault_ = sim::GripperFault::none;
  double gripper_t0_ = 0;
  ClampStroke stroke_;          // the stroke's plan and its hold (Commands::gripper_hold)
  double stroke_accel_limit() const;  // the drive's thrust over the clamped container's mass, capped
  // sonar
  SonarFault sonar_fault_ = SonarFault::none;
  double sonar_sigma_fault_ = 0;
  double next_sonar_t_ = 0;
  double sonar_cm_ = 0;
  bool sonar_valid_ = true;
  double sonar_good_cm_ = 0;
  std::mt19937_64 rng_;
  std::normal_distribution<double> unit_{0.0, 1.0};
  int fixture_contacts_ = 0;
  FixtureContact last_contact_;
  sim::Vec3 sonar_pos_{0, 0, 0};
  std::vector<sim::BodyId> touching_[3];  // the robot's bodies' contacts at the latest step (reused storage)
};

}  // namespace cargotwin::hold
