#pragma once
// What a run leaves behind, from ground truth: the final state of the hold and the state hash.
// The writers of the outputs (report_json, events_jsonl, trace_csv, junit_xml, write_outputs,
// declared in scenarios/runner.hpp, the public API) are in report.cpp next to these.
//
// inputs : the world at the end of the run, the LED's command, the final log's length.
// outputs: FinalState (which container lies in which bay, the robot's pose); the hash of every
//          body's exact state and the logical hold, hex (pinned by tests/golden/catalog-hashes.txt).
#include <cstddef>
#include <string>

#include "scenarios/run_record.hpp"

namespace cargotwin::hold {
class HoldWorld;
}

namespace cargotwin::scenarios {

FinalState final_state(const hold::HoldWorld& hw, bool led_on);
std::string state_hash(const hold::HoldWorld& hw, const FinalState& fin, std::size_t messages);

}  // namespace cargotwin::scenarios
