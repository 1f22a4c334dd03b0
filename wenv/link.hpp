#pragma once
// The hand-over between the socket threads (WebSocket, HTTP) and the simulation loop. The sockets
// push what clients sent; the executor takes it at its controller tick, in arrival order, and
// answers through the link: a status goes to every WebSocket client, an HTTP move's final answer to
// the request waiting for it. The link outlives any one executor (`serve` builds its run anew on a
// reset), so the servers hold the link, never the executor.
//
// threads: every member is safe to call from any thread. The inbox is bounded (max_inbox): a flood
// beyond it is refused at the socket (answered with the JSON error, logged when the executor runs).
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

namespace cargotwin::wenv {

enum class Origin { websocket, http };
const char* to_string(Origin o);

// an HTTP request held until its move ends
class Waiter {
 public:
  void answer(const std::string& text);
  // the answer, or nullopt after timeout_s of wall time
  std::optional<std::string> wait(double timeout_s);

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  std::optional<std::string> answer_;
};

struct Incoming {
  enum Kind { text, binary, disconnect } kind = text;
  Origin origin = Origin::websocket;
  std::uint64_t client = 0;         // the WebSocket connection (0 for HTTP)
  std::string body;                 // the frame or the request body (binary: its size only is used)
  std::shared_ptr<Waiter> waiter;   // HTTP only
};

class Link {
 public:
  static constexpr std::size_t max_inbox = 64;

  // false when the inbox is full (the caller answers the client itself)
  bool push(Incoming in);
  std::vector<Incoming> take();
  std::size_t refused() const;  // pushes refused so far (the executor logs the count when it grows)

  // the WebSocket side: to every client, or to one
  void set_websocket(std::function<void(const std::string&)> broadcast, std::function<void(std::uint64_t, const std::string&)> unicast);
  void broadcast(const std::string& text) const;
  void send_to(std::uint64_t client, const std::string& text) const;

  // what GET /api/wenv/state shows: written by the executor each tick
  void publish(std::string state_json);
  std::string state() const;

 private:
  mutable std::mutex mu_;
  std::deque<Incoming> inbox_;
  std::size_t refused_ = 0;
  std::function<void(const std::string&)> broadcast_;
  std::function<void(std::uint64_t, const std::string&)> unicast_;
  std::string state_ = "{}";
};

}  // namespace cargotwin::wenv
