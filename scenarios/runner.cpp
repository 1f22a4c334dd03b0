#include "scenarios/runner.hpp"
#include "scenarios/sha256.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <set>
#include <sstream>
#include <stdexcept>

#include "hold/hold_world.hpp"
#include "hold/led.hpp"
#include "hold/motion_layer.hpp"
#include "hold/productservice.hpp"
#include "hold/reference_cargo.hpp"
#include "hold/sonar_device.hpp"
#include "scenarios/fork.hpp"
#include "scenarios/observer.hpp"
#include "sim/system.hpp"
#include "sim/term.hpp"

namespace cargotwin::scenarios {

namespace fs = std::filesystem;
using nlohmann::ordered_json;

namespace {

constexpr double pi = std::numbers::pi;

// times in outputs: rounded to the microsecond so that text is short and stable
double tr6(double t) { return std::round(t * 1e6) / 1e6; }

std::string hex64(std::uint64_t v) {
  char b[17];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(v));
  return b;
}

std::uint64_t fnv(std::uint64_t h, const std::string& s) {
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

// the scenario's client: sends load requests and keeps the replies
class Client final : public sim::Actor {
 public:
  const std::string& name() const override { return name_; }
  void on_message(const sim::Message&, sim::Bus&) override {}

 private:
  std::string name_ = "client";
};

// the system under test when an outside program drives the robot through a wheel-level controller
// (the WEnv endpoint): no actors inside the twin
class NoSystem final : public sim::System {
 public:
  const std::vector<std::string>& actors() const override { return none_; }
  double period_s() const override { return 1.0; }
  void on_message(const sim::Message&, const std::string&, double, const sim::SendFn&) override {}
  void tick(double, const sim::SendFn&) override {}

 private:
  std::vector<std::string> none_;
};

// messages whose logging means the hold's state changed (snapshots are taken at them)
bool changes_hold(const std::string& id) {
  return id == "slot_changed" || id == "led_changed" || id == "sonar_changed" || id == "loadedProduct" ||
         id == "loadRefused" || id == "movedProduct" || id == "moveProductFailed" || id == "sonar_error" ||
         id == "problem_solved" || id == "containertaken" || id == "containerreleased";
}

struct Pending {
  const ActionDef* a = nullptr;
  bool fired = false;
  double due = -1;       // for message triggers once the message was seen
  int seen = 0;
};

struct TimedEnd {
  double t;
  std::function<void()> f;
};

}  // namespace

// the run's state: everything that changes while the twin runs, and the steps of the loop
struct Run::Impl {
  ScenarioDef sc;
  RunOptions opt;
  std::chrono::steady_clock::time_point wall0 = std::chrono::steady_clock::now();
  RunResult res;
  const ConfigDef& cfg;

  std::unique_ptr<hold::HoldWorld> hw_owned;
  hold::HoldWorld& hw;
  sim::Bus bus;
  // declared before the controller, so destroyed after it: a library controller detaches itself
  // from the bus when destroyed, and the bus then still asks every attached actor its name
  // (the sanitizer build found a stack-use-after-scope here)
  Client client;
  // the environment's given components (the test actor is `client`)
  hold::ProductService products;
  hold::SonarDevice sonar_device;
  hold::Led led;
  std::unique_ptr<sim::Controller> motion;  // the motion layer: built-in, or a wheel-level library
  // the system under test, on the other side of the line: only messages cross it
  std::unique_ptr<sim::System> system;
  std::unique_ptr<sim::SystemPorts> ports;
  std::unique_ptr<Observer> obs;
  std::size_t obs_violations_seen = 0;
  std::uint64_t motion_every = 1, system_every = 1;  // physics steps between two of their ticks

  // the runner's own view of the catalog (a delivered container weighs what its product weighs)
  std::map<int, double> weight_of;
  // timeline; actions injected while it runs live in `live` (stable addresses) and join `pend`
  std::vector<Pending> pend;
  std::deque<ActionDef> live;
  std::vector<TimedEnd> ends;
  std::map<std::uint64_t, std::string> request_ids;  // load_product seq -> action id
  std::vector<std::uint64_t> request_order;
  int anonymous = 0;
  std::size_t log_seen = 0;

  double dt = 0;
  int per_tick = 1;
  std::uint64_t total_steps = 0;
  double trace_dt = 0;
  double next_trace = 0;
  double next_frame = 0;
  double next_progress = 0;
  bool tty = false;

  sim::Commands cmd;
  sim::SensorView view;
  double idle_since = -1;

  // a push_robot fired: from then on a container knocked off or tipped over is the scenario's doing,
  // and so is the robot touching a fixture within push_grace_s of the latest push
  bool pushed = false;
  double last_push_t = 0;
  static constexpr double push_grace_s = 2.0;
  struct Contacts {
    int steps = 0;
    double t = 0;       // the first one, s
    std::string what;   // what it touched then
  };
  Contacts own_contacts, pushed_contacts;
  int contacts_seen = 0;

  std::vector<sim::Message> hold_changes;
  std::map<std::string, int> violation_count;
  double W = 0, H = 0;
  std::set<int> reported;  // containers already listed as incidents
  std::vector<hold::ContainerPlace> places;  // by container index, reused from step to step

  std::string end_reason = "duration";
  double last_tick_t = -1;  // the latest controller tick whose timeline was looked at (rebase)
  std::uint64_t step = 0;
  bool done = false;
  bool finished = false;

  static std::unique_ptr<hold::HoldWorld> make_world(const ScenarioDef& sc, std::uint64_t seed) {
    return std::make_unique<hold::HoldWorld>(world_config(sc, seed));
  }

