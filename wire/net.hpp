#pragma once
// The QAK wire's TCP side: listening contexts (the twin standing in for basicrobot24, the
// productservice, the devices) and outgoing connections (the twin as the test actor / the sonar
// emitting to a system's context), all served by one I/O thread over poll(2).
//
// inputs : bytes from TCP peers; lines to send (send(), from any thread, usually the simulation loop).
// outputs: an inbox of Inbound items, drained by the simulation loop (drain(), wait()): every
//          received line that parsed (a QakMsg), every line that did not (a wire_error with the
//          parser's reason), every connection opened, closed or dropped; and a record of every line
//          in and out (take_records()) with its direction, connection and wall time, for the log.
// framing: one message per line; '\n' ends a line, a '\r' before it is dropped; blank lines are
//          skipped (they carry no message). A line longer than max_line_bytes (1 MiB) is a
//          wire_error and its connection is dropped: the twin does not buffer without bound for a
//          peer that never ends its line. A peer that vanishes mid-line loses only that line.
// cost   : a client that connects and never writes costs one pollfd and no timer.
// ids    : every accepted connection gets a fresh ConnId (never reused); an outgoing connection
//          keeps its ConnId across reconnects, so the loop keeps sending to the same id.
// errors : listen() and connect() throw NetError (the text names host:port and what to change);
//          nothing else throws; a peer's misbehaviour is an Inbound item, never an exception.
// time   : wall clock (system_clock), microseconds since the epoch: the wire runs on wall time.
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "wire/qak.hpp"

namespace cargotwin::wire {

using ConnId = std::uint64_t;

struct NetError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct NetLimits {
  std::size_t max_line_bytes = 1u << 20;      // a longer line drops its connection
  std::size_t max_out_bytes = 16u << 20;      // unsent output to a peer that does not read: dropped
  std::size_t max_connections = 256;          // accepted connections over all listeners
  std::size_t max_pending_lines = 10000;      // lines queued on an outgoing connection while it is down
  double reconnect_s = 0.5;                   // an outgoing connection's retry period
};

enum class InboundKind {
  message,   // a line that parsed: msg
  bad_line,  // a line that did not parse: error (a wire_error)
  opened,    // a client connected to a listener / an outgoing connection is up
  closed,    // the peer closed or vanished (reason says if a partial line was lost)
  dropped,   // the twin dropped the connection (reason: a line over the limit, output not read, too many clients)
};
std::string_view to_string(InboundKind k);

struct Inbound {
  InboundKind kind = InboundKind::message;
  ConnId conn = 0;
  int listener = -1;         // the listener it came in on; -1 for an outgoing connection
  std::int64_t wall_us = 0;  // when the I/O thread saw it
  std::string line;          // message / bad_line: the line as received (no '\n', no '\r')
  std::optional<QakMsg> msg; // message
  ParseError error;          // bad_line
  std::string reason;        // closed / dropped / opened: what happened (peer address included)
};

enum class Direction { in, out };
struct WireRecord {
  Direction dir = Direction::in;
  ConnId conn = 0;
  int listener = -1;
  std::int64_t wall_us = 0;
  std::string line;
};

std::int64_t wall_now_us();

class Net {
 public:
  explicit Net(NetLimits limits = {});
  ~Net();  // stops the I/O thread and closes every socket
  Net(const Net&) = delete;
  Net& operator=(const Net&) = delete;

  // listen on host:port (port 0: the system picks a free one; port() tells which). `name` is for
  // the log (e.g. "basicrobot24"). Returns the listener's id.
  int listen(const std::string& host, int port, std::string name);
  int port(int listener) const;

  // an outgoing connection to host:port, (re)connected in the background every reconnect_s until
  // it is up; lines sent while it is down wait (up to max_pending_lines) and go out once it is.
  ConnId connect(const std::string& host, int port, std::string name);
  bool connected(ConnId id) const;

  // queue one line (without '\n') to a connection; false when the id is unknown or closed (or an
  // outgoing connection's pending queue is full). Thread-safe.
  bool send(ConnId id, std::string_view line);
  // close an accepted connection (an outgoing one stops reconnecting)
  void close(ConnId id);

  // everything received since the last drain, in arrival order. Thread-safe.
  std::vector<Inbound> drain();
  // block until the inbox holds something or the timeout passes; true when it holds something
  bool wait(std::chrono::milliseconds timeout);
  // every line in and out since the last call, in order
  std::vector<WireRecord> take_records();

  std::size_t open_connections() const;  // accepted connections now open
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cargotwin::wire
