#include "hold/cargorobot.hpp"

#include <set>
#include <utility>

#include <catch2/catch.hpp>

#include "cargo_fixtures.hpp"
#include "sim/term.hpp"

using namespace cargotwin;
using namespace cargotwin::hold;
using hold::testing::logged;
using hold::testing::Recorder;

namespace {

// Fakes of the lead's actors. In auto mode they answer each request at once; in manual mode they
// hold it until the test calls complete() or fail().
class FakeBasicRobot : public sim::Actor {
 public:
  const std::string& name() const override { return name_; }
  void on_message(const sim::Message& m, sim::Bus& bus) override {
    if (m.type == sim::MsgType::event && m.id == "alarm") {
      ++alarms;
      // the alarm halts a running command: it fails, like the real basicrobot's
      if (pending && fail_on_alarm) fail(bus, false);
      return;
    }
    if (m.type != sim::MsgType::request) return;
    REQUIRE_FALSE(pending);  // cargorobot never sends a second command before the reply
    pending = m;
    if (m.id == "moverobot" && blocked.count(m.payload)) return fail(bus, false);
    if (!manual) complete(bus, false);
  }
  void complete(sim::Bus& bus, bool deliver = true) {
    REQUIRE(pending);
    const auto m = *pending;
    pending.reset();
    if (m.id == "moverobot") bus.reply("moverobotdone", name_, m.from, "moverobotdone(ok)");
    else bus.reply("setdirectiondone", name_, m.from, m.payload);
    if (deliver) bus.deliver();
  }
  void fail(sim::Bus& bus, bool deliver = true) {
    REQUIRE(pending);
    const auto m = *pending;
    pending.reset();
    if (m.id == "moverobot") bus.reply("moverobotfailed", name_, m.from, "moverobotfailed(wwl,wwww)");
    else bus.reply("setdirectionfailed", name_, m.from, m.payload);
    if (deliver) bus.deliver();
  }
  bool manual = false;
  bool fail_on_alarm = true;
  std::set<std::string> blocked;  // moverobot payloads that always fail
  std::optional<sim::Message> pending;
  int alarms = 0;

 private:
  std::string name_ = "basicrobot";
};

class FakeGripper : public sim::Actor {
 public:
  const std::string& name() const override { return name_; }
  void on_message(const sim::Message& m, sim::Bus& bus) override {
    if (m.type != sim::MsgType::request) return;
    REQUIRE_FALSE(pending);
    pending = m;
    if ((m.id == "take_container" && fail_take) || (m.id == "release_container" && fail_release))
      return fail(bus, false);
    if (!manual) complete(bus, false);
  }
  void complete(sim::Bus& bus, bool deliver = true) {
    REQUIRE(pending);
    const auto m = *pending;
    pending.reset();
    if (m.id == "take_container") bus.reply("containertaken", name_, m.from, "ok(ioport)");
    else bus.reply("containerreleased", name_, m.from, "ok(" + sim::first_arg(m.payload) + ")");
    if (deliver) bus.deliver();
  }
  void fail(sim::Bus& bus, bool deliver = true) {
    REQUIRE(pending);
    const auto m = *pending;
    pending.reset();
    bus.reply(m.id == "take_container" ? "takefailed" : "releasefailed", name_, m.from, "fail(nothing_held)");
    if (deliver) bus.deliver();
  }
  bool manual = false;
  bool fail_take = false, fail_release = false;
  std::optional<sim::Message> pending;

