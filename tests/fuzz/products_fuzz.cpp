// fuzz target: a products file's text (a JSON array, or JSON lines of the MongoDB export) ->
// parse_products_text. Whatever it accepts must be products productservice accepts too.
#include <cstddef>
#include <cstdint>
#include <set>
#include <string>

#include "scenarios/scenario.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const auto products = cargotwin::scenarios::parse_products_text(text, "<fuzz>");
    std::set<int> pids;
    for (const auto& p : products)
      if (p.pid <= 0 || !(p.weight > 0) || !pids.insert(p.pid).second) __builtin_trap();
  } catch (const cargotwin::hold::InputError&) {
    // the expected answer to a bad input
  }
  return 0;
}
