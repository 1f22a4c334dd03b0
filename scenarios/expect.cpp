#include "scenarios/expect.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace cargotwin::scenarios {

namespace {

constexpr double k_inf = std::numeric_limits<double>::infinity();

// a time or quantity as a person reads it: 63.2, 120, 0.125
std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f", v);
  std::string s = buf;
  while (!s.empty() && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  return s == "-0" ? "0" : s;
}

std::string at(double t) { return "t=" + num(t) + " s"; }

// "t=1, 5.2, 9.9 s" (the first few of a list of times)
std::string times(const std::vector<double>& ts, std::size_t most = 5) {
  if (ts.empty()) return "";
  std::string s = "t=";
  for (std::size_t i = 0; i < ts.size() && i < most; ++i) s += (i ? ", " : "") + num(ts[i]);
  if (ts.size() > most) s += ", ... (" + std::to_string(ts.size()) + " in all)";
  return s + " s";
}

std::string cell_text(int x, int y) { return "[" + std::to_string(x) + ", " + std::to_string(y) + "]"; }

std::string pid_text(const std::optional<int>& p) { return p ? std::to_string(*p) : std::string("empty"); }

std::string plural(std::size_t n, const std::string& word) {
  return std::to_string(n) + " " + word + (n == 1 ? "" : "s");
}

// the label of the messages a message expectation counts: "led_changed(on)" or "sonar_error"
std::string message_label(const MessageExpect& m) {
  return m.payload ? m.message + "(" + *m.payload + ")" : m.message;
}

std::string count_text(const MessageExpect& m) {
  if (m.count) return "exactly " + plural(static_cast<std::size_t>(*m.count), "time");
  if (m.min_count && m.max_count)
    return "between " + std::to_string(*m.min_count) + " and " + plural(static_cast<std::size_t>(*m.max_count), "time");
  if (m.min_count) return "at least " + plural(static_cast<std::size_t>(*m.min_count), "time");
  if (m.max_count) return "at most " + plural(static_cast<std::size_t>(*m.max_count), "time");
  return "at least once";
}

const RequestRecord* find_request(const RunRecord& run, const std::string& id) {
  for (const auto& r : run.requests)
    if (r.id == id) return &r;
  return nullptr;
}

// "loaded into SLOT1 at t=63.2 s", "rejected (overweight) at t=5 s", "pending (waiting for the container)"
std::string request_story(const RequestRecord& r) {
  std::string s = to_string(r.outcome);
  if (r.outcome == Outcome::loaded && !r.slot.empty()) s += " into " + r.slot;
  if (!r.reason.empty()) s += " (" + r.reason + ")";
  if (r.outcome != Outcome::loaded && !r.slot.empty()) s += ", slot " + r.slot;
  const double t = r.outcome == Outcome::rejected ? r.t_decided : r.t_done;
  if (r.outcome != Outcome::pending && t >= 0) s += " at " + at(t);
  return s;
}

ExpectationResult check_request(const RequestExpect& x, const RunRecord& run) {
  ExpectationResult res;
  const RequestRecord* r = find_request(run, x.request);
  if (!r) {
    res.detail = run.action_times.count(x.request)
                     ? "no request with id " + x.request + " was recorded although its action fired at " +
                           at(run.action_times.at(x.request))
                     : "request " + x.request + " was never sent: its action never fired";
    return res;
  }
  // when the request ended (decided for a rejection, done otherwise), -1 while pending
  const double t_end = r->outcome == Outcome::pending ? -1 : r->outcome == Outcome::rejected ? r->t_decided : r->t_done;
  // the earlier of the deadline (when given) and the time it ended otherwise
  auto fail_time = [&](double t) {
    if (x.by_s && (t < 0 || *x.by_s < t)) return *x.by_s;
    return t;
  };
  if (r->outcome != x.outcome) {
    res.t_fail = fail_time(t_end);
    // the story of what happened says all the rest
    res.detail = "expected " + std::string(to_string(x.outcome)) + ", but it ended " + request_story(*r);
    if (r->outcome == Outcome::pending) res.detail = "expected " + std::string(to_string(x.outcome)) + ", but it is still " + request_story(*r) + " at the end of the run";
    return res;
  }
  std::vector<std::string> wrong;
  if ((x.reason && r->reason != *x.reason) || (x.slot && r->slot != *x.slot)) res.t_fail = t_end;
  if (x.reason && r->reason != *x.reason)
    wrong.push_back("expected reason " + *x.reason + ", saw " + (r->reason.empty() ? std::string("none") : r->reason));
  if (x.slot && r->slot != *x.slot)
    wrong.push_back("expected slot " + *x.slot + ", saw " + (r->slot.empty() ? std::string("none") : r->slot));
  if (x.by_s) {
    // loaded and failed requests end when the move is done; a rejection ends when it is decided
    const bool rejected = x.outcome == Outcome::rejected;
    const double t = rejected ? r->t_decided : r->t_done;
    const std::string what = rejected ? "decided" : "done";
    if (t < 0 || t > *x.by_s) res.t_fail = res.t_fail < 0 ? *x.by_s : std::min(res.t_fail, *x.by_s);
    if (t < 0) wrong.push_back("expected it " + what + " by " + at(*x.by_s) + ", but it was never " + what);
    else if (t > *x.by_s) wrong.push_back("expected it " + what + " by " + at(*x.by_s) + ", but it was " + what + " at " + at(t));
  }
  res.passed = wrong.empty();
  if (res.passed) {
    res.detail = request_story(*r);
  } else {
    for (std::size_t i = 0; i < wrong.size(); ++i) res.detail += (i ? "; " : "") + wrong[i];
    res.detail += " (it ended " + request_story(*r) + ")";
  }
  return res;
}

ExpectationResult check_message(const MessageExpect& x, const RunRecord& run) {
  ExpectationResult res;
  // the window: between_s, and from the `after` action's time up to within_s later
  double lo = 0, hi = k_inf, t_action = 0;
  if (x.between_s) {
    lo = (*x.between_s)[0];
    hi = (*x.between_s)[1];
  }
  if (!x.after.empty()) {
    const auto it = run.action_times.find(x.after);
    if (it == run.action_times.end()) {
      res.detail = "action " + x.after + " never fired, so no " + message_label(x) + " can follow it";
      return res;
    }
    t_action = it->second;
    lo = std::max(lo, t_action);
    if (x.within_s) hi = std::min(hi, t_action + *x.within_s);
  }

  // the matching messages: in the window, and the rest (for the detail)
  std::vector<double> in, outside, other_payload;
  std::vector<std::string> other_payload_text;
  for (const auto& m : run.log) {
    if (m.id != x.message) continue;
    if (x.payload && payload_inside(m.payload) != *x.payload) {
      other_payload.push_back(m.t);
      other_payload_text.push_back(payload_inside(m.payload));
      continue;
    }
    (m.t >= lo && m.t <= hi ? in : outside).push_back(m.t);
  }
  const std::size_t n = in.size();
  if (x.count) res.passed = n == static_cast<std::size_t>(*x.count);
  else res.passed = (!x.min_count || n >= static_cast<std::size_t>(*x.min_count)) &&
                    (!x.max_count || n <= static_cast<std::size_t>(*x.max_count)) &&
                    (x.min_count || x.max_count || n >= 1);

  const std::string label = message_label(x);
  const bool windowed = x.between_s || !x.after.empty();
  if (res.passed) {
    if (n == 0) {
      res.detail = "no " + label + " logged" + (windowed ? " in the window" : std::string());
    } else if (!x.after.empty()) {
      res.detail = "first at " + at(in.front()) + ", " + num(in.front() - t_action) + " s after " + x.after +
                   " fired at " + at(t_action);
      if (x.count || x.min_count || x.max_count) res.detail += "; " + plural(n, "message") + " in the window";
    } else {
      res.detail = "logged " + plural(n, "time") + " (" + times(in) + ")";
    }
    return res;
  }

  // when it failed: the first message too many, or the end of the window for too few
  const std::optional<int> most = x.count ? x.count : x.max_count;
  if (most && n > static_cast<std::size_t>(*most)) res.t_fail = in[static_cast<std::size_t>(*most)];
  else if (std::isfinite(hi)) res.t_fail = hi;

  // what was expected, and what was seen
  std::string window;
  if (!x.after.empty()) {
    window = " after " + x.after + " (fired at " + at(t_action) + ")";
    if (x.within_s) window += " within " + num(*x.within_s) + " s";
  }
  if (x.between_s) window += " between t=" + num((*x.between_s)[0]) + " and " + num((*x.between_s)[1]) + " s";
  res.detail = "expected " + label + " " + count_text(x) + window + ", saw " + std::to_string(n);
  if (n) res.detail += " (" + times(in) + ")";
  if (!outside.empty()) {
    if (!x.after.empty() && n == 0) {
      // the first one after the action, and how late it was
      for (double t : outside)
        if (t >= t_action) {
          res.detail += "; the first after " + x.after + " came at " + at(t) + ", " + num(t - t_action) + " s after it";
          break;
        }
    }
    res.detail += "; outside the window: " + times(outside);
  }
  if (n == 0 && outside.empty() && other_payload.empty()) res.detail += "; " + x.message + " was never logged";
  if (!other_payload.empty()) {
    res.detail += "; with other payloads:";
    for (std::size_t i = 0; i < other_payload.size() && i < 5; ++i)
      res.detail += (i ? ", " : " ") + other_payload_text[i] + " at " + at(other_payload[i]);
    if (other_payload.size() > 5) res.detail += ", ...";
  }
  return res;
}

// "the end of f1" / "2 s after the start of f1"
std::string mark_text(const ActionMark& m) {
  const std::string edge = std::string(m.end ? "the end" : "the start") + " of " + m.action;
  return m.offset_s > 0 ? num(m.offset_s) + " s after " + edge : edge;
}

ExpectationResult check_halts(const HaltExpect& x, const RunRecord& run) {
  ExpectationResult res;
  const auto& samples = run.samples;
  // the windows to check: (opens at, its label, closes at, its label)
  struct Window {
    double t_open, t_close;
    std::string open, close;
  };
  std::vector<Window> windows;
  const bool by_mark = !x.after_action.empty();
  auto mark_fired = [&](const ActionMark& m) -> std::optional<double> {
    const auto it = run.action_times.find(m.action);
    if (it == run.action_times.end()) return std::nullopt;
    return m.time(it->second);
  };
  const std::string until_label = !x.until_action.empty() ? mark_text(x.until_action) : x.until.empty() ? "the end of the run" : x.until;
  // where a window that opens at t (log position i when a message opened it) closes
  auto close_of = [&](double t, std::size_t from) -> std::pair<double, std::string> {
    if (!x.until_action.empty()) {
      const auto tu = mark_fired(x.until_action);
      if (tu && *tu >= t) return {*tu, mark_text(x.until_action) + " at " + at(*tu)};
      return {k_inf, "the end of the run (" + mark_text(x.until_action) + (tu ? " came before" : " never came") + ")"};
    }
    if (!x.until.empty())
      for (std::size_t k = from; k < run.log.size(); ++k)
        if (run.log[k].id == x.until && run.log[k].t >= t) return {run.log[k].t, x.until + " at " + at(run.log[k].t)};
    return {k_inf, "the end of the run"};
  };
  if (by_mark) {
    const auto t = mark_fired(x.after_action);
    if (!t) {
      res.t_fail = run.sim_time_s;
      res.detail = "action " + x.after_action.action + " never fired, so there is no halt after " + mark_text(x.after_action) + " to check";
      return res;
    }
    auto [tc, cl] = close_of(*t, 0);
    windows.push_back({*t, tc, mark_text(x.after_action) + " at " + at(*t), cl});
  } else {
    for (std::size_t i = 0; i < run.log.size(); ++i) {
      if (run.log[i].id != x.after) continue;
      auto [tc, cl] = close_of(run.log[i].t, i + 1);
      windows.push_back({run.log[i].t, tc, x.after + " at " + at(run.log[i].t), cl});
    }
  }
  std::vector<double> occurrences;
  double worst_latency = 0;
  for (const auto& w : windows) {
    const double t_m = w.t_open, t_until = w.t_close;
    occurrences.push_back(t_m);
    const double deadline = t_m + x.within_s;
    const std::string& occ = w.open;

    // the first still sample within the deadline
    std::size_t halt = samples.size();
    for (std::size_t k = 0; k < samples.size(); ++k) {
      if (samples[k].t < t_m) continue;
      if (samples[k].t > deadline) break;
      if (std::fabs(samples[k].v_mps) < halt_speed_mps) {
        halt = k;
        break;
      }
    }
    if (halt == samples.size()) {
      if (t_until <= deadline) continue;  // M2 came before the robot had to be still
      res.t_fail = deadline;
      // the speed at the deadline (the last sample up to it)
      const TraceSample* last = nullptr;
      for (const auto& s : samples)
        if (s.t >= t_m && s.t <= deadline) last = &s;
      res.detail = last ? "after " + occ + " the robot was still moving at " + at(last->t) + " (|v| = " +
                              num(std::fabs(last->v_mps)) + " m/s), " + num(x.within_s) + " s allowed"
                        : "after " + occ + " there is no speed sample within " + num(x.within_s) +
                              " s (the run ended at " + at(run.sim_time_s) + ")";
      return res;
    }
    const double t_halt = samples[halt].t;
    if (t_halt >= t_until) continue;
    // it must be at rest from some time within the deadline until M2: a pause that comes before the
    // deadline and ends in more driving (a turn's end, a stop between two moves) is not the halt
    std::size_t first_move = samples.size(), last_move = samples.size();
    for (std::size_t k = halt; k < samples.size() && samples[k].t < t_until; ++k)
      if (std::fabs(samples[k].v_mps) >= halt_speed_mps) {
        if (first_move == samples.size()) first_move = k;
        last_move = k;
      }
    if (first_move == samples.size()) {
      worst_latency = std::max(worst_latency, t_halt - t_m);
      continue;
    }
    const std::size_t settled = last_move + 1;
    if (settled < samples.size() && samples[settled].t <= deadline && samples[settled].t < t_until) {
      worst_latency = std::max(worst_latency, samples[settled].t - t_m);
      continue;
    }
    // the first motion after the first halt, or, when the robot moved again after the deadline,
    // that motion is what broke it
    std::size_t broke = first_move;
    for (std::size_t k = first_move; k <= last_move; ++k)
      if (samples[k].t > deadline && std::fabs(samples[k].v_mps) >= halt_speed_mps) {
        broke = k;
        break;
      }
    res.t_fail = samples[broke].t;
    res.detail = "after " + occ + " the robot halted at " + at(t_halt) + " but moved again at " + at(samples[broke].t) + " (|v| = " +
                 num(std::fabs(samples[broke].v_mps)) + " m/s) before " + w.close;
    return res;
  }
  res.passed = true;
  if (occurrences.empty()) {
    res.detail = x.after + " was never logged: nothing to check";
  } else if (by_mark) {
    res.detail = "halted within " + num(worst_latency) + " s of " + windows[0].open + " and stayed still until " + windows[0].close;
  } else {
    res.detail = "halted within " + num(worst_latency) + " s of each of " + plural(occurrences.size(), x.after) + " (" +
                 times(occurrences) + ") and stayed still until " + (x.until.empty() && x.until_action.empty() ? std::string("the end of the run") : until_label);
  }
  return res;
}

ExpectationResult check_final(const FinalExpect& x, const RunRecord& run) {
  ExpectationResult res;
  const auto& f = run.final;
  std::vector<std::string> wrong, right;
  for (const auto& [name, pid] : x.slots) {
    const auto it = f.slots.find(name);
    if (it == f.slots.end()) {
      wrong.push_back(name + ": expected " + pid_text(pid) + ", but the run reports no such slot");
      continue;
    }
    if (it->second != pid) wrong.push_back(name + ": expected " + pid_text(pid) + ", saw " + pid_text(it->second));
    else right.push_back(name + "=" + pid_text(pid));
  }
  if (x.load_kg) {
    if (std::fabs(f.load_kg - *x.load_kg) > load_tolerance_kg)
      wrong.push_back("load: expected " + num(*x.load_kg) + " kg, saw " + num(f.load_kg) + " kg");
    else right.push_back("load " + num(f.load_kg) + " kg");
  }
  if (x.led) {
    const std::string want = *x.led ? "on" : "off", saw = f.led ? "on" : "off";
    if (want != saw) wrong.push_back("led: expected " + want + ", saw " + saw);
    else right.push_back("led " + saw);
  }
  if (x.robot_cell) {
    const std::string want = cell_text(x.robot_cell->x, x.robot_cell->y), saw = cell_text(f.cell_x, f.cell_y);
    if (want != saw) wrong.push_back("robot: expected at " + want + ", saw at " + saw);
    else right.push_back("robot at " + saw);
  }
  // where the containers are: in the IOPort, on the robot
  auto place = [&](const char* where, const std::optional<std::optional<int>>& want, const std::optional<int>& saw) {
    if (!want) return;
    if (*want != saw) wrong.push_back(std::string(where) + ": expected " + pid_text(*want) + ", saw " + pid_text(saw));
    else right.push_back(std::string(where) + " " + pid_text(saw));
  };
  place("ioport", x.ioport, f.ioport);
  place("carrying", x.carrying, f.carrying);
  res.passed = wrong.empty();
  const auto& parts = res.passed ? right : wrong;
  for (std::size_t i = 0; i < parts.size(); ++i) res.detail += (i ? "; " : "") + parts[i];
  return res;
}

}  // namespace

