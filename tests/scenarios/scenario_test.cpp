// tests of scenarios/scenario.cpp: the contract's example parses to the right values, defaults,
// products files (JSON array, MongoDB JSON lines), layouts by name/file/inline, and bad inputs that
// each name their JSON pointer and say what is wrong.
#include <catch2/catch.hpp>
#include <chrono>

#include "scenarios/scenario.hpp"

using namespace cargotwin::scenarios;
using nlohmann::json;

namespace {

const std::string k_data = std::string(CARGOTWIN_SOURCE_DIR) + "/tests/scenarios/data";
// documents parsed "as if" they were a file in the data folder, so relative paths resolve there
const std::string k_here = k_data + "/inline.json";

// a small valid scenario the error tests break one piece at a time
json base() {
  return json::parse(R"({
    "name": "base",
    "duration_s": 100,
    "products": [ { "productId": 17, "name": "p17", "weight": 170 } ],
    "timeline": [
      { "id": "r1", "at": 1, "do": "request_load", "pid": 17 },
      { "id": "f1", "at": 2, "do": "sonar_fault", "mode": "out_of_range", "duration_s": 8 }
    ],
    "expect": []
  })");
}

json with_action(json a) {
  json j = base();
  j["timeline"] = json::array({a});
  return j;
}

json with_expect(json e) {
  json j = base();
  j["expect"] = json::array({e});
  return j;
}

// parse and expect an InputError at `pointer` whose message contains `fragment`
void expect_error(const json& j, const std::string& pointer, const std::string& fragment,
                  const std::string& file = k_here) {
  try {
    parse_scenario(j, k_here);
    FAIL("accepted a bad scenario; expected an error at " << pointer << ": " << fragment);
  } catch (const InputError& e) {
    INFO(e.what());
    CHECK(e.file == file);
    CHECK(e.pointer == pointer);
    CHECK_THAT(e.problem, Catch::Matchers::Contains(fragment));
  }
}

}  // namespace

TEST_CASE("the contract's example parses with the right values", "[scenario]") {
  const ScenarioDef s = load_scenario_file(k_data + "/contract.json");
  CHECK(s.name == "sonar-fault-while-carrying");
  CHECK(s.description == "free text");
  CHECK(s.seed == 7);
  CHECK(s.duration_s == 240);
  CHECK(s.stop_when_idle);
  CHECK(s.layout_source == "tf25");
  CHECK(s.layout.cols == 7);
  CHECK(s.config.max_load_kg == 500);
  CHECK(s.config.dfree_cm == 30);
  REQUIRE(s.products.size() == 1);
  CHECK(s.products[0] == ProductDef{17, "p17", 170});
  CHECK(s.products_file.empty());
  CHECK(s.source_text.find("sonar-fault-while-carrying") != std::string::npos);

  REQUIRE(s.timeline.size() == 3);
  const ActionDef& r1 = s.timeline[0];
  CHECK(r1.index == 0);
  CHECK(r1.id == "r1");
  CHECK(r1.kind == ActionKind::request_load);
  CHECK(r1.at_s == 1.0);
  CHECK_FALSE(r1.by_message());
  CHECK(r1.pid == 17);
  CHECK(r1.raw["do"] == "request_load");
  const ActionDef& d = s.timeline[1];
  CHECK(d.id.empty());
  CHECK(d.kind == ActionKind::deliver_container);
  CHECK(d.at_s == 3.0);
  CHECK(d.pid == 17);
  const ActionDef& f1 = s.timeline[2];
  CHECK(f1.kind == ActionKind::sonar_fault);
  CHECK(f1.by_message());
  CHECK_FALSE(f1.at_s);
  CHECK(f1.on == "move_product");
  CHECK(f1.nth == 1);
  CHECK(f1.delay_s == 6.0);
  CHECK(f1.mode == SonarFault::out_of_range);
  CHECK(f1.duration_s == 8.0);
  CHECK(s.action("f1") == &s.timeline[2]);
  CHECK(s.action("nope") == nullptr);
  CHECK(s.action("") == nullptr);

  REQUIRE(s.expect.size() == 5);
  CHECK(s.expect[0].kind == ExpectKind::request);
  CHECK(s.expect[0].request.request == "r1");
  CHECK(s.expect[0].request.outcome == Outcome::loaded);
  CHECK(s.expect[0].request.slot == "SLOT1");
  CHECK(s.expect[0].request.by_s == 120.0);
  CHECK_FALSE(s.expect[0].request.reason);
  CHECK(s.expect[1].kind == ExpectKind::message);
  CHECK(s.expect[1].message.message == "sonar_error");
  CHECK(s.expect[1].message.after == "f1");
  CHECK(s.expect[1].message.within_s == 3.5);
  CHECK_FALSE(s.expect[1].message.count);
  CHECK(s.expect[2].message.payload == "on");
  CHECK(s.expect[2].message.count == 1);
  CHECK(s.expect[3].kind == ExpectKind::robot_halts);
  CHECK(s.expect[3].halts.after == "sonar_error");
  CHECK(s.expect[3].halts.within_s == 1.0);
  CHECK(s.expect[3].halts.until == "problem_solved");
  CHECK(s.expect[4].kind == ExpectKind::final_state);
  const FinalExpect& f = s.expect[4].final;
  REQUIRE(f.slots.size() == 2);
  CHECK(f.slots.at("SLOT1") == 17);
  CHECK_FALSE(f.slots.at("SLOT2"));
  CHECK(f.load_kg == 170.0);
  CHECK(f.led == false);
  CHECK(f.robot_cell == GridCell{0, 0});
  CHECK(s.expect[4].index == 4);
}

