// fuzz target: message payloads, as the actors receive them.
// Each input line is one message: its first byte picks the message id (and so the receiver), the
// rest is the payload. The lines go through a bus to productservice, cargoservice and the LED, in
// order, with time advancing, so sequences of messages (a load request, a forged answer, a fault)
// are explored too. Checked on the way: sim::parse_term's round trip (a term that parses prints
// back to the same text) and the hold's invariants (load within MaxLoad and equal to the stored
// weights; no slot reserved twice).
#include <cstddef>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <string>
#include <vector>

#include "hold/cargoservice.hpp"
#include "hold/layout.hpp"
#include "hold/led.hpp"
#include "hold/productservice.hpp"
#include "sim/bus.hpp"
#include "sim/term.hpp"

namespace {

using namespace cargotwin;

// receives replies and events, answers nothing
class Sink : public sim::Actor {
 public:
  explicit Sink(std::string n) : name_(std::move(n)) {}
  const std::string& name() const override { return name_; }
  void on_message(const sim::Message&, sim::Bus&) override {}

 private:
  std::string name_;
};

struct Kind {
  sim::MsgType type;
  const char* id;
  const char* from;
  const char* to;
};
const Kind k_kinds[] = {
    {sim::MsgType::request, "createProduct", "client", "productservice"},
    {sim::MsgType::request, "getProduct", "client", "productservice"},
    {sim::MsgType::request, "deleteProduct", "client", "productservice"},
    {sim::MsgType::request, "getAllProducts", "client", "productservice"},
    {sim::MsgType::request, "load_product", "client", "cargoservice"},
    {sim::MsgType::reply, "getProductAnswer", "productservice", "cargoservice"},
    {sim::MsgType::reply, "movedProduct", "cargorobot", "cargoservice"},
    {sim::MsgType::reply, "moveProductFailed", "cargorobot", "cargoservice"},
    {sim::MsgType::event, "container_trigger", "sonar", "none"},
    {sim::MsgType::event, "container_absence", "sonar", "none"},
    {sim::MsgType::event, "sonar_error", "sonar", "none"},
    {sim::MsgType::event, "problem_solved", "sonar", "none"},
    {sim::MsgType::event, "led_changed", "cargoservice", "none"},
};
constexpr std::size_t k_nkinds = sizeof k_kinds / sizeof k_kinds[0];

void check_term(const std::string& payload) {
  const auto t = sim::parse_term(payload);
  (void)sim::first_arg(payload);
  if (!t) return;
  if (t->functor.empty()) __builtin_trap();
  const bool bare = payload.find('(') == std::string::npos;
  const std::string back = bare ? t->functor : sim::make_term(t->functor, t->args);
  if (back != payload) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<std::string> lines;
  std::size_t start = 0;
  while (start <= text.size() && lines.size() < 64) {
    const auto nl = text.find('\n', start);
    lines.push_back(text.substr(start, nl == std::string::npos ? std::string::npos : nl - start));
    if (nl == std::string::npos) break;
    start = nl + 1;
  }

  static const auto layout = hold::builtin_layout("tf25");  // parsed once: only the actors are fresh per input
  hold::CargoConfig cfg;
  cfg.max_load_kg = 500;
  hold::ProductService ps({{17, "p17", 170}, {20, "p20", 200}, {99, "heavy", 600}});
  hold::CargoService cs(layout, cfg);
  hold::Led led;
  Sink client("client"), robot("cargorobot"), sonar("sonar");
  sim::Bus bus;
  for (sim::Actor* a : std::initializer_list<sim::Actor*>{&ps, &cs, &led, &client, &robot, &sonar}) bus.attach(a);

  double t = 0;
  for (const auto& line : lines) {
    if (line.empty()) continue;
    const Kind& k = k_kinds[static_cast<unsigned char>(line[0]) % k_nkinds];
    const std::string payload = line.substr(1);
    check_term(payload);
    t += 0.5;
    bus.set_now(t);
    bus.send(k.type, k.id, k.from, k.to, payload);
    bus.deliver();
    cs.tick(t, bus);
    bus.deliver();

    // the hold's invariants hold whatever the messages said
    double stored = 0;
    int reserved = 0;
    for (const auto& s : cs.slots()) {
      if (s.status == hold::SlotStatus::occupied) stored += s.weight_kg;
      if (s.status == hold::SlotStatus::reserved) ++reserved;
    }
    if (cs.current_load_kg() > cfg.max_load_kg + 1e-9) __builtin_trap();
    if (stored != cs.current_load_kg() && std::abs(stored - cs.current_load_kg()) > 1e-6) __builtin_trap();
    if (reserved > 1) __builtin_trap();
  }
  return 0;
}
