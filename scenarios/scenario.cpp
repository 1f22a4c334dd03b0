#include "scenarios/scenario.hpp"

#include <algorithm>
#include <cctype>
#include <climits>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>
#include <sstream>

#include "qakenv/qak_env.hpp"
#include "wire/profile.hpp"

namespace cargotwin::scenarios {

using nlohmann::json;
using sim::cell_text;
using sim::describe_json;
using sim::did_you_mean;
using sim::join;
using sim::num_text;
using sim::one_of_message;
using sim::pointer_token;
namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// names and tables

const char* to_string(ActionKind k) {
  switch (k) {
    case ActionKind::request_load: return "request_load";
    case ActionKind::deliver_container: return "deliver_container";
    case ActionKind::remove_container: return "remove_container";
    case ActionKind::sonar_fault: return "sonar_fault";
    case ActionKind::block_cell: return "block_cell";
    case ActionKind::wheel_slip: return "wheel_slip";
    case ActionKind::motor_fault: return "motor_fault";
    case ActionKind::push_robot: return "push_robot";
    case ActionKind::create_product: return "create_product";
    case ActionKind::delete_product: return "delete_product";
    case ActionKind::productservice_outage: return "productservice_outage";
  }
  return "request_load";
}

const char* to_string(Wheel w) {
  switch (w) {
    case Wheel::left: return "left";
    case Wheel::right: return "right";
    case Wheel::both: return "both";
  }
  return "both";
}

namespace {

// every `do` with the parameters it takes (besides the common keys below)
struct ActionSpec {
  ActionKind kind;
  std::vector<std::string> params;
};
const std::vector<ActionSpec>& action_specs() {
  static const std::vector<ActionSpec> specs = {
      {ActionKind::request_load, {"pid"}},
      {ActionKind::deliver_container, {"pid"}},
      {ActionKind::remove_container, {}},
      {ActionKind::sonar_fault, {"mode", "sigma_cm", "duration_s"}},
      {ActionKind::block_cell, {"cell", "duration_s"}},
      {ActionKind::wheel_slip, {"wheel", "friction", "duration_s"}},
      {ActionKind::motor_fault, {"wheel", "torque_scale", "duration_s"}},
      {ActionKind::push_robot, {"impulse"}},
      {ActionKind::create_product, {"product"}},
      {ActionKind::delete_product, {"pid"}},
      {ActionKind::productservice_outage, {"duration_s"}},
  };
  return specs;
}

const std::vector<std::string> k_action_common = {"id", "do", "at", "on", "nth", "delay", "note"};
const std::vector<std::string> k_scenario_keys = {"$schema", "name", "description", "seed", "duration_s",
                                                  "stop_when_idle", "layout", "config", "products", "timeline",
                                                  "expect", "system", "handling"};
const std::vector<std::string> k_product_keys = {"productId", "name", "weight"};
const std::vector<std::string> k_expect_forms = {"request", "message", "robot_halts", "final"};
const std::vector<std::string> k_outcomes = {"loaded", "rejected", "failed", "pending"};
const std::vector<std::string> k_reject_reasons = {"unknown_product", "overweight", "hold_full",
                                                   "productservice_unavailable"};

bool contains(const std::vector<std::string>& v, const std::string& s) {
  return std::find(v.begin(), v.end(), s) != v.end();
}

// MongoDB extended JSON numbers ({"$numberInt": "17"} ...) become plain numbers
void unwrap_extended_json(json& v) {
  if (v.is_object() && v.size() == 1) {
    const auto it = v.begin();
    if ((it.key() == "$numberInt" || it.key() == "$numberLong") && it.value().is_string()) {
      try {
        std::size_t used = 0;
        const long long n = std::stoll(it.value().get<std::string>(), &used);
        if (used == it.value().get<std::string>().size()) v = n;
      } catch (const std::exception&) {
        // leave it as written: the product check then names it
      }
      return;
    }
    if ((it.key() == "$numberDouble" || it.key() == "$numberDecimal") && it.value().is_string()) {
      try {
        std::size_t used = 0;
        const double d = std::stod(it.value().get<std::string>(), &used);
        if (used == it.value().get<std::string>().size()) v = d;
      } catch (const std::exception&) {
      }
      return;
    }
  }
  if (v.is_object() || v.is_array())
    for (auto& e : v) unwrap_extended_json(e);
}

// ---------------------------------------------------------------------------------------------
// checks shared by the scenario and products parsers: each names file and pointer when it fails

// the input layer's checker (sim/input.hpp) with the checks the scenario and products formats add
struct Checker : sim::InputChecker {
  using InputChecker::InputChecker;

  // an identifier that appears in messages or folder names: letters, digits, _ . -
  std::string name(const json& v, const std::string& ptr) const {
    const std::string s = string(v, ptr);
    for (char c : s)
      if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '-' && c != '.')
        fail(ptr, "\"" + s + "\" has the character '" + std::string(1, c) + "'; allowed: letters, digits, '_', '-', '.'");
    if (s == "." || s == "..") fail(ptr, "\"" + s + "\" is not a usable name; allowed: letters, digits, '_', '-', '.'");
    return s;
  }

  GridCell cell_in(const json& v, const std::string& ptr, const hold::LayoutDef& l) const {
    const GridCell c = cell(v, ptr);
    if (!l.inside(c))
      fail(ptr, "cell " + cell_text(c) + " is outside the " + std::to_string(l.cols) + " x " + std::to_string(l.rows) +
                    " grid of layout \"" + l.name + "\"; allowed: x in 0.." + std::to_string(l.cols - 1) +
                    ", y in 0.." + std::to_string(l.rows - 1));
    return c;
  }