 private:
  std::string name_ = "gripper";
};

struct Rig {
  sim::Bus bus;
  CargoRobot cr;
  FakeBasicRobot robot;
  FakeGripper gripper;
  Recorder cargoservice{"cargoservice"};
  explicit Rig(CargoRobotConfig cfg = {}) : cr(hold::testing::tf25_by_hand(), cfg) {
    bus.attach(&cr);
    bus.attach(&robot);
    bus.attach(&gripper);
    bus.attach(&cargoservice);
  }
  void manual() {
    robot.manual = true;
    gripper.manual = true;
  }
  void move(const std::string& slot) {
    bus.request("move_product", "cargoservice", "cargorobot", "product(" + slot + ")");
    bus.deliver();
  }
  void event(const std::string& id) {
    bus.emit(id, "cargoservice", id + "(out_of_range)");
    bus.deliver();
  }
  // answer whatever command is out
  void advance() {
    if (robot.pending) robot.complete(bus);
    else if (gripper.pending) gripper.complete(bus);
    else FAIL("no command is out");
  }
  bool command_out() const { return robot.pending || gripper.pending; }
  std::string out() const {
    const auto& m = robot.pending ? *robot.pending : *gripper.pending;
    return m.id + ": " + m.payload;
  }
  // the commands cargorobot sent, in order
  std::vector<std::string> commands() const {
    std::vector<std::string> v;
    for (const auto& m : bus.log())
      if (m.from == "cargorobot" && m.type == sim::MsgType::request) v.push_back(m.id + ": " + m.payload);
    return v;
  }
  std::vector<std::string> answers() const { return cargoservice.replies(); }
};

const std::vector<std::string> slot1_pipeline = {
    "moverobot: moverobot(0,4)",           "setdirection: dir(down)",   "take_container: take(ioport)",
    "moverobot: moverobot(1,1)",           "setdirection: dir(right)",  "release_container: release(SLOT1)",
    "moverobot: moverobot(0,0)",           "setdirection: dir(down)",
};
const std::vector<RobotPhase> pipeline_phases = {
    RobotPhase::to_ioport, RobotPhase::taking,  RobotPhase::taking,    RobotPhase::carrying,
    RobotPhase::at_slot,   RobotPhase::at_slot, RobotPhase::returning, RobotPhase::returning,
};

}  // namespace

TEST_CASE("the full pipeline: every command, in order, then movedProduct", "[cargorobot]") {
  Rig r;
  r.move("SLOT1");
  CHECK(r.commands() == slot1_pipeline);
  CHECK(r.answers() == std::vector<std::string>{"movedProduct: result(SLOT1)"});
  // each command waits for the previous reply: in the log, request and reply alternate
  std::vector<std::string> ids;
  for (const auto& m : r.bus.log()) ids.push_back(m.id);
  CHECK(ids == std::vector<std::string>{"move_product", "moverobot", "moverobotdone", "setdirection",
                                        "setdirectiondone", "take_container", "containertaken", "moverobot",
                                        "moverobotdone", "setdirection", "setdirectiondone", "release_container",
                                        "containerreleased", "moverobot", "moverobotdone", "setdirection",
                                        "setdirectiondone", "movedProduct"});
  CHECK(r.cr.phase() == RobotPhase::idle);
  CHECK_FALSE(r.cr.carrying());
}

TEST_CASE("a slot on the other side: its own pose and facing", "[cargorobot]") {
  Rig r;
  r.move("SLOT4");
  const auto c = r.commands();
  REQUIRE(c.size() == 8);
  CHECK(c[3] == "moverobot: moverobot(4,3)");
  CHECK(c[4] == "setdirection: dir(left)");
  CHECK(c[5] == "release_container: release(SLOT4)");
}

TEST_CASE("phases and task strings along the way", "[cargorobot]") {
  Rig r;
  r.manual();
  r.move("SLOT2");
  const std::vector<std::pair<RobotPhase, std::string>> want = {
      {RobotPhase::to_ioport, "to IOPort for SLOT2"},   {RobotPhase::taking, "taking container at IOPort for SLOT2"},
      {RobotPhase::taking, "taking container at IOPort for SLOT2"}, {RobotPhase::carrying, "carrying to SLOT2"},
      {RobotPhase::at_slot, "releasing into SLOT2"},    {RobotPhase::at_slot, "releasing into SLOT2"},
      {RobotPhase::returning, "returning HOME from SLOT2"}, {RobotPhase::returning, "returning HOME from SLOT2"},
  };
  for (const auto& [phase, task] : want) {
    REQUIRE(r.command_out());
    CHECK(r.cr.phase() == phase);
    CHECK(r.cr.task() == task);
    r.advance();
  }
  CHECK(r.cr.phase() == RobotPhase::idle);
  CHECK(r.cr.task() == "idle");
}

