#pragma once
// The hold's layout: grid, cell size, HOME, IOPort, slots. Data, never code: every number of the
// hold comes from a layout file (format: SCENARIO-FORMAT.md, "Layout"); `tf25` is built in.
//
// Grid coordinates are (x, y) = (column, row), origin top-left, y grows down.
// load_layout_* throw InputError (file, JSON pointer, what is wrong, what is allowed) on bad input.
#include <array>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace cargotwin::hold {

enum class Heading { up, down, left, right };  // up = -y, down = +y, left = -x, right = +x
const char* to_string(Heading h);
std::optional<Heading> heading_from_string(const std::string& s);

struct Cell {
  int x = 0, y = 0;
  bool operator==(const Cell&) const = default;
};

struct SlotDef {
  std::string name;
  Cell cell;                    // the box's cell (an obstacle in the map)
  std::optional<Cell> pose;     // where the robot stands to use it; absent when permanently full
  Heading facing = Heading::right;
  bool permanently_full = false;
};

struct LayoutDef {
  std::string name;
  double cell_m = 0.5;
  int cols = 0, rows = 0;
  std::vector<std::string> map;  // normalised rows: only 'r', '1', 'X'; all of length cols
  Cell home;
  Heading home_facing = Heading::down;
  Cell ioport_cell;             // the opening (in the wall row or at the map's edge)
  Cell ioport_pickup;           // where the robot stands to take a container
  Heading ioport_facing = Heading::down;
  std::vector<SlotDef> slots;   // in file order; assignment order is by name

  bool free(Cell c) const;      // inside the grid and not 'X'
  bool inside(Cell c) const;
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
LayoutDef builtin_layout(const std::string& name);  // throws InputError for an unknown name
bool is_builtin_layout(const std::string& name);
const char* tf25_json();  // the built-in tf25 layout file text

}  // namespace cargotwin::hold