TEST_CASE("defaults: seed, stop_when_idle, layout, config", "[scenario]") {
  const ScenarioDef s = parse_scenario(json::parse(R"({"name": "minimal", "duration_s": 10})"), "");
  CHECK(s.seed == 1);
  CHECK(s.stop_when_idle);
  CHECK(s.layout_source == "tf25");
  CHECK(s.layout.slots.size() == 5);
  CHECK(s.config.max_load_kg == 500);
  CHECK(s.config.dfree_cm == 30);
  CHECK(s.config.sonar_hz == 20);
  CHECK(s.config.physics_hz == 240);
  CHECK(s.config.trace_hz == 20);
  CHECK(s.config.floor_friction == 0.8);
  CHECK(s.config.controller_hz == 50);
  CHECK(s.config.product_timeout_s == 5);
  CHECK(s.products.empty());
  CHECK(s.timeline.empty());
  CHECK(s.expect.empty());

  json j = json::parse(R"({"name": "cfg", "duration_s": 10, "seed": 18446744073709551615, "stop_when_idle": false,
                           "config": {"max_load_kg": 1000, "physics_hz": 480, "floor_friction": 0.3, "product_timeout_s": 2}})");
  const ScenarioDef c = parse_scenario(j, "");
  CHECK(c.seed == 18446744073709551615ull);
  CHECK_FALSE(c.stop_when_idle);
  CHECK(c.config.max_load_kg == 1000);
  CHECK(c.config.physics_hz == 480);
  CHECK(c.config.floor_friction == 0.3);
  CHECK(c.config.product_timeout_s == 2);
  CHECK(c.config.dfree_cm == 30);  // untouched
}

TEST_CASE("the built-in default scenario is valid", "[scenario]") {
  const ScenarioDef s = default_scenario();
  CHECK_FALSE(s.name.empty());
  CHECK(s.duration_s > 0);
  CHECK(s.source_text == default_scenario_json());
}

TEST_CASE("every action kind parses with its parameters", "[scenario]") {
  json j = base();
  j["timeline"] = json::parse(R"([
    { "id": "r1", "at": 1, "do": "request_load", "pid": 12345 },
    { "on": "loadedProduct", "nth": 2, "delay": 0.5, "do": "deliver_container" },
    { "on": "container_trigger", "do": "remove_container", "note": "someone takes it" },
    { "at": 5, "do": "sonar_fault", "mode": "noise", "sigma_cm": 2.5, "duration_s": 4 },
    { "at": 6, "do": "sonar_fault", "mode": "stuck", "duration_s": 1 },
    { "at": 7, "do": "block_cell", "cell": [1, 2] },
    { "at": 8, "do": "block_cell", "cell": [6, 4], "duration_s": 15 },
    { "at": 9, "do": "wheel_slip", "wheel": "left", "friction": 0.1, "duration_s": 3 },
    { "at": 10, "do": "motor_fault", "wheel": "right", "torque_scale": 0, "duration_s": 2 },
    { "at": 11, "do": "push_robot", "impulse": [5, -2.5] },
    { "at": 0, "do": "create_product", "product": { "productId": 5, "name": "p5", "weight": 50 } },
    { "at": 12, "do": "deliver_container", "pid": 5 },
    { "at": 13, "do": "delete_product", "pid": 17 },
    { "at": 14, "do": "productservice_outage", "duration_s": 30 }
  ])");
  const ScenarioDef s = parse_scenario(j, k_here);
  REQUIRE(s.timeline.size() == 14);
  const auto& t = s.timeline;
  CHECK(t[0].pid == 12345);
  CHECK(t[1].on == "loadedProduct");
  CHECK(t[1].nth == 2);
  CHECK(t[1].delay_s == 0.5);
  CHECK_FALSE(t[1].pid);
  CHECK(t[2].kind == ActionKind::remove_container);
  CHECK(t[2].note == "someone takes it");
  CHECK(t[3].mode == SonarFault::noise);
  CHECK(t[3].sigma_cm == 2.5);
  CHECK(t[4].mode == SonarFault::stuck);
  CHECK(t[5].cell == GridCell{1, 2});
  CHECK_FALSE(t[5].duration_s);  // for good
  CHECK(t[6].duration_s == 15.0);
  CHECK(t[7].wheel == Wheel::left);
  CHECK(t[7].friction == 0.1);
  CHECK(t[8].wheel == Wheel::right);
  CHECK(t[8].torque_scale == 0.0);
  CHECK(t[9].impulse == std::array<double, 2>{5, -2.5});
  CHECK(t[10].product == ProductDef{5, "p5", 50});
  CHECK(t[11].pid == 5);
  CHECK(t[12].kind == ActionKind::delete_product);
  CHECK(t[13].kind == ActionKind::productservice_outage);
  CHECK(t[13].duration_s == 30.0);
  CHECK(to_string(t[13].kind) == std::string("productservice_outage"));
}

