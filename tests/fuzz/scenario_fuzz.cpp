// fuzz target: scenario text -> JSON (with the duplicate-key check) -> parse_scenario (validation).
// Relative layout and products paths resolve against a folder that does not exist, so the input
// alone decides what is read (absolute paths still reach the file system, as they would for a user).
#include <cstddef>
#include <cstdint>
#include <string>

#include "scenarios/scenario.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const std::string file = "/nonexistent-cargotwin-fuzz/scenario.json";
  try {
    const auto j = cargotwin::hold::parse_json_text(text, file);
    const auto s = cargotwin::scenarios::parse_scenario(j, file);
    // a valid scenario is self-consistent: every expectation's request id names an action
    for (const auto& e : s.expect)
      if (e.kind == cargotwin::scenarios::ExpectKind::request && !s.action(e.request.request)) __builtin_trap();
  } catch (const cargotwin::hold::InputError&) {
    // the expected answer to a bad input
  }
  return 0;
}