  std::string message_id(const json& v, const std::string& ptr) const {
    const std::string s = string(v, ptr);
    if (!contains(known_message_ids(), s))
      fail(ptr, "unknown message id \"" + s + "\"" + one_of_message(s, known_message_ids()));
    return s;
  }

  // an `on` trigger: a message id or a physical event of the world
  std::string trigger_id(const json& v, const std::string& ptr) const {
    const std::string s = string(v, ptr);
    if (contains(world_event_ids(), s)) return s;
    if (!contains(known_message_ids(), s)) {
      auto all = known_message_ids();
      all.insert(all.end(), world_event_ids().begin(), world_event_ids().end());
      fail(ptr, "unknown message id or world event \"" + s + "\"" + one_of_message(s, all));
    }
    return s;
  }

  ProductDef product(const json& v, const std::string& ptr) const {
    object(v, ptr, "a product {\"productId\": N, \"name\": S, \"weight\": KG}");
    keys(v, k_product_keys, ptr, " in a product");
    ProductDef p;
    p.pid = static_cast<int>(integer(need(v, "productId", ptr), ptr + "/productId", 1, INT_MAX));
    p.name = string(need(v, "name", ptr), ptr + "/name", false);
    p.weight = number(need(v, "weight", ptr, "kg"), ptr + "/weight", 0, true, 1e6);
    return p;
  }
};

// ---------------------------------------------------------------------------------------------
// products files

std::vector<ProductDef> products_from_text(const std::string& text, const std::string& path) {
  std::vector<ProductDef> out;
  std::map<int, std::string> where;  // PID -> "file pointer" of its product, for duplicate messages
  auto add = [&](ProductDef p, const std::string& f, const std::string& ptr) {
    const auto [it, fresh] = where.emplace(p.pid, f + " " + (ptr.empty() ? "/" : ptr));
    if (!fresh)
      throw InputError(f, ptr + "/productId", "duplicate productId " + std::to_string(p.pid) + " (first at " +
                                                  it->second + "); allowed: each productId once");
    out.push_back(std::move(p));
  };

  const auto first = text.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && text[first] == '[') {
    // a JSON array of products
    json arr = hold::parse_json_text(text, path);
    unwrap_extended_json(arr);
    const Checker c{path};
    for (std::size_t i = 0; i < arr.size(); ++i) {
      const std::string ptr = "/" + std::to_string(i);
      add(c.product(arr[i], ptr), path, ptr);
    }
    return out;
  }

  // JSON lines of the MongoDB export: {"_id": ..., "productId": N, "jsonRep": "<product JSON>"}
  std::istringstream in(text);
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string where_line = path + ":" + std::to_string(n);
    const Checker c{where_line};
    json doc = hold::parse_json_text(line, where_line);
    unwrap_extended_json(doc);
    c.object(doc, "", "a document {\"productId\": N, \"jsonRep\": \"<product JSON>\"} (one per line)");
    if (!doc.contains("jsonRep")) {
      // a line may also hold a plain product
      json plain = doc;
      plain.erase("_id");
      add(c.product(plain, ""), where_line, "");
      continue;
    }
    c.keys(doc, {"_id", "productId", "jsonRep", "_class"}, "", " in a MongoDB document");
    json rep = doc["jsonRep"];
    if (rep.is_string()) {
      try {
        rep = hold::parse_json_text(rep.get<std::string>(), where_line);
      } catch (const InputError& e) {
        c.fail("/jsonRep", "the product's JSON text: " + e.problem);
      }
    }
    unwrap_extended_json(rep);
    ProductDef p = c.product(rep, "/jsonRep");
    if (doc.contains("productId")) {
      const long long outer = c.integer(doc["productId"], "/productId", 1, INT_MAX);
      if (outer != p.pid)
        c.fail("/productId", "productId " + std::to_string(outer) + " disagrees with the jsonRep's productId " +
                                 std::to_string(p.pid) + "; allowed: the same PID");
    }
    add(std::move(p), where_line, "/jsonRep");
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// the scenario parser

struct ScenarioParser : Checker {
  explicit ScenarioParser(std::string f) : Checker(std::move(f)) {}
  fs::path base;  // folder that relative paths start from
  ScenarioDef s;

  // the checks between entries (ids, references) compare pairs: keep the lists to a human size
  void limit(const json& arr, const std::string& ptr, const std::string& what) const {
    constexpr std::size_t max_entries = 10000;
    if (arr.size() > max_entries)
      fail(ptr, "has " + std::to_string(arr.size()) + " entries; allowed: at most " + std::to_string(max_entries) + " " + what);
  }

  // a file the scenario names must be a regular file: a folder is a mistake, a device or a pipe
  // (/dev/zero, /dev/stdin) could be read forever
  void regular_file(const std::string& path, const std::string& ptr) const {
    std::error_code ec;
    if (fs::is_directory(path, ec)) fail(ptr, "is a directory, not a file: " + path + "; allowed: a JSON file");
    if (!fs::is_regular_file(path, ec)) fail(ptr, "is not a regular file: " + path + "; allowed: a JSON file");
  }

  std::string resolve(const std::string& rel) const {
    const fs::path p(rel);
    return (p.is_absolute() ? p : base / p).lexically_normal().string();
  }

  void layout(const json& j) {
    if (!j.contains("layout")) {
      s.layout = hold::builtin_layout("tf25");
      s.layout_source = "tf25";
      return;
    }
    const json& v = j["layout"];
    if (v.is_object()) {
      s.layout = hold::parse_layout(v, file, "/layout");
      s.layout_source = "inline";
      return;
    }
    const std::string name = string(v, "/layout");
    if (hold::is_builtin_layout(name)) {
      s.layout = hold::builtin_layout(name);
      s.layout_source = name;
      return;
    }
    const std::string path = resolve(name);
    std::error_code ec;
    if (!fs::exists(path, ec)) {
      std::string msg = "no built-in layout named \"" + name + "\" and no layout file " + path;
      const std::string hint = did_you_mean(name, hold::builtin_layout_names());
      if (!hint.empty()) msg += " (did you mean \"" + hint + "\"?)";
      fail("/layout", msg + "; allowed: a built-in name (" + join(hold::builtin_layout_names()) +
                          "), a path relative to the scenario file, or an inline layout object");
    }
    regular_file(path, "/layout");
    s.layout = hold::load_layout_file(path);
    s.layout_source = path;
  }