  Impl(const ScenarioDef& scenario, const RunOptions& options)
      : sc(scenario), opt(options), cfg(sc.config), hw_owned(make_world(sc, opt.seed.value_or(sc.seed))), hw(*hw_owned) {
    res.seed = opt.seed.value_or(sc.seed);

    // the controller: the built-in cargo logic, or a library
    nlohmann::json ccfg;
    ccfg["layout"] = sc.raw.contains("layout") && sc.raw["layout"].is_object() ? sc.raw["layout"] : nlohmann::json::parse(hold::tf25_json());
    if (!(sc.raw.contains("layout") && sc.raw["layout"].is_object())) {
      // a built-in or file layout: hand the controller the same layout as a document
      nlohmann::json L;
      L["name"] = sc.layout.name;
      L["cell_m"] = sc.layout.cell_m;
      L["map"] = sc.layout.map;
      L["home"] = {{"cell", {sc.layout.home.x, sc.layout.home.y}}, {"facing", hold::to_string(sc.layout.home_facing)}};
      L["ioport"] = {{"cell", {sc.layout.ioport_cell.x, sc.layout.ioport_cell.y}},
                     {"pickup", {sc.layout.ioport_pickup.x, sc.layout.ioport_pickup.y}},
                     {"facing", hold::to_string(sc.layout.ioport_facing)}};
      L["slots"] = nlohmann::json::array();
      for (const auto& s : sc.layout.slots) {
        nlohmann::json js{{"name", s.name}, {"cell", {s.cell.x, s.cell.y}}};
        if (s.permanently_full) js["permanently_full"] = true;
        if (s.pose) {
          js["pose"] = {s.pose->x, s.pose->y};
          js["facing"] = hold::to_string(s.facing);
        }
        L["slots"].push_back(js);
      }
      ccfg["layout"] = L;
    }
    ccfg["max_load_kg"] = cfg.max_load_kg;
    ccfg["dfree_cm"] = cfg.dfree_cm;
    ccfg["product_timeout_s"] = cfg.product_timeout_s;
    ccfg["controller_hz"] = cfg.controller_hz;
    std::vector<hold::Product> catalog;
    for (const auto& p : sc.products) catalog.push_back({p.pid, p.name, p.weight});
    products = hold::ProductService(catalog);
    // a wheel-level controller from the caller (serve/run --wenv: the WEnv executor) drives the robot for
    // an outside program that is the whole system under test: no cargo logic runs inside the twin then
    if (opt.wheel_controller) system = std::make_unique<NoSystem>();
    else
      system = opt.system_path.empty() ? std::unique_ptr<sim::System>(std::make_unique<hold::ReferenceCargo>(ccfg))
                                       : sim::load_system_library(opt.system_path, ccfg.dump());
    const nlohmann::json mcfg{{"layout", ccfg["layout"]}, {"controller_hz", cfg.controller_hz}};
    if (opt.wheel_controller) motion = opt.wheel_controller(hw);
    else if (opt.controller_path.empty()) motion = std::make_unique<hold::MotionLayer>();
    else motion = sim::load_controller_library(opt.controller_path, "basicrobot", hw.robot().params().motor_noload_speed_rad_s);
    motion->configure(mcfg);
    bus.attach(&client);
    bus.attach(&products);
    ports = std::make_unique<sim::SystemPorts>(*system, bus);
    motion->start(bus);
    bus.attach(&sonar_device);
    bus.attach(&led);
    obs = std::make_unique<Observer>(sc.layout, hw, [this](int pid) {
      auto it = weight_of.find(pid);
      return it == weight_of.end() ? 0.0 : it->second;
    });
    bus.on_log([this](const sim::Message& m) { obs->on_message(m); });

    for (const auto& p : sc.products) weight_of[p.pid] = p.weight;
    for (const auto& a : sc.timeline) pend.push_back({&a});

    dt = 1.0 / cfg.physics_hz;
    per_tick = std::max(1, static_cast<int>(std::lround(cfg.physics_hz / cfg.controller_hz)));
    total_steps = static_cast<std::uint64_t>(std::ceil(sc.duration_s / dt - 1e-9));
    trace_dt = 1.0 / cfg.trace_hz;
    tty = opt.progress && isatty(STDERR_FILENO);
    // each side at its declared period, in physics steps
    auto every = [&](double period_s, const char* who) {
      const double n = period_s / dt;
      if (!(n >= 0.5) || !std::isfinite(n)) throw std::runtime_error(std::string(who) + ": period_s() " + std::to_string(period_s) + " s is shorter than the physics step");
      return static_cast<std::uint64_t>(std::max(1L, std::lround(n)));
    };
    motion_every = every(motion->period_s(), "the motion layer");
    system_every = every(system->period_s(), "the system under test");

    // snapshot hooks: each logged message that changes the hold
    if (opt.on_hold_change)
      bus.on_log([this](const sim::Message& m) {
        if (changes_hold(m.id)) hold_changes.push_back(m);
      });
    W = sc.layout.cols * sc.layout.cell_m;
    H = sc.layout.rows * sc.layout.cell_m;
  }

