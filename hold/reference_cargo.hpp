#pragma once
// The reference system under test: the built-in cargo logic (cargoservice, cargorobot and the
// sonarwatcher that turns the sonar device's readings into container_trigger / sonar_error / ...),
// behind the message-only boundary of sim/system.hpp. The twin runs it in process, or as the shared
// library build/libcargo.so (hold/plugin/cargo_plugin.cpp) through sim/system_c.h: the same code.
//
// config (JSON): {"layout": <layout object>, "max_load_kg", "dfree_cm", "product_timeout_s", "controller_hz",
//                 "sonar_watcher": true}
// actors, in attach order: cargoservice, cargorobot, sonarwatcher. "sonar_watcher": false leaves the
// watcher out (its events then come from elsewhere: the twin standing in for it over the wire,
// qaksys/), and its container_trigger / sonar_error / ... reach the cargoservice as any event does.
// Each message is handed to its actor with a bus of its own that only collects what the actor
// sends; what it collected is then passed on through `send`, in order: the actors never see the
// twin's bus, so they cannot tell a library from the in-process run.
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "hold/cargorobot.hpp"
#include "hold/cargoservice.hpp"
#include "hold/layout.hpp"
#include "hold/sonar.hpp"
#include "sim/system.hpp"

namespace cargotwin::hold {

class ReferenceCargo final : public sim::System {
 public:
  // throws std::invalid_argument naming what is wrong with the configuration
  explicit ReferenceCargo(const nlohmann::json& config);
  const std::vector<std::string>& actors() const override { return actors_; }
  double period_s() const override { return period_s_; }
  void on_message(const sim::Message& m, const std::string& receiver, double now, const sim::SendFn& send) override;
  void tick(double t, const sim::SendFn& send) override;

 private:
  LayoutDef layout_;
  double period_s_ = 0.02;
  std::unique_ptr<CargoService> cargo_;
  std::unique_ptr<CargoRobot> robot_;
  std::unique_ptr<Sonar> watcher_;
  std::vector<std::string> actors_;
};

}  // namespace cargotwin::hold
