#include "scenarios/timeline.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace cargotwin::scenarios {

TickClock::TickClock(double physics_hz, double controller_hz, double duration_s)
    : dt(1.0 / physics_hz),
      per_tick(static_cast<std::uint64_t>(std::max(1, static_cast<int>(std::lround(physics_hz / controller_hz))))),
      total_steps(static_cast<std::uint64_t>(std::ceil(duration_s / dt - 1e-9))) {}

Timeline::Timeline(const std::vector<ActionDef>& actions) : scenario_actions_(actions.size()) {
  for (const auto& a : actions) pend_.push_back({&a});
}

void Timeline::inject(ActionDef a, double now) {
  a.at_s = now;
  a.on.clear();
  live_.push_back(std::move(a));
  pend_.push_back({&live_.back()});
}

void Timeline::end_at(double t, std::function<void()> undo) { ends_.push_back({t, std::move(undo)}); }

std::vector<const ActionDef*> Timeline::tick(double t, const std::vector<sim::Message>& log, const std::vector<WorldEvent>& world) {
  // timed ends first: a fault that ends at this tick is gone before the actions of this tick fire
  for (std::size_t i = 0; i < ends_.size();) {
    if (ends_[i].t <= t + 1e-9) {
      auto f = ends_[i].f;
      ends_.erase(ends_.begin() + static_cast<std::ptrdiff_t>(i));
      f();
    } else {
      ++i;
    }
  }
  last_tick_t_ = t;
  for (; log_seen_ < log.size(); ++log_seen_) {
    const auto& m = log[log_seen_];
    for (auto& p : pend_)
      if (!p.fired && p.a->by_message() && p.due < 0 && p.a->on == m.id && ++p.seen == p.a->nth) p.due = m.t + p.a->delay_s;
  }
  for (const auto& e : world) {
    world_seen_.push_back(e);
    for (auto& p : pend_)
      if (!p.fired && p.a->by_message() && p.due < 0 && p.a->on == e.id && ++p.seen == p.a->nth) p.due = e.t + p.a->delay_s;
  }
  std::vector<const ActionDef*> due_now;
  for (auto& p : pend_) {
    const double due = p.a->at_s ? *p.a->at_s : p.due;
    if (!p.fired && due >= 0 && due <= t + 1e-9) {
      p.fired = true;
      due_now.push_back(p.a);
    }
  }
  return due_now;
}

bool Timeline::spent() const {
  return ends_.empty() && std::all_of(pend_.begin(), pend_.end(), [](const Pending& p) { return p.fired; });
}

bool Timeline::waits_only_on_messages() const {
  return ends_.empty() &&
         std::all_of(pend_.begin(), pend_.end(), [](const Pending& p) { return p.fired || (p.a->by_message() && !p.a->at_s && p.due < 0); });
}

Timeline::Rebase Timeline::plan_rebase(const std::vector<ActionDef>& variant, const std::vector<std::size_t>& differ,
                                       const std::vector<sim::Message>& log) const {
  Rebase r;
  r.differ = differ;
  for (const std::size_t i : differ) {
    if (pend_[i].fired)
      throw std::invalid_argument("timeline action " + std::to_string(i) + " differs and has fired already (at or before t=" +
                                  std::to_string(last_tick_t_) + ")");
    const ActionDef& a = variant[i];
    Rebase::Fresh p;
    if (a.by_message())
      for (std::size_t k = 0; k < log_seen_; ++k)
        if (p.due < 0 && a.on == log[k].id && ++p.seen == a.nth) p.due = log[k].t + a.delay_s;
    if (a.by_message())
      for (const auto& e : world_seen_)
        if (p.due < 0 && a.on == e.id && ++p.seen == a.nth) p.due = e.t + a.delay_s;
    const double due = a.at_s ? *a.at_s : p.due;
    if (due >= 0 && due <= last_tick_t_ + 1e-9)
      throw std::invalid_argument("the variant's timeline action " + std::to_string(i) + " would have fired at t=" + std::to_string(due) +
                                  ", before this run's t=" + std::to_string(last_tick_t_));
    r.fresh.push_back(p);
  }
  return r;
}

void Timeline::apply_rebase(const std::vector<ActionDef>& actions, const Rebase& plan) {
  if (actions.size() != scenario_actions_) throw std::logic_error("Timeline::apply_rebase: the variant has another number of actions");
  for (std::size_t i = 0; i < actions.size(); ++i) pend_[i].a = &actions[i];
  for (std::size_t k = 0; k < plan.differ.size(); ++k) {
    Pending& p = pend_[plan.differ[k]];
    p.a = &actions[plan.differ[k]];
    p.fired = false;
    p.due = plan.fresh[k].due;
    p.seen = plan.fresh[k].seen;
  }
}

BlindUses blind_uses(const ScenarioDef& sc, const std::vector<std::string>& visible) {
  auto seen = [&](const std::string& id) {
    return std::find(visible.begin(), visible.end(), id) != visible.end() ||
           std::find(world_event_ids().begin(), world_event_ids().end(), id) != world_event_ids().end();
  };
  BlindUses b;
  for (const auto& a : sc.timeline)
    if (a.by_message() && !seen(a.on))
      b.triggers.push_back("/timeline/" + std::to_string(a.index) + (a.id.empty() ? "" : " (" + a.id + ")") + " is triggered by \"" + a.on +
                           "\", a message the system keeps to itself: it never crosses the wire, so the action would never fire");
  for (const auto& e : sc.expect) {
    std::vector<std::string> ids;
    if (e.kind == ExpectKind::message) ids = {e.message.message};
    if (e.kind == ExpectKind::robot_halts) ids = {e.halts.after, e.halts.until};
    for (const auto& id : ids)
      if (!id.empty() && !seen(id))
        b.expectations.push_back("/expect/" + std::to_string(e.index) + " refers to \"" + id +
                                 "\", a message the system keeps to itself: it never crosses the wire, so this expectation is judged without it");
  }
  return b;
}

}  // namespace cargotwin::scenarios
