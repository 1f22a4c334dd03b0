#pragma once
// A scenario (docs/SCENARIOS.md, "Top-level keys") parsed into plain *Def structs with defaults, the way
// MuJoCo keeps a read-only model apart from the state that changes while it runs.
//
// inputs : a JSON document, or the path of a scenario file. Paths inside it (a layout file, a
//          products file) are relative to the scenario file's folder (to the working directory
//          for a document that has no file).
// outputs: a ScenarioDef, validated as a whole: every id an expectation names exists, every cell
//          is inside the grid, every slot name is in the layout. Read-only afterwards.
// units  : SI (s, m, kg, N·s); dfree_cm and sigma_cm are centimetres, as in the requirement.
// fails  : every mistake in the input throws hold::InputError(file, JSON pointer, "what is wrong;
//          allowed: ..."), e.g. `/timeline/3/at: must be a number >= 0, got "soon"`. Unknown keys
//          are errors with a "did you mean" hint, so a typo never silently turns a check off.
#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "hold/layout.hpp"
#include "hold/sonar_device.hpp"
#include "scenarios/run_record.hpp"

namespace cargotwin::scenarios {

using robot::GridCell;
using hold::InputError;
using hold::SonarFault;

// documented parameters a scenario's "config" may override
struct ConfigDef {
  double max_load_kg = 500;      // MaxLoad of the hold, kg, (0, 1e6]
  double dfree_cm = 30;          // DFREE of the sonar rules, cm, (0, 500]
  double sonar_hz = 20;          // sonar reading rate, Hz, [1, 1000], <= physics_hz
  double physics_hz = 240;       // fixed physics step rate, Hz, [60, 10000]
  double trace_hz = 20;          // trace.csv row rate, Hz, (0, 1000], <= physics_hz
  double floor_friction = 0.8;   // tyre/floor friction coefficient, (0, 5]
  double controller_hz = 50;     // controller (actor) step rate, Hz, [1, 1000], <= physics_hz
  double product_timeout_s = 5;  // how long cargoservice waits for productservice, s, (0, 600]
};

// one overridable parameter, for documentation, the schema test and `cargotwin validate`
struct ConfigParam {
  const char* key;
  double ConfigDef::*member;
  double min;
  bool min_exclusive;  // true: the value must be > min; false: >= min
  double max;          // inclusive
  const char* doc;
};
const std::vector<ConfigParam>& config_params();

// a product of productservice's catalog (docs/SYSTEM.md, "The parts")
struct ProductDef {
  int pid = 0;         // productId, > 0
  std::string name;
  double weight = 0;   // kg, > 0
  bool operator==(const ProductDef&) const = default;
};
nlohmann::json to_json(const ProductDef& p);  // {"productId", "name", "weight"}

enum class ActionKind {
  request_load, deliver_container, remove_container, sonar_fault, block_cell, wheel_slip, motor_fault,
  push_robot, create_product, delete_product, productservice_outage
};
const char* to_string(ActionKind k);
const std::vector<std::string>& action_kinds();  // every `do`, in the table's order

enum class Wheel { left, right, both };
const char* to_string(Wheel w);

// one timeline action. Exactly one trigger: at_s, or on (+ nth, delay_s).
struct ActionDef {
  std::size_t index = 0;  // position in /timeline
  std::string id;         // "" when the action has none
  ActionKind kind = ActionKind::request_load;
  // trigger
  std::optional<double> at_s;  // fires at this simulated time, s
  std::string on;              // or: fires delay_s after the nth logged message with this id
  int nth = 1;
  double delay_s = 0;
  // parameters: only those of `kind` are set, the others keep their defaults
  std::optional<int> pid;             // request_load, delete_product; deliver_container (optional)
  SonarFault mode = SonarFault::out_of_range;  // sonar_fault (never none)
  double sigma_cm = 0;                // sonar_fault with mode noise: standard deviation, cm
  std::optional<double> duration_s;   // how long the fault lasts, s; block_cell: absent = for good
  GridCell cell;                          // block_cell
  Wheel wheel = Wheel::both;          // wheel_slip, motor_fault
  double friction = 0;                // wheel_slip: the tyre's friction coefficient meanwhile
  double torque_scale = 1;            // motor_fault: fraction of the torque delivered (0 = stalled)
  std::array<double, 2> impulse{0, 0};  // push_robot: N·s, hold frame (x right, y down)
  ProductDef product;                 // create_product
  std::string note;                   // free text
  nlohmann::json raw;                 // the action as written
  bool by_message() const { return !on.empty(); }
};

enum class ExpectKind { request, message, robot_halts, final_state };

struct RequestExpect {
  std::string request;                // id of a request_load action
  Outcome outcome = Outcome::loaded;  // loaded | rejected | failed | pending (run_record.hpp)
  std::optional<std::string> reason;
  std::optional<std::string> slot;
  std::optional<double> by_s;         // t_done (loaded, failed) or t_decided (rejected) <= by_s
};

struct MessageExpect {
  std::string message;                // message id
  std::optional<std::string> payload; // exact text inside the outer parentheses
  std::optional<int> count, min_count, max_count;  // none given: at least once
  std::optional<std::array<double, 2>> between_s;  // window [A, B], s, inclusive
  std::string after;                  // timeline action id: only messages at or after it fired
  std::optional<double> within_s;     // with after: no later than D s after it fired
};

// a point of the timeline a robot_halts window opens or closes at: a timeline action's start (the
// time it fired) or its end (fired + duration_s), plus offset_s. With an external system the
// system's own messages never cross the wire (docs/SCENARIOS.md), the timeline's actions always do
struct ActionMark {
  std::string action;       // timeline action id ("" : no mark)
  bool end = false;         // its end instead of its start
  double duration_s = 0;    // the action's duration_s (copied when end: the check needs no scenario)
  double offset_s = 0;      // >= 0, s after the start or end
  bool empty() const { return action.empty(); }
  double time(double fired) const { return fired + (end ? duration_s : 0.0) + offset_s; }
};

struct HaltExpect {
  std::string after;   // message id M ("" when after_action is given)
  ActionMark after_action;  // or: once, at this mark
  double within_s = 0; // the robot's speed is below 0.01 m/s within this many seconds of each M
  std::string until;   // and stays below until the next M2 ("" : until the end of the run)
  ActionMark until_action;  // or: until this mark
};

struct FinalExpect {
  std::map<std::string, std::optional<int>> slots;  // slot name -> PID, or nullopt for empty
  std::optional<double> load_kg;                    // ±0.001
  std::optional<bool> led;                          // true = on
  std::optional<GridCell> robot_cell;
  // where the containers are at the end (ground truth): the one standing in the IOPort and the one
  // on the robot's deck, each a PID or nullopt for none; the outer optional is "not checked"
  std::optional<std::optional<int>> ioport;
  std::optional<std::optional<int>> carrying;
};

struct ExpectDef {
  std::size_t index = 0;  // position in /expect
  ExpectKind kind = ExpectKind::message;
  RequestExpect request;  // the member of `kind` is set; the others keep their defaults
  MessageExpect message;
  HaltExpect halts;
  FinalExpect final;
  std::string note;       // free text
  nlohmann::json raw;     // the expectation as written
};

// the allowed values, in the contract's words
inline constexpr double halt_speed_mps = 0.01;     // "the robot is halted" below this chassis speed
inline constexpr double load_tolerance_kg = 0.001; // final load_kg comparison

struct ScenarioDef {
  std::string file;            // the scenario's path ("" or "<...>" when not from a file)
  std::string name;            // names the output folder
  std::string description;
  std::uint64_t seed = 1;
  double duration_s = 0;       // > 0
  bool stop_when_idle = true;
  std::string layout_source;   // a built-in name, the layout file's path, or "inline"
  hold::LayoutDef layout;
  ConfigDef config;
  std::vector<ProductDef> products;  // productservice's initial catalog, in file order
  std::string products_file;         // the file they came from ("" when inline)
  std::vector<ActionDef> timeline;   // in file order
  std::vector<ExpectDef> expect;     // in file order
  std::string source_text;     // the file's bytes (or the document, dumped): for the manifest hash
  nlohmann::json raw;          // the whole document

