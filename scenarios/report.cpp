#include "scenarios/report.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string_view>

#include "hold/hold_world.hpp"
#include "scenarios/monitor.hpp"
#include "scenarios/runner.hpp"
#include "scenarios/sha256.hpp"

namespace cargotwin::scenarios {

namespace fs = std::filesystem;
using nlohmann::ordered_json;

namespace {

constexpr double pi = std::numbers::pi;

std::string hex64(std::uint64_t v) {
  char b[17];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(v));
  return b;
}

std::uint64_t fnv(std::uint64_t h, const std::string& s) {
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

}  // namespace

FinalState final_state(const hold::HoldWorld& hw, bool led_on) {
  FinalState fin;
  const auto& layout = hw.layout();
  for (const auto& s : layout.slots)
    if (!s.permanently_full) fin.slots[s.name] = std::nullopt;
  for (const auto& k : hw.containers()) {
    const auto pl = hw.place(k);
    if (k.present && pl.where == hold::ContainerPlace::in_slot) {
      fin.slots[pl.slot_name] = k.pid;
      fin.load_kg += k.mass_kg;
    }
  }
  fin.led = led_on;
  if (const int i = hw.container_at_ioport(); i >= 0) fin.ioport = hw.containers()[static_cast<std::size_t>(i)].pid;
  for (const auto& k : hw.containers())
    if (k.present && hw.place(k).where == hold::ContainerPlace::robot) fin.carrying = k.pid;
  const auto tr = hw.robot().truth();
  fin.x_m = tr.x_m;
  fin.y_m = tr.y_m;
  fin.yaw_deg = tr.yaw_rad * 180.0 / pi;
  fin.cell_x = cell_of(tr.x_m, layout.cell_m);
  fin.cell_y = cell_of(tr.y_m, layout.cell_m);
  const double yaw = std::remainder(tr.yaw_rad, 2 * pi);
  fin.heading = std::abs(yaw) < pi / 4 ? "right" : std::abs(yaw) > 3 * pi / 4 ? "left" : yaw > 0 ? "down" : "up";
  return fin;
}

std::string state_hash(const hold::HoldWorld& hw, const FinalState& fin, std::size_t messages) {
  // every body's exact state, and the logical hold
  std::uint64_t h = hw.world().state_hash();
  std::string logical;
  for (const auto& [k, v] : fin.slots) logical += k + "=" + (v ? std::to_string(*v) : "-") + ";";
  logical += "led=" + std::to_string(fin.led) + ";msgs=" + std::to_string(messages);
  return hex64(fnv(h, logical));
}

std::string event_line(const sim::Message& m) {
  ordered_json j;
  j["t"] = m.t;
  j["seq"] = m.seq;
  j["type"] = std::string(sim::to_string(m.type));
  j["id"] = m.id;
  j["from"] = m.from;
  j["to"] = m.to;
  j["payload"] = m.payload;
  j["qak"] = m.qak();
  // a payload from a socket may hold bytes that are not UTF-8: written as U+FFFD, never thrown
  return j.dump(-1, ' ', false, ordered_json::error_handler_t::replace) + "\n";
}

namespace {

constexpr const char* k_trace_header = "t,x_m,y_m,yaw_deg,v_mps,omega_dps,wheel_left_rad_s,wheel_right_rad_s,carrying,sonar_cm,led\n";

void append_trace_row(std::string& out, const TraceSample& s) {
  char buf[256];
  std::snprintf(buf, sizeof buf, "%.4f,%.5f,%.5f,%.3f,%.5f,%.3f,%.4f,%.4f,%d,%.2f,%d\n", s.t, s.x_m, s.y_m, s.yaw_deg, s.v_mps,
                s.omega_dps, s.wheel_left_rad_s, s.wheel_right_rad_s, s.carrying ? 1 : 0, s.sonar_cm, s.led ? 1 : 0);
  out += buf;
}

// whether rec's log and trace start with the past's entries: a fork's child shares them by
// construction; the last one's text is compared, against a past handed to another run by mistake
bool log_starts_with(const RunRecord& rec, const OutputsPast& p) {
  return p.log_n > 0 && p.log_n <= rec.log.size() && rec.outer_log.empty() && p.events.ends_with(event_line(rec.log[p.log_n - 1]));
}

bool trace_starts_with(const RunRecord& rec, const OutputsPast& p) {
  if (p.trace_n == 0 || p.trace_n > rec.trace.size()) return false;
  std::string last;
  append_trace_row(last, rec.trace[p.trace_n - 1]);
  return p.trace.ends_with(last);
}

// events.jsonl from log entry `first` on (the outer log's entries go before the first bus message
// after them; a past is used only without an outer log)
std::string events_from(const RunRecord& rec, std::size_t first) {
  std::string out;
  out.reserve((rec.log.size() - first) * 256);  // a line is ~220 bytes: no regrowing
  std::size_t k = 0;
  for (std::size_t i = first; i < rec.log.size(); ++i) {
    const auto& m = rec.log[i];
    for (; k < rec.outer_log.size() && rec.outer_log[k].first < m.t; ++k) out += rec.outer_log[k].second + '\n';
    out += event_line(m);
  }
  for (; k < rec.outer_log.size(); ++k) out += rec.outer_log[k].second + '\n';
  return out;
}

std::string trace_from(const RunRecord& rec, std::size_t first) {
  std::string out;
  out.reserve((rec.trace.size() - first) * 80);
  for (std::size_t i = first; i < rec.trace.size(); ++i) append_trace_row(out, rec.trace[i]);
  return out;
}

// the file as parts written one after the other (a forked child's past is not copied into one
// string first: ~1 MB per child)
void write_parts_atomic(const std::string& path, std::initializer_list<std::string_view> parts) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw std::runtime_error("cannot write " + tmp);
    for (const std::string_view p : parts) f.write(p.data(), static_cast<std::streamsize>(p.size()));
    f.flush();
    if (!f) throw std::runtime_error("cannot write " + tmp);
  }
  fs::rename(tmp, path);
}

