#include "qakenv/qak_env.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <deque>
#include <filesystem>
#include <map>
#include <numbers>
#include <stdexcept>
#include <thread>
#include <chrono>

#include "hold/auto_handling.hpp"
#include "hold/gripper.hpp"
#include "hold/motion_layer.hpp"
#include "hold/sonar.hpp"
#include "robot/basicrobot.hpp"
#include "robot/planner.hpp"
#include "sim/term.hpp"
#include "wire/basicrobot24.hpp"
#include "qakenv/forms.hpp"
#include "wire/context.hpp"
#include "wire/mqtt.hpp"
#include "wire/net.hpp"
#include "wire/qak.hpp"

namespace cargotwin::qakenv {

namespace {

constexpr double pi = std::numbers::pi;
using nlohmann::ordered_json;
using wire::ConnId;
using wire::QakMsg;
using wire::Term;

// the bus actors of the proxy system (the wire's side of the line, inside the twin)
const std::string k_cargoservice = "cargoservice";  // the bus's client sends load_product to it
const std::string k_robot = "qakrobot";
const std::string k_products = "qakproducts";
const std::string k_led = "qakled";
const std::string k_gripper = "qakgripper";
// the twin's stand-in for the team's sonar-watching actor (profile sonar_watcher.by = twin): its
// events on the bus under the built-in watcher's name, as an in-process run logs them
const std::string k_watcher = "sonarwatcher";

// a bus payload such as "productid(5)" or "product({...})" as a wire term: JSON (an argument that
// starts with '{' or '[') travels inside a quoted atom, the rest as the term it is
Term wire_term(const std::string& payload) {
  const auto open = payload.find('(');
  if (open != std::string::npos && payload.back() == ')') {
    const std::string inner = payload.substr(open + 1, payload.size() - open - 2);
    if (!inner.empty() && (inner.front() == '{' || inner.front() == '['))
      return Term::compound(payload.substr(0, open), {Term::quoted(inner)});
  }
  auto t = wire::parse_term(payload);
  if (auto* ok = std::get_if<Term>(&t)) return *ok;
  return Term::quoted(payload);
}

// a wire term as a bus payload: a quoted argument's text goes in bare (the bus's JSON form)
std::string bus_payload(const Term& t) {
  if (t.kind != Term::Kind::compound) return t.kind == Term::Kind::quoted ? t.text : wire::print(t);
  std::string s = t.text + "(";
  for (std::size_t i = 0; i < t.args.size(); ++i) {
    if (i) s += ",";
    s += t.args[i].kind == Term::Kind::quoted ? t.args[i].text : wire::print(t.args[i]);
  }
  return s + ")";
}

}  // namespace

const char* to_string(Handling h) { return h == Handling::automatic ? "auto" : "commanded"; }
std::optional<Handling> handling_from(std::string_view word) {
  for (Handling h : {Handling::automatic, Handling::commanded})
    if (word == to_string(h)) return h;
  return std::nullopt;
}

std::optional<HostPort> parse_host_port(const std::string& text, std::string& why) {
  auto e = wire::parse_endpoint(text);
  if (!e) {
    const auto colon = text.rfind(':');
    if (colon == std::string::npos || colon == 0) why = "\"" + text + "\" is not HOST:PORT (e.g. localhost:8000)";
    else why = "the port \"" + text.substr(colon + 1) + "\" in \"" + text + "\" must be an integer 1..65535";
  }
  return e;
}

std::string configure(const nlohmann::json& raw, const std::string& scenario_file, const QakOptions& cli, QakConfig& cfg, bool& on) {
  on = false;
  if (raw.contains("handling") && raw["handling"].is_string())
    cfg.handling = handling_from(raw["handling"].get<std::string>()).value_or(Handling::automatic);
  const nlohmann::json* s = raw.contains("system") && raw["system"].is_object() ? &raw["system"] : nullptr;
  std::string why;
  // the profile first: the keys and options below override what it says
  if (!cli.profile.empty()) {
    try {
      cfg.profile = wire::load_profile_file(cli.profile);
    } catch (const wire::ProfileError& e) {
      return std::string("--profile: ") + e.what();
    }
    cfg.profile_file = cli.profile;
    on = true;
  } else if (s && s->contains("profile") && (*s)["profile"].is_string()) {
    std::filesystem::path f = (*s)["profile"].get<std::string>();
    if (f.is_relative()) f = std::filesystem::path(scenario_file).parent_path() / f;
    try {
      cfg.profile = wire::load_profile_file(f.string());
    } catch (const wire::ProfileError& e) {
      return std::string("/system/profile: ") + e.what();
    }
    cfg.profile_file = f.string();
  }
  std::optional<HostPort> system;
  if (s) {
    on = true;
    if (s->contains("cargoservice") && (*s)["cargoservice"].is_string()) cfg.profile.actor = (*s)["cargoservice"];
    if (s->contains("qak") && (*s)["qak"].is_string()) {
      system = parse_host_port((*s)["qak"], why);
      if (!system) return "/system/qak: " + why;
    }
  }
  if (cli.system.rfind("qak:", 0) == 0) {
    system = parse_host_port(cli.system.substr(4), why);
    if (!system) return "--system " + cli.system + ": " + why;
    on = true;
  }
  if (!on) return cli.mqtt.empty() ? "" : "--mqtt " + cli.mqtt + ": MQTT is for a qak system (--system qak:HOST:PORT, the scenario's \"system\" or --profile)";
  cfg.system = system ? *system : cfg.profile.cargoservice;
  cfg.mqtt_topic = cfg.profile.mqtt_topic;
  cfg.mqtt = cfg.profile.mqtt_broker;
  if (!cli.mqtt.empty()) {
    cfg.mqtt = parse_host_port(cli.mqtt, why);
    if (!cfg.mqtt) return "--mqtt " + cli.mqtt + ": " + why;
  }
  return "";
}

// ---------------------------------------------------------------------------------------------

struct QakEnvironment::Impl {
  // The robot as wire::BasicRobot24 commands it, over the twin's physical robot: every move of a
  // plan is one bus request to the motion layer's basicrobot (a one-cell moverobot, a setdirection
  // turn), so that an alarm stops the plan after the current move, as basicrobot24 does. The pose
  // is the physical robot's (ground truth at rest, rounded to its cell and heading).
  class RobotMotion final : public wire::Motion {
   public:
    explicit RobotMotion(Impl& env) : env_(env) {}
    wire::RobotPose pose() const override {
      wire::RobotPose p;
      const auto* w = env_.world;
      if (!w) return p;
      const auto tr = w->robot().truth();
      const double c = w->layout().cell_m;
      p.cell = {static_cast<int>(std::floor(tr.x_m / c)), static_cast<int>(std::floor(tr.y_m / c))};
      const double yaw = std::remainder(tr.yaw_rad, 2 * pi);
      p.dir = std::abs(yaw) < pi / 4 ? sim::Dir::right : std::abs(yaw) > 3 * pi / 4 ? sim::Dir::left : yaw > 0 ? sim::Dir::down : sim::Dir::up;
      return p;
    }
    wire::CellKind cell(sim::GridCell c) const override {
      const auto& L = env_.world->layout();
      if (c.x < 0 || c.y < 0 || c.x >= L.cols || c.y >= L.rows) return wire::CellKind::outside;
      return L.free({c.x, c.y}) ? wire::CellKind::free : wire::CellKind::obstacle;
    }
    std::vector<std::string> map_rows() const override {
      const auto& L = env_.world->layout();
      const auto p = pose();
      std::vector<std::string> rows;
      for (int y = 0; y < L.rows; ++y) {
        std::string r;
        for (int x = 0; x < L.cols; ++x) r += (p.cell == sim::GridCell{x, y}) ? 'r' : L.free({x, y}) ? '1' : 'X';
        rows.push_back(r);
      }
      return rows;
    }
    void start_moverobot(sim::GridCell target, int) override {
      const auto p = pose();
      const auto moves = robot::plan(hold::grid_of(env_.world->layout()), p.cell, p.dir, target);
      begin(Kind::moves, moves ? *moves : "");
      if (!moves) end(wire::EndCause::obstacle);
      else next();
    }
    void start_plan(const std::string& moves, int) override {
      begin(Kind::moves, moves);
      next();
    }
    void start_step(int ms) override {
      begin(Kind::step, "");
      step_ms_ = ms;
      env_.bus_send(sim::MsgType::request, "step", k_robot, "basicrobot", "step(" + std::to_string(ms) + ")");
    }
    void start_turn(sim::Dir to) override {
      begin(Kind::turn, "");
      env_.bus_send(sim::MsgType::request, "setdirection", k_robot, "basicrobot", "dir(" + dir_word(to) + ")");
    }
    void command(char move) override { env_.bus_send(sim::MsgType::dispatch, "cmd", k_robot, "basicrobot", std::string("cmd(") + move + ")"); }
    // the physical robot's position is measured, not believed: setrobotstate changes nothing here
    void set_pose(wire::RobotPose) override {}
    void alarm() override { alarm_ = true; }

