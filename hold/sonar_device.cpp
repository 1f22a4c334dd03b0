#include "hold/sonar_device.hpp"

#include <charconv>
#include <cmath>

namespace cargotwin::hold {

std::string SonarDevice::distance_text(double v) {
  const double r = std::round(v * 10.0) / 10.0;
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof buf, r == 0.0 ? 0.0 : r);  // no "-0"
  return std::string(buf, res.ptr);
}

void SonarDevice::on_reading(double d_cm, bool valid, sim::Bus& bus) {
  if (!valid || !std::isfinite(d_cm)) return;
  bus.emit("sonardata", name_, "distance(" + distance_text(d_cm) + ")");
}

const char* to_string(SonarFault f) {
  switch (f) {
    case SonarFault::none: return "none";
    case SonarFault::out_of_range: return "out_of_range";
    case SonarFault::stuck: return "stuck";
    case SonarFault::noise: return "noise";
    case SonarFault::silent: return "silent";
  }
  return "none";
}

}  // namespace cargotwin::hold