  sim::Hud hud() const {
    sim::Hud h;
    h.t = bus.now();
    h.scenario = sc.name;
    h.max_load_kg = cfg.max_load_kg;
    h.dfree_cm = cfg.dfree_cm;
    h.sonar_cm = hw.last_sonar_cm();
    h.sonar_valid = hw.last_sonar_valid();
    h.led_on = cmd.led_on;
    h.load_kg = obs->load_kg();
    h.slots = obs->slots();
    h.robot_task = obs->robot_task();
    // the last six messages but the sonar's readings, which come 20 times a second and would hide the rest
    const auto& log = bus.log();
    std::vector<const sim::Message*> last;
    for (std::size_t i = log.size(); i-- > 0 && last.size() < 6;)
      if (log[i].id != "sonardata") last.push_back(&log[i]);
    for (auto it = last.rbegin(); it != last.rend(); ++it)
      h.last_messages.push_back(std::to_string((*it)->t).substr(0, 6) + " " + (*it)->id + "(" + payload_inside((*it)->payload) + ")");
    return h;
  }

  // fires one action now
  void fire(const ActionDef& a, double t) {
    auto& rec = res.record;
    // on the log's clock (rounded like every logged time), so a message of the same tick is not before it
    if (!a.id.empty()) rec.action_times[a.id] = tr6(t);
    hold::HoldWorld* w = &hw;  // the timed ends hold the world by pointer: it outlives them
    switch (a.kind) {
      case ActionKind::request_load: {
        const auto seq = bus.request("load_product", "client", "cargoservice", "product(" + std::to_string(a.pid.value_or(0)) + ")");
        request_ids[seq] = a.id.empty() ? "req" + std::to_string(++anonymous) : a.id;
        request_order.push_back(seq);
        break;
      }
      case ActionKind::deliver_container: {
        // by default the request being served, else the oldest one still pending (as the observer sees them)
        const int pid = a.pid ? *a.pid : obs->pid_to_deliver();
        double mass = 0;
        if (auto it = weight_of.find(pid); it != weight_of.end()) mass = it->second;
        if (mass <= 0) {
          mass = 10;
          res.warnings.push_back("t=" + std::to_string(t) + ": deliver_container for PID " + std::to_string(pid) +
                                 " not in the catalog: a 10 kg container was delivered");
        }
        if (hw.deliver_container(pid, mass) < 0)
          res.warnings.push_back("t=" + std::to_string(t) + ": deliver_container: the IOPort is occupied, nothing delivered");
        break;
      }
      case ActionKind::remove_container:
        if (!hw.remove_container_at_ioport()) res.warnings.push_back("t=" + std::to_string(t) + ": remove_container: the IOPort was empty");
        break;
      case ActionKind::sonar_fault: {
        const hold::SonarFault f = a.mode == SonarFaultMode::out_of_range ? hold::SonarFault::out_of_range
                                   : a.mode == SonarFaultMode::stuck     ? hold::SonarFault::stuck
                                   : a.mode == SonarFaultMode::noise     ? hold::SonarFault::noise
                                                                         : hold::SonarFault::silent;
        hw.set_sonar_fault(f, a.sigma_cm);
        if (a.duration_s) ends.push_back({t + *a.duration_s, [w] { w->set_sonar_fault(hold::SonarFault::none, 0); }});
        break;
      }
      case ActionKind::block_cell: {
        const robot::GridCell c{a.cell.x, a.cell.y};
        hw.block_cell(c, true);
        if (a.duration_s) ends.push_back({t + *a.duration_s, [w, c] { w->block_cell(c, false); }});
        break;
      }
      case ActionKind::wheel_slip:
      case ActionKind::motor_fault: {
        std::vector<robot::Wheel> ws;
        if (a.wheel != Wheel::right) ws.push_back(robot::Wheel::left);
        if (a.wheel != Wheel::left) ws.push_back(robot::Wheel::right);
        for (auto wh : ws) {
          if (a.kind == ActionKind::wheel_slip) hw.robot().set_wheel_friction(wh, a.friction);
          else hw.robot().set_torque_scale(wh, a.torque_scale);
        }
        if (a.duration_s) {
          const bool slip = a.kind == ActionKind::wheel_slip;
          ends.push_back({t + *a.duration_s, [w, ws, slip] {
                            for (auto wh : ws) {
                              if (slip) w->robot().restore_wheel_friction(wh);
                              else w->robot().set_torque_scale(wh, 1.0);
                            }
                          }});
        }
        break;
      }
      case ActionKind::push_robot:
        hw.push_robot(a.impulse[0], a.impulse[1]);
        pushed = true;
        last_push_t = t;
        break;
      case ActionKind::create_product: {
        weight_of[a.product.pid] = a.product.weight;
        bus.request("createProduct", "client", "productservice", "product(" + to_json(a.product).dump() + ")");
        break;
      }
      case ActionKind::delete_product:
        bus.request("deleteProduct", "client", "productservice", "product(" + std::to_string(a.pid.value_or(0)) + ")");
        break;
      case ActionKind::productservice_outage:
        // the productservice is the environment's: the outage works whatever the system under test is
        products.set_outage(true);
        ends.push_back({t + a.duration_s.value_or(sc.duration_s), [ps = &products] { ps->set_outage(false); }});
        break;
    }
  }

