#pragma once
// The hold's grid as every layer sees it: a heading (Dir) and a cell (GridCell). One type for each,
// here below robot/ and wire/, so that the planner, the layout, the cargo logic and basicrobot24's
// wire logic all speak of the same cell and heading with no conversion between layers.
//
// Grid coordinates are (x, y) = (column, row), origin top-left, y grows down (the hold frame).
// Headings: up = -y, right = +x, down = +y, left = -x; turning left from right faces up (as seen
// from above, the robot turns counter-clockwise).
#include <optional>
#include <string>

namespace cargotwin::sim {

enum class Dir { up = 0, right = 1, down = 2, left = 3 };  // clockwise order as seen from above
const char* to_string(Dir d);                               // "up", "right", "down", "left"
std::optional<Dir> dir_from_string(const std::string& s);   // the inverse; nullopt for any other word
Dir turn_left(Dir d);
Dir turn_right(Dir d);
int dx(Dir d);
int dy(Dir d);
double dir_yaw(Dir d);  // hold-frame yaw, rad: right 0, down +pi/2, left pi, up -pi/2

struct GridCell {
  int x = 0, y = 0;  // column, row
  bool operator==(const GridCell&) const = default;
};

}  // namespace cargotwin::sim
