#include "hold/cargoservice.hpp"

#include <catch2/catch.hpp>

#include "cargo_fixtures.hpp"
#include "sim/term.hpp"
#include "hold/led.hpp"
#include "hold/productservice.hpp"

using namespace cargotwin;
using namespace cargotwin::hold;
using hold::testing::events_since;
using hold::testing::logged;
using hold::testing::Recorder;
using hold::testing::seq_of;

namespace {

// a cargorobot that holds each move_product until the test finishes it
class FakeCargoRobot : public sim::Actor {
 public:
  const std::string& name() const override { return name_; }
  void on_message(const sim::Message& m, sim::Bus&) override {
    if (m.id == "move_product") moves.push_back(m);
  }
  void succeed(sim::Bus& bus) {
    REQUIRE(!moves.empty());
    const auto m = moves.front();
    moves.erase(moves.begin());
    bus.reply("movedProduct", name_, m.from, "result(" + sim::first_arg(m.payload) + ")");
    bus.deliver();
  }
  void fail(sim::Bus& bus, const std::string& reason) {
    REQUIRE(!moves.empty());
    const auto m = moves.front();
    moves.erase(moves.begin());
    bus.reply("moveProductFailed", name_, m.from, "fail(" + reason + ")");
    bus.deliver();
  }
  std::vector<sim::Message> moves;

 private:
  std::string name_ = "cargorobot";
};

struct Rig {
  sim::Bus bus;
  ProductService ps{{{1, "a", 100}, {2, "b", 200}, {3, "c", 300}, {4, "d", 10}, {5, "e", 10}, {6, "f", 10},
                     {7, "g", 10}, {8, "h", 10}, {9, "big", 501}, {10, "b2", 200.5}}};
  CargoService cs;
  FakeCargoRobot robot;
  Recorder client{"client"};
  Led led;
  explicit Rig(CargoConfig cfg = {}) : cs(hold::testing::tf25_by_hand(), cfg) {
    bus.attach(&ps);
    bus.attach(&cs);
    bus.attach(&robot);
    bus.attach(&client);
    bus.attach(&led);
  }
  void at(double t) { bus.set_now(t); }
  void load(int pid) { load_text("product(" + std::to_string(pid) + ")"); }
  void load_text(const std::string& payload) {
    bus.request("load_product", "client", "cargoservice", payload);
    bus.deliver();
  }
  void sonar(const std::string& id, const std::string& arg) {
    bus.emit(id, "sonar", id + "(" + arg + ")");
    bus.deliver();
  }
  void container_arrives() { sonar("container_trigger", "5"); }
  void container_taken() { sonar("container_absence", "20"); }
  // a whole successful load: accepted, the container comes, the robot carries it, it leaves the port
  void load_ok(int pid) {
    load(pid);
    container_arrives();
    REQUIRE(robot.moves.size() == 1);
    container_taken();
    robot.succeed(bus);
  }
  std::string last_reply() const { return client.replies().empty() ? "" : client.replies().back(); }
};

}  // namespace

TEST_CASE("unknown product is refused, with or without a numeric PID", "[cargoservice]") {
  Rig r;
  r.load(99);
  CHECK(r.last_reply() == "loadRefused: refused(unknown_product)");
  r.load_text("product(abc)");
  CHECK(r.last_reply() == "loadRefused: refused(unknown_product)");
  CHECK(logged(r.bus, "getProduct") == std::vector<std::string>{"getProduct: product(99)"});  // abc not looked up
  CHECK(logged(r.bus, "slot_changed").empty());
  REQUIRE(r.cs.requests().size() == 2);
  for (const auto& q : r.cs.requests()) {
    CHECK(q.outcome == Outcome::rejected);
    CHECK(q.reason == "unknown_product");
    CHECK(q.slot.empty());
    CHECK(q.t_done >= 0.0);
  }
}

TEST_CASE("overweight: current load + weight above MaxLoad", "[cargoservice]") {
  Rig r;
  r.load(9);  // 501 kg into an empty hold of 500
  CHECK(r.last_reply() == "loadRefused: refused(overweight)");
  r.load_ok(3);  // 300
  r.load(10);    // 300 + 200.5 > 500
  CHECK(r.last_reply() == "loadRefused: refused(overweight)");
  CHECK(r.cs.current_load_kg() == 300.0);
  CHECK(r.cs.requests()[2].reason == "overweight");
}