  // invariants (docs/SYSTEM.md, "The invariants"), checked at every physics step
  void violate(double t, const std::string& what) {
    if (++violation_count[what.substr(0, what.find(':'))] <= 3) res.record.violations.push_back({tr6(t), what});
  }
  // a body this far outside the hold's walls (m), or below the floor / above the walls, escaped
  static constexpr double escape_m = 0.5;
  bool escaped(const sim::Vec3& p) const {
    return p[0] < -escape_m || p[1] < -escape_m || p[0] > W + escape_m || p[1] > H + escape_m || p[2] < -escape_m || p[2] > 2.0;
  }
  void incident(double t, int pid, const std::string& what) {
    if (reported.insert(pid).second) res.record.incidents.push_back({tr6(t), what + " (after a push_robot: reported, not a violation)"});
  }
  // the grid column (row) of a coordinate in m; -1 for one no cell holds (NaN after a blow-up:
  // casting it to int would be undefined behaviour, found by the sanitizer build)
  int cell_of(double m) const {
    const double c = std::floor(m / sc.layout.cell_m);
    return std::isfinite(c) && std::fabs(c) < 1e6 ? static_cast<int>(c) : -1;
  }
  // the robot's state broken (NaN) or out of the hold: sets the failure; checked right after every
  // physics step, before a sensor, a controller or the idle check reads a NaN pose (casting it to a
  // cell is undefined behaviour)
  bool robot_blown_up(double t) {
    const auto tr = hw.robot().truth();
    const auto chassis = hw.world().pose(hw.robot().chassis());
    if (!std::isfinite(tr.x_m) || !std::isfinite(tr.y_m) || !std::isfinite(tr.v_mps) || !std::isfinite(tr.yaw_rad) ||
        !std::isfinite(chassis.pos[2])) {
      res.failure = "numerical trouble: the robot's state is not finite at t=" + std::to_string(t);
      return true;
    }
    if (escaped({tr.x_m, tr.y_m, chassis.pos[2]})) {
      res.failure = "numerical trouble: the robot left the hold at t=" + std::to_string(t);
      return true;
    }
    return false;
  }
  bool check_invariants(double t) {
    // after the first step, robot_blown_up ran right after the physics step that led here
    if (step == 0 && robot_blown_up(t)) return false;
    const auto chassis = hw.world().pose(hw.robot().chassis());
    if (!hw.robot_cell_free()) violate(t, "robot_in_obstacle: the robot's centre is in an obstacle cell or outside the grid");
    // the chassis upright: a robot on its side is a wreck, whatever else happens
    if (chassis.up[2] < std::cos(30.0 * pi / 180)) violate(t, "robot_tipped: the chassis is tilted more than 30 degrees");
    // each container's place, judged once per step (the slot checks below reuse it)
    const auto& ks = hw.containers();
    places.resize(ks.size());
    for (std::size_t i = 0; i < ks.size(); ++i) {
      const auto& k = ks[i];
      places[i] = hold::ContainerPlace{};
      if (!k.present) continue;
      const auto pose = hw.world().pose(k.body);
      const auto& p = pose.pos;
      if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]) || !std::isfinite(pose.up[2])) {
        res.failure = "numerical trouble: container " + std::to_string(k.pid) + " is not finite at t=" + std::to_string(t);
        return false;
      }
      if (escaped(p)) {
        res.failure = "numerical trouble: container " + std::to_string(k.pid) + " left the hold at t=" + std::to_string(t) + " (" +
                      std::to_string(p[0]) + "," + std::to_string(p[1]) + "," + std::to_string(p[2]) + ")";
        return false;
      }
      const auto& pl = places[i] = hw.place(k);
      // the text only when something is wrong (formatting doubles costs more than the checks)
      auto at = [&] { return " at (" + std::to_string(p[0]) + "," + std::to_string(p[1]) + ")"; };
      if (pl.where == hold::ContainerPlace::floor) {
        const std::string what = "container_lost: container " + std::to_string(k.pid) + " is on the floor" + at();
        if (pushed) incident(t, k.pid, what);
        else violate(t, what);
      }
      if (pl.tipped) {
        const std::string what = "container_tipped: container " + std::to_string(k.pid) + " tipped over" + at();
        if (pushed) incident(t, k.pid, what);
        else violate(t, what);
      }
    }
    // two containers in one slot (reported by slot name, in name order); the map only when it happens
    bool shared = false;
    for (std::size_t i = 0; i < ks.size(); ++i)
      for (std::size_t j = i + 1; j < ks.size() && places[i].where == hold::ContainerPlace::in_slot; ++j)
        shared = shared || (places[j].where == hold::ContainerPlace::in_slot && places[j].slot_name == places[i].slot_name);
    std::map<std::string, int> per_slot;
    if (shared)
      for (const auto& pl : places)
        if (pl.where == hold::ContainerPlace::in_slot) ++per_slot[pl.slot_name];
    for (const auto& [s, n] : per_slot)
      if (n > 1) violate(t, "slot_double: " + s + " holds " + std::to_string(n) + " containers");
    // what the system claims (slot_changed) against the physical hold, and MaxLoad against what lies in it
    double stored = 0;
    for (std::size_t i = 0; i < ks.size(); ++i)
      if (ks[i].present && places[i].where == hold::ContainerPlace::in_slot) stored += ks[i].mass_kg;
    if (stored > cfg.max_load_kg + 1e-9) violate(t, "overload: the stored containers weigh more than MaxLoad");
    for (const auto& [slot, claim] : obs->claims()) {
      if (claim != SlotClaim::occupied) continue;
      bool there = false;
      for (std::size_t i = 0; i < ks.size(); ++i) there = there || (ks[i].present && places[i].where == hold::ContainerPlace::in_slot && places[i].slot_name == slot);
      if (!there) violate(t, "slot_mismatch: " + slot + " is occupied (slot_changed) but no container rests in it");
    }
    for (; obs_violations_seen < obs->violations().size(); ++obs_violations_seen) {
      const auto& v = obs->violations()[obs_violations_seen];
      violate(v.t, v.what);
    }
    return true;
  }

  TraceSample sample(double t) const {
    const auto tr = hw.robot().truth();
    TraceSample s;
    s.t = tr6(t);
    s.x_m = tr.x_m;
    s.y_m = tr.y_m;
    s.yaw_deg = tr.yaw_rad * 180.0 / pi;
    s.v_mps = tr.v_mps;
    s.omega_dps = tr.omega_rad_s * 180.0 / pi;
    s.wheel_left_rad_s = tr.wheel_rad_s[0];
    s.wheel_right_rad_s = tr.wheel_rad_s[1];
    s.carrying = hw.carrying();
    s.sonar_cm = hw.last_sonar_cm();
    s.led = cmd.led_on;
    return s;
  }

  // one iteration of the loop: on a controller tick the timeline, the controller and the bus; then
  // the invariants, the trace and one physics step. False once the run has ended.
  bool step_once() {
    if (done) return false;
    const double t = static_cast<double>(step) * dt;
    if (step % static_cast<std::uint64_t>(per_tick) == 0) {
      bus.set_now(t);
      // timed ends of faults
      for (std::size_t i = 0; i < ends.size();) {
        if (ends[i].t <= t + 1e-9) {
          auto f = ends[i].f;
          ends.erase(ends.begin() + static_cast<std::ptrdiff_t>(i));
          f();
        } else {
          ++i;
        }
      }
      last_tick_t = t;
      // message triggers: count new log entries
      const auto& log = bus.log();
      for (; log_seen < log.size(); ++log_seen) {
        const auto& m = log[log_seen];
        for (auto& p : pend)
          if (!p.fired && p.a->by_message() && p.due < 0 && p.a->on == m.id && ++p.seen == p.a->nth) p.due = m.t + p.a->delay_s;
      }
      for (auto& p : pend) {
        const double due = p.a->at_s ? *p.a->at_s : p.due;
        if (!p.fired && due >= 0 && due <= t + 1e-9) {
          p.fired = true;
          fire(*p.a, t);
        }
      }
      bus.deliver();
    }
    // the environment's devices and motion layer, then the system under test, each at its period
    if (step % motion_every == 0) {
      bus.set_now(t);
      view = sim::SensorView{};
      view.t = t;
      hw.sense(view);
      if (view.sonar_fresh) sonar_device.on_reading(view.sonar_cm, view.sonar_valid, bus);
      try {
        motion->step(view, cmd, bus);
      } catch (const sim::CommandError& e) {
        // refused at the boundary: the physics never sees it
        res.failure = std::string(e.what()) + " at t=" + std::to_string(t);
        end_reason = "failed";
        done = true;
        return false;
      }
    }
    if (step % system_every == 0) {
      bus.set_now(t);
      ports->tick(t);
    }
    if (step % static_cast<std::uint64_t>(per_tick) == 0 || step % motion_every == 0 || step % system_every == 0) bus.deliver();
    if (step % static_cast<std::uint64_t>(per_tick) == 0) {
      cmd.led_on = led.lit(t);
      obs->on_tick(t);
      if (opt.record_samples) res.record.samples.push_back(sample(t));
      // hold-changing messages: hand the scene to the snapshot hook
      if (opt.on_hold_change && !hold_changes.empty()) {
        const auto scene = hw.scene(hud());
        for (const auto& m : hold_changes) opt.on_hold_change(t, m, scene);
        hold_changes.clear();
      }
      if (opt.on_frame && opt.frame_hz > 0 && t + 1e-9 >= next_frame) {
        next_frame += 1.0 / opt.frame_hz;
        opt.on_frame(t, hw.scene(hud()));
      }
      // idle: timeline spent, no request waiting or in progress, the robot still at HOME
      if (sc.stop_when_idle) {
        bool spent = ends.empty();
        for (const auto& p : pend) spent = spent && p.fired;
        const bool requests_done = obs->all_ended();
        // at HOME and still (not turning either): what the twin sees of a robot with nothing to do
        const auto tr = hw.robot().truth();
        const int cx = cell_of(tr.x_m), cy = cell_of(tr.y_m);
        const bool home = cx == sc.layout.home.x && cy == sc.layout.home.y && tr.speed_mps < 0.01 && std::abs(tr.omega_rad_s) < 0.01;
        if (spent && requests_done && home && bus.idle()) {
          if (idle_since < 0) idle_since = t;
          if (t - idle_since >= 1.0) {
            end_reason = "idle";
            done = true;
            return false;
          }
        } else {
          idle_since = -1;
        }
      }
      if (opt.progress && t >= next_progress) {
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
        const double rtf = wall > 0 ? t / wall : 0;
        if (tty) std::fprintf(stderr, "\r%s: t=%7.1f / %.0f s  %6.0fx real time ", sc.name.c_str(), t, sc.duration_s, rtf);
        else std::fprintf(stderr, "%s: t=%.1f / %.0f s (%.0fx real time)\n", sc.name.c_str(), t, sc.duration_s, rtf);
        next_progress += tty ? 1.0 : std::max(10.0, sc.duration_s / 10);
      }
      if (opt.interrupt && opt.interrupt->load()) {
        res.interrupted = true;
        end_reason = "interrupted";
        done = true;
        return false;
      }
      if (opt.wall_limit_s > 0 &&
          std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count() > opt.wall_limit_s) {
        res.failure = "wall-clock limit of " + std::to_string(opt.wall_limit_s) + " s reached at t=" + std::to_string(t);
        end_reason = "wall_limit";
        done = true;
        return false;
      }
    }
    // the invariants hold at every physics step
    if (!check_invariants(t)) {
      end_reason = "failed";
      done = true;
      return false;
    }
    if (t + 1e-9 >= next_trace) {
      next_trace += trace_dt;
      if (opt.record_samples) res.record.trace.push_back(sample(t));
    }
    if (step == total_steps) {
      done = true;
      return false;
    }
    if (opt.on_physics_step) opt.on_physics_step(hw, cmd);
    hw.physics_step(cmd);
    if (robot_blown_up(static_cast<double>(step + 1) * dt)) {
      end_reason = "failed";
      done = true;
      return false;
    }
    // contacts: the robot's own doing, or within push_grace_s of a shove (the scenario's doing)
    if (hw.fixture_contacts() > contacts_seen) {
      const bool shoved = pushed && t - last_push_t <= push_grace_s;
      Contacts& c = shoved ? pushed_contacts : own_contacts;
      if (c.steps == 0) {
        c.t = tr6(t);
        c.what = hw.last_contact_what();
      }
      c.steps += hw.fixture_contacts() - contacts_seen;
      contacts_seen = hw.fixture_contacts();
    }
    cmd.gripper = sim::GripperCommand::none;
    ++step;
    return true;
  }

  void rebase(const ScenarioDef& v) {
    if (finished) throw std::logic_error("Run::rebase after finish()");
    if (const std::string d = start_difference(sc, v); !d.empty()) throw std::invalid_argument(d);
    if (v.seed != res.seed) throw std::invalid_argument("the variant's seed " + std::to_string(v.seed) + " is not this run's " + std::to_string(res.seed));
    const auto differ = differing_actions(sc, v);
    const auto& log = bus.log();
    // the variant's differing actions, counted on the shared log as the loop would have counted them
    std::vector<Pending> fresh;
    for (const std::size_t i : differ) {
      if (pend[i].fired)
        throw std::invalid_argument("timeline action " + std::to_string(i) + " differs and has fired already (at or before t=" +
                                    std::to_string(last_tick_t) + ")");
      const ActionDef& a = v.timeline[i];
      Pending p;
      if (a.by_message())
        for (std::size_t k = 0; k < log_seen; ++k)
          if (p.due < 0 && a.on == log[k].id && ++p.seen == a.nth) p.due = log[k].t + a.delay_s;
      const double due = a.at_s ? *a.at_s : p.due;
      if (due >= 0 && due <= last_tick_t + 1e-9)
        throw std::invalid_argument("the variant's timeline action " + std::to_string(i) + " would have fired at t=" + std::to_string(due) +
                                    ", before this run's t=" + std::to_string(last_tick_t));
      fresh.push_back(p);
    }
    for (std::size_t i = 0; i < sc.timeline.size(); ++i)
      if (pend[i].a != &sc.timeline[i]) throw std::logic_error("Run::rebase: the timeline's pending list is out of order");
    sc = v;  // cfg refers to sc.config: the same member, equal values
    for (std::size_t i = 0; i < sc.timeline.size(); ++i) pend[i].a = &sc.timeline[i];
    for (std::size_t k = 0; k < differ.size(); ++k) {
      fresh[k].a = &sc.timeline[differ[k]];
      pend[differ[k]] = fresh[k];
    }
    wall0 = std::chrono::steady_clock::now();
  }

  // the record, the expectations and the hash of the state where the run stands
  RunResult finish() {
    RunRecord& rec = res.record;
    if (tty) std::fprintf(stderr, "\n");

    // the record
    rec.sim_time_s = tr6(hw.world().time());
    rec.end_reason = end_reason;
    rec.log = bus.log();
    for (auto& m : rec.log) m.t = tr6(m.t);
    for (auto q : obs->records(request_ids)) {
      q.t_request = tr6(q.t_request);
      q.t_decided = q.t_decided < 0 ? -1 : tr6(q.t_decided);
      q.t_done = q.t_done < 0 ? -1 : tr6(q.t_done);
      rec.requests.push_back(q);
    }
    for (const auto& w : ports->warnings()) res.warnings.push_back(w);
    // every request ends as exactly one outcome (or pending with what it waits for)
    for (const auto& q : rec.requests)
      if (q.outcome == Outcome::pending && q.reason.empty()) violate(rec.sim_time_s, "request_dropped: request " + q.id + " is pending with nothing to wait for");
    // the final state, from ground truth
    auto& fin = rec.final;
    for (const auto& s : sc.layout.slots)
      if (!s.permanently_full) fin.slots[s.name] = std::nullopt;
    for (const auto& k : hw.containers()) {
      const auto pl = hw.place(k);
      if (k.present && pl.where == hold::ContainerPlace::in_slot) {
        fin.slots[pl.slot_name] = k.pid;
        fin.load_kg += k.mass_kg;
      }
    }
    fin.led = cmd.led_on;
    if (const int i = hw.container_at_ioport(); i >= 0) fin.ioport = hw.containers()[static_cast<std::size_t>(i)].pid;
    for (const auto& k : hw.containers())
      if (k.present && hw.place(k).where == hold::ContainerPlace::robot) fin.carrying = k.pid;
    const auto tr = hw.robot().truth();
    fin.x_m = tr.x_m;
    fin.y_m = tr.y_m;
    fin.yaw_deg = tr.yaw_rad * 180.0 / pi;
    fin.cell_x = cell_of(tr.x_m);
    fin.cell_y = cell_of(tr.y_m);
    const double yaw = std::remainder(tr.yaw_rad, 2 * pi);
    fin.heading = std::abs(yaw) < pi / 4 ? "right" : std::abs(yaw) > 3 * pi / 4 ? "left" : yaw > 0 ? "down" : "up";
    res.fixture_contacts = hw.fixture_contacts();
    if (own_contacts.steps > 0)
      rec.violations.push_back({own_contacts.t, "robot_contact: the robot touched a wall, block or slot box during " +
                                                    std::to_string(own_contacts.steps) + " physics steps, first at t=" +
                                                    std::to_string(own_contacts.t) + " (" + own_contacts.what + ")"});
    if (pushed_contacts.steps > 0)
      rec.incidents.push_back({pushed_contacts.t, "robot_contact: the robot was shoved against a wall, block or slot box (" +
                                                      pushed_contacts.what + "), " + std::to_string(pushed_contacts.steps) +
                                                      " physics steps within " + std::to_string(push_grace_s) +
                                                      " s of a push_robot: reported, not a violation"});

    for (const auto& v : rec.incidents) res.warnings.push_back("incident at t=" + std::to_string(v.t) + ": " + v.what);
    res.expectations = evaluate_all(sc.expect, rec);
    res.passed = res.failure.empty() && !res.interrupted && rec.violations.empty();
    for (const auto& e : res.expectations) res.passed = res.passed && e.passed;
    // the final hash: every body's exact state, and the logical hold
    std::uint64_t h = hw.world().state_hash();
    std::string logical;
    for (const auto& [k, v] : fin.slots) logical += k + "=" + (v ? std::to_string(*v) : "-") + ";";
    logical += "led=" + std::to_string(fin.led) + ";msgs=" + std::to_string(rec.log.size());
    h = fnv(h, logical);
    res.state_hash = hex64(h);
    res.steps = step;
    res.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    finished = true;
    return std::move(res);
  }
};

