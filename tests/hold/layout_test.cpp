// tests of hold/layout.cpp: the built-in tf25 layout, layout files, and every validation rule
// (each bad input names the right JSON pointer and says what is wrong).
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "hold/layout.hpp"

using namespace cargotwin::hold;
using nlohmann::json;

namespace {

json tf25() { return json::parse(tf25_json()); }

// parse and expect an InputError at `pointer` whose message contains `fragment`
void expect_error(const json& j, const std::string& pointer, const std::string& fragment,
                  const std::string& prefix = "") {
  try {
    parse_layout(j, "test.json", prefix);
    FAIL("accepted a bad layout; expected an error at " << pointer << ": " << fragment);
  } catch (const InputError& e) {
    INFO(e.what());
    CHECK(e.file == "test.json");
    CHECK(e.pointer == pointer);
    CHECK_THAT(e.problem, Catch::Matchers::Contains(fragment));
  }
}

std::string temp_file(const std::string& name, const std::string& text) {
  const auto p = std::filesystem::temp_directory_path() / ("cargotwin_layout_test_" + name);
  std::ofstream(p) << text;
  return p.string();
}

}  // namespace

TEST_CASE("tf25 is the layout of the contract", "[layout]") {
  const LayoutDef l = builtin_layout("tf25");
  CHECK(l.name == "tf25");
  CHECK(l.cell_m == 0.5);
  CHECK(l.cols == 7);
  CHECK(l.rows == 6);
  CHECK(l.map == std::vector<std::string>{"r111111", "11XX111", "1111X11", "11XX111", "1111111", "XXXXXXX"});
  CHECK(l.home == GridCell{0, 0});
  CHECK(l.home_facing == Dir::down);
  CHECK(l.ioport_cell == GridCell{0, 5});
  CHECK(l.ioport_pickup == GridCell{0, 4});
  CHECK(l.ioport_facing == Dir::down);
  REQUIRE(l.slots.size() == 5);
  const std::vector<std::tuple<std::string, GridCell, GridCell, Dir>> expected = {
      {"SLOT1", {2, 1}, {1, 1}, Dir::right},
      {"SLOT2", {3, 1}, {4, 1}, Dir::left},
      {"SLOT3", {2, 3}, {1, 3}, Dir::right},
      {"SLOT4", {3, 3}, {4, 3}, Dir::left}};
  for (std::size_t i = 0; i < expected.size(); ++i) {
    const auto& [name, box, pose, facing] = expected[i];
    CHECK(l.slots[i].name == name);
    CHECK(l.slots[i].cell == box);
    REQUIRE(l.slots[i].pose);
    CHECK(*l.slots[i].pose == pose);
    CHECK(l.slots[i].facing == facing);
    CHECK_FALSE(l.slots[i].permanently_full);
  }
  CHECK(l.slots[4].name == "SLOT5");
  CHECK(l.slots[4].cell == GridCell{4, 2});
  CHECK(l.slots[4].permanently_full);
  CHECK_FALSE(l.slots[4].pose);
  CHECK(is_builtin_layout("tf25"));
  CHECK_FALSE(is_builtin_layout("tf26"));
}

TEST_CASE("layout_json writes a layout document that parses back to the same layout", "[layout]") {
  CHECK(layout_json(builtin_layout("tf25")) == tf25());
  json j = tf25();
  j["map"][0] = "1111111";
  j["home"] = {{"cell", {6, 4}}, {"facing", "up"}};
  const LayoutDef a = parse_layout(j, "t.json", "");
  const LayoutDef b = parse_layout(layout_json(a), "t.json", "");
  CHECK(b.map == a.map);
  CHECK(b.home == GridCell{6, 4});
  CHECK(b.home_facing == Dir::up);
  CHECK(layout_json(b) == layout_json(a));
}

TEST_CASE("grid queries: inside, free, slot", "[layout]") {
  const LayoutDef l = builtin_layout("tf25");
  CHECK(l.inside({0, 0}));
  CHECK(l.inside({6, 5}));
  CHECK_FALSE(l.inside({7, 0}));
  CHECK_FALSE(l.inside({0, 6}));
  CHECK_FALSE(l.inside({-1, 0}));
  CHECK(l.free({0, 0}));
  CHECK(l.free({1, 1}));
  CHECK_FALSE(l.free({2, 1}));   // SLOT1's box
  CHECK_FALSE(l.free({0, 5}));   // the wall row
  CHECK_FALSE(l.free({9, 9}));   // outside is never free
  REQUIRE(l.slot("SLOT3") != nullptr);
  CHECK(l.slot("SLOT3")->cell == GridCell{2, 3});
  CHECK(l.slot("SLOT9") == nullptr);
}

