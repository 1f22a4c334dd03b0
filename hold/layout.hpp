#pragma once
// The hold's layout: grid, cell size, HOME, IOPort, slots. Data, never code: every number of the
// hold comes from a layout file (format: docs/SCENARIOS.md, "Layout"); `tf25` is built in.
//
// Grid coordinates are (x, y) = (column, row), origin top-left, y grows down.
// load_layout_* throw InputError (file, JSON pointer, what is wrong, what is allowed) on bad input.
#include <array>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "robot/planner.hpp"
#include "sim/input.hpp"

namespace cargotwin::hold {

// a heading and a grid cell are the grid's own types (sim/grid.hpp, also robot's and wire's): the
// layout, the world, the cargo logic and the scenarios use them as they are, with no conversion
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

// the input layer (sim/input.hpp) under the names hold/ has always given it: one InputError and
// one set of helpers for the layout, the scenario and the products parsers
using sim::describe_json;
using sim::did_you_mean;
using sim::InputError;
using sim::parse_json_text;
using sim::pointer_token;
using sim::read_text_file;
using sim::reject_unknown_keys;

}  // namespace cargotwin::hold
