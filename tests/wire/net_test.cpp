// the TCP contexts over loopback sockets: framing, replies on the connection of the request, the
// record of every line, and the hostile-input matrix (a bad line, an unknown receiver, 1 MiB
// without a newline, an idle client, a client vanishing mid-line, reconnects, 20 clients at once,
// the outgoing connection's reconnect): nothing crashes, nothing is lost.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <functional>
#include <map>
#include <optional>
#include <thread>

#include "wire/context.hpp"
#include "wire/net.hpp"

using namespace cargotwin::wire;
using namespace std::chrono_literals;

namespace {

// a plain blocking client, as a team's program or a notebook would be
class Client {
 public:
  explicit Client(int port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    REQUIRE(::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  }
  ~Client() { close(); }
  void write(std::string_view s) {
    while (!s.empty()) {
      const ssize_t n = ::send(fd_, s.data(), s.size(), MSG_NOSIGNAL);
      if (n <= 0) return;  // the server dropped us: the test checks what it said
      s.remove_prefix(static_cast<std::size_t>(n));
    }
  }
  // the next line (without '\n'), or nothing within the timeout / at EOF
  std::optional<std::string> read_line(std::chrono::milliseconds timeout = 5000ms) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      const auto nl = buf_.find('\n');
      if (nl != std::string::npos) {
        std::string l = buf_.substr(0, nl);
        buf_.erase(0, nl + 1);
        return l;
      }
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - std::chrono::steady_clock::now()).count();
      if (left <= 0) return std::nullopt;
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(left)) <= 0) return std::nullopt;
      char b[4096];
      const ssize_t n = ::recv(fd_, b, sizeof b, 0);
      if (n <= 0) return std::nullopt;
      buf_.append(b, static_cast<std::size_t>(n));
    }
  }
  // true when the server closed the connection (EOF or reset) within the timeout
  bool closed_by_peer(std::chrono::milliseconds timeout = 5000ms) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < until) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 100) <= 0) continue;
      char b[4096];
      const ssize_t n = ::recv(fd_, b, sizeof b, 0);
      if (n <= 0) return true;
    }
    return false;
  }
  void close() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

 private:
  int fd_ = -1;
  std::string buf_;
};

// drain the inbox until `done` says so (or the timeout): everything drained, in order
std::vector<Inbound> collect(Net& net, const std::function<bool(const std::vector<Inbound>&)>& done, std::chrono::milliseconds timeout = 5000ms) {
  std::vector<Inbound> all;
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (!done(all) && std::chrono::steady_clock::now() < until) {
    net.wait(50ms);
    for (auto& i : net.drain()) all.push_back(std::move(i));
  }
  return all;
}
std::size_t count(const std::vector<Inbound>& v, InboundKind k) {
  std::size_t n = 0;
  for (const auto& i : v) n += i.kind == k;
  return n;
}
std::function<bool(const std::vector<Inbound>&)> has(InboundKind k, std::size_t n = 1) {
  return [k, n](const std::vector<Inbound>& v) { return count(v, k) >= n; };
}
const Inbound* first(const std::vector<Inbound>& v, InboundKind k) {
  for (const auto& i : v)
    if (i.kind == k) return &i;
  return nullptr;
}

const char* const k_engage = "msg(engage,request,alien,basicrobot,engage(alien,330),1)";

}  // namespace

TEST_CASE("a context on a free port: a line in, its reply out on the same connection, both recorded") {
  Net net;
  const int li = net.listen("127.0.0.1", 0, "basicrobot24");
  const int port = net.port(li);
  REQUIRE(port > 0);
  Client c(port);
  c.write(std::string(k_engage) + "\r\n");
  const auto in = collect(net, has(InboundKind::message));
  REQUIRE(count(in, InboundKind::opened) == 1);
  const Inbound* m = first(in, InboundKind::message);
  REQUIRE(m);
  CHECK(m->listener == li);
  CHECK(m->line == k_engage);  // the '\r' is dropped
  REQUIRE(m->msg);
  CHECK(m->msg->id == "engage");
  CHECK(m->conn == first(in, InboundKind::opened)->conn);
  CHECK(std::abs(m->wall_us - wall_now_us()) < 10'000'000);
  REQUIRE(net.send(m->conn, "msg(engagedone,reply,engager,alien,engagedone(alien),1)"));
  CHECK(c.read_line() == "msg(engagedone,reply,engager,alien,engagedone(alien),1)");
  const auto rec = net.take_records();
  REQUIRE(rec.size() == 2);
  CHECK(rec[0].dir == Direction::in);
  CHECK(rec[0].line == k_engage);
  CHECK(rec[1].dir == Direction::out);
  CHECK(rec[1].conn == m->conn);
  CHECK(rec[1].line == "msg(engagedone,reply,engager,alien,engagedone(alien),1)");
  CHECK(rec[0].wall_us <= rec[1].wall_us);
  // sending to a connection that does not exist is refused, not a crash
  CHECK_FALSE(net.send(999999, "msg(x,event,a,none,b,1)"));
}