std::string payload_inside(const std::string& logged) {
  const auto open = logged.find('(');
  if (open == std::string::npos || logged.empty() || logged.back() != ')') return logged;
  return logged.substr(open + 1, logged.size() - open - 2);
}

std::string describe(const ExpectDef& e) {
  switch (e.kind) {
    case ExpectKind::request: {
      const auto& r = e.request;
      std::string s = "request " + r.request + " ends " + to_string(r.outcome);
      if (r.reason) s += " (" + *r.reason + ")";
      if (r.slot) s += (r.outcome == Outcome::loaded ? " in " : ", slot ") + *r.slot;
      if (r.by_s) s += " by " + at(*r.by_s);
      return s;
    }
    case ExpectKind::message: {
      const auto& m = e.message;
      std::string s = "message " + message_label(m);
      if (!m.after.empty()) {
        s += m.within_s ? " within " + num(*m.within_s) + " s after " + m.after : " after " + m.after;
        if (m.count || m.min_count || m.max_count) s += ", " + count_text(m);
      } else {
        s += " logged " + count_text(m);
      }
      if (m.between_s) s += " between t=" + num((*m.between_s)[0]) + " and " + num((*m.between_s)[1]) + " s";
      return s;
    }
    case ExpectKind::robot_halts: {
      const auto& h = e.halts;
      const std::string until = !h.until_action.empty() ? mark_text(h.until_action)
                                : h.until.empty()       ? std::string("the end of the run")
                                                        : "the next " + h.until;
      if (!h.after_action.empty()) return "robot halts within " + num(h.within_s) + " s after " + mark_text(h.after_action) + " until " + until;
      return "robot halts within " + num(h.within_s) + " s after each " + h.after + " until " + until;
    }
    case ExpectKind::final_state: {
      const auto& f = e.final;
      std::string s = "final:";
      for (const auto& [name, pid] : f.slots) s += " " + name + "=" + (pid ? std::to_string(*pid) : std::string("null")) + ",";
      if (f.load_kg) s += " load " + num(*f.load_kg) + " kg,";
      if (f.led) s += std::string(" led ") + (*f.led ? "on" : "off") + ",";
      if (f.robot_cell) s += " robot at " + cell_text(f.robot_cell->x, f.robot_cell->y) + ",";
      if (f.ioport) s += " ioport=" + (*f.ioport ? std::to_string(**f.ioport) : std::string("null")) + ",";
      if (f.carrying) s += " carrying=" + (*f.carrying ? std::to_string(**f.carrying) : std::string("null")) + ",";
      if (s.back() == ',') s.pop_back();
      return s;
    }
  }
  return "";
}

ExpectationResult evaluate(const ExpectDef& e, const RunRecord& run) {
  ExpectationResult r;
  switch (e.kind) {
    case ExpectKind::request: r = check_request(e.request, run); break;
    case ExpectKind::message: r = check_message(e.message, run); break;
    case ExpectKind::robot_halts: r = check_halts(e.halts, run); break;
    case ExpectKind::final_state: r = check_final(e.final, run); break;
  }
  r.index = e.index;
  r.text = describe(e);
  return r;
}

std::vector<ExpectationResult> evaluate_all(const std::vector<ExpectDef>& expect, const RunRecord& run) {
  std::vector<ExpectationResult> out;
  out.reserve(expect.size());
  for (const auto& e : expect) out.push_back(evaluate(e, run));
  return out;
}

}  // namespace cargotwin::scenarios
