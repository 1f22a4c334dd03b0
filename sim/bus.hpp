#pragma once
// The message bus: request / reply / dispatch / event between named actors, in simulated time.
//
// inputs : messages sent by actors (and by the scenario's client) through send() and its helpers.
// outputs: each message delivered to its receiver's on_message (events: to every attached actor but
//          the sender), and logged once, at send time, with a global sequence number.
// order  : FIFO by sequence number. deliver() delivers everything queued, including messages sent
//          while delivering, until the queue is empty (bounded: a storm of more than max_per_round
//          messages in one round is a broken invariant and throws).
// time   : the bus does not own time; the engine sets now() before each round.
#include <cstdint>
#include <deque>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace cargotwin::sim {

enum class MsgType { request, reply, dispatch, event };
std::string_view to_string(MsgType t);

struct Message {
  double t = 0.0;         // simulated time of sending, s
  std::uint64_t seq = 0;  // global order, from 1
  MsgType type = MsgType::dispatch;
  std::string id;       // message id, e.g. "load_product"
  std::string from;     // sender actor
  std::string to;       // receiver actor; "none" for events
  std::string payload;  // e.g. "product(17)"
  // the original framework's printed form: msg(ID,TYPE,FROM,TO,PAYLOAD,SEQ)
  std::string qak() const;
};

class Bus;

// An actor: a state machine stepped by a controller. Actors never touch bodies.
class Actor {
 public:
  virtual ~Actor() = default;
  virtual const std::string& name() const = 0;
  virtual void on_message(const Message& m, Bus& bus) = 0;
};

class Bus {
 public:
  void set_now(double t) { now_ = t; }
  double now() const { return now_; }

  // attach an actor (not owned). Actors are addressed by name; names are unique.
  void attach(Actor* a);
  void detach(const std::string& name);
  bool has(const std::string& name) const;

  // log and queue a message; returns its sequence number
  std::uint64_t send(MsgType type, std::string id, std::string from, std::string to, std::string payload);
  std::uint64_t request(std::string id, std::string from, std::string to, std::string payload) {
    return send(MsgType::request, std::move(id), std::move(from), std::move(to), std::move(payload));
  }
  std::uint64_t reply(std::string id, std::string from, std::string to, std::string payload) {
    return send(MsgType::reply, std::move(id), std::move(from), std::move(to), std::move(payload));
  }
  std::uint64_t dispatch(std::string id, std::string from, std::string to, std::string payload) {
    return send(MsgType::dispatch, std::move(id), std::move(from), std::move(to), std::move(payload));
  }
  std::uint64_t emit(std::string id, std::string from, std::string payload) {
    return send(MsgType::event, std::move(id), std::move(from), "none", std::move(payload));
  }

  // deliver every queued message in order (see header comment); returns how many were delivered
  std::size_t deliver();
  bool idle() const { return queue_.empty(); }

  // the log, in sequence order (all of it unless forget() dropped its start); and a hook called
  // for every message as it is logged
  const std::vector<Message>& log() const { return log_; }
  // a run that goes on for hours (`cargotwin serve`, which writes the log to a file as it goes)
  // keeps only the last `keep` messages, once they are delivered; returns how many it dropped now
  std::size_t forget(std::size_t keep);
  std::uint64_t forgotten() const { return forgotten_; }  // messages dropped from the log's start so far
  void on_log(std::function<void(const Message&)> f) { observers_.push_back(std::move(f)); }

  static constexpr std::size_t max_per_round = 100000;

 private:
  double now_ = 0.0;
  std::uint64_t next_seq_ = 1;
  std::vector<Actor*> actors_;  // attach order = event delivery order
  std::deque<std::size_t> queue_;  // indices into log_
  std::vector<Message> log_;
  std::uint64_t forgotten_ = 0;
  std::vector<std::function<void(const Message&)>> observers_;
};

}  // namespace cargotwin::sim