TEST_CASE("message expectations: counts, windows, after", "[scenario]") {
  json j = base();
  j["expect"] = json::parse(R"([
    { "message": "slot_changed", "payload": "SLOT1,occupied", "min_count": 1, "max_count": 3, "between_s": [10, 50] },
    { "message": "stop", "count": 0, "note": "never stopped" },
    { "message": "sonar_error", "after": "f1" },
    { "request": "r1", "outcome": "rejected", "reason": "overweight", "by_s": 5 },
    { "request": "r1", "outcome": "failed", "reason": "blocked", "slot": "SLOT2" },
    { "request": "r1", "outcome": "pending", "reason": "waiting for the container" },
    { "robot_halts": { "after": "sonar_error", "within_s": 0.5 } },
    { "final": { "led": "on" } }
  ])");
  const ScenarioDef s = parse_scenario(j, k_here);
  const auto& e = s.expect;
  CHECK(e[0].message.min_count == 1);
  CHECK(e[0].message.max_count == 3);
  CHECK(e[0].message.between_s == std::array<double, 2>{10, 50});
  CHECK(e[1].message.count == 0);
  CHECK(e[1].note == "never stopped");
  CHECK(e[2].message.after == "f1");
  CHECK_FALSE(e[2].message.within_s);
  CHECK(e[3].request.reason == "overweight");
  CHECK(e[3].request.by_s == 5.0);
  CHECK(e[4].request.slot == "SLOT2");
  CHECK(e[5].request.reason == "waiting for the container");
  CHECK(e[6].halts.until.empty());
  CHECK(e[7].final.led == true);
  CHECK(e[7].final.slots.empty());
}

TEST_CASE("products from files: a JSON array and the MongoDB JSON lines", "[scenario][products]") {
  const std::vector<ProductDef> expected = {{17, "p17", 170}, {42, "crate of bolts", 120.5}, {99, "anchor", 600}};
  json j = base();
  j["products"] = {{"file", "products.json"}};
  const ScenarioDef a = parse_scenario(j, k_here);
  CHECK(a.products == expected);
  CHECK(a.products_file == k_data + "/products.json");

  j["products"] = {{"file", "products.jsonl"}};
  const ScenarioDef b = parse_scenario(j, k_here);
  CHECK(b.products == expected);

  CHECK(load_products_file(k_data + "/products.jsonl") == expected);
  CHECK(to_json(expected[1]) == json::parse(R"({"productId": 42, "name": "crate of bolts", "weight": 120.5})"));
}

TEST_CASE("layouts by file and inline", "[scenario][layout]") {
  json j = json::parse(R"({"name": "small", "duration_s": 10, "layout": "small_layout.json",
                           "timeline": [{"at": 1, "do": "block_cell", "cell": [3, 1]}],
                           "expect": [{"final": {"slots": {"SLOT1": null}, "robot_cell": [0, 1]}}]})");
  const ScenarioDef s = parse_scenario(j, k_here);
  CHECK(s.layout_source == k_data + "/small_layout.json");
  CHECK(s.layout.cols == 4);
  CHECK(s.layout.rows == 3);
  CHECK(s.layout.name == "small_layout");

  j["layout"] = json::parse(R"({"name": "inl", "map": ["r1X1", "1111", "XXXX"],
      "ioport": {"cell": [0, 2], "pickup": [0, 1]},
      "slots": [{"name": "SLOT1", "cell": [2, 0], "pose": [2, 1], "facing": "up"}]})");
  const ScenarioDef t = parse_scenario(j, k_here);
  CHECK(t.layout_source == "inline");
  CHECK(t.layout.name == "inl");
  // the same block_cell is outside a smaller grid
  j["layout"] = "tf25";
  j["timeline"][0]["cell"] = {7, 1};
  expect_error(j, "/timeline/0/cell", "outside the 7 x 6 grid");
}

