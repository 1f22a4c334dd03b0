#include "wire/profile.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <fstream>
#include <set>
#include <sstream>
#include <sys/stat.h>

namespace cargotwin::wire {

using nlohmann::json;

std::string_view to_string(RefusalReason r) {
  switch (r) {
    case RefusalReason::unknown_product: return "unknown_product";
    case RefusalReason::overweight: return "overweight";
    case RefusalReason::hold_full: return "hold_full";
    case RefusalReason::productservice_unavailable: return "productservice_unavailable";
  }
  return "unknown_product";
}
std::optional<RefusalReason> refusal_reason_from(std::string_view s) {
  for (auto r : {RefusalReason::unknown_product, RefusalReason::overweight, RefusalReason::hold_full, RefusalReason::productservice_unavailable})
    if (to_string(r) == s) return r;
  return std::nullopt;
}
std::string_view to_string(LedCmd c) {
  switch (c) {
    case LedCmd::on: return "on";
    case LedCmd::off: return "off";
    case LedCmd::blink: return "blink";
  }
  return "off";
}
std::string_view to_string(SonarEvent e) {
  switch (e) {
    case SonarEvent::container_trigger: return "container_trigger";
    case SonarEvent::container_absence: return "container_absence";
    case SonarEvent::sonar_error: return "sonar_error";
    case SonarEvent::problem_solved: return "problem_solved";
  }
  return "sonar_error";
}

std::string_view to_string(SonarWatcher w) { return w == SonarWatcher::twin ? "twin" : "system"; }

std::optional<Endpoint> parse_endpoint(std::string_view text) {
  const auto colon = text.rfind(':');
  if (colon == std::string_view::npos || colon == 0) return std::nullopt;
  int port = 0;
  const auto digits = text.substr(colon + 1);
  const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), port);
  if (ec != std::errc() || end != digits.data() + digits.size() || port < 1 || port > 65535) return std::nullopt;
  return Endpoint{std::string(text.substr(0, colon)), port};
}

namespace {

const std::vector<LedCmd> k_leds = {LedCmd::on, LedCmd::off, LedCmd::blink};
const std::vector<SonarEvent> k_sonar = {SonarEvent::container_trigger, SonarEvent::container_absence, SonarEvent::sonar_error,
                                         SonarEvent::problem_solved};

// which placeholders each form may hold, and whether it must
const char* sonar_placeholder(SonarEvent e) {
  switch (e) {
    case SonarEvent::container_trigger:
    case SonarEvent::container_absence: return "D";
    case SonarEvent::sonar_error: return "CAUSE";
    case SonarEvent::problem_solved: return "CAUSE";
  }
  return "D";
}

Term must_parse(const char* text) { return std::get<Term>(parse_term(text)); }

bool lower_atom(const std::string& s) {
  if (s.empty() || !(s[0] >= 'a' && s[0] <= 'z')) return false;
  return std::all_of(s.begin(), s.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; });
}

void variables_of(const Term& t, std::vector<std::string>& out) {
  if (t.kind == Term::Kind::variable) out.push_back(t.text);
  for (const auto& a : t.args) variables_of(a, out);
}

// the input layer's checks (sim::InputChecker) and the profile's own: QAK names, endpoints, templates
struct Checker : sim::InputChecker {
  using InputChecker::InputChecker;