// a file's text in two parts: the shared past's (when the record starts with it) and the rest
struct Parts {
  std::string_view past;
  std::string rest;
};
Parts events_parts(const RunRecord& rec, const OutputsPast* past) {
  if (past && log_starts_with(rec, *past)) return {past->events, events_from(rec, past->log_n)};
  return {{}, events_from(rec, 0)};
}
Parts trace_parts(const RunRecord& rec, const OutputsPast* past) {
  if (past && trace_starts_with(rec, *past)) return {past->trace, trace_from(rec, past->trace_n)};
  return {{}, trace_from(rec, 0)};
}

}  // namespace

void OutputsPast::extend(const std::vector<sim::Message>& log, const std::vector<TraceSample>& samples) {
  if (log.size() < log_n || samples.size() < trace_n) return;  // not this run's growing log
  for (std::size_t i = log_n; i < log.size(); ++i) events += event_line(as_recorded(log[i]));
  log_n = log.size();
  for (std::size_t i = trace_n; i < samples.size(); ++i) append_trace_row(trace, samples[i]);
  trace_n = samples.size();
}

std::string events_jsonl(const RunRecord& rec, const OutputsPast* past) {
  const Parts p = events_parts(rec, past);
  return std::string(p.past) + p.rest;
}

std::string trace_csv(const ScenarioDef&, const RunRecord& rec, const OutputsPast* past) {
  const Parts p = trace_parts(rec, past);
  return k_trace_header + std::string(p.past) + p.rest;
}