    // a reply from the motion layer's basicrobot to qakrobot
    void on_reply(const sim::Message& m) {
      if (kind_ == Kind::none || settling_) return;
      const bool ok = m.id == "moverobotdone" || m.id == "setdirectiondone" || m.id == "stepdone";
      const bool failed = m.id == "moverobotfailed" || m.id == "setdirectionfailed" || m.id == "stepfailed";
      if (!ok && !failed) return;
      if (kind_ == Kind::step) {
        wire::MotionEnd e;
        e.cause = ok ? wire::EndCause::done : wire::EndCause::obstacle;
        e.duration_ms = step_ms_;
        if (failed) {
          const auto t = sim::parse_term(m.payload);
          if (t && !t->args.empty()) {
            try {
              e.duration_ms = static_cast<int>(std::lround(std::stod(t->args[0])));
            } catch (const std::exception&) {
            }
          }
        }
        finish(e);
        return;
      }
      if (kind_ == Kind::turn) {
        if (ok) settle_or_finish({wire::EndCause::done, "", "", 0});
        else finish({wire::EndCause::fault, "", "", 0});
        return;
      }
      // one move of a plan
      if (failed) {
        end(m.id == "setdirectionfailed" ? wire::EndCause::fault : wire::EndCause::obstacle);
        return;
      }
      if (restore_) {
        // the second half of an 's' (back one cell): face the way it faced before
        const auto d = *restore_;
        restore_.reset();
        env_.bus_send(sim::MsgType::request, "setdirection", k_robot, "basicrobot", "dir(" + dir_word(d) + ")");
        return;
      }
      done_ += moves_[next_];
      ++next_;
      if (next_ < moves_.size() && alarm_) {
        end(wire::EndCause::alarm);
        return;
      }
      next();
    }

