#pragma once
// What one run produced, as plain data: the input to expectation checks and to the report writers.
// Filled by the runner (scenarios/runner.cpp) while the twin runs; read-only afterwards.
#include <cmath>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "hold/request.hpp"
#include "sim/bus.hpp"

namespace cargotwin::scenarios {

// times in outputs: rounded to the microsecond so that text is short and stable
inline double tr6(double t) { return std::round(t * 1e6) / 1e6; }
// a bus message as the record holds it: its time rounded (RunRecord::log, events.jsonl)
inline sim::Message as_recorded(sim::Message m) {
  m.t = tr6(m.t);
  return m;
}

// how a request ended (or that it has not), as the observer judged it (scenarios/observer.hpp);
// the same words as the built-in cargoservice's (hold/request.hpp)
using hold::Outcome;
using hold::to_string;
// why a run ended (report.json's end_reason; docs/SCENARIOS.md, "How a run ends")
enum class EndReason { duration, idle, failed, interrupted, wall_limit, quiet_after_failure };
inline const char* to_string(EndReason e) {
  switch (e) {
    case EndReason::duration: return "duration";
    case EndReason::idle: return "idle";
    case EndReason::failed: return "failed";
    case EndReason::interrupted: return "interrupted";
    case EndReason::wall_limit: return "wall_limit";
    case EndReason::quiet_after_failure: return "quiet_after_failure";
  }
  return "duration";
}
// the outcome a text names ("loaded", ...): pending for any other text
inline Outcome outcome_of(const std::string& s) {
  for (Outcome o : {Outcome::loaded, Outcome::rejected, Outcome::failed})
    if (s == to_string(o)) return o;
  return Outcome::pending;
}

struct RequestRecord {
  std::string id;         // the timeline action's id (or "req<N>" when the action had none)
  std::uint64_t seq = 0;  // the bus's sequence number of its load_product
  int pid = 0;
  Outcome outcome = Outcome::pending;
  std::string reason;     // rejection/failure reason, or what a pending request waits for
  std::string slot;       // assigned slot, "" if none
  double t_request = 0;   // s
  double t_decided = -1;  // -1: not decided
  double t_done = -1;     // -1: not done
};

// one sample per controller tick (for robot_halts) and, decimated, per 1/trace_hz (trace.csv)
struct TraceSample {
  double t = 0, x_m = 0, y_m = 0, yaw_deg = 0, v_mps = 0, omega_dps = 0;
  double wheel_left_rad_s = 0, wheel_right_rad_s = 0;
  bool carrying = false;
  double sonar_cm = 0;
  bool led = false;
};

struct FinalState {
  std::map<std::string, std::optional<int>> slots;  // every assignable slot name -> PID or null
  double load_kg = 0;
  bool led = false;
  int cell_x = 0, cell_y = 0;
  std::string heading;  // up | down | left | right
  double x_m = 0, y_m = 0, yaw_deg = 0;
  std::optional<int> ioport;    // PID of the container standing in the IOPort, if any
  std::optional<int> carrying;  // PID of the container on the robot's deck, if any
};

struct InvariantViolation {
  double t = 0;
  std::string what;
};

struct RunRecord {
  std::vector<sim::Message> log;              // every message, in order
  std::vector<RequestRecord> requests;        // in request order
  std::vector<TraceSample> samples;           // every controller tick
  std::vector<TraceSample> trace;             // every 1/trace_hz (trace.csv)
  std::map<std::string, double> action_times; // timeline action id -> time it fired (absent: never)
  FinalState final;
  std::vector<InvariantViolation> violations;
  // what the scenario did on purpose and the monitor reports without failing the run (a container
  // knocked off by a push_robot), same form as a violation
  std::vector<InvariantViolation> incidents;
  double sim_time_s = 0;
  EndReason end_reason = EndReason::duration;
  // entries from beyond the bus (the QAK wire's lines, errors and connections: qakenv/), each one
  // JSON object with its simulated time "t"; events.jsonl merges them in by time
  std::vector<std::pair<double, std::string>> outer_log;
};

}  // namespace cargotwin::scenarios
