// The built-in default scenario (`cargotwin run` without a file): a normal working day of the hold.
// A placeholder until the lead writes the real day; it must stay a valid scenario (the parser
// tests load it).
#include "scenarios/scenario.hpp"

namespace cargotwin::scenarios {

const char* default_scenario_json() {
  return R"({
  "name": "default-day",
  "description": "placeholder: two products are loaded into the hold, one request is refused",
  "seed": 1,
  "duration_s": 300,
  "layout": "tf25",
  "products": [
    { "productId": 17, "name": "p17", "weight": 170 },
    { "productId": 42, "name": "p42", "weight": 120 },
    { "productId": 99, "name": "p99", "weight": 600 }
  ],
  "timeline": [
    { "id": "r1", "at": 1.0, "do": "request_load", "pid": 17 },
    { "at": 3.0, "do": "deliver_container", "pid": 17 },
    { "id": "r2", "at": 5.0, "do": "request_load", "pid": 99 },
    { "id": "r3", "on": "movedProduct", "delay": 2.0, "do": "request_load", "pid": 42 },
    { "on": "loadedProduct", "nth": 2, "delay": 1.0, "do": "deliver_container", "pid": 42 }
  ],
  "expect": [
    { "request": "r1", "outcome": "loaded", "slot": "SLOT1" },
    { "request": "r2", "outcome": "rejected", "reason": "overweight" },
    { "request": "r3", "outcome": "loaded", "slot": "SLOT2" },
    { "final": { "slots": { "SLOT1": 17, "SLOT2": 42, "SLOT3": null, "SLOT4": null }, "load_kg": 290, "led": "off", "robot_cell": [0, 0] } }
  ]
}
)";
}

}  // namespace cargotwin::scenarios
