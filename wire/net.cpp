#include "wire/net.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <thread>

namespace cargotwin::wire {

std::string_view to_string(InboundKind k) {
  switch (k) {
    case InboundKind::message: return "message";
    case InboundKind::bad_line: return "bad_line";
    case InboundKind::opened: return "opened";
    case InboundKind::closed: return "closed";
    case InboundKind::dropped: return "dropped";
  }
  return "message";
}

std::int64_t wall_now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
}

namespace {

void set_nonblocking(int fd) {
  const int fl = fcntl(fd, F_GETFL, 0);
  fcntl(fd, F_SETFL, fl | O_NONBLOCK);
  fcntl(fd, F_SETFD, FD_CLOEXEC);
}

std::string errno_text(int e) { return std::strerror(e); }

// host:port -> the first IPv4/IPv6 address; throws NetError naming what to fix
sockaddr_storage resolve(const std::string& host, int port, bool passive, socklen_t& len) {
  if (port < 0 || port > 65535) throw NetError("port " + std::to_string(port) + " is out of range; use 0..65535 (0: pick a free one)");
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  if (passive) hints.ai_flags = AI_PASSIVE;
  addrinfo* res = nullptr;
  const std::string service = std::to_string(port);
  const int rc = getaddrinfo(host.empty() ? nullptr : host.c_str(), service.c_str(), &hints, &res);
  if (rc != 0 || !res)
    throw NetError("cannot resolve host '" + host + "': " + gai_strerror(rc) + "; use a name or address such as localhost or 127.0.0.1");
  sockaddr_storage ss{};
  std::memcpy(&ss, res->ai_addr, res->ai_addrlen);
  len = res->ai_addrlen;
  freeaddrinfo(res);
  return ss;
}

std::string peer_text(const sockaddr_storage& ss) {
  char host[INET6_ADDRSTRLEN] = "?";
  int port = 0;
  if (ss.ss_family == AF_INET) {
    const auto* a = reinterpret_cast<const sockaddr_in*>(&ss);
    inet_ntop(AF_INET, &a->sin_addr, host, sizeof host);
    port = ntohs(a->sin_port);
  } else if (ss.ss_family == AF_INET6) {
    const auto* a = reinterpret_cast<const sockaddr_in6*>(&ss);
    inet_ntop(AF_INET6, &a->sin6_addr, host, sizeof host);
    port = ntohs(a->sin6_port);
  }
  return std::string(host) + ":" + std::to_string(port);
}

}  // namespace

struct Net::Impl {
  struct Listener {
    int fd = -1;
    int port = 0;
    std::string name;
  };
  struct Conn {
    ConnId id = 0;
    int fd = -1;
    int listener = -1;  // -1: outgoing
    std::string peer;   // host:port, for the log
    std::string in;     // bytes received, not yet a whole line
    std::size_t scanned = 0;  // in[0, scanned) holds no '\n'
    std::string out;    // bytes to write
    // outgoing only
    bool outgoing = false;
    bool connecting = false;  // a non-blocking connect is under way
    bool up = false;
    bool stopped = false;     // close() was called: no more reconnects
    sockaddr_storage addr{};
    socklen_t addr_len = 0;
    std::string name;
    std::int64_t retry_at_us = 0;
    std::deque<std::string> pending;  // lines sent while down
  };

  NetLimits lim;
  mutable std::mutex mu;
  std::condition_variable cv;
  std::vector<Listener> listeners;
  std::map<ConnId, Conn> conns;
  ConnId next_id = 1;
  std::vector<Inbound> inbox;
  std::vector<WireRecord> records;
  int wake_r = -1, wake_w = -1;
  std::atomic<bool> stopping{false};
  std::thread io;

  explicit Impl(NetLimits l) : lim(l) {
    int p[2];
    if (pipe(p) != 0) throw NetError("cannot create the I/O thread's wake-up pipe: " + errno_text(errno));
    wake_r = p[0];
    wake_w = p[1];
    set_nonblocking(wake_r);
    set_nonblocking(wake_w);
    io = std::thread([this] { loop(); });
  }