std::string report_json(const ScenarioDef& sc, const RunResult& r) {
  const auto& rec = r.record;
  ordered_json j;
  j["scenario"] = sc.name;
  j["file"] = sc.file;
  j["seed"] = r.seed;
  j["passed"] = r.passed;
  j["end_reason"] = to_string(rec.end_reason);
  j["sim_time_s"] = rec.sim_time_s;
  j["wall_time_s"] = std::round(r.wall_time_s * 1000) / 1000;
  j["steps"] = r.steps;
  if (!r.failure.empty()) j["failure"] = r.failure;
  if (r.interrupted) j["interrupted"] = true;
  j["expectations"] = ordered_json::array();
  for (const auto& e : r.expectations)
    j["expectations"].push_back({{"index", e.index}, {"passed", e.passed}, {"text", e.text}, {"detail", e.detail}});
  j["requests"] = ordered_json::array();
  for (const auto& q : rec.requests) {
    ordered_json o;
    o["id"] = q.id;
    o["pid"] = q.pid;
    o["outcome"] = to_string(q.outcome);
    o["reason"] = q.reason.empty() ? ordered_json(nullptr) : ordered_json(q.reason);
    o["slot"] = q.slot.empty() ? ordered_json(nullptr) : ordered_json(q.slot);
    o["t_request"] = q.t_request;
    o["t_decided"] = q.t_decided < 0 ? ordered_json(nullptr) : ordered_json(q.t_decided);
    o["t_done"] = q.t_done < 0 ? ordered_json(nullptr) : ordered_json(q.t_done);
    j["requests"].push_back(o);
  }
  ordered_json fin;
  ordered_json slots = ordered_json::object();
  for (const auto& [k, v] : rec.final.slots) slots[k] = v ? ordered_json(*v) : ordered_json(nullptr);
  fin["slots"] = slots;
  fin["load_kg"] = rec.final.load_kg;
  fin["led"] = rec.final.led ? "on" : "off";
  fin["ioport"] = rec.final.ioport ? ordered_json(*rec.final.ioport) : ordered_json(nullptr);
  fin["carrying"] = rec.final.carrying ? ordered_json(*rec.final.carrying) : ordered_json(nullptr);
  fin["robot"] = {{"cell", {rec.final.cell_x, rec.final.cell_y}},
                  {"heading", rec.final.heading},
                  {"x_m", std::round(rec.final.x_m * 1e4) / 1e4},
                  {"y_m", std::round(rec.final.y_m * 1e4) / 1e4},
                  {"yaw_deg", std::round(rec.final.yaw_deg * 100) / 100}};
  j["final"] = fin;
  j["invariant_violations"] = ordered_json::array();
  for (const auto& v : rec.violations) j["invariant_violations"].push_back({{"t", v.t}, {"what", v.what}});
  j["incidents"] = ordered_json::array();
  for (const auto& v : rec.incidents) j["incidents"].push_back({{"t", v.t}, {"what", v.what}});
  j["warnings"] = r.warnings;
  for (const auto& [key, v] : r.extra.items()) j[key] = v;
  j["state_hash"] = r.state_hash;
  if (!r.media.empty()) {
    j["media"] = r.media;
    // where to look first when it failed: the frames before the first failure
    std::vector<std::string> ev;
    for (const auto& m : r.media)
      if (m.rfind("evidence/", 0) == 0) ev.push_back(m);
    j["evidence"] = ev;
  }
  // the manifest: what produced this run
  j["manifest"] = {{"version", "0.1.0"}, {"scenario_sha256", sha256_hex(sc.source_text)}, {"physics_hz", sc.config.physics_hz}};
  return j.dump(2) + "\n";
}

std::string xml_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      case '\'': o += "&apos;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string junit_xml(const ScenarioDef& sc, const RunResult& r) {
  int failures = 0;
  std::ostringstream cases;
  for (const auto& e : r.expectations) {
    cases << "    <testcase classname=\"" << xml_escape(sc.name) << "\" name=\"" << e.index << ": " << xml_escape(e.text) << "\" time=\"0\">";
    if (!e.passed) {
      ++failures;
      cases << "<failure message=\"" << xml_escape(e.detail) << "\"/>";
    }
    cases << "</testcase>\n";
  }
  // the invariants and the run itself, as one more case
  std::string run_problem = r.failure;
  if (r.interrupted) run_problem = "interrupted";
  for (const auto& v : r.record.violations) run_problem += (run_problem.empty() ? "" : "; ") + ("t=" + std::to_string(v.t) + " " + v.what);
  cases << "    <testcase classname=\"" << xml_escape(sc.name) << "\" name=\"invariants and run\" time=\"" << r.wall_time_s << "\">";
  if (!run_problem.empty()) {
    ++failures;
    cases << "<failure message=\"" << xml_escape(run_problem) << "\"/>";
  }
  cases << "</testcase>\n";
  std::ostringstream o;
  o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites>\n  <testsuite name=\"" << xml_escape(sc.name) << "\" tests=\""
    << r.expectations.size() + 1 << "\" failures=\"" << failures << "\" errors=\"0\">\n"
    << cases.str() << "  </testsuite>\n</testsuites>\n";
  return o.str();
}

void write_file_atomic(const std::string& path, const std::string& text) { write_parts_atomic(path, {text}); }

void write_outputs(const ScenarioDef& sc, const RunResult& r, const std::string& dir, const OutputsPast* past) {
  fs::create_directories(dir);
  const Parts events = events_parts(r.record, past), trace = trace_parts(r.record, past);
  write_parts_atomic((fs::path(dir) / "events.jsonl").string(), {events.past, events.rest});
  write_parts_atomic((fs::path(dir) / "trace.csv").string(), {k_trace_header, trace.past, trace.rest});
  write_file_atomic((fs::path(dir) / "junit.xml").string(), junit_xml(sc, r));
  write_file_atomic((fs::path(dir) / "report.json").string(), report_json(sc, r));
}

}  // namespace cargotwin::scenarios
