#include "hold/led.hpp"

#include "sim/term.hpp"

namespace cargotwin::hold {

void Led::on_message(const sim::Message& m, sim::Bus& /*bus*/) {
  if (m.type != sim::MsgType::event || m.id != "led_changed") return;
  const std::string status = sim::first_arg(m.payload);
  // only the two documented states move the light
  bool want = on_;
  if (status == "on") want = true;
  else if (status == "off") want = false;
  if (want != on_) {
    on_ = want;
    ++switches_;
  }
}

}  // namespace cargotwin::hold
