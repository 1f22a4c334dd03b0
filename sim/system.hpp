#pragma once
// The system under test, seen from the twin: a set of named actors that exchange messages with the
// environment and nothing else (no sensor view, no commands, no access to a body). The built-in cargo
// logic (hold/reference_cargo.hpp) is one; a shared library exporting the C entry point of
// sim/system_c.h is another (load_system_library). The twin drives both through SystemPorts, the same
// code, so a library and the in-process reference produce the same messages in the same order.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "sim/bus.hpp"

namespace cargotwin::sim {

// what a system may do: send one message (from must be one of its actors)
using SendFn = std::function<void(MsgType type, const std::string& id, const std::string& from, const std::string& to,
                                  const std::string& payload)>;

class System {
 public:
  virtual ~System() = default;
  // the actors it answers for, in the order they are attached to the bus (event delivery order)
  virtual const std::vector<std::string>& actors() const = 0;
  virtual double period_s() const = 0;
  // a message reaching `receiver` (one of actors()); now: the bus's time
  virtual void on_message(const Message& m, const std::string& receiver, double now, const SendFn& send) = 0;
  // every period_s() of simulated time
  virtual void tick(double t, const SendFn& send) = 0;
};

// the twin's side of the line: one bus actor per system actor, forwarding what reaches it; sends are
// checked (a sender that is not one of the system's actors, an empty id, a receiver that does not
// exist) and dropped with a warning instead of reaching the bus
class SystemPorts {
 public:
  SystemPorts(System& system, Bus& bus);
  ~SystemPorts();
  SystemPorts(const SystemPorts&) = delete;
  SystemPorts& operator=(const SystemPorts&) = delete;
  void tick(double t);
  const std::vector<std::string>& warnings() const { return warnings_; }

 private:
  class Port;
  void send(MsgType type, const std::string& id, const std::string& from, const std::string& to, const std::string& payload);
  System& system_;
  Bus& bus_;
  std::vector<std::unique_ptr<Port>> ports_;
  SendFn send_fn_;
  std::vector<std::string> warnings_;
};

// a system from a shared library exporting cargotwin_system_v1 (sim/system_c.h), created with the
// configuration (JSON text). Throws std::runtime_error naming the file and what is wrong (cannot
// load, no entry point, incomplete table, ABI version, the library's own error text from create).
std::unique_ptr<System> load_system_library(const std::string& path, const std::string& config_json);

}  // namespace cargotwin::sim