TEST_CASE("listening on a port in use is an error that names the port and what to do") {
  Net net;
  const int port = net.port(net.listen("127.0.0.1", 0, "first"));
  try {
    net.listen("127.0.0.1", port, "productservice");
    FAIL("a second listener on the same port was accepted");
  } catch (const NetError& e) {
    CHECK_THAT(e.what(), Catch::Contains("productservice on 127.0.0.1:" + std::to_string(port)));
    CHECK_THAT(e.what(), Catch::Contains("choose another port"));
  }
  CHECK_THROWS_AS(net.listen("127.0.0.1", 70000, "x"), NetError);
  CHECK_THROWS_AS(net.connect("no.such.host.invalid", 8020, "x"), NetError);
}

TEST_CASE("hostile: a line that does not parse is a wire_error with the reason, the connection goes on") {
  Net net;
  const int port = net.port(net.listen("127.0.0.1", 0, "basicrobot24"));
  Client c(port);
  c.write("hello world\n\n   \nmsg(Engage,request,a,basicrobot,engage(a,1),1)\n");
  c.write(std::string(k_engage) + "\n");
  const auto in = collect(net, has(InboundKind::message));
  REQUIRE(count(in, InboundKind::bad_line) == 2);  // the blank lines carry nothing
  std::vector<const Inbound*> bad;
  for (const auto& i : in)
    if (i.kind == InboundKind::bad_line) bad.push_back(&i);
  CHECK(bad[0]->line == "hello world");
  CHECK_THAT(bad[0]->error.reason, Catch::Contains("unexpected 'w'"));
  CHECK(bad[1]->error.kind == ParseErrorKind::bad_name);
  CHECK_THAT(bad[1]->error.reason, Catch::Contains("MSGID is the variable Engage"));
  CHECK(count(in, InboundKind::message) == 1);
  // the records hold the bad lines too (a failing run shows the conversation)
  CHECK(net.take_records().size() == 3);
}

TEST_CASE("hostile: a message to an unknown receiver is routed to the unknown-receiver hook, which says why") {
  Net net;
  const int li = net.listen("127.0.0.1", 0, "basicrobot24");
  const ContextActors ctx("ctxbasicrobot", {"basicrobot"});
  Client c(net.port(li));
  c.write("msg(moverobot,request,alien,robot,moverobot(1,2),2)\nmsg(alarm,event,alien,none,alarm(x),3)\n" + std::string(k_engage) + "\n");
  const auto in = collect(net, has(InboundKind::message, 3));
  std::vector<Route> routes;
  std::string reason;
  for (const auto& i : in)
    if (i.msg) {
      const Routed r = ctx.route(*i.msg);
      routes.push_back(r.route);
      if (r.route == Route::unknown_receiver) reason = r.reason;
    }
  CHECK(routes == std::vector<Route>{Route::unknown_receiver, Route::event, Route::actor});
  CHECK(reason == "no actor robot in context ctxbasicrobot (it has basicrobot); the request moverobot from alien is dropped");
}

TEST_CASE("hostile: 1 MiB without a newline drops that connection with a wire_error, others are served") {
  Net net;
  const int port = net.port(net.listen("127.0.0.1", 0, "basicrobot24"));
  Client other(port);
  Client flood(port);
  // a complete line first: it is delivered before the flood is cut off
  flood.write(std::string(k_engage) + "\n");
  const std::string chunk(64 * 1024, 'x');
  for (int i = 0; i < 17; ++i) flood.write(chunk);  // 1.06 MiB, no newline
  const auto in = collect(net, has(InboundKind::dropped));
  const Inbound* d = first(in, InboundKind::dropped);
  REQUIRE(d);
  CHECK_THAT(d->reason, Catch::Contains("more than 1048576 bytes without a newline"));
  CHECK(count(in, InboundKind::message) == 1);
  CHECK(flood.closed_by_peer());
  // the other client is still served
  other.write(std::string(k_engage) + "\n");
  const auto in2 = collect(net, has(InboundKind::message));
  REQUIRE(first(in2, InboundKind::message));
  CHECK(net.send(first(in2, InboundKind::message)->conn, "msg(engagedone,reply,engager,alien,engagedone(alien),1)"));
  CHECK(other.read_line() == "msg(engagedone,reply,engager,alien,engagedone(alien),1)");
  // a line of exactly 1 MiB (then its newline) is still a line: it goes to the parser, which refuses it
  Client big(port);
  big.write(std::string(1u << 20, 'a') + "\n");
  const auto in3 = collect(net, has(InboundKind::bad_line));
  REQUIRE(first(in3, InboundKind::bad_line));
  CHECK(first(in3, InboundKind::bad_line)->line.size() == (1u << 20));
  CHECK(count(in3, InboundKind::dropped) == 0);
}

