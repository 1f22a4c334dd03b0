// wire/profile.hpp: parsing, every validation error (pointer and message), both directions of
// every mapping, and the two profile files of the repository.
#include <catch2/catch.hpp>

#include <string>

#include "wire/profile.hpp"

using namespace cargotwin::wire;

namespace {

Term t(const char* s) { return std::get<Term>(parse_term(s)); }

// the error a profile text gives: "pointer|problem"
std::string error_of(const std::string& text) {
  try {
    parse_profile_text(text, "p.json");
  } catch (const ProfileError& e) {
    CHECK(e.file == "p.json");
    return e.pointer + "|" + e.problem;
  }
  return "no error";
}

const std::string k_dir = CARGOTWIN_SOURCE_DIR "/scenarios/profiles/";

}  // namespace

TEST_CASE("the default profile is the built-in logic's names, and the file says the same") {
  const Profile d = default_profile();
  CHECK(d.actor == "cargoservice");
  CHECK(d.cargoservice == Endpoint{"localhost", 8000});
  CHECK(print(load_request_payload(d, 17)) == "product(17)");
  CHECK(d.load_request.name == "load_product");
  CHECK(print(accepted_payload(d, "SLOT1")) == "slot(SLOT1)");
  CHECK(print(refused_payload(d, RefusalReason::hold_full)) == "refused(hold_full)");
  CHECK(print(led_dispatch(d, LedCmd::on).payload) == "led(on)");
  const Profile f = load_profile_file(k_dir + "default.json");
  CHECK(f.actor == d.actor);
  CHECK(f.load_request.name == d.load_request.name);
  CHECK(f.load_request.payload == d.load_request.payload);
  CHECK(f.accepted.payload == d.accepted.payload);
  CHECK(f.refused.payload == d.refused.payload);
  for (auto c : {LedCmd::on, LedCmd::off, LedCmd::blink}) CHECK(led_dispatch(f, c).payload == led_dispatch(d, c).payload);
  for (auto r : {RefusalReason::unknown_product, RefusalReason::overweight, RefusalReason::hold_full, RefusalReason::productservice_unavailable})
    CHECK(team_reason(f, r) == std::string(to_string(r)));
}