  void config(const json& j) {
    if (!j.contains("config")) return;
    const json& v = j["config"];
    object(v, "/config", "an object of parameter overrides");
    std::vector<std::string> names;
    for (const auto& p : config_params()) names.push_back(p.key);
    keys(v, names, "/config", " in config");
    for (const auto& p : config_params())
      if (v.contains(p.key)) s.config.*p.member = number(v[p.key], std::string("/config/") + p.key, p.min, p.min_exclusive, p.max);
    // rates that step between physics steps cannot be faster than physics
    for (const char* k : {"sonar_hz", "controller_hz", "trace_hz"}) {
      const auto it = std::find_if(config_params().begin(), config_params().end(),
                                   [&](const ConfigParam& p) { return std::string(p.key) == k; });
      if (s.config.*it->member > s.config.physics_hz)
        fail(std::string("/config/") + (v.contains(k) ? k : "physics_hz"),
             std::string(k) + " = " + num_text(s.config.*it->member) + " Hz is faster than physics_hz = " +
                 num_text(s.config.physics_hz) + " Hz; allowed: " + k + " <= physics_hz");
    }
  }

  void products(const json& j) {
    if (!j.contains("products")) return;
    const json& v = j["products"];
    if (v.is_object()) {
      keys(v, accepted_keys().at("products_file"), "/products",
                          " (products is an array of products or {\"file\": PATH})");
      const std::string rel = string(need(v, "file", "/products", "a path relative to the scenario file"), "/products/file");
      const std::string path = resolve(rel);
      std::error_code ec;
      if (!fs::exists(path, ec) || fs::is_directory(path, ec))
        fail("/products/file", "products file not found: " + path +
                                   "; allowed: a JSON array of products or JSON lines of the MongoDB export, "
                                   "relative to the scenario file");
      regular_file(path, "/products/file");
      s.products = load_products_file(path);
      s.products_file = path;
      return;
    }
    if (!v.is_array())
      fail("/products", "must be an array of products or {\"file\": PATH}, got " + describe_json(v));
    limit(v, "/products", "products (a longer catalog goes in a products file)");
    for (std::size_t i = 0; i < v.size(); ++i) {
      const std::string ptr = "/products/" + std::to_string(i);
      ProductDef p = product(v[i], ptr);
      for (std::size_t k = 0; k < s.products.size(); ++k)
        if (s.products[k].pid == p.pid)
          fail(ptr + "/productId", "duplicate productId " + std::to_string(p.pid) + " (first at /products/" +
                                       std::to_string(k) + "); allowed: each productId once");
      s.products.push_back(std::move(p));
    }
  }

