// WEnv's names for what the robot touched, and the environment's own container handling in the
// physical hold.
#include <catch2/catch.hpp>

#include "hold/auto_handling.hpp"
#include "hold/hold_world.hpp"
#include "hold/layout.hpp"
#include "wenv/hold_env.hpp"

using namespace cargotwin;

TEST_CASE("target names: the walls by side, slots by name", "[wenv]") {
  const auto L = hold::builtin_layout("tf25");
  using sim::BodyRole;
  CHECK(wenv::target_name(L, {BodyRole::wall, "", std::nullopt}, 0.25, 0.21) == "wallUp");
  CHECK(wenv::target_name(L, {BodyRole::wall, "", std::nullopt}, 0.21, 0.30) == "wallLeft");
  CHECK(wenv::target_name(L, {BodyRole::wall, "", std::nullopt}, 3.29, 1.25) == "wallRight");
  // tf25's bottom row is a row of blocks (and the IOPort): the hold's lower wall
  CHECK(wenv::target_name(L, {BodyRole::block, "", std::nullopt}, 1.25, 2.29) == "wallDown");
  CHECK(wenv::target_name(L, {BodyRole::slot, "SLOT1", std::nullopt}, 0.75, 0.75) == "SLOT1");
  CHECK(wenv::target_name(L, {BodyRole::slot_full, "SLOT5", std::nullopt}, 2.25, 1.25) == "SLOT5");
  CHECK(wenv::target_name(L, {BodyRole::ioport, "", std::nullopt}, 0.25, 2.29) == "ioport");
  CHECK(wenv::target_name(L, {BodyRole::block, "", robot::GridCell{3, 0}}, 1.29, 0.25) == "block.3_0");
  // the report's words for them
  CHECK(hold::FixtureContact{BodyRole::slot, "SLOT1", std::nullopt}.text() == "slot.SLOT1");
  CHECK(hold::FixtureContact{BodyRole::block, "", robot::GridCell{3, 0}}.text() == "block.3_0");
  CHECK(hold::FixtureContact{BodyRole::wall, "", std::nullopt}.text() == "wall");
}

TEST_CASE("auto handling: at rest at the IOPort's pick-up pose with a container there, the clamp takes it", "[wenv]") {
  // the robot starts where it picks up: HOME is the IOPort's pick-up pose, facing the port
  auto j = nlohmann::json::parse(hold::tf25_json());
  j["home"] = {{"cell", {0, 4}}, {"facing", "down"}};
  j["map"][0] = "1111111";
  j["map"][4] = "r111111";
  hold::HoldWorldConfig hc;
  hc.layout = hold::parse_layout(j, "", "");
  hold::HoldWorld w(hc);
  hold::AutoHandling ah(w);
  sim::Bus bus;
  sim::Commands cmd;
  cmd.brake = true;
  CHECK(ah.pose_here() == "ioport");
  const int per_tick = 240 / 50;
  auto run = [&](double s, bool idle) {
    for (int i = 0; i < static_cast<int>(s * 50); ++i) {
      ah.step(w.world().time(), idle, cmd, bus);
      for (int k = 0; k < per_tick; ++k) {
        w.physics_step(cmd);
        cmd.gripper = sim::GripperCommand::none;
      }
    }
  };
  run(1.0, true);
  CHECK_FALSE(w.carrying());  // nothing at the port: nothing to take
  REQUIRE(w.deliver_container(17, 120) >= 0);
  run(2.0, false);
  CHECK(w.gripper_state() == sim::GripperState::empty);  // a move running or waiting: hands off
  run(6.0, true);
  CHECK(w.carrying());
  int takes = 0;
  for (const auto& m : bus.log()) takes += m.id == "auto_take";
  CHECK(takes == 1);
}