TEST_CASE("headings convert both ways", "[layout]") {
  for (Dir h : {Dir::up, Dir::down, Dir::left, Dir::right})
    CHECK(dir_from_string(to_string(h)) == h);
  CHECK_FALSE(dir_from_string("north"));
  CHECK_FALSE(dir_from_string("Up"));
}

TEST_CASE("scenarios/layouts/tf25.json is the built-in layout", "[layout]") {
  const std::string path = std::string(CARGOTWIN_SOURCE_DIR) + "/scenarios/layouts/tf25.json";
  std::ifstream in(path);
  REQUIRE(in);
  CHECK(json::parse(in) == tf25());
  const LayoutDef f = load_layout_file(path);
  const LayoutDef b = builtin_layout("tf25");
  CHECK(f.map == b.map);
  CHECK(f.slots.size() == b.slots.size());
  CHECK(f.name == "tf25");
}

TEST_CASE("map rows ignore commas and spaces; home may come from the 'r'", "[layout]") {
  json j = tf25();
  j["map"] = {"r, 1, 1, 1, 1, 1, 1", "1 1 X X 1 1 1", "1111X11", "11XX111", "1111111", "X,X,X,X,X,X,X"};
  j.erase("home");
  const LayoutDef l = parse_layout(j, "t.json", "");
  CHECK(l.cols == 7);
  CHECK(l.map[0] == "r111111");
  CHECK(l.map[5] == "XXXXXXX");
  CHECK(l.home == GridCell{0, 0});
  CHECK(l.home_facing == Dir::down);
}

TEST_CASE("a map without 'r' takes home from \"home\" and marks it", "[layout]") {
  json j = tf25();
  j["map"][0] = "1111111";
  j["home"] = {{"cell", {6, 0}}, {"facing", "left"}};
  const LayoutDef l = parse_layout(j, "t.json", "");
  CHECK(l.home == GridCell{6, 0});
  CHECK(l.home_facing == Dir::left);
  CHECK(l.map[0] == "111111r");
}

TEST_CASE("another layout works by data alone", "[layout]") {
  const json j = json::parse(R"({
    "name": "long", "cell_m": 0.4,
    "map": ["11111111r", "1X1X1X111", "111111111", "XXXXXXX1X"],
    "ioport": {"cell": [7, 3], "pickup": [7, 2]},
    "slots": [
      {"name": "A", "cell": [1, 1], "pose": [1, 2], "facing": "up"},
      {"name": "B", "cell": [3, 1], "pose": [3, 0], "facing": "down"},
      {"name": "C", "cell": [5, 1], "pose": [6, 1], "facing": "left"}
    ]})");
  const LayoutDef l = parse_layout(j, "long.json", "");
  CHECK(l.cols == 9);
  CHECK(l.rows == 4);
  CHECK(l.home == GridCell{8, 0});
  CHECK(l.ioport_facing == Dir::down);  // derived from pickup -> cell
  CHECK(l.slots.size() == 3);
  CHECK(l.cell_m == 0.4);
}

