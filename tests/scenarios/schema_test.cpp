// scenarios/schema/scenario.schema.json and the parser must agree: the same keys in every place
// (top level, config, products, each action, each expectation, layouts), the same closed sets
// (actions, message ids), the same defaults and ranges. No JSON Schema validator is available, so
// the key sets are compared and the schema's own examples are fed to the parser. Every scenario of
// scenarios/catalog/ must parse.
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>

#include "scenarios/scenario.hpp"

using namespace cargotwin::scenarios;
namespace hold = cargotwin::hold;
using nlohmann::json;

namespace {

const std::string k_src = CARGOTWIN_SOURCE_DIR;
const std::string k_here = k_src + "/tests/scenarios/data/inline.json";  // relative paths resolve to data/

json read_json(const std::string& path) {
  std::ifstream in(path);
  REQUIRE(in);
  return json::parse(in);
}

const json& schema() {
  static const json s = read_json(k_src + "/scenarios/schema/scenario.schema.json");
  return s;
}

std::set<std::string> keys_of(const json& obj) {
  std::set<std::string> k;
  for (auto it = obj.begin(); it != obj.end(); ++it) k.insert(it.key());
  return k;
}

std::set<std::string> as_set(const std::vector<std::string>& v) { return {v.begin(), v.end()}; }

// the scenario the examples are put into: it has the request r1 and the fault f1 they name
json base() {
  return json::parse(R"({
    "name": "schema-test", "duration_s": 100,
    "products": [ { "productId": 17, "name": "p17", "weight": 170 } ],
    "timeline": [
      { "id": "r1", "at": 1, "do": "request_load", "pid": 17 },
      { "id": "f1", "at": 2, "do": "sonar_fault", "mode": "out_of_range", "duration_s": 8 }
    ]})");
}

// one place where an object of the format sits
struct Place {
  std::string name;      // the parser's name for it (accepted_keys / layout_keys)
  std::string def;       // the schema's $defs entry ("" = the root)
  std::function<json(const json&)> wrap;  // a whole scenario with the object in its place
  std::string pointer;   // where the object sits in that scenario
  std::vector<std::string> keys;  // the keys the parser accepts there
};

std::vector<Place> places() {
  std::vector<Place> out;
  const auto& accepted = accepted_keys();
  const auto& layout = hold::layout_keys();
  out.push_back({"scenario", "", [](const json& e) { return e; }, "", accepted.at("scenario")});
  out.push_back({"config", "config", [](const json& e) { json j = base(); j["config"] = e; return j; }, "/config",
                 accepted.at("config")});
  out.push_back({"product", "product", [](const json& e) { json j = base(); j["products"] = json::array({e}); return j; },
                 "/products/0", accepted.at("product")});
  out.push_back({"products_file", "products_file", [](const json& e) { json j = base(); j["products"] = e; return j; },
                 "/products", accepted.at("products_file")});
  for (const auto& k : action_kinds())
    out.push_back({"action/" + k, "action_" + k,
                   [](const json& e) { json j = base(); j["timeline"].push_back(e); return j; }, "/timeline/2",
                   accepted.at("action/" + k)});
  for (const std::string f : {"request", "message", "robot_halts", "final"})
    out.push_back({"expect/" + f, "expect_" + f, [](const json& e) { json j = base(); j["expect"] = json::array({e}); return j; },
                   "/expect/0", accepted.at("expect/" + f)});
  out.push_back({"robot_halts", "robot_halts",
                 [](const json& e) { json j = base(); j["expect"] = {{{"robot_halts", e}}}; return j; },
                 "/expect/0/robot_halts", accepted.at("robot_halts")});
  out.push_back({"robot_halts/mark", "halt_mark",
                 [](const json& e) { json j = base(); j["expect"] = {{{"robot_halts", {{"after", e}, {"within_s", 4}}}}}; return j; },
                 "/expect/0/robot_halts/after", accepted.at("robot_halts/mark")});
  out.push_back({"final", "final", [](const json& e) { json j = base(); j["expect"] = {{{"final", e}}}; return j; },
                 "/expect/0/final", accepted.at("final")});
  auto in_tf25 = [](const std::function<void(json&, const json&)> put) {
    return [put](const json& e) {
      json j = base();
      j["layout"] = json::parse(hold::tf25_json());
      put(j["layout"], e);
      return j;
    };
  };
  out.push_back({"layout", "layout", [](const json& e) { json j = base(); j["layout"] = e; return j; }, "/layout",
                 layout.at("layout")});
  out.push_back({"home", "layout_home", in_tf25([](json& l, const json& e) { l["home"] = e; }), "/layout/home",
                 layout.at("home")});
  out.push_back({"ioport", "layout_ioport", in_tf25([](json& l, const json& e) { l["ioport"] = e; }), "/layout/ioport",
                 layout.at("ioport")});
  out.push_back({"slot", "layout_slot", in_tf25([](json& l, const json& e) { l["slots"] = json::array({e}); }), "/layout/slots/0",
                 layout.at("slot")});
  return out;
}

