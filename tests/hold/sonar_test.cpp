#include "hold/sonar.hpp"

#include <catch2/catch.hpp>

#include "cargo_fixtures.hpp"
#include "hold/cargoservice.hpp"

using namespace cargotwin;
using namespace cargotwin::hold;
using hold::testing::logged;

namespace {

constexpr double dt = 0.1;  // 10 Hz readings

struct Rig {
  sim::Bus bus;
  Sonar sonar;  // DFREE 30 cm: near < 15, free band 15..30, far > 30
  // readings of d_cm at t0, t0+dt, ... up to t1 (inclusive), times as k*dt like a controller makes them
  void feed(double t0, double t1, double d_cm, bool valid = true) {
    const int n = static_cast<int>((t1 - t0) / dt + 0.5);
    for (int k = 0; k <= n; ++k) {
      const double t = t0 + k * dt;
      bus.set_now(t);
      sonar.on_reading(t, d_cm, valid, bus);
    }
    bus.deliver();
  }
  // time of the first logged message with that id (-1 if none)
  double t_of(const std::string& id) const {
    for (const auto& m : bus.log())
      if (m.id == id) return m.t;
    return -1.0;
  }
};

}  // namespace

TEST_CASE("a container is triggered after exactly 3 s of presence, not 2.9", "[sonar]") {
  Rig r;
  r.feed(0.0, 0.9, 22.0);   // empty port
  r.feed(1.0, 3.9, 5.0);    // near readings spanning 2.9 s
  CHECK(logged(r.bus, "container_trigger").empty());
  CHECK_FALSE(r.sonar.present());
  r.feed(4.0, 4.0, 5.0);    // the reading 3.0 s after the first near one
  CHECK(logged(r.bus, "container_trigger") == std::vector<std::string>{"container_trigger: container_trigger(5)"});
  CHECK(r.t_of("container_trigger") == Approx(4.0));
  CHECK(r.sonar.present());
  r.feed(4.1, 8.0, 5.0);    // still there: once per presence
  CHECK(logged(r.bus, "container_trigger").size() == 1);
}

TEST_CASE("a 2.9 s presence that ends triggers nothing, and the count restarts", "[sonar]") {
  Rig r;
  r.feed(0.0, 2.9, 4.0);
  r.feed(3.0, 3.0, 20.0);   // back to free: the run is broken
  r.feed(3.1, 6.0, 4.0);    // 2.9 s again
  CHECK(logged(r.bus, "container_trigger").empty());
  CHECK(logged(r.bus, "container_absence").empty());  // no trigger, so nothing to be absent
  r.feed(6.1, 6.1, 4.0);
  CHECK(r.t_of("container_trigger") == Approx(6.1));
}

TEST_CASE("absence once per presence, at the first free-band reading", "[sonar]") {
  Rig r;
  r.feed(0.0, 3.0, 5.26);
  CHECK(logged(r.bus, "container_trigger") == std::vector<std::string>{"container_trigger: container_trigger(5.3)"});
  r.feed(3.1, 3.1, 15.0);  // DFREE/2 itself is the free band
  CHECK(logged(r.bus, "container_absence") == std::vector<std::string>{"container_absence: container_absence(15)"});
  CHECK(r.t_of("container_absence") == Approx(3.1));
  r.feed(3.2, 5.0, 25.0);
  CHECK(logged(r.bus, "container_absence").size() == 1);
  CHECK_FALSE(r.sonar.present());
}

TEST_CASE("fault after 3.0 s out of range, not 2.9 s", "[sonar]") {
  Rig r;
  r.feed(0.0, 2.9, 45.0);
  CHECK(logged(r.bus, "sonar_error").empty());
  CHECK_FALSE(r.sonar.fault());
  r.feed(3.0, 3.0, 45.0);
  CHECK(logged(r.bus, "sonar_error") == std::vector<std::string>{"sonar_error: sonar_error(out_of_range)"});
  CHECK(r.t_of("sonar_error") == Approx(3.0));
  CHECK(std::string(r.sonar.status()) == "fault");
  r.feed(3.1, 10.0, 45.0);  // staying out of range: one error
  CHECK(logged(r.bus, "sonar_error").size() == 1);
}

