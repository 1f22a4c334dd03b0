// The input layer (sim/input.hpp): one checker for every document a user writes. Each check names
// the file, the JSON pointer (under the checker's prefix), what is wrong and what is allowed.
#include <catch2/catch.hpp>

#include "sim/input.hpp"

using namespace cargotwin::sim;
using nlohmann::json;

namespace {
// the message of the InputError that f throws ("" when it throws none)
template <class F>
std::string error_of(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}
enum class Colour { red, green };
const char* to_string(Colour c) { return c == Colour::red ? "red" : "green"; }
}  // namespace

TEST_CASE("the checker names file and pointer under its prefix", "[input]") {
  const InputChecker c("s.json", "/layout");
  CHECK(error_of([&] { c.need(json::object(), "map", ""); }) == "s.json: /layout: missing required key \"map\"");
  CHECK(error_of([&] { c.keys(json{{"mapp", 1}}, {"map", "home"}, "/home"); }) ==
        "s.json: /layout/home/mapp: unknown key \"mapp\" (did you mean \"map\"?); allowed: map, home");
  CHECK(error_of([&] { c.string(json(3), "/name"); }) == "s.json: /layout/name: must be a non-empty string, got 3");
  CHECK(error_of([&] { c.boolean(json("yes"), "/b"); }) == "s.json: /layout/b: must be true or false, got \"yes\"");
}

TEST_CASE("numbers, integers and cells are checked against their ranges", "[input]") {
  const InputChecker c("f");
  CHECK(c.number(json(0.5), "/x", 0, true, 1) == 0.5);
  CHECK(error_of([&] { c.number(json(0), "/x", 0, true, 1); }) == "f: /x: must be a number > 0 and <= 1, got 0");
  CHECK(error_of([&] { c.number(json("1"), "/x", 0, false); }) == "f: /x: must be a number >= 0, got \"1\"");
  CHECK(c.integer(json(3.0), "/n", 1) == 3);
  CHECK(error_of([&] { c.integer(json(2.5), "/n", 1, 9); }) == "f: /n: must be an integer >= 1 and <= 9, got 2.5");
  CHECK(c.cell(json::array({2, 3}), "/c") == GridCell{2, 3});
  CHECK(error_of([&] { c.cell(json::array({2}), "/c"); }) == "f: /c: must be a cell [x, y] of two integers (column, row), got [2]");
  CHECK(c.heading(json("left"), "/h") == Dir::left);
  CHECK(error_of([&] { c.heading(json("north"), "/h"); }) == "f: /h: must be a heading, got \"north\"; allowed: up, down, left, right");
}

TEST_CASE("a closed set of words, and an enum by its names", "[input]") {
  const InputChecker c("f");
  CHECK(c.choice(json("on"), "/led", {"on", "off"}) == "on");
  CHECK(error_of([&] { c.choice(json("of"), "/led", {"on", "off"}); }) ==
        "f: /led: \"of\" is not allowed (did you mean \"on\"?); allowed: on, off");
  CHECK(c.choice_of(json("green"), "/c", {Colour::red, Colour::green}) == Colour::green);
  CHECK(error_of([&] { c.choice_of(json("blue"), "/c", {Colour::red, Colour::green}); }) ==
        "f: /c: \"blue\" is not allowed; allowed: red, green");
  CHECK(error_of([&] { c.choice_of(json(1), "/c", {Colour::red, Colour::green}); }) ==
        "f: /c: must be a string, got 1; allowed: red, green");
}

TEST_CASE("JSON text: a repeated key and a syntax error name where", "[input]") {
  CHECK(error_of([] { parse_json_text("{\"a\": 1, \"a\": 2}", "f"); }) ==
        "f: /a: key \"a\" appears twice in the same object; allowed: each key once");
  CHECK(error_of([] { parse_json_text("{\n  \"a\": }", "f").size(); }).rfind("f: /: invalid JSON at line 2, column ", 0) == 0);
}
