#include "hold/cargoservice.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <stdexcept>
#include <string_view>

#include <nlohmann/json.hpp>

#include "hold/productservice.hpp"
#include "sim/term.hpp"

namespace cargotwin::hold {

namespace {

constexpr double time_eps = 1e-9;  // s

// natural order: runs of digits compare by value, everything else by character
bool natural_less(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    const bool da = std::isdigit(static_cast<unsigned char>(a[i])) != 0;
    const bool db = std::isdigit(static_cast<unsigned char>(b[j])) != 0;
    if (da && db) {
      std::size_t ie = i, je = j;
      while (ie < a.size() && std::isdigit(static_cast<unsigned char>(a[ie]))) ++ie;
      while (je < b.size() && std::isdigit(static_cast<unsigned char>(b[je]))) ++je;
      // compare by value: strip leading zeros, then by length, then by digits
      std::string_view na(a.data() + i, ie - i), nb(b.data() + j, je - j);
      while (na.size() > 1 && na.front() == '0') na.remove_prefix(1);
      while (nb.size() > 1 && nb.front() == '0') nb.remove_prefix(1);
      if (na.size() != nb.size()) return na.size() < nb.size();
      if (na != nb) return na < nb;
      i = ie;
      j = je;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

// the JSON inside "product(...)": taken whole (it holds commas), single quotes dropped
std::string inner_text(std::string_view payload) {
  const auto open = payload.find('(');
  const auto close = payload.rfind(')');
  if (open == std::string_view::npos || close == std::string_view::npos || close <= open) return "";
  std::string_view s = payload.substr(open + 1, close - open - 1);
  if (s.size() >= 2 && s.front() == '\'' && s.back() == '\'') s = s.substr(1, s.size() - 2);
  return std::string(s);
}

// a PID: an integer > 0, nothing else in the text
int parse_pid(const std::string& text) {
  int v = 0;
  const auto r = std::from_chars(text.data(), text.data() + text.size(), v);
  if (r.ec != std::errc() || r.ptr != text.data() + text.size() || v <= 0) return 0;
  return v;
}

}  // namespace

CargoService::CargoService(const LayoutDef& layout, CargoConfig cfg) : cfg_(std::move(cfg)) {
  if (!(cfg_.max_load_kg > 0.0)) throw std::invalid_argument("cargoservice: max_load_kg must be > 0 kg");
  if (!(cfg_.product_timeout_s > 0.0)) throw std::invalid_argument("cargoservice: product_timeout_s must be > 0 s");
  for (const auto& s : layout.slots)
    if (!s.permanently_full) slots_.push_back(SlotState{s.name, SlotStatus::free, std::nullopt, 0.0});
  std::stable_sort(slots_.begin(), slots_.end(),
                   [](const SlotState& a, const SlotState& b) { return natural_less(a.name, b.name); });
}

std::map<std::string, std::optional<int>> CargoService::slot_pids() const {
  std::map<std::string, std::optional<int>> m;
  for (const auto& s : slots_) m[s.name] = s.status == SlotStatus::occupied ? s.pid : std::nullopt;
  return m;
}

const RequestState* CargoService::current() const { return current_ ? &requests_[*current_] : nullptr; }

SlotState* CargoService::find_slot(const std::string& name) {
  for (auto& s : slots_)
    if (s.name == name) return &s;
  return nullptr;
}

void CargoService::set_slot(SlotState& s, SlotStatus st, std::optional<int> pid, double w, sim::Bus& bus) {
  s.status = st;
  s.pid = pid;
  s.weight_kg = w;
  bus.emit("slot_changed", name_, sim::make_term("slot_changed", {s.name, to_string(st)}));
}

void CargoService::publish_all(sim::Bus& bus) const {
  for (const auto& s : slots_) bus.emit("slot_changed", name_, sim::make_term("slot_changed", {s.name, to_string(s.status)}));
  bus.emit("sonar_changed", name_, sim::make_term("sonar_changed", {sonar_ok_ ? "ok" : "fault"}));
  bus.emit("led_changed", name_, sim::make_term("led_changed", {led_on_ ? "on" : "off"}));
}

void CargoService::on_message(const sim::Message& m, sim::Bus& bus) {
  if (m.id == "load_product" && m.type == sim::MsgType::request) {
    on_load_request(m, bus);
  } else if (m.id == "getProductAnswer") {
    on_product_answer(m, bus);
  } else if (m.id == "movedProduct") {
    on_moved(m, bus, true);
  } else if (m.id == "moveProductFailed") {
    on_moved(m, bus, false);
  } else if (m.id == "container_trigger") {
    present_ = true;
    maybe_move(bus);
  } else if (m.id == "container_absence") {
    present_ = false;
    left_pid_.reset();  // the port is empty: whatever comes next is new
  } else if (m.id == "sonar_error") {
    if (stopped_) return;  // already stopped: one stop per fault
    const std::string cause = sim::first_arg(m.payload);
    stopped_ = true;
    led_on_ = true;
    sonar_ok_ = false;
    bus.emit("stop", name_, sim::make_term("stop", {cause}));
    bus.emit("led_changed", name_, sim::make_term("led_changed", {"on"}));
    bus.dispatch("led", name_, cfg_.led, sim::make_term("led", {"on"}));
    bus.emit("sonar_changed", name_, sim::make_term("sonar_changed", {"fault"}));
  } else if (m.id == "problem_solved") {
    if (!stopped_) return;
    const std::string cause = sim::first_arg(m.payload);
    stopped_ = false;
    led_on_ = false;
    sonar_ok_ = true;
    bus.emit("led_changed", name_, sim::make_term("led_changed", {"off"}));
    bus.dispatch("led", name_, cfg_.led, sim::make_term("led", {"off"}));
    bus.emit("sonar_changed", name_, sim::make_term("sonar_changed", {"ok"}));
    bus.emit("resume", name_, sim::make_term("resume", {cause}));
    // what waited for the stop to end goes on: the accepted request's move, or the next look-up
    maybe_move(bus);
    try_start(bus);
  }
}

void CargoService::on_load_request(const sim::Message& m, sim::Bus& bus) {
  RequestState r;
  r.seq = m.seq;
  r.pid = parse_pid(sim::first_arg(m.payload));
  r.client = m.from;
  r.t_request = m.t;
  r.waiting = Waiting::queued;
  requests_.push_back(std::move(r));
  queue_.push_back(requests_.size() - 1);
  try_start(bus);
}

void CargoService::try_start(sim::Bus& bus) {
  // decided one at a time, in arrival order, never while stopped
  if (current_ || stopped_ || queue_.empty()) return;
  current_ = queue_.front();
  queue_.pop_front();
  RequestState& r = requests_[*current_];
  // no PID to look up: rejected at once (finish() then starts the next one)
  if (r.pid <= 0) return reject(r, "unknown_product", bus);
  r.waiting = Waiting::product_lookup;
  lookup_t0_ = bus.now();
  bus.request("getProduct", name_, cfg_.productservice, sim::make_term("product", {std::to_string(r.pid)}));
}

void CargoService::on_product_answer(const sim::Message& m, sim::Bus& bus) {
  if (!current_) return;
  RequestState& r = requests_[*current_];
  if (r.waiting != Waiting::product_lookup) return;

  const auto j = nlohmann::json::parse(inner_text(m.payload), nullptr, false);
  int pid = 0;
  double weight = 0.0;
  if (j.is_object() && j.contains("productId") && j["productId"].is_number_integer() && j.contains("weight") &&
      j["weight"].is_number()) {
    // a productId outside int is about no product of ours (-1), never cut down to one that is
    pid = json_fits_int(j["productId"]) ? j["productId"].get<int>() : -1;
    weight = j["weight"].get<double>();
  }
  // an answer about another product is a late one for an earlier, timed-out look-up
  if (pid != 0 && pid != r.pid) return;

  // the rules, in order
  if (pid == 0 || !(weight > 0.0)) return reject(r, "unknown_product", bus);
  if (load_kg_ + weight > cfg_.max_load_kg) return reject(r, "overweight", bus);
  SlotState* slot = nullptr;
  for (auto& s : slots_)
    if (s.status == SlotStatus::free) {
      slot = &s;
      break;
    }
  if (!slot) return reject(r, "hold_full", bus);

  // accepted: reserve, answer, then wait for the container
  r.weight_kg = weight;
  r.slot = slot->name;
  r.t_decided = bus.now();
  r.waiting = Waiting::waiting_container;
  set_slot(*slot, SlotStatus::reserved, r.pid, weight, bus);
  bus.reply("loadedProduct", name_, r.client, sim::make_term("slot", {r.slot}));
  maybe_move(bus);
}

void CargoService::maybe_move(sim::Bus& bus) {
  if (!current_ || stopped_ || !present_) return;
  RequestState& r = requests_[*current_];
  if (r.waiting != Waiting::waiting_container) return;
  // the container at the port was left there for another product: not this request's
  if (left_pid_ && *left_pid_ != r.pid) return;
  r.waiting = Waiting::moving;
  bus.request("move_product", name_, cfg_.cargorobot, sim::make_term("product", {r.slot}));
}

void CargoService::on_moved(const sim::Message& m, sim::Bus& bus, bool ok) {
  if (!current_) return;
  RequestState& r = requests_[*current_];
  if (r.waiting != Waiting::moving) return;
  SlotState* slot = find_slot(r.slot);
  if (!slot) throw std::logic_error("cargoservice: request holds slot '" + r.slot + "' that is not in the hold");
  if (ok) {
    // stored: the slot holds the product and the load grows by its weight
    load_kg_ += r.weight_kg;
    set_slot(*slot, SlotStatus::occupied, r.pid, r.weight_kg, bus);
    r.outcome = Outcome::loaded;
  } else {
    // not stored: the reservation goes back
    set_slot(*slot, SlotStatus::free, std::nullopt, 0.0, bus);
    r.outcome = Outcome::failed;
    r.reason = sim::first_arg(m.payload);
    if (r.reason.empty()) r.reason = "move_failed";
  }
  finish(bus);
}

void CargoService::reject(RequestState& r, const std::string& reason, sim::Bus& bus) {
  r.outcome = Outcome::rejected;
  r.reason = reason;
  r.t_decided = bus.now();
  bus.reply("loadRefused", name_, r.client, sim::make_term("refused", {reason}));
  finish(bus);
}

void CargoService::finish(sim::Bus& bus) {
  RequestState& r = requests_[*current_];
  // a container still at the port after a request that did not take it is that request's
  const bool taken = r.outcome == Outcome::loaded || r.reason.ends_with("_carrying");
  if (present_ && !taken && r.pid > 0) left_pid_ = r.pid;
  else if (r.outcome == Outcome::loaded) left_pid_.reset();
  r.t_done = bus.now();
  r.waiting.reset();
  current_.reset();
  try_start(bus);
}

void CargoService::tick(double t, sim::Bus& bus) {
  if (!current_) return;
  RequestState& r = requests_[*current_];
  if (r.waiting == Waiting::product_lookup && t - lookup_t0_ >= cfg_.product_timeout_s - time_eps)
    reject(r, "productservice_unavailable", bus);
}

}  // namespace cargotwin::hold