Run::Run(const ScenarioDef& sc, const RunOptions& opt) : impl_(std::make_unique<Impl>(sc, opt)) {}
Run::~Run() = default;
bool Run::step() { return impl_->step_once(); }
bool Run::done() const { return impl_->done; }
double Run::time() const { return static_cast<double>(impl_->step) * impl_->dt; }
void Run::inject(ActionDef a) {
  if (impl_->finished) throw std::logic_error("Run::inject after finish()");
  // fires at the next controller tick, through the timeline like every action of the scenario
  a.at_s = time();
  a.on.clear();
  impl_->live.push_back(std::move(a));
  impl_->pend.push_back({&impl_->live.back()});
}
void Run::rebase(const ScenarioDef& variant) {
  if (impl_->bus.forgotten() > 0) throw std::invalid_argument("this run forgot the start of its log (Run::forget_log): its past cannot be counted");
  impl_->rebase(variant);
}
std::size_t Run::forget_log(std::size_t keep) {
  auto& I = *impl_;
  // the messages the timeline's triggers have not counted yet stay
  const std::size_t n = I.bus.forget(std::max(keep, I.bus.log().size() - I.log_seen));
  I.log_seen -= n;
  return n;
}
sim::SceneView Run::scene() const { return impl_->hw.scene(impl_->hud()); }
const ScenarioDef& Run::scenario() const { return impl_->sc; }
const sim::Bus& Run::bus() const { return impl_->bus; }
const hold::HoldWorld& Run::world() const { return impl_->hw; }
const Observer& Run::observer() const { return *impl_->obs; }
bool Run::led_on() const { return impl_->cmd.led_on; }
const RunRecord& Run::record() const { return impl_->res.record; }
const std::vector<std::string>& Run::warnings() const { return impl_->res.warnings; }
RunResult Run::finish() {
  if (impl_->finished) throw std::logic_error("Run::finish called twice");
  return impl_->finish();
}

