#include "hold/sonar.hpp"

#include <charconv>
#include <cmath>
#include <stdexcept>

#include "sim/term.hpp"

namespace cargotwin::hold {

namespace {

constexpr double time_eps = 1e-9;  // s; absorbs rounding of t0 + k*dt

// a distance with at most one decimal: 12.34 -> "12.3", 7.0 -> "7"
std::string one_decimal(double v) {
  const double r = std::round(v * 10.0) / 10.0;
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof buf, r == 0.0 ? 0.0 : r);  // no "-0"
  return std::string(buf, res.ptr);
}

}  // namespace

Sonar::Sonar(SonarConfig cfg) : cfg_(cfg) {
  if (!(cfg_.dfree_cm > 0.0)) throw std::invalid_argument("sonar: dfree_cm must be > 0 (the empty port's distance in cm)");
  if (!(cfg_.hold_s > 0.0)) throw std::invalid_argument("sonar: hold_s must be > 0 s");
  if (!(cfg_.silent_s > 0.0)) throw std::invalid_argument("sonar: silent_s must be > 0 s");
}

bool Sonar::lasted(std::optional<double> since, double t, double need) const {
  return since && t - *since >= need - time_eps;
}

void Sonar::on_reading(double t, double d_cm, bool valid, sim::Bus& bus) {
  last_t_ = t;
  last_valid_ = valid;

  // a silent period breaks every "continuously" and may itself become a fault
  if (!valid) {
    near_since_.reset();
    far_since_.reset();
    if (!silent_since_) silent_since_ = t;
    if (!fault_ && lasted(silent_since_, t, cfg_.silent_s)) {
      fault_ = true;
      cause_ = "silent";
      bus.emit("sonar_error", name_, sim::make_term("sonar_error", {cause_}));
    }
    return;
  }
  silent_since_.reset();
  last_cm_ = d_cm;

  const double half = cfg_.dfree_cm / 2.0;
  const bool far = d_cm > cfg_.dfree_cm;
  const bool near = d_cm < half;

  // in fault: wait for the first reading back in range, then judge that same reading below
  if (fault_) {
    if (far) return;
    fault_ = false;
    cause_.clear();
    bus.emit("problem_solved", name_, sim::make_term("problem_solved", {"ok"}));
  }

  if (far) {
    near_since_.reset();
    if (!far_since_) far_since_ = t;
    if (lasted(far_since_, t, cfg_.hold_s)) {
      fault_ = true;
      cause_ = "out_of_range";
      far_since_.reset();
      bus.emit("sonar_error", name_, sim::make_term("sonar_error", {cause_}));
    }
    return;
  }
  far_since_.reset();

  if (near) {
    if (!near_since_) near_since_ = t;
    if (!present_ && lasted(near_since_, t, cfg_.hold_s)) {
      present_ = true;
      bus.emit("container_trigger", name_, sim::make_term("container_trigger", {one_decimal(d_cm)}));
    }
    return;
  }

  // the free band: the port is empty
  near_since_.reset();
  if (present_) {
    present_ = false;
    bus.emit("container_absence", name_, sim::make_term("container_absence", {one_decimal(d_cm)}));
  }
}

}  // namespace cargotwin::hold