TEST_CASE("stopped in each phase, then resumed: the same step goes on", "[cargorobot]") {
  struct Case {
    std::size_t at;    // index in the pipeline of the command out when the stop comes
    RobotPhase phase;
    bool repeated;     // the command failed on the alarm and must be sent again once
  };
  const auto c = GENERATE(Case{0, RobotPhase::to_ioport, true}, Case{1, RobotPhase::taking, true},
                          Case{2, RobotPhase::taking, false}, Case{3, RobotPhase::carrying, true},
                          Case{4, RobotPhase::at_slot, true}, Case{5, RobotPhase::at_slot, false},
                          Case{6, RobotPhase::returning, true}, Case{7, RobotPhase::returning, true});
  CAPTURE(c.at);
  Rig r;
  r.manual();
  r.move("SLOT1");
  for (std::size_t i = 0; i < c.at; ++i) r.advance();
  REQUIRE(r.out() == slot1_pipeline[c.at]);
  CHECK(r.cr.phase() == c.phase);

  r.event("stop");
  CHECK(logged(r.bus, "alarm") == std::vector<std::string>{"alarm: alarm(out_of_range)"});
  CHECK(r.robot.alarms == 1);
  CHECK(r.cr.suspended());
  CHECK(r.cr.task().rfind("stopped: ", 0) == 0);
  if (!c.repeated) {
    // the gripper finishes its job during the stop: that step is done
    REQUIRE(r.gripper.pending);
    r.gripper.complete(r.bus);
  }
  // nothing new is sent while stopped, nothing counts as a failure, the container is kept
  CHECK_FALSE(r.command_out());
  CHECK(r.commands().size() == c.at + 1);
  CHECK(r.answers().empty());
  // the step to go on with, its phase, and whether the container is on board meanwhile
  const std::size_t next = c.repeated ? c.at : c.at + 1;
  CHECK(r.cr.phase() == pipeline_phases[next]);
  CHECK(r.cr.carrying() == (next >= 3 && next <= 5));

  r.event("resume");
  CHECK_FALSE(r.cr.suspended());
  REQUIRE(r.command_out());
  // the interrupted command again (the same target), or the next one after a completed step
  CHECK(r.out() == slot1_pipeline[next]);
  while (r.command_out()) r.advance();

  auto want = slot1_pipeline;
  if (c.repeated) want.insert(want.begin() + static_cast<long>(c.at), slot1_pipeline[c.at]);
  CHECK(r.commands() == want);
  CHECK(r.answers() == std::vector<std::string>{"movedProduct: result(SLOT1)"});
}

TEST_CASE("the alarm's failure reply arriving after the resume is not a failure either", "[cargorobot]") {
  Rig r;
  r.manual();
  r.robot.fail_on_alarm = false;  // a slow robot: it reports the halt late
  r.move("SLOT1");
  r.advance();
  r.advance();
  r.advance();  // now carrying: moverobot(1,1) is out
  REQUIRE(r.out() == "moverobot: moverobot(1,1)");
  r.event("stop");
  r.event("resume");
  CHECK(r.commands().size() == 4);  // still waiting for the interrupted command's reply
  r.robot.fail(r.bus);              // the halt caused by the alarm, reported now
  CHECK(r.answers().empty());
  CHECK(r.out() == "moverobot: moverobot(1,1)");
  while (r.command_out()) r.advance();
  CHECK(r.answers() == std::vector<std::string>{"movedProduct: result(SLOT1)"});
  CHECK(r.commands().size() == 9);
}