hold::HoldWorldConfig world_config(const ScenarioDef& sc, std::uint64_t seed) {
  hold::HoldWorldConfig hc;
  hc.layout = sc.layout;
  hc.floor_friction = sc.config.floor_friction;
  hc.dfree_cm = sc.config.dfree_cm;
  hc.sonar_hz = sc.config.sonar_hz;
  hc.physics_hz = sc.config.physics_hz;
  hc.seed = seed;
  return hc;
}

RunResult run_scenario(const ScenarioDef& sc, const RunOptions& opt) {
  Run run(sc, opt);
  while (run.step()) {
  }
  return run.finish();
}

std::string events_jsonl(const RunRecord& rec) {
  std::string out;
  for (const auto& m : rec.log) {
    ordered_json j;
    j["t"] = m.t;
    j["seq"] = m.seq;
    j["type"] = std::string(sim::to_string(m.type));
    j["id"] = m.id;
    j["from"] = m.from;
    j["to"] = m.to;
    j["payload"] = m.payload;
    j["qak"] = m.qak();
    out += j.dump();
    out += '\n';
  }
  return out;
}

std::string trace_csv(const ScenarioDef&, const RunRecord& rec) {
  std::string out = "t,x_m,y_m,yaw_deg,v_mps,omega_dps,wheel_left_rad_s,wheel_right_rad_s,carrying,sonar_cm,led\n";
  char buf[256];
  for (const auto& s : rec.trace) {
    std::snprintf(buf, sizeof buf, "%.4f,%.5f,%.5f,%.3f,%.5f,%.3f,%.4f,%.4f,%d,%.2f,%d\n", s.t, s.x_m, s.y_m, s.yaw_deg, s.v_mps,
                  s.omega_dps, s.wheel_left_rad_s, s.wheel_right_rad_s, s.carrying ? 1 : 0, s.sonar_cm, s.led ? 1 : 0);
    out += buf;
  }
  return out;
}

