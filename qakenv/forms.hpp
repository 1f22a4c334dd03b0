#pragma once
// The twin's side of a system profile (docs/PROFILES.md): the messages the test actor and the
// devices exchange with an external system, between the bus's canonical forms (what the observer
// and the expectations read: load_product: product(PID), loadedProduct: slot(SLOT1),
// loadRefused: refused(overweight), led: led(on)) and the profile's spelling on the wire; and which
// of the profile's declared contexts the twin only stands in for. Socket-free, physics-free.
//
// inputs : a wire::Profile (wire/profile.hpp, shared with qaksys/), bus payloads, wire messages.
// outputs: wire terms to send, canonical bus replies, or the reason a message is none (the caller
//          logs it as a wire_error and drops the message).
#include <string>
#include <variant>
#include <vector>

#include "wire/profile.hpp"
#include "wire/qak.hpp"

namespace cargotwin::qakenv {

// the bus's load_product payload ("product(17)", as the test actor writes it) as the profile's
// request content (loadreq(17)); or why it has no PID to fill in
std::variant<wire::Term, std::string> load_request_content(const wire::Profile& p, const std::string& bus_payload);

// a canonical reply for the bus: loadedProduct slot(SLOT1) / loadRefused refused(REASON)
struct BusReply {
  std::string id;
  std::string payload;
  bool operator==(const BusReply&) const = default;
};
// what the system's context sent the test actor, judged by the profile: the canonical reply, or
// why it is none (not a reply, another name, a payload not of the template's form, a slot or a
// reason the profile does not map). A content written as the reply's name around the payload
// (loadedProduct(slot(SLOT1)), a QAK Reply declared with its own name as functor) is read too.
std::variant<BusReply, std::string> judge_load_reply(const wire::Profile& p, const wire::QakMsg& m);

// a message to the devices' LED: its command, or why it is none
std::variant<wire::LedCmd, std::string> led_command(const wire::Profile& p, const wire::QakMsg& m);

// the profile's declared contexts the twin must accept TCP on as a stand-in: every one but the
// system's own context (its port) and those on a port the twin already listens on (own_ports: its
// configured ports; 0 = a free one, which excludes nothing), each port once
std::vector<wire::Endpoint> standin_contexts(const wire::Profile& p, const wire::Endpoint& system, const std::vector<int>& own_ports);

}  // namespace cargotwin::qakenv