    // at every tick: a settled end is reported once the clamp has done its stroke
    void poll(double t) {
      if (!settling_) return;
      auto* h = env_.handling;
      const bool stroke = h && (h->busy() || h->pending());
      if (stroke && t - settle_t0_ < settle_timeout_s) return;
      if (stroke) env_.error(0, "wire", "the clamp's stroke at " + (h ? h->pose_here() : std::string()) + " did not end within " +
                                            std::to_string(settle_timeout_s) + " s; the move's reply goes out without it");
      settling_ = false;
      finish(settled_);
    }
    bool busy() const { return kind_ != Kind::none; }

   private:
    enum class Kind { none, moves, step, turn };
    static constexpr double settle_timeout_s = 15.0;
    // setdirection's word: lower-case, up down left right
    static std::string dir_word(sim::Dir d) { return sim::to_string(d); }
    void begin(Kind k, std::string moves) {
      kind_ = k;
      moves_ = std::move(moves);
      next_ = 0;
      done_.clear();
      alarm_ = false;
      restore_.reset();
    }
    void next() {
      if (next_ >= moves_.size()) {
        settle_or_finish({wire::EndCause::done, done_, "", 0});
        return;
      }
      const auto p = pose();
      const char mv = moves_[next_];
      const auto d = p.dir;
      if (mv == 'w' || mv == 's') {
        const robot::Dir go = mv == 'w' ? d : robot::turn_left(robot::turn_left(d));
        const int nx = p.cell.x + robot::dx(go), ny = p.cell.y + robot::dy(go);
        if (cell({nx, ny}) != wire::CellKind::free) {
          end(wire::EndCause::obstacle);
          return;
        }
        if (mv == 's') restore_ = p.dir;
        env_.bus_send(sim::MsgType::request, "moverobot", k_robot, "basicrobot", "moverobot(" + std::to_string(nx) + "," + std::to_string(ny) + ")");
      } else {
        const robot::Dir to = mv == 'l' ? robot::turn_left(d) : robot::turn_right(d);
        env_.bus_send(sim::MsgType::request, "setdirection", k_robot, "basicrobot", "dir(" + dir_word(to) + ")");
      }
    }
    void end(wire::EndCause c) { finish({c, done_, moves_.substr(std::min(next_, moves_.size())), 0}); }
    // a motion that ended where the clamp will act: its reply waits for the stroke
    void settle_or_finish(const wire::MotionEnd& e) {
      if (env_.cfg.handling == Handling::automatic && env_.handling && env_.handling->pose().kind != hold::AutoHandling::PoseKind::none) {
        settling_ = true;
        settled_ = e;
        settle_t0_ = env_.now;
        return;
      }
      finish(e);
    }
    void finish(const wire::MotionEnd& e) {
      kind_ = Kind::none;
      env_.motion_ended(e);
    }

    Impl& env_;
    Kind kind_ = Kind::none;
    std::string moves_, done_;
    std::size_t next_ = 0;
    bool alarm_ = false;
    int step_ms_ = 0;
    std::optional<sim::Dir> restore_;
    bool settling_ = false;
    wire::MotionEnd settled_;
    double settle_t0_ = 0;
  };

  // the proxies on the bus: what reaches them goes to the environment
  class ProxySystem final : public sim::System {
   public:
    explicit ProxySystem(Impl& env) : env_(env) {
      if (env_.watcher) actors_.push_back(k_watcher);
    }
    const std::vector<std::string>& actors() const override { return actors_; }
    double period_s() const override { return 0.01; }
    void on_message(const sim::Message& m, const std::string& receiver, double now, const sim::SendFn& send) override {
      env_.with_send(send, now, [&] { env_.on_bus(m, receiver); });
    }
    void tick(double t, const sim::SendFn& send) override {
      env_.with_send(send, t, [&] { env_.tick(t); });
    }

   private:
    Impl& env_;
    std::vector<std::string> actors_{k_cargoservice, k_robot, k_products, k_led, k_gripper};
  };

