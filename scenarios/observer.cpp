#include "scenarios/observer.hpp"

#include <charconv>
#include <cmath>

#include "sim/term.hpp"

namespace cargotwin::scenarios {

namespace {

int int_of(const std::string& s) {
  int v = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() ? v : 0;
}

bool is_env_motion(const std::string& actor) { return actor == "basicrobot" || actor == "gripper"; }

}  // namespace

const char* to_string(FailCause c) {
  switch (c) {
    case FailCause::path_blocked_to_ioport: return "path_blocked_to_ioport";
    case FailCause::path_blocked_to_slot: return "path_blocked_to_slot";
    case FailCause::turn_failed_at_ioport: return "turn_failed_at_ioport";
    case FailCause::turn_failed_at_slot: return "turn_failed_at_slot";
    case FailCause::no_container_at_ioport: return "no_container_at_ioport";
    case FailCause::release_failed: return "release_failed";
    case FailCause::robot_loaded: return "robot_loaded";
    case FailCause::not_stored: return "not_stored";
  }
  return "not_stored";
}

Observer::Observer(const hold::LayoutDef& layout, const hold::HoldWorld& world, std::function<double(int)> weight_of)
    : L_(layout), hw_(world), weight_of_(std::move(weight_of)) {}

Observer::Req* Observer::oldest_unanswered(const std::string& requester) {
  for (auto& r : reqs_)
    if (!r.answered && r.requester == requester) return &r;
  return nullptr;
}

void Observer::fail(Req& r, double t) {
  r.outcome = Outcome::failed;
  r.t_done = t;
  if (r.failure) {
    r.reason = *r.failure;
    return;
  }
  // nothing went wrong where the twin could see it: the robot busy with another container, or not
  int held = 0;
  for (const auto& k : hw_.containers())
    if (k.present && hw_.place(k).where == hold::ContainerPlace::robot) held = k.pid;
  r.reason = to_string(held != 0 && held != r.pid ? FailCause::robot_loaded : FailCause::not_stored);
}

void Observer::on_message(const sim::Message& m) {
  using sim::MsgType;
  if (m.type == MsgType::request && m.id == "load_product") {
    Req r;
    r.seq = m.seq;
    r.pid = std::max(0, int_of(sim::first_arg(m.payload)));
    r.requester = m.from;
    r.t_request = m.t;
    reqs_.push_back(std::move(r));
    return;
  }
  if (m.type == MsgType::request && m.id == "getProduct") {
    const int pid = int_of(sim::first_arg(m.payload));
    for (auto& r : reqs_)
      if (!r.answered && r.waiting == Waiting::queued && r.pid == pid) {
        r.waiting = Waiting::product_lookup;
        break;
      }
    return;
  }
  if (m.type == MsgType::reply && (m.id == "loadedProduct" || m.id == "loadRefused")) {
    Req* r = oldest_unanswered(m.to);
    if (!r) {
      violations_.push_back({m.t, "reply_unasked: " + m.id + " to " + m.to + ", who has no load_product waiting for an answer"});
      return;
    }
    r->answered = true;
    r->t_decided = m.t;
    if (m.id == "loadRefused") {
      r->outcome = Outcome::rejected;
      r->reason = sim::first_arg(m.payload);
      r->t_done = m.t;
      return;
    }
    r->slot = sim::first_arg(m.payload);
    r->waiting = Waiting::waiting_container;
    const hold::SlotDef* def = nullptr;
    for (const auto& s : L_.slots)
      if (s.name == r->slot) def = &s;
    if (!def) violations_.push_back({m.t, "unknown_slot: " + r->slot + " was assigned, the hold has no such slot"});
    else if (def->permanently_full) violations_.push_back({m.t, "slot5_assigned: " + r->slot + " (permanently full) was assigned"});
    for (const auto& o : reqs_)
      if (&o != r && o.outcome == Outcome::pending && o.answered && o.slot == r->slot)
        violations_.push_back({m.t, "slot_reserved_twice: " + r->slot});
    return;
  }
  if (m.type == MsgType::event && m.id == "alarm") stopped_ = true;
  if (m.type == MsgType::event && m.id == "resume") stopped_ = false;
  if (m.type == MsgType::request && m.to == "basicrobot") {
    last_command_ = m.payload;
    move_target_.reset();
    if (m.id == "moverobot") {
      const auto t = sim::parse_term(m.payload);
      if (t && t->args.size() == 2) move_target_ = robot::GridCell{int_of(t->args[0]), int_of(t->args[1])};
      for (auto& r : reqs_)
        if (r.outcome == Outcome::pending && r.answered) r.waiting = Waiting::moving;
    }
    return;
  }
  if (m.type == MsgType::reply && is_env_motion(m.from)) {
    if (m.from == "basicrobot") last_command_.clear();
    std::optional<FailCause> cause;
    if (m.id == "moverobotfailed") {
      // the way HOME failing is not what the request failed of
      if (move_target_ && *move_target_ == L_.home) return;
      cause = move_target_ && *move_target_ == L_.ioport_pickup ? FailCause::path_blocked_to_ioport : FailCause::path_blocked_to_slot;
    } else if (m.id == "setdirectionfailed") {
      const auto tr = hw_.robot().truth();
      const bool at_pickup = static_cast<int>(std::floor(tr.x_m / L_.cell_m)) == L_.ioport_pickup.x &&
                             static_cast<int>(std::floor(tr.y_m / L_.cell_m)) == L_.ioport_pickup.y;
      cause = at_pickup ? FailCause::turn_failed_at_ioport : FailCause::turn_failed_at_slot;
    } else if (m.id == "takefailed") {
      cause = FailCause::no_container_at_ioport;
    } else if (m.id == "releasefailed") {
      cause = FailCause::release_failed;
    }
    // a failure while stopped is the alarm's doing: the system goes on after the resume
    if (!cause || stopped_) return;
    const std::string text = std::string(to_string(*cause)) + (hw_.carrying() ? "_carrying" : "");
    for (auto& r : reqs_)
      if (r.outcome == Outcome::pending && r.answered) r.failure = text;
    return;
  }
  if (m.type == MsgType::event && m.id == "slot_changed") {
    const auto t = sim::parse_term(m.payload);
    if (!t || t->args.size() != 2) return;
    const std::string& slot = t->args[0];
    // "full" is the layout's word, not a system's: like any other word it claims nothing
    const auto st = sim::slot_status_from(t->args[1]);
    if (st && *st != sim::SlotStatus::full) claims_[slot] = *st;
    else claims_.erase(slot);
    for (const auto& s : L_.slots)
      if (s.name == slot && s.permanently_full) violations_.push_back({m.t, "slot5_assigned: " + slot + " (permanently full) changed: " + m.payload});
    if (st == sim::SlotStatus::free)
      for (auto& r : reqs_)
        if (r.outcome == Outcome::pending && r.answered && r.slot == slot) fail(r, m.t);
  }
}

void Observer::on_tick(double t) {
  for (auto& r : reqs_) {
    if (r.outcome != Outcome::pending || !r.answered) continue;
    for (const auto& k : hw_.containers()) {
      if (!k.present || k.pid != r.pid) continue;
      const auto pl = hw_.place(k);
      if (pl.where == hold::ContainerPlace::in_slot && pl.slot_name == r.slot) {
        r.outcome = Outcome::loaded;
        r.t_done = t;
        break;
      }
    }
  }
}

std::vector<RequestRecord> Observer::records(const std::map<std::uint64_t, std::string>& ids) const {
  std::vector<RequestRecord> out;
  for (const auto& r : reqs_) {
    RequestRecord q;
    auto it = ids.find(r.seq);
    q.id = it != ids.end() ? it->second : "seq" + std::to_string(r.seq);
    q.seq = r.seq;
    q.pid = r.pid;
    q.outcome = r.outcome;
    q.reason = r.outcome == Outcome::pending ? to_string(r.waiting) : r.reason;
    q.slot = r.slot;
    q.t_request = r.t_request;
    q.t_decided = r.t_decided;
    q.t_done = r.t_done;
    out.push_back(q);
  }
  return out;
}

bool Observer::all_ended() const {
  for (const auto& r : reqs_)
    if (r.outcome == Outcome::pending) return false;
  return true;
}

int Observer::pid_to_deliver() const {
  for (const auto& r : reqs_)
    if (r.outcome == Outcome::pending && r.answered) return r.pid;
  for (const auto& r : reqs_)
    if (r.outcome == Outcome::pending) return r.pid;
  return 0;
}

std::optional<int> Observer::reserved_pid(const std::string& slot) const {
  for (const auto& r : reqs_)
    if (r.outcome == Outcome::pending && r.answered && r.slot == slot) return r.pid;
  return std::nullopt;
}

std::vector<sim::HudSlot> Observer::slots() const {
  std::vector<sim::HudSlot> out;
  for (const auto& s : L_.slots) {
    if (s.permanently_full) continue;
    using sim::SlotStatus;
    sim::HudSlot h{s.name, SlotStatus::free, 0, 0};
    for (const auto& k : hw_.containers()) {
      if (!k.present) continue;
      const auto pl = hw_.place(k);
      if (pl.where == hold::ContainerPlace::in_slot && pl.slot_name == s.name) h = {s.name, SlotStatus::occupied, k.pid, k.mass_kg};
    }
    if (h.status == SlotStatus::free) {
      if (const auto pid = reserved_pid(s.name)) h = {s.name, SlotStatus::reserved, *pid, weight_of_ ? weight_of_(*pid) : 0};
      else if (auto it = claims_.find(s.name); it != claims_.end() && (it->second == SlotStatus::reserved || it->second == SlotStatus::occupied))
        h.status = SlotStatus::reserved;
    }
    out.push_back(h);
  }
  for (const auto& s : L_.slots)
    if (s.permanently_full) out.push_back({s.name, sim::SlotStatus::full, 0, 0});
  return out;
}

double Observer::load_kg() const {
  double kg = 0;
  for (const auto& k : hw_.containers())
    if (k.present && hw_.place(k).where == hold::ContainerPlace::in_slot) kg += k.mass_kg;
  return kg;
}

std::string Observer::robot_task() const {
  std::string s;
  for (const auto& k : hw_.containers())
    if (k.present && hw_.place(k).where == hold::ContainerPlace::robot) s = "carrying PID " + std::to_string(k.pid) + ", ";
  s += last_command_.empty() ? "idle" : last_command_;
  return stopped_ ? "stopped: " + s : s;
}

}  // namespace cargotwin::scenarios
