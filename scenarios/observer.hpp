#pragma once
// The observer's view of the hold: what the report, the expectations, the HUD and `serve` know about
// the requests and the slots. It reads only what crosses the line between the twin and the system
// under test (every message, as logged by the bus) and the physical world; never a system's insides,
// so it judges the built-in cargo logic, a cargo-level library or a team's program the same way.
//
// A request (load_product from the test actor) is judged:
//   - rejected: the reply loadRefused: refused(R), with reason R;
//   - accepted: the reply loadedProduct: slot(S) (replies are matched to the requester's oldest
//     unanswered request: the system decides them one at a time, in arrival order);
//   - loaded: accepted, and a container of its PID comes to rest in S (t_done: that controller tick);
//   - failed: accepted, and the system frees S (slot_changed(S,free)) before the container is in it;
//     the reason is what the environment last saw go wrong for it, outside a stop (an alarm until
//     its resume): a failed moverobot (path_blocked_to_ioport / path_blocked_to_slot, the way HOME
//     does not count), a failed turn (turn_failed_at_ioport / _at_slot), a failed take
//     (no_container_at_ioport) or release (release_failed), "_carrying" when the robot held a
//     container then; with none of those, robot_loaded when the robot holds another container, else
//     not_stored;
//   - pending at the end, with what was last seen: queued, product_lookup (a getProduct for its PID
//     went out), waiting_container (accepted), moving (a moverobot went out since).
// The slots: occupied (a container rests in it: physical truth), reserved (an accepted request holds
// it, or the system said slot_changed(S,reserved|occupied) with nothing in it), free.
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "hold/hold_world.hpp"
#include "hold/layout.hpp"
#include "scenarios/run_record.hpp"
#include "sim/bus.hpp"
#include "sim/scene.hpp"

namespace cargotwin::scenarios {

using hold::Waiting;  // what a pending request waits for (hold/request.hpp)

enum class FailCause { path_blocked_to_ioport, path_blocked_to_slot, turn_failed_at_ioport, turn_failed_at_slot,
                       no_container_at_ioport, release_failed, robot_loaded, not_stored };
const char* to_string(FailCause c);


class Observer {
 public:
  // weight_of: a product's weight as the twin knows it (for the HUD's reserved slots), 0 if unknown
  Observer(const hold::LayoutDef& layout, const hold::HoldWorld& world, std::function<double(int)> weight_of);

  void on_message(const sim::Message& m);  // every message, as it is logged
  void on_tick(double t);                  // after every controller tick: the physical judgement

  const std::vector<InvariantViolation>& violations() const { return violations_; }
  // the requests as records (ids from the runner's map of load_product seq -> action id)
  std::vector<RequestRecord> records(const std::map<std::uint64_t, std::string>& ids) const;
  bool all_ended() const;
  // the PID deliver_container uses by default: the accepted request still waiting, else the oldest
  // pending one; 0 when none
  int pid_to_deliver() const;
  // what the system last said about each slot (slot_changed(S, free|reserved|occupied)); a slot
  // it said nothing (or something else) about is not in the map
  const std::map<std::string, sim::SlotStatus>& claims() const { return claims_; }
  std::optional<int> reserved_pid(const std::string& slot) const;
  std::vector<sim::HudSlot> slots() const;
  double load_kg() const;  // physical: the stored containers' mass
  std::string robot_task() const;

 private:
  struct Req {
    std::uint64_t seq = 0;
    int pid = 0;
    std::string requester;
    double t_request = 0, t_decided = -1, t_done = -1;
    Outcome outcome = Outcome::pending;
    Waiting waiting = Waiting::queued;
    bool answered = false;
    std::string slot, reason;
    std::optional<std::string> failure;  // the latest environment failure since it was accepted
  };
  Req* oldest_unanswered(const std::string& requester);
  void fail(Req& r, double t);

  const hold::LayoutDef& L_;
  const hold::HoldWorld& hw_;
  std::function<double(int)> weight_of_;
  std::vector<Req> reqs_;
  std::map<std::string, sim::SlotStatus> claims_;
  std::vector<InvariantViolation> violations_;
  bool stopped_ = false;                 // between an alarm and its resume
  std::optional<robot::GridCell> move_target_;  // of the latest moverobot
  std::string last_command_;             // the latest request to the motion layer, "" once answered
};

}  // namespace cargotwin::scenarios