  // an action of /timeline (or, with ptr, one standing alone at that JSON pointer)
  ActionDef action(const json& a, std::size_t i, const std::string* ptr = nullptr) {
    const std::string p = ptr ? *ptr : "/timeline/" + std::to_string(i);
    object(a, p, "an action object {\"do\": ..., \"at\" or \"on\": ...}");
    ActionDef d;
    d.index = i;
    d.raw = a;

    // which action
    std::vector<std::string> kinds = action_kinds();
    const std::string kind = [&] {
      if (!a.contains("do")) fail(p, "missing required key \"do\"; allowed: " + join(kinds));
      if (!a["do"].is_string()) fail(p + "/do", "must be a string, got " + describe_json(a["do"]) + "; allowed: " + join(kinds));
      const std::string k = a["do"].get<std::string>();
      if (!contains(kinds, k)) fail(p + "/do", "unknown action \"" + k + "\"" + one_of_message(k, kinds));
      return k;
    }();
    const ActionSpec& spec = *std::find_if(action_specs().begin(), action_specs().end(),
                                           [&](const ActionSpec& x) { return kind == to_string(x.kind); });
    d.kind = spec.kind;
    // a parameter of another action is named as such, before the generic unknown-key message
    const auto& allowed = accepted_keys().at("action/" + kind);
    for (auto it = a.begin(); it != a.end(); ++it) {
      if (contains(allowed, it.key())) continue;
      for (const auto& other : action_specs())
        if (contains(other.params, it.key()))
          fail(p + "/" + pointer_token(it.key()), "\"" + it.key() + "\" is a parameter of do \"" + to_string(other.kind) +
                                                      "\", not of \"" + kind + "\"; allowed: " + join(allowed));
    }
    keys(a, allowed, p, " for do \"" + kind + "\"");

    if (a.contains("id")) {
      d.id = name(a["id"], p + "/id");
      for (const auto& prev : s.timeline)
        if (prev.id == d.id)
          fail(p + "/id", "duplicate action id \"" + d.id + "\" (first at /timeline/" + std::to_string(prev.index) +
                              "); allowed: each id once");
    }
    if (a.contains("note")) d.note = string(a["note"], p + "/note", false);

    // the trigger: exactly one of at / on
    const bool has_at = a.contains("at"), has_on = a.contains("on");
    if (has_at && has_on)
      fail(p, "has both \"at\" and \"on\"; allowed: exactly one trigger, \"at\": SECONDS or \"on\": MESSAGE_ID");
    if (!has_at && !has_on)
      fail(p, "has no trigger; allowed: exactly one of \"at\": SECONDS or \"on\": MESSAGE_ID (+ \"nth\", \"delay\")");
    if (has_at) {
      d.at_s = number(a["at"], p + "/at", 0, false);
      if (*d.at_s > s.duration_s)
        fail(p + "/at", num_text(*d.at_s) + " s is after the end of the run (duration_s = " + num_text(s.duration_s) +
                            " s), so the action would never fire; allowed: 0 <= at <= duration_s");
      for (const char* k : {"nth", "delay"})
        if (a.contains(k))
          fail(p + "/" + k, std::string("\"") + k + "\" applies only to an action triggered by \"on\"; allowed with \"at\": "
                                                      "put the time in \"at\"");
    } else {
      d.on = trigger_id(a["on"], p + "/on");
      if (a.contains("nth")) d.nth = static_cast<int>(integer(a["nth"], p + "/nth", 1, INT_MAX));
      if (a.contains("delay")) d.delay_s = number(a["delay"], p + "/delay", 0, false);
    }

    // the parameters of this kind
    auto duration = [&](bool required) {
      if (!a.contains("duration_s")) {
        if (required) fail(p, "missing required key \"duration_s\" (how long it lasts, s) for do \"" + kind + "\"");
        return;
      }
      d.duration_s = number(a["duration_s"], p + "/duration_s", 0, true);
    };
    auto wheel = [&] {
      d.wheel = choice_of(need(a, "wheel", p, "left, right or both"), p + "/wheel", {Wheel::left, Wheel::right, Wheel::both});
    };
    switch (d.kind) {
      case ActionKind::request_load:
        // a PID is an integer > 0 (docs/SYSTEM.md, "The parts"); one unknown to productservice is how unknown_product is tested
        d.pid = static_cast<int>(integer(need(a, "pid", p, "the product to load"), p + "/pid", 1, INT_MAX));
        break;
      case ActionKind::deliver_container:
        if (a.contains("pid")) d.pid = static_cast<int>(integer(a["pid"], p + "/pid", 1, INT_MAX));
        break;
      case ActionKind::remove_container:
        break;
      case ActionKind::sonar_fault: {
        // a fault is never "none": that is the end of one, not an action
        d.mode = choice_of(need(a, "mode", p, "out_of_range, stuck, noise or silent"), p + "/mode",
                           {SonarFault::out_of_range, SonarFault::stuck, SonarFault::noise, SonarFault::silent});
        if (d.mode == SonarFault::noise)
          d.sigma_cm = number(need(a, "sigma_cm", p, "the noise's standard deviation, cm, for mode noise"),
                              p + "/sigma_cm", 0, true, 1000);
        else if (a.contains("sigma_cm"))
          fail(p + "/sigma_cm", "\"sigma_cm\" applies only to mode \"noise\", not \"" + std::string(to_string(d.mode)) + "\"");
        duration(true);
        break;
      }
      case ActionKind::block_cell:
        d.cell = cell_in(need(a, "cell", p, "[x, y]"), p + "/cell", s.layout);
        if (!s.layout.free(d.cell))
          fail(p + "/cell", "cell " + cell_text(d.cell) + " is already an obstacle ('X') of layout \"" + s.layout.name +
                                "\": blocking it changes nothing; allowed: a free cell");
        duration(false);
        break;
      case ActionKind::wheel_slip:
        wheel();
        d.friction = number(need(a, "friction", p, "the tyre's friction coefficient meanwhile"), p + "/friction", 0, false, 5);
        duration(true);
        break;
      case ActionKind::motor_fault:
        wheel();
        d.torque_scale = number(need(a, "torque_scale", p, "0 = stalled, 1 = healthy"), p + "/torque_scale", 0, false, 1);
        duration(true);
        break;
      case ActionKind::push_robot: {
        const json& v = need(a, "impulse", p, "[ix, iy] in N·s, hold frame");
        if (!v.is_array() || v.size() != 2 || !v[0].is_number() || !v[1].is_number() ||
            !std::isfinite(v[0].get<double>()) || !std::isfinite(v[1].get<double>()) ||
            std::hypot(v[0].get<double>(), v[1].get<double>()) > 1000)
          fail(p + "/impulse", "must be [ix, iy], two numbers in N·s (hold frame: x right, y down) with magnitude <= 1000, got " +
                                   describe_json(v));
        d.impulse = {v[0].get<double>(), v[1].get<double>()};
        break;
      }
      case ActionKind::create_product:
        d.product = product(need(a, "product", p, "{\"productId\", \"name\", \"weight\"}"), p + "/product");
        break;
      case ActionKind::delete_product:
        d.pid = static_cast<int>(integer(need(a, "pid", p, "the product to forget"), p + "/pid", 1, INT_MAX));
        break;
      case ActionKind::productservice_outage:
        duration(true);
        break;
    }
    return d;
  }

  void timeline(const json& j) {
    if (!j.contains("timeline")) return;
    const json& v = j["timeline"];
    if (!v.is_array()) fail("/timeline", "must be an array of actions, got " + describe_json(v));
    limit(v, "/timeline", "actions");
    for (std::size_t i = 0; i < v.size(); ++i) s.timeline.push_back(action(v[i], i));

    // a delivered container's mass is its product's weight: the product must exist at some point
    for (const auto& a : s.timeline) {
      if (a.kind != ActionKind::deliver_container || !a.pid) continue;
      const bool known = std::any_of(s.products.begin(), s.products.end(), [&](const ProductDef& p) { return p.pid == *a.pid; }) ||
                         std::any_of(s.timeline.begin(), s.timeline.end(), [&](const ActionDef& c) {
                           return c.kind == ActionKind::create_product && c.product.pid == *a.pid;
                         });
      if (!known)
        fail("/timeline/" + std::to_string(a.index) + "/pid",
             "no product " + std::to_string(*a.pid) + " in /products nor created by a create_product action; "
             "the container's mass is its product's weight");
    }
  }

