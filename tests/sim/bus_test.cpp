// The message bus and payload terms, without physics.
#include <catch2/catch.hpp>

#include "sim/bus.hpp"
#include "sim/term.hpp"

using namespace cargotwin::sim;

namespace {
struct Rec : Actor {
  explicit Rec(std::string n) : n_(std::move(n)) {}
  const std::string& name() const override { return n_; }
  void on_message(const Message& m, Bus& bus) override {
    got.push_back(m.id);
    if (m.id == "ping") bus.reply("pong", n_, m.from, "pong(1)");
  }
  std::string n_;
  std::vector<std::string> got;
};
}  // namespace

TEST_CASE("messages are logged at send time in the original form and delivered in order", "[bus]") {
  Bus bus;
  Rec a("a"), b("b"), c("c");
  bus.attach(&a);
  bus.attach(&b);
  bus.attach(&c);
  bus.set_now(1.5);
  bus.request("ping", "a", "b", "ping(x)");
  bus.emit("tick", "c", "tick(1)");
  CHECK(bus.log().size() == 2);
  CHECK(bus.log()[0].qak() == "msg(ping,request,a,b,ping(x),1)");
  CHECK(bus.log()[1].qak() == "msg(tick,event,c,none,tick(1),2)");
  CHECK(bus.log()[0].t == 1.5);
  bus.deliver();
  // b got the ping and the event; its reply (sent while delivering) reached a in the same round
  CHECK(b.got == std::vector<std::string>{"ping", "tick"});
  CHECK(a.got == std::vector<std::string>{"tick", "pong"});
  CHECK(c.got.empty());  // the sender of an event does not hear it
  CHECK(bus.log()[2].qak() == "msg(pong,reply,b,a,pong(1),3)");
  CHECK(bus.idle());
}

TEST_CASE("a message loop is a broken invariant, not a hang", "[bus]") {
  struct Echo : Actor {
    std::string n = "e";
    const std::string& name() const override { return n; }
    void on_message(const Message&, Bus& bus) override { bus.dispatch("again", n, n, "again(1)"); }
  } e;
  Bus bus;
  bus.attach(&e);
  bus.dispatch("again", "x", "e", "again(0)");
  CHECK_THROWS_AS(bus.deliver(), std::logic_error);
}

TEST_CASE("payload terms", "[term]") {
  auto t = parse_term("moverobotfailed(wwl,r(1,2))");
  REQUIRE(t);
  CHECK(t->functor == "moverobotfailed");
  CHECK(t->args == std::vector<std::string>{"wwl", "r(1,2)"});
  CHECK(parse_term("ok")->args.empty());
  CHECK(parse_term("slot()")->args.empty());
  CHECK_FALSE(parse_term("bad(1"));
  CHECK_FALSE(parse_term("(1)"));
  CHECK_FALSE(parse_term("a(b))c)"));
  CHECK(first_arg("slot(SLOT1)") == "SLOT1");
  CHECK(make_term("dir", {"down"}) == "dir(down)");
}