TEST_CASE("the renamed profile: every name both ways") {
  const Profile p = load_profile_file(k_dir + "renamed.json");
  CHECK(p.name == "renamed");
  CHECK(p.actor == "holdmanager");
  CHECK(p.contexts == std::vector<Endpoint>{{"localhost", 8129}});
  // the load request
  CHECK(p.load_request.name == "loadreq");
  CHECK(print(load_request_payload(p, 42)) == "loadreq(42)");
  CHECK(pid_of_load_request(p, t("loadreq(42)")) == "42");
  CHECK(pid_of_load_request(p, t("loadreq(abc)")) == "abc");  // the cargo logic refuses it, not the profile
  CHECK_FALSE(pid_of_load_request(p, t("product(42)")));
  CHECK_FALSE(pid_of_load_request(p, t("loadreq(42,1)")));
  // the answers
  CHECK(print(accepted_payload(p, "SLOT3")) == "accepted(slot3)");
  CHECK(print(refused_payload(p, RefusalReason::overweight)) == "refused(tooheavy)");
  CHECK(print(refused_payload(p, RefusalReason::hold_full)) == "refused(full)");
  auto a = load_answer_of(p, "accepted", t("accepted(slot3)"));
  REQUIRE(std::holds_alternative<LoadAnswer>(a));
  CHECK(std::get<LoadAnswer>(a).accepted);
  CHECK(std::get<LoadAnswer>(a).slot == "SLOT3");
  a = load_answer_of(p, "refused", t("refused(tooheavy)"));
  REQUIRE(std::holds_alternative<LoadAnswer>(a));
  CHECK_FALSE(std::get<LoadAnswer>(a).accepted);
  CHECK(std::get<LoadAnswer>(a).reason == RefusalReason::overweight);
  a = load_answer_of(p, "refused", t("refused(noproduct)"));
  CHECK(std::get<LoadAnswer>(a).reason == RefusalReason::unknown_product);
  // what is not an answer of this profile, and why
  CHECK(std::get<std::string>(load_answer_of(p, "loadedProduct", t("slot(SLOT1)"))) == "the reply loadedProduct is neither accepted nor refused");
  CHECK(std::get<std::string>(load_answer_of(p, "accepted", t("slot(slot1)"))).find("not of the form accepted(SLOT)") != std::string::npos);
  CHECK(std::get<std::string>(load_answer_of(p, "accepted", t("accepted(SLOT1)"))) == "the slot SLOT1 is not one of the profile's spellings");
  CHECK(std::get<std::string>(load_answer_of(p, "refused", t("refused(overweight)"))) ==
        "the reason overweight is not mapped by the profile's refusal_reasons");
  // slots and reasons
  CHECK(team_slot(p, "SLOT2") == "slot2");
  CHECK(canonical_slot(p, "slot2") == "SLOT2");
  CHECK(team_slot(p, "SLOT9") == "SLOT9");  // not renamed: as is
  CHECK(canonical_slot(p, "SLOT9") == "SLOT9");
  CHECK_FALSE(canonical_slot(p, "SLOT2"));
  CHECK(canonical_reason(p, "full") == RefusalReason::hold_full);
  CHECK_FALSE(canonical_reason(p, "hold_full"));
  // the LED
  CHECK(p.led_actor == "warninglight");
  CHECK(led_dispatch(p, LedCmd::on).name == "lighton");
  CHECK(print(led_dispatch(p, LedCmd::blink).payload) == "light(2)");
  CHECK(led_cmd_of(p, "lightoff", t("light(0)")) == LedCmd::off);
  CHECK_FALSE(led_cmd_of(p, "lightoff", t("light(1)")));
  CHECK_FALSE(led_cmd_of(p, "led", t("led(on)")));
  // the sonar watcher's events
  auto [name, payload] = sonar_event(p, SonarEvent::container_trigger, "12.5");
  CHECK(name == "cargo_here");
  CHECK(print(payload) == "here(12.5)");
  auto back = sonar_event_of(p, "cargo_here", t("here(12.5)"));
  REQUIRE(back);
  CHECK(back->first == SonarEvent::container_trigger);
  CHECK(back->second == "12.5");
  std::tie(name, payload) = sonar_event(p, SonarEvent::sonar_error, "out_of_range");
  CHECK(name == "sonar_fault");
  CHECK(print(payload) == "fault(out_of_range)");
  CHECK(sonar_event_of(p, "sonar_fault", t("fault(silent)"))->second == "silent");
  CHECK_FALSE(sonar_event_of(p, "sonar_error", t("sonar_error(silent)")));
}

TEST_CASE("a partial profile keeps the default's values for what it does not say") {
  const Profile p = parse_profile_text(R"J({"load": {"refused": {"name": "nope"}}, "refusal_reasons": {"toomuch": "overweight"}})J", "p.json");
  CHECK(p.load_request.name == "load_product");
  CHECK(p.refused.name == "nope");
  CHECK(print(p.refused.payload) == "refused(REASON)");
  CHECK(print(refused_payload(p, RefusalReason::overweight)) == "refused(toomuch)");
  CHECK(print(refused_payload(p, RefusalReason::hold_full)) == "refused(hold_full)");
  CHECK(p.actor == "cargoservice");
  // no broker unless the profile names one; the course's topic by default
  CHECK_FALSE(p.mqtt_broker);
  CHECK(p.mqtt_topic == "unibo/qak/events");
  const Profile m = parse_profile_text(R"J({"mqtt": {"broker": "broker.local:1884", "topic": "team7/events"}})J", "p.json");
  REQUIRE(m.mqtt_broker);
  CHECK(*m.mqtt_broker == Endpoint{"broker.local", 1884});
  CHECK(m.mqtt_topic == "team7/events");
}

