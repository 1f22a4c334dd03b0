#include "wenv/hold_env.hpp"

#include <cmath>
#include <numbers>

namespace cargotwin::wenv {

namespace {
constexpr double pi = std::numbers::pi;
}

std::string target_name(const hold::LayoutDef& L, const hold::FixtureContact& what, double x, double y) {
  using sim::BodyRole;
  if (what.role == BodyRole::slot || what.role == BodyRole::slot_full) return what.slot;
  if (what.role == BodyRole::ioport || what.role == BodyRole::sonar || what.crate) return what.text();
  // a wall or a map block: the side of the robot's cell that is closest to the robot
  const double c = L.cell_m;
  const int cx = static_cast<int>(std::floor(x / c)), cy = static_cast<int>(std::floor(y / c));
  struct Side {
    int dx, dy;
    double gap;
    const char* name;
  };
  const Side sides[4] = {{0, -1, y - cy * c, "wallUp"},
                         {0, 1, (cy + 1) * c - y, "wallDown"},
                         {-1, 0, x - cx * c, "wallLeft"},
                         {1, 0, (cx + 1) * c - x, "wallRight"}};
  const Side* best = nullptr;
  for (const auto& s : sides) {
    const robot::GridCell n{cx + s.dx, cy + s.dy};
    if (L.free(n)) continue;  // nothing to touch on that side
    if (!best || s.gap < best->gap) best = &s;
  }
  if (!best) return what.role == BodyRole::wall ? "wall" : "obstacle";
  const robot::GridCell n{cx + best->dx, cy + best->dy};
  // beyond the grid, or a block of the boundary rows and columns (the hold's wall row): a wall
  const bool boundary = !L.inside(n) || n.x == 0 || n.y == 0 || n.x == L.cols - 1 || n.y == L.rows - 1;
  if (what.role == BodyRole::wall || boundary) return best->name;
  return "obstacle";
}

HoldEnvironment::HoldEnvironment(const hold::HoldWorld& w, hold::AutoHandlingConfig ah)
    : w_(w), handling_(w, ah), contacts_seen_(w.fixture_contacts()) {}

std::optional<std::string> HoldEnvironment::new_contact() {
  const int n = w_.fixture_contacts();
  if (n == contacts_seen_) return std::nullopt;
  contacts_seen_ = n;
  const auto tr = w_.robot().truth();
  return target_name(w_.layout(), w_.last_contact(), tr.x_m, tr.y_m);
}

void HoldEnvironment::step(const sim::SensorView& v, bool robot_idle, sim::Commands& out, sim::Bus& bus) {
  handling_.step(v.t, robot_idle, out, bus);
}

nlohmann::json HoldEnvironment::truth() const {
  const auto tr = w_.robot().truth();
  const double c = w_.layout().cell_m;
  const double yaw = std::remainder(tr.yaw_rad, 2 * pi);
  const char* heading = std::abs(yaw) < pi / 4 ? "right" : std::abs(yaw) > 3 * pi / 4 ? "left" : yaw > 0 ? "down" : "up";
  auto r4 = [](double v) { return std::round(v * 1e4) / 1e4; };
  return {{"x_m", r4(tr.x_m)},
          {"y_m", r4(tr.y_m)},
          {"yaw_deg", std::round(tr.yaw_rad * 180 / pi * 100) / 100},
          {"cell", {static_cast<int>(std::floor(tr.x_m / c)), static_cast<int>(std::floor(tr.y_m / c))}},
          {"heading", heading},
          {"speed_m_s", r4(tr.speed_mps)},
          {"carrying", w_.carrying()},
          {"gripper", sim::to_string(w_.gripper_state())},
          {"handling_pose", handling_.pose_here()}};
}

std::unique_ptr<sim::Controller> make_hold_executor(const std::shared_ptr<Link>& link, const hold::HoldWorld& w) {
  ExecutorConfig cfg;
  cfg.params = w.config().robot;
  return std::make_unique<Executor>(link, std::make_unique<HoldEnvironment>(w), cfg);
}

}  // namespace cargotwin::wenv
