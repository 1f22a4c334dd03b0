#pragma once
// The twin as the environment of an external QAK system (`--system qak:HOST:PORT`, docs/QAK-WIRE.md
// §7): the given components a team's cargoservice talks to, on TCP, driving the twin's physical
// world, and the test actor that sends it load requests.
//
// names  : the profile's (wire/profile.hpp, qakenv/forms.hpp); the bus keeps the canonical forms.
// listens: the basicrobot24 context (actor basicrobot: wire::BasicRobot24's logic over the physical
//          robot, through RobotMotion below; actor gripper when handling is commanded), the
//          productservice context (the environment's hold::ProductService, its outage included), the
//          devices context (actor led, the profile's LED actor: hold::Led; actor sonar: takes
//          nothing), and every other context the profile declares (accepts TCP, logs what comes).
// connects: to the system's context as the test actor (load requests, their replies), and to
//          every sonar_to context (sonardata events); with mqtt, to the broker (wire/mqtt.hpp):
//          sonardata published there, the system's events (alarm) read from it.
// stands in: with the profile's sonar_watcher.by = twin, for the team's sonar-watching actor too:
//          hold::Sonar (the built-in rules, once) over the same readings, its events in the
//          profile's names from sonar_watcher.actor to the system's context (or the event topic),
//          and on the bus as sonarwatcher's (so expectations see what crossed the wire).
// inside the twin: a sim::System whose actors are the wire's proxies on the bus (cargoservice: what
//          the bus's client asks of the system, and its replies; qakrobot, qakproducts, qakled,
//          qakgripper: what came in on the listeners, as bus messages to the environment's actors),
//          so the observer, the expectations and the report judge it from the same bus messages as
//          an in-process system; and a wheel-level controller (the motion layer: robot::BasicRobot,
//          the gripper, hold::AutoHandling).
// log    : every line in and out, every wire_error, every connection opened/closed/dropped, as
//          events.jsonl entries with the simulated time, the wall time and the connection.
// threads: the Net's I/O thread only fills its inbox; everything here runs on the run's thread.
// errors : the constructor throws wire::NetError (a port in use: names it); a peer's misbehaviour
//          is logged, never thrown.
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "hold/hold_world.hpp"
#include "sim/controller.hpp"
#include "sim/system.hpp"
#include "wire/profile.hpp"

namespace cargotwin::qakenv {

enum class Handling { automatic, commanded };
const char* to_string(Handling h);  // auto | commanded
std::optional<Handling> handling_from(std::string_view word);  // "auto" | "commanded"; else nullopt

using HostPort = wire::Endpoint;
// "HOST:PORT" (PORT 1..65535, HOST not empty); nullopt and `why` says what is wrong
std::optional<HostPort> parse_host_port(const std::string& text, std::string& why);

struct QakConfig {
  HostPort system;                       // the system's context: the test actor connects to it
  // the names on the wire (docs/PROFILES.md): the load request and its replies, slots, reasons,
  // the LED's dispatches, the declared contexts; profile.actor takes the load requests
  wire::Profile profile = wire::default_profile();
  std::string profile_file;              // "" = the built-in default profile
  std::string test_actor = "testactor";
  std::string listen_host = "127.0.0.1";
  int port_basicrobot = 8020, port_productservice = 8111, port_devices = 8128;  // 0 = any free port
  std::vector<HostPort> sonar_to;        // more contexts the sonar's events go to
  // an MQTT broker: the events (sonardata) are published on mqtt_topic instead of going over TCP to
  // the system, and the system's events (alarm) are read from it
  std::optional<HostPort> mqtt;
  std::string mqtt_topic = "unibo/qak/events";
  Handling handling = Handling::automatic;
  // keep the events.jsonl entries for take_events(); off for a run that goes on for hours and
  // never takes them, whose memory must stay bounded (the counts of summary() go on);
  // `cargotwin serve` keeps them and takes them at every publish, into its log.jsonl
  bool keep_log = true;
};

// what the command line says about the qak system (run and serve: docs/QAK-WIRE.md §7)
struct QakOptions {
  std::string system;   // "qak:HOST:PORT" (anything else: not a qak system)
  std::string profile;  // --profile FILE
  std::string mqtt;     // --mqtt HOST:PORT
};
// the scenario's "system" and "handling" keys (validated by the scenario parser; "profile" relative
// to scenario_file's folder) and the command line onto cfg: the command line wins; the profile gives
// the system's context and actor unless --system / "qak" / "cargoservice" say otherwise, and the
// broker unless --mqtt does. on: a qak system is named (--system qak:, "system", or --profile).
// Returns "" or the error (which option or key, what is wrong).
std::string configure(const nlohmann::json& raw, const std::string& scenario_file, const QakOptions& cli, QakConfig& cfg, bool& on);

class QakEnvironment {
 public:
  explicit QakEnvironment(QakConfig cfg);  // listens and starts connecting
  ~QakEnvironment();
  QakEnvironment(const QakEnvironment&) = delete;
  QakEnvironment& operator=(const QakEnvironment&) = delete;

  // the listeners as they are up: (context name, port); a stand-in context's name is
  // "context HOST:PORT" (as the profile declares it)
  std::vector<std::pair<std::string, int>> listening() const;
  const QakConfig& config() const;

  // RunOptions' hooks: the system under test's proxies, and the wheel-level controller. Both made
  // once per run, with the run's world; the environment outlives the run.
  std::unique_ptr<sim::System> make_system(const hold::HoldWorld& w);
  std::unique_ptr<sim::Controller> make_controller(const hold::HoldWorld& w);

  // the events.jsonl entries so far (simulated time, the entry), in order
  std::vector<std::pair<double, nlohmann::ordered_json>> take_events();
  // figures for the report: lines in / out, wire errors, connections
  nlohmann::ordered_json summary() const;
  // every load request sent has its reply (for the owner's end condition)
  bool requests_answered() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// the ids of the bus messages a run with a qak system logs (the proxies' messages and the
// environment's replies, docs/QAK-WIRE.md §7): all a scenario's triggers and expectations can see.
// The system's own messages (move_product, slot_changed, sonar_error, ...) are not among them.
const std::vector<std::string>& bus_ids(Handling h);
// the same for a configuration: with the twin standing in for the sonar-watching actor (profile
// sonar_watcher.by = twin) its events cross the wire and are logged too (from sonarwatcher)
std::vector<std::string> bus_ids(const QakConfig& cfg);

}  // namespace cargotwin::qakenv