TEST_CASE("layout errors name the pointer and what is allowed", "[layout][errors]") {
  json j;

  SECTION("missing map") {
    j = tf25();
    j.erase("map");
    expect_error(j, "", "missing required key \"map\"");
  }
  SECTION("missing slots") {
    j = tf25();
    j.erase("slots");
    expect_error(j, "", "missing required key \"slots\"");
  }
  SECTION("unknown top-level key with a hint") {
    j = tf25();
    j["slot"] = json::array();
    expect_error(j, "/slot", "did you mean \"slots\"?");
  }
  SECTION("unknown slot key with a hint") {
    j = tf25();
    j["slots"][1]["facng"] = "left";
    expect_error(j, "/slots/1/facng", "did you mean \"facing\"?");
  }
  SECTION("cell_m must be > 0") {
    j = tf25();
    j["cell_m"] = 0;
    expect_error(j, "/cell_m", "must be a number of metres > 0");
  }
  SECTION("cell_m must be a number") {
    j = tf25();
    j["cell_m"] = "big";
    expect_error(j, "/cell_m", "got \"big\"");
  }
  SECTION("bad map character") {
    j = tf25();
    j["map"][1] = "11xX111";
    expect_error(j, "/map/1", "unexpected character 'x' at position 3");
  }
  SECTION("map row of the wrong type") {
    j = tf25();
    j["map"][2] = 1111;
    expect_error(j, "/map/2", "must be a row string");
  }
  SECTION("ragged rows") {
    j = tf25();
    j["map"][2] = "111X11";
    expect_error(j, "/map/2", "row has 6 cells but row 0 has 7");
  }
  SECTION("two robot starts") {
    j = tf25();
    j["map"][4] = "111r111";
    expect_error(j, "/map", "has 2 robot starts");
  }
  SECTION("'r' disagrees with home") {
    j = tf25();
    j["home"]["cell"] = {1, 0};
    expect_error(j, "/home/cell", "disagrees with the robot start");
  }
  SECTION("no 'r' and no home") {
    j = tf25();
    j["map"][0] = "1111111";
    j.erase("home");
    expect_error(j, "", "missing required key \"home\"");
  }
  SECTION("home in an obstacle") {
    j = tf25();
    j["map"][0] = "1111111";
    j["home"]["cell"] = {2, 1};
    expect_error(j, "/home/cell", "is an obstacle");
  }
  SECTION("home outside the grid") {
    j = tf25();
    j["map"][0] = "1111111";
    j["home"]["cell"] = {7, 0};
    expect_error(j, "/home/cell", "outside the 7 x 6 grid; allowed: x in 0..6, y in 0..5");
  }
  SECTION("heading not one of the four") {
    j = tf25();
    j["home"]["facing"] = "north";
    expect_error(j, "/home/facing", "allowed: up, down, left, right");
  }
  SECTION("a cell must be two integers") {
    j = tf25();
    j["slots"][0]["cell"] = {2};
    expect_error(j, "/slots/0/cell", "two integers");
  }
  SECTION("a slot's box must be an obstacle") {
    j = tf25();
    j["slots"][0]["cell"] = {1, 2};
    expect_error(j, "/slots/0/cell", "a slot's box must be an obstacle ('X')");
  }
  SECTION("a box cell used twice") {
    j = tf25();
    j["slots"][1]["cell"] = {2, 1};
    j["slots"][1]["pose"] = {1, 1};
    j["slots"][1]["facing"] = "right";
    expect_error(j, "/slots/1/cell", "already the box of SLOT1");
  }
  SECTION("pose not next to its box") {
    j = tf25();
    j["slots"][0]["pose"] = {0, 1};
    expect_error(j, "/slots/0/pose", "is not next to the box of SLOT1");
  }
  SECTION("pose in an obstacle") {
    j = tf25();
    j["slots"][0]["pose"] = {3, 1};
    expect_error(j, "/slots/0/pose", "is an obstacle");
  }
  SECTION("facing away from the box") {
    j = tf25();
    j["slots"][1]["facing"] = "right";
    expect_error(j, "/slots/1/facing", "does not point at the box of SLOT2 [3, 1] from [4, 1]; allowed: \"left\"");
  }
  SECTION("an assignable slot needs a pose") {
    j = tf25();
    j["slots"][2].erase("pose");
    expect_error(j, "/slots/2", "missing required key \"pose\"");
  }
  SECTION("a pose needs a facing") {
    j = tf25();
    j["slots"][3].erase("facing");
    expect_error(j, "/slots/3", "missing required key \"facing\"");
  }
  SECTION("slot names are unique") {
    j = tf25();
    j["slots"][1]["name"] = "SLOT1";
    expect_error(j, "/slots/1/name", "duplicate slot name \"SLOT1\"");
  }
  SECTION("slot names fit inside payloads") {
    j = tf25();
    j["slots"][0]["name"] = "SLOT 1";
    expect_error(j, "/slots/0/name", "allowed: letters, digits");
  }
  SECTION("permanently_full must be a boolean") {
    j = tf25();
    j["slots"][4]["permanently_full"] = "yes";
    expect_error(j, "/slots/4/permanently_full", "must be true or false");
  }
  SECTION("the IOPort on the boundary") {
    j = tf25();
    j["map"][2] = "1111XX1";
    j["ioport"] = {{"cell", {5, 2}}, {"pickup", {5, 3}}, {"facing", "up"}};
    expect_error(j, "/ioport/cell", "not on the map's boundary");
  }
  SECTION("pickup next to the IOPort") {
    j = tf25();
    j["ioport"]["pickup"] = {1, 4};
    expect_error(j, "/ioport/pickup", "is not next to the IOPort [0, 5]");
  }
  SECTION("pickup facing the IOPort") {
    j = tf25();
    j["ioport"]["facing"] = "up";
    expect_error(j, "/ioport/facing", "allowed: \"down\"");
  }
  SECTION("pickup free") {
    j = tf25();
    j["map"][4] = "X111111";
    expect_error(j, "/ioport/pickup", "is an obstacle");
  }
  SECTION("pickup reachable") {
    j = tf25();
    j["map"] = {"r111111", "11XX111", "1111X11", "XXXXXXX", "1111111", "XXXXXXX"};
    j["slots"] = json::array();
    expect_error(j, "/ioport/pickup", "the pickup cell [0, 4] cannot be reached from home [0, 0]");
  }
  SECTION("slot pose reachable") {
    j = tf25();
    // column 3 walls the right part of the hold off: SLOT2's pose (4,1) is cut off
    j["map"] = {"r11X111", "11XX111", "111XX11", "11XX111", "111X111", "XXXXXXX"};
    expect_error(j, "/slots/1/pose", "the pose [4, 1] of SLOT2 cannot be reached from home [0, 0]");
  }
  SECTION("the pointer prefix of an inline layout") {
    j = tf25();
    j["cell_m"] = -1;
    expect_error(j, "/layout/cell_m", "> 0", "/layout");
  }
  SECTION("not an object") {
    expect_error(json::array(), "", "a layout must be an object");
  }
}