  // the motion layer, with the clamp driven by hold::AutoHandling (or by the gripper actor)
  class EnvController final : public sim::Controller {
   public:
    EnvController(Impl& env, const hold::HoldWorld& w) : env_(env), w_(w) {}
    ~EnvController() override {
      env_.handling = nullptr;
    }
    void configure(const nlohmann::json& c) override {
      const auto layout = hold::parse_layout(c.at("layout"), "", "/layout");
      const double hz = c.value("controller_hz", 50.0);
      if (!(hz > 0)) throw std::invalid_argument("qak motion layer: controller_hz must be > 0");
      period_s_ = 1.0 / hz;
      robot::BasicRobotConfig bc;
      bc.map = hold::grid_of(layout);
      bc.start = layout.home;
      bc.start_dir = layout.home_facing;
      basic_ = std::make_unique<robot::BasicRobot>(bc);
      handling_ = std::make_unique<hold::AutoHandling>(w_);
      env_.handling = handling_.get();
    }
    double period_s() const override { return period_s_; }
    void start(sim::Bus& bus) override {
      bus.attach(basic_.get());
      if (env_.cfg.handling == Handling::commanded) bus.attach(&gripper_);
    }
    void step(const sim::SensorView& v, sim::Commands& out, sim::Bus& bus) override {
      basic_->tick(v, period_s_, out, bus);
      if (env_.cfg.handling == Handling::commanded) gripper_.tick(v, out, bus);
      else handling_->step(v.t, !basic_->busy(), out, bus);
    }

   private:
    Impl& env_;
    const hold::HoldWorld& w_;
    double period_s_ = 0.02;
    std::unique_ptr<robot::BasicRobot> basic_;
    hold::Gripper gripper_;
    std::unique_ptr<hold::AutoHandling> handling_;
  };

  QakConfig cfg;
  wire::Net net;
  int l_robot = -1, l_products = -1, l_devices = -1;
  ConnId sys = 0;
  std::vector<ConnId> sonar_conns;
  std::map<ConnId, std::string> conn_context;  // for the log
  std::map<int, std::string> listener_name;
  wire::ContextActors robot_ctx{"ctxbasicrobot", {"basicrobot"}};
  wire::ContextActors products_ctx{"ctxproductservice", {"productservice"}};
  wire::ContextActors devices_ctx{"ctxdevices", {"led", "sonar"}};
  // the profile's other contexts: listener id -> "context HOST:PORT" (they accept and log)
  std::map<int, std::string> standins;
  // events over MQTT (cfg.mqtt): the broker's client, and what it said about its connection
  std::unique_ptr<wire::Mqtt> mqtt;
  std::size_t mqtt_in = 0, mqtt_out = 0, mqtt_echoes = 0;
  RobotMotion motion{*this};
  std::unique_ptr<wire::BasicRobot24> br24;
  // the stand-in sonar watcher: the built-in rules (hold::Sonar) over the readings the system gets
  std::unique_ptr<hold::Sonar> watcher;
  std::size_t sonar_events_sent = 0;

  const hold::HoldWorld* world = nullptr;
  hold::AutoHandling* handling = nullptr;
  const sim::SendFn* send = nullptr;
  double now = 0;
  std::int64_t seq = 0;

  struct Waiter {
    ConnId conn;
    std::string requester;
    double t_sent;
    bool answered = false;
  };
  std::deque<Waiter> products_waiting;
  std::deque<Waiter> gripper_waiting;
  int loads_sent = 0, loads_answered = 0;

  std::vector<std::pair<double, ordered_json>> events;
  std::size_t lines_in = 0, lines_out = 0, errors = 0, opened = 0;

  explicit Impl(QakConfig c) : cfg(std::move(c)) {
    if (cfg.handling == Handling::commanded) robot_ctx = wire::ContextActors{"ctxbasicrobot", {"basicrobot", "gripper"}};
    br24 = std::make_unique<wire::BasicRobot24>(motion);
    l_robot = net.listen(cfg.listen_host, cfg.port_basicrobot, "basicrobot");
    l_products = net.listen(cfg.listen_host, cfg.port_productservice, "productservice");
    l_devices = net.listen(cfg.listen_host, cfg.port_devices, "devices");
    listener_name = {{l_robot, "basicrobot"}, {l_products, "productservice"}, {l_devices, "devices"}};
    devices_ctx = wire::ContextActors{"ctxdevices", {cfg.profile.led_actor, "sonar"}};
    // a QAK context starts its actors only once every context its system declares accepts TCP
    for (const auto& c : standin_contexts(cfg.profile, cfg.system, {cfg.port_basicrobot, cfg.port_productservice, cfg.port_devices})) {
      const std::string name = "context " + c.host + ":" + std::to_string(c.port);
      const int l = net.listen(cfg.listen_host, c.port, name);
      standins[l] = name;
      listener_name[l] = name;
    }
    if (cfg.mqtt) start_mqtt();
    sys = net.connect(cfg.system.host, cfg.system.port, "system");
    conn_context[sys] = "system";
    for (const auto& hp : cfg.sonar_to) {
      const ConnId c = net.connect(hp.host, hp.port, "sonar_to");
      sonar_conns.push_back(c);
      conn_context[c] = "sonar_to " + hp.host + ":" + std::to_string(hp.port);
    }
  }