TEST_CASE("invalid top level and config", "[scenario][errors]") {
  json j;
  SECTION("missing name") {
    j = base();
    j.erase("name");
    expect_error(j, "", "missing required key \"name\"");
  }
  SECTION("name of the wrong type") {
    j = base();
    j["name"] = 5;
    expect_error(j, "/name", "must be a non-empty string, got 5");
  }
  SECTION("name that is not a folder name") {
    j = base();
    j["name"] = "a/b";
    expect_error(j, "/name", "has the character '/'");
  }
  SECTION("missing duration_s") {
    j = base();
    j.erase("duration_s");
    expect_error(j, "", "missing required key \"duration_s\"");
  }
  SECTION("duration_s must be > 0") {
    j = base();
    j["duration_s"] = 0;
    expect_error(j, "/duration_s", "must be a number > 0");
  }
  SECTION("negative seed") {
    j = base();
    j["seed"] = -1;
    expect_error(j, "/seed", "must be an integer >= 0, got -1");
  }
  SECTION("fractional seed") {
    j = base();
    j["seed"] = 1.5;
    expect_error(j, "/seed", "must be an integer");
  }
  SECTION("stop_when_idle not a boolean") {
    j = base();
    j["stop_when_idle"] = "yes";
    expect_error(j, "/stop_when_idle", "must be true or false, got \"yes\"");
  }
  SECTION("unknown top-level key with a hint") {
    j = base();
    j["timline"] = json::array();
    expect_error(j, "/timline", "unknown key \"timline\" (did you mean \"timeline\"?)");
  }
  SECTION("unknown config key with a hint") {
    j = base();
    j["config"] = {{"max_load", 300}};
    expect_error(j, "/config/max_load", "did you mean \"max_load_kg\"?");
  }
  SECTION("config value out of range") {
    j = base();
    j["config"] = {{"dfree_cm", -3}};
    expect_error(j, "/config/dfree_cm", "must be a number > 0 and <= 500, got -3");
  }
  SECTION("config value of the wrong type") {
    j = base();
    j["config"] = {{"sonar_hz", "fast"}};
    expect_error(j, "/config/sonar_hz", "got \"fast\"");
  }
  SECTION("a rate faster than physics") {
    j = base();
    j["config"] = {{"trace_hz", 500}};
    expect_error(j, "/config/trace_hz", "faster than physics_hz = 240 Hz");
  }
  SECTION("unknown built-in layout") {
    j = base();
    j["layout"] = "tf52";
    expect_error(j, "/layout", "did you mean \"tf25\"?");
  }
  SECTION("layout file not found") {
    j = base();
    j["layout"] = "layouts/nowhere.json";
    expect_error(j, "/layout", "no layout file " + k_data + "/layouts/nowhere.json");
  }
  SECTION("bad inline layout") {
    j = base();
    j["layout"] = json::parse(cargotwin::hold::tf25_json());
    j["layout"]["slots"][0]["cell"] = {1, 2};
    expect_error(j, "/layout/slots/0/cell", "must be an obstacle");
  }
  SECTION("layout of the wrong type") {
    j = base();
    j["layout"] = 25;
    expect_error(j, "/layout", "must be a non-empty string");
  }
}