TEST_CASE("a move done during the stop is not repeated", "[cargorobot]") {
  Rig r;
  r.manual();
  r.robot.fail_on_alarm = false;
  r.move("SLOT1");
  r.event("stop");
  r.robot.complete(r.bus);  // it reached the port just as the alarm came
  CHECK_FALSE(r.command_out());
  r.event("resume");
  CHECK(r.out() == "setdirection: dir(down)");
  while (r.command_out()) r.advance();
  CHECK(r.commands() == slot1_pipeline);
}

TEST_CASE("a move_product while stopped waits for the resume", "[cargorobot]") {
  Rig r;
  r.event("stop");
  r.move("SLOT1");
  CHECK(r.commands().empty());
  r.event("resume");
  CHECK(r.commands() == slot1_pipeline);
}

TEST_CASE("a real failure goes HOME, then moveProductFailed", "[cargorobot]") {
  SECTION("path to the IOPort blocked") {
    Rig r;
    r.robot.blocked = {"moverobot(0,4)"};
    r.move("SLOT1");
    CHECK(r.commands() == std::vector<std::string>{"moverobot: moverobot(0,4)", "moverobot: moverobot(0,0)",
                                                   "setdirection: dir(down)"});
    CHECK(r.answers() == std::vector<std::string>{"moveProductFailed: fail(path_blocked_to_ioport)"});
    CHECK_FALSE(r.cr.carrying());
    CHECK(r.cr.failure() == "path_blocked_to_ioport");
  }
  SECTION("no container at the IOPort") {
    Rig r;
    r.gripper.fail_take = true;
    r.move("SLOT1");
    CHECK(r.commands() == std::vector<std::string>{"moverobot: moverobot(0,4)", "setdirection: dir(down)",
                                                   "take_container: take(ioport)", "moverobot: moverobot(0,0)",
                                                   "setdirection: dir(down)"});
    CHECK(r.answers() == std::vector<std::string>{"moveProductFailed: fail(no_container_at_ioport)"});
  }
  SECTION("path to the slot blocked: the container comes HOME on board") {
    CargoRobotConfig cfg;
    cfg.carry_retries = 0;  // (the retries have a test of their own)
    Rig r(cfg);
    r.robot.blocked = {"moverobot(1,1)"};
    r.move("SLOT1");
    const auto c = r.commands();
    REQUIRE(c.size() == 6);
    CHECK(c[3] == "moverobot: moverobot(1,1)");
    CHECK(c[4] == "moverobot: moverobot(0,0)");
    CHECK(r.answers() == std::vector<std::string>{"moveProductFailed: fail(path_blocked_to_slot_carrying)"});
    CHECK(r.cr.carrying());
    CHECK(logged(r.bus, "release_container").empty());
  }
  SECTION("release fails") {
    Rig r;
    r.gripper.fail_release = true;
    r.move("SLOT1");
    CHECK(r.commands().back() == "setdirection: dir(down)");
    CHECK(r.answers() == std::vector<std::string>{"moveProductFailed: fail(release_failed_carrying)"});
    CHECK(r.cr.carrying());
  }
}

TEST_CASE("the way HOME blocked too: retries after a pause, then failed anyway", "[cargorobot]") {
  CargoRobotConfig cfg;
  cfg.home_retries = 2;
  cfg.retry_pause_s = 1.5;
  Rig r(cfg);
  r.robot.blocked = {"moverobot(0,4)", "moverobot(0,0)"};
  r.bus.set_now(10.0);
  r.move("SLOT1");
  CHECK(r.commands().size() == 2);  // the failed try, the first HOME attempt
  CHECK(r.cr.task() == "returning HOME after path_blocked_to_ioport (way blocked, retrying)");
  r.cr.tick(11.4, r.bus);  // before the pause ends: nothing
  r.bus.deliver();
  CHECK(r.commands().size() == 2);
  r.bus.set_now(11.5);
  r.cr.tick(11.5, r.bus);
  r.bus.deliver();
  CHECK(r.commands().size() == 3);
  CHECK(r.answers().empty());
  r.bus.set_now(13.0);
  r.cr.tick(13.0, r.bus);
  r.bus.deliver();
  CHECK(r.commands() == std::vector<std::string>{"moverobot: moverobot(0,4)", "moverobot: moverobot(0,0)",
                                                 "moverobot: moverobot(0,0)", "moverobot: moverobot(0,0)"});
  CHECK(r.answers() == std::vector<std::string>{"moveProductFailed: fail(path_blocked_to_ioport)"});
  CHECK(r.cr.home_blocked());
  CHECK(r.cr.phase() == RobotPhase::idle);
}

