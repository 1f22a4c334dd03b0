#include "scenarios/monitor.hpp"

#include <cmath>
#include <numbers>

#include "scenarios/observer.hpp"

namespace cargotwin::scenarios {

namespace {
constexpr double pi = std::numbers::pi;
// a body this far outside the hold's walls (m), or below the floor / above the walls, escaped
constexpr double escape_m = 0.5;
}  // namespace

int cell_of(double m, double cell_m) {
  const double c = std::floor(m / cell_m);
  return std::isfinite(c) && std::fabs(c) < 1e6 ? static_cast<int>(c) : -1;
}

Monitor::Monitor(const hold::HoldWorld& hw, const Observer& obs, double max_load_kg, RunRecord& rec, std::string& failure)
    : hw_(hw), obs_(obs), max_load_kg_(max_load_kg), rec_(rec), failure_(failure),
      W_(hw.layout().cols * hw.layout().cell_m), H_(hw.layout().rows * hw.layout().cell_m) {}

void Monitor::pushed(double t) {
  pushed_ = true;
  last_push_t_ = t;
}

void Monitor::violate(double t, const std::string& what) {
  if (++violation_count_[what.substr(0, what.find(':'))] <= 3) rec_.violations.push_back({tr6(t), what});
}

bool Monitor::escaped(const sim::Vec3& p) const {
  return p[0] < -escape_m || p[1] < -escape_m || p[0] > W_ + escape_m || p[1] > H_ + escape_m || p[2] < -escape_m || p[2] > 2.0;
}

void Monitor::incident(double t, int pid, const std::string& what) {
  if (reported_.insert(pid).second) rec_.incidents.push_back({tr6(t), what + " (after a push_robot: reported, not a violation)"});
}

bool Monitor::robot_blown_up(double t) {
  const auto tr = hw_.robot().truth();
  const auto chassis = hw_.world().pose(hw_.robot().chassis());
  if (!std::isfinite(tr.x_m) || !std::isfinite(tr.y_m) || !std::isfinite(tr.v_mps) || !std::isfinite(tr.yaw_rad) ||
      !std::isfinite(chassis.pos[2])) {
    failure_ = "numerical trouble: the robot's state is not finite at t=" + std::to_string(t);
    return true;
  }
  if (escaped({tr.x_m, tr.y_m, chassis.pos[2]})) {
    failure_ = "numerical trouble: the robot left the hold at t=" + std::to_string(t);
    return true;
  }
  return false;
}

bool Monitor::check(double t, bool first_step) {
  // after the first step, robot_blown_up ran right after the physics step that led here
  if (first_step && robot_blown_up(t)) return false;
  const auto chassis = hw_.world().pose(hw_.robot().chassis());
  if (!hw_.robot_cell_free()) violate(t, "robot_in_obstacle: the robot's centre is in an obstacle cell or outside the grid");
  // the chassis upright: a robot on its side is a wreck, whatever else happens
  if (chassis.up[2] < std::cos(30.0 * pi / 180)) violate(t, "robot_tipped: the chassis is tilted more than 30 degrees");
  // each container's place, judged once per step (the slot checks below reuse it)
  const auto& ks = hw_.containers();
  places_.resize(ks.size());
  for (std::size_t i = 0; i < ks.size(); ++i) {
    const auto& k = ks[i];
    places_[i] = hold::ContainerPlace{};
    if (!k.present) continue;
    const auto pose = hw_.world().pose(k.body);
    const auto& p = pose.pos;
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]) || !std::isfinite(pose.up[2])) {
      failure_ = "numerical trouble: container " + std::to_string(k.pid) + " is not finite at t=" + std::to_string(t);
      return false;
    }
    if (escaped(p)) {
      failure_ = "numerical trouble: container " + std::to_string(k.pid) + " left the hold at t=" + std::to_string(t) + " (" +
                 std::to_string(p[0]) + "," + std::to_string(p[1]) + "," + std::to_string(p[2]) + ")";
      return false;
    }
    const auto& pl = places_[i] = hw_.place(k);
    // the text only when something is wrong (formatting doubles costs more than the checks)
    auto at = [&] { return " at (" + std::to_string(p[0]) + "," + std::to_string(p[1]) + ")"; };
    if (pl.where == hold::ContainerPlace::floor) {
      const std::string what = "container_lost: container " + std::to_string(k.pid) + " is on the floor" + at();
      if (pushed_) incident(t, k.pid, what);
      else violate(t, what);
    }
    if (pl.tipped) {
      const std::string what = "container_tipped: container " + std::to_string(k.pid) + " tipped over" + at();
      if (pushed_) incident(t, k.pid, what);
      else violate(t, what);
    }
  }
  // two containers in one slot (reported by slot name, in name order); the map only when it happens
  bool shared = false;
  for (std::size_t i = 0; i < ks.size(); ++i)
    for (std::size_t j = i + 1; j < ks.size() && places_[i].where == hold::ContainerPlace::in_slot; ++j)
      shared = shared || (places_[j].where == hold::ContainerPlace::in_slot && places_[j].slot_name == places_[i].slot_name);
  std::map<std::string, int> per_slot;
  if (shared)
    for (const auto& pl : places_)
      if (pl.where == hold::ContainerPlace::in_slot) ++per_slot[pl.slot_name];
  for (const auto& [s, n] : per_slot)
    if (n > 1) violate(t, "slot_double: " + s + " holds " + std::to_string(n) + " containers");
  // what the system claims (slot_changed) against the physical hold, and MaxLoad against what lies in it
  double stored = 0;
  for (std::size_t i = 0; i < ks.size(); ++i)
    if (ks[i].present && places_[i].where == hold::ContainerPlace::in_slot) stored += ks[i].mass_kg;
  if (stored > max_load_kg_ + 1e-9) violate(t, "overload: the stored containers weigh more than MaxLoad");
  for (const auto& [slot, claim] : obs_.claims()) {
    if (claim != sim::SlotStatus::occupied) continue;
    bool there = false;
    for (std::size_t i = 0; i < ks.size(); ++i)
      there = there || (ks[i].present && places_[i].where == hold::ContainerPlace::in_slot && places_[i].slot_name == slot);
    if (!there) violate(t, "slot_mismatch: " + slot + " is occupied (slot_changed) but no container rests in it");
  }
  for (; obs_violations_seen_ < obs_.violations().size(); ++obs_violations_seen_) {
    const auto& v = obs_.violations()[obs_violations_seen_];
    violate(v.t, v.what);
  }
  return true;
}

