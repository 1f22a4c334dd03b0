#include "qaksys/qak_system.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <deque>
#include <map>
#include <memory>
#include <set>

#include <unistd.h>

#include "hold/reference_cargo.hpp"
#include "sim/bus.hpp"
#include "sim/system.hpp"
#include "sim/term.hpp"
#include "wire/context.hpp"
#include "wire/mqtt.hpp"
#include "wire/net.hpp"
#include "wire/qak.hpp"

namespace cargotwin::qaksys {

namespace {

using sim::MsgType;
using wire::ConnId;
using wire::Inbound;
using wire::InboundKind;
using wire::QakMsg;
using wire::Term;

// the names of the built-in logic's peers on its bus (hold/cargorobot.hpp, hold/cargoservice.hpp)
const std::string k_basicrobot = "basicrobot";
const std::string k_gripper = "gripper";
const std::string k_productservice = "productservice";
const std::string k_led = "led";
const std::string k_context = "ctxcargoservice";

// a bus actor standing for something on the wire; what reaches it goes to the host
class Proxy final : public sim::Actor {
 public:
  Proxy(std::string name, std::function<void(const std::string&, const sim::Message&)> f) : name_(std::move(name)), f_(std::move(f)) {}
  const std::string& name() const override { return name_; }
  void on_message(const sim::Message& m, sim::Bus&) override { f_(name_, m); }

 private:
  std::string name_;
  std::function<void(const std::string&, const sim::Message&)> f_;
};

// a bus payload ("moverobot(4,3)") as a wire term; text that is no term travels quoted
Term payload_term(const std::string& payload, bool& ok) {
  auto p = wire::parse_term(payload);
  ok = std::holds_alternative<Term>(p);
  return ok ? std::get<Term>(p) : Term::quoted(payload);
}

class Host {
 public:
  Host(const QakSystemOptions& o, std::ostream& log) : o_(o), log_(log), system_(cargo_config(o)), ports_(system_, bus_) {
    for (const auto& n : {k_basicrobot, k_gripper, k_productservice, k_led}) add_proxy(n);
    for (const auto& a : system_.actors()) ours_.insert(a);
    ours_.insert({k_basicrobot, k_gripper, k_productservice, k_led});
    bus_.on_log([this](const sim::Message& m) { on_bus_log(m); });
  }

  // the cargo logic's configuration: without its own sonar watcher when the profile says the twin
  // stands in for it (the watcher's events then come over the wire, in the profile's names)
  static nlohmann::json cargo_config(const QakSystemOptions& o) {
    nlohmann::json c = o.cargo_config;
    if (o.profile.sonar_watcher == wire::SonarWatcher::twin) c["sonar_watcher"] = false;
    return c;
  }

