#pragma once
// The basicrobot's planner: breadth-first search on the hold's grid over the actions
// w (forward one cell), l (turn left 90 deg), r (turn right 90 deg), each of cost 1.
//
// inputs : a GridMap (free cells), a start cell and heading, a target cell (any final heading).
// outputs: the shortest action string, e.g. "wwrww"; ties broken by the fixed expansion order
//          w, l, r (deterministic). std::nullopt when the target is unreachable or not free.
// Headings and cells: sim/grid.hpp.
#include <optional>
#include <string>
#include <vector>

#include "sim/grid.hpp"

namespace cargotwin::robot {

// the grid's heading and cell are sim's (sim/grid.hpp): one type each, shared with wire/ and hold/
using sim::Dir;
using sim::dir_from_string;
using sim::dir_yaw;
using sim::dx;
using sim::dy;
using sim::GridCell;
using sim::to_string;
using sim::turn_left;
using sim::turn_right;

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