TEST_CASE("equality at MaxLoad is accepted: 300 + 200 of 500", "[cargoservice]") {
  Rig r;
  r.load_ok(3);
  r.load_ok(2);
  CHECK(r.cs.current_load_kg() == 500.0);
  CHECK(r.cs.requests()[1].outcome == Outcome::loaded);
  CHECK(r.client.replies() == std::vector<std::string>{"loadedProduct: slot(SLOT1)", "loadedProduct: slot(SLOT2)"});
  r.load(4);  // now any weight is too much
  CHECK(r.last_reply() == "loadRefused: refused(overweight)");
}

TEST_CASE("four loads fill SLOT1..SLOT4 in name order, then hold_full; SLOT5 never", "[cargoservice]") {
  Rig r;
  for (int pid : {4, 5, 6, 7}) r.load_ok(pid);
  CHECK(r.client.replies() == std::vector<std::string>{"loadedProduct: slot(SLOT1)", "loadedProduct: slot(SLOT2)",
                                                       "loadedProduct: slot(SLOT3)", "loadedProduct: slot(SLOT4)"});
  r.load(8);
  CHECK(r.last_reply() == "loadRefused: refused(hold_full)");
  CHECK(r.cs.current_load_kg() == 40.0);
  const auto pids = r.cs.slot_pids();
  CHECK(pids.size() == 4);
  CHECK(pids.count("SLOT5") == 0);
  CHECK(pids.at("SLOT1") == 4);
  CHECK(pids.at("SLOT4") == 7);
  for (const auto& e : logged(r.bus, "slot_changed")) CHECK(e.find("SLOT5") == std::string::npos);
}

TEST_CASE("overweight is decided before hold_full", "[cargoservice]") {
  Rig r;
  for (int pid : {4, 5, 6, 7}) r.load_ok(pid);
  r.load(9);  // both full and too heavy
  CHECK(r.last_reply() == "loadRefused: refused(overweight)");
}

TEST_CASE("a slot changes reserved -> occupied, and a failure gives it back to the next request", "[cargoservice]") {
  Rig r;
  r.load_ok(4);  // SLOT1
  const auto from = r.bus.log().size() + 1;
  r.load(5);     // SLOT2 reserved
  CHECK(r.last_reply() == "loadedProduct: slot(SLOT2)");
  r.container_arrives();
  r.robot.fail(r.bus, "path_blocked_to_slot_carrying");
  CHECK(events_since(r.bus, from) == std::vector<std::string>{"slot_changed: slot_changed(SLOT2,reserved)",
                                                              "container_trigger: container_trigger(5)",
                                                              "slot_changed: slot_changed(SLOT2,free)"});
  const auto& failed = r.cs.requests()[1];
  CHECK(failed.outcome == Outcome::failed);
  CHECK(failed.reason == "path_blocked_to_slot_carrying");
  CHECK(failed.slot == "SLOT2");
  CHECK(r.cs.current_load_kg() == 10.0);
  // the container is still at the port (the sonar never said it left): the next one goes at once
  r.load(6);
  CHECK(r.last_reply() == "loadedProduct: slot(SLOT2)");
  CHECK(r.robot.moves.size() == 1);
  r.robot.succeed(r.bus);
  CHECK(r.cs.slot_pids().at("SLOT2") == 6);
  CHECK(r.cs.current_load_kg() == 20.0);
}

