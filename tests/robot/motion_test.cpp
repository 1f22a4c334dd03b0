// The basicrobot driving the physical robot in the tf25 hold (robot/basicrobot.cpp, robot/ddr.cpp
// in hold/hold_world.cpp's world). Every check is against ground truth (hw.robot().truth()), which
// the controller never sees. The numbers the tests measure are printed.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <string>
#include <vector>

#include "harness.hpp"

using cargotwin::robot::Dir;
using cargotwin::robot::GridCell;
using cargotwin::robot::Wheel;
using cargotwin::robot::testing::deg;
using cargotwin::robot::testing::Harness;
using cargotwin::robot::testing::plan_split;

namespace {

constexpr double pos_tol_m = 0.03;
constexpr double yaw_tol_deg = 3.0;

struct Place {
  const char* name;
  int x, y;
  Dir facing;
};
// the tour of test 1: IOPort, SLOT1, SLOT4, HOME (docs/SYSTEM.md, "The hold")
const Place tour[] = {{"IOPort", 0, 4, Dir::down}, {"SLOT1", 1, 1, Dir::right}, {"SLOT4", 4, 3, Dir::left}, {"HOME", 0, 0, Dir::down}};

// watches the invariants at every physics step: the chassis centre stays in free cells, and the
// names of everything the robot touched (floor excluded; the carried container is allowed)
struct Watch {
  bool left_free = false;
  std::vector<std::string> touched;
  void attach(Harness& h) {
    h.on_step.push_back([this](Harness& hh) {
      if (!hh.hw->robot_cell_free()) left_free = true;
    });
    h.on_tick.push_back([this](Harness& hh) {
      for (const auto& n : hh.touching())
        if (n.rfind("container.", 0) != 0 && std::find(touched.begin(), touched.end(), n) == touched.end()) touched.push_back(n);
    });
  }
  std::string touched_text() const {
    std::string s;
    for (const auto& n : touched) s += n + " ";
    return s;
  }
};

struct Arrival {
  double transit_s = 0;  // from the moverobot request to its reply
  double pos_err_m = 0;  // after setdirection, from the cell's centre
  double yaw_err_deg = 0;
  bool done = false;
};

// moverobot to a place, then setdirection to its facing; errors measured on ground truth
Arrival go(Harness& h, const Place& p) {
  Arrival a;
  const double t0 = h.t();
  const auto r = h.moverobot(p.x, p.y, 90);
  a.transit_s = h.t() - t0;
  a.done = r && r->id == "moverobotdone";
  if (!a.done) return a;
  const auto s = h.setdirection(p.facing);
  a.done = s && s->id == "setdirectiondone";
  a.pos_err_m = h.pos_error(p.x, p.y);
  a.yaw_err_deg = deg(h.yaw_error(p.facing));
  return a;
}

void check_arrival(const Place& p, const Arrival& a) {
  INFO(p.name << " (" << p.x << "," << p.y << "): transit " << a.transit_s << " s, error " << a.pos_err_m * 1000
               << " mm, " << a.yaw_err_deg << " deg");
  CHECK(a.done);
  CHECK(a.pos_err_m < pos_tol_m);
  CHECK(std::abs(a.yaw_err_deg) < yaw_tol_deg);
}

}  // namespace

TEST_CASE("moverobot tours the tf25 places and arrives on the cell centres, touching nothing", "[physics]") {
  Harness h;
  Watch w;
  w.attach(h);
  std::printf("[motion] tour, empty robot:\n");
  for (const auto& p : tour) {
    const Arrival a = go(h, p);
    std::printf("[motion]   -> %-6s (%d,%d) transit %6.2f s  error %5.1f mm  %+5.2f deg\n", p.name, p.x, p.y, a.transit_s,
                a.pos_err_m * 1000, a.yaw_err_deg);
    check_arrival(p, a);
  }
  INFO("touched: " << w.touched_text());
  CHECK(h.hw->fixture_contacts() == 0);
  CHECK(w.touched.empty());
  CHECK_FALSE(w.left_free);
}

