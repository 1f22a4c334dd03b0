#include "hold/sonar.hpp"

#include <charconv>
#include <cstdlib>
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

void Sonar::on_message(const sim::Message& m, sim::Bus& bus) {
  if (m.type != sim::MsgType::event || m.id != "sonardata") return;
  const std::string arg = sim::first_arg(m.payload);
  char* end = nullptr;
  const double d = std::strtod(arg.c_str(), &end);
  // a reading that is no number is no reading (the silence check will notice a sensor sending only those)
  if (arg.empty() || end != arg.c_str() + arg.size() || !std::isfinite(d)) return;
  if (last_reading_t_) interval_ = m.t - *last_reading_t_;
  last_reading_t_ = m.t;
  on_reading(m.t, d, true, bus);
}

void Sonar::tick(double t, sim::Bus& bus) {
  if (!first_tick_) first_tick_ = t;
  if (fault_) return;
  const double since = last_reading_t_ ? *last_reading_t_ + interval_ : *first_tick_;
  if (t - since >= cfg_.silent_s - time_eps) {
    near_since_.reset();
    far_since_.reset();
    fault_ = true;
    cause_ = "silent";
    bus.emit("sonar_error", name_, sim::make_term("sonar_error", {cause_}));
  }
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