  // a message or actor name on the wire: a lower-case atom
  std::string name(const json& v, const std::string& ptr) const {
    const std::string s = string(v, ptr);
    if (!lower_atom(s))
      fail(ptr, "\"" + s + "\" is not a QAK name; allowed: a lower-case atom (letters, digits, _; first a-z), as in the team's .qak file");
    return s;
  }
  Endpoint endpoint(const json& v, const std::string& ptr) const {
    const std::string s = string(v, ptr);
    auto e = parse_endpoint(s);
    if (!e) fail(ptr, "\"" + s + "\" is not host:port; allowed: a host name or address, ':', a port 1..65535 (e.g. \"localhost:8000\")");
    return *e;
  }
  // a payload template with the given placeholders (required: the first must occur)
  Term payload(const json& v, const std::string& ptr, const std::vector<std::string>& placeholders, bool required) const {
    const std::string s = string(v, ptr);
    auto parsed = parse_term(s);
    if (auto* e = std::get_if<ParseError>(&parsed)) fail(ptr, "\"" + s + "\" is not a term: at column " + std::to_string(e->column) + ": " + e->reason);
    Term t = std::get<Term>(parsed);
    std::vector<std::string> vars;
    variables_of(t, vars);
    const std::string allowed = placeholders.empty() ? std::string("none (write constants as lower-case atoms)") : sim::join(placeholders);
    for (const auto& x : vars)
      if (std::find(placeholders.begin(), placeholders.end(), x) == placeholders.end())
        fail(ptr, "\"" + s + "\" has the variable " + x + ", which is no placeholder of this message; placeholders allowed here: " + allowed +
                      " (a constant is a lower-case atom or a quoted one)");
    for (const auto& ph : placeholders)
      if (std::count(vars.begin(), vars.end(), ph) > 1) fail(ptr, "\"" + s + "\" has the placeholder " + ph + " more than once; allowed: once");
    if (required && !placeholders.empty() && std::find(vars.begin(), vars.end(), placeholders[0]) == vars.end())
      fail(ptr, "\"" + s + "\" has no placeholder " + placeholders[0] + "; it must hold it once, where the team's message has the value");
    return t;
  }
  MsgForm form(const json& v, const std::string& ptr, MsgForm dflt, const std::vector<std::string>& placeholders, bool required) const {
    object(v, ptr, "an object {\"name\", \"payload\"}");
    keys(v, {"name", "payload"}, ptr);
    if (v.contains("name")) dflt.name = name(v["name"], ptr + "/name");
    if (v.contains("payload")) dflt.payload = payload(v["payload"], ptr + "/payload", placeholders, required);
    return dflt;
  }
};

}  // namespace

Profile default_profile() {
  Profile p;
  p.load_request = {"load_product", must_parse("product(PID)")};
  p.accepted = {"loadedProduct", must_parse("slot(SLOT)")};
  p.refused = {"loadRefused", must_parse("refused(REASON)")};
  p.sonar_events[SonarEvent::container_trigger] = {"container_trigger", must_parse("container_trigger(D)")};
  p.sonar_events[SonarEvent::container_absence] = {"container_absence", must_parse("container_absence(D)")};
  p.sonar_events[SonarEvent::sonar_error] = {"sonar_error", must_parse("sonar_error(CAUSE)")};
  p.sonar_events[SonarEvent::problem_solved] = {"problem_solved", must_parse("problem_solved(CAUSE)")};
  p.led[LedCmd::on] = {"led", must_parse("led(on)")};
  p.led[LedCmd::off] = {"led", must_parse("led(off)")};
  p.led[LedCmd::blink] = {"led", must_parse("led(blink)")};
  return p;
}