  int run(const std::atomic<bool>& stop, const std::function<void(int)>& on_listening) {
    int li = 0;
    try {
      const int port = o_.port.value_or(o_.profile.cargoservice.port);
      li = net_.listen(o_.host, port, k_context);
      br_ = net_.connect(o_.basicrobot.host, o_.basicrobot.port, "basicrobot24");
      ps_ = net_.connect(o_.productservice.host, o_.productservice.port, "productservice");
      if (o_.devices) dev_ = net_.connect(o_.devices->host, o_.devices->port, "devices");
      if (o_.mqtt) mqtt_ = std::make_unique<wire::Mqtt>(o_.mqtt->host, o_.mqtt->port, "cargotwin-qaksys-" + std::to_string(::getpid()),
                                                          std::vector<std::string>{o_.mqtt_topic});
    } catch (const std::exception& e) {
      say("cannot start: " + std::string(e.what()));
      return 2;
    }
    const int port = net_.port(li);
    say("context " + k_context + " listening on " + o_.host + ":" + std::to_string(port) + " (actor " + o_.profile.actor + ", profile " +
        o_.profile.name + "); basicrobot24 at " + o_.basicrobot.host + ":" + std::to_string(o_.basicrobot.port) + ", productservice at " +
        o_.productservice.host + ":" + std::to_string(o_.productservice.port) +
        (o_.devices ? ", devices at " + o_.devices->host + ":" + std::to_string(o_.devices->port) : std::string(", no devices context")) +
        (o_.mqtt ? ", events over MQTT " + o_.mqtt->host + ":" + std::to_string(o_.mqtt->port) + " topic " + o_.mqtt_topic : std::string()) +
        (o_.profile.sonar_watcher == wire::SonarWatcher::twin ? "; no sonar watcher of its own (the profile's sonar_watcher.by is twin: its events come from " +
                                                                     o_.profile.sonar_watcher_actor + " over the wire)"
                                                               : std::string()));
    if (on_listening) on_listening(port);
    t0_ = std::chrono::steady_clock::now();
    double next_tick = 0;
    while (!stop.load()) {
      net_.wait(std::chrono::milliseconds(mqtt_ ? 2 : 5));
      const double t = now();
      if (o_.seconds > 0 && t >= o_.seconds) break;
      bus_.set_now(t);
      for (auto& in : net_.drain()) {
        on_inbound(in);
        bus_.deliver();
      }
      if (mqtt_) {
        for (const auto& n : mqtt_->take_notes()) say("mqtt: " + n);
        for (const auto& r : mqtt_->drain()) {
          on_mqtt(r);
          bus_.deliver();
        }
      }
      if (engage_retry_at_ && t >= *engage_retry_at_) {
        engage_retry_at_.reset();
        engage();
      }
      if (t >= next_tick) {
        ports_.tick(t);
        next_tick = t + system_.period_s();
        bus_.deliver();
      }
      for (const auto& w : ports_.warnings())
        if (warned_.insert(w).second) say("system warning: " + w);
      for (const auto& r : net_.take_records())
        say(std::string(r.dir == wire::Direction::in ? "in  " : "out ") + "conn " + std::to_string(r.conn) + " " + r.line);
    }
    say("stopping");
    net_.stop();
    return 0;
  }

 private:
  double now() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count(); }
  void say(const std::string& s) {
    char ts[32];
    std::snprintf(ts, sizeof ts, "[%9.3f] ", t0_set() ? now() : 0.0);
    log_ << "qak-system: " << ts << s << "\n" << std::flush;
  }
  bool t0_set() const { return t0_.time_since_epoch().count() != 0; }
  void wire_error(ConnId c, const std::string& why) { say("wire_error conn " + std::to_string(c) + ": " + why); }

  void add_proxy(const std::string& name) {
    proxies_.push_back(std::make_unique<Proxy>(name, [this](const std::string& who, const sim::Message& m) { on_bus(who, m); }));
    bus_.attach(proxies_.back().get());
  }

  std::string line(const std::string& id, MsgType type, const std::string& from, const std::string& to, Term content) {
    QakMsg m;
    m.id = id;
    m.type = type;
    m.sender = from;
    m.receiver = type == MsgType::event ? "none" : to;
    m.content = std::move(content);
    m.seq = ++seq_;
    return wire::print(m);
  }
  void send(ConnId c, const std::string& l, const char* what) {
    if (!c || !net_.send(c, l)) say("not sent (" + std::string(what) + " connection closed or full): " + l);
  }

  // --- what the system's actors send to the proxies ----------------------------------------------
  void on_bus(const std::string& who, const sim::Message& m) {
    if (who == k_basicrobot) {
      if (m.type == MsgType::request && (m.id == "moverobot" || m.id == "setdirection")) {
        br_queue_.push_back(m);
        pump_basicrobot();
      } else if (m.type == MsgType::event && m.id == "alarm" && !mqtt_) {
        bool ok = true;
        send(br_, line("alarm", MsgType::event, m.from, "none", payload_term(m.payload, ok)), "basicrobot24");
      } else if (m.type != MsgType::event) {
        say("basicrobot24 has no " + std::string(sim::to_string(m.type)) + " " + m.id + " over the wire; dropped: " + m.qak());
      }
    } else if (who == k_gripper) {
      // auto handling (see the header): the environment did the stroke when the move reached the pose
      if (m.type == MsgType::request && m.id == "take_container") bus_.reply("containertaken", k_gripper, m.from, "ok(ioport)");
      else if (m.type == MsgType::request && m.id == "release_container")
        bus_.reply("containerreleased", k_gripper, m.from, "ok(" + sim::first_arg(m.payload) + ")");
    } else if (who == k_productservice) {
      if (m.type == MsgType::request && m.id == "getProduct") {
        bool ok = true;
        send(ps_, line("getProduct", MsgType::request, m.from, "productservice", payload_term(m.payload, ok)), "productservice");
      }
    } else if (who == k_led) {
      if (m.type == MsgType::dispatch && m.id == "led") on_led(m);
    } else if (m.type == MsgType::reply) {
      on_client_reply(who, m);
    }
  }

