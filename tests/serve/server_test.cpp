// The server over a real loopback socket: what cpp-httplib refuses before our code sees it (bodies
// over the limit, garbage instead of HTTP, a URI too long), the Host check, the event stream's
// first event, and that none of it stops the twin.
#include <arpa/inet.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <atomic>
#include <chrono>
#include <cmath>
#include <thread>
#include <tuple>
#include <vector>

#include "serve/live_twin.hpp"
#include "serve/server.hpp"

using namespace cargotwin;
using nlohmann::json;

namespace {

// the whole answer to raw bytes (the server closes the connection after an error)
std::string raw_exchange(int port, const std::string& bytes) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  REQUIRE(fd >= 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  timeval tv{3, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  // no shutdown of our side: cpp-httplib would take the half-closed socket for a dead one
  (void)!::write(fd, bytes.data(), bytes.size());
  // read one response: the head, then Content-Length bytes (the server may keep the connection open)
  std::string out;
  char buf[4096];
  for (ssize_t n; (n = ::read(fd, buf, sizeof buf)) > 0;) {
    out.append(buf, static_cast<std::size_t>(n));
    const auto head_end = out.find("\r\n\r\n");
    if (head_end == std::string::npos) continue;
    const auto cl = out.find("Content-Length: ");
    const std::size_t len = cl != std::string::npos && cl < head_end ? std::stoul(out.substr(cl + 16)) : 0;
    if (out.size() >= head_end + 4 + len) break;
  }
  ::close(fd);
  return out;
}

double sim_time(httplib::Client& c) {
  auto r = c.Get("/api/state");
  REQUIRE(r);
  REQUIRE(r->status == 200);
  return json::parse(r->body)["t"].get<double>();
}

// a live twin of an empty 100 s hold at the given speed, behind a server on a free loopback port,
// with a client that has had its first answer; stopped and joined when it goes, also when a
// REQUIRE ends the test early
struct LiveServer {
  scenarios::ScenarioDef sc = scenarios::parse_scenario(json::parse(R"({"name": "s", "duration_s": 100})"), "<test>");
  serve::LiveTwin twin;
  serve::HttpServer server{twin, "127.0.0.1"};
  const int port = server.bind(0);
  httplib::Client c{"127.0.0.1", port};
  std::thread th;

  static serve::LiveOptions options(double speed) {
    serve::LiveOptions lo;
    lo.speed = speed;
    lo.camera_fps = 0;
    lo.render_backend = render::Backend::null;
    return lo;
  }
  explicit LiveServer(double speed) : twin(sc, options(speed)) {
    REQUIRE(port > 0);
    twin.start();
    th = std::thread([this] { server.run(); });
    c.set_read_timeout(5, 0);
    // wait until the server answers
    for (int i = 0; i < 50 && !c.Get("/api/state"); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ~LiveServer() {
    twin.stop();
    server.stop();
    if (th.joinable()) th.join();
  }
};

}  // namespace

TEST_CASE("serve: malformed and oversized requests are refused and the twin goes on", "[serve][socket]") {
  LiveServer ls(20);
  auto [port, c] = std::tie(ls.port, ls.c);
  const double t0 = sim_time(c);

  // a body over the limit: 413, as JSON
  auto big = c.Post("/api/action", std::string(100 * 1024, ' '), "application/json");
  REQUIRE(big);
  CHECK(big->status == 413);
  CHECK(json::parse(big->body)["error"].get<std::string>().find("too large") != std::string::npos);
  // not HTTP at all, a URI past 8 KiB, a header line past 8 KiB, binary bytes: refused by
  // cpp-httplib, answered with our JSON error body
  auto refused_raw = [](const std::string& answer, const char* status) {
    INFO(answer.substr(0, 200));
    return answer.rfind(std::string("HTTP/1.1 ") + status, 0) == 0 && answer.find("{\"allowed\"") != std::string::npos;
  };
  const std::string host = "Host: 127.0.0.1:" + std::to_string(port) + "\r\nConnection: close\r\n";
  CHECK(refused_raw(raw_exchange(port, "GARBAGE\r\n\r\n"), "400"));
  CHECK(refused_raw(raw_exchange(port, "GET /" + std::string(9000, 'a') + " HTTP/1.1\r\n" + host + "\r\n"), "414"));
  CHECK(refused_raw(raw_exchange(port, "GET /api/state HTTP/1.1\r\n" + host + "X-A: " + std::string(9000, 'b') + "\r\n\r\n"), "400"));
  CHECK(refused_raw(raw_exchange(port, std::string("\x00\xff\x01\r\n\r\n", 7)), "400"));
  // the same raw path with a well-formed request is answered (so the refusals above mean something)
  CHECK(raw_exchange(port, "GET /api/state HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) + "\r\nConnection: close\r\n\r\n")
            .rfind("HTTP/1.1 200", 0) == 0);
  // a Host that is not this server's (DNS rebinding) while on loopback
  auto rebound = c.Get("/api/state", httplib::Headers{{"Host", "attacker.example"}});
  REQUIRE(rebound);
  CHECK(rebound->status == 421);
  // a bad control over the wire: 400 with the reason
  auto bad = c.Post("/api/action", R"({"do": "sonar_fault", "mode": "loud", "duration_s": 3})", "application/json");
  REQUIRE(bad);
  CHECK(bad->status == 400);
  CHECK(json::parse(bad->body)["where"] == "/mode");

  // the event stream starts with the whole state
  std::string first;
  c.Get("/api/events", [&](const char* data, std::size_t n) {
    first.append(data, n);
    return first.find("\n\n") == std::string::npos;  // stop after the first event
  });
  CHECK(first.rfind("event: snapshot\n", 0) == 0);
  CHECK(first.find("\"layout\"") != std::string::npos);

  // and the twin kept running through all of it
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  CHECK(sim_time(c) > t0);
  auto ok = c.Post("/api/action", R"({"do": "request_load", "pid": 99})", "application/json");
  REQUIRE(ok);
  CHECK(ok->status == 200);
  // the unknown product is refused by the cargo logic, which the stream reports
  bool refused = false;
  for (int i = 0; i < 50 && !refused; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    auto r = c.Get("/api/state");
    REQUIRE(r);
    const json state = json::parse(r->body);
    for (const auto& q : state["requests"]) refused = refused || (q["pid"] == 99 && q["outcome"] == "rejected");
  }
  CHECK(refused);

  // the pace: 1x is wall time (within what the 0.1 s publishing allows; a step overshoot not owed
  // back made it 1.2x), unless the twin says it cannot keep up; paused, time stands still
  REQUIRE(c.Post("/api/speed", R"({"speed": 1})", "application/json")->status == 200);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto w0 = std::chrono::steady_clock::now();
  const double s0 = sim_time(c);
  std::this_thread::sleep_for(std::chrono::seconds(4));
  const double s1 = sim_time(c);
  const double rate = (s1 - s0) / std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
  const bool lagging = json::parse(c.Get("/api/state")->body)["lagging"].get<bool>();
  INFO("rate " << rate << "x, lagging " << lagging);
  CHECK((lagging || std::abs(rate - 1) < 0.12));
  REQUIRE(c.Post("/api/speed", R"({"speed": 0})", "application/json")->status == 200);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const double p0 = sim_time(c);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  CHECK(sim_time(c) == p0);
}

TEST_CASE("serve: at most max_streams event streams at once; a closed one frees its place", "[serve][socket]") {
  LiveServer ls(serve::LiveOptions{}.speed);
  auto [port, c] = std::tie(ls.port, ls.c);

  // max_streams pages that stay connected (each gets an update every 0.1 s)
  std::atomic<bool> done{false};
  std::atomic<int> open{0};
  std::vector<std::thread> pages;
  for (int i = 0; i < serve::max_streams; ++i)
    pages.emplace_back([&] {
      httplib::Client p("127.0.0.1", port);
      bool counted = false;
      p.Get("/api/events", [&](const char*, std::size_t) {
        if (!counted) {
          counted = true;
          ++open;
        }
        return !done.load();
      });
    });
  for (int i = 0; i < 100 && open.load() < serve::max_streams; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  REQUIRE(open.load() == serve::max_streams);
  auto extra = c.Get("/api/events");
  REQUIRE(extra);
  CHECK(extra->status == 503);
  CHECK(json::parse(extra->body)["allowed"].get<std::string>().find(std::to_string(serve::max_streams)) != std::string::npos);
  // the rest of the interface still answers
  CHECK(c.Get("/api/state")->status == 200);
  done = true;
  for (auto& p : pages) p.join();
  // the places are given back when the streams end
  bool again = false;
  for (int i = 0; i < 50 && !again; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    std::string first;
    c.Get("/api/events", [&](const char* d, std::size_t n) {
      first.append(d, n);
      return false;
    });
    again = first.rfind("event: snapshot", 0) == 0;
  }
  CHECK(again);
}
