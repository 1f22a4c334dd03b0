#include "scenarios/runner.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <numbers>
#include <stdexcept>

#include "hold/hold_world.hpp"
#include "hold/led.hpp"
#include "hold/motion_layer.hpp"
#include "hold/productservice.hpp"
#include "hold/reference_cargo.hpp"
#include "hold/sonar_device.hpp"
#include "scenarios/faults.hpp"
#include "scenarios/fork.hpp"
#include "scenarios/monitor.hpp"
#include "scenarios/observer.hpp"
#include "scenarios/report.hpp"
#include "scenarios/timeline.hpp"
#include "sim/system.hpp"
#include "sim/term.hpp"

// The thin loop: it builds the twin and ties its parts together. When actions fire is the
// timeline's (timeline.hpp), what a fault does is faults.hpp's, the invariants are the monitor's
// (monitor.hpp), the final state, the hash and the outputs are report.{hpp,cpp}'s.

namespace cargotwin::scenarios {

namespace {

// quiet after a failure (docs/SCENARIOS.md, "How a run ends"): at least this long with nothing
// happening, checked every quiet_check_s of simulated time
constexpr double quiet_min_s = 10;
constexpr double quiet_check_s = 5;

// whether an expectation reads the sonar's readings in the log
bool names_sonardata(const std::vector<ExpectDef>& expect) {
  return std::any_of(expect.begin(), expect.end(), [](const ExpectDef& e) {
    return e.message.message == "sonardata" || e.halts.after == "sonardata" || e.halts.until == "sonardata";
  });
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

// the document the system under test and the motion layer are configured with: the layout (as
// written inline, else the built-in or file layout as a document) and the hold's parameters
nlohmann::json system_config(const ScenarioDef& sc) {
  nlohmann::json ccfg;
  ccfg["layout"] = sc.raw.contains("layout") && sc.raw["layout"].is_object() ? sc.raw["layout"] : nlohmann::json::parse(hold::tf25_json());
  if (!(sc.raw.contains("layout") && sc.raw["layout"].is_object())) {
    // a built-in or file layout: hand the controller the same layout as a document
    nlohmann::json L;
    L["name"] = sc.layout.name;
    L["cell_m"] = sc.layout.cell_m;
    L["map"] = sc.layout.map;
    L["home"] = {{"cell", {sc.layout.home.x, sc.layout.home.y}}, {"facing", robot::to_string(sc.layout.home_facing)}};
    L["ioport"] = {{"cell", {sc.layout.ioport_cell.x, sc.layout.ioport_cell.y}},
                   {"pickup", {sc.layout.ioport_pickup.x, sc.layout.ioport_pickup.y}},
                   {"facing", robot::to_string(sc.layout.ioport_facing)}};
    L["slots"] = nlohmann::json::array();
    for (const auto& s : sc.layout.slots) {
      nlohmann::json js{{"name", s.name}, {"cell", {s.cell.x, s.cell.y}}};
      if (s.permanently_full) js["permanently_full"] = true;
      if (s.pose) {
        js["pose"] = {s.pose->x, s.pose->y};
        js["facing"] = robot::to_string(s.facing);
      }
      L["slots"].push_back(js);
    }
    ccfg["layout"] = L;
  }
  ccfg["max_load_kg"] = sc.config.max_load_kg;
  ccfg["dfree_cm"] = sc.config.dfree_cm;
  ccfg["product_timeout_s"] = sc.config.product_timeout_s;
  ccfg["controller_hz"] = sc.config.controller_hz;
  return ccfg;
}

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
  TickClock clock;
  Timeline timeline;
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
  std::unique_ptr<Monitor> monitor;
  std::uint64_t motion_every = 1, system_every = 1;  // physics steps between two of their ticks

  // the runner's own view of the catalog (a delivered container weighs what its product weighs)
  std::map<int, double> weight_of;
  std::map<std::uint64_t, std::string> request_ids;  // load_product seq -> action id
  int anonymous = 0;

  double trace_dt = 0;
  double next_trace = 0;
  double next_frame = 0;
  double next_progress = 0;
  bool tty = false;

  sim::Commands cmd;
  sim::SensorView view;
  double idle_since = -1;
  std::vector<sim::Message> hold_changes;

  // the quiet after a failure (EndReason::quiet_after_failure; docs/SCENARIOS.md, "How a run
  // ends"): the last time anything happened (a message but the sonar's readings, an action fired,
  // the robot, its gripper or a container moving), how much of the log was read for it, and
  // whether a tick has come at which a run of another timeline or other expectations from the
  // same past could have ended so (Run::rebase must then refuse such a variant)
  double last_event_t = 0;
  std::size_t quiet_log_seen = 0;
  // the log as the expectations read it, kept as it grows: without the sonar's readings (20 a
  // second: a copy of the whole log at every check would grow with the run) unless one names them
  std::vector<sim::Message> judged_log;
  bool judge_sonardata = false;
  bool quiet_tick_seen = false;
  double quiet_s = 10;
  std::uint64_t quiet_check_every = 1;  // physics steps between two checks (a tick on whole 5 s)

  EndReason end_reason = EndReason::duration;
  std::uint64_t step = 0;
  bool done = false;
  bool finished = false;

  static std::unique_ptr<hold::HoldWorld> make_world(const ScenarioDef& sc, std::uint64_t seed) {
    return std::make_unique<hold::HoldWorld>(world_config(sc, seed));
  }

  Impl(const ScenarioDef& scenario, const RunOptions& options)
      : sc(scenario), opt(options), cfg(sc.config), hw_owned(make_world(sc, opt.seed.value_or(sc.seed))), hw(*hw_owned),
        clock(cfg.physics_hz, cfg.controller_hz, sc.duration_s), timeline(sc.timeline) {
    res.seed = opt.seed.value_or(sc.seed);

    const nlohmann::json ccfg = system_config(sc);
    std::vector<hold::Product> catalog;
    for (const auto& p : sc.products) catalog.push_back({p.pid, p.name, p.weight});
    products = hold::ProductService(catalog);
    // a wheel-level controller from the caller (serve/run --wenv: the WEnv executor) drives the robot for
    // an outside program that is the whole system under test: no cargo logic runs inside the twin then
    if (opt.system_factory) system = opt.system_factory(hw);
    else if (opt.wheel_controller) system = std::make_unique<NoSystem>();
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
    monitor = std::make_unique<Monitor>(hw, *obs, cfg.max_load_kg, res.record, res.failure);

    for (const auto& p : sc.products) weight_of[p.pid] = p.weight;

    trace_dt = 1.0 / cfg.trace_hz;
    tty = opt.progress && isatty(STDERR_FILENO);
    // each side at its declared period, in physics steps
    auto every = [&](double period_s, const char* who) {
      const double n = period_s / clock.dt;
      if (!(n >= 0.5) || !std::isfinite(n)) throw std::runtime_error(std::string(who) + ": period_s() " + std::to_string(period_s) + " s is shorter than the physics step");
      return static_cast<std::uint64_t>(std::max(1L, std::lround(n)));
    };
    judge_sonardata = names_sonardata(sc.expect);
    // longer than the longest wait the scenario gives the system (productservice's answer)
    quiet_s = std::max(quiet_min_s, 2 * cfg.product_timeout_s);
    {
      const double ticks_per_s = cfg.physics_hz / static_cast<double>(clock.per_tick);
      quiet_check_every = clock.per_tick * static_cast<std::uint64_t>(std::max(1L, std::lround(quiet_check_s * ticks_per_s)));
    }
    motion_every = every(motion->period_s(), "the motion layer");
    system_every = every(system->period_s(), "the system under test");

    // snapshot hooks: each logged message that changes the hold
    if (opt.on_hold_change)
      bus.on_log([this](const sim::Message& m) {
        if (changes_hold(m.id)) hold_changes.push_back(m);
      });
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

  // fires one action now: the test actor's own (requests, deliveries, the catalog) here, the faults
  // through faults.hpp
  void fire(const ActionDef& a, double t) {
    // on the log's clock (rounded like every logged time), so a message of the same tick is not before it
    if (!a.id.empty()) res.record.action_times[a.id] = tr6(t);
    last_event_t = t;
    if (is_fault(a.kind)) {
      apply_fault(a, t, {hw, products, sc.duration_s}, timeline);
      if (a.kind == ActionKind::push_robot) monitor->pushed(t);
      return;
    }
    switch (a.kind) {
      case ActionKind::request_load: {
        const auto seq = bus.request("load_product", "client", "cargoservice", "product(" + std::to_string(a.pid.value_or(0)) + ")");
        request_ids[seq] = a.id.empty() ? "req" + std::to_string(++anonymous) : a.id;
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
      case ActionKind::create_product:
        weight_of[a.product.pid] = a.product.weight;
        bus.request("createProduct", "client", "productservice", "product(" + to_json(a.product).dump() + ")");
        break;
      case ActionKind::delete_product:
        bus.request("deleteProduct", "client", "productservice", "product(" + std::to_string(a.pid.value_or(0)) + ")");
        break;
      default: break;  // the faults, above
    }
  }

  TraceSample sample(double t) const {
    const auto tr = hw.robot().truth();
    TraceSample s;
    s.t = tr6(t);
    s.x_m = tr.x_m;
    s.y_m = tr.y_m;
    s.yaw_deg = tr.yaw_rad * 180.0 / std::numbers::pi;
    s.v_mps = tr.v_mps;
    s.omega_dps = tr.omega_rad_s * 180.0 / std::numbers::pi;
    s.wheel_left_rad_s = tr.wheel_rad_s[0];
    s.wheel_right_rad_s = tr.wheel_rad_s[1];
    s.carrying = hw.carrying();
    s.sonar_cm = hw.last_sonar_cm();
    s.led = cmd.led_on;
    return s;
  }

  bool end(EndReason reason) {
    end_reason = reason;
    done = true;
    return false;
  }

  // idle: timeline spent, no request waiting or in progress, the robot still at HOME
  bool idle_at(double t) {
    const bool requests_done = obs->all_ended();
    // at HOME and still (not turning either): what the twin sees of a robot with nothing to do
    const auto tr = hw.robot().truth();
    const int cx = cell_of(tr.x_m, sc.layout.cell_m), cy = cell_of(tr.y_m, sc.layout.cell_m);
    const bool home = cx == sc.layout.home.x && cy == sc.layout.home.y && tr.speed_mps < 0.01 && std::abs(tr.omega_rad_s) < 0.01;
    if (timeline.spent() && requests_done && home && bus.idle()) {
      if (idle_since < 0) idle_since = t;
      return t - idle_since >= 1.0;
    }
    idle_since = -1;
    return false;
  }

  // the twin at rest: the robot and its wheels still and commanded still, no gripper stroke, no
  // container moving (a run with nothing happening, whatever it waits for)
  bool at_rest() const {
    const auto tr = hw.robot().truth();
    if (!(tr.speed_mps < 0.01 && std::abs(tr.omega_rad_s) < 0.01 && std::abs(tr.wheel_rad_s[0]) < 0.05 && std::abs(tr.wheel_rad_s[1]) < 0.05))
      return false;
    if (cmd.wheel_left_rad_s != 0 || cmd.wheel_right_rad_s != 0) return false;
    if (hw.gripper_state() == sim::GripperState::taking || hw.gripper_state() == sim::GripperState::releasing) return false;
    for (const auto& c : hw.containers())
      if (c.present && hw.place(c).where == hold::ContainerPlace::moving) return false;
    return true;
  }

  // the requests as report.json has them (times on the log's clock)
  std::vector<RequestRecord> request_records() const {
    std::vector<RequestRecord> out;
    for (auto q : obs->records(request_ids)) {
      q.t_request = tr6(q.t_request);
      q.t_decided = q.t_decided < 0 ? -1 : tr6(q.t_decided);
      q.t_done = q.t_done < 0 ? -1 : tr6(q.t_done);
      out.push_back(q);
    }
    return out;
  }

  // the verdict is decided, whatever comes later: an invariant broken, or an expectation whose
  // failure has a time that has passed (a request that ended otherwise, a deadline or a message
  // window gone by, a message too many, a halt missed: expect.hpp's t_fail), judged on the record
  // as it stands
  bool failed_for_good(double t) {
    if (!res.record.violations.empty()) return true;
    RunRecord& rec = res.record;
    std::swap(rec.log, judged_log);
    rec.requests = request_records();
    rec.sim_time_s = tr6(t);
    const auto results = evaluate_all(sc.expect, rec);
    std::swap(rec.log, judged_log);
    rec.requests = {};
    rec.sim_time_s = 0;
    return std::any_of(results.begin(), results.end(), [&](const ExpectationResult& e) { return !e.passed && e.t_fail >= 0 && e.t_fail < t - 1e-6; });
  }

  // quiet after a failure: the run has failed for good, nothing has happened for quiet_s, nothing
  // is queued on the bus and nothing on the timeline fires by the clock; checked on whole
  // quiet_check_s (a function of the step, the same in a forked run and one from t = 0)
  bool quiet_after_failure(double t) {
    const auto& log = bus.log();
    for (; quiet_log_seen < log.size(); ++quiet_log_seen) {
      const sim::Message& m = log[quiet_log_seen];
      if (m.id != "sonardata") last_event_t = std::max(last_event_t, m.t);
      if (m.id == "sonardata" && !judge_sonardata) continue;
      judged_log.push_back(as_recorded(m));
    }
    if (!at_rest()) last_event_t = t;
    if (step % quiet_check_every != 0 || t - last_event_t < quiet_s - 1e-9 || !bus.idle()) return false;
    quiet_tick_seen = true;  // what follows depends on the timeline and the expectations
    return timeline.waits_only_on_messages() && failed_for_good(t);
  }

  // the rendering hooks of a controller tick: snapshots at hold changes, frames
  void tick_hooks(double t) {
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
  }

  void progress(double t) {
    if (!opt.progress || t < next_progress) return;
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    const double rtf = wall > 0 ? t / wall : 0;
    if (tty) std::fprintf(stderr, "\r%s: t=%7.1f / %.0f s  %6.0fx real time ", sc.name.c_str(), t, sc.duration_s, rtf);
    else std::fprintf(stderr, "%s: t=%.1f / %.0f s (%.0fx real time)\n", sc.name.c_str(), t, sc.duration_s, rtf);
    next_progress += tty ? 1.0 : std::max(10.0, sc.duration_s / 10);
  }

  // the world's physical events since the last tick, for the timeline's `on` triggers: a container
  // that has come to rest in a slot's bay (out of the clamp) and was not in one at the last tick
  std::vector<char> in_slot;  // by container index
  std::vector<WorldEvent> world_events(double t) {
    std::vector<WorldEvent> ev;
    const auto& ks = hw.containers();
    in_slot.resize(ks.size(), 0);
    for (std::size_t i = 0; i < ks.size(); ++i) {
      const bool now = ks[i].present && hw.place(ks[i]).where == hold::ContainerPlace::in_slot;
      if (now && !in_slot[i]) ev.push_back({"container_stored", t});
      in_slot[i] = now;
    }
    return ev;
  }

  // one iteration of the loop: on a controller tick the timeline, the controller and the bus; then
  // the invariants, the trace and one physics step. False once the run has ended.
  bool step_once() {
    if (done) return false;
    const double t = clock.time(step);
    const bool tick = clock.is_tick(step);
    if (tick) {
      bus.set_now(t);
      for (const ActionDef* a : timeline.tick(t, bus.log(), world_events(t))) fire(*a, t);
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
        return end(EndReason::failed);
      }
    }
    if (step % system_every == 0) {
      bus.set_now(t);
      ports->tick(t);
    }
    if (tick || step % motion_every == 0 || step % system_every == 0) bus.deliver();
    if (tick) {
      cmd.led_on = led.lit(t);
      obs->on_tick(t);
      if (opt.record_samples) res.record.samples.push_back(sample(t));
      tick_hooks(t);
      if (sc.stop_when_idle && idle_at(t)) return end(EndReason::idle);
      if (sc.stop_when_idle && quiet_after_failure(t)) return end(EndReason::quiet_after_failure);
      progress(t);
      if (opt.interrupt && opt.interrupt->load()) {
        res.interrupted = true;
        return end(EndReason::interrupted);
      }
      if (opt.wall_limit_s > 0 &&
          std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count() > opt.wall_limit_s) {
        res.failure = "wall-clock limit of " + std::to_string(opt.wall_limit_s) + " s reached at t=" + std::to_string(t);
        return end(EndReason::wall_limit);
      }
    }
    // the invariants hold at every physics step
    if (!monitor->check(t, step == 0)) return end(EndReason::failed);
    if (t + 1e-9 >= next_trace) {
      next_trace += trace_dt;
      if (opt.record_samples) res.record.trace.push_back(sample(t));
    }
    if (step == clock.total_steps) {
      done = true;
      return false;
    }
    if (opt.on_physics_step) opt.on_physics_step(hw, cmd);
    hw.physics_step(cmd);
    if (monitor->robot_blown_up(clock.time(step + 1))) return end(EndReason::failed);
    monitor->after_physics_step(t);
    cmd.gripper = sim::GripperCommand::none;
    ++step;
    return true;
  }

  void rebase(const ScenarioDef& v) {
    if (finished) throw std::logic_error("Run::rebase after finish()");
    if (const std::string d = start_difference(sc, v); !d.empty()) throw std::invalid_argument(d);
    if (v.seed != res.seed) throw std::invalid_argument("the variant's seed " + std::to_string(v.seed) + " is not this run's " + std::to_string(res.seed));
    const auto differ = differing_actions(sc, v);
    // a run of the variant from t = 0 could have ended at a quiet tick already passed here, unless
    // an `at` action of its own was still to come there (then its timeline was not waiting), or it
    // is this run's timeline and expectations (then it decided as this run did: not to end)
    const bool same_run = differ.empty() && v.raw.value("expect", nlohmann::json()) == sc.raw.value("expect", nlohmann::json());
    if (quiet_tick_seen && !same_run && std::none_of(differ.begin(), differ.end(), [&](std::size_t i) { return v.timeline[i].at_s.has_value(); }))
      throw std::invalid_argument("this run was quiet for " + std::to_string(quiet_s) + " s before t=" + std::to_string(clock.time(step)) +
                                  ", where a run of the variant (no differing `at` action to come) could have ended (quiet_after_failure)");
    const auto plan = timeline.plan_rebase(v.timeline, differ, bus.log());
    sc = v;  // cfg refers to sc.config: the same member, equal values
    timeline.apply_rebase(sc.timeline, plan);
    if (names_sonardata(sc.expect) != judge_sonardata) {
      // the variant's expectations read the log otherwise: its copy again, as a run of it keeps it
      judge_sonardata = !judge_sonardata;
      judged_log.clear();
      for (std::size_t i = 0; i < quiet_log_seen; ++i)
        if (judge_sonardata || bus.log()[i].id != "sonardata") judged_log.push_back(as_recorded(bus.log()[i]));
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
    rec.log.clear();
    rec.log.reserve(bus.log().size());
    for (const auto& m : bus.log()) rec.log.push_back(as_recorded(m));
    rec.requests = request_records();
    for (const auto& w : ports->warnings()) res.warnings.push_back(w);
    monitor->finish(rec.sim_time_s, rec.requests);
    // the final state, from ground truth
    rec.final = final_state(hw, cmd.led_on);
    res.fixture_contacts = hw.fixture_contacts();

    for (const auto& v : rec.incidents) res.warnings.push_back("incident at t=" + std::to_string(v.t) + ": " + v.what);
    res.expectations = evaluate_all(sc.expect, rec);
    res.passed = res.failure.empty() && !res.interrupted && rec.violations.empty();
    for (const auto& e : res.expectations) res.passed = res.passed && e.passed;
    res.state_hash = state_hash(hw, rec.final, rec.log.size());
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
EndReason Run::end_reason() const { return impl_->end_reason; }
double Run::time() const { return impl_->clock.time(impl_->step); }
void Run::inject(ActionDef a) {
  if (impl_->finished) throw std::logic_error("Run::inject after finish()");
  // fires at the next controller tick, through the timeline like every action of the scenario
  impl_->timeline.inject(std::move(a), time());
}
void Run::rebase(const ScenarioDef& variant) {
  if (impl_->bus.forgotten() > 0) throw std::invalid_argument("this run forgot the start of its log (Run::forget_log): its past cannot be counted");
  impl_->rebase(variant);
}
std::size_t Run::forget_log(std::size_t keep) {
  auto& I = *impl_;
  // the messages the timeline's triggers have not counted yet stay
  const std::size_t n = I.bus.forget(std::max(keep, I.bus.log().size() - I.timeline.log_seen()));
  I.timeline.log_forgotten(n);
  // the quiet rule's reading of the log: one it had not read counts as something that happened
  if (n > I.quiet_log_seen) I.last_event_t = I.clock.time(I.step);
  I.quiet_log_seen -= std::min(n, I.quiet_log_seen);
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

}  // namespace cargotwin::scenarios