TEST_CASE("a template without its optional placeholder") {
  const Profile p = parse_profile_text(R"J({"load": {"accepted": {"name": "ok", "payload": "ok(done)"}, "refused": {"name": "ko", "payload": "ko"}}})J", "p.json");
  auto a = load_answer_of(p, "ok", t("ok(done)"));
  REQUIRE(std::holds_alternative<LoadAnswer>(a));
  CHECK(std::get<LoadAnswer>(a).slot.empty());
  a = load_answer_of(p, "ko", t("ko"));
  REQUIRE(std::holds_alternative<LoadAnswer>(a));
  CHECK_FALSE(std::get<LoadAnswer>(a).reason);
}

TEST_CASE("every validation error names the pointer, what is wrong and what is allowed") {
  struct Case {
    const char* text;
    const char* expected;
  };
  const Case cases[] = {
      {"[]", "|must be a profile object (docs/PROFILES.md), got []"},
      {R"J({"nmae": "x"})J", "/nmae|unknown key \"nmae\" (did you mean \"name\"?); allowed: $schema, name, description, cargoservice, load, slots, refusal_reasons, sonar_events, sonar_watcher, led, contexts, mqtt"},
      {R"J({"name": ""})J", "/name|must be a non-empty string, got \"\""},
      {R"J({"cargoservice": 3})J", "/cargoservice|must be an object {\"context\", \"actor\"}, got 3"},
      {R"J({"cargoservice": {"host": "x"}})J", "/cargoservice/host|unknown key \"host\"; allowed: context, actor"},
      {R"J({"cargoservice": {"context": "localhost"}})J",
       "/cargoservice/context|\"localhost\" is not host:port; allowed: a host name or address, ':', a port 1..65535 (e.g. \"localhost:8000\")"},
      {R"J({"cargoservice": {"context": "h:70000"}})J",
       "/cargoservice/context|\"h:70000\" is not host:port; allowed: a host name or address, ':', a port 1..65535 (e.g. \"localhost:8000\")"},
      {R"J({"cargoservice": {"actor": "CargoService"}})J",
       "/cargoservice/actor|\"CargoService\" is not a QAK name; allowed: a lower-case atom (letters, digits, _; first a-z), as in the team's .qak file"},
      {R"J({"load": {"request": {"name": "load-it"}}})J",
       "/load/request/name|\"load-it\" is not a QAK name; allowed: a lower-case atom (letters, digits, _; first a-z), as in the team's .qak file"},
      {R"J({"load": {"request": {"payload": "loadreq(ID)"}}})J",
       "/load/request/payload|\"loadreq(ID)\" has the variable ID, which is no placeholder of this message; placeholders allowed here: PID (a constant is a lower-case atom or a quoted one)"},
      {R"J({"load": {"request": {"payload": "loadreq(x)"}}})J",
       "/load/request/payload|\"loadreq(x)\" has no placeholder PID; it must hold it once, where the team's message has the value"},
      {R"J({"load": {"request": {"payload": "req(PID,PID)"}}})J", "/load/request/payload|\"req(PID,PID)\" has the placeholder PID more than once; allowed: once"},
      {R"J({"load": {"request": {"payload": "loadreq(PID"}}})J", "/load/request/payload|\"loadreq(PID\" is not a term: at column 12: "},
      {R"J({"load": {"request": {"tipe": "request"}}})J", "/load/request/tipe|unknown key \"tipe\"; allowed: name, payload"},
      {R"J({"load": {"accepted": {"payload": "ok(SLOT,PID)"}}})J",
       "/load/accepted/payload|\"ok(SLOT,PID)\" has the variable PID, which is no placeholder of this message; placeholders allowed here: SLOT (a constant is a lower-case atom or a quoted one)"},
      {R"J({"load": {"accepted": {"name": "answer"}, "refused": {"name": "answer"}}})J",
       "/load/refused/name|\"answer\" is also the accepting reply's name; allowed: a name of its own (the twin tells the answers apart by name)"},
      {R"J({"load": {"answer": {}}})J", "/load/answer|unknown key \"answer\"; allowed: request, accepted, refused"},
      {R"J({"slots": ["slot1"]})J", "/slots|must be an object {CANONICAL: \"the team's spelling\"}, e.g. {\"SLOT1\": \"slot1\"}, got [\"slot1\"]"},
      {R"J({"slots": {"SLOT1": 1}})J", "/slots/SLOT1|must be a non-empty string, got 1"},
      {R"J({"slots": {"SLOT1": "a", "SLOT2": "a"}})J", "/slots/SLOT2|\"a\" spells another slot too; allowed: one spelling per slot"},
      {R"J({"refusal_reasons": {"tooheavy": "heavy"}})J",
       "/refusal_reasons/tooheavy|\"heavy\" is no refusal reason of the scenario format; allowed: unknown_product, overweight, hold_full, productservice_unavailable"},
      {R"J({"sonar_events": {"trigger": {}}})J", "/sonar_events/trigger|unknown key \"trigger\"; allowed: container_trigger, container_absence, sonar_error, problem_solved"},
      {R"J({"sonar_events": {"container_trigger": {"payload": "here(X)"}}})J",
       "/sonar_events/container_trigger/payload|\"here(X)\" has the variable X, which is no placeholder of this message; placeholders allowed here: D (a constant is a lower-case atom or a quoted one)"},
      {R"J({"led": {"on": {"payload": "led(ON)"}}})J",
       "/led/on/payload|\"led(ON)\" has the variable ON, which is no placeholder of this message; placeholders allowed here: none (write constants as lower-case atoms) (a constant is a lower-case atom or a quoted one)"},
      {R"J({"led": {"off": {"payload": "led(on)"}}})J", "/led/off|it is the same message as /led/on; allowed: a name or payload that tells the two apart"},
      {R"J({"led": {"colour": "red"}})J", "/led/colour|unknown key \"colour\"; allowed: actor, on, off, blink"},
      {R"J({"contexts": "localhost:8128"})J", "/contexts|must be an array of \"host:port\" strings, got \"localhost:8128\""},
      {R"J({"contexts": ["localhost:8128", "nowhere"]})J",
       "/contexts/1|\"nowhere\" is not host:port; allowed: a host name or address, ':', a port 1..65535 (e.g. \"localhost:8000\")"},
      {R"J({"mqtt": "localhost:1883"})J", "/mqtt|must be an object {\"broker\": \"host:port\", \"topic\"}, got \"localhost:1883\""},
      {R"J({"mqtt": {"host": "localhost"}})J", "/mqtt/host|unknown key \"host\"; allowed: broker, topic"},
      {R"J({"mqtt": {"broker": "localhost"}})J",
       "/mqtt/broker|\"localhost\" is not host:port; allowed: a host name or address, ':', a port 1..65535 (e.g. \"localhost:8000\")"},
      {R"J({"mqtt": {"topic": "unibo/+/events"}})J",
       "/mqtt/topic|\"unibo/+/events\" is not an event topic; allowed: 1..1024 characters without + # or NUL (e.g. \"unibo/qak/events\")"},
      {R"J({"name": "a", "name": "b"})J", "/name|key \"name\" appears twice in the same object; allowed: each key once"},
  };
  for (const auto& c : cases) {
    INFO(c.text);
    const std::string got = error_of(c.text);
    const std::string want = c.expected;
    if (want.back() == ' ') CHECK(got.rfind(want, 0) == 0);  // the parser's own reason follows
    else CHECK(got == want);
  }
  // not JSON at all: where the text stops being JSON
  CHECK(error_of("{\"name\": ").rfind("|invalid JSON at line 1, column ", 0) == 0);
  // a key of a mapping that has a '/' in it is one token of the pointer
  CHECK(error_of(R"J({"slots": {"a/b": 2}})J") == "/slots/a~1b|must be a non-empty string, got 2");
}

TEST_CASE("sonar_watcher: who runs the sonar-watching actor") {
  CHECK(default_profile().sonar_watcher == SonarWatcher::system);
  CHECK(default_profile().sonar_watcher_actor == "sonarwatcher");
  CHECK(load_profile_file(k_dir + "default.json").sonar_watcher == SonarWatcher::system);
  const Profile p = parse_profile_text(R"({"sonar_watcher": {"by": "twin", "actor": "sonarguard"}})", "p.json");
  CHECK(p.sonar_watcher == SonarWatcher::twin);
  CHECK(p.sonar_watcher_actor == "sonarguard");
  CHECK(to_string(p.sonar_watcher) == "twin");
  CHECK(error_of(R"({"sonar_watcher": {"by": "me"}})") ==
        "/sonar_watcher/by|\"me\" is not who runs the sonar-watching actor; allowed: \"system\" (the team's own actor) or \"twin\" (the twin stands in for it)");
  CHECK(error_of(R"({"sonar_watcher": {"by": "twin", "name": "x"}})").rfind("/sonar_watcher/name|unknown key \"name\"", 0) == 0);
  CHECK(error_of(R"({"sonar_watcher": {"actor": "SonarGuard"}})").rfind("/sonar_watcher/actor|\"SonarGuard\" is not a QAK name", 0) == 0);
  CHECK(error_of(R"({"sonar_watcher": "twin"})").rfind("/sonar_watcher|", 0) == 0);
  // the events it sends, in the renamed profile's names, and back
  const Profile r = load_profile_file(k_dir + "renamed.json");
  const auto [name, content] = sonar_event(r, SonarEvent::sonar_error, "out_of_range");
  CHECK(name == "sonar_fault");
  CHECK(print(content) == "fault(out_of_range)");
  const auto [n2, c2] = sonar_event(r, SonarEvent::container_trigger, "7.5");
  CHECK(print(c2) == "here(7.5)");
  const auto back = sonar_event_of(r, "cargo_here", c2);
  REQUIRE(back);
  CHECK(back->first == SonarEvent::container_trigger);
  CHECK(back->second == "7.5");
}

TEST_CASE("a profile file that is missing or not a regular file") {
  CHECK_THROWS_WITH(load_profile_file("/nonexistent/p.json"), "/nonexistent/p.json: /: cannot read the profile: no such file");
  CHECK_THROWS_WITH(load_profile_file(k_dir), k_dir + ": /: cannot read the profile: not a regular file");
}

TEST_CASE("templates: fill and match") {
  std::map<std::string, Term> b;
  CHECK(match(t("a(X,b(Y))"), t("a(1,b(c(2)))"), {"X", "Y"}, b));
  CHECK(print(b["X"]) == "1");
  CHECK(print(b["Y"]) == "c(2)");
  CHECK_FALSE(match(t("a(X,b)"), t("a(1,c)"), {"X"}, b));
  CHECK(print(fill(t("a(X,b(Y))"), {{"X", t("q")}, {"Y", t("'it\\'s'")}})) == print(t("a(q,b('it\\'s'))")));
  CHECK(print(word_term("slot1")) == "slot1");
  CHECK(word_term("SLOT1").kind == Term::Kind::variable);
  CHECK(word_term("12").kind == Term::Kind::integer);
  CHECK(word_term("Slot one").kind == Term::Kind::quoted);
  CHECK(parse_endpoint("127.0.0.1:8020") == Endpoint{"127.0.0.1", 8020});
  CHECK_FALSE(parse_endpoint(":8020"));
  CHECK_FALSE(parse_endpoint("h:0"));
  CHECK_FALSE(parse_endpoint("h:80x"));
}
