#pragma once
// The basicrobot's planner: breadth-first search on the hold's grid over the actions
// w (forward one cell), l (turn left 90 deg), r (turn right 90 deg), each of cost 1.
//
// inputs : a GridMap (free cells), a start cell and heading, a target cell (any final heading).
// outputs: the shortest action string, e.g. "wwrww"; ties broken by the fixed expansion order
//          w, l, r (deterministic). std::nullopt when the target is unreachable or not free.
// Headings in the hold frame (y down): up = -y, right = +x, down = +y, left = -x; turning left
// from right faces up (as seen from above, the robot turns counter-clockwise).
#include <optional>
#include <string>
#include <vector>

namespace cargotwin::robot {

enum class Dir { up = 0, right = 1, down = 2, left = 3 };  // clockwise order as seen from above
const char* to_string(Dir d);
std::optional<Dir> dir_from_string(const std::string& s);
Dir turn_left(Dir d);
Dir turn_right(Dir d);
int dx(Dir d);
int dy(Dir d);
double dir_yaw(Dir d);  // hold-frame yaw, rad: right 0, down +pi/2, left pi, up -pi/2

struct GridCell {
  int x = 0, y = 0;
  bool operator==(const GridCell&) const = default;
};

struct GridMap {
  int cols = 0, rows = 0;
  double cell_m = 0.5;
  std::vector<bool> free;  // row-major, cols*rows
  bool is_free(GridCell c) const {
    return c.x >= 0 && c.y >= 0 && c.x < cols && c.y < rows && free[static_cast<std::size_t>(c.y * cols + c.x)];
  }
  // hold-frame centre of a cell, m
  double cx(int x) const { return (x + 0.5) * cell_m; }
  double cy(int y) const { return (y + 0.5) * cell_m; }
};

std::optional<std::string> plan(const GridMap& map, GridCell start, Dir start_dir, GridCell target,
                                const std::vector<GridCell>& extra_blocked = {});
// where a plan leads: final cell and heading
void apply_plan(const std::string& moves, GridCell& cell, Dir& dir);

}  // namespace cargotwin::robot