TEST_CASE("wheel speed agrees with chassis speed on the floor, and visibly not on a slippery wheel", "[physics]") {
  // speed from the wheels: the mean wheel rate times the rolling radius
  auto wheel_speed = [](const cargotwin::robot::RobotTruth& tr, double r) { return 0.5 * (tr.wheel_rad_s[0] + tr.wheel_rad_s[1]) * r; };

  SECTION("normal floor: within 5% while cruising straight") {
    Harness h;
    const double r = h.hc.robot.wheel_radius_m;
    int n = 0;
    double worst = 0;
    h.on_step.push_back([&](Harness& hh) {
      const auto tr = hh.truth();
      if (std::abs(tr.v_mps) > 0.3 && std::abs(tr.omega_rad_s) < 0.05) {
        ++n;
        worst = std::max(worst, std::abs(wheel_speed(tr, r) - tr.v_mps) / std::abs(tr.v_mps));
      }
    });
    const auto a = h.moverobot(0, 4);  // down column 0
    const auto b = h.moverobot(6, 4);  // along row 4
    REQUIRE(a);
    REQUIRE(b);
    CHECK(a->id == "moverobotdone");
    CHECK(b->id == "moverobotdone");
    std::printf("[motion] cruise, normal floor: %d samples, worst |v_wheel - v| / |v| = %.2f%%\n", n, worst * 100);
    CHECK(n > 240);  // more than a second of cruising was sampled
    CHECK(worst < 0.05);
  }

  SECTION("left wheel at friction 0.05: slip shows, no crash, no false arrival") {
    Harness h;
    Watch w;
    w.attach(h);
    const double r = h.hc.robot.wheel_radius_m;
    h.hw->robot().set_wheel_friction(Wheel::left, 0.05);
    double worst = 0;
    h.on_step.push_back([&](Harness& hh) {
      const auto tr = hh.truth();
      const double vw = wheel_speed(tr, r);
      const double m = std::max(std::abs(vw), std::abs(tr.v_mps));
      if (m > 0.1) worst = std::max(worst, std::abs(vw - tr.v_mps) / m);
    });
    const double t0 = h.t();
    const auto rep = h.moverobot(0, 4, 120);
    const double pe = h.pos_error(0, 4);
    std::printf("[motion] slippery left wheel: reply %s after %.2f s, truth %.1f mm from (0,4), worst slip %.0f%%\n",
                rep ? (rep->id + ": " + rep->payload).c_str() : "none (unfinished)", h.t() - t0, pe * 1000, worst * 100);
    CHECK(worst > 0.20);
    INFO("touched: " << w.touched_text());
    CHECK(h.hw->fixture_contacts() == 0);
    CHECK(w.touched.empty());
    CHECK_FALSE(w.left_free);
    if (rep && rep->id == "moverobotdone") CHECK(pe < pos_tol_m);
  }
}

