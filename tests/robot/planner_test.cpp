// The basicrobot's planner (robot/planner.cpp), without physics: breadth-first search over
// w (one cell forward), l, r (90-degree turns), each of cost 1, on the tf25 grid and on grids
// built by hand. Every plan is checked against an independent reference: an iterative-deepening
// enumeration of move strings in the documented tie-break order (w before l before r), whose first
// hit is the shortest plan that the planner must return.
#include <catch2/catch.hpp>

#include <cstdlib>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "hold/layout.hpp"
#include "hold/motion_layer.hpp"
#include "robot/planner.hpp"

using cargotwin::robot::apply_plan;
using cargotwin::robot::Dir;
using cargotwin::robot::GridCell;
using cargotwin::robot::GridMap;
using cargotwin::robot::plan;

namespace {

// the tf25 grid from the built-in layout, as the motion layer builds it
GridMap tf25_grid() { return cargotwin::hold::grid_of(cargotwin::hold::builtin_layout("tf25")); }

// a grid from rows of '1' (free) and 'X' (obstacle)
GridMap grid_of(const std::vector<std::string>& rows) {
  GridMap g;
  g.rows = static_cast<int>(rows.size());
  g.cols = static_cast<int>(rows[0].size());
  for (const auto& r : rows)
    for (char ch : r) g.free.push_back(ch != 'X');
  return g;
}

bool in(const std::vector<GridCell>& v, GridCell c) {
  for (const auto& e : v)
    if (e == c) return true;
  return false;
}

// replays a plan: every cell visited must be free and not extra-blocked; returns the final cell
// (nullopt when a move leaves the free cells or the string has a letter other than w, l, r)
std::optional<GridCell> replay(const GridMap& g, GridCell c, Dir d, const std::string& moves,
                               const std::vector<GridCell>& blocked = {}) {
  for (char m : moves) {
    if (m != 'w' && m != 'l' && m != 'r') return std::nullopt;
    apply_plan(std::string(1, m), c, d);
    if (!g.is_free(c) || in(blocked, c)) return std::nullopt;
  }
  return c;
}

// the reference: the first move string, in order of length then w < l < r, that leads from
// (start, dir) to the target through free cells. Strings with "lr", "rl" or three equal turns are
// never shortest, so they are skipped; a branch whose remaining length is below the Manhattan
// distance is cut. Gives up (nullopt) beyond max_len.
struct Reference {
  const GridMap& g;
  const std::vector<GridCell>& blocked;
  GridCell target;
  std::string path;

  bool dfs(GridCell c, Dir d, int left) {
    if (c == target) return true;
    if (std::abs(c.x - target.x) + std::abs(c.y - target.y) > left) return false;
    const char acts[3] = {'w', 'l', 'r'};
    for (char a : acts) {
      const std::size_t n = path.size();
      if (a != 'w' && n > 0 && path[n - 1] != 'w' && path[n - 1] != a) continue;  // lr, rl
      if (a != 'w' && n > 1 && path[n - 1] == a && path[n - 2] == a) continue;    // lll, rrr
      GridCell nc = c;
      Dir nd = d;
      apply_plan(std::string(1, a), nc, nd);
      if (!g.is_free(nc) || in(blocked, nc)) continue;
      path.push_back(a);
      if (dfs(nc, nd, left - 1)) return true;
      path.pop_back();
    }
    return false;
  }
};

std::optional<std::string> reference_plan(const GridMap& g, GridCell s, Dir d, GridCell t,
                                          const std::vector<GridCell>& blocked = {}, int max_len = 30) {
  if (!g.is_free(t) || in(blocked, t)) return std::nullopt;
  for (int len = 0; len <= max_len; ++len) {
    Reference r{g, blocked, t, {}};
    if (r.dfs(s, d, len)) return r.path;
  }
  return std::nullopt;
}

int count(const std::string& s, char ch) {
  int n = 0;
  for (char c : s) n += c == ch;
  return n;
}

}  // namespace

