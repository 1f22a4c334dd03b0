#include "hold/auto_handling.hpp"

#include <cmath>
#include <numbers>

namespace cargotwin::hold {

namespace {
constexpr double pi = std::numbers::pi;
}  // namespace

AutoHandling::AutoHandling(const HoldWorld& w, AutoHandlingConfig cfg) : w_(w), cfg_(cfg) {}

bool AutoHandling::busy() const {
  const auto s = w_.gripper_state();
  return commanded_ || s == sim::GripperState::taking || s == sim::GripperState::releasing;
}

AutoHandling::Pose AutoHandling::pose() const {
  const auto& L = w_.layout();
  const auto tr = w_.robot().truth();
  auto at = [&](GridCell c, Dir h) {
    const double cx = (c.x + 0.5) * L.cell_m, cy = (c.y + 0.5) * L.cell_m;
    const double yaw = robot::dir_yaw(h);
    const double dx = tr.x_m - cx, dy = tr.y_m - cy;
    const double along = dx * std::cos(yaw) + dy * std::sin(yaw);
    const double across = -dx * std::sin(yaw) + dy * std::cos(yaw);
    return std::abs(along) <= cfg_.along_tol_m && std::abs(across) <= cfg_.lateral_tol_m &&
           std::abs(std::remainder(tr.yaw_rad - yaw, 2 * pi)) <= cfg_.yaw_tol_rad;
  };
  if (at(L.ioport_pickup, L.ioport_facing)) return {PoseKind::ioport, ""};
  for (const auto& s : L.slots)
    if (!s.permanently_full && s.pose && at(*s.pose, s.facing)) return {PoseKind::slot, s.name};
  return {};
}

std::string AutoHandling::pose_here() const {
  const Pose p = pose();
  return p.kind == PoseKind::ioport ? "ioport" : p.slot;
}

bool AutoHandling::pending() const {
  const Pose here = pose();
  if (here.kind == PoseKind::none || !armed_) return false;
  const auto g = w_.gripper_state();
  const bool aboard = w_.carrying();
  if (here.kind == PoseKind::ioport) return w_.container_at_ioport() >= 0 && !aboard && (g == sim::GripperState::empty || g == sim::GripperState::failed);
  if (!aboard) return false;
  for (const auto& k : w_.containers())
    if (k.present && w_.place(k).where == ContainerPlace::in_slot && w_.place(k).slot_name == here.slot) return false;
  return true;
}

void AutoHandling::step(double t, bool robot_idle, sim::Commands& out, sim::Bus& bus) {
  commanded_ = false;  // the physics has stepped since: the clamp's state tells
  const auto tr = w_.robot().truth();
  const bool rest = robot_idle && tr.speed_mps < cfg_.rest_speed_m_s && std::abs(tr.omega_rad_s) < cfg_.rest_omega_rad_s;
  if (!rest) {
    rest_since_ = -1;
  } else if (rest_since_ < 0) {
    rest_since_ = t;
  }
  const Pose here = pose();
  if (here.kind == PoseKind::none) armed_ = true;  // it left the pose: the next arrival may act again
  if (!rest || t - rest_since_ < cfg_.rest_s - 1e-9 || here.kind == PoseKind::none || !armed_ || busy()) return;
  const auto g = w_.gripper_state();
  const bool aboard = w_.carrying();
  if (here.kind == PoseKind::ioport) {
    const int k = w_.container_at_ioport();
    if (k < 0 || aboard || !(g == sim::GripperState::empty || g == sim::GripperState::failed)) return;
    out.gripper = sim::GripperCommand::take;
    armed_ = false;
    commanded_ = true;
    bus.emit("auto_take", "environment", "auto_take(ioport," + std::to_string(w_.containers()[static_cast<std::size_t>(k)].pid) + ")");
    return;
  }
  if (!aboard) return;
  for (const auto& k : w_.containers()) {
    if (!k.present) continue;
    const auto pl = w_.place(k);
    if (pl.where == ContainerPlace::in_slot && pl.slot_name == here.slot) return;  // the bay is taken
  }
  int pid = 0;
  for (const auto& k : w_.containers())
    if (k.present && w_.place(k).where == ContainerPlace::robot) pid = k.pid;
  out.gripper = sim::GripperCommand::release;
  armed_ = false;
  commanded_ = true;
  bus.emit("auto_release", "environment", "auto_release(" + here.slot + "," + std::to_string(pid) + ")");
}

}  // namespace cargotwin::hold
