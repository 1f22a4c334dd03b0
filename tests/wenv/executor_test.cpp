// The WEnv executor's protocol logic without a socket: a Link whose WebSocket side is a vector, a
// fake environment, and sensor views from a small kinematic model of the robot (the wheels do what
// they are told), so that a turn's closed loop can end.
#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>

#include "wenv/executor.hpp"
#include "wenv/protocol.hpp"

using namespace cargotwin;
using namespace cargotwin::wenv;

namespace {

constexpr double pi = std::numbers::pi;

struct FakeEnv final : Environment {
  std::optional<std::string>* contact = nullptr;
  bool* busy_flag = nullptr;
  std::optional<std::string> new_contact() override { return contact ? *contact : std::nullopt; }
  void step(const sim::SensorView&, bool, sim::Commands&, sim::Bus&) override {}
  bool busy() const override { return busy_flag && *busy_flag; }
  nlohmann::json truth() const override { return nlohmann::json::object(); }
};

// the executor on a link, with a kinematic robot: wheel set points become encoder angles and a
// yaw rate directly (no physics: the protocol and the loops are what is tested here)
struct Rig {
  std::shared_ptr<Link> link = std::make_shared<Link>();
  std::vector<std::string> all;                                   // broadcast to every client
  std::vector<std::pair<std::uint64_t, std::string>> one;         // sent to one client
  std::optional<std::string> contact;
  bool busy = false;
  std::unique_ptr<Executor> ex;
  sim::Bus bus;
  sim::Commands out;
  double t = 0, yaw = pi / 2, encl = 0, encr = 0;  // facing down, like HOME in tf25
  bool sonar = false;
  double sonar_cm = 22.4;
  robot::RobotParams p;

  Rig() {
    link->set_websocket([this](const std::string& s) { all.push_back(s); },
                        [this](std::uint64_t c, const std::string& s) { one.emplace_back(c, s); });
    auto env = std::make_unique<FakeEnv>();
    env->contact = &contact;
    env->busy_flag = &busy;
    ex = std::make_unique<Executor>(link, std::move(env));
    ex->configure({{"controller_hz", 50}});
  }
  void ws(const std::string& text, std::uint64_t client = 1) {
    Incoming in;
    in.body = text;
    in.client = client;
    REQUIRE(link->push(in));
  }
  std::shared_ptr<Waiter> http(const std::string& text) {
    Incoming in;
    in.origin = Origin::http;
    in.body = text;
    in.waiter = std::make_shared<Waiter>();
    REQUIRE(link->push(in));
    return in.waiter;
  }
  void tick() {
    sim::SensorView v;
    v.t = t;
    v.enc_left_rad = encl;
    v.enc_right_rad = encr;
    const double b = p.wheel_half_track_m, r = p.wheel_radius_m;
    const double w = out.brake ? 0.0 : (out.wheel_left_rad_s - out.wheel_right_rad_s) * r / (2 * b);
    v.gyro_z_rad_s = w;
    v.fix_fresh = std::fmod(t + 1e-9, 0.1) < 0.01;
    v.fix_yaw_rad = yaw;
    v.sonar_fresh = sonar;
    v.sonar_cm = sonar_cm;
    ex->step(v, out, bus);
    // the wheels follow their set points exactly over the next period
    const double dt = 0.02;
    if (!out.brake) {
      encl += out.wheel_left_rad_s * dt;
      encr += out.wheel_right_rad_s * dt;
      yaw = std::remainder(yaw + (out.wheel_left_rad_s - out.wheel_right_rad_s) * r / (2 * b) * dt, 2 * pi);
    }
    t += dt;
  }
  void run(double s) {
    const double end = t + s - 1e-9;
    while (t < end) tick();
  }
  bool saw(const std::string& s) const { return std::find(all.begin(), all.end(), s) != all.end(); }
};

}  // namespace