  void wake() {
    const char c = 1;
    [[maybe_unused]] const auto n = ::write(wake_w, &c, 1);  // a full pipe already wakes the thread
  }

  void push(Inbound in) {
    inbox.push_back(std::move(in));
    cv.notify_all();
  }

  void record(Direction d, const Conn& c, std::string line, std::int64_t t) {
    records.push_back({d, c.id, c.listener, t, std::move(line)});
  }

  // queue a line on a live socket (the caller holds mu)
  void enqueue(Conn& c, std::string_view line, std::int64_t t) {
    c.out.append(line);
    c.out += '\n';
    record(Direction::out, c, std::string(line), t);
  }

  // a connection ends: an accepted one is erased; an outgoing one waits for its next retry
  void end_conn(Conn& c, InboundKind kind, std::string reason) {
    if (c.fd >= 0) ::close(c.fd);
    c.fd = -1;
    const bool was_up = !c.outgoing || c.up;
    if (was_up || kind == InboundKind::dropped) {
      Inbound e;
      e.kind = kind;
      e.conn = c.id;
      e.listener = c.listener;
      e.wall_us = wall_now_us();
      e.reason = std::move(reason);
      push(std::move(e));
    }
    c.in.clear();
    c.scanned = 0;
    c.out.clear();
    c.up = c.connecting = false;
    if (c.outgoing) c.retry_at_us = wall_now_us() + static_cast<std::int64_t>(lim.reconnect_s * 1e6);
  }

  std::string lost_text(const Conn& c) const {
    return c.in.empty() ? std::string() : "; a partial line of " + std::to_string(c.in.size()) + " bytes (no newline yet) is lost";
  }

  // whole lines out of c.in; false when the connection was dropped
  bool split_lines(Conn& c) {
    const std::int64_t t = wall_now_us();
    std::size_t start = 0;
    for (;;) {
      const auto nl = c.in.find('\n', std::max(start, c.scanned));
      if (nl == std::string::npos) break;
      std::string_view line(c.in.data() + start, nl - start);
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      if (line.size() > lim.max_line_bytes) {
        end_conn(c, InboundKind::dropped, "a line of " + std::to_string(line.size()) + " bytes, over the limit of " +
                                              std::to_string(lim.max_line_bytes) + " bytes; the connection is dropped (" + c.peer + ")");
        return false;
      }
      start = nl + 1;
      c.scanned = start;
      if (line.find_first_not_of(" \t") == std::string_view::npos) continue;  // a blank line carries no message
      record(Direction::in, c, std::string(line), t);
      Inbound e;
      e.conn = c.id;
      e.listener = c.listener;
      e.wall_us = t;
      e.line = std::string(line);
      auto parsed = parse_line(line);
      if (auto* m = std::get_if<QakMsg>(&parsed)) {
        e.kind = InboundKind::message;
        e.msg = std::move(*m);
      } else {
        e.kind = InboundKind::bad_line;
        e.error = std::get<ParseError>(parsed);
      }
      push(std::move(e));
    }
    c.in.erase(0, start);
    c.scanned = c.in.size();
    if (c.in.size() > lim.max_line_bytes) {
      end_conn(c, InboundKind::dropped, "more than " + std::to_string(lim.max_line_bytes) +
                                            " bytes without a newline; the connection is dropped (" + c.peer + ")");
      return false;
    }
    return true;
  }

