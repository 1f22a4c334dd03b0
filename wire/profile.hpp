#pragma once
// A system profile: how one team's cargo system spells, on the QAK wire, the messages the twin
// exchanges with it (docs/PROFILES.md). The twin's own (canonical) forms are the built-in logic's:
// load_product(PID) -> loadedProduct: slot(SLOT) / loadRefused: refused(REASON), led(on|off|blink),
// container_trigger(D) ...; a profile says what the team writes instead, so that neither the team's
// program nor the twin's code changes.
//
// inputs : a JSON document (scenarios/profiles/default.json is the default profile, every key
//          optional: a missing one keeps the default's value).
// outputs: a Profile; functions that turn canonical messages into the profile's and back.
// errors : parse_profile / load_profile_file throw ProfileError (sim::InputError, the input layer's)
//          naming the file, the JSON pointer, what is wrong and what is allowed.
// templates: a payload template is a wire term (wire/qak.hpp) in which an upper-case variable named
//          as a placeholder (PID, SLOT, REASON, D, CAUSE) stands for the value; any other variable
//          is refused (an upper-case word in a template is a placeholder, never a value: write a
//          constant as a lower-case atom or a quoted one).
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "sim/input.hpp"
#include "wire/qak.hpp"

namespace cargotwin::wire {

// a profile's mistakes are reported by the input layer, as a scenario's or a layout's are
using ProfileError = sim::InputError;

// the refusal reasons of the scenario format (docs/SCENARIOS.md)
enum class RefusalReason { unknown_product, overweight, hold_full, productservice_unavailable };
std::string_view to_string(RefusalReason r);
std::optional<RefusalReason> refusal_reason_from(std::string_view s);

enum class LedCmd { on, off, blink };
std::string_view to_string(LedCmd c);

// the events of the sonar-watching actor (hold/sonar.hpp): D the distance, CAUSE the fault's cause
enum class SonarEvent { container_trigger, container_absence, sonar_error, problem_solved };
std::string_view to_string(SonarEvent e);

// who runs the sonar-watching actor: the team's system (the default: its events stay inside it), or
// the twin standing in for it (a team that has its cargoservice but not yet its sonar actor): the
// twin then turns the sonar's readings into the sonar events by the built-in rules (hold/sonar.hpp)
// and sends them, in the profile's names, to the system's context or its MQTT event topic
enum class SonarWatcher { system, twin };
std::string_view to_string(SonarWatcher w);

struct Endpoint {
  std::string host;
  int port = 0;
  bool operator==(const Endpoint&) const = default;
};
// "host:port" -> Endpoint; nullopt unless host is non-empty and port an integer 1..65535
std::optional<Endpoint> parse_endpoint(std::string_view text);

// one message's name and payload template
struct MsgForm {
  std::string name;
  Term payload;
};

struct Profile {
  std::string name = "default";
  Endpoint cargoservice{"localhost", 8000};  // the system's context
  std::string actor = "cargoservice";        // the actor that takes load requests
  MsgForm load_request;                      // placeholder PID (required)
  MsgForm accepted;                          // placeholder SLOT (optional)
  MsgForm refused;                           // placeholder REASON (optional)
  std::vector<std::pair<std::string, std::string>> slots;        // canonical -> the team's spelling
  std::vector<std::pair<std::string, RefusalReason>> reasons;    // the team's word -> canonical
  std::map<SonarEvent, MsgForm> sonar_events;                    // placeholders D / CAUSE (optional)
  SonarWatcher sonar_watcher = SonarWatcher::system;             // who emits them
  std::string sonar_watcher_actor = "sonarwatcher";              // their sender when the twin does
  std::string led_actor = "led";
  std::map<LedCmd, MsgForm> led;                                 // no placeholder
  std::vector<Endpoint> contexts;            // other contexts the system declares (the twin accepts TCP there)
  // the .qak's `mqttBroker "HOST" : PORT eventTopic "T"`: events over that broker instead of TCP
  std::optional<Endpoint> mqtt_broker;       // none: events over TCP (unless --mqtt)
  std::string mqtt_topic = "unibo/qak/events";
};

Profile default_profile();
// j: the profile document; file names it in errors
Profile parse_profile(const nlohmann::json& j, const std::string& file);
// read, parse (a JSON syntax error, a key repeated in one object or nesting deeper than the input
// layer allows is a ProfileError) and validate
Profile load_profile_file(const std::string& path);
Profile parse_profile_text(const std::string& text, const std::string& file);

// --- canonical <-> the profile's ----------------------------------------------------------------
std::string team_slot(const Profile& p, const std::string& canonical);           // unmapped: as is
std::optional<std::string> canonical_slot(const Profile& p, const std::string& team);  // nullopt: not a slot of the profile
std::string team_reason(const Profile& p, RefusalReason r);                     // the first word mapped onto r, else r's name
std::optional<RefusalReason> canonical_reason(const Profile& p, const std::string& team);

// the load request: the payload for pid; and back (nullopt when the payload does not have the
// template's form; pid_text: what stood at PID, printed, e.g. "17" or "abc")
Term load_request_payload(const Profile& p, int pid);
std::optional<std::string> pid_of_load_request(const Profile& p, const Term& payload);

// the answers to a load request
Term accepted_payload(const Profile& p, const std::string& canonical_slot);
Term refused_payload(const Profile& p, RefusalReason r);
struct LoadAnswer {
  bool accepted = false;
  std::string slot;                     // accepted: canonical ("" when the template has no SLOT)
  std::optional<RefusalReason> reason;  // refused: nullopt when the template has no REASON
};
// a reply's id and payload -> the answer; or the reason why it is none (another reply, a payload
// not of the template's form, a slot / reason the profile does not map)
std::variant<LoadAnswer, std::string> load_answer_of(const Profile& p, const std::string& id, const Term& payload);

// the LED: the dispatch's name and payload; and back
const MsgForm& led_dispatch(const Profile& p, LedCmd c);
std::optional<LedCmd> led_cmd_of(const Profile& p, const std::string& id, const Term& payload);

// the sonar watcher's events: the team's name and payload (value: D printed, or CAUSE); and back
std::pair<std::string, Term> sonar_event(const Profile& p, SonarEvent e, const std::string& value);
std::optional<std::pair<SonarEvent, std::string>> sonar_event_of(const Profile& p, const std::string& id, const Term& payload);

// a template filled in: each placeholder variable replaced by its value (a term)
Term fill(const Term& tmpl, const std::map<std::string, Term>& values);
// the template matched against a term: true and the placeholders' values, or false
bool match(const Term& tmpl, const Term& actual, const std::vector<std::string>& placeholders, std::map<std::string, Term>& bound);
// a word as the term the QAK library would write for it: an atom when lower-case, a variable when
// upper-case (SLOT1: the built-in logic writes slot(SLOT1)), a number when digits, else quoted
Term word_term(const std::string& w);

}  // namespace cargotwin::wire
