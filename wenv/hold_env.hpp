#pragma once
// The WEnv executor's environment in the twin's hold: collisions from the physics world's contact
// tracking (HoldWorld::fixture_contacts), named as WEnv names them, and the containers handled by
// hold::AutoHandling. Read-only on the world: the clamp is commanded through Commands.
//
// names: the perimeter, and the blocks of the map's boundary rows and columns (tf25's bottom row),
//        are wallUp / wallDown / wallLeft / wallRight by the side the robot touched; a slot bay and
//        the permanently full box by the slot's name (SLOT1..SLOT5); the IOPort "ioport", its sonar
//        mount "sonar"; a crate a scenario put in a cell "block.X_Y"; any other block "obstacle".
#include <memory>
#include <optional>
#include <string>

#include "hold/auto_handling.hpp"
#include "hold/hold_world.hpp"
#include "wenv/executor.hpp"

namespace cargotwin::wenv {

// the WEnv name of a fixture contact seen with the robot at (x, y): a slot's name, ioport, sonar, a
// crate's "block.X_Y", the side of a wall (wallUp ...), else obstacle
std::string target_name(const hold::LayoutDef& L, const hold::FixtureContact& what, double x_m, double y_m);

class HoldEnvironment final : public Environment {
 public:
  explicit HoldEnvironment(const hold::HoldWorld& w, hold::AutoHandlingConfig ah = {});
  std::optional<std::string> new_contact() override;
  void step(const sim::SensorView& v, bool robot_idle, sim::Commands& out, sim::Bus& bus) override;
  bool busy() const override { return handling_.busy(); }
  nlohmann::json truth() const override;

 private:
  const hold::HoldWorld& w_;
  hold::AutoHandling handling_;
  int contacts_seen_ = 0;
};

// the factory the runner's hook takes: an executor on this link for the run's world
std::unique_ptr<sim::Controller> make_hold_executor(const std::shared_ptr<Link>& link, const hold::HoldWorld& w);

}  // namespace cargotwin::wenv