std::string report_json(const ScenarioDef& sc, const RunResult& r) {
  const auto& rec = r.record;
  ordered_json j;
  j["scenario"] = sc.name;
  j["file"] = sc.file;
  j["seed"] = r.seed;
  j["passed"] = r.passed;
  j["end_reason"] = rec.end_reason;
  j["sim_time_s"] = rec.sim_time_s;
  j["wall_time_s"] = std::round(r.wall_time_s * 1000) / 1000;
  j["steps"] = r.steps;
  if (!r.failure.empty()) j["failure"] = r.failure;
  if (r.interrupted) j["interrupted"] = true;
  j["expectations"] = ordered_json::array();
  for (const auto& e : r.expectations)
    j["expectations"].push_back({{"index", e.index}, {"passed", e.passed}, {"text", e.text}, {"detail", e.detail}});
  j["requests"] = ordered_json::array();
  for (const auto& q : rec.requests) {
    ordered_json o;
    o["id"] = q.id;
    o["pid"] = q.pid;
    o["outcome"] = to_string(q.outcome);
    o["reason"] = q.reason.empty() ? ordered_json(nullptr) : ordered_json(q.reason);
    o["slot"] = q.slot.empty() ? ordered_json(nullptr) : ordered_json(q.slot);
    o["t_request"] = q.t_request;
    o["t_decided"] = q.t_decided < 0 ? ordered_json(nullptr) : ordered_json(q.t_decided);
    o["t_done"] = q.t_done < 0 ? ordered_json(nullptr) : ordered_json(q.t_done);
    j["requests"].push_back(o);
  }
  ordered_json fin;
  ordered_json slots = ordered_json::object();
  for (const auto& [k, v] : rec.final.slots) slots[k] = v ? ordered_json(*v) : ordered_json(nullptr);
  fin["slots"] = slots;
  fin["load_kg"] = rec.final.load_kg;
  fin["led"] = rec.final.led ? "on" : "off";
  fin["ioport"] = rec.final.ioport ? ordered_json(*rec.final.ioport) : ordered_json(nullptr);
  fin["carrying"] = rec.final.carrying ? ordered_json(*rec.final.carrying) : ordered_json(nullptr);
  fin["robot"] = {{"cell", {rec.final.cell_x, rec.final.cell_y}},
                  {"heading", rec.final.heading},
                  {"x_m", std::round(rec.final.x_m * 1e4) / 1e4},
                  {"y_m", std::round(rec.final.y_m * 1e4) / 1e4},
                  {"yaw_deg", std::round(rec.final.yaw_deg * 100) / 100}};
  j["final"] = fin;
  j["invariant_violations"] = ordered_json::array();
  for (const auto& v : rec.violations) j["invariant_violations"].push_back({{"t", v.t}, {"what", v.what}});
  j["incidents"] = ordered_json::array();
  for (const auto& v : rec.incidents) j["incidents"].push_back({{"t", v.t}, {"what", v.what}});
  j["warnings"] = r.warnings;
  j["state_hash"] = r.state_hash;
  if (!r.media.empty()) {
    j["media"] = r.media;
    // where to look first when it failed: the frames before the first failure
    std::vector<std::string> ev;
    for (const auto& m : r.media)
      if (m.rfind("evidence/", 0) == 0) ev.push_back(m);
    j["evidence"] = ev;
  }
  // the manifest: what produced this run
  j["manifest"] = {{"version", "0.1.0"}, {"scenario_sha256", sha256_hex(sc.source_text)}, {"physics_hz", sc.config.physics_hz}};
  return j.dump(2) + "\n";
}

