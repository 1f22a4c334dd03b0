// fuzz target: layout text -> JSON -> parse_layout (grid, slots, IOPort, reachability).
// A layout that parses must survive its own round trip: parse_layout(layout_json(l)) gives the
// same document again.
#include <cstddef>
#include <cstdint>
#include <string>

#include "hold/layout.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace cargotwin::hold;
  const std::string text(reinterpret_cast<const char*>(data), size);
  LayoutDef l;
  try {
    l = parse_layout(parse_json_text(text, "<fuzz>"), "<fuzz>", "");
  } catch (const InputError&) {
    return 0;  // the expected answer to a bad input
  }
  const auto doc = layout_json(l);
  LayoutDef again;
  try {
    again = parse_layout(doc, "<round trip>", "");
  } catch (const InputError&) {
    __builtin_trap();  // a layout the parser accepted, written back, must be accepted again
  }
  if (layout_json(again) != doc) __builtin_trap();
  return 0;
}