TEST_CASE("the way to the slot blocked with the container on board: retries, then HOME on board", "[cargorobot]") {
  CargoRobotConfig cfg;
  cfg.carry_retries = 2;
  cfg.retry_pause_s = 1.5;
  Rig r(cfg);
  r.robot.blocked = {"moverobot(1,1)"};
  r.bus.set_now(10.0);
  r.move("SLOT1");
  CHECK(r.commands().size() == 4);  // to the IOPort, the turn, the take, the failed carry
  CHECK(r.cr.task() == "carrying to SLOT1 (way blocked, retrying)");
  CHECK(r.answers().empty());
  r.cr.tick(11.4, r.bus);  // before the pause ends: nothing
  r.bus.deliver();
  CHECK(r.commands().size() == 4);
  r.bus.set_now(11.5);
  r.cr.tick(11.5, r.bus);
  r.bus.deliver();
  CHECK(r.commands().back() == "moverobot: moverobot(1,1)");
  CHECK(r.commands().size() == 5);
  SECTION("the way clears: the job goes on and the container is stored") {
    r.robot.blocked.clear();
    r.bus.set_now(13.0);
    r.cr.tick(13.0, r.bus);
    r.bus.deliver();
    CHECK(r.answers() == std::vector<std::string>{"movedProduct: result(SLOT1)"});
    CHECK_FALSE(r.cr.carrying());
  }
  SECTION("still blocked after the last retry: HOME on board, then failed") {
    r.bus.set_now(13.0);
    r.cr.tick(13.0, r.bus);
    r.bus.deliver();
    const auto c = r.commands();
    REQUIRE(c.size() == 8);
    CHECK(c[5] == "moverobot: moverobot(1,1)");
    CHECK(c[6] == "moverobot: moverobot(0,0)");
    CHECK(r.answers() == std::vector<std::string>{"moveProductFailed: fail(path_blocked_to_slot_carrying)"});
    CHECK(r.cr.carrying());
    // the robot is loaded with that container: the next job is refused without moving
    r.move("SLOT2");
    CHECK(r.answers().back() == "moveProductFailed: fail(robot_loaded)");
    CHECK(r.commands().size() == 8);
  }
}

TEST_CASE("the way HOME blocked after the release: the container is stored, movedProduct", "[cargorobot]") {
  CargoRobotConfig cfg;
  cfg.home_retries = 0;
  Rig r(cfg);
  r.robot.blocked = {"moverobot(0,0)"};
  r.move("SLOT1");
  CHECK(r.answers() == std::vector<std::string>{"movedProduct: result(SLOT1)"});
  CHECK(r.cr.home_blocked());
  CHECK_FALSE(r.cr.carrying());
}

TEST_CASE("busy and unknown slots are refused at once", "[cargorobot]") {
  Rig r;
  r.manual();
  r.move("SLOT5");
  CHECK(r.answers() == std::vector<std::string>{"moveProductFailed: fail(unknown_slot)"});
  r.move("SLOT9");
  r.move("SLOT1");
  r.move("SLOT2");
  CHECK(r.answers() == std::vector<std::string>{"moveProductFailed: fail(unknown_slot)",
                                                "moveProductFailed: fail(unknown_slot)",
                                                "moveProductFailed: fail(busy)"});
  CHECK(r.cr.slot() == "SLOT1");
  CHECK(r.commands().size() == 1);
}
