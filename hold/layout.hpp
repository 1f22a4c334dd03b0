#pragma once
// The hold's layout: grid, cell size, HOME, IOPort, slots. Data, never code: every number of the
// hold comes from a layout file (format: docs/SCENARIOS.md, "Layout"); `tf25` is built in.
//
// Grid coordinates are (x, y) = (column, row), origin top-left, y grows down.
// load_layout_* throw InputError (file, JSON pointer, what is wrong, what is allowed) on bad input.
#include <array>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "robot/planner.hpp"

namespace cargotwin::hold {

// a heading and a grid cell are the robot's own types (robot/planner.hpp): the layout, the world,
// the cargo logic and the scenarios use them as they are, with no conversion between layers
using robot::Dir;  // up = -y, down = +y, left = -x, right = +x; to_string, dir_from_string
using robot::dir_from_string;
using robot::GridCell;
using robot::to_string;

struct SlotDef {
  std::string name;
  GridCell cell;                    // the box's cell (an obstacle in the map)
  std::optional<GridCell> pose;     // where the robot stands to use it; absent when permanently full
  Dir facing = Dir::right;
  bool permanently_full = false;
};

struct LayoutDef {
  std::string name;
  double cell_m = 0.5;
  int cols = 0, rows = 0;
  std::vector<std::string> map;  // normalised rows: only 'r', '1', 'X'; all of length cols
  GridCell home;
  Dir home_facing = Dir::down;
  GridCell ioport_cell;             // the opening (in the wall row or at the map's edge)
  GridCell ioport_pickup;           // where the robot stands to take a container
  Dir ioport_facing = Dir::down;
  std::vector<SlotDef> slots;   // in file order; assignment order is by name

  bool free(GridCell c) const;      // inside the grid and not 'X'
  bool inside(GridCell c) const;
  const SlotDef* slot(const std::string& name) const;
};

// An error in the user's input. file may be empty for inline data; pointer is a JSON pointer.
struct InputError : std::runtime_error {
  InputError(std::string file, std::string pointer, std::string what_is_wrong)
      : std::runtime_error(format(file, pointer, what_is_wrong)), file(std::move(file)),
        pointer(std::move(pointer)), problem(std::move(what_is_wrong)) {}
  std::string file, pointer, problem;
  static std::string format(const std::string& f, const std::string& p, const std::string& w) {
    return (f.empty() ? std::string("<inline>") : f) + ": " + (p.empty() ? std::string("/") : p) + ": " + w;
  }
};

// parse a layout object. file names the source in errors; pointer_prefix is where the object sits
// inside that file ("" for a layout file, "/layout" for one inline in a scenario).
LayoutDef parse_layout(const nlohmann::json& j, const std::string& file, const std::string& pointer_prefix);
LayoutDef load_layout_file(const std::string& path);
// the layout as a layout document (normalised map rows); parse_layout of it gives the same layout
nlohmann::json layout_json(const LayoutDef& l);
LayoutDef builtin_layout(const std::string& name);  // throws InputError for an unknown name
bool is_builtin_layout(const std::string& name);
const char* tf25_json();  // the built-in tf25 layout file text
std::vector<std::string> builtin_layout_names();
// the keys parse_layout accepts, by place: "layout", "home", "ioport", "slot" (for tools and tests)
const std::map<std::string, std::vector<std::string>>& layout_keys();

// --- helpers for validating user input, shared with scenarios/ -------------------------------
// the allowed name closest to `word` (edit distance, case-insensitive), or "" when none is close
std::string did_you_mean(const std::string& word, const std::vector<std::string>& allowed);
// throws InputError at pointer/KEY for the first key of `obj` not in `allowed` (with a hint)
// (`context`, e.g. " for do \"request_load\"", is added after the key in the message)
void reject_unknown_keys(const nlohmann::json& obj, const std::vector<std::string>& allowed,
                         const std::string& file, const std::string& pointer, const std::string& context = "");
// parse JSON text; a syntax error or a key repeated in one object is an InputError (line, column)
nlohmann::json parse_json_text(const std::string& text, const std::string& file);
// read a whole file; a missing/unreadable file is InputError(referer, pointer, ...) naming the path
std::string read_text_file(const std::string& path, const std::string& referer, const std::string& pointer);
// a short rendering of a value for "got ..." in messages: a string quoted, others as JSON (cut)
std::string describe_json(const nlohmann::json& v);
// "a/b" -> "a~1b": one reference token of a JSON pointer
std::string pointer_token(const std::string& key);

}  // namespace cargotwin::hold