  // the broker's client, subscribed to the system's event topic; the run starts once the broker
  // acknowledged the subscription (or after 5 s, with a wire_error: the events wait in libmosquitto)
  void start_mqtt() {
    const std::string where = cfg.mqtt->host + ":" + std::to_string(cfg.mqtt->port);
    mqtt = std::make_unique<wire::Mqtt>(cfg.mqtt->host, cfg.mqtt->port, "cargotwin-" + cfg.test_actor + "-" + std::to_string(wire::wall_now_us()),
                                        std::vector<std::string>{cfg.mqtt_topic});
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (!mqtt->subscribed() && std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    mqtt_notes();
    if (!mqtt->subscribed())
      error(0, "", "mqtt " + where + ": not subscribed to " + cfg.mqtt_topic + " within 5 s; the run starts, events are retried by libmosquitto");
  }
  std::string mqtt_context() const { return "mqtt " + cfg.mqtt_topic; }
  void mqtt_notes() {
    for (const auto& n : mqtt->take_notes()) {
      auto j = entry(n.rfind("connected", 0) == 0 ? "wire_opened" : "wire_closed", 0, wire::wall_now_us());
      j["context"] = mqtt_context();
      j["reason"] = n;
      log(std::move(j));
    }
  }
  void mqtt_publish(const QakMsg& q) {
    const std::string l = wire::print(q);
    if (!mqtt->publish(cfg.mqtt_topic, l)) return error(0, "", "mqtt: libmosquitto refused to publish on " + cfg.mqtt_topic + "; not sent", l);
    ++mqtt_out;
    ++lines_out;
    auto j = entry("wire_out", 0, wire::wall_now_us());
    j["context"] = mqtt_context();
    j["line"] = l;
    log(std::move(j));
  }
  // a message for basicrobot24, from its TCP context or (the alarm) the event topic. The wire's alarm
  // also goes on the bus (as a dispatch the physical robot does not act on: the plan stops after its
  // current move, as basicrobot24's does), for the expectations
  void to_basicrobot(const QakMsg& m, int conn) {
    if (m.type == sim::MsgType::event && m.id == "alarm") bus_send(sim::MsgType::dispatch, "alarm", k_robot, "basicrobot", wire::print(m.content));
    wire::Output o;
    br24->handle(m, conn, o);
    out(o);
  }

  // the topic's messages: the system's events, as a QAK context reads them (the alarm goes to
  // basicrobot24, as on its TCP context); our own events coming back are counted, not logged
  void mqtt_drain() {
    mqtt_notes();
    for (const auto& r : mqtt->drain()) {
      auto p = wire::parse_line(r.line);
      if (auto* q = std::get_if<QakMsg>(&p);
          q && q->type == sim::MsgType::event &&
          ((q->sender == "sonar" && q->id == "sonardata") || (watcher && q->sender == cfg.profile.sonar_watcher_actor))) {
        ++mqtt_echoes;
        continue;
      }
      ++mqtt_in;
      ++lines_in;
      auto j = entry("wire_in", 0, wire::wall_now_us());
      j["context"] = "mqtt " + r.topic;
      j["line"] = r.line.size() > 512 ? r.line.substr(0, 512) + "..." : r.line;
      log(std::move(j));
      if (auto* e = std::get_if<wire::ParseError>(&p)) {
        error(0, "", "mqtt " + r.topic + ": " + e->reason + " (column " + std::to_string(e->column) + "); dropped", r.line);
        continue;
      }
      const QakMsg& m = std::get<QakMsg>(p);
      if (m.type != sim::MsgType::event) {
        error(0, "", "mqtt " + r.topic + ": a " + std::string(wire::type_name(m.type)) + " on the event topic (only events travel there); dropped", r.line);
        continue;
      }
      if (m.id == "alarm") to_basicrobot(m, 0);
    }
  }

  template <class F>
  void with_send(const sim::SendFn& s, double t, F&& f) {
    send = &s;
    now = t;
    f();
    flush_records();
    send = nullptr;
  }
  void bus_send(sim::MsgType type, const std::string& id, const std::string& from, const std::string& to, const std::string& payload) {
    if (send) (*send)(type, id, from, to, payload);
  }
  std::string context_of(ConnId c, int listener = -1) const {
    if (auto it = conn_context.find(c); it != conn_context.end()) return it->second;
    if (auto it = listener_name.find(listener); it != listener_name.end()) return it->second;
    return "?";
  }
  void log(ordered_json j) {
    if (cfg.keep_log) events.emplace_back(now, std::move(j));
  }
  ordered_json entry(const char* kind, ConnId c, std::int64_t wall_us) {
    ordered_json j;
    j["t"] = std::round(now * 1e6) / 1e6;
    j["event"] = kind;
    j["wall_us"] = wall_us;
    j["conn"] = c;
    j["context"] = context_of(c);
    return j;
  }
  void error(ConnId c, const std::string&, const std::string& reason, const std::string& line = "") {
    ++errors;
    auto j = entry("wire_error", c, wire::wall_now_us());
    j["reason"] = reason;
    if (!line.empty()) j["line"] = line.size() > 512 ? line.substr(0, 512) + "..." : line;
    log(std::move(j));
  }
  void flush_records() {
    for (auto& r : net.take_records()) {
      if (r.dir == wire::Direction::in) ++lines_in;
      else ++lines_out;
      auto j = entry(r.dir == wire::Direction::in ? "wire_in" : "wire_out", r.conn, r.wall_us);
      if (r.listener >= 0 && !conn_context.count(r.conn)) j["context"] = context_of(r.conn, r.listener);
      j["line"] = r.line.size() > 512 ? r.line.substr(0, 512) + "..." : r.line;
      log(std::move(j));
    }
  }
  void wire_send(ConnId c, const QakMsg& m) {
    if (!net.send(c, wire::print(m))) error(c, "", "the connection is closed: " + wire::print(m) + " is not sent");
  }
  void out(const wire::Output& o) {
    for (const auto& r : o.replies) {
      // a request from a non-owner is answered as basicrobot24 answers it, and logged as a wire_error
      const auto& a = r.msg.content.args;
      if (std::any_of(a.begin(), a.end(), [](const Term& t) { return t.is("youarenotowner", 0); }))
        error(r.conn, "", "not_owner: a request of " + r.msg.receiver + " refused (" + wire::print(r.msg.content) + "): " +
                              (br24->owner().empty() ? std::string("nobody") : br24->owner()) + " owns the robot");
      wire_send(r.conn, r.msg);
    }
    for (const auto& n : o.notes) error(n.conn, "", std::string(wire::to_string(n.kind)) + ": " + n.text);
  }
  void motion_ended(const wire::MotionEnd& e) {
    wire::Output o;
    br24->motion_ended(e, o);
    out(o);
  }

  // --- bus side ---
  void on_bus(const sim::Message& m, const std::string& receiver) {
    if (receiver == k_cargoservice) {
      if (m.type == sim::MsgType::request && m.id == "load_product") {
        auto content = load_request_content(cfg.profile, m.payload);
        if (auto* why = std::get_if<std::string>(&content)) return error(sys, "", *why + "; not sent");
        QakMsg q;
        q.id = cfg.profile.load_request.name;
        q.type = sim::MsgType::request;
        q.sender = cfg.test_actor;
        q.receiver = cfg.profile.actor;
        q.content = std::get<Term>(content);
        q.seq = ++seq;
        ++loads_sent;
        wire_send(sys, q);
      } else if (m.type == sim::MsgType::event && m.id == "sonardata") {
        QakMsg q;
        q.id = "sonardata";
        q.type = sim::MsgType::event;
        q.sender = "sonar";
        q.receiver = "none";
        q.content = wire_term(m.payload);
        q.seq = ++seq;
        // a context with an MQTT broker sends its events there instead of over TCP
        if (mqtt) mqtt_publish(q);
        else wire_send(sys, q);
        for (const ConnId c : sonar_conns) wire_send(c, q);
        watcher_step(&m, m.t);
      }
      return;
    }
    if (m.type != sim::MsgType::reply) return;
    if (receiver == k_robot) {
      motion.on_reply(m);
    } else if (receiver == k_products || receiver == k_gripper) {
      auto& q = receiver == k_products ? products_waiting : gripper_waiting;
      if (q.empty()) return;
      const Waiter w = q.front();
      q.pop_front();
      QakMsg r;
      r.id = m.id;
      r.type = sim::MsgType::reply;
      r.sender = receiver == k_products ? "productservice" : "gripper";
      r.receiver = w.requester;
      r.content = wire_term(m.payload);
      r.seq = ++seq;
      wire_send(w.conn, r);
    }
  }

  // the stand-in watcher, one reading (or a tick: reading null): what it emits goes to the system
  // as its sonar-watching actor's events would, in the profile's names, and onto the bus canonically
  void watcher_step(const sim::Message* reading, double t) {
    if (!watcher) return;
    sim::Bus local;  // collects what the watcher emits (as hold::ReferenceCargo runs its actors)
    local.set_now(t);
    if (reading) watcher->on_message(*reading, local);
    else watcher->tick(t, local);
    for (const auto& e : local.log()) {
      std::optional<wire::SonarEvent> kind;
      for (auto k : {wire::SonarEvent::container_trigger, wire::SonarEvent::container_absence, wire::SonarEvent::sonar_error,
                     wire::SonarEvent::problem_solved})
        if (e.id == wire::to_string(k)) kind = k;
      if (!kind) continue;
      auto [name, content] = wire::sonar_event(cfg.profile, *kind, sim::first_arg(e.payload));
      QakMsg q;
      q.id = name;
      q.type = sim::MsgType::event;
      q.sender = cfg.profile.sonar_watcher_actor;
      q.receiver = "none";
      q.content = content;
      q.seq = ++seq;
      ++sonar_events_sent;
      if (mqtt) mqtt_publish(q);
      else wire_send(sys, q);
      bus_send(sim::MsgType::event, e.id, k_watcher, "none", e.payload);
    }
  }

  // --- wire side ---
  void tick(double t) {
    watcher_step(nullptr, t);
    for (auto& in : net.drain()) handle(in);
    if (mqtt) mqtt_drain();
    // a productservice request with no answer by now got none (the outage): nothing will come
    while (!products_waiting.empty() && products_waiting.front().t_sent < t - 1e-9) {
      error(products_waiting.front().conn, "", "the productservice is unreachable (the scenario's productservice_outage): the request of " +
                                                   products_waiting.front().requester + " gets no answer, as from a service that is down");
      products_waiting.pop_front();
    }
    motion.poll(t);
  }

  void handle(const wire::Inbound& in) {
    switch (in.kind) {
      case wire::InboundKind::opened:
      case wire::InboundKind::closed:
      case wire::InboundKind::dropped: {
        if (in.kind == wire::InboundKind::opened && in.listener >= 0) conn_context[in.conn] = context_of(0, in.listener);
        if (in.kind == wire::InboundKind::opened) ++opened;
        auto j = entry(in.kind == wire::InboundKind::opened ? "wire_opened" : in.kind == wire::InboundKind::closed ? "wire_closed" : "wire_dropped",
                       in.conn, in.wall_us);
        j["reason"] = in.reason;
        if (in.kind == wire::InboundKind::dropped) ++errors;
        log(std::move(j));
        return;
      }
      case wire::InboundKind::bad_line:
        error(in.conn, "", in.error.reason + " (column " + std::to_string(in.error.column) + "); the line is dropped", in.line);
        return;
      case wire::InboundKind::message: break;
    }
    const QakMsg& m = *in.msg;
    if (in.listener < 0) {
      if (in.conn == sys) on_system(m, in.line);
      else error(in.conn, "", "a sonar_to context sent " + m.id + "; the sonar takes nothing; dropped", in.line);
      return;
    }
    if (standins.count(in.listener)) return;  // a context the twin only stands in for: the line is logged
    const wire::ContextActors& ctx = in.listener == l_robot ? robot_ctx : in.listener == l_products ? products_ctx : devices_ctx;
    const auto routed = ctx.route(m);
    if (routed.route == wire::Route::unknown_receiver) {
      error(in.conn, "", routed.reason, in.line);
      return;
    }
    if (in.listener == l_robot) {
      if (m.receiver == "gripper") return on_gripper(m, in.conn, in.line);
      to_basicrobot(m, in.conn);
    } else if (in.listener == l_products) {
      if (m.type == sim::MsgType::event) return;  // the productservice has no event
      static const std::vector<std::string> ids{"createProduct", "getProduct", "deleteProduct", "getAllProducts"};
      if (m.type != sim::MsgType::request || std::find(ids.begin(), ids.end(), m.id) == ids.end()) {
        error(in.conn, "", m.id + " (" + std::string(wire::type_name(m.type)) +
                               ") is not a request of the productservice (it takes the requests createProduct getProduct deleteProduct getAllProducts); dropped",
              in.line);
        return;
      }
      products_waiting.push_back({in.conn, m.sender, now});
      bus_send(sim::MsgType::request, m.id, k_products, "productservice", bus_payload(m.content));
    } else {
      if (m.type == sim::MsgType::event) return;
      if (m.receiver == "sonar") {
        error(in.conn, "", "the sonar takes no message (it emits sonardata); " + m.id + " is dropped", in.line);
        return;
      }
      const auto cmd = led_command(cfg.profile, m);
      if (auto* why = std::get_if<std::string>(&cmd)) return error(in.conn, "", *why, in.line);
      bus_send(sim::MsgType::dispatch, "led", k_led, "led", "led(" + std::string(wire::to_string(std::get<wire::LedCmd>(cmd))) + ")");
    }
  }

  void on_gripper(const QakMsg& m, ConnId conn, const std::string& line) {
    const bool take = m.id == "take_container", rel = m.id == "release_container";
    if (m.type != sim::MsgType::request || (!take && !rel)) {
      error(conn, "", "the gripper takes the requests take_container: take(WHERE) and release_container: release(SLOT); " + m.id + " is dropped", line);
      return;
    }
    gripper_waiting.push_back({conn, m.sender, now});
    bus_send(sim::MsgType::request, m.id, k_gripper, "gripper", bus_payload(m.content));
  }

  // what the system's context sends the test actor: judged by the profile, on the bus canonically
  void on_system(const QakMsg& m, const std::string& line) {
    const auto r = judge_load_reply(cfg.profile, m);
    if (auto* why = std::get_if<std::string>(&r)) return error(sys, "", *why, line);
    const auto& b = std::get<BusReply>(r);
    if (loads_answered >= loads_sent) return error(sys, "", m.id + " answers no load request (every one sent has its reply); dropped", line);
    ++loads_answered;
    bus_send(sim::MsgType::reply, b.id, k_cargoservice, "client", b.payload);
  }
};

// ---------------------------------------------------------------------------------------------

QakEnvironment::QakEnvironment(QakConfig cfg) : impl_(std::make_unique<Impl>(std::move(cfg))) {}
QakEnvironment::~QakEnvironment() = default;

std::vector<std::pair<std::string, int>> QakEnvironment::listening() const {
  std::vector<std::pair<std::string, int>> v{{"basicrobot", impl_->net.port(impl_->l_robot)},
                                              {"productservice", impl_->net.port(impl_->l_products)},
                                              {"devices", impl_->net.port(impl_->l_devices)}};
  for (const auto& [l, name] : impl_->standins) v.emplace_back(name, impl_->net.port(l));
  return v;
}
const QakConfig& QakEnvironment::config() const { return impl_->cfg; }

std::unique_ptr<sim::System> QakEnvironment::make_system(const hold::HoldWorld& w) {
  impl_->world = &w;
  // the watcher's DFREE is the scenario's (the world's), as the built-in watcher's in process
  if (impl_->cfg.profile.sonar_watcher == wire::SonarWatcher::twin) {
    hold::SonarConfig sc;
    sc.dfree_cm = w.config().dfree_cm;
    impl_->watcher = std::make_unique<hold::Sonar>(sc);
    impl_->sonar_events_sent = 0;
  }
  return std::make_unique<Impl::ProxySystem>(*impl_);
}
std::unique_ptr<sim::Controller> QakEnvironment::make_controller(const hold::HoldWorld& w) {
  impl_->world = &w;
  return std::make_unique<Impl::EnvController>(*impl_, w);
}

std::vector<std::pair<double, nlohmann::ordered_json>> QakEnvironment::take_events() {
  impl_->flush_records();
  auto e = std::move(impl_->events);
  impl_->events.clear();
  return e;
}

nlohmann::ordered_json QakEnvironment::summary() const {
  nlohmann::ordered_json j;
  j["system"] = impl_->cfg.system.host + ":" + std::to_string(impl_->cfg.system.port);
  j["handling"] = to_string(impl_->cfg.handling);
  j["profile"] = impl_->cfg.profile.name;
  j["sonar_watcher"] = std::string(wire::to_string(impl_->cfg.profile.sonar_watcher));
  if (impl_->watcher) j["sonar_events_sent"] = impl_->sonar_events_sent;
  if (!impl_->cfg.profile_file.empty()) j["profile_file"] = impl_->cfg.profile_file;
  if (impl_->mqtt) {
    j["mqtt"] = {{"broker", impl_->cfg.mqtt->host + ":" + std::to_string(impl_->cfg.mqtt->port)},
                 {"topic", impl_->cfg.mqtt_topic},
                 {"published", impl_->mqtt_out},
                 {"received", impl_->mqtt_in},
                 {"own_events_back", impl_->mqtt_echoes}};
  }
  for (const auto& [name, port] : listening()) j["ports"][name] = port;
  j["lines_in"] = impl_->lines_in;
  j["lines_out"] = impl_->lines_out;
  j["wire_errors"] = impl_->errors;
  j["connections_opened"] = impl_->opened;
  j["loads_sent"] = impl_->loads_sent;
  j["loads_answered"] = impl_->loads_answered;
  return j;
}

bool QakEnvironment::requests_answered() const { return impl_->loads_answered >= impl_->loads_sent; }

const std::vector<std::string>& bus_ids(Handling h) {
  // kept with the bus_send calls above: the test actor's request and its replies, the sonar's
  // readings, the robot's moves and the motion layer's replies, the alarm, the productservice's
  // requests and answers, the LED's dispatch; the gripper's only when the system commands it
  static const std::vector<std::string> automatic = {
      "load_product", "loadedProduct", "loadRefused", "sonardata", "moverobot", "moverobotdone", "moverobotfailed", "setdirection",
      "setdirectiondone", "setdirectionfailed", "step", "stepdone", "stepfailed", "cmd", "alarm", "createProduct", "createdProduct",
      "getProduct", "getProductAnswer", "deleteProduct", "deletedProduct", "getAllProducts", "getAllProductsAnswer", "led"};
  static const std::vector<std::string> commanded = [] {
    auto v = automatic;
    v.insert(v.end(), {"take_container", "containertaken", "takefailed", "release_container", "containerreleased", "releasefailed"});
    return v;
  }();
  return h == Handling::commanded ? commanded : automatic;
}

std::vector<std::string> bus_ids(const QakConfig& cfg) {
  auto v = bus_ids(cfg.handling);
  if (cfg.profile.sonar_watcher == wire::SonarWatcher::twin) v.insert(v.end(), {"container_trigger", "container_absence", "sonar_error", "problem_solved"});
  return v;
}

}  // namespace cargotwin::qakenv
