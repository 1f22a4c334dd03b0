#include "robot/planner.hpp"

#include <algorithm>
#include <cmath>
#include <deque>

namespace cargotwin::robot {

std::optional<std::string> plan(const GridMap& map, GridCell start, Dir start_dir, GridCell target,
                                const std::vector<GridCell>& extra_blocked) {
  auto blocked = [&](GridCell c) {
    return !map.is_free(c) || std::find(extra_blocked.begin(), extra_blocked.end(), c) != extra_blocked.end();
  };
  if (blocked(target)) return std::nullopt;
  if (start == target) return std::string();
  // state = (cell, heading); parent links rebuild the action string
  const int n = map.cols * map.rows * 4;
  auto key = [&](GridCell c, Dir d) { return (c.y * map.cols + c.x) * 4 + static_cast<int>(d); };
  std::vector<int> parent(static_cast<std::size_t>(n), -1);
  std::vector<char> action(static_cast<std::size_t>(n), 0);
  std::vector<bool> seen(static_cast<std::size_t>(n), false);
  std::deque<std::pair<GridCell, Dir>> q;
  if (!map.is_free(start)) return std::nullopt;
  seen[static_cast<std::size_t>(key(start, start_dir))] = true;
  q.push_back({start, start_dir});
  while (!q.empty()) {
    auto [c, d] = q.front();
    q.pop_front();
    const int k = key(c, d);
    const std::pair<GridCell, Dir> next[3] = {{{c.x + dx(d), c.y + dy(d)}, d}, {c, turn_left(d)}, {c, turn_right(d)}};
    const char acts[3] = {'w', 'l', 'r'};
    for (int i = 0; i < 3; ++i) {
      auto [nc, nd] = next[i];
      if (blocked(nc)) continue;
      const int nk = key(nc, nd);
      if (seen[static_cast<std::size_t>(nk)]) continue;
      seen[static_cast<std::size_t>(nk)] = true;
      parent[static_cast<std::size_t>(nk)] = k;
      action[static_cast<std::size_t>(nk)] = acts[i];
      if (nc == target) {
        std::string s;
        for (int at = nk; at != key(start, start_dir); at = parent[static_cast<std::size_t>(at)])
          s.push_back(action[static_cast<std::size_t>(at)]);
        std::reverse(s.begin(), s.end());
        return s;
      }
      q.push_back({nc, nd});
    }
  }
  return std::nullopt;
}

void apply_plan(const std::string& moves, GridCell& cell, Dir& dir) {
  for (char m : moves) {
    if (m == 'w') {
      cell.x += dx(dir);
      cell.y += dy(dir);
    } else if (m == 'l') {
      dir = turn_left(dir);
    } else if (m == 'r') {
      dir = turn_right(dir);
    }
  }
}

}  // namespace cargotwin::robot
