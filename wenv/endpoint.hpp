#pragma once
// The WEnv endpoint's sockets: a WebSocket server (any path; WEnv's 8091) and an HTTP server
// (WEnv's 8090: POST /api/move held until the move ends, GET / the page or a pointer to it, GET
// /api/wenv/state the executor's state with the robot's physical pose and the sim times of the
// last moves). Both only move bytes between clients and the Link; the executor does the rest.
//
// libraries: the WebSocket side on Boost.Beast (Debian's libboost-dev, header-only, one io_context
// thread; every session's writes are queued on it), the HTTP side on cpp-httplib (libcpp-httplib-dev,
// as `cargotwin serve`). Loopback by default; when listening on loopback, a browser page of another
// site cannot drive the robot: an HTTP request whose Host is not this server's, and a WebSocket
// handshake with an Origin that is not a loopback page, are refused.
// limits: a frame or body over max_command_bytes is answered with the JSON error; at most
// max_clients WebSocket clients; a client that does not read its messages (more than max_queued
// waiting) is disconnected.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "wenv/link.hpp"

namespace cargotwin::wenv {

struct EndpointOptions {
  std::string host = "127.0.0.1";
  int ws_port = 8091;     // 0 = any free port
  int http_port = 8090;   // 0 = any free port
  std::string page_url;   // GET / on the HTTP port redirects here when set (`serve --wenv`)
  double http_hold_max_s = 900;  // the longest an HTTP move is held (a -1 move waits for an alarm)
};

inline constexpr int max_clients = 16;
inline constexpr std::size_t max_queued = 256;

class Endpoint {
 public:
  Endpoint(std::shared_ptr<Link> link, EndpointOptions o);
  ~Endpoint();
  Endpoint(const Endpoint&) = delete;
  Endpoint& operator=(const Endpoint&) = delete;
  // binds both ports and starts serving on threads of its own; throws std::runtime_error naming the
  // port that cannot be bound
  void start();
  void stop();
  int ws_port() const;
  int http_port() const;
  // for messages on stdout: "ws://127.0.0.1:8091/ and http://127.0.0.1:8090/"
  std::string describe() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

bool is_loopback_host(const std::string& host);

}  // namespace cargotwin::wenv
