#pragma once
// Checking a scenario's expectations against what a run produced (docs/SCENARIOS.md, "Expectations").
//
// inputs : the parsed expectations (ExpectDef, from scenario.hpp) and the RunRecord of one run.
// outputs: per expectation {index, passed, text, detail}: `text` renders the expectation on one
//          line; `detail` says what was seen, with times in s (when it held, a short confirmation
//          such as "loaded into SLOT1 at t=63.2 s"; when not, what was expected and what was seen).
// rules  : request  - outcome/reason/slot as recorded; by_s compares t_done (loaded, failed) or
//                     t_decided (rejected).
//          message  - messages with that id (and exactly that payload: the text inside the outer
//                     parentheses of the logged payload) inside the window (between_s; and from the
//                     time the `after` action fired, up to within_s later); count / min_count /
//                     max_count, or at least one when no count is given. An `after` action that never
//                     fired fails the expectation.
//          robot_halts - for every logged M: from some sample within within_s on, every sample up
//                     to the next M2 (or the run's end) has chassis |v| < 0.01 m/s (a pause that
//                     ends in more driving before the deadline, as at a turn's end, is not the halt).
//                     If M2 comes before the robot had to be still, that occurrence holds. With a
//                     timeline mark instead of M (an action's start or end + offset_s): one window
//                     from that time, and it fails when the action never fired; a mark as until
//                     closes every window at its time (the run's end when it never came).
//          final    - slots, load_kg (±0.001 kg), led, robot_cell, each only when given.
// fails  : never throws for any record; a missing piece of the record fails the expectation, saying so.
#include <string>
#include <vector>

#include "scenarios/run_record.hpp"
#include "scenarios/scenario.hpp"

namespace cargotwin::scenarios {

struct ExpectationResult {
  std::size_t index = 0;  // position in the scenario's /expect
  bool passed = false;
  std::string text;       // e.g. "request r1 ends loaded in SLOT1 by t=120 s"
  std::string detail;     // e.g. "loaded into SLOT1 at t=63.2 s"
  // when it failed, the simulated time (s) at which the failure can be named: the by_s deadline
  // missed, the time a request ended otherwise, the first message too many, the end of a message
  // window, the halt deadline or the time the robot moved again; -1 when none can be (a final-state
  // expectation, a request still pending at the end: the run's end is meant)
  double t_fail = -1;
};

// the one-line human rendering of an expectation
std::string describe(const ExpectDef& e);

ExpectationResult evaluate(const ExpectDef& e, const RunRecord& run);
std::vector<ExpectationResult> evaluate_all(const std::vector<ExpectDef>& expect, const RunRecord& run);

// the text inside the outer parentheses of a logged payload: "led_changed(on)" -> "on",
// "slot_changed(SLOT1,free)" -> "SLOT1,free"; a payload without parentheses is returned whole
std::string payload_inside(const std::string& logged);

}  // namespace cargotwin::scenarios