TEST_CASE("three requests during a load wait and are decided in arrival order", "[cargoservice]") {
  Rig r;
  r.load(1);  // 100 kg -> SLOT1
  r.container_arrives();
  REQUIRE(r.robot.moves.size() == 1);
  r.container_taken();
  r.at(1.0);
  r.load(99);  // unknown
  r.load(2);   // 200 kg
  r.load(9);   // 501 kg: overweight
  // nothing of them is decided while the first one moves
  CHECK(logged(r.bus, "getProduct").size() == 1);
  CHECK(r.client.replies().size() == 1);
  for (std::size_t i = 1; i < 4; ++i) CHECK(r.cs.requests()[i].waiting == Waiting::queued);
  CHECK(r.cs.requests()[0].waiting == Waiting::moving);

  r.at(2.0);
  r.robot.succeed(r.bus);  // first ends: 99 is refused, 2 is accepted and waits for its container
  CHECK(r.cs.requests()[2].waiting == Waiting::waiting_container);
  CHECK(r.cs.requests()[3].waiting == Waiting::queued);
  CHECK(logged(r.bus, "getProduct").size() == 3);  // 9 not looked up yet
  r.at(3.0);
  r.container_arrives();
  r.container_taken();
  r.robot.succeed(r.bus);

  const auto& b = r.bus;
  const auto moved1 = seq_of(b, "movedProduct", "result(SLOT1)");
  const auto get99 = seq_of(b, "getProduct", "product(99)");
  const auto ref99 = seq_of(b, "loadRefused", "refused(unknown_product)");
  const auto get2 = seq_of(b, "getProduct", "product(2)");
  const auto acc2 = seq_of(b, "loadedProduct", "slot(SLOT2)");
  const auto moved2 = seq_of(b, "movedProduct", "result(SLOT2)");
  const auto get9 = seq_of(b, "getProduct", "product(9)");
  const auto ref9 = seq_of(b, "loadRefused", "refused(overweight)");
  const auto req9 = r.cs.requests()[3].seq;
  CHECK(req9 < moved1);
  CHECK(moved1 < get99);
  CHECK(get99 < ref99);
  CHECK(ref99 < get2);
  CHECK(get2 < acc2);
  CHECK(acc2 < moved2);
  CHECK(moved2 < get9);
  CHECK(get9 < ref9);
  CHECK(r.client.replies() == std::vector<std::string>{"loadedProduct: slot(SLOT1)", "loadRefused: refused(unknown_product)",
                                                       "loadedProduct: slot(SLOT2)", "loadRefused: refused(overweight)"});
  // records keep arrival order and times
  CHECK(r.cs.requests()[1].t_request == 1.0);
  CHECK(r.cs.requests()[1].t_decided == 2.0);
  CHECK(r.cs.requests()[3].t_decided == 3.0);
  CHECK(r.cs.requests()[2].t_done == 3.0);
  CHECK(r.cs.current() == nullptr);
}

TEST_CASE("productservice outage: productservice_unavailable after the timeout", "[cargoservice]") {
  Rig r;
  r.ps.set_outage(true);
  r.at(10.0);
  r.load(1);
  r.load(2);  // queued behind it
  CHECK(r.cs.requests()[0].waiting == Waiting::product_lookup);
  r.at(14.9);
  r.cs.tick(14.9, r.bus);
  r.bus.deliver();
  CHECK(r.client.replies().empty());
  r.ps.set_outage(false);  // the registry is back, but the first question was lost
  r.at(15.0);
  r.cs.tick(15.0, r.bus);
  r.bus.deliver();
  REQUIRE(!r.client.replies().empty());
  CHECK(r.client.replies().front() == "loadRefused: refused(productservice_unavailable)");
  CHECK(r.cs.requests()[0].outcome == Outcome::rejected);
  CHECK(r.cs.requests()[0].t_decided == 15.0);
  // the next one was asked only now, and answered
  CHECK(r.client.replies().back() == "loadedProduct: slot(SLOT1)");
  CHECK(r.bus.log()[seq_of(r.bus, "getProduct", "product(2)") - 1].t == 15.0);
}

TEST_CASE("a late look-up answer for another product is ignored", "[cargoservice]") {
  Rig r;
  r.ps.set_outage(true);
  r.load(1);
  r.cs.tick(5.0, r.bus);
  r.bus.deliver();
  r.load(2);  // looked up, answer lost too
  r.bus.reply("getProductAnswer", "productservice", "cargoservice",
              R"(product({"productId":1,"name":"a","weight":100}))");  // about 1, not 2
  r.bus.deliver();
  CHECK(r.cs.requests()[1].waiting == Waiting::product_lookup);
  CHECK(logged(r.bus, "loadedProduct").empty());
}