  void on_led(const sim::Message& m) {
    const std::string arg = sim::first_arg(m.payload);
    const wire::LedCmd c = arg == "on" ? wire::LedCmd::on : arg == "blink" ? wire::LedCmd::blink : wire::LedCmd::off;
    const auto& f = wire::led_dispatch(o_.profile, c);
    const std::string l = line(f.name, MsgType::dispatch, m.from, o_.profile.led_actor, f.payload);
    if (!dev_) say("no devices context (--devices): not sent: " + l);
    else send(dev_, l, "devices");
  }

  void on_client_reply(const std::string& client, const sim::Message& m) {
    auto& q = reply_conns_[client];
    if (q.empty()) return say("a reply to " + client + " with no request of its waiting: " + m.qak());
    const ConnId c = q.front();
    q.pop_front();
    const std::string arg = sim::first_arg(m.payload);
    if (m.id == "loadedProduct") {
      send(c, line(o_.profile.accepted.name, MsgType::reply, o_.profile.actor, client, wire::accepted_payload(o_.profile, arg)), "client");
    } else if (m.id == "loadRefused") {
      const auto r = wire::refusal_reason_from(arg).value_or(wire::RefusalReason::unknown_product);
      send(c, line(o_.profile.refused.name, MsgType::reply, o_.profile.actor, client, wire::refused_payload(o_.profile, r)), "client");
    } else {
      q.push_front(c);
    }
  }

  // every message of the system's bus, in order: the log, and its events over MQTT
  void on_bus_log(const sim::Message& m) {
    say("bus " + m.qak());
    if (!mqtt_ || m.type != MsgType::event || !system_has(m.from)) return;
    bool ok = true;
    std::string id = m.id;
    Term content = payload_term(m.payload, ok);
    // the sonar watcher's events in the team's names
    for (auto e : {wire::SonarEvent::container_trigger, wire::SonarEvent::container_absence, wire::SonarEvent::sonar_error,
                   wire::SonarEvent::problem_solved})
      if (m.id == wire::to_string(e)) std::tie(id, content) = wire::sonar_event(o_.profile, e, sim::first_arg(m.payload));
    const std::string l = line(id, MsgType::event, m.from, "none", content);
    if (!mqtt_->publish(o_.mqtt_topic, l)) say("mqtt: not published: " + l);
    else say("mqtt out " + o_.mqtt_topic + " " + l);
  }
  bool system_has(const std::string& a) const {
    const auto& v = system_.actors();
    return std::find(v.begin(), v.end(), a) != v.end();
  }

  // --- basicrobot24 ---------------------------------------------------------------------------------
  void engage() {
    engaged_ = false;
    send(br_, line("engage", MsgType::request, "cargorobot", "basicrobot", Term::compound("engage", {Term::atom("cargorobot"), Term::number(o_.step_ms)})),
         "basicrobot24");
  }

  void pump_basicrobot() {
    if (!engaged_ || out_ || br_queue_.empty()) return;
    out_ = br_queue_.front();
    br_queue_.pop_front();
    issue();
  }
  // send the outstanding command (again, after a reconnect)
  void issue() {
    bool ok = true;
    const Term content = payload_term(out_->payload, ok);
    if (out_->id == "moverobot") {
      send(br_, line("moverobot", MsgType::request, out_->from, "basicrobot", content), "basicrobot24");
    } else {
      turn_to_ = sim::first_arg(out_->payload);
      send(br_, line("setdirection", MsgType::dispatch, out_->from, "basicrobot", content), "basicrobot24");
      send(br_, line("getrobotstate", MsgType::request, out_->from, "basicrobot", Term::compound("getrobotstate", {Term::atom(out_->from)})),
           "basicrobot24");
      ++states_due_;
      turn_answer_ = states_due_;
    }
  }
  void to_cargorobot(const std::string& id, const std::string& payload) {
    const std::string to = out_->from;
    out_.reset();
    bus_.reply(id, k_basicrobot, to, payload);
    pump_basicrobot();
  }