  std::vector<std::string> ids_of(bool only_requests) const {
    std::vector<std::string> ids;
    for (const auto& a : s.timeline)
      if (!a.id.empty() && (!only_requests || a.kind == ActionKind::request_load)) ids.push_back(a.id);
    return ids;
  }

  // an id of the timeline (of a request_load action when only_requests)
  std::string action_ref(const json& v, const std::string& ptr, bool only_requests) const {
    const std::string id = string(v, ptr);
    const ActionDef* a = s.action(id);
    if (a && only_requests && a->kind != ActionKind::request_load)
      fail(ptr, "action \"" + id + "\" is a " + to_string(a->kind) + ", not a request_load; allowed: " +
                    (ids_of(true).empty() ? std::string("(no request_load action has an id)") : join(ids_of(true))));
    if (!a) {
      const auto ids = ids_of(only_requests);
      std::string msg = std::string("no ") + (only_requests ? "request_load " : "") + "action in /timeline has id \"" + id + "\"";
      const std::string hint = did_you_mean(id, ids);
      if (!hint.empty()) msg += " (did you mean \"" + hint + "\"?)";
      fail(ptr, msg + "; allowed: " + (ids.empty() ? std::string("(no action has an id; give one an \"id\")") : join(ids)));
    }
    return id;
  }

  std::string slot_ref(const json& v, const std::string& ptr) const {
    const std::string n = string(v, ptr);
    std::vector<std::string> names;
    for (const auto& sl : s.layout.slots)
      if (!sl.permanently_full) names.push_back(sl.name);
    const hold::SlotDef* sl = s.layout.slot(n);
    if (sl && sl->permanently_full)
      fail(ptr, n + " is permanently full: it is never assigned; allowed: " + join(names));
    if (!sl) fail(ptr, "no slot \"" + n + "\" in layout \"" + s.layout.name + "\"" + one_of_message(n, names));
    return n;
  }

  void request_expect(const json& e, const std::string& p, RequestExpect& r) const {
    r.request = action_ref(e["request"], p + "/request", true);
    r.outcome = choice_of(need(e, "outcome", p, join(k_outcomes, " | ")), p + "/outcome",
                          {Outcome::loaded, Outcome::rejected, Outcome::failed, Outcome::pending});
    if (e.contains("reason")) {
      if (r.outcome == Outcome::loaded) fail(p + "/reason", "a loaded request has no reason; allowed with reason: rejected, failed, pending");
      r.reason = r.outcome == Outcome::rejected ? choice(e["reason"], p + "/reason", k_reject_reasons) : string(e["reason"], p + "/reason");
    }
    if (e.contains("slot")) {
      if (r.outcome == Outcome::rejected) fail(p + "/slot", "a rejected request has no slot; allowed with slot: loaded, failed, pending");
      r.slot = slot_ref(e["slot"], p + "/slot");
    }
    if (e.contains("by_s")) {
      if (r.outcome == Outcome::pending) fail(p + "/by_s", "a pending request has no end time; allowed with by_s: loaded, rejected, failed");
      r.by_s = number(e["by_s"], p + "/by_s", 0, false);
      // a request cannot end before it is sent
      const ActionDef* a = s.action(r.request);
      if (a->at_s && *r.by_s < *a->at_s)
        fail(p + "/by_s", num_text(*r.by_s) + " s is before request \"" + r.request + "\" is sent (at " +
                              num_text(*a->at_s) + " s); allowed: by_s >= " + num_text(*a->at_s));
    }
  }

  void message_expect(const json& e, const std::string& p, MessageExpect& m) const {
    m.message = message_id(e["message"], p + "/message");
    if (e.contains("payload")) {
      m.payload = string(e["payload"], p + "/payload", false);
      // a whole logged term would never equal the text inside its parentheses
      if (m.payload->rfind(m.message + "(", 0) == 0 && m.payload->back() == ')')
        fail(p + "/payload", "the payload is the text inside the outer parentheses: write \"" +
                                 m.payload->substr(m.message.size() + 1, m.payload->size() - m.message.size() - 2) +
                                 "\", not \"" + *m.payload + "\"");
    }
    if (e.contains("count")) {
      m.count = static_cast<int>(integer(e["count"], p + "/count", 0, INT_MAX));
      for (const char* k : {"min_count", "max_count"})
        if (e.contains(k)) fail(p + "/" + k, std::string("\"count\" and \"") + k + "\" together; allowed: count, or min_count and/or max_count");
    }
    if (e.contains("min_count")) m.min_count = static_cast<int>(integer(e["min_count"], p + "/min_count", 0, INT_MAX));
    if (e.contains("max_count")) m.max_count = static_cast<int>(integer(e["max_count"], p + "/max_count", 0, INT_MAX));
    if (m.min_count && m.max_count && *m.min_count > *m.max_count)
      fail(p + "/max_count", "max_count " + std::to_string(*m.max_count) + " is below min_count " +
                                 std::to_string(*m.min_count) + "; allowed: min_count <= max_count");
    if (e.contains("between_s")) {
      const json& w = e["between_s"];
      if (!w.is_array() || w.size() != 2) fail(p + "/between_s", "must be a window [A, B] of two times in s, got " + describe_json(w));
      const double a = number(w[0], p + "/between_s/0", 0, false);
      const double b = number(w[1], p + "/between_s/1", 0, false);
      if (b < a) fail(p + "/between_s", "the window [" + num_text(a) + ", " + num_text(b) + "] ends before it starts; allowed: A <= B");
      m.between_s = std::array<double, 2>{a, b};
    }
    if (e.contains("after")) {
      m.after = action_ref(e["after"], p + "/after", false);
      // only messages at or after the action count: a window that closes before it fires sees none
      const ActionDef* a = s.action(m.after);
      if (m.between_s && a->at_s && (*m.between_s)[1] < *a->at_s)
        fail(p + "/between_s", "the window ends at " + num_text((*m.between_s)[1]) + " s, before action \"" + m.after +
                                   "\" fires (at " + num_text(*a->at_s) + " s); allowed: B >= " + num_text(*a->at_s));
    }
    if (e.contains("within_s")) {
      if (m.after.empty()) fail(p + "/within_s", "\"within_s\" needs \"after\": the timeline action it counts from");
      m.within_s = number(e["within_s"], p + "/within_s", 0, false);
    }
  }