Profile parse_profile(const json& j, const std::string& file) {
  const Checker c(file);
  Profile p = default_profile();
  c.object(j, "", "a profile object (docs/PROFILES.md)");
  c.keys(j, {"$schema", "name", "description", "cargoservice", "load", "slots", "refusal_reasons", "sonar_events", "sonar_watcher", "led", "contexts", "mqtt"}, "");
  if (j.contains("name")) p.name = c.string(j["name"], "/name");
  if (j.contains("description")) c.string(j["description"], "/description");
  if (j.contains("cargoservice")) {
    const json& cs = j["cargoservice"];
    c.object(cs, "/cargoservice", "an object {\"context\", \"actor\"}");
    c.keys(cs, {"context", "actor"}, "/cargoservice");
    if (cs.contains("context")) p.cargoservice = c.endpoint(cs["context"], "/cargoservice/context");
    if (cs.contains("actor")) p.actor = c.name(cs["actor"], "/cargoservice/actor");
  }
  if (j.contains("load")) {
    const json& l = j["load"];
    c.object(l, "/load", "an object {\"request\", \"accepted\", \"refused\"}");
    c.keys(l, {"request", "accepted", "refused"}, "/load");
    if (l.contains("request")) p.load_request = c.form(l["request"], "/load/request", p.load_request, {"PID"}, true);
    if (l.contains("accepted")) p.accepted = c.form(l["accepted"], "/load/accepted", p.accepted, {"SLOT"}, false);
    if (l.contains("refused")) p.refused = c.form(l["refused"], "/load/refused", p.refused, {"REASON"}, false);
    if (p.accepted.name == p.refused.name)
      c.fail("/load/refused/name", "\"" + p.refused.name + "\" is also the accepting reply's name; allowed: a name of its own (the twin tells the answers apart by name)");
  }
  if (j.contains("slots")) {
    const json& s = j["slots"];
    c.object(s, "/slots", "an object {CANONICAL: \"the team's spelling\"}, e.g. {\"SLOT1\": \"slot1\"}");
    std::set<std::string> spellings;
    for (auto it = s.begin(); it != s.end(); ++it) {
      const std::string ptr = "/slots/" + sim::pointer_token(it.key());
      const std::string w = c.string(it.value(), ptr);
      if (!spellings.insert(w).second) c.fail(ptr, "\"" + w + "\" spells another slot too; allowed: one spelling per slot");
      p.slots.emplace_back(it.key(), w);
    }
  }
  if (j.contains("refusal_reasons")) {
    const json& r = j["refusal_reasons"];
    c.object(r, "/refusal_reasons", "an object {\"the team's reason\": CANONICAL}, e.g. {\"tooheavy\": \"overweight\"}");
    for (auto it = r.begin(); it != r.end(); ++it) {
      const std::string ptr = "/refusal_reasons/" + sim::pointer_token(it.key());
      const std::string v = c.string(it.value(), ptr);
      auto rr = refusal_reason_from(v);
      if (!rr) c.fail(ptr, "\"" + v + "\" is no refusal reason of the scenario format; allowed: unknown_product, overweight, hold_full, productservice_unavailable");
      p.reasons.emplace_back(it.key(), *rr);
    }
  }
  if (j.contains("sonar_events")) {
    const json& s = j["sonar_events"];
    c.object(s, "/sonar_events", "an object with container_trigger, container_absence, sonar_error, problem_solved");
    c.keys(s, {"container_trigger", "container_absence", "sonar_error", "problem_solved"}, "/sonar_events");
    for (auto e : k_sonar) {
      const std::string key(to_string(e));
      if (s.contains(key)) p.sonar_events[e] = c.form(s[key], "/sonar_events/" + key, p.sonar_events[e], {sonar_placeholder(e)}, false);
    }
  }
  if (j.contains("sonar_watcher")) {
    const json& w = j["sonar_watcher"];
    c.object(w, "/sonar_watcher", "an object {\"by\": \"system\" | \"twin\", \"actor\": NAME}");
    c.keys(w, {"by", "actor"}, "/sonar_watcher");
    if (w.contains("by")) {
      const std::string by = c.string(w["by"], "/sonar_watcher/by");
      if (by != "system" && by != "twin")
        c.fail("/sonar_watcher/by", "\"" + by + "\" is not who runs the sonar-watching actor; allowed: \"system\" (the team's own actor) or \"twin\" (the twin stands in for it)");
      p.sonar_watcher = by == "twin" ? SonarWatcher::twin : SonarWatcher::system;
    }
    if (w.contains("actor")) p.sonar_watcher_actor = c.name(w["actor"], "/sonar_watcher/actor");
  }
  if (j.contains("led")) {
    const json& l = j["led"];
    c.object(l, "/led", "an object {\"actor\", \"on\", \"off\", \"blink\"}");
    c.keys(l, {"actor", "on", "off", "blink"}, "/led");
    if (l.contains("actor")) p.led_actor = c.name(l["actor"], "/led/actor");
    for (auto cmd : k_leds) {
      const std::string key(to_string(cmd));
      if (l.contains(key)) p.led[cmd] = c.form(l[key], "/led/" + key, p.led[cmd], {}, false);
    }
    for (auto a : k_leds)
      for (auto b : k_leds)
        if (a < b && p.led[a].name == p.led[b].name && p.led[a].payload == p.led[b].payload)
          c.fail("/led/" + std::string(to_string(b)), "it is the same message as /led/" + std::string(to_string(a)) +
                                                       "; allowed: a name or payload that tells the two apart");
  }
  if (j.contains("contexts")) {
    const auto& cs = j["contexts"];
    if (!cs.is_array()) c.fail("/contexts", "must be an array of \"host:port\" strings, got " + sim::describe_json(cs));
    for (std::size_t i = 0; i < cs.size(); ++i) p.contexts.push_back(c.endpoint(cs[i], "/contexts/" + std::to_string(i)));
  }
  if (j.contains("mqtt")) {
    const json& m = j["mqtt"];
    c.object(m, "/mqtt", "an object {\"broker\": \"host:port\", \"topic\"}");
    c.keys(m, {"broker", "topic"}, "/mqtt");
    if (m.contains("broker")) p.mqtt_broker = c.endpoint(m["broker"], "/mqtt/broker");
    if (m.contains("topic")) {
      p.mqtt_topic = c.string(m["topic"], "/mqtt/topic");
      // a topic one publishes on names one topic: MQTT's wildcards and NUL are for subscriptions
      if (p.mqtt_topic.find_first_of(std::string("+#\0", 3)) != std::string::npos || p.mqtt_topic.size() > 1024)
        c.fail("/mqtt/topic", "\"" + p.mqtt_topic + "\" is not an event topic; allowed: 1..1024 characters without + # or NUL (e.g. \"unibo/qak/events\")");
    }
  }
  return p;
}