TEST_CASE("invalid products", "[scenario][errors][products]") {
  json j = base();
  SECTION("duplicate productId") {
    j["products"] = json::parse(R"([{"productId": 17, "name": "a", "weight": 1}, {"productId": 17, "name": "b", "weight": 2}])");
    expect_error(j, "/products/1/productId", "duplicate productId 17 (first at /products/0)");
  }
  SECTION("weight must be > 0") {
    j["products"][0]["weight"] = 0;
    expect_error(j, "/products/0/weight", "must be a number > 0");
  }
  SECTION("productId must be an integer > 0") {
    j["products"][0]["productId"] = 0;
    expect_error(j, "/products/0/productId", "must be an integer >= 1");
  }
  SECTION("missing name") {
    j["products"][0].erase("name");
    expect_error(j, "/products/0", "missing required key \"name\"");
  }
  SECTION("unknown product key") {
    j["products"][0]["wieght"] = 3;
    expect_error(j, "/products/0/wieght", "did you mean \"weight\"?");
  }
  SECTION("products file not found") {
    j["products"] = {{"file", "missing.jsonl"}};
    expect_error(j, "/products/file", "products file not found: " + k_data + "/missing.jsonl");
  }
  SECTION("products object without file") {
    j["products"] = {{"fil", "products.json"}};
    expect_error(j, "/products/fil", "did you mean \"file\"?");
  }
  SECTION("duplicate PID in a MongoDB export") {
    j["products"] = {{"file", "products_dup.jsonl"}};
    expect_error(j, "/jsonRep/productId", "duplicate productId 17", k_data + "/products_dup.jsonl:3");
  }
  SECTION("bad weight in a MongoDB export names the line") {
    j["products"] = {{"file", "products_bad.jsonl"}};
    expect_error(j, "/jsonRep/weight", "must be a number > 0", k_data + "/products_bad.jsonl:2");
  }
  SECTION("products of the wrong type") {
    j["products"] = "products.json";
    expect_error(j, "/products", "must be an array of products or {\"file\": PATH}");
  }
}

TEST_CASE("invalid timeline actions", "[scenario][errors][timeline]") {
  SECTION("at of the wrong type") {
    expect_error(with_action({{"at", "soon"}, {"do", "remove_container"}}), "/timeline/0/at",
                 "must be a number >= 0, got \"soon\"");
  }
  SECTION("negative at") {
    expect_error(with_action({{"at", -1}, {"do", "remove_container"}}), "/timeline/0/at", "must be a number >= 0");
  }
  SECTION("at after the end of the run") {
    expect_error(with_action({{"at", 101}, {"do", "remove_container"}}), "/timeline/0/at", "after the end of the run");
  }
  SECTION("both at and on") {
    expect_error(with_action({{"at", 1}, {"on", "stop"}, {"do", "remove_container"}}), "/timeline/0",
                 "has both \"at\" and \"on\"");
  }
  SECTION("neither at nor on") {
    expect_error(with_action({{"do", "remove_container"}}), "/timeline/0", "has no trigger");
  }
  SECTION("missing do") {
    expect_error(with_action({{"at", 1}}), "/timeline/0", "missing required key \"do\"");
  }
  SECTION("unknown do with a hint") {
    expect_error(with_action({{"at", 1}, {"do", "sonar_falt"}}), "/timeline/0/do",
                 "unknown action \"sonar_falt\" (did you mean \"sonar_fault\"?)");
  }
  SECTION("a parameter of another action") {
    expect_error(with_action({{"at", 1}, {"do", "request_load"}, {"pid", 17}, {"mode", "stuck"}}), "/timeline/0/mode",
                 "\"mode\" is a parameter of do \"sonar_fault\", not of \"request_load\"");
  }
  SECTION("a misspelt parameter with a hint") {
    expect_error(with_action({{"at", 1}, {"do", "request_load"}, {"pdi", 17}}), "/timeline/0/pdi",
                 "unknown key \"pdi\" for do \"request_load\" (did you mean \"pid\"?); allowed: id, do, at, on, nth, delay, note, pid");
  }
  SECTION("unknown trigger message with a hint") {
    expect_error(with_action({{"on", "sonar_eror"}, {"do", "remove_container"}}), "/timeline/0/on",
                 "did you mean \"sonar_error\"?");
  }
  SECTION("a misspelt world event gets the hint too") {
    expect_error(with_action({{"on", "container_stord"}, {"do", "remove_container"}}), "/timeline/0/on",
                 "did you mean \"container_stored\"?");
  }
  SECTION("a world event is not a message id: no expectation counts it") {
    expect_error(with_expect({{"message", "container_stored"}}), "/expect/0/message", "unknown message id");
  }
  SECTION("nth must be >= 1") {
    expect_error(with_action({{"on", "stop"}, {"nth", 0}, {"do", "remove_container"}}), "/timeline/0/nth",
                 "must be an integer >= 1");
  }
  SECTION("nth with at") {
    expect_error(with_action({{"at", 1}, {"nth", 2}, {"do", "remove_container"}}), "/timeline/0/nth",
                 "applies only to an action triggered by \"on\"");
  }
  SECTION("negative delay") {
    expect_error(with_action({{"on", "stop"}, {"delay", -2}, {"do", "remove_container"}}), "/timeline/0/delay",
                 "must be a number >= 0");
  }
  SECTION("request_load without pid") {
    expect_error(with_action({{"at", 1}, {"do", "request_load"}}), "/timeline/0", "missing required key \"pid\"");
  }
  SECTION("pid of the wrong type") {
    expect_error(with_action({{"at", 1}, {"do", "request_load"}, {"pid", "17"}}), "/timeline/0/pid",
                 "must be an integer");
  }
  SECTION("a container of an unknown product") {
    expect_error(with_action({{"at", 1}, {"do", "deliver_container"}, {"pid", 99}}), "/timeline/0/pid",
                 "no product 99 in /products");
  }
  SECTION("unknown sonar mode") {
    expect_error(with_action({{"at", 1}, {"do", "sonar_fault"}, {"mode", "broken"}, {"duration_s", 1}}),
                 "/timeline/0/mode", "allowed: out_of_range, stuck, noise, silent");
  }
  SECTION("noise needs sigma_cm") {
    expect_error(with_action({{"at", 1}, {"do", "sonar_fault"}, {"mode", "noise"}, {"duration_s", 1}}), "/timeline/0",
                 "missing required key \"sigma_cm\"");
  }
  SECTION("sigma_cm only with noise") {
    expect_error(with_action({{"at", 1}, {"do", "sonar_fault"}, {"mode", "stuck"}, {"sigma_cm", 2}, {"duration_s", 1}}),
                 "/timeline/0/sigma_cm", "applies only to mode \"noise\"");
  }
  SECTION("sonar_fault needs duration_s") {
    expect_error(with_action({{"at", 1}, {"do", "sonar_fault"}, {"mode", "silent"}}), "/timeline/0",
                 "missing required key \"duration_s\"");
  }
  SECTION("block_cell outside the grid") {
    expect_error(with_action({{"at", 1}, {"do", "block_cell"}, {"cell", {7, 0}}}), "/timeline/0/cell",
                 "cell [7, 0] is outside the 7 x 6 grid");
  }
  SECTION("block_cell cell of the wrong shape") {
    expect_error(with_action({{"at", 1}, {"do", "block_cell"}, {"cell", "A1"}}), "/timeline/0/cell",
                 "must be a cell [x, y]");
  }
  SECTION("unknown wheel") {
    expect_error(with_action({{"at", 1}, {"do", "wheel_slip"}, {"wheel", "middle"}, {"friction", 0.1}, {"duration_s", 1}}),
                 "/timeline/0/wheel", "allowed: left, right, both");
  }
  SECTION("torque_scale above 1") {
    expect_error(with_action({{"at", 1}, {"do", "motor_fault"}, {"wheel", "left"}, {"torque_scale", 2}, {"duration_s", 1}}),
                 "/timeline/0/torque_scale", "<= 1");
  }
  SECTION("impulse of the wrong shape") {
    expect_error(with_action({{"at", 1}, {"do", "push_robot"}, {"impulse", {1}}}), "/timeline/0/impulse",
                 "must be [ix, iy]");
  }
  SECTION("create_product with a bad product") {
    expect_error(with_action({{"at", 1}, {"do", "create_product"}, {"product", {{"productId", 3}, {"name", "x"}}}}),
                 "/timeline/0/product", "missing required key \"weight\"");
  }
  SECTION("duplicate action ids") {
    json j = base();
    j["timeline"][1]["id"] = "r1";
    expect_error(j, "/timeline/1/id", "duplicate action id \"r1\" (first at /timeline/0)");
  }
  SECTION("timeline of the wrong type") {
    json j = base();
    j["timeline"] = {{"at", 1}};
    expect_error(j, "/timeline", "must be an array of actions");
  }
}