std::string xml_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      case '\'': o += "&apos;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string junit_xml(const ScenarioDef& sc, const RunResult& r) {
  int failures = 0;
  std::ostringstream cases;
  for (const auto& e : r.expectations) {
    cases << "    <testcase classname=\"" << xml_escape(sc.name) << "\" name=\"" << e.index << ": " << xml_escape(e.text) << "\" time=\"0\">";
    if (!e.passed) {
      ++failures;
      cases << "<failure message=\"" << xml_escape(e.detail) << "\"/>";
    }
    cases << "</testcase>\n";
  }
  // the invariants and the run itself, as one more case
  std::string run_problem = r.failure;
  if (r.interrupted) run_problem = "interrupted";
  for (const auto& v : r.record.violations) run_problem += (run_problem.empty() ? "" : "; ") + ("t=" + std::to_string(v.t) + " " + v.what);
  cases << "    <testcase classname=\"" << xml_escape(sc.name) << "\" name=\"invariants and run\" time=\"" << r.wall_time_s << "\">";
  if (!run_problem.empty()) {
    ++failures;
    cases << "<failure message=\"" << xml_escape(run_problem) << "\"/>";
  }
  cases << "</testcase>\n";
  std::ostringstream o;
  o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites>\n  <testsuite name=\"" << xml_escape(sc.name) << "\" tests=\""
    << r.expectations.size() + 1 << "\" failures=\"" << failures << "\" errors=\"0\">\n"
    << cases.str() << "  </testsuite>\n</testsuites>\n";
  return o.str();
}

void write_file_atomic(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw std::runtime_error("cannot write " + tmp);
    f << text;
    f.flush();
    if (!f) throw std::runtime_error("cannot write " + tmp);
  }
  fs::rename(tmp, path);
}

void write_outputs(const ScenarioDef& sc, const RunResult& r, const std::string& dir) {
  fs::create_directories(dir);
  write_file_atomic((fs::path(dir) / "events.jsonl").string(), events_jsonl(r.record));
  write_file_atomic((fs::path(dir) / "trace.csv").string(), trace_csv(sc, r.record));
  write_file_atomic((fs::path(dir) / "junit.xml").string(), junit_xml(sc, r));
  write_file_atomic((fs::path(dir) / "report.json").string(), report_json(sc, r));
}

}  // namespace cargotwin::scenarios