  void on_readable(Conn& c) {
    char buf[65536];
    for (;;) {
      const ssize_t n = ::recv(c.fd, buf, sizeof buf, 0);
      if (n > 0) {
        c.in.append(buf, static_cast<std::size_t>(n));
        if (!split_lines(c)) return;
        if (static_cast<std::size_t>(n) < sizeof buf) return;
        continue;
      }
      if (n == 0) {
        end_conn(c, InboundKind::closed, "the peer " + c.peer + " closed the connection" + lost_text(c));
        return;
      }
      if (errno == EINTR) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) return;
      end_conn(c, InboundKind::closed, "the connection to " + c.peer + " failed: " + errno_text(errno) + lost_text(c));
      return;
    }
  }

  void on_writable(Conn& c) {
    while (!c.out.empty()) {
      const ssize_t n = ::send(c.fd, c.out.data(), c.out.size(), MSG_NOSIGNAL);
      if (n > 0) {
        c.out.erase(0, static_cast<std::size_t>(n));
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return;
      end_conn(c, InboundKind::closed, "writing to " + c.peer + " failed: " + errno_text(errno) + lost_text(c));
      return;
    }
  }

  void on_accept(int li) {
    for (;;) {
      sockaddr_storage ss{};
      socklen_t len = sizeof ss;
      const int fd = ::accept(listeners[static_cast<std::size_t>(li)].fd, reinterpret_cast<sockaddr*>(&ss), &len);
      if (fd < 0) return;  // EAGAIN, or a peer that left before being accepted
      set_nonblocking(fd);
      const int one = 1;
      setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
      Conn c;
      c.id = next_id++;
      c.fd = fd;
      c.listener = li;
      c.peer = peer_text(ss);
      std::size_t open = 0;
      for (const auto& [id, k] : conns)
        if (!k.outgoing) ++open;
      if (open >= lim.max_connections) {
        Inbound e;
        e.kind = InboundKind::dropped;
        e.conn = c.id;
        e.listener = li;
        e.wall_us = wall_now_us();
        e.reason = "too many connections (" + std::to_string(lim.max_connections) + " open); " + c.peer + " is closed at once";
        push(std::move(e));
        ::close(fd);
        continue;
      }
      Inbound e;
      e.kind = InboundKind::opened;
      e.conn = c.id;
      e.listener = li;
      e.wall_us = wall_now_us();
      e.reason = c.peer + " connected to " + listeners[static_cast<std::size_t>(li)].name;
      push(std::move(e));
      conns.emplace(c.id, std::move(c));
    }
  }

  void start_connect(Conn& c) {
    const int fd = ::socket(c.addr.ss_family, SOCK_STREAM, 0);
    if (fd < 0) {
      c.retry_at_us = wall_now_us() + static_cast<std::int64_t>(lim.reconnect_s * 1e6);
      return;
    }
    set_nonblocking(fd);
    const int one = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    c.fd = fd;
    const int rc = ::connect(fd, reinterpret_cast<const sockaddr*>(&c.addr), c.addr_len);
    if (rc == 0) {
      connected_now(c);
    } else if (errno == EINPROGRESS) {
      c.connecting = true;
    } else {
      end_conn(c, InboundKind::closed, "");
    }
  }

  void connected_now(Conn& c) {
    c.connecting = false;
    c.up = true;
    const std::int64_t t = wall_now_us();
    Inbound e;
    e.kind = InboundKind::opened;
    e.conn = c.id;
    e.wall_us = t;
    e.reason = "connected to " + c.name + " at " + c.peer;
    push(std::move(e));
    while (!c.pending.empty()) {
      enqueue(c, c.pending.front(), t);
      c.pending.pop_front();
    }
  }

  void loop() {
    std::vector<pollfd> fds;
    std::vector<std::pair<int, ConnId>> who;  // per pollfd: listener index (>=0) or -1 and a conn id
    std::unique_lock<std::mutex> lk(mu);
    while (!stopping) {
      fds.clear();
      who.clear();
      fds.push_back({wake_r, POLLIN, 0});
      who.push_back({-2, 0});
      for (std::size_t i = 0; i < listeners.size(); ++i) {
        if (listeners[i].fd < 0) continue;
        fds.push_back({listeners[i].fd, POLLIN, 0});
        who.push_back({static_cast<int>(i), 0});
      }
      std::int64_t next_retry = -1;
      const std::int64_t now = wall_now_us();
      for (auto& [id, c] : conns) {
        if (c.outgoing && c.fd < 0 && !c.stopped) {
          if (c.retry_at_us <= now) start_connect(c);
          if (c.fd < 0) {
            if (next_retry < 0 || c.retry_at_us < next_retry) next_retry = c.retry_at_us;
            continue;
          }
        }
        if (c.fd < 0) continue;
        short ev = c.connecting ? POLLOUT : POLLIN;
        if (!c.connecting && !c.out.empty()) ev |= POLLOUT;
        fds.push_back({c.fd, ev, 0});
        who.push_back({-1, id});
      }
      int timeout_ms = 500;
      if (next_retry >= 0) timeout_ms = static_cast<int>(std::clamp<std::int64_t>((next_retry - now) / 1000 + 1, 1, 500));
      lk.unlock();
      const int n = ::poll(fds.data(), fds.size(), timeout_ms);
      lk.lock();
      if (n <= 0) continue;
      for (std::size_t i = 0; i < fds.size() && !stopping; ++i) {
        if (!fds[i].revents) continue;
        const auto [li, id] = who[i];
        if (li == -2) {
          char buf[256];
          while (::read(wake_r, buf, sizeof buf) > 0) {
          }
          continue;
        }
        if (li >= 0) {
          on_accept(li);
          continue;
        }
        auto it = conns.find(id);
        if (it == conns.end() || it->second.fd != fds[i].fd) continue;
        Conn& c = it->second;
        if (c.connecting) {
          int err = 0;
          socklen_t len = sizeof err;
          getsockopt(c.fd, SOL_SOCKET, SO_ERROR, &err, &len);
          if (err == 0 && (fds[i].revents & POLLOUT)) connected_now(c);
          else end_conn(c, InboundKind::closed, "");
          continue;
        }
        if (fds[i].revents & (POLLIN | POLLHUP | POLLERR)) on_readable(c);
        if (c.fd >= 0 && (fds[i].revents & POLLOUT)) on_writable(c);
      }
      // accepted connections that ended are forgotten (their ids are never reused)
      for (auto it = conns.begin(); it != conns.end();) {
        if (!it->second.outgoing && it->second.fd < 0) it = conns.erase(it);
        else ++it;
      }
    }
  }

  // idempotent: the thread ends, every socket closes; the object stays usable for drain() and records
  void shutdown() {
    {
      std::lock_guard<std::mutex> g(mu);
      if (stopping && !io.joinable()) return;
      stopping = true;
    }
    wake();
    if (io.joinable()) io.join();
    std::lock_guard<std::mutex> g(mu);
    for (auto& l : listeners)
      if (l.fd >= 0) ::close(l.fd), l.fd = -1;
    for (auto& [id, c] : conns) {
      if (c.fd >= 0) ::close(c.fd), c.fd = -1;
      c.stopped = true;
      c.up = false;
    }
  }
  ~Impl() {
    shutdown();
    ::close(wake_r);
    ::close(wake_w);
  }
};

