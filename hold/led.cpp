#include "hold/led.hpp"

#include <cmath>

#include "sim/term.hpp"

namespace cargotwin::hold {

const char* to_string(LedMode m) {
  switch (m) {
    case LedMode::off: return "off";
    case LedMode::on: return "on";
    case LedMode::blink: return "blink";
  }
  return "off";
}

void Led::on_message(const sim::Message& m, sim::Bus& /*bus*/) {
  if (m.type != sim::MsgType::dispatch || m.id != "led" || m.to != name_) return;
  const std::string arg = sim::first_arg(m.payload);
  LedMode want;
  if (arg == "on") want = LedMode::on;
  else if (arg == "off") want = LedMode::off;
  else if (arg == "blink") want = LedMode::blink;
  else {
    ++ignored_;
    return;
  }
  if (want != mode_) {
    mode_ = want;
    ++switches_;
  }
}

bool Led::lit(double t) const {
  if (mode_ == LedMode::blink) return t - std::floor(t) < 0.5;
  return mode_ == LedMode::on;
}

}  // namespace cargotwin::hold