  // robot_halts' after / until: a message id, or a mark of the timeline {"action": ID, "at": "start" |
  // "end", "offset_s": D} (the only form that works with any system: actions cross no wire)
  void halt_mark(const json& v, const std::string& ptr, std::string& message, ActionMark& mark) const {
    if (v.is_object()) {
      keys(v, accepted_keys().at("robot_halts/mark"), ptr, " in a timeline mark");
      mark.action = action_ref(need(v, "action", ptr, "the id of the timeline action whose start or end is meant"), ptr + "/action", false);
      const ActionDef* a = s.action(mark.action);
      if (v.contains("at")) mark.end = choice(v["at"], ptr + "/at", {"start", "end"}) == "end";
      if (mark.end) {
        if (!a->duration_s)
          fail(ptr + "/at", "action \"" + mark.action + "\" (" + to_string(a->kind) +
                                ") has no duration_s, so it has no end; allowed: \"start\", or \"end\" of an action with a duration_s");
        mark.duration_s = *a->duration_s;
      }
      if (v.contains("offset_s")) mark.offset_s = number(v["offset_s"], ptr + "/offset_s", 0, false);
      return;
    }
    if (v.is_string() && s.action(v.get<std::string>()) && !contains(known_message_ids(), v.get<std::string>())) {
      const std::string id = v.get<std::string>();
      fail(ptr, "\"" + id + "\" is a timeline action, not a message id; allowed: a message id, or {\"action\": \"" + id +
                    "\"} for the time it fires, {\"action\": \"" + id + "\", \"at\": \"end\"} for its end (each with an optional \"offset_s\")");
    }
    message = message_id(v, ptr);
  }

  // the time of a mark whose action has a fixed time (at_s); none for one triggered by a message
  std::optional<double> mark_time(const ActionMark& m) const {
    const ActionDef* a = s.action(m.action);
    if (!a || !a->at_s) return std::nullopt;
    return m.time(*a->at_s);
  }

  void halt_expect(const json& e, const std::string& p, HaltExpect& h) const {
    const std::string q = p + "/robot_halts";
    const json& v = e["robot_halts"];
    object(v, q, "an object {\"after\": MESSAGE_ID or {\"action\": ID, \"at\": \"start\"|\"end\", \"offset_s\": D}, \"within_s\": D, \"until\": the same}");
    keys(v, accepted_keys().at("robot_halts"), q, " in robot_halts");
    halt_mark(need(v, "after", q, "the message or timeline mark after which the robot must halt"), q + "/after", h.after, h.after_action);
    h.within_s = number(need(v, "within_s", q, "s"), q + "/within_s", 0, false);
    if (v.contains("until")) halt_mark(v["until"], q + "/until", h.until, h.until_action);
    // two fixed marks: the window must close after it opens
    if (!h.after_action.empty() && !h.until_action.empty()) {
      const auto a = mark_time(h.after_action), b = mark_time(h.until_action);
      const bool same = h.after_action.action == h.until_action.action;
      const double ta = a ? *a : h.after_action.time(0), tb = b ? *b : h.until_action.time(0);
      if ((a && b) || same)
        if (tb <= ta)
          fail(q + "/until", "the window closes at " + num_text(tb) + " s, not after it opens (" + num_text(ta) +
                                 " s, /after); allowed: an until mark later than the after mark");
    }
  }

  void final_expect(const json& e, const std::string& p, FinalExpect& f) const {
    const std::string q = p + "/final";
    const json& v = e["final"];
    object(v, q, "an object with slots, load_kg, led, robot_cell, ioport and/or carrying");
    keys(v, accepted_keys().at("final"), q, " in final");
    if (v.empty()) fail(q, "checks nothing; allowed: at least one of " + join(accepted_keys().at("final")));
    if (v.contains("slots")) {
      const json& sl = v["slots"];
      object(sl, q + "/slots", "an object {SLOT: PID or null}");
      if (sl.empty()) fail(q + "/slots", "checks nothing; allowed: {SLOT: PID or null, ...}");
      for (auto it = sl.begin(); it != sl.end(); ++it) {
        const std::string ptr = q + "/slots/" + pointer_token(it.key());
        slot_ref(json(it.key()), ptr);
        if (it.value().is_null()) f.slots[it.key()] = std::nullopt;
        else f.slots[it.key()] = static_cast<int>(integer(it.value(), ptr, 1, INT_MAX));
      }
    }
    if (v.contains("load_kg")) f.load_kg = number(v["load_kg"], q + "/load_kg", 0, false);
    if (v.contains("led")) f.led = choice(v["led"], q + "/led", {"on", "off"}) == "on";
    if (v.contains("robot_cell")) {
      const GridCell c = cell_in(v["robot_cell"], q + "/robot_cell", s.layout);
      if (!s.layout.free(c))
        fail(q + "/robot_cell", "cell " + cell_text(c) + " is an obstacle ('X'): the robot can never be there");
      f.robot_cell = c;
    }
    // a PID, or null for "no container there"
    auto pid_or_null = [&](const char* key) -> std::optional<int> {
      if (v[key].is_null()) return std::nullopt;
      return static_cast<int>(integer(v[key], q + "/" + key, 1, INT_MAX));
    };
    if (v.contains("ioport")) f.ioport = pid_or_null("ioport");
    if (v.contains("carrying")) f.carrying = pid_or_null("carrying");
  }