TEST_CASE("layout files: not found, JSON syntax, name from the file", "[layout][errors]") {
  SECTION("missing file") {
    try {
      load_layout_file("/nonexistent/layout.json");
      FAIL("accepted a missing file");
    } catch (const InputError& e) {
      CHECK_THAT(e.problem, Catch::Matchers::Contains("file not found: /nonexistent/layout.json"));
    }
  }
  SECTION("syntax error has line and column") {
    const std::string path = temp_file("broken.json", "{\n  \"map\": [\"r1\"],\n  \"slots\": [,]\n}\n");
    try {
      load_layout_file(path);
      FAIL("accepted broken JSON");
    } catch (const InputError& e) {
      CHECK(e.file == path);
      CHECK_THAT(e.problem, Catch::Matchers::Contains("invalid JSON at line 3, column 13"));
    }
  }
  SECTION("a file without a name takes its stem") {
    json j = tf25();
    j.erase("name");
    const std::string path = temp_file("mylayout.json", j.dump());
    CHECK(load_layout_file(path).name == "cargotwin_layout_test_mylayout");
  }
  SECTION("errors inside a layout file name that file") {
    json j = tf25();
    j["slots"][0]["pose"] = {0, 1};
    const std::string path = temp_file("badpose.json", j.dump());
    try {
      load_layout_file(path);
      FAIL("accepted a bad pose");
    } catch (const InputError& e) {
      CHECK(e.file == path);
      CHECK(e.pointer == "/slots/0/pose");
    }
  }
}

TEST_CASE("unknown built-in layout names get a hint", "[layout][errors]") {
  try {
    builtin_layout("tf52");
    FAIL("accepted tf52");
  } catch (const InputError& e) {
    CHECK_THAT(e.problem, Catch::Matchers::Contains("did you mean \"tf25\"?"));
  }
}

TEST_CASE("input helpers: did_you_mean, duplicate keys, syntax errors", "[layout][helpers]") {
  const std::vector<std::string> keys = {"name", "duration_s", "timeline", "expect", "max_load_kg"};
  CHECK(did_you_mean("duraton_s", keys) == "duration_s");
  CHECK(did_you_mean("Timeline", keys) == "timeline");
  CHECK(did_you_mean("expcet", keys) == "expect");  // swapped letters
  CHECK(did_you_mean("max_load", keys) == "max_load_kg");
  CHECK(did_you_mean("zzzzzzzz", keys).empty());

  try {
    parse_json_text(R"({"a": [1, {"b": 1, "b": 2}]})", "f.json");
    FAIL("accepted a repeated key");
  } catch (const InputError& e) {
    CHECK(e.pointer == "/a/1/b");
    CHECK_THAT(e.problem, Catch::Matchers::Contains("appears twice"));
  }
  CHECK(parse_json_text(R"({"a": {"b": 1}, "c": {"b": 2}})", "f.json")["c"]["b"] == 2);  // same key, other objects

  try {
    parse_json_text("{\"a\": tru}", "f.json");
    FAIL("accepted bad JSON");
  } catch (const InputError& e) {
    CHECK_THAT(e.problem, Catch::Matchers::Contains("line 1, column"));
  }
  CHECK(pointer_token("a/b~c") == "a~1b~0c");
  CHECK(InputError("f.json", "/x", "bad").what() == std::string("f.json: /x: bad"));
}