TEST_CASE("hostile: a client that connects and never writes costs nothing and blocks nobody") {
  Net net;
  const int port = net.port(net.listen("127.0.0.1", 0, "basicrobot24"));
  Client idle(port);
  Client idle2(port);
  Client busy(port);
  for (int i = 0; i < 50; ++i) busy.write("msg(getrobotstate,request,a,basicrobot,getrobotstate(" + std::to_string(i) + ")," + std::to_string(i) + ")\n");
  const auto in = collect(net, has(InboundKind::message, 50));
  CHECK(count(in, InboundKind::message) == 50);
  CHECK(count(in, InboundKind::opened) == 3);
  CHECK(count(in, InboundKind::closed) == 0);
  CHECK(net.open_connections() == 3);
  // in the order they were written
  int k = 0;
  for (const auto& i : in)
    if (i.msg) CHECK(i.msg->seq == k++);
}

TEST_CASE("hostile: a client that vanishes mid-line loses only that line") {
  Net net;
  const int port = net.port(net.listen("127.0.0.1", 0, "basicrobot24"));
  {
    Client c(port);
    c.write(std::string(k_engage) + "\nmsg(moverobot,request,alien,basi");
  }
  const auto in = collect(net, has(InboundKind::closed));
  CHECK(count(in, InboundKind::message) == 1);
  const Inbound* cl = first(in, InboundKind::closed);
  REQUIRE(cl);
  CHECK_THAT(cl->reason, Catch::Contains("a partial line of 32 bytes (no newline yet) is lost"));
  CHECK(net.open_connections() == 0);
}

TEST_CASE("hostile: reconnects get fresh connection ids, replies go to the connection that asked") {
  Net net;
  const int port = net.port(net.listen("127.0.0.1", 0, "basicrobot24"));
  ConnId first_id = 0;
  {
    Client c(port);
    c.write(std::string(k_engage) + "\n");
    const auto in = collect(net, has(InboundKind::message));
    REQUIRE(first(in, InboundKind::message));
    first_id = first(in, InboundKind::message)->conn;
  }
  collect(net, has(InboundKind::closed));
  CHECK_FALSE(net.send(first_id, "msg(engagedone,reply,engager,alien,engagedone(alien),1)"));  // that connection is gone
  Client again(port);
  again.write(std::string(k_engage) + "\n");
  const auto in = collect(net, has(InboundKind::message));
  REQUIRE(first(in, InboundKind::message));
  const ConnId second = first(in, InboundKind::message)->conn;
  CHECK(second != first_id);
  REQUIRE(net.send(second, "msg(engagedone,reply,engager,alien,engagedone(alien),2)"));
  CHECK(again.read_line() == "msg(engagedone,reply,engager,alien,engagedone(alien),2)");
}

TEST_CASE("hostile: 20 clients at once, each with its own conversation, nothing lost, nothing crossed") {
  Net net;
  const int port = net.port(net.listen("127.0.0.1", 0, "basicrobot24"));
  constexpr int clients = 20, lines = 40;
  std::vector<std::unique_ptr<Client>> cs;
  for (int c = 0; c < clients; ++c) cs.push_back(std::make_unique<Client>(port));
  // every client writes its lines in small pieces, interleaved with the others
  for (int i = 0; i < lines; ++i)
    for (int c = 0; c < clients; ++c) {
      const std::string l = "msg(getrobotstate,request,c" + std::to_string(c) + ",basicrobot,getrobotstate(x)," + std::to_string(i) + ")\n";
      cs[static_cast<std::size_t>(c)]->write(l.substr(0, 10));
      cs[static_cast<std::size_t>(c)]->write(l.substr(10));
    }
  const auto in = collect(net, has(InboundKind::message, clients * lines), 20000ms);
  REQUIRE(count(in, InboundKind::message) == clients * lines);
  // per connection: one sender, the lines in order; each gets its reply back
  std::map<ConnId, std::pair<std::string, int>> per;
  for (const auto& i : in) {
    if (!i.msg) continue;
    auto& [sender, next] = per[i.conn];
    if (sender.empty()) sender = i.msg->sender;
    CHECK(i.msg->sender == sender);
    CHECK(i.msg->seq == next++);
    net.send(i.conn, "msg(robotstate,reply,robotpos," + sender + ",robotstate(pos(0,0),DOWN)," + std::to_string(i.msg->seq) + ")");
  }
  CHECK(per.size() == clients);
  for (int c = 0; c < clients; ++c)
    for (int i = 0; i < lines; ++i)
      CHECK(cs[static_cast<std::size_t>(c)]->read_line() ==
            "msg(robotstate,reply,robotpos,c" + std::to_string(c) + ",robotstate(pos(0,0),DOWN)," + std::to_string(i) + ")");
  CHECK(net.take_records().size() == 2 * clients * lines);
}