TEST_CASE("DFREE itself is in range", "[sonar]") {
  Rig r;
  r.feed(0.0, 5.0, 30.0);
  CHECK(logged(r.bus, "sonar_error").empty());
}

TEST_CASE("recovery on the first reading back in range", "[sonar]") {
  Rig r;
  r.feed(0.0, 4.0, 50.0);
  REQUIRE(r.sonar.fault());
  r.feed(4.1, 4.1, 30.0);  // exactly DFREE: in range
  CHECK(logged(r.bus, "problem_solved") == std::vector<std::string>{"problem_solved: problem_solved(ok)"});
  CHECK(r.t_of("problem_solved") == Approx(4.1));
  CHECK_FALSE(r.sonar.fault());
  CHECK(std::string(r.sonar.status()) == "ok");
  r.feed(4.2, 6.0, 20.0);
  CHECK(logged(r.bus, "problem_solved").size() == 1);
}

TEST_CASE("a 2.5 s out-of-range burst stops nothing", "[sonar]") {
  Rig r;
  CargoService cs(hold::testing::tf25_by_hand());
  r.bus.attach(&cs);
  r.feed(0.0, 1.0, 20.0);
  r.feed(1.1, 3.6, 80.0);   // 2.5 s span
  r.feed(3.7, 8.0, 20.0);
  CHECK(logged(r.bus, "sonar_error").empty());
  CHECK(logged(r.bus, "stop").empty());
  CHECK(logged(r.bus, "led_changed").empty());
  CHECK_FALSE(cs.stopped());
  // and the same burst lasting 3 s does stop it (the rig is not blind)
  r.feed(8.1, 11.1, 80.0);
  CHECK(logged(r.bus, "stop") == std::vector<std::string>{"stop: stop(out_of_range)"});
  CHECK(cs.stopped());
}

TEST_CASE("a silent sensor for 3 s is a fault with cause silent", "[sonar]") {
  Rig r;
  r.feed(0.0, 1.0, 20.0);
  r.feed(1.1, 4.0, 0.0, false);  // 2.9 s of silence
  CHECK(logged(r.bus, "sonar_error").empty());
  r.feed(4.1, 4.1, 0.0, false);
  CHECK(logged(r.bus, "sonar_error") == std::vector<std::string>{"sonar_error: sonar_error(silent)"});
  CHECK(r.sonar.fault_cause() == "silent");
  CHECK_FALSE(r.sonar.last_valid());
  r.feed(4.2, 4.2, 20.0);
  CHECK(logged(r.bus, "problem_solved") == std::vector<std::string>{"problem_solved: problem_solved(ok)"});
  CHECK(r.sonar.last_cm() == 20.0);
}

TEST_CASE("a missing reading breaks a presence run", "[sonar]") {
  Rig r;
  r.feed(0.0, 2.0, 5.0);
  r.feed(2.1, 2.1, 0.0, false);
  r.feed(2.2, 5.1, 5.0);  // 2.9 s since the run restarted
  CHECK(logged(r.bus, "container_trigger").empty());
  r.feed(5.2, 5.2, 5.0);
  CHECK(r.t_of("container_trigger") == Approx(5.2));
}

TEST_CASE("presence survives a fault", "[sonar]") {
  Rig r;
  r.feed(0.0, 3.0, 5.0);
  REQUIRE(r.sonar.present());
  r.feed(3.1, 6.1, 60.0);
  REQUIRE(r.sonar.fault());
  r.feed(6.2, 10.0, 5.0);  // recovered, container still there: no second trigger
  CHECK(logged(r.bus, "problem_solved").size() == 1);
  CHECK(logged(r.bus, "container_trigger").size() == 1);
  r.feed(10.1, 10.1, 20.0);
  CHECK(logged(r.bus, "container_absence").size() == 1);
}