TEST_CASE("hostile input: deep nesting, huge keys, devices and huge numbers are input errors", "[layout][helpers][hostile]") {
  // 200000 levels would overflow the stack of any recursive walk (printing, copying)
  const std::string deep = std::string(200000, '[') + std::string(200000, ']');
  try {
    parse_json_text(deep, "deep.json");
    FAIL("accepted a document nested 200000 levels deep");
  } catch (const InputError& e) {
    CHECK(e.file == "deep.json");
    std::string p;  // the 65th array: /0 sixty-four times
    for (int i = 0; i < 64; ++i) p += "/0";
    CHECK(e.pointer == p);
    CHECK_THAT(e.problem, Catch::Matchers::Contains("nested more than 64 levels"));
  }
  // 64 levels are fine
  CHECK_NOTHROW(parse_json_text(std::string(64, '[') + std::string(64, ']'), "ok.json"));
  // an object member nests too: the pointer names the key
  try {
    parse_json_text("{\"a\": " + std::string(100, '[') + std::string(100, ']') + "}", "obj.json");
    FAIL("accepted a deep document");
  } catch (const InputError& e) {
    CHECK(e.pointer.rfind("/a/0/0", 0) == 0);
  }

  // a megabyte key: no hint (no table of a megabyte by the allowed names), a short message
  const std::string key(1 << 20, 'k');
  CHECK(did_you_mean(key, {"name", "map"}).empty());
  json j = json::parse(tf25_json());
  j[key] = 1;
  try {
    parse_layout(j, "big.json", "");
    FAIL("accepted an unknown key");
  } catch (const InputError& e) {
    CHECK(e.problem.size() < 400);
    CHECK_THAT(e.problem, Catch::Matchers::Contains("unknown key \"kkk"));
  }

  // a device would be read forever; a directory is not a file
  CHECK_THROWS_WITH(read_text_file("/dev/zero", "s.json", "/layout"), Catch::Matchers::Contains("is not a regular file"));
  CHECK_THROWS_WITH(read_text_file("/tmp", "s.json", "/layout"), Catch::Matchers::Contains("is a directory"));

  // a cell coordinate no grid has (and no int holds)
  j = json::parse(tf25_json());
  j["slots"][0]["pose"] = json::array({1e30, 1});
  expect_error(j, "/slots/0/pose", "must be a cell [x, y] of two integers");
  j["slots"][0]["pose"] = json::array({4294967297LL, 1});
  expect_error(j, "/slots/0/pose", "must be a cell [x, y] of two integers");
}

TEST_CASE("physical sense: the robot fits in a cell, the grid has a practical size", "[layout][errors]") {
  json j = json::parse(tf25_json());
  j["cell_m"] = 0.39;
  expect_error(j, "/cell_m", "smaller than the robot (0.40 m across)");
  j["cell_m"] = 0.40;
  CHECK_NOTHROW(parse_layout(j, "test.json", ""));
  j = json::parse(tf25_json());
  j["map"][0] = "r" + std::string(256, '1');
  expect_error(j, "/map/0", "at most 256 columns");
  j = json::parse(tf25_json());
  for (int i = 0; i < 251; ++i) j["map"].push_back("1111111");
  expect_error(j, "/map", "257 rows; allowed: at most 256 rows");
}

TEST_CASE("a number no double holds is an input error with its place, not an internal error", "[layout][helpers][hostile]") {
  // found by fuzz_layout: nlohmann throws out_of_range (not parse_error) for 1e999
  try {
    parse_json_text("{\n  \"cell_m\": 0.5,\n  \"map\": 1e999 }", "big.json");
    FAIL("accepted 1e999");
  } catch (const InputError& e) {
    CHECK(e.file == "big.json");
    CHECK_THAT(e.problem, Catch::Matchers::Contains("invalid JSON at line 3, column 10: number overflow parsing '1e999'"));
  }
  CHECK_THROWS_AS(parse_json_text("[-1e400]", "neg.json"), InputError);
}