  ExpectDef expectation(const json& e, std::size_t i) const {
    const std::string p = "/expect/" + std::to_string(i);
    object(e, p, "an expectation object");
    ExpectDef d;
    d.index = i;
    d.raw = e;

    // which form: exactly one of its keys
    std::vector<std::string> forms;
    for (const auto& f : k_expect_forms)
      if (e.contains(f)) forms.push_back(f);
    if (forms.size() > 1)
      fail(p, "has both \"" + forms[0] + "\" and \"" + forms[1] + "\"; allowed: exactly one of " + join(k_expect_forms));
    if (forms.empty()) {
      for (auto it = e.begin(); it != e.end(); ++it) {
        const std::string hint = did_you_mean(it.key(), k_expect_forms);
        if (!hint.empty())
          fail(p + "/" + pointer_token(it.key()),
               "unknown key \"" + it.key() + "\" (did you mean \"" + hint + "\"?); allowed: an object with exactly one of " +
                   join(k_expect_forms));
      }
      fail(p, "is not an expectation; allowed: an object with exactly one of " + join(k_expect_forms));
    }
    const std::string form = forms[0];
    keys(e, accepted_keys().at("expect/" + form), p, " in a " + form + " expectation");
    if (e.contains("note")) d.note = string(e["note"], p + "/note", false);

    if (form == "request") {
      d.kind = ExpectKind::request;
      request_expect(e, p, d.request);
    } else if (form == "message") {
      d.kind = ExpectKind::message;
      message_expect(e, p, d.message);
    } else if (form == "robot_halts") {
      d.kind = ExpectKind::robot_halts;
      halt_expect(e, p, d.halts);
    } else {
      d.kind = ExpectKind::final_state;
      final_expect(e, p, d.final);
    }
    return d;
  }

  void expectations(const json& j) {
    if (!j.contains("expect")) return;
    const json& v = j["expect"];
    if (!v.is_array()) fail("/expect", "must be an array of expectations, got " + describe_json(v));
    limit(v, "/expect", "expectations");
    for (std::size_t i = 0; i < v.size(); ++i) s.expect.push_back(expectation(v[i], i));
  }

