#pragma once
// cargoservice: the orchestrator that owns the hold's state (docs/SYSTEM.md, "The parts"), as a bus actor "cargoservice".
//
// inputs:
//   request  load_product: product(PID)            from any client; the replies go back to msg.from
//   reply    getProductAnswer: product(JSON)       from productservice
//   reply    movedProduct: result(SLOT)            from cargorobot
//   reply    moveProductFailed: fail(REASON)       from cargorobot
//   event    container_trigger(D) / container_absence(D)   from the sonar: the only source of presence
//   event    sonar_error(CAUSE) / problem_solved(CAUSE)     from the sonar
//   tick(t, bus)                                   from the controller, at its period: the product
//                                                  look-up timeout is checked there
// outputs:
//   reply    loadedProduct: slot(SLOT) | loadRefused: refused(REASON)   to the client
//            REASON in unknown_product, overweight, hold_full, productservice_unavailable
//   request  getProduct: product(PID)              to productservice
//   request  move_product: product(SLOT)           to cargorobot
//   event    slot_changed(SLOT,free|reserved|occupied)   on every change of a slot
//   event    stop(CAUSE), led_changed(on) + dispatch led(on) to led, sonar_changed(fault)
//                                                  on sonar_error (in this order)
//   event    led_changed(off) + dispatch led(off) to led, sonar_changed(ok), resume(CAUSE)
//                                                  on problem_solved (in this order)
// units  : kg, s. period: tick() at the controller's period (the timeout's resolution).
//
// One request at a time: a load_product is queued in arrival order and decided (look-up, then the
// rules unknown_product -> overweight -> hold_full) only when every earlier one has ended. Accepted:
// the first free assignable slot in name order is reserved (slot_changed then loadedProduct), then
// it waits for the container (presence remembered even if the trigger came before), then asks
// cargorobot. movedProduct: the slot becomes occupied and the load grows; moveProductFailed: the
// reservation is released and the request ends failed with cargorobot's reason.
// While stopped (between sonar_error and problem_solved) nothing new starts: no look-up of a queued
// request and no move_product. A look-up already running may still be answered and decided.
//
// A container left at the port by a request that did not take it (rejected, or failed before the
// robot took it: path_blocked_to_ioport, turn_failed_at_ioport, robot_loaded, ...) is taken to be
// that request's product. The sonar cannot tell containers apart, so a later request for another
// PID does not carry it away under its own name (its weight would be booked wrongly): it waits
// (waiting_container) until the port has been seen empty (container_absence) and a container comes
// again. A later request for the same PID (a retry) uses it at once.
//
// "Name order" is natural order (digit runs compare as numbers: SLOT2 < SLOT10).
// Look-up answers are matched by productId: an answer for another PID (a late one) is ignored; the
// wrong product (productId 0), or an answer whose JSON does not parse, means unknown_product.
// A PID that is not an integer > 0 is rejected as unknown_product without asking productservice.
#include <deque>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "hold/layout.hpp"
#include "hold/request.hpp"
#include "sim/bus.hpp"
#include "sim/scene.hpp"

namespace cargotwin::hold {

struct CargoConfig {
  double max_load_kg = 500.0;
  double product_timeout_s = 5.0;  // look-up without answer for this long -> productservice_unavailable
  std::string productservice = "productservice";
  std::string cargorobot = "cargorobot";
  std::string led = "led";         // the LED device: led(on) / led(off) dispatches
};

// the slot statuses of the HUD (the built-in logic never uses full: a permanently full slot is not
// among its slots); slot_changed(S, STATUS) spells them with sim::to_string
using sim::SlotStatus;

struct SlotState {
  std::string name;
  SlotStatus status = SlotStatus::free;
  std::optional<int> pid;  // reserved for / stored
  double weight_kg = 0.0;  // of that product
};

// one load_product request, from arrival to its end
struct RequestState {
  std::uint64_t seq = 0;      // bus sequence number of the load_product message
  int pid = 0;                // 0 when the payload held no valid PID
  std::string client;         // who asked (the replies go there)
  Outcome outcome = Outcome::pending;
  std::string reason;         // rejection or failure reason, "" otherwise
  std::string slot;           // reserved/assigned slot, "" if none
  double weight_kg = 0.0;     // known after the look-up
  double t_request = 0.0;     // s
  double t_decided = -1.0;    // accepted or rejected; -1 while not decided
  double t_done = -1.0;       // ended (any outcome); -1 while pending
  std::optional<Waiting> waiting;  // pending only; nullopt once ended
};

class CargoService : public sim::Actor {
 public:
  // the assignable slots are the layout's slots that are not permanently_full, in name order.
  // throws std::invalid_argument when max_load_kg or product_timeout_s is not > 0
  explicit CargoService(const LayoutDef& layout, CargoConfig cfg = {});

  const std::string& name() const override { return name_; }
  void on_message(const sim::Message& m, sim::Bus& bus) override;
  // checks the product look-up timeout (t in s, the controller's time)
  void tick(double t, sim::Bus& bus);
  // emits the whole state (every slot_changed, sonar_changed, led_changed) for a GUI that joins late
  void publish_all(sim::Bus& bus) const;

  // the hold, for the runner, the HUD and the invariant checks
  const std::vector<SlotState>& slots() const { return slots_; }           // assignable, name order
  std::map<std::string, std::optional<int>> slot_pids() const;            // occupied slots -> PID
  double current_load_kg() const { return load_kg_; }
  bool led_on() const { return led_on_; }
  bool stopped() const { return stopped_; }
  bool sonar_ok() const { return sonar_ok_; }
  bool container_present() const { return present_; }
  // the PID of a container left at the port by a request that ended without it, if any
  std::optional<int> left_at_port() const { return left_pid_; }
  const CargoConfig& config() const { return cfg_; }

  // every request in arrival order, and the one in progress (nullptr if none)
  const std::vector<RequestState>& requests() const { return requests_; }
  const RequestState* current() const;

 private:
  void on_load_request(const sim::Message& m, sim::Bus& bus);
  void on_product_answer(const sim::Message& m, sim::Bus& bus);
  void on_moved(const sim::Message& m, sim::Bus& bus, bool ok);
  void try_start(sim::Bus& bus);
  void maybe_move(sim::Bus& bus);
  void reject(RequestState& r, const std::string& reason, sim::Bus& bus);
  void finish(sim::Bus& bus);
  void set_slot(SlotState& s, SlotStatus st, std::optional<int> pid, double w, sim::Bus& bus);
  SlotState* find_slot(const std::string& name);

  std::string name_ = "cargoservice";
  CargoConfig cfg_;
  std::vector<SlotState> slots_;
  double load_kg_ = 0.0;
  bool stopped_ = false;
  bool led_on_ = false;
  bool sonar_ok_ = true;
  bool present_ = false;                 // a container is at the IOPort, as the sonar last said
  std::optional<int> left_pid_;          // the PID whose container was left at the port (see above)
  std::vector<RequestState> requests_;
  std::deque<std::size_t> queue_;        // indices into requests_, arrival order
  std::optional<std::size_t> current_;   // index into requests_
  double lookup_t0_ = 0.0;               // when the current look-up was sent, s
};

}  // namespace cargotwin::hold
