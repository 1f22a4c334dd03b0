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

}  // namespace cargotwin::hold