Net::Net(NetLimits limits) : impl_(std::make_unique<Impl>(limits)) {}
Net::~Net() = default;

void Net::stop() { impl_->shutdown(); }

int Net::listen(const std::string& host, int port, std::string name) {
  if (impl_->stopping) throw NetError("the network is stopped");
  socklen_t len = 0;
  const sockaddr_storage ss = resolve(host, port, true, len);
  const int fd = ::socket(ss.ss_family, SOCK_STREAM, 0);
  if (fd < 0) throw NetError("cannot create a socket for " + name + ": " + errno_text(errno));
  const int one = 1;
  setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&ss), len) != 0) {
    const int e = errno;
    ::close(fd);
    throw NetError("cannot listen as " + name + " on " + host + ":" + std::to_string(port) + ": " + errno_text(e) +
                   "; choose another port (0: pick a free one) or stop what uses it");
  }
  if (::listen(fd, 128) != 0) {
    const int e = errno;
    ::close(fd);
    throw NetError("cannot listen as " + name + " on " + host + ":" + std::to_string(port) + ": " + errno_text(e));
  }
  set_nonblocking(fd);
  sockaddr_storage bound{};
  socklen_t blen = sizeof bound;
  getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &blen);
  const int actual = bound.ss_family == AF_INET6 ? ntohs(reinterpret_cast<sockaddr_in6*>(&bound)->sin6_port)
                                                 : ntohs(reinterpret_cast<sockaddr_in*>(&bound)->sin_port);
  std::lock_guard<std::mutex> g(impl_->mu);
  impl_->listeners.push_back({fd, actual, std::move(name)});
  impl_->wake();
  return static_cast<int>(impl_->listeners.size() - 1);
}

