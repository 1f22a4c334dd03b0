#include "scenarios/faults.hpp"

#include <stdexcept>
#include <vector>

#include "hold/hold_world.hpp"
#include "hold/productservice.hpp"

namespace cargotwin::scenarios {

bool is_fault(ActionKind k) {
  switch (k) {
    case ActionKind::sonar_fault:
    case ActionKind::block_cell:
    case ActionKind::wheel_slip:
    case ActionKind::motor_fault:
    case ActionKind::push_robot:
    case ActionKind::productservice_outage: return true;
    case ActionKind::request_load:
    case ActionKind::deliver_container:
    case ActionKind::remove_container:
    case ActionKind::create_product:
    case ActionKind::delete_product: return false;
  }
  return false;
}

void apply_fault(const ActionDef& a, double t, const FaultTargets& to, Timeline& timeline) {
  hold::HoldWorld* w = &to.world;  // the ends hold the world by pointer: it outlives them
  switch (a.kind) {
    case ActionKind::sonar_fault: {
      w->set_sonar_fault(a.mode, a.sigma_cm);
      if (a.duration_s) timeline.end_at(t + *a.duration_s, [w] { w->set_sonar_fault(hold::SonarFault::none, 0); });
      return;
    }
    case ActionKind::block_cell: {
      const robot::GridCell c = a.cell;
      w->block_cell(c, true);
      if (a.duration_s) timeline.end_at(t + *a.duration_s, [w, c] { w->block_cell(c, false); });
      return;
    }
    case ActionKind::wheel_slip:
    case ActionKind::motor_fault: {
      std::vector<robot::Wheel> ws;
      if (a.wheel != Wheel::right) ws.push_back(robot::Wheel::left);
      if (a.wheel != Wheel::left) ws.push_back(robot::Wheel::right);
      const bool slip = a.kind == ActionKind::wheel_slip;
      for (auto wh : ws) {
        if (slip) w->robot().set_wheel_friction(wh, a.friction);
        else w->robot().set_torque_scale(wh, a.torque_scale);
      }
      if (a.duration_s)
        timeline.end_at(t + *a.duration_s, [w, ws, slip] {
          for (auto wh : ws) {
            if (slip) w->robot().restore_wheel_friction(wh);
            else w->robot().set_torque_scale(wh, 1.0);
          }
        });
      return;
    }
    case ActionKind::push_robot:
      w->push_robot(a.impulse[0], a.impulse[1]);
      return;
    case ActionKind::productservice_outage:
      // the productservice is the environment's: the outage works whatever the system under test is
      to.products.set_outage(true);
      timeline.end_at(t + a.duration_s.value_or(to.run_duration_s), [ps = &to.products] { ps->set_outage(false); });
      return;
    default: break;
  }
  throw std::invalid_argument(std::string("apply_fault: ") + to_string(a.kind) + " is not a fault");
}

}  // namespace cargotwin::scenarios