TEST_CASE("headings turn as seen from above and map to hold-frame yaws", "[planner]") {
  using cargotwin::robot::dir_yaw;
  using cargotwin::robot::dx;
  using cargotwin::robot::dy;
  using cargotwin::robot::turn_left;
  using cargotwin::robot::turn_right;
  CHECK(turn_left(Dir::right) == Dir::up);
  CHECK(turn_left(Dir::down) == Dir::right);
  CHECK(turn_right(Dir::down) == Dir::left);
  CHECK(turn_right(Dir::left) == Dir::up);
  CHECK((dx(Dir::right) == 1 && dy(Dir::right) == 0));
  CHECK((dx(Dir::down) == 0 && dy(Dir::down) == 1));  // y grows down
  CHECK((dx(Dir::up) == 0 && dy(Dir::up) == -1));
  CHECK((dx(Dir::left) == -1 && dy(Dir::left) == 0));
  CHECK(dir_yaw(Dir::right) == Approx(0.0));
  CHECK(dir_yaw(Dir::down) == Approx(std::numbers::pi / 2));
  CHECK(std::abs(dir_yaw(Dir::left)) == Approx(std::numbers::pi));
  CHECK(dir_yaw(Dir::up) == Approx(-std::numbers::pi / 2));
  CHECK(cargotwin::robot::dir_from_string("left") == Dir::left);
  CHECK_FALSE(cargotwin::robot::dir_from_string("north").has_value());
}

TEST_CASE("plans between the tf25 places are the shortest and go around the slots", "[planner]") {
  const GridMap g = tf25_grid();
  REQUIRE(g.cols == 7);
  REQUIRE(g.rows == 6);
  REQUIRE_FALSE(g.is_free({2, 1}));  // SLOT1's box
  REQUIRE_FALSE(g.is_free({4, 2}));  // SLOT5
  REQUIRE_FALSE(g.is_free({0, 5}));  // the wall row (IOPort opening)

  struct Case {
    GridCell s;
    Dir d;
    GridCell t;
    const char* expect;  // the exact plan (shortest, tie-break w < l < r)
  };
  const Case cases[] = {
      {{0, 0}, Dir::down, {0, 4}, "wwww"},          // HOME -> IOPort: one straight
      {{0, 0}, Dir::down, {1, 1}, "wlw"},           // HOME -> SLOT1
      {{0, 0}, Dir::right, {1, 1}, "wrw"},
      {{0, 4}, Dir::down, {1, 1}, "lwlwww"},        // IOPort -> SLOT1
      {{1, 1}, Dir::right, {4, 3}, "rwwwlwwwlw"},   // SLOT1 -> SLOT4 around SLOT3/SLOT4's boxes
      {{0, 4}, Dir::down, {4, 3}, "lwwwwlw"},       // IOPort -> SLOT4
  };
  for (const auto& c : cases) {
    INFO("from (" << c.s.x << "," << c.s.y << ") facing " << to_string(c.d) << " to (" << c.t.x << "," << c.t.y << ")");
    const auto p = plan(g, c.s, c.d, c.t);
    REQUIRE(p.has_value());
    CHECK(*p == c.expect);
    const auto ref = reference_plan(g, c.s, c.d, c.t);
    REQUIRE(ref.has_value());
    CHECK(p->size() == ref->size());
    const auto end = replay(g, c.s, c.d, *p);
    REQUIRE(end.has_value());
    CHECK(*end == c.t);
  }
  // counts of moves and turns of SLOT4 -> HOME
  const auto out = plan(g, {4, 3}, Dir::left, {0, 0});
  REQUIRE(out.has_value());
  const auto ref = reference_plan(g, {4, 3}, Dir::left, {0, 0});
  REQUIRE(ref.has_value());
  CHECK(*out == *ref);
  // SLOT4's pose is walled in on the left (SLOT4's box) and above (SLOT5): out through (4,4),
  // along row 4 and up column 0: one cell more each way than the Manhattan distance, three turns
  CHECK(*out == "lwrwwwwrwwww");
  CHECK(count(*out, 'w') == 9);
  CHECK(count(*out, 'l') + count(*out, 'r') == 3);
}

TEST_CASE("every tf25 plan is valid, shortest, and breaks ties by w, l, r", "[planner]") {
  const GridMap g = tf25_grid();
  std::vector<GridCell> free;
  for (int y = 0; y < g.rows; ++y)
    for (int x = 0; x < g.cols; ++x)
      if (g.is_free({x, y})) free.push_back({x, y});
  REQUIRE(free.size() == 7u * 5u - 5u);
  int checked = 0, with_ties = 0;
  for (const auto& s : free)
    for (int d = 0; d < 4; ++d)
      for (const auto& t : free) {
        const Dir sd = static_cast<Dir>(d);
        const auto p = plan(g, s, sd, t);
        const auto ref = reference_plan(g, s, sd, t);
        INFO("from (" << s.x << "," << s.y << ") facing " << to_string(sd) << " to (" << t.x << "," << t.y << ")");
        REQUIRE(p.has_value());  // tf25's free cells are all connected
        REQUIRE(ref.has_value());
        const auto end = replay(g, s, sd, *p);
        REQUIRE(end.has_value());
        REQUIRE(*end == t);
        REQUIRE(*p == *ref);
        // the same query again gives the same string (no hidden state)
        REQUIRE(plan(g, s, sd, t) == p);
        // a tie exists when the reverse-order tie-break (r before l) finds a different string
        std::string mirrored = *p;
        for (char& ch : mirrored) ch = ch == 'l' ? 'r' : ch == 'r' ? 'l' : ch;
        if (replay(g, s, sd, mirrored) == std::optional<GridCell>(t)) with_ties += mirrored != *p;
        ++checked;
      }
  CHECK(checked == 30 * 4 * 30);
  CHECK(with_ties > 0);  // the sweep did meet ties, so the tie-break was exercised
}

