#include "qakenv/forms.hpp"

#include <algorithm>
#include <map>

namespace cargotwin::qakenv {

using wire::Term;

std::variant<Term, std::string> load_request_content(const wire::Profile& p, const std::string& bus_payload) {
  auto parsed = wire::parse_term(bus_payload);
  if (!std::holds_alternative<Term>(parsed)) return "the bus's load_product payload \"" + bus_payload + "\" is no term";
  // the bus's form is the default profile's (the built-in logic's): product(PID)
  static const wire::Profile canonical = wire::default_profile();
  std::map<std::string, Term> b;
  if (!wire::match(canonical.load_request.payload, std::get<Term>(parsed), {"PID"}, b) || !b.count("PID"))
    return "the bus's load_product payload \"" + bus_payload + "\" is not product(PID)";
  return wire::fill(p.load_request.payload, {{"PID", b["PID"]}});
}

std::variant<BusReply, std::string> judge_load_reply(const wire::Profile& p, const wire::QakMsg& m) {
  if (m.type != sim::MsgType::reply)
    return "the test actor takes only the replies " + p.accepted.name + ": " + wire::print(p.accepted.payload) + " and " + p.refused.name + ": " +
           wire::print(p.refused.payload) + " (the profile " + p.name + "'s); the " + std::string(wire::type_name(m.type)) + " " + m.id +
           " is dropped";
  // loadedProduct(slot(SLOT1)): the reply's name around the payload. Tried first: where the
  // template's functor is the reply's name (accepted(SLOT)), accepted(accepted(slot2)) would
  // otherwise match with the slot "accepted(slot2)"
  if (m.content.is(m.id, 1)) {
    auto inner = wire::load_answer_of(p, m.id, m.content.args[0]);
    if (std::holds_alternative<wire::LoadAnswer>(inner)) return judge_load_reply(p, wire::QakMsg{m.id, m.type, m.sender, m.receiver, m.content.args[0], m.seq});
  }
  auto a = wire::load_answer_of(p, m.id, m.content);
  if (auto* why = std::get_if<std::string>(&a)) return *why + " (profile " + p.name + "); dropped";
  const auto& ans = std::get<wire::LoadAnswer>(a);
  if (ans.accepted) return BusReply{"loadedProduct", "slot(" + ans.slot + ")"};
  return BusReply{"loadRefused", "refused(" + (ans.reason ? std::string(wire::to_string(*ans.reason)) : std::string()) + ")"};
}

std::variant<wire::LedCmd, std::string> led_command(const wire::Profile& p, const wire::QakMsg& m) {
  std::string allowed;
  for (auto c : {wire::LedCmd::on, wire::LedCmd::off, wire::LedCmd::blink}) {
    const auto& f = wire::led_dispatch(p, c);
    allowed += (allowed.empty() ? "" : ", ") + f.name + ": " + wire::print(f.payload);
  }
  if (m.type == sim::MsgType::dispatch && m.receiver == p.led_actor)
    if (auto c = wire::led_cmd_of(p, m.id, m.content)) return *c;
  return "the " + p.led_actor + " takes the dispatches " + allowed + " (profile " + p.name + "); " + wire::print(m) + " is dropped";
}

std::vector<wire::Endpoint> standin_contexts(const wire::Profile& p, const wire::Endpoint& system, const std::vector<int>& own_ports) {
  std::vector<wire::Endpoint> out;
  for (const auto& c : p.contexts) {
    if (c == system || c.port == system.port) continue;  // the system's own context (on any host name)
    if (std::find(own_ports.begin(), own_ports.end(), c.port) != own_ports.end()) continue;
    if (std::any_of(out.begin(), out.end(), [&](const wire::Endpoint& o) { return o.port == c.port; })) continue;
    out.push_back(c);
  }
  return out;
}

}  // namespace cargotwin::qakenv
