#include "hold/reference_cargo.hpp"

#include <stdexcept>

namespace cargotwin::hold {

namespace {

// what an actor sent on its own bus, passed on in order
void pass_on(const sim::Bus& local, const sim::SendFn& send) {
  for (const auto& m : local.log()) send(m.type, m.id, m.from, m.to, m.payload);
}

double positive(const nlohmann::json& c, const char* key, double dflt) {
  if (!c.contains(key)) return dflt;
  if (!c[key].is_number() || !(c[key].get<double>() > 0))
    throw std::invalid_argument(std::string("cargo system: config /") + key + " must be a number > 0");
  return c[key].get<double>();
}

}  // namespace

ReferenceCargo::ReferenceCargo(const nlohmann::json& c) {
  if (!c.is_object() || !c.contains("layout")) throw std::invalid_argument("cargo system: the configuration needs a layout");
  layout_ = parse_layout(c.at("layout"), "", "/layout");
  period_s_ = 1.0 / positive(c, "controller_hz", 50.0);
  CargoConfig cc;
  cc.max_load_kg = positive(c, "max_load_kg", 500.0);
  cc.product_timeout_s = positive(c, "product_timeout_s", 5.0);
  cargo_ = std::make_unique<CargoService>(layout_, cc);
  robot_ = std::make_unique<CargoRobot>(layout_);
  SonarConfig sc;
  sc.dfree_cm = positive(c, "dfree_cm", 30.0);
  if (c.contains("sonar_watcher") && !c["sonar_watcher"].is_boolean())
    throw std::invalid_argument("cargo system: config /sonar_watcher must be true or false");
  actors_ = {cargo_->name(), robot_->name()};
  if (c.value("sonar_watcher", true)) {
    watcher_ = std::make_unique<Sonar>(sc);
    actors_.push_back(watcher_->name());
  }
}

void ReferenceCargo::on_message(const sim::Message& m, const std::string& receiver, double now, const sim::SendFn& send) {
  sim::Bus local;
  local.set_now(now);
  if (receiver == cargo_->name()) cargo_->on_message(m, local);
  else if (receiver == robot_->name()) robot_->on_message(m, local);
  else if (watcher_ && receiver == watcher_->name()) watcher_->on_message(m, local);
  pass_on(local, send);
}

void ReferenceCargo::tick(double t, const sim::SendFn& send) {
  sim::Bus local;
  local.set_now(t);
  if (watcher_) watcher_->tick(t, local);
  cargo_->tick(t, local);
  robot_->tick(t, local);
  pass_on(local, send);
}

}  // namespace cargotwin::hold