  // "system": {"qak": "HOST:PORT", "cargoservice": NAME, "profile": FILE} and "handling": "auto" |
  // "commanded" (docs/QAK-WIRE.md §7); the runner's owner reads them from the raw document
  void system_under_test(const json& j) {
    if (j.contains("handling")) choice_of(j["handling"], "/handling", {qakenv::Handling::automatic, qakenv::Handling::commanded});
    if (!j.contains("system")) return;
    const json& v = j["system"];
    object(v, "/system", "an object {\"qak\": \"HOST:PORT\", \"cargoservice\": NAME, \"profile\": FILE}");
    keys(v, {"qak", "cargoservice", "profile"}, "/system", " in system");
    if (v.contains("profile")) {
      // the profile is checked here like the scenario (the run reads it again: qakenv::configure)
      std::filesystem::path f = string(v["profile"], "/system/profile");
      if (f.is_relative()) f = (std::filesystem::path(file).parent_path() / f).lexically_normal();
      try {
        wire::load_profile_file(f.string());
      } catch (const wire::ProfileError& e) {
        // a file that cannot be read is the scenario's mistake; a mistake inside it, the profile's
        if (e.pointer.empty() && e.problem.rfind("cannot read", 0) == 0) fail("/system/profile", "\"" + f.string() + "\": " + e.problem);
        throw InputError(e.file, e.pointer, e.problem + " (the system profile named by " + file + " /system/profile; docs/PROFILES.md)");
      }
    }
    if (v.contains("cargoservice")) {
      const std::string a = string(v["cargoservice"], "/system/cargoservice");
      if (!(a[0] >= 'a' && a[0] <= 'z') || a.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_") != std::string::npos)
        fail("/system/cargoservice", "\"" + a + "\" is not a QAK actor name; allowed: a lower-case atom (letters, digits, _; first a-z)");
    }
    if (v.contains("profile") && !v.contains("qak")) return;  // the profile names the system's context
    const std::string hp = string(need(v, "qak", "/system", "the system's QAK context as HOST:PORT (or a \"profile\" that names it)"), "/system/qak");
    if (!wire::parse_endpoint(hp))
      fail("/system/qak", "\"" + hp + "\" is not HOST:PORT with a port 1..65535 (e.g. \"localhost:8000\")");
  }

  ScenarioDef parse(const json& j) {
    object(j, "", "a scenario object");
    keys(j, k_scenario_keys, "");
    s.file = file;
    s.raw = j;
    s.name = name(need(j, "name", "", "a string that names the output folder"), "/name");
    if (j.contains("description")) s.description = string(j["description"], "/description", false);
    if (j.contains("$schema")) string(j["$schema"], "/$schema");
    if (j.contains("seed")) {
      const json& v = j["seed"];
      if (v.is_number_unsigned()) s.seed = v.get<std::uint64_t>();
      else s.seed = static_cast<std::uint64_t>(integer(v, "/seed", 0));
    }
    s.duration_s = number(need(j, "duration_s", "", "the run's length, s"), "/duration_s", 0, true, 1e6);
    if (j.contains("stop_when_idle")) s.stop_when_idle = boolean(j["stop_when_idle"], "/stop_when_idle");
    system_under_test(j);
    layout(j);
    config(j);
    products(j);
    timeline(j);
    expectations(j);
    return std::move(s);
  }
};

bool is_pseudo_file(const std::string& file) { return file.empty() || file.front() == '<'; }

}  // namespace

// ---------------------------------------------------------------------------------------------
// public entry points

const std::vector<ConfigParam>& config_params() {
  static const std::vector<ConfigParam> params = {
      {"max_load_kg", &ConfigDef::max_load_kg, 0, true, 1e6, "MaxLoad of the hold, kg"},
      {"dfree_cm", &ConfigDef::dfree_cm, 0, true, 500, "DFREE of the sonar rules, cm"},
      {"sonar_hz", &ConfigDef::sonar_hz, 1, false, 1000, "sonar reading rate, Hz (<= physics_hz)"},
      {"physics_hz", &ConfigDef::physics_hz, 60, false, 10000, "fixed physics step rate, Hz"},
      {"trace_hz", &ConfigDef::trace_hz, 0, true, 1000, "trace.csv row rate, Hz (<= physics_hz)"},
      {"floor_friction", &ConfigDef::floor_friction, 0, true, 5, "tyre/floor friction coefficient"},
      {"controller_hz", &ConfigDef::controller_hz, 1, false, 1000, "controller step rate, Hz (<= physics_hz)"},
      {"product_timeout_s", &ConfigDef::product_timeout_s, 0, true, 600,
       "how long cargoservice waits for productservice before rejecting, s"},
  };
  return params;
}

json to_json(const ProductDef& p) { return json{{"productId", p.pid}, {"name", p.name}, {"weight", p.weight}}; }

const std::vector<std::string>& action_kinds() {
  static const std::vector<std::string> kinds = [] {
    std::vector<std::string> v;
    for (const auto& s : action_specs()) v.push_back(to_string(s.kind));
    return v;
  }();
  return kinds;
}

const std::vector<std::string>& known_message_ids() {
  static const std::vector<std::string> ids = {
      // cargoservice
      "load_product", "loadedProduct", "loadRefused", "move_product", "movedProduct", "moveProductFailed",
      // productservice
      "createProduct", "createdProduct", "getProduct", "getProductAnswer", "deleteProduct", "deletedProduct",
      "getAllProducts", "getAllProductsAnswer",
      // basicrobot
      "cmd", "step", "stepdone", "stepfailed", "moverobot", "moverobotdone", "moverobotfailed", "setdirection",
      "setdirectiondone", "setdirectionfailed", "getrobotstate", "robotstate", "getenvmap", "envmap", "engage",
      "engagedone", "engagerefused", "disengage", "obstacle",
      // the gripper
      "take_container", "containertaken", "takefailed", "release_container", "containerreleased", "releasefailed",
      // events
      "stop", "resume", "alarm", "container_trigger", "container_absence", "sonar_error", "problem_solved",
      "slot_changed", "sonar_changed", "led_changed", "sonardata",
      // the LED device
      "led"};
  return ids;
}

const std::vector<std::string>& world_event_ids() {
  static const std::vector<std::string> ids = {"container_stored"};
  return ids;
}

const std::map<std::string, std::vector<std::string>>& accepted_keys() {
  static const std::map<std::string, std::vector<std::string>> keys = [] {
    std::map<std::string, std::vector<std::string>> m;
    m["scenario"] = k_scenario_keys;
    for (const auto& p : config_params()) m["config"].push_back(p.key);
    m["product"] = k_product_keys;
    m["products_file"] = {"file"};
    for (const auto& s : action_specs()) {
      auto v = k_action_common;
      v.insert(v.end(), s.params.begin(), s.params.end());
      m[std::string("action/") + to_string(s.kind)] = v;
    }
    m["expect/request"] = {"request", "outcome", "reason", "slot", "by_s", "note"};
    m["expect/message"] = {"message", "payload", "count", "min_count", "max_count", "between_s", "after", "within_s", "note"};
    m["expect/robot_halts"] = {"robot_halts", "note"};
    m["expect/final"] = {"final", "note"};
    m["robot_halts"] = {"after", "within_s", "until"};
    m["robot_halts/mark"] = {"action", "at", "offset_s"};
    m["final"] = {"slots", "load_kg", "led", "robot_cell", "ioport", "carrying"};
    return m;
  }();
  return keys;
}

const ActionDef* ScenarioDef::action(const std::string& id) const {
  if (id.empty()) return nullptr;
  for (const auto& a : timeline)
    if (a.id == id) return &a;
  return nullptr;
}

std::vector<ProductDef> load_products_file(const std::string& path) {
  return products_from_text(hold::read_text_file(path, path, ""), path);
}

std::vector<ProductDef> parse_products_text(const std::string& text, const std::string& file) {
  return products_from_text(text, file);
}

ScenarioDef parse_scenario(const json& j, const std::string& file) {
  ScenarioParser p(file);
  p.base = is_pseudo_file(file) ? fs::current_path() : fs::path(file).parent_path();
  ScenarioDef s = p.parse(j);
  s.source_text = j.dump(2);
  return s;
}

ActionDef parse_action(const nlohmann::json& a, const ScenarioDef& sc, const std::string& file, const std::string& pointer) {
  ScenarioParser p(file);
  p.base = fs::current_path();
  // the scenario gives the context: its layout (cells), its length (at), its ids (duplicates)
  p.s.layout = sc.layout;
  p.s.duration_s = sc.duration_s;
  p.s.timeline = sc.timeline;
  return p.action(a, sc.timeline.size(), &pointer);
}

ScenarioDef load_scenario_file(const std::string& path) {
  const std::string text = hold::read_text_file(path, path, "");
  ScenarioDef s = parse_scenario(hold::parse_json_text(text, path), path);
  s.source_text = text;
  return s;
}

ScenarioDef default_scenario() {
  const std::string file = "<default scenario>";
  ScenarioDef s = parse_scenario(hold::parse_json_text(default_scenario_json(), file), file);
  s.source_text = default_scenario_json();
  return s;
}

}  // namespace cargotwin::scenarios