TEST_CASE("a container that arrived before the acceptance is remembered", "[cargoservice]") {
  Rig r;
  r.container_arrives();
  CHECK(r.cs.container_present());
  r.load(1);
  // accepted and sent to the robot in the same round, with no second trigger
  REQUIRE(r.robot.moves.size() == 1);
  CHECK(r.robot.moves[0].payload == "product(SLOT1)");
  CHECK(r.robot.moves[0].seq > seq_of(r.bus, "loadedProduct", "slot(SLOT1)"));
  CHECK(r.cs.requests()[0].waiting == Waiting::moving);
}

TEST_CASE("without a container the accepted request waits; a container that left does not count", "[cargoservice]") {
  Rig r;
  r.container_arrives();
  r.container_taken();
  r.load(1);
  CHECK(r.robot.moves.empty());
  CHECK(r.cs.requests()[0].waiting == Waiting::waiting_container);
  CHECK(r.cs.requests()[0].outcome == Outcome::pending);
  r.container_arrives();
  CHECK(r.robot.moves.size() == 1);
}

TEST_CASE("a container left at the port by a request that did not take it is not carried for another product",
          "[cargoservice]") {
  Rig r;
  SECTION("rejected: the next product waits until the port was empty and a container came again") {
    r.container_arrives();
    r.load(9);  // 501 kg: overweight, its container stays at the port
    CHECK(r.last_reply() == "loadRefused: refused(overweight)");
    REQUIRE(r.cs.left_at_port() == 9);
    r.load(4);
    CHECK(r.last_reply() == "loadedProduct: slot(SLOT1)");
    CHECK(r.robot.moves.empty());
    CHECK(r.cs.requests()[1].waiting == Waiting::waiting_container);
    r.container_taken();
    CHECK_FALSE(r.cs.left_at_port());
    CHECK(r.robot.moves.empty());
    r.container_arrives();
    CHECK(r.robot.moves.size() == 1);
  }
  SECTION("failed before the pickup: another product waits, a retry of the same product takes it") {
    r.load(4);
    r.container_arrives();
    r.robot.fail(r.bus, "path_blocked_to_ioport");
    CHECK(r.cs.left_at_port() == 4);
    const bool retry = GENERATE(false, true);
    r.load(retry ? 4 : 5);
    if (retry) {
      REQUIRE(r.robot.moves.size() == 1);
      r.robot.succeed(r.bus);
      CHECK(r.cs.slot_pids().at("SLOT1") == 4);
      CHECK_FALSE(r.cs.left_at_port());
    } else {
      CHECK(r.robot.moves.empty());
      CHECK(r.cs.requests()[1].waiting == Waiting::waiting_container);
    }
  }
  SECTION("failed with the container on board: the port holds nobody's container") {
    r.load(4);
    r.container_arrives();
    r.robot.fail(r.bus, "path_blocked_to_slot_carrying");
    CHECK_FALSE(r.cs.left_at_port());
  }
}

TEST_CASE("sonar_error stops, lights the LED, and nothing new starts; problem_solved resumes", "[cargoservice]") {
  Rig r;
  r.load(1);  // accepted, waiting for its container
  const auto from = r.bus.log().size() + 1;
  r.sonar("sonar_error", "out_of_range");
  CHECK(events_since(r.bus, from) == std::vector<std::string>{"sonar_error: sonar_error(out_of_range)",
                                                              "stop: stop(out_of_range)", "led_changed: led_changed(on)",
                                                              "sonar_changed: sonar_changed(fault)"});
  CHECK(r.cs.stopped());
  CHECK(r.cs.led_on());
  CHECK_FALSE(r.cs.sonar_ok());
  CHECK(r.led.lit(0));
  // while stopped: the container comes but no move starts; a new request is not looked up
  r.container_arrives();
  r.load(2);
  CHECK(r.robot.moves.empty());
  CHECK(logged(r.bus, "getProduct").size() == 1);
  CHECK(r.cs.requests()[1].waiting == Waiting::queued);
  r.sonar("sonar_error", "out_of_range");  // a second error changes nothing
  CHECK(logged(r.bus, "stop").size() == 1);

  const auto from2 = r.bus.log().size() + 1;
  r.sonar("problem_solved", "ok");
  CHECK(events_since(r.bus, from2) == std::vector<std::string>{"problem_solved: problem_solved(ok)",
                                                               "led_changed: led_changed(off)",
                                                               "sonar_changed: sonar_changed(ok)", "resume: resume(ok)"});
  CHECK_FALSE(r.led.lit(0));
  CHECK_FALSE(r.cs.stopped());
  // the interrupted request goes on, and only it: the queued one waits for its end
  REQUIRE(r.robot.moves.size() == 1);
  CHECK(r.robot.moves[0].payload == "product(SLOT1)");
  CHECK(r.robot.moves[0].seq > seq_of(r.bus, "resume", "resume(ok)"));
  CHECK(logged(r.bus, "getProduct").size() == 1);
  r.container_taken();
  r.robot.succeed(r.bus);
  CHECK(logged(r.bus, "getProduct").size() == 2);
  CHECK(r.last_reply() == "loadedProduct: slot(SLOT2)");
}