  void on_basicrobot(const QakMsg& m) {
    if (m.type != MsgType::reply) return say("basicrobot24 sent a " + std::string(wire::type_name(m.type)) + " " + m.id + "; nothing to do with it");
    const std::string text = wire::print(m.content);
    if (m.id == "engagedone") {
      engaged_ = true;
      say("engaged basicrobot24");
      if (out_) issue();  // the command that was running when the connection dropped
      pump_basicrobot();
    } else if (m.id == "engagerefused") {
      say("basicrobot24 refused the engage (" + text + "); again in 2 s");
      engage_retry_at_ = now() + 2.0;
    } else if ((m.id == "moverobotdone" || m.id == "moverobotfailed") && out_ && out_->id == "moverobot") {
      if (m.id == "moverobotdone") ++states_due_;  // basicrobot24 follows it with a robotstate reply
      to_cargorobot(m.id, text);
    } else if (m.id == "robotstate") {
      if (states_due_ == 0) return say("a robotstate nobody asked for: " + text);
      --states_due_;
      if (!out_ || out_->id != "setdirection" || --turn_answer_ > 0) return;
      // robotstate(pos(X,Y),DIR): the turn's answer
      const bool faces = m.content.is("robotstate", 2) && lower(m.content.args[1].name_text()) == turn_to_;
      to_cargorobot(faces ? "setdirectiondone" : "setdirectionfailed", "dir(" + turn_to_ + ")");
    } else {
      say("a reply from basicrobot24 that answers nothing outstanding: " + wire::print(m));
    }
  }
  static std::string lower(std::string s) {
    for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return s;
  }

  // --- the wire in ---------------------------------------------------------------------------------
  void on_inbound(const Inbound& in) {
    switch (in.kind) {
      case InboundKind::bad_line:
        return wire_error(in.conn, std::string(wire::to_string(in.error.kind)) + " at column " + std::to_string(in.error.column) + ": " + in.error.reason);
      case InboundKind::opened:
        say(std::string("opened conn ") + std::to_string(in.conn) + ": " + in.reason);
        if (in.conn == br_) {
          states_due_ = 0;
          engage();
        }
        return;
      case InboundKind::closed:
      case InboundKind::dropped:
        say(std::string(wire::to_string(in.kind)) + " conn " + std::to_string(in.conn) + ": " + in.reason);
        if (in.conn == br_) engaged_ = false;
        return;
      case InboundKind::message: break;
    }
    const QakMsg& m = *in.msg;
    if (in.conn == br_) return on_basicrobot(m);
    if (in.conn == ps_) return on_productservice(m);
    if (in.conn == dev_) return say("the devices context sent " + wire::print(m) + "; nothing to do with it");
    if (m.type == MsgType::event) return on_event(m, "conn " + std::to_string(in.conn));
    const wire::ContextActors ctx(k_context, {o_.profile.actor});
    const auto r = ctx.route(m);
    if (r.route == wire::Route::unknown_receiver) return wire_error(in.conn, r.reason);
    if (m.type != MsgType::request || m.id != o_.profile.load_request.name)
      return wire_error(in.conn, o_.profile.actor + " takes only " + o_.profile.load_request.name + " requests over the wire; the " +
                                     std::string(wire::type_name(m.type)) + " " + m.id + " from " + m.sender + " is dropped");
    const auto pid = wire::pid_of_load_request(o_.profile, m.content);
    if (!pid)
      return wire_error(in.conn, "the " + m.id + " payload " + wire::print(m.content) + " is not of the profile's form " +
                                     wire::print(o_.profile.load_request.payload) + "; dropped");
    if (ours_.count(m.sender)) return wire_error(in.conn, "the sender " + m.sender + " is one of this system's own names; dropped");
    if (!bus_.has(m.sender)) add_proxy(m.sender);
    reply_conns_[m.sender].push_back(in.conn);
    // the PID as it came: the cargo logic refuses what is no integer > 0 (unknown_product)
    bus_.request("load_product", m.sender, system_.actors().front(), "product(" + *pid + ")");
  }