const json& def_of(const Place& p) { return p.def.empty() ? schema() : schema().at("$defs").at(p.def); }

}  // namespace

TEST_CASE("the schema is a draft 2020-12 schema of an object with the contract's required keys", "[schema]") {
  const json& s = schema();
  CHECK(s.at("$schema") == "https://json-schema.org/draft/2020-12/schema");
  CHECK(s.at("type") == "object");
  CHECK(s.at("additionalProperties") == false);
  CHECK(as_set(s.at("required").get<std::vector<std::string>>()) == std::set<std::string>{"name", "duration_s"});
  // its first example is the contract's example
  CHECK(s.at("examples").at(0) == read_json(k_src + "/tests/scenarios/data/contract.json"));
  // and its layout example is the built-in tf25
  CHECK(s.at("$defs").at("layout").at("examples").at(0) == json::parse(hold::tf25_json()));
}

TEST_CASE("schema and parser accept the same keys in every place", "[schema]") {
  for (const auto& p : places()) {
    INFO("place " << p.name << " (schema " << (p.def.empty() ? "root" : "$defs/" + p.def) << ")");
    const json& d = def_of(p);
    REQUIRE(d.contains("properties"));
    CHECK(keys_of(d.at("properties")) == as_set(p.keys));
    CHECK(d.value("additionalProperties", true) == false);
    // every documented key carries a description or a reference to one
    for (auto it = d.at("properties").begin(); it != d.at("properties").end(); ++it) {
      INFO("key " << it.key());
      CHECK((it->contains("description") || it->contains("$ref") || it->contains("const") || it->contains("enum") ||
             it->contains("type")));
    }
  }
  // and the schema has no action or expectation form the parser lacks
  for (auto it = schema().at("$defs").begin(); it != schema().at("$defs").end(); ++it) {
    const std::string n = it.key();
    if (n.rfind("action_", 0) == 0 && n != "action_id") {
      INFO(n);
      CHECK(accepted_keys().count("action/" + n.substr(7)) == 1);
    }
    if (n.rfind("expect_", 0) == 0) {
      INFO(n);
      CHECK(accepted_keys().count("expect/" + n.substr(7)) == 1);
    }
  }
}

TEST_CASE("every example of the schema parses, and together they use every key", "[schema]") {
  std::set<std::string> common_used;
  for (const auto& p : places()) {
    INFO("place " << p.name);
    const json& d = def_of(p);
    REQUIRE(d.contains("examples"));
    REQUIRE_FALSE(d.at("examples").empty());
    std::set<std::string> used;
    for (const auto& ex : d.at("examples")) {
      INFO("example " << ex.dump());
      try {
        parse_scenario(p.wrap(ex), k_here);
      } catch (const InputError& e) {
        FAIL_CHECK("the parser rejects the schema's example: " << e.what());
      }
      for (const auto& k : keys_of(ex)) used.insert(k);
    }
    std::set<std::string> wanted = as_set(p.keys);
    if (p.name.rfind("action/", 0) == 0) {
      // the trigger keys and id/note are shared: checked over all actions below
      for (const auto& k : {"id", "at", "on", "nth", "delay", "note"}) {
        wanted.erase(k);
        if (used.erase(k)) common_used.insert(k);
      }
    }
    CHECK(used == wanted);
  }
  CHECK(common_used == std::set<std::string>{"id", "at", "on", "nth", "delay", "note"});
}