TEST_CASE("a request arriving while stopped and idle is looked up only after the resume", "[cargoservice]") {
  Rig r;
  r.sonar("sonar_error", "silent");
  CHECK(logged(r.bus, "stop") == std::vector<std::string>{"stop: stop(silent)"});
  r.load(1);
  CHECK(logged(r.bus, "getProduct").empty());
  CHECK(r.client.replies().empty());
  r.sonar("problem_solved", "ok");
  CHECK(seq_of(r.bus, "getProduct", "product(1)") > seq_of(r.bus, "resume", "resume(ok)"));
  CHECK(r.last_reply() == "loadedProduct: slot(SLOT1)");
}

TEST_CASE("every request ends in exactly one outcome, pending ones say what they wait for", "[cargoservice]") {
  Rig r;
  r.load_ok(1);
  r.load(99);
  r.load(2);
  r.load(3);
  const auto& q = r.cs.requests();
  REQUIRE(q.size() == 4);
  CHECK(q[0].outcome == Outcome::loaded);
  CHECK(!q[0].waiting.has_value());
  CHECK(q[1].outcome == Outcome::rejected);
  CHECK(q[2].outcome == Outcome::pending);
  CHECK(q[2].waiting == Waiting::waiting_container);
  CHECK(q[3].outcome == Outcome::pending);
  CHECK(q[3].waiting == Waiting::queued);
  CHECK(q[0].seq < q[1].seq);
  const auto& slots = r.cs.slots();
  CHECK(slots[0].status == SlotStatus::occupied);
  CHECK(slots[1].status == SlotStatus::reserved);
  CHECK(slots[1].pid == 2);
  CHECK(slots[2].status == SlotStatus::free);
}

TEST_CASE("configuration: MaxLoad from the config, bad values refused", "[cargoservice]") {
  CargoConfig cfg;
  cfg.max_load_kg = 150;
  Rig r(cfg);
  r.load_ok(1);  // 100
  r.load(2);     // 300 > 150
  CHECK(r.last_reply() == "loadRefused: refused(overweight)");
  cfg.max_load_kg = 0;
  CHECK_THROWS_AS(CargoService(hold::testing::tf25_by_hand(), cfg), std::invalid_argument);
}

TEST_CASE("a look-up answer whose productId an int cannot hold is about no product of ours", "[cargoservice][hostile]") {
  Rig r;
  r.ps.set_outage(true);
  r.load(1);
  // 4294967297 = 2^32 + 1: cut to an int it would be product 1
  r.bus.reply("getProductAnswer", "productservice", "cargoservice", R"(product({"productId":4294967297,"name":"a","weight":100}))");
  r.bus.deliver();
  CHECK(r.cs.requests()[0].waiting == Waiting::product_lookup);
  CHECK(logged(r.bus, "loadedProduct").empty());
  CHECK(logged(r.bus, "loadRefused").empty());
  // the real answer still decides it
  r.bus.reply("getProductAnswer", "productservice", "cargoservice", R"(product({"productId":1,"name":"a","weight":100}))");
  r.bus.deliver();
  CHECK(logged(r.bus, "loadedProduct") == std::vector<std::string>{"loadedProduct: slot(SLOT1)"});
}
