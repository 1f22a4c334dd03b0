#pragma once
// The reference external system (docs/QAK-SYSTEM.md): the built-in cargo logic
// (hold/reference_cargo.hpp, unchanged) as a process of its own, a QAK context that speaks only the
// wire. `cargotwin qak-system` runs it; a test or a team's twin run treats it as any team's system.
//
// inputs : on its own port (context ctxcargoservice): the test actor's load requests (the
//          profile's name and payload, default load_product(PID)) and events (sonardata from the
//          sonar device; any event is handed to every actor, as a QAK context does); over MQTT
//          (--mqtt) the events of the topic. With the profile's sonar_watcher.by = twin it runs
//          no sonar watcher of its own: the watcher's events come over the wire in the profile's
//          names (cargo_here(..), sonar_fault(..)) and reach the cargo logic canonically.
//          replies from basicrobot24 (engagedone, moverobotdone / moverobotfailed, robotstate) and
//          the productservice (getProductAnswer with the product's JSON in a quoted atom).
// outputs: to basicrobot24 (an outgoing connection): engage first, then moverobot requests,
//          setdirection dispatches each confirmed by a getrobotstate request, the alarm event;
//          to the productservice: getProduct requests; to the devices context: the LED dispatches
//          (the profile's names); on the connection that carried each load request, its answer
//          (the profile's accepting / refusing reply); over MQTT instead of TCP, every event of the
//          system's actors.
// adapter: the built-in cargorobot talks to a `gripper` actor; over the wire the environment handles
//          containers itself (auto handling: the stroke is part of the move that reaches the pose),
//          so take_container / release_container are answered at once with success
//          (containertaken: ok(ioport), containerreleased: ok(SLOT)). Its setdirection is a
//          request expecting setdirectiondone; basicrobot24's is a dispatch with no reply, so the
//          adapter sends the dispatch, then getrobotstate (answered after the turn), and replies
//          setdirectiondone when the robot faces the direction, setdirectionfailed when not.
// time   : the wall clock (the cargo logic's timers: product look-up timeout, sonar hold times,
//          retry pauses) from the start of run(), in s.
// errors : a bad line, an unknown receiver, a payload not of the profile's form: logged
//          (wire_error ...) and dropped; a dropped connection is reconnected (basicrobot24 is
//          engaged again and the command it was running is sent again). Nothing a peer sends stops it.
#include <atomic>
#include <functional>
#include <optional>
#include <ostream>
#include <string>

#include <nlohmann/json.hpp>

#include "wire/profile.hpp"

namespace cargotwin::qaksys {

struct QakSystemOptions {
  std::string host = "127.0.0.1";  // address its context listens on
  std::optional<int> port;         // its context's port (0: a free one); default: the profile's
  wire::Endpoint basicrobot{"localhost", 8020};
  wire::Endpoint productservice{"localhost", 8111};
  std::optional<wire::Endpoint> devices;  // the sonar+LED context (8128); none: LED dispatches are logged only
  std::optional<wire::Endpoint> mqtt;     // the broker: events go over MQTT instead of TCP
  std::string mqtt_topic = "unibo/qak/events";
  wire::Profile profile = wire::default_profile();
  nlohmann::json cargo_config;  // hold::ReferenceCargo's configuration (layout, max_load_kg, dfree_cm, ...)
  int step_ms = 330;            // engage(cargorobot,STEPTIME)
  double seconds = 0;           // stop after this long (0: only on stop)
};

// serve until `stop` becomes true (or options.seconds pass). on_listening(port) is called once the
// context accepts connections. Log lines go to `log`. Returns 0, or 2 when it cannot start
// (a port in use, a configuration the cargo logic refuses: the reason is in the log).
int run_qak_system(const QakSystemOptions& options, const std::atomic<bool>& stop, std::ostream& log,
                   const std::function<void(int port)>& on_listening = {});

}  // namespace cargotwin::qaksys