Profile parse_profile_text(const std::string& text, const std::string& file) { return parse_profile(sim::parse_json_text(text, file), file); }

Profile load_profile_file(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw ProfileError(path, "", "cannot read the profile: no such file");
  if (!S_ISREG(st.st_mode)) throw ProfileError(path, "", "cannot read the profile: not a regular file");
  if (st.st_size > (1 << 20)) throw ProfileError(path, "", "the profile is larger than 1 MiB; allowed: a small JSON file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ProfileError(path, "", "cannot read the profile: cannot open it");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_profile_text(ss.str(), path);
}

// --- templates ---------------------------------------------------------------------------------

Term word_term(const std::string& w) {
  if (lower_atom(w)) return Term::atom(w);
  if (!w.empty() && (std::isupper(static_cast<unsigned char>(w[0])) || w[0] == '_') &&
      std::all_of(w.begin(), w.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; }))
    return Term::variable(w);
  // a number as written (12, 12.5, -3), as the printer would write it
  auto n = parse_term(w);
  if (auto* t = std::get_if<Term>(&n); t && (t->kind == Term::Kind::integer || t->kind == Term::Kind::real)) return *t;
  return Term::quoted(w);
}

Term fill(const Term& tmpl, const std::map<std::string, Term>& values) {
  if (tmpl.kind == Term::Kind::variable) {
    auto it = values.find(tmpl.text);
    if (it != values.end()) return it->second;
  }
  Term t = tmpl;
  for (auto& a : t.args) a = fill(a, values);
  return t;
}

bool match(const Term& tmpl, const Term& actual, const std::vector<std::string>& placeholders, std::map<std::string, Term>& bound) {
  if (tmpl.kind == Term::Kind::variable && std::find(placeholders.begin(), placeholders.end(), tmpl.text) != placeholders.end()) {
    bound[tmpl.text] = actual;
    return true;
  }
  if (tmpl.kind != actual.kind || tmpl.text != actual.text || tmpl.args.size() != actual.args.size()) return false;
  for (std::size_t i = 0; i < tmpl.args.size(); ++i)
    if (!match(tmpl.args[i], actual.args[i], placeholders, bound)) return false;
  return true;
}

namespace {
// the text a placeholder's value stands for: a name's text, a number's digits, else the printed term
std::string value_text(const Term& t) {
  const std::string n = t.name_text();
  return n.empty() ? print(t) : n;
}
}  // namespace

