// mqtt_peer: a line-oriented MQTT client over the twin's own wrapper (wire/mqtt.hpp), for the
// reference system's end-to-end test (tests/qaksys/qaksys_e2e.py), whose Python has no MQTT library.
//
// usage: mqtt_peer HOST:PORT TOPIC
//   prints "subscribed" once the broker acknowledged the subscription to TOPIC, then every line
//   received on it (one per line); publishes every line read from stdin on TOPIC; ends when stdin
//   closes or on SIGTERM.
#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <iostream>
#include <string>

#include "wire/mqtt.hpp"
#include "wire/profile.hpp"

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }
}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::cerr << "usage: mqtt_peer HOST:PORT TOPIC\n";
    return 2;
  }
  const auto ep = cargotwin::wire::parse_endpoint(argv[1]);
  if (!ep) {
    std::cerr << "mqtt_peer: '" << argv[1] << "' is not HOST:PORT\n";
    return 2;
  }
  signal(SIGTERM, on_signal);
  signal(SIGPIPE, SIG_IGN);
  const std::string topic = argv[2];
  cargotwin::wire::Mqtt m(ep->host, ep->port, "mqtt-peer-" + std::to_string(::getpid()), {topic});
  bool said = false;
  std::string pending;
  while (!g_stop.load()) {
    if (!said && m.subscribed()) std::cout << "subscribed" << std::endl, said = true;
    for (const auto& r : m.drain()) std::cout << r.line << std::endl;
    for (const auto& n : m.take_notes()) std::cerr << "mqtt_peer: " << n << "\n";
    pollfd p{0, POLLIN, 0};
    if (::poll(&p, 1, 10) > 0) {
      char b[4096];
      const ssize_t n = ::read(0, b, sizeof b);
      if (n <= 0) break;
      pending.append(b, static_cast<std::size_t>(n));
      for (auto nl = pending.find('\n'); nl != std::string::npos; nl = pending.find('\n')) {
        const std::string line = pending.substr(0, nl);
        pending.erase(0, nl + 1);
        if (!line.empty() && !m.publish(topic, line)) std::cerr << "mqtt_peer: not published: " << line << "\n";
      }
    }
  }
  return 0;
}