TEST_CASE("parse_command: WEnv's commands, times as numbers or numeric strings", "[wenv]") {
  auto p = parse_command(R"({"robotmove":"moveForward","time":330})");
  REQUIRE(p.cmd);
  CHECK(p.cmd->kind == MoveKind::moveForward);
  CHECK(p.cmd->time_ms == 330);
  p = parse_command(R"({"robotmove":"turnLeft","time":"300"})");
  REQUIRE(p.cmd);
  CHECK(p.cmd->time_ms == 300);
  p = parse_command(R"({"robotmove":"alarm","time":"10"})");
  REQUIRE(p.cmd);
  CHECK(p.cmd->kind == MoveKind::alarm);
  p = parse_command(R"({"robotmove":"moveBackward","time":-1})");
  REQUIRE(p.cmd);
  CHECK(p.cmd->time_ms == -1);
  CHECK(parse_command(R"({"robotmove":"moveForward","time":"-1"})").cmd->time_ms == -1);
  CHECK(parse_command(R"({"robotmove":"moveForward","time":330.4})").cmd->time_ms == 330);
}

TEST_CASE("parse_command: bad commands say what is wrong and what is allowed", "[wenv]") {
  for (const char* bad : {"", "{", "not json", "[1,2]", "42", R"({"time":330})", R"({"robotmove":"jump","time":330})",
                          R"({"robotmove":"moveForward"})", R"({"robotmove":"moveForward","time":-5})",
                          R"({"robotmove":"moveForward","time":1e12})", R"({"robotmove":"moveForward","time":"fast"})",
                          R"({"robotmove":"moveForward","time":true})", R"({"robotmove":7,"time":330})"}) {
    INFO(bad);
    const auto p = parse_command(bad);
    CHECK_FALSE(p.cmd);
    CHECK_FALSE(p.error.empty());
  }
  CHECK(parse_command(R"({"robotmove":"jump","time":330})").error.find("allowed: moveForward") != std::string::npos);
  CHECK(parse_command(std::string(5000, ' ')).error.find("at most 4096") != std::string::npos);
}

TEST_CASE("WEnv's answers, byte for byte", "[wenv]") {
  CHECK(endmove_done(MoveKind::moveForward) == R"({"endmove":"true","move":"moveForward"})");
  CHECK(collision(MoveKind::moveForward, "wallDown") == R"({"collision":"moveForward","target":"wallDown"})");
  CHECK(endmove_collision(MoveKind::moveForward) == R"({"endmove":"false","move":"moveForward-collision"})");
  CHECK(endmove_interrupted(MoveKind::moveForward) == R"({"endmove":"false","move":"moveForward-interrupted"})");
  CHECK(notallowed_async(MoveKind::turnLeft) == R"x({"endmove":"false","move":"turnLeft_notallowed (asynch)"})x");
  CHECK(notallowed_http(MoveKind::turnLeft) == R"({"endmove":"notallowed","move":"turnLeft"})");
  CHECK(halt_answer(true) == R"({"endmove":"true","move":"halt"})");
  CHECK(halt_answer(false) == R"({"endmove":"true","move":"haltnoop"})");
  CHECK(json_error() == R"({"endmove":"JSON error","move":"unknown"})");
  CHECK(sonar_message("sonar1", -6, "y") == R"({"sonarName":"sonar1","distance":-6,"axis":"y"})");
}

TEST_CASE("moveForward: cruise set point for T ms, endmove at T, then a stop", "[wenv]") {
  Rig r;
  r.run(0.2);  // the first fix gives the heading
  r.ws(R"({"robotmove":"moveForward","time":330})");
  r.tick();
  const double t0 = r.t - 0.02;
  const double wc = 0.5 / r.p.wheel_radius_m;
  CHECK(r.out.wheel_left_rad_s == Approx(wc).margin(0.05));
  CHECK(r.out.wheel_right_rad_s == Approx(wc).margin(0.05));
  CHECK_FALSE(r.out.brake);
  while (r.all.empty() && r.t < 2) r.tick();
  REQUIRE(r.all.size() == 1);
  CHECK(r.all[0] == R"({"endmove":"true","move":"moveForward"})");
  const double took = (r.t - 0.02) - t0;
  CHECK(took >= 0.33 - 1e-9);
  CHECK(took <= 0.33 + 0.02 + 1e-9);  // the first controller tick at or after T
  r.run(0.1);
  CHECK(r.out.brake);  // the kinematic wheels stop at once: the holding brake closes
  CHECK_FALSE(r.ex->moving());
}