TEST_CASE("invalid expectations", "[scenario][errors][expect]") {
  SECTION("after names an unknown action") {
    expect_error(with_expect({{"message", "sonar_error"}, {"after", "f2"}, {"within_s", 1}}), "/expect/0/after",
                 "no action in /timeline has id \"f2\" (did you mean \"f1\"?)");
  }
  SECTION("request names an action that is not a request_load") {
    expect_error(with_expect({{"request", "f1"}, {"outcome", "loaded"}}), "/expect/0/request",
                 "action \"f1\" is a sonar_fault, not a request_load; allowed: r1");
  }
  SECTION("request names an unknown action") {
    expect_error(with_expect({{"request", "r2"}, {"outcome", "loaded"}}), "/expect/0/request",
                 "no request_load action in /timeline has id \"r2\"");
  }
  SECTION("unknown outcome") {
    expect_error(with_expect({{"request", "r1"}, {"outcome", "done"}}), "/expect/0/outcome",
                 "allowed: loaded, rejected, failed, pending");
  }
  SECTION("unknown rejection reason with a hint") {
    expect_error(with_expect({{"request", "r1"}, {"outcome", "rejected"}, {"reason", "overweigth"}}), "/expect/0/reason",
                 "did you mean \"overweight\"?");
  }
  SECTION("a loaded request has no reason") {
    expect_error(with_expect({{"request", "r1"}, {"outcome", "loaded"}, {"reason", "x"}}), "/expect/0/reason",
                 "a loaded request has no reason");
  }
  SECTION("unknown slot with a hint") {
    expect_error(with_expect({{"request", "r1"}, {"outcome", "loaded"}, {"slot", "SLOT9"}}), "/expect/0/slot",
                 "no slot \"SLOT9\" in layout \"tf25\"");
  }
  SECTION("the permanently full slot") {
    expect_error(with_expect({{"request", "r1"}, {"outcome", "loaded"}, {"slot", "SLOT5"}}), "/expect/0/slot",
                 "SLOT5 is permanently full");
  }
  SECTION("by_s of the wrong type") {
    expect_error(with_expect({{"request", "r1"}, {"outcome", "loaded"}, {"by_s", "later"}}), "/expect/0/by_s",
                 "must be a number >= 0, got \"later\"");
  }
  SECTION("two forms at once") {
    expect_error(with_expect({{"request", "r1"}, {"outcome", "loaded"}, {"message", "stop"}}), "/expect/0",
                 "has both \"request\" and \"message\"");
  }
  SECTION("a misspelt form") {
    expect_error(with_expect({{"mesage", "stop"}}), "/expect/0/mesage", "did you mean \"message\"?");
  }
  SECTION("an unknown key in a message expectation") {
    expect_error(with_expect({{"message", "stop"}, {"cuont", 1}}), "/expect/0/cuont", "did you mean \"count\"?");
  }
  SECTION("unknown message id") {
    expect_error(with_expect({{"message", "led_change"}}), "/expect/0/message", "did you mean \"led_changed\"?");
  }
  SECTION("count with min_count") {
    expect_error(with_expect({{"message", "stop"}, {"count", 1}, {"min_count", 1}}), "/expect/0/min_count",
                 "\"count\" and \"min_count\" together");
  }
  SECTION("min_count above max_count") {
    expect_error(with_expect({{"message", "stop"}, {"min_count", 3}, {"max_count", 1}}), "/expect/0/max_count",
                 "allowed: min_count <= max_count");
  }
  SECTION("within_s without after") {
    expect_error(with_expect({{"message", "stop"}, {"within_s", 1}}), "/expect/0/within_s", "needs \"after\"");
  }
  SECTION("a reversed window") {
    expect_error(with_expect({{"message", "stop"}, {"between_s", {20, 10}}}), "/expect/0/between_s",
                 "ends before it starts");
  }
  SECTION("the payload with its functor") {
    expect_error(with_expect({{"message", "led_changed"}, {"payload", "led_changed(on)"}}), "/expect/0/payload",
                 "write \"on\", not \"led_changed(on)\"");
  }
  SECTION("robot_halts without within_s") {
    expect_error(with_expect({{"robot_halts", {{"after", "sonar_error"}}}}), "/expect/0/robot_halts",
                 "missing required key \"within_s\"");
  }
  SECTION("robot_halts with a misspelt key") {
    expect_error(with_expect({{"robot_halts", {{"after", "sonar_error"}, {"within_s", 1}, {"untill", "resume"}}}}),
                 "/expect/0/robot_halts/untill", "did you mean \"until\"?");
  }
  SECTION("final robot_cell outside the grid") {
    expect_error(with_expect({{"final", {{"robot_cell", {0, 6}}}}}), "/expect/0/final/robot_cell",
                 "outside the 7 x 6 grid");
  }
  SECTION("final robot_cell in an obstacle") {
    expect_error(with_expect({{"final", {{"robot_cell", {2, 1}}}}}), "/expect/0/final/robot_cell", "is an obstacle");
  }
  SECTION("final slot not in the layout") {
    expect_error(with_expect({{"final", {{"slots", {{"SLOT7", 17}}}}}}), "/expect/0/final/slots/SLOT7",
                 "no slot \"SLOT7\"");
  }
  SECTION("final slot value of the wrong type") {
    expect_error(with_expect({{"final", {{"slots", {{"SLOT1", "p17"}}}}}}), "/expect/0/final/slots/SLOT1",
                 "must be an integer >= 1");
  }
  SECTION("final led") {
    expect_error(with_expect({{"final", {{"led", "dim"}}}}), "/expect/0/final/led", "allowed: on, off");
  }
  SECTION("an empty final") {
    expect_error(with_expect({{"final", json::object()}}), "/expect/0/final", "checks nothing");
  }
  SECTION("an unknown final key") {
    expect_error(with_expect({{"final", {{"load", 170}}}}), "/expect/0/final/load", "did you mean \"load_kg\"?");
  }
}