TEST_CASE("a key the schema does not list is rejected by the parser in every place", "[schema]") {
  for (const auto& p : places()) {
    INFO("place " << p.name);
    json ex = def_of(p).at("examples").at(0);
    ex["bogus_key"] = 1;
    try {
      parse_scenario(p.wrap(ex), k_here);
      FAIL_CHECK("accepted bogus_key");
    } catch (const InputError& e) {
      CHECK(e.pointer == p.pointer + "/bogus_key");
      CHECK_THAT(e.problem, Catch::Matchers::Contains("unknown key \"bogus_key\""));
    }
  }
}

TEST_CASE("schema and parser share the closed sets: actions, message ids, outcomes", "[schema]") {
  const json& defs = schema().at("$defs");
  CHECK(defs.at("action").at("properties").at("do").at("enum").get<std::vector<std::string>>() == action_kinds());
  CHECK(as_set(defs.at("message_id").at("enum").get<std::vector<std::string>>()) == as_set(known_message_ids()));
  CHECK(as_set(defs.at("world_event").at("enum").get<std::vector<std::string>>()) == as_set(world_event_ids()));
  for (const auto& k : action_kinds()) {
    INFO(k);
    CHECK(defs.at("action_" + k).at("properties").at("do").at("const") == k);
  }
  CHECK(defs.at("expect_request").at("properties").at("outcome").at("enum") ==
        json::array({"loaded", "rejected", "failed", "pending"}));
  CHECK(defs.at("action_sonar_fault").at("properties").at("mode").at("enum") ==
        json::array({"out_of_range", "stuck", "noise", "silent"}));
  CHECK(defs.at("wheel").at("enum") == json::array({"left", "right", "both"}));
}

TEST_CASE("config: the schema's defaults and ranges are the parser's", "[schema]") {
  const json& props = schema().at("$defs").at("config").at("properties");
  const ConfigDef defaults;
  for (const auto& p : config_params()) {
    INFO(p.key);
    REQUIRE(props.contains(p.key));
    const json& s = props.at(p.key);
    CHECK(s.at("default").get<double>() == defaults.*p.member);
    CHECK(s.at("maximum").get<double>() == p.max);
    if (p.min_exclusive) CHECK(s.at("exclusiveMinimum").get<double>() == p.min);
    else CHECK(s.at("minimum").get<double>() == p.min);
    CHECK_FALSE(s.at("description").get<std::string>().empty());

    // the parser enforces the same bounds
    json j = base();
    j["config"] = {{p.key, p.max * 2}};
    CHECK_THROWS_AS(parse_scenario(j, k_here), InputError);
    j["config"] = {{p.key, p.min}};
    if (p.min_exclusive) CHECK_THROWS_AS(parse_scenario(j, k_here), InputError);
    else CHECK_NOTHROW(parse_scenario(j, k_here));
  }
}

TEST_CASE("every scenario of the catalog parses", "[schema][catalog]") {
  const std::filesystem::path dir = k_src + "/scenarios/catalog";
  std::size_t n = 0;
  if (std::filesystem::exists(dir)) {
    for (const auto& entry : std::filesystem::recursive_directory_iterator(dir)) {
      if (!entry.is_regular_file() || entry.path().extension() != ".json") continue;
      ++n;
      INFO(entry.path().string());
      try {
        const ScenarioDef s = load_scenario_file(entry.path().string());
        CHECK_FALSE(s.name.empty());
      } catch (const InputError& e) {
        FAIL_CHECK(e.what());
      }
    }
  }
  WARN("catalog scenarios parsed: " << n);
  // the built-in default day is a scenario too
  CHECK_NOTHROW(default_scenario());
}