TEST_CASE("collision: announced at contact, -collision when T has elapsed", "[wenv]") {
  Rig r;
  r.run(0.2);
  r.ws(R"({"robotmove":"moveForward","time":"1000"})");
  r.run(0.4);
  r.contact = "wallDown";
  r.tick();
  REQUIRE(r.all.size() == 1);
  CHECK(r.all[0] == R"({"collision":"moveForward","target":"wallDown"})");
  r.tick();
  CHECK(r.out.wheel_left_rad_s == 0);  // it stops pushing
  r.run(0.2);
  CHECK(r.all.size() == 1);  // one announcement per move, the end only at T
  r.run(0.6);
  REQUIRE(r.all.size() == 2);
  CHECK(r.all[1] == R"({"endmove":"false","move":"moveForward-collision"})");
  // the next move starts against the wall: that contact is not a new collision
  r.ws(R"({"robotmove":"moveBackward","time":200})");
  r.run(0.3);
  REQUIRE(r.all.size() == 3);
  CHECK(r.all[2] == R"({"endmove":"true","move":"moveBackward"})");
}

TEST_CASE("alarm: the move ends -interrupted; over the WebSocket no answer of its own; over HTTP halt", "[wenv]") {
  Rig r;
  r.run(0.2);
  r.ws(R"({"robotmove":"moveForward","time":-1})");
  r.run(1.0);
  CHECK(r.all.empty());
  r.ws(R"({"robotmove":"alarm","time":"10"})");
  r.tick();
  REQUIRE(r.all.size() == 1);
  CHECK(r.all[0] == R"({"endmove":"false","move":"moveForward-interrupted"})");
  r.ws(R"({"robotmove":"alarm","time":"10"})");  // nothing runs: nothing to say
  r.run(0.2);
  CHECK(r.all.size() == 1);
  auto w = r.http(R"({"robotmove":"alarm","time":10})");
  r.tick();
  CHECK(w->wait(0).value_or("") == R"({"endmove":"true","move":"haltnoop"})");
  r.http(R"({"robotmove":"moveForward","time":2000})");
  r.run(0.2);
  w = r.http(R"({"robotmove":"alarm","time":10})");
  r.tick();
  CHECK(w->wait(0).value_or("") == R"({"endmove":"true","move":"halt"})");
}

TEST_CASE("a WebSocket move during a move: _notallowed (asynch) and the running one halted", "[wenv]") {
  Rig r;
  r.run(0.2);
  r.ws(R"({"robotmove":"moveForward","time":2000})");
  r.run(0.3);
  r.ws(R"({"robotmove":"turnLeft","time":"300"})");
  r.tick();
  REQUIRE(r.all.size() == 2);
  CHECK(r.all[0] == R"x({"endmove":"false","move":"turnLeft_notallowed (asynch)"})x");
  CHECK(r.all[1] == R"({"endmove":"false","move":"moveForward-interrupted"})");
  CHECK_FALSE(r.ex->moving());
}

TEST_CASE("an HTTP move during a move: notallowed, the running one goes on; its end answers its request", "[wenv]") {
  Rig r;
  r.run(0.2);
  auto first = r.http(R"({"robotmove":"moveForward","time":600})");
  r.run(0.2);
  auto second = r.http(R"({"robotmove":"moveBackward","time":300})");
  r.tick();
  CHECK(second->wait(0).value_or("") == R"({"endmove":"notallowed","move":"moveBackward"})");
  CHECK(r.ex->moving());
  CHECK_FALSE(first->wait(0));
  r.run(0.5);
  CHECK(first->wait(0).value_or("") == R"({"endmove":"true","move":"moveForward"})");
  CHECK(r.saw(R"({"endmove":"true","move":"moveForward"})"));  // every status to every WebSocket client too
}