  void on_productservice(const QakMsg& m) {
    if (m.type != MsgType::reply || m.id != "getProductAnswer") return say("the productservice sent " + wire::print(m) + "; nothing to do with it");
    // product('JSON') on the wire; the cargo logic reads product(JSON)
    std::string inner = m.content.args.empty() ? std::string() : m.content.args[0].kind == Term::Kind::quoted ? m.content.args[0].text : wire::print(m.content.args[0]);
    bus_.reply("getProductAnswer", k_productservice, system_.actors().front(), "product(" + inner + ")");
  }

  void on_event(const QakMsg& m, const std::string& where) {
    if (ours_.count(m.sender)) {
      if (where.rfind("mqtt", 0) != 0) say("an event " + m.id + " from " + where + " claims to come from " + m.sender + ", one of this system's names; dropped");
      return;  // over MQTT: our own events, back from the broker
    }
    // the sonar watcher's events in the profile's names (the twin standing in for it): canonical on the bus
    if (auto se = wire::sonar_event_of(o_.profile, m.id, m.content)) {
      const std::string id(wire::to_string(se->first));
      bus_.emit(id, m.sender, id + "(" + se->second + ")");
      return;
    }
    bus_.emit(m.id, m.sender, wire::print(m.content));
  }

  void on_mqtt(const wire::MqttReceived& r) {
    auto p = wire::parse_line(r.line);
    if (auto* e = std::get_if<wire::ParseError>(&p))
      return say("wire_error mqtt " + r.topic + ": " + std::string(wire::to_string(e->kind)) + " at column " + std::to_string(e->column) + ": " + e->reason);
    const QakMsg& m = std::get<QakMsg>(p);
    if (m.type != MsgType::event) return say("mqtt " + r.topic + ": not an event, dropped: " + r.line);
    if (!ours_.count(m.sender)) say("mqtt in  " + r.topic + " " + r.line);
    on_event(m, "mqtt " + r.topic);
  }

  const QakSystemOptions& o_;
  std::ostream& log_;
  std::chrono::steady_clock::time_point t0_{};
  // the proxies outlive the bus's users: SystemPorts detaches its actors by name when it ends
  std::vector<std::unique_ptr<Proxy>> proxies_;
  sim::Bus bus_;
  hold::ReferenceCargo system_;
  sim::SystemPorts ports_;
  std::set<std::string> ours_;
  std::set<std::string> warned_;
  wire::Net net_;
  std::unique_ptr<wire::Mqtt> mqtt_;
  ConnId br_ = 0, ps_ = 0, dev_ = 0;
  std::int64_t seq_ = 0;
  // basicrobot24
  bool engaged_ = false;
  std::optional<double> engage_retry_at_;
  std::deque<sim::Message> br_queue_;
  std::optional<sim::Message> out_;  // the command basicrobot24 is running for the cargorobot
  std::string turn_to_;
  int states_due_ = 0;    // robotstate replies still to come
  int turn_answer_ = 0;   // which of them answers the turn's getrobotstate
  // the connections that carried each client's load requests, in order (one answer each)
  std::map<std::string, std::deque<ConnId>> reply_conns_;
};

}  // namespace

int run_qak_system(const QakSystemOptions& options, const std::atomic<bool>& stop, std::ostream& log,
                   const std::function<void(int port)>& on_listening) {
  std::unique_ptr<Host> host;
  try {
    host = std::make_unique<Host>(options, log);
  } catch (const std::exception& e) {
    log << "qak-system: cannot start: " << e.what() << "\n";
    return 2;
  }
  return host->run(stop, on_listening);
}

}  // namespace cargotwin::qaksys
