// physics_bench: how fast the tf25 hold runs headless with the robot driving.
//
// The robot tours the places of docs/SYSTEM.md, "The hold" (IOPort, SLOT1, SLOT4, HOME, again and again) with
// moverobot and setdirection, the basicrobot ticking at 50 Hz and the world stepping at 240 Hz,
// exactly as the engine drives them. Prints simulated and wall time, physics steps per second,
// the real-time factor, and where the wall time went (physics steps vs controller ticks).
//
// usage: physics_bench [SIM_SECONDS]   (default 300)
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <string>
#include <vector>

#include "hold/hold_world.hpp"
#include "hold/layout.hpp"
#include "robot/basicrobot.hpp"
#include "robot/planner.hpp"
#include "sim/bus.hpp"
#include "sim/controller.hpp"

using namespace cargotwin;
using Clock = std::chrono::steady_clock;

namespace {

// the client: sends the next command when the last one is answered, and counts the answers
class Client final : public sim::Actor {
 public:
  const std::string& name() const override { return name_; }
  void on_message(const sim::Message& m, sim::Bus&) override {
    if (m.to != name_) return;
    answered = true;
    last_id = m.id;
  }
  bool answered = false;
  std::string last_id;

 private:
  std::string name_ = "client";
};

double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

}  // namespace

int main(int argc, char** argv) {
  const double sim_s = argc > 1 ? std::atof(argv[1]) : 300.0;
  if (!(sim_s > 0)) {
    std::fprintf(stderr, "physics_bench: SIM_SECONDS must be a positive number of simulated seconds (got \"%s\")\n", argv[1]);
    return 2;
  }

  const auto t_setup = Clock::now();
  hold::HoldWorldConfig hc;
  hc.layout = hold::builtin_layout("tf25");
  hold::HoldWorld hw(hc);
  robot::BasicRobotConfig bc;
  bc.map = hw.grid();
  bc.start = {hc.layout.home.x, hc.layout.home.y};
  bc.start_dir = robot::Dir::down;
  bc.params = hc.robot;
  robot::BasicRobot br(bc);
  sim::Bus bus;
  Client client;
  bus.attach(&br);
  bus.attach(&client);
  const double setup_s = seconds(Clock::now() - t_setup);

  struct Goal {
    int x, y;
    robot::Dir facing;
  };
  const std::vector<Goal> tour = {{0, 4, robot::Dir::down}, {1, 1, robot::Dir::right}, {4, 3, robot::Dir::left}, {0, 0, robot::Dir::down}};

  const double ctrl_hz = 50;
  const int steps_per_tick = static_cast<int>(std::lround(hc.physics_hz / ctrl_hz));
  const long long total_steps = std::llround(sim_s * hc.physics_hz);
  sim::Commands cmd;
  sim::SensorView view;
  std::size_t goal = 0;
  int phase = 0;  // 0: send moverobot, 1: wait for it, 2: wait for setdirection
  long long moves_done = 0, moves_failed = 0;

  Clock::duration in_physics{}, in_controller{};
  const auto t0 = Clock::now();
  const std::clock_t cpu0 = std::clock();
  for (long long step = 0; step < total_steps; ++step) {
    if (step % steps_per_tick == 0) {
      const auto c0 = Clock::now();
      const double t = hw.world().time();
      bus.set_now(t);
      view = {};
      view.t = t;
      hw.sense(view);
      sim::Commands c = cmd;
      c.gripper = sim::GripperCommand::none;
      br.tick(view, 1.0 / ctrl_hz, c, bus);
      cmd = c;
      bus.deliver();
      // the client's next command
      const Goal& g = tour[goal];
      if (phase == 0) {
        client.answered = false;
        bus.request("moverobot", "client", "basicrobot", "moverobot(" + std::to_string(g.x) + "," + std::to_string(g.y) + ")");
        phase = 1;
      } else if (phase == 1 && client.answered) {
        if (client.last_id == "moverobotdone") ++moves_done;
        else ++moves_failed;
        client.answered = false;
        bus.request("setdirection", "client", "basicrobot", std::string("dir(") + robot::to_string(g.facing) + ")");
        phase = 2;
      } else if (phase == 2 && client.answered) {
        goal = (goal + 1) % tour.size();
        phase = 0;
      }
      in_controller += Clock::now() - c0;
    }
    const auto p0 = Clock::now();
    hw.physics_step(cmd);
    in_physics += Clock::now() - p0;
  }
  const double wall_s = seconds(Clock::now() - t0);
  // process CPU time: the figure that does not depend on what else the machine is running
  const double cpu_s = static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
  const double simulated = hw.world().time();

  std::printf("physics_bench: tf25, robot touring IOPort/SLOT1/SLOT4/HOME, %.0f Hz physics, %.0f Hz controller\n",
              hc.physics_hz, ctrl_hz);
  std::printf("  simulated       %10.2f s  (%llu physics steps)\n", simulated, static_cast<unsigned long long>(hw.world().steps()));
  std::printf("  wall            %10.3f s  (setup %.3f s, not counted)\n", wall_s, setup_s);
  std::printf("  cpu             %10.3f s  (real-time factor on CPU time %.1f x)\n", cpu_s, simulated / cpu_s);
  std::printf("  steps/s         %10.0f\n", static_cast<double>(hw.world().steps()) / wall_s);
  std::printf("  real-time factor%10.1f x\n", simulated / wall_s);
  std::printf("  in physics_step %10.3f s  (%4.1f%%, %.2f us/step)\n", seconds(in_physics), 100 * seconds(in_physics) / wall_s,
              1e6 * seconds(in_physics) / static_cast<double>(hw.world().steps()));
  std::printf("  in controller   %10.3f s  (%4.1f%%, %.2f us/tick: sense, basicrobot tick, bus, client)\n", seconds(in_controller),
              100 * seconds(in_controller) / wall_s,
              1e6 * seconds(in_controller) / (static_cast<double>(hw.world().steps()) / steps_per_tick));
  std::printf("  moves           %10lld done, %lld failed; fixture contacts %d\n", moves_done, moves_failed, hw.fixture_contacts());
  return 0;
}
