#pragma once
// QAK events over MQTT (docs/PROFILES.md, "MQTT"): a QAK system that declares an mqttBroker
// publishes each event as its msg(...) line on a topic (the course's convention:
// unibo/qak/events) and reads the events of the others from it. This is the client side, over
// Debian's libmosquitto (its own network thread, reconnects by itself).
//
// inputs : lines to publish (publish(), from any thread); the broker's messages on the subscribed
//          topics.
// outputs: an inbox of received (topic, line) pairs, drained by the caller's loop (drain()); a
//          payload that is not one line of printable text is delivered as it is: the caller parses
//          it like any wire line (wire/qak.hpp) and logs what does not parse.
// errors : the constructor throws MqttError when libmosquitto cannot even start (a host name that
//          does not resolve, no memory); a broker that is down is not an error: the client retries
//          every second (the first connect here, later ones in libmosquitto's thread) and subscribes
//          again each time it is back. A publish while it is down is refused (false: the caller
//          logs the line) or kept by libmosquitto (QoS 1) until it is back.
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace cargotwin::wire {

struct MqttError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct MqttReceived {
  std::string topic;
  std::string line;
};

class Mqtt {
 public:
  // connect (in the background) to host:port as client_id, subscribed to `subscribe` (may be empty)
  Mqtt(const std::string& host, int port, const std::string& client_id, std::vector<std::string> subscribe);
  ~Mqtt();  // disconnects and stops the network thread
  Mqtt(const Mqtt&) = delete;
  Mqtt& operator=(const Mqtt&) = delete;

  // false only when libmosquitto refused the message outright (too long, not connected and no queue)
  bool publish(const std::string& topic, const std::string& line);
  std::vector<MqttReceived> drain();
  bool connected() const;
  bool subscribed() const;  // the broker acknowledged every subscription (since the last connect)
  // what happened to the connection since the last call (connected / lost, with the broker's reason)
  std::vector<std::string> take_notes();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cargotwin::wire