TEST_CASE("a 500 kg container: the same moves still arrive, the start is measurably slower", "[physics]") {
  struct Run {
    std::vector<Arrival> legs;
    double t_0_to_03 = -1;   // s from starting (v > 0.02) to 0.3 m/s, first straight of IOPort -> SLOT1
    double peak_acc = 0;     // m/s^2, of the robot's and its load's centre of mass, over 0.1 s windows, in that start
    bool carried = false;
  };
  auto run = [](double load_kg) {
    Run out;
    Harness h;
    Watch w;
    w.attach(h);
    if (load_kg > 0) REQUIRE(h.hw->deliver_container(17, load_kg) >= 0);
    const Arrival at_port = go(h, tour[0]);
    check_arrival(tour[0], at_port);
    if (load_kg > 0) {
      h.pending_gripper = cargotwin::sim::GripperCommand::take;
      const bool held = h.run_until([&] {
        const auto g = h.hw->gripper_state();
        return g == cargotwin::sim::GripperState::holding || g == cargotwin::sim::GripperState::failed;
      }, 15);
      REQUIRE(held);
      REQUIRE(h.hw->gripper_state() == cargotwin::sim::GripperState::holding);
    }
    // the first leg with the load: sample the start of its first straight. Its start is the last
    // moment before reaching 0.3 m/s that the chassis was below 0.02 m/s (a robot that creeps or
    // bounces while it waits does not start the clock early).
    struct Sample {
      double t, v, v_com;
    };
    std::vector<Sample> hist;  // at each physics step
    bool measuring = true;
    // the centre of mass of chassis, wheels and container: the container rattles on the roller deck
    // within the clamp's play (a few mm), which jolts the chassis alone but not the whole
    std::vector<cargotwin::sim::BodyId> parts = h.hw->robot().bodies();
    if (load_kg > 0) parts.push_back(h.hw->containers()[0].body);
    h.on_step.push_back([&](Harness& hh) {
      if (!measuring || out.t_0_to_03 >= 0) return;
      const auto tr = hh.truth();
      const auto& wd = hh.hw->world();
      double m = 0, p = 0;
      for (const auto& b : parts) {
        const auto lv = wd.linear_velocity(b);
        m += wd.mass(b);
        p += wd.mass(b) * (lv[0] * std::cos(tr.yaw_rad) + lv[1] * std::sin(tr.yaw_rad));
      }
      hist.push_back({hh.t(), tr.v_mps, p / m});
      if (tr.v_mps < 0.3) return;
      std::size_t i0 = hist.size() - 1;
      while (i0 > 0 && hist[i0].v >= 0.02) --i0;
      out.t_0_to_03 = hist.back().t - hist[i0].t;
      // the peak over 0.1 s windows of that acceleration, from rest to 0.3 m/s
      const std::size_t k = 24;  // 0.1 s at 240 Hz
      for (std::size_t i = i0 + k; i < hist.size(); ++i)
        out.peak_acc = std::max(out.peak_acc, (hist[i].v_com - hist[i - k].v_com) / (hist[i].t - hist[i - k].t));
    });
    for (std::size_t i = 1; i < std::size(tour); ++i) {
      out.legs.push_back(go(h, tour[i]));
      measuring = false;
      check_arrival(tour[i], out.legs.back());
    }
    INFO("touched: " << w.touched_text());
    CHECK(h.hw->fixture_contacts() == 0);
    CHECK(w.touched.empty());
    CHECK_FALSE(w.left_free);
    out.carried = load_kg <= 0 || (h.hw->carrying() && h.hw->place(h.hw->containers()[0]).where == cargotwin::hold::ContainerPlace::robot);
    return out;
  };
  const Run empty = run(0);
  const Run loaded = run(500);
  std::printf("[motion] empty vs 500 kg:\n");
  for (std::size_t i = 0; i < empty.legs.size(); ++i)
    std::printf("[motion]   -> %-6s transit %6.2f s vs %6.2f s, error %4.1f vs %4.1f mm, %+5.2f vs %+5.2f deg\n",
                tour[i + 1].name, empty.legs[i].transit_s, loaded.legs[i].transit_s, empty.legs[i].pos_err_m * 1000,
                loaded.legs[i].pos_err_m * 1000, empty.legs[i].yaw_err_deg, loaded.legs[i].yaw_err_deg);
  std::printf("[motion]   0 -> 0.3 m/s: %.3f s vs %.3f s; peak acceleration %.2f vs %.2f m/s^2\n", empty.t_0_to_03,
              loaded.t_0_to_03, empty.peak_acc, loaded.peak_acc);
  CHECK(loaded.carried);
  REQUIRE(empty.t_0_to_03 > 0);
  REQUIRE(loaded.t_0_to_03 > 0);
  // a clear margin: 15% longer to reach cruising speed, 15% lower peak acceleration
  CHECK(loaded.t_0_to_03 > 1.15 * empty.t_0_to_03);
  CHECK(loaded.peak_acc < 0.85 * empty.peak_acc);
}