int Net::port(int listener) const {
  std::lock_guard<std::mutex> g(impl_->mu);
  if (listener < 0 || static_cast<std::size_t>(listener) >= impl_->listeners.size()) return 0;
  return impl_->listeners[static_cast<std::size_t>(listener)].port;
}

ConnId Net::connect(const std::string& host, int port, std::string name) {
  if (impl_->stopping) throw NetError("the network is stopped");
  Impl::Conn c;
  c.addr = resolve(host, port, false, c.addr_len);
  c.outgoing = true;
  c.name = std::move(name);
  c.peer = host + ":" + std::to_string(port);
  std::lock_guard<std::mutex> g(impl_->mu);
  c.id = impl_->next_id++;
  const ConnId id = c.id;
  impl_->conns.emplace(id, std::move(c));
  impl_->wake();
  return id;
}

bool Net::connected(ConnId id) const {
  std::lock_guard<std::mutex> g(impl_->mu);
  const auto it = impl_->conns.find(id);
  return it != impl_->conns.end() && it->second.fd >= 0 && (!it->second.outgoing || it->second.up);
}

bool Net::send(ConnId id, std::string_view line) {
  std::lock_guard<std::mutex> g(impl_->mu);
  auto it = impl_->conns.find(id);
  if (it == impl_->conns.end()) return false;
  Impl::Conn& c = it->second;
  if (c.outgoing && !c.up) {
    if (c.stopped || c.pending.size() >= impl_->lim.max_pending_lines) return false;
    c.pending.emplace_back(line);
    return true;
  }
  if (c.fd < 0) return false;
  if (c.out.size() + line.size() > impl_->lim.max_out_bytes) {
    impl_->end_conn(c, InboundKind::dropped, "more than " + std::to_string(impl_->lim.max_out_bytes) + " bytes unsent to " + c.peer +
                                                 ", which does not read; the connection is dropped");
    return false;
  }
  impl_->enqueue(c, line, wall_now_us());
  impl_->wake();
  return true;
}

void Net::close(ConnId id) {
  std::lock_guard<std::mutex> g(impl_->mu);
  auto it = impl_->conns.find(id);
  if (it == impl_->conns.end()) return;
  Impl::Conn& c = it->second;
  c.stopped = true;
  impl_->end_conn(c, InboundKind::closed, "closed by the twin (" + c.peer + ")");
  impl_->wake();
}

std::vector<Inbound> Net::drain() {
  std::lock_guard<std::mutex> g(impl_->mu);
  std::vector<Inbound> v;
  v.swap(impl_->inbox);
  return v;
}

bool Net::wait(std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lk(impl_->mu);
  return impl_->cv.wait_for(lk, timeout, [&] { return !impl_->inbox.empty(); });
}

std::vector<WireRecord> Net::take_records() {
  std::lock_guard<std::mutex> g(impl_->mu);
  std::vector<WireRecord> v;
  v.swap(impl_->records);
  return v;
}

std::size_t Net::open_connections() const {
  std::lock_guard<std::mutex> g(impl_->mu);
  std::size_t n = 0;
  for (const auto& [id, c] : impl_->conns)
    if (!c.outgoing && c.fd >= 0) ++n;
  return n;
}

}  // namespace cargotwin::wire
