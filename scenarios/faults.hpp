#pragma once
// The faults a scenario injects (docs/FAULTS.md): what each does to the physical world or to the
// environment's devices, and how it is undone when it lasts a while. The test actor's own actions
// (requests, deliveries, the catalog) are the runner's; these are the ones that break something.
//
// inputs : a fault action (sonar_fault, block_cell, wheel_slip, motor_fault, push_robot,
//          productservice_outage), the time it fires, the world and the productservice.
// outputs: the world/device changed now; its end, if any, scheduled on the timeline.
#include "scenarios/scenario.hpp"
#include "scenarios/timeline.hpp"

namespace cargotwin::hold {
class HoldWorld;
class ProductService;
}  // namespace cargotwin::hold

namespace cargotwin::scenarios {

bool is_fault(ActionKind k);

// what the fault acts on; the world and the productservice outlive every end scheduled here
struct FaultTargets {
  hold::HoldWorld& world;
  hold::ProductService& products;
  double run_duration_s;  // an outage without a duration lasts the whole run
};

// applies fault `a` fired at t; std::invalid_argument for an action that is not a fault
void apply_fault(const ActionDef& a, double t, const FaultTargets& to, Timeline& timeline);

}  // namespace cargotwin::scenarios