TEST_CASE("a tie between turning left and turning right goes to left", "[planner]") {
  const GridMap g = grid_of({"111", "111", "111"});
  // facing up, the cell behind: "llw" and "rrw" both cost 3
  CHECK(plan(g, {1, 1}, Dir::up, {1, 2}) == std::optional<std::string>("llw"));
  CHECK(plan(g, {1, 0}, Dir::up, {1, 2}) == std::optional<std::string>("llww"));
  // facing down, the cell to the robot's left (+x) and a diagonal: forward first when it ties
  CHECK(plan(g, {0, 0}, Dir::down, {1, 1}) == std::optional<std::string>("wlw"));
  CHECK(plan(g, {0, 0}, Dir::down, {2, 2}) == std::optional<std::string>("wwlww"));
}

TEST_CASE("start == target gives the empty plan", "[planner]") {
  const GridMap g = tf25_grid();
  for (int d = 0; d < 4; ++d) {
    const auto p = plan(g, {0, 0}, static_cast<Dir>(d), {0, 0});
    REQUIRE(p.has_value());
    CHECK(p->empty());
  }
  CHECK(plan(g, {4, 3}, Dir::up, {4, 3}) == std::optional<std::string>(""));
}

TEST_CASE("an obstacle, outside or enclosed target has no plan", "[planner]") {
  const GridMap g = tf25_grid();
  CHECK_FALSE(plan(g, {0, 0}, Dir::down, {2, 1}).has_value());   // SLOT1's box
  CHECK_FALSE(plan(g, {0, 0}, Dir::down, {4, 2}).has_value());   // SLOT5
  CHECK_FALSE(plan(g, {0, 0}, Dir::down, {0, 5}).has_value());   // the wall row
  CHECK_FALSE(plan(g, {0, 0}, Dir::down, {7, 0}).has_value());   // outside the grid
  CHECK_FALSE(plan(g, {0, 0}, Dir::down, {0, -1}).has_value());
  // an enclosed free cell
  const GridMap ring = grid_of({"11111", "1XXX1", "1X1X1", "1XXX1", "11111"});
  REQUIRE(ring.is_free({2, 2}));
  CHECK_FALSE(plan(ring, {0, 0}, Dir::right, {2, 2}).has_value());
  CHECK_FALSE(plan(ring, {2, 2}, Dir::up, {0, 0}).has_value());  // and out of it
  CHECK(plan(ring, {0, 0}, Dir::right, {4, 4}).has_value());     // the ring itself is connected
  // the robot boxed in at HOME by extra blocked cells (crates left in the way)
  const std::vector<GridCell> boxed = {{1, 0}, {0, 1}};
  CHECK_FALSE(plan(g, {0, 0}, Dir::down, {0, 4}, boxed).has_value());
  // an extra-blocked target
  CHECK_FALSE(plan(g, {0, 0}, Dir::down, {0, 4}, {{0, 4}}).has_value());
}

TEST_CASE("extra blocked cells make the plan go around them", "[planner]") {
  const GridMap g = tf25_grid();
  const std::vector<GridCell> blocked = {{0, 2}};
  const auto p = plan(g, {0, 0}, Dir::down, {0, 4}, blocked);
  REQUIRE(p.has_value());
  const auto ref = reference_plan(g, {0, 0}, Dir::down, {0, 4}, blocked);
  REQUIRE(ref.has_value());
  CHECK(*p == *ref);
  CHECK(*p == "wlwrwwwrw");
  const auto end = replay(g, {0, 0}, Dir::down, *p, blocked);
  REQUIRE(end.has_value());
  CHECK(*end == GridCell{0, 4});
}

TEST_CASE("apply_plan follows moves and turns", "[planner]") {
  GridCell c{0, 0};
  Dir d = Dir::down;
  apply_plan("wwlww", c, d);
  CHECK(c == GridCell{2, 2});
  CHECK(d == Dir::right);
  apply_plan("rrw", c, d);
  CHECK(c == GridCell{1, 2});
  CHECK(d == Dir::left);
  apply_plan("", c, d);
  CHECK(c == GridCell{1, 2});
}
