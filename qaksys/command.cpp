#include "qaksys/command.hpp"

#include <signal.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <iostream>

#include "hold/layout.hpp"
#include "qaksys/qak_system.hpp"

namespace cargotwin::qaksys {

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }
}  // namespace

struct Command::Args {
  std::string host = "127.0.0.1";
  int port = -1;
  std::string basicrobot = "localhost:8020", productservice = "localhost:8111", devices, mqtt, mqtt_topic;
  std::string profile, layout = "tf25";
  double max_load_kg = 500, dfree_cm = 30, product_timeout_s = 5, seconds = 0;
  int step_ms = 330;
};

Command::Command() : a_(std::make_unique<Args>()) {}
Command::~Command() = default;

CLI::App* Command::add(CLI::App& app) {
  auto* c = app.add_subcommand("qak-system", "the built-in cargo logic as an external QAK system speaking only the wire (docs/QAK-SYSTEM.md)");
  c->add_option("--host", a_->host, "address its context listens on (default 127.0.0.1)");
  c->add_option("--port", a_->port, "its context's port (default: the profile's, 8000; 0 = a free one, printed)")->check(CLI::Range(0, 65535));
  c->add_option("--basicrobot", a_->basicrobot, "basicrobot24's context, HOST:PORT (default localhost:8020)");
  c->add_option("--productservice", a_->productservice, "the productservice's context, HOST:PORT (default localhost:8111)");
  c->add_option("--devices", a_->devices, "the sonar+LED context for the LED dispatches, HOST:PORT (e.g. localhost:8128; default: none)");
  c->add_option("--profile", a_->profile, "a system profile (docs/PROFILES.md): speak its names instead of the built-in ones");
  c->add_option("--mqtt", a_->mqtt, "an MQTT broker, HOST:PORT: events are published and received there instead of over TCP (default: the profile's)");
  c->add_option("--mqtt-topic", a_->mqtt_topic, "the events' topic (default: the profile's, unibo/qak/events)");
  c->add_option("--layout", a_->layout, "the hold's layout: a layout file or a built-in name (default tf25)");
  c->add_option("--max-load-kg", a_->max_load_kg, "MaxLoad, kg (default 500)")->check(CLI::PositiveNumber);
  c->add_option("--dfree-cm", a_->dfree_cm, "DFREE, cm (default 30)")->check(CLI::PositiveNumber);
  c->add_option("--product-timeout-s", a_->product_timeout_s, "product look-up timeout, s (default 5)")->check(CLI::PositiveNumber);
  c->add_option("--steptime-ms", a_->step_ms, "the engage's STEPTIME, ms per cell (default 330)")->check(CLI::Range(1, 100000));
  c->add_option("--seconds", a_->seconds, "stop after this many seconds (default: run until SIGINT/SIGTERM)")->check(CLI::NonNegativeNumber);
  return c;
}

int Command::run() {
  QakSystemOptions o;
  auto endpoint = [](const std::string& opt, const std::string& v) {
    auto e = wire::parse_endpoint(v);
    if (!e) throw std::invalid_argument(opt + " \"" + v + "\" is not HOST:PORT (a host name or address, ':', a port 1..65535)");
    return *e;
  };
  try {
    o.host = a_->host;
    if (a_->port >= 0) o.port = a_->port;
    o.basicrobot = endpoint("--basicrobot", a_->basicrobot);
    o.productservice = endpoint("--productservice", a_->productservice);
    if (!a_->devices.empty()) o.devices = endpoint("--devices", a_->devices);
    if (!a_->mqtt.empty()) o.mqtt = endpoint("--mqtt", a_->mqtt);
    if (!a_->mqtt_topic.empty()) o.mqtt_topic = a_->mqtt_topic;
    if (!a_->profile.empty()) o.profile = wire::load_profile_file(a_->profile);
    // the profile's mqttBroker and eventTopic unless the options say otherwise
    if (!o.mqtt) o.mqtt = o.profile.mqtt_broker;
    if (a_->mqtt_topic.empty()) o.mqtt_topic = o.profile.mqtt_topic;
    const hold::LayoutDef l = hold::is_builtin_layout(a_->layout) ? hold::builtin_layout(a_->layout) : hold::load_layout_file(a_->layout);
    o.cargo_config = {{"layout", hold::layout_json(l)},
                      {"max_load_kg", a_->max_load_kg},
                      {"dfree_cm", a_->dfree_cm},
                      {"product_timeout_s", a_->product_timeout_s}};
    o.step_ms = a_->step_ms;
    o.seconds = a_->seconds;
  } catch (const std::exception& e) {
    std::cerr << "cargotwin qak-system: invalid input: " << e.what() << "\n";
    return 2;
  }
  struct sigaction sa {}, old_int {}, old_term {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, &old_int);
  sigaction(SIGTERM, &sa, &old_term);
  signal(SIGPIPE, SIG_IGN);
  g_stop.store(false);
  const int rc = run_qak_system(o, g_stop, std::cerr, [](int port) { std::cout << "listening on " << port << std::endl; });
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);
  return rc;
}

}  // namespace cargotwin::qaksys