void Monitor::after_physics_step(double t) {
  // contacts: the robot's own doing, or within push_grace_s of a shove (the scenario's doing)
  if (hw_.fixture_contacts() > contacts_seen_) {
    const bool shoved = pushed_ && t - last_push_t_ <= push_grace_s;
    Contacts& c = shoved ? pushed_contacts_ : own_contacts_;
    if (c.steps == 0) {
      c.t = tr6(t);
      c.what = hw_.last_contact().text();
    }
    c.steps += hw_.fixture_contacts() - contacts_seen_;
    contacts_seen_ = hw_.fixture_contacts();
  }
}

void Monitor::finish(double t, const std::vector<RequestRecord>& requests) {
  // every request ends as exactly one outcome (or pending with what it waits for)
  for (const auto& q : requests)
    if (q.outcome == Outcome::pending && q.reason.empty()) violate(t, "request_dropped: request " + q.id + " is pending with nothing to wait for");
  if (own_contacts_.steps > 0)
    rec_.violations.push_back({own_contacts_.t, "robot_contact: the robot touched a wall, block or slot box during " +
                                                    std::to_string(own_contacts_.steps) + " physics steps, first at t=" +
                                                    std::to_string(own_contacts_.t) + " (" + own_contacts_.what + ")"});
  if (pushed_contacts_.steps > 0)
    rec_.incidents.push_back({pushed_contacts_.t, "robot_contact: the robot was shoved against a wall, block or slot box (" +
                                                      pushed_contacts_.what + "), " + std::to_string(pushed_contacts_.steps) +
                                                      " physics steps within " + std::to_string(push_grace_s) +
                                                      " s of a push_robot: reported, not a violation"});
}

}  // namespace cargotwin::scenarios