TEST_CASE("scenario files: syntax errors and repeated keys", "[scenario][errors]") {
  SECTION("a syntax error has line and column") {
    try {
      load_scenario_file(k_data + "/broken.json");
      FAIL("accepted broken JSON");
    } catch (const InputError& e) {
      CHECK(e.file == k_data + "/broken.json");
      CHECK_THAT(e.problem, Catch::Matchers::Contains("invalid JSON at line 6, column 5"));
    }
  }
  SECTION("a repeated key is an error") {
    try {
      load_scenario_file(k_data + "/duplicate_key.json");
      FAIL("accepted a repeated key");
    } catch (const InputError& e) {
      CHECK(e.pointer == "/timeline/0/at");
      CHECK_THAT(e.problem, Catch::Matchers::Contains("appears twice"));
    }
  }
  SECTION("a missing scenario file") {
    try {
      load_scenario_file(k_data + "/nothing_here.json");
      FAIL("accepted a missing file");
    } catch (const InputError& e) {
      CHECK_THAT(e.problem, Catch::Matchers::Contains("file not found"));
    }
  }
  SECTION("the error text is file: pointer: problem") {
    try {
      parse_scenario(with_action({{"at", "soon"}, {"do", "remove_container"}}), "day.json");
      FAIL("accepted a bad at");
    } catch (const InputError& e) {
      CHECK(std::string(e.what()) == "day.json: /timeline/0/at: must be a number >= 0, got \"soon\"");
    }
  }
}