TEST_CASE("hostile: a client that never reads its replies is dropped once its unsent output passes the limit") {
  Net net(NetLimits{.max_out_bytes = 1u << 20});
  const int port = net.port(net.listen("127.0.0.1", 0, "basicrobot24"));
  Client deaf(port);
  deaf.write(std::string(k_engage) + "\n");
  const auto in = collect(net, has(InboundKind::message));
  REQUIRE(first(in, InboundKind::message));
  const ConnId id = first(in, InboundKind::message)->conn;
  const std::string reply = "msg(envmap,reply,robotpos,alien,envmap('" + std::string(1000, '1') + "'),1)";
  int sent = 0;
  while (sent < 100000 && net.send(id, reply)) ++sent;
  CHECK(sent < 100000);  // the kernel's buffers plus 1 MiB, then the connection is dropped
  const auto d = collect(net, has(InboundKind::dropped));
  REQUIRE(first(d, InboundKind::dropped));
  CHECK_THAT(first(d, InboundKind::dropped)->reason, Catch::Contains("which does not read"));
}

TEST_CASE("the outgoing connection: lines wait until the peer listens, and it reconnects after a drop") {
  // a free port, then nothing listening on it
  int port = 0;
  {
    Net probe;
    port = probe.port(probe.listen("127.0.0.1", 0, "probe"));
  }
  Net twin(NetLimits{.reconnect_s = 0.1});
  const ConnId sys = twin.connect("127.0.0.1", port, "cargoservice");
  CHECK(twin.send(sys, "msg(load_product,request,testactor,cargoservice,product(17),1)"));
  std::this_thread::sleep_for(300ms);  // a few refused attempts
  CHECK_FALSE(twin.connected(sys));
  Net system;  // the team's context comes up late
  system.listen("127.0.0.1", port, "ctxcargoservice");
  const auto in = collect(system, has(InboundKind::message));
  REQUIRE(first(in, InboundKind::message));
  CHECK(first(in, InboundKind::message)->line == "msg(load_product,request,testactor,cargoservice,product(17),1)");
  const ConnId at_system = first(in, InboundKind::message)->conn;
  // the reply comes back on that connection
  system.send(at_system, "msg(loadedProduct,reply,cargoservice,testactor,loadedProduct(slot1),1)");
  const auto back = collect(twin, has(InboundKind::message));
  REQUIRE(first(back, InboundKind::message));
  CHECK(first(back, InboundKind::message)->conn == sys);
  CHECK(first(back, InboundKind::message)->listener == -1);
  // the system drops the connection: the twin reconnects, same id, and the next line arrives
  system.close(at_system);
  const auto re = collect(twin, [](const std::vector<Inbound>& v) { return count(v, InboundKind::closed) >= 1 && count(v, InboundKind::opened) >= 1; });
  REQUIRE(first(re, InboundKind::closed));
  REQUIRE(first(re, InboundKind::opened));
  CHECK(first(re, InboundKind::closed)->conn == sys);
  CHECK(first(re, InboundKind::opened)->conn == sys);
  CHECK(twin.send(sys, "msg(load_product,request,testactor,cargoservice,product(20),2)"));
  const auto in2 = collect(system, [](const std::vector<Inbound>& v) { return count(v, InboundKind::message) >= 1; });
  REQUIRE(first(in2, InboundKind::message));
  CHECK(first(in2, InboundKind::message)->msg->content == Term::compound("product", {Term::number(20)}));
  CHECK(first(in2, InboundKind::message)->conn != at_system);
  // stopped: no more sends, no crash
  twin.stop();
  CHECK_FALSE(twin.send(sys, "msg(x,event,a,none,b,1)"));
  CHECK(twin.drain().size() <= 2);
}