TEST_CASE("bad input: the JSON error to the sender only, logged; the robot keeps still", "[wenv]") {
  Rig r;
  r.run(0.2);
  r.ws("{nope", 7);
  r.ws(R"({"robotmove":"fly","time":100})", 7);
  r.ws(R"({"robotmove":"moveForward","time":-40})", 7);
  Incoming bin;
  bin.kind = Incoming::binary;
  bin.client = 7;
  bin.body = std::string("\x00\xff\x10", 3);
  REQUIRE(r.link->push(bin));
  auto w = r.http("[]");
  r.run(0.1);
  CHECK(r.all.empty());
  REQUIRE(r.one.size() == 4);
  for (const auto& [c, s] : r.one) {
    CHECK(c == 7);
    CHECK(s == R"({"endmove":"JSON error","move":"unknown"})");
  }
  CHECK(w->wait(0).value_or("") == R"({"endmove":"JSON error","move":"unknown"})");
  CHECK(r.out.brake);
  int errors = 0;
  for (const auto& m : r.bus.log()) errors += m.id == "wenv_error";
  CHECK(errors == 5);
}

TEST_CASE("a flood of moves: the inbox is bounded, the robot is never left driving", "[wenv]") {
  Rig r;
  r.run(0.2);
  int refused = 0;
  for (int i = 0; i < 200; ++i) {
    Incoming in;
    in.body = R"({"robotmove":"moveForward","time":-1})";
    in.client = 1;
    refused += !r.link->push(in);
  }
  CHECK(refused == 200 - static_cast<int>(Link::max_inbox));
  r.tick();
  // each move halts the one before it (WEnv's rule): an even count leaves nothing running
  CHECK_FALSE(r.ex->moving());
  r.run(0.2);
  CHECK(r.out.brake);
}

TEST_CASE("a client that disconnects mid-move: its endless move is halted", "[wenv]") {
  Rig r;
  r.run(0.2);
  r.ws(R"({"robotmove":"moveForward","time":-1})", 3);
  r.run(0.5);
  CHECK(r.ex->moving());
  Incoming gone;
  gone.kind = Incoming::disconnect;
  gone.client = 3;
  r.link->push(gone);
  r.tick();
  CHECK_FALSE(r.ex->moving());
  CHECK(r.saw(R"({"endmove":"false","move":"moveForward-interrupted"})"));
}

TEST_CASE("turnLeft: 90 degrees to the next cardinal heading, closed-loop, ends when settled", "[wenv]") {
  Rig r;
  r.run(0.2);
  r.ws(R"({"robotmove":"turnLeft","time":"300"})");
  r.tick();
  const double t0 = r.t - 0.02;
  while (r.all.empty() && r.t < 10) r.tick();
  REQUIRE(r.all.size() == 1);
  CHECK(r.all[0] == R"({"endmove":"true","move":"turnLeft"})");
  CHECK(std::abs(std::remainder(r.yaw - 0.0, 2 * pi)) < 0.5 * pi / 180);  // from down, a left turn faces right
  // the drives' limits (1.6 rad/s, 3 rad/s^2) do not allow 90 degrees in 300 ms: it takes longer
  CHECK(r.t - t0 > 0.9);
  CHECK(r.t - t0 < 2.5);
  r.all.clear();
  r.ws(R"({"robotmove":"turnRight","time":3000})");
  r.tick();
  const double t1 = r.t - 0.02;
  while (r.all.empty() && r.t < 20) r.tick();
  CHECK(r.all.at(0) == R"({"endmove":"true","move":"turnRight"})");
  CHECK(std::abs(std::remainder(r.yaw - pi / 2, 2 * pi)) < 0.5 * pi / 180);
  // a longer T is a slower profile: about T
  CHECK(r.t - t1 == Approx(3.0).margin(0.4));
}

TEST_CASE("a move waits while the environment handles a container", "[wenv]") {
  Rig r;
  r.run(0.2);
  r.busy = true;
  r.ws(R"({"robotmove":"moveForward","time":200})");
  r.run(0.5);
  CHECK_FALSE(r.ex->moving());
  CHECK(r.out.brake);
  r.busy = false;
  r.tick();
  CHECK(r.ex->moving());
  r.run(0.3);
  CHECK(r.saw(R"({"endmove":"true","move":"moveForward"})"));
}

TEST_CASE("sonar messages at most one every 0.8 s", "[wenv]") {
  Rig r;
  r.sonar = true;
  r.run(4.0);
  int n = 0;
  for (const auto& s : r.all) n += s == R"({"sonarName":"sonar1","distance":22,"axis":"y"})";
  CHECK(n == 5);  // t = 0, 0.8, 1.6, 2.4, 3.2
}