TEST_CASE("hostile input: lists of inhuman length, a catalog of 200000 products", "[scenario][errors][hostile]") {
  json j = base();
  j["timeline"] = json::array();
  for (int i = 0; i < 10001; ++i) j["timeline"].push_back({{"at", 1}, {"do", "remove_container"}});
  expect_error(j, "/timeline", "has 10001 entries; allowed: at most 10000 actions");
  j = base();
  j["expect"] = json::array();
  for (int i = 0; i < 10001; ++i) j["expect"].push_back({{"message", "loadedProduct"}});
  expect_error(j, "/expect", "has 10001 entries; allowed: at most 10000 expectations");

  // a products file of 200000 products parses in moments (the duplicate check is not pairwise),
  // and a duplicate at its end is still found
  std::string text = "[";
  for (int i = 1; i <= 200000; ++i) text += (i > 1 ? "," : "") + std::string("{\"productId\":") + std::to_string(i) + ",\"name\":\"p\",\"weight\":1}";
  const auto t0 = std::chrono::steady_clock::now();
  CHECK(parse_products_text(text + "]", "many.json").size() == 200000);
  CHECK(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < 20);
  try {
    parse_products_text(text + ",{\"productId\":7,\"name\":\"again\",\"weight\":2}]", "many.json");
    FAIL("accepted a duplicate productId");
  } catch (const InputError& e) {
    CHECK(e.pointer == "/200000/productId");
    CHECK_THAT(e.problem, Catch::Matchers::Contains("duplicate productId 7 (first at many.json /6)"));
  }
}

TEST_CASE("physical sense: PIDs > 0, blocks on free cells, times not before their trigger", "[scenario][errors]") {
  expect_error(with_action({{"at", 1}, {"do", "request_load"}, {"pid", 0}}), "/timeline/0/pid", "must be an integer >= 1");
  expect_error(with_action({{"at", 1}, {"do", "block_cell"}, {"cell", {4, 2}}}), "/timeline/0/cell", "is already an obstacle");
  CHECK_NOTHROW(parse_scenario(with_action({{"at", 1}, {"do", "block_cell"}, {"cell", {1, 2}}}), k_here));
  // r1 is sent at 1 s, f1 fires at 2 s
  expect_error(with_expect({{"request", "r1"}, {"outcome", "rejected"}, {"by_s", 0.5}}), "/expect/0/by_s",
               "0.5 s is before request \"r1\" is sent (at 1 s); allowed: by_s >= 1");
  CHECK_NOTHROW(parse_scenario(with_expect({{"request", "r1"}, {"outcome", "rejected"}, {"by_s", 1}}), k_here));
  expect_error(with_expect({{"message", "sonar_error"}, {"after", "f1"}, {"between_s", {0, 1.5}}}), "/expect/0/between_s",
               "before action \"f1\" fires (at 2 s); allowed: B >= 2");
  CHECK_NOTHROW(parse_scenario(with_expect({{"message", "sonar_error"}, {"after", "f1"}, {"between_s", {0, 6}}}), k_here));
}