std::string team_slot(const Profile& p, const std::string& canonical) {
  for (const auto& [c, t] : p.slots)
    if (c == canonical) return t;
  return canonical;
}
std::optional<std::string> canonical_slot(const Profile& p, const std::string& team) {
  for (const auto& [c, t] : p.slots)
    if (t == team) return c;
  // a slot the profile does not rename is spelled canonically
  for (const auto& [c, t] : p.slots)
    if (c == team) return std::nullopt;  // renamed: the canonical spelling is not the team's
  return team;
}
std::string team_reason(const Profile& p, RefusalReason r) {
  for (const auto& [t, c] : p.reasons)
    if (c == r) return t;
  return std::string(to_string(r));
}
std::optional<RefusalReason> canonical_reason(const Profile& p, const std::string& team) {
  for (const auto& [t, c] : p.reasons)
    if (t == team) return c;
  for (const auto& [t, c] : p.reasons)
    if (to_string(c) == team) return std::nullopt;  // renamed: the canonical word is not the team's
  return refusal_reason_from(team);
}

Term load_request_payload(const Profile& p, int pid) { return fill(p.load_request.payload, {{"PID", Term::number(pid)}}); }

std::optional<std::string> pid_of_load_request(const Profile& p, const Term& payload) {
  std::map<std::string, Term> b;
  if (!match(p.load_request.payload, payload, {"PID"}, b) || !b.count("PID")) return std::nullopt;
  return value_text(b["PID"]);
}

Term accepted_payload(const Profile& p, const std::string& canonical) {
  return fill(p.accepted.payload, {{"SLOT", word_term(team_slot(p, canonical))}});
}
Term refused_payload(const Profile& p, RefusalReason r) { return fill(p.refused.payload, {{"REASON", word_term(team_reason(p, r))}}); }

std::variant<LoadAnswer, std::string> load_answer_of(const Profile& p, const std::string& id, const Term& payload) {
  std::map<std::string, Term> b;
  LoadAnswer a;
  if (id == p.accepted.name) {
    if (!match(p.accepted.payload, payload, {"SLOT"}, b))
      return "the payload " + print(payload) + " is not of the form " + print(p.accepted.payload) + " of the profile's " + id;
    a.accepted = true;
    if (b.count("SLOT")) {
      auto s = canonical_slot(p, value_text(b["SLOT"]));
      if (!s) return "the slot " + value_text(b["SLOT"]) + " is not one of the profile's spellings";
      a.slot = *s;
    }
    return a;
  }
  if (id == p.refused.name) {
    if (!match(p.refused.payload, payload, {"REASON"}, b))
      return "the payload " + print(payload) + " is not of the form " + print(p.refused.payload) + " of the profile's " + id;
    if (b.count("REASON")) {
      a.reason = canonical_reason(p, value_text(b["REASON"]));
      if (!a.reason) return "the reason " + value_text(b["REASON"]) + " is not mapped by the profile's refusal_reasons";
    }
    return a;
  }
  return "the reply " + id + " is neither " + p.accepted.name + " nor " + p.refused.name;
}

const MsgForm& led_dispatch(const Profile& p, LedCmd c) { return p.led.at(c); }

std::optional<LedCmd> led_cmd_of(const Profile& p, const std::string& id, const Term& payload) {
  for (auto c : k_leds) {
    const MsgForm& f = p.led.at(c);
    if (f.name == id && f.payload == payload) return c;
  }
  return std::nullopt;
}

std::pair<std::string, Term> sonar_event(const Profile& p, SonarEvent e, const std::string& value) {
  const MsgForm& f = p.sonar_events.at(e);
  return {f.name, fill(f.payload, {{sonar_placeholder(e), word_term(value)}})};
}

std::optional<std::pair<SonarEvent, std::string>> sonar_event_of(const Profile& p, const std::string& id, const Term& payload) {
  for (auto e : k_sonar) {
    const MsgForm& f = p.sonar_events.at(e);
    std::map<std::string, Term> b;
    if (f.name != id || !match(f.payload, payload, {sonar_placeholder(e)}, b)) continue;
    auto it = b.find(sonar_placeholder(e));
    return std::make_pair(e, it == b.end() ? std::string() : value_text(it->second));
  }
  return std::nullopt;
}

}  // namespace cargotwin::wire