TEST_CASE("an alarm at full speed stops the robot within a second and holds it; moverobot fails", "[physics]") {
  Harness h;
  Watch w;
  w.attach(h);
  h.request("moverobot", "moverobot(0,4)");  // a 2 m straight down column 0
  REQUIRE(h.run_until([&] { return h.truth().v_mps > 0.45; }, 10));
  const double y_alarm = h.truth().y_m, v_alarm = h.truth().v_mps;
  const double t_alarm = h.t();
  h.emit("alarm", "alarm(test)");
  // the robot has stopped at the last moment its speed was at or above 0.01 m/s (a brake that
  // bounces back, or chatters, moves that moment on)
  const double window_s = 1.0 + 2.5;
  double t_moving = t_alarm, max_late = 0;
  h.on_step.push_back([&](Harness& hh) {
    const double s = hh.truth().speed_mps;
    if (s >= 0.01) t_moving = hh.t();
    if (hh.t() > t_alarm + window_s - 2.0) max_late = std::max(max_late, s);
  });
  h.run_for(window_s);
  const auto rep = h.reply();
  std::printf("[motion] alarm at %.2f m/s (y = %.2f m): below 0.01 m/s for good after %.3f s; max speed in the last 2 s %.4f m/s; "
              "reply %s\n",
              v_alarm, y_alarm, t_moving - t_alarm, max_late, rep ? (rep->id + ": " + rep->payload).c_str() : "none");
  CHECK(t_moving - t_alarm <= 1.0);
  CHECK(h.t() - t_moving >= 2.0);
  CHECK(max_late < 0.01);
  CHECK(h.br->halted());
  REQUIRE(rep);
  CHECK(rep->id == "moverobotfailed");
  const auto split = plan_split(rep->payload);
  REQUIRE(split);
  CHECK(split->done + split->todo == "wwww");
  CHECK_FALSE(split->todo.empty());
  CHECK(h.hw->fixture_contacts() == 0);
  CHECK(w.touched.empty());
}

TEST_CASE("a crate in (0,2): moverobot (0,0)->(0,4) fails without entering it; cleared, it continues", "[physics]") {
  Harness h;
  Watch w;
  w.attach(h);
  h.hw->block_cell({0, 2}, true);
  bool entered = false;
  double max_y = 0;
  h.on_step.push_back([&](Harness& hh) {
    entered = entered || hh.truth_cell() == GridCell{0, 2};
    max_y = std::max(max_y, hh.truth().y_m);
  });
  const auto rep = h.moverobot(0, 4, 60);
  std::printf("[motion] blocked (0,2): reply %s at t = %.2f s, furthest chassis y %.3f m (cell (0,2) starts at 1.0)\n",
              rep ? (rep->id + ": " + rep->payload).c_str() : "none", h.t(), max_y);
  REQUIRE(rep);
  CHECK(rep->id == "moverobotfailed");
  const auto split = plan_split(rep->payload);
  REQUIRE(split);
  CHECK(split->done + split->todo == "wwww");
  CHECK_FALSE(entered);
  INFO("touched: " << w.touched_text());
  CHECK(w.touched.empty());  // the crate included: fixture_contacts() does not count it
  CHECK(h.hw->fixture_contacts() == 0);
  // the crate taken away, the same moverobot continues from where the robot is
  h.hw->block_cell({0, 2}, false);
  const auto again = h.moverobot(0, 4, 60);
  REQUIRE(again);
  CHECK(again->id == "moverobotdone");
  CHECK(h.pos_error(0, 4) < pos_tol_m);
}

TEST_CASE("encoders: 1 m forward reads 1 m within 2%", "[physics]") {
  Harness h;
  h.tick();  // a first sensor view
  const double r = h.hc.robot.wheel_radius_m;
  const double l0 = h.view.enc_left_rad, r0 = h.view.enc_right_rad;
  const auto p0 = h.truth();
  const auto rep = h.moverobot(0, 2);  // two cells down: 1 m
  REQUIRE(rep);
  REQUIRE(rep->id == "moverobotdone");
  h.run_for(0.2);  // a fresh view with the robot at rest
  const double enc = 0.5 * ((h.view.enc_left_rad - l0) + (h.view.enc_right_rad - r0)) * r;
  const auto p1 = h.truth();
  const double truth = std::hypot(p1.x_m - p0.x_m, p1.y_m - p0.y_m);
  std::printf("[motion] encoders: %.4f m, truth %.4f m, error %.2f%%\n", enc, truth, 100 * (enc - truth) / truth);
  CHECK(truth == Approx(1.0).margin(pos_tol_m));
  CHECK(std::abs(enc - truth) / truth < 0.02);
  // and the ticks agree with the radians
  const double tick = 2 * std::acos(-1.0) / h.hc.robot.encoder_ticks_per_rev;
  CHECK(static_cast<double>(h.view.enc_left_ticks) * tick == Approx(h.view.enc_left_rad));
}