  const ActionDef* action(const std::string& id) const;  // nullptr if no action has that id
};

// parse and validate a scenario document; `file` names it in errors and anchors relative paths
ScenarioDef parse_scenario(const nlohmann::json& j, const std::string& file);
// parse and validate one timeline action against a parsed scenario (its layout, duration_s and
// action ids); errors name `file` and JSON pointers below `pointer` ("" = the document's root).
// Used by `cargotwin serve` for the actions a page injects, so they obey the timeline's rules.
ActionDef parse_action(const nlohmann::json& a, const ScenarioDef& sc, const std::string& file, const std::string& pointer);
// read, parse and validate a scenario file (a JSON syntax error is an InputError with line/column)
ScenarioDef load_scenario_file(const std::string& path);
// the built-in default scenario: a normal working day of the hold
ScenarioDef default_scenario();
const char* default_scenario_json();  // its text (scenarios/default_day.cpp)

// products of a products file: a JSON array of products, or JSON lines of the MongoDB export
// (`{"productId": N, "jsonRep": "<product JSON>"}` per line, `_id` and `{"$numberInt": "17"}` allowed)
std::vector<ProductDef> load_products_file(const std::string& path);
// the same, from the file's text; `file` names it in errors
std::vector<ProductDef> parse_products_text(const std::string& text, const std::string& file);

// message ids that `on`, `message`, `robot_halts.after/until` may name: every id the actors log
// (docs/SYSTEM.md, "The parts", and docs/MESSAGES.md). A new message id of an actor must be added here too.
const std::vector<std::string>& known_message_ids();
// the physical events of the hold an `on` trigger may name besides a message id (container_stored:
// a container came to rest in a slot's bay, whoever put it there); seen in the world, never logged
const std::vector<std::string>& world_event_ids();

// the keys the parser accepts, by place: "scenario", "config", "product", "products_file",
// "action/<do>", "expect/<form>" (form: request, message, robot_halts, final), "robot_halts", "final"
const std::map<std::string, std::vector<std::string>>& accepted_keys();

}  // namespace cargotwin::scenarios
