#include "hold/layout.hpp"

#include "robot/params.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>

namespace cargotwin::hold {

using nlohmann::json;
using sim::cell_text;
using sim::join;

// ---------------------------------------------------------------------------------------------
// headings and grid queries

bool LayoutDef::inside(GridCell c) const { return c.x >= 0 && c.y >= 0 && c.x < cols && c.y < rows; }

bool LayoutDef::free(GridCell c) const {
  return inside(c) && map[static_cast<std::size_t>(c.y)][static_cast<std::size_t>(c.x)] != 'X';
}

const SlotDef* LayoutDef::slot(const std::string& name) const {
  for (const auto& s : slots)
    if (s.name == name) return &s;
  return nullptr;
}

// ---------------------------------------------------------------------------------------------
// the layout parser

namespace {

// the built-in tf25 layout: docs/SCENARIOS.md, "Layout" (also scenarios/layouts/tf25.json)
const char* const k_tf25 = R"({
  "name": "tf25",
  "cell_m": 0.5,
  "map": ["r111111", "11XX111", "1111X11", "11XX111", "1111111", "XXXXXXX"],
  "home": { "cell": [0, 0], "facing": "down" },
  "ioport": { "cell": [0, 5], "pickup": [0, 4], "facing": "down" },
  "slots": [
    { "name": "SLOT1", "cell": [2, 1], "pose": [1, 1], "facing": "right" },
    { "name": "SLOT2", "cell": [3, 1], "pose": [4, 1], "facing": "left" },
    { "name": "SLOT3", "cell": [2, 3], "pose": [1, 3], "facing": "right" },
    { "name": "SLOT4", "cell": [3, 3], "pose": [4, 3], "facing": "left" },
    { "name": "SLOT5", "cell": [4, 2], "permanently_full": true }
  ]
}
)";

const std::vector<std::string> k_layout_keys = {"name", "description", "cell_m", "map", "home", "ioport", "slots"};
const std::vector<std::string> k_home_keys = {"cell", "facing"};
const std::vector<std::string> k_ioport_keys = {"cell", "pickup", "facing"};
const std::vector<std::string> k_slot_keys = {"name", "cell", "pose", "facing", "permanently_full"};
// a practical bound on the grid: every obstacle is a body of the physics world
constexpr std::size_t k_max_side = 256;
// the robot's diameter: the smallest cell it fits in
double min_cell_m() { return 2.0 * robot::RobotParams{}.chassis_radius_m; }

// the heading that looks from `from` at its 4-neighbour `to`
std::optional<Dir> heading_towards(GridCell from, GridCell to) {
  const int dx = to.x - from.x, dy = to.y - from.y;
  if (dx == 1 && dy == 0) return Dir::right;
  if (dx == -1 && dy == 0) return Dir::left;
  if (dx == 0 && dy == 1) return Dir::down;
  if (dx == 0 && dy == -1) return Dir::up;
  return std::nullopt;
}

// the generic checks (keys, types, cells, headings) are the input layer's; here the layout's own
struct LayoutParser : sim::InputChecker {
  using InputChecker::InputChecker;

  void inside(const LayoutDef& l, GridCell c, const std::string& ptr) const {
    if (!l.inside(c))
      fail(ptr, "cell " + cell_text(c) + " is outside the " + std::to_string(l.cols) + " x " +
                    std::to_string(l.rows) + " grid; allowed: x in 0.." + std::to_string(l.cols - 1) +
                    ", y in 0.." + std::to_string(l.rows - 1));
  }

  void free(const LayoutDef& l, GridCell c, const std::string& ptr, const std::string& what) const {
    inside(l, c, ptr);
    if (!l.free(c)) fail(ptr, what + " " + cell_text(c) + " is an obstacle ('X') in /map; it must be a free cell");
  }

  // `at` must be a 4-neighbour of `target` and `facing` must look at it
  void faces(GridCell at, Dir facing, GridCell target, const std::string& ptr_at, const std::string& ptr_facing,
             const std::string& what) const {
    const auto h = heading_towards(at, target);
    if (!h)
      fail(ptr_at, cell_text(at) + " is not next to the " + what + " " + cell_text(target) +
                       "; allowed: one of the 4 cells beside it");
    if (*h != facing)
      fail(ptr_facing, std::string("facing \"") + to_string(facing) + "\" does not point at the " + what + " " +
                           cell_text(target) + " from " + cell_text(at) + "; allowed: \"" + to_string(*h) + "\"");
  }

  void map(LayoutDef& l, const json& m) const {
    if (!m.is_array() || m.empty()) fail("/map", "must be a non-empty array of row strings, got " + describe_json(m));
    if (m.size() > k_max_side)
      fail("/map", "has " + std::to_string(m.size()) + " rows; allowed: at most " + std::to_string(k_max_side) + " rows");
    for (std::size_t y = 0; y < m.size(); ++y) {
      const std::string ptr = "/map/" + std::to_string(y);
      if (!m[y].is_string()) fail(ptr, "must be a row string of r, 1, X, got " + describe_json(m[y]));
      std::string row;
      const std::string text = m[y].get<std::string>();
      for (std::size_t i = 0; i < text.size(); ++i) {
        const char c = text[i];
        if (c == ' ' || c == ',') continue;  // separators are ignored
        if (c == 'r' || c == '1' || c == 'X') {
          row += c;
          continue;
        }
        std::string msg = "unexpected character '" + std::string(1, c) + "' at position " + std::to_string(i + 1);
        if (c == 'x') msg += " (obstacles are upper-case 'X')";
        if (c == 'R') msg += " (the robot start is lower-case 'r')";
        if (c == '0') msg += " (free cells are '1')";
        fail(ptr, msg + "; allowed: r (robot start, free), 1 (free), X (obstacle); commas and spaces are ignored");
      }
      if (row.empty()) fail(ptr, "row has no cells; allowed: a string of r, 1, X");
      if (row.size() > k_max_side)
        fail(ptr, "row has " + std::to_string(row.size()) + " cells; allowed: at most " + std::to_string(k_max_side) +
                      " columns");
      if (y > 0 && row.size() != l.map.front().size())
        fail(ptr, "row has " + std::to_string(row.size()) + " cells but row 0 has " +
                      std::to_string(l.map.front().size()) + "; all rows must have the same length");
      l.map.push_back(row);
    }
    l.rows = static_cast<int>(l.map.size());
    l.cols = static_cast<int>(l.map.front().size());
  }

  LayoutDef parse(const json& j) const {
    if (!j.is_object()) fail("", "a layout must be an object, got " + describe_json(j));
    keys(j, k_layout_keys, "");
    LayoutDef l;

    // name, cell size
    l.name = "custom";
    if (j.contains("name")) l.name = string(j["name"], "/name");
    if (j.contains("description")) string(j["description"], "/description", false);
    if (j.contains("cell_m")) {
      const auto& v = j["cell_m"];
      if (!v.is_number() || !(v.get<double>() > 0.0) || !(v.get<double>() <= 10.0))
        fail("/cell_m", "must be a number of metres > 0 and <= 10, got " + describe_json(v));
      // one cell is the size of the robot (docs/SYSTEM.md, "The hold"): it turns in place inside its cell
      if (v.get<double>() < min_cell_m()) {
        char d[32];
        std::snprintf(d, sizeof d, "%.2f", min_cell_m());
        fail("/cell_m", "a cell of " + describe_json(v) + " m is smaller than the robot (" + d +
                            " m across), which turns in place inside one cell; allowed: " + d + " <= cell_m <= 10");
      }
      l.cell_m = v.get<double>();
    }

    // grid and the robot start
    map(l, need(j, "map", ""));
    std::vector<GridCell> starts;
    for (int y = 0; y < l.rows; ++y)
      for (int x = 0; x < l.cols; ++x)
        if (l.map[static_cast<std::size_t>(y)][static_cast<std::size_t>(x)] == 'r') starts.push_back({x, y});
    if (starts.size() > 1)
      fail("/map", "has " + std::to_string(starts.size()) + " robot starts 'r' (at " + cell_text(starts[0]) +
                       " and " + cell_text(starts[1]) + "); allowed: at most one, at home");

    // home: given, or the 'r' of the map
    if (j.contains("home")) {
      const auto& h = j["home"];
      object(h, "/home", "an object {\"cell\": [x, y], \"facing\": ...}");
      keys(h, k_home_keys, "/home");
      l.home = cell(need(h, "cell", "/home"), "/home/cell");
      if (h.contains("facing")) l.home_facing = heading(h["facing"], "/home/facing");
      free(l, l.home, "/home/cell", "home");
      if (!starts.empty() && !(starts[0] == l.home))
        fail("/home/cell", "home " + cell_text(l.home) + " disagrees with the robot start 'r' of /map at " +
                               cell_text(starts[0]) + "; allowed: the same cell, or no 'r' in the map");
    } else {
      if (starts.empty()) fail("", "missing required key \"home\" (the map has no robot start 'r' either)");
      l.home = starts[0];
    }
    // normalise: exactly one 'r', at home
    l.map[static_cast<std::size_t>(l.home.y)][static_cast<std::size_t>(l.home.x)] = 'r';

    // the IOPort: an opening on the boundary, with a free pickup cell beside it facing it
    const auto& io = need(j, "ioport", "");
    object(io, "/ioport", "an object {\"cell\", \"pickup\", \"facing\"}");
    keys(io, k_ioport_keys, "/ioport");
    l.ioport_cell = cell(need(io, "cell", "/ioport"), "/ioport/cell");
    inside(l, l.ioport_cell, "/ioport/cell");
    if (l.ioport_cell.x != 0 && l.ioport_cell.y != 0 && l.ioport_cell.x != l.cols - 1 && l.ioport_cell.y != l.rows - 1)
      fail("/ioport/cell", "the IOPort " + cell_text(l.ioport_cell) +
                               " is not on the map's boundary; allowed: a cell of the first or last row or column "
                               "(an opening in a wall row, or at the edge)");
    l.ioport_pickup = cell(need(io, "pickup", "/ioport"), "/ioport/pickup");
    free(l, l.ioport_pickup, "/ioport/pickup", "the pickup cell");
    const auto towards_port = heading_towards(l.ioport_pickup, l.ioport_cell);
    l.ioport_facing = io.contains("facing") ? heading(io["facing"], "/ioport/facing")
                                            : towards_port.value_or(Dir::down);
    faces(l.ioport_pickup, l.ioport_facing, l.ioport_cell, "/ioport/pickup", "/ioport/facing", "IOPort");

    // slots
    const auto& ss = need(j, "slots", "");
    if (!ss.is_array()) fail("/slots", "must be an array of slot objects, got " + describe_json(ss));
    for (std::size_t i = 0; i < ss.size(); ++i) {
      const std::string p = "/slots/" + std::to_string(i);
      const auto& s = ss[i];
      object(s, p, "a slot object {\"name\", \"cell\", \"pose\", \"facing\"}");
      keys(s, k_slot_keys, p);
      SlotDef d;
      d.name = string(need(s, "name", p), p + "/name");
      // the name appears inside payloads such as slot_changed(SLOT1,free)
      for (char c : d.name)
        if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '-')
          fail(p + "/name", "\"" + d.name + "\" has the character '" + std::string(1, c) +
                                "'; allowed: letters, digits, '_' and '-' (names appear inside message payloads)");
      for (const auto& prev : l.slots)
        if (prev.name == d.name) fail(p + "/name", "duplicate slot name \"" + d.name + "\"; slot names must be unique");
      if (s.contains("permanently_full")) d.permanently_full = boolean(s["permanently_full"], p + "/permanently_full");
      d.cell = cell(need(s, "cell", p), p + "/cell");
      inside(l, d.cell, p + "/cell");
      if (l.free(d.cell))
        fail(p + "/cell", "the box of " + d.name + " at " + cell_text(d.cell) +
                              " is a free cell in /map; a slot's box must be an obstacle ('X')");
      if (d.cell == l.ioport_cell) fail(p + "/cell", "the box of " + d.name + " is the IOPort's cell");
      for (const auto& prev : l.slots)
        if (prev.cell == d.cell)
          fail(p + "/cell", "cell " + cell_text(d.cell) + " is already the box of " + prev.name);
      if (s.contains("pose")) {
        d.pose = cell(s["pose"], p + "/pose");
        free(l, *d.pose, p + "/pose", "the pose");
        if (!s.contains("facing"))
          fail(p, "missing required key \"facing\" (the heading from the pose towards the box); allowed: "
                      "up, down, left, right");
        d.facing = heading(s["facing"], p + "/facing");
        faces(*d.pose, d.facing, d.cell, p + "/pose", p + "/facing", "box of " + d.name);
      } else if (!d.permanently_full) {
        fail(p, "missing required key \"pose\" (where the robot stands to use " + d.name +
                    "); only a slot with \"permanently_full\": true may omit pose and facing");
      } else if (s.contains("facing")) {
        d.facing = heading(s["facing"], p + "/facing");
      }
      l.slots.push_back(std::move(d));
    }

    // reachability from home over free cells, 4-neighbour
    std::vector<std::vector<bool>> seen(static_cast<std::size_t>(l.rows),
                                        std::vector<bool>(static_cast<std::size_t>(l.cols), false));
    std::deque<GridCell> todo{l.home};
    seen[static_cast<std::size_t>(l.home.y)][static_cast<std::size_t>(l.home.x)] = true;
    while (!todo.empty()) {
      const GridCell c = todo.front();
      todo.pop_front();
      for (const GridCell n : {GridCell{c.x + 1, c.y}, GridCell{c.x - 1, c.y}, GridCell{c.x, c.y + 1}, GridCell{c.x, c.y - 1}}) {
        if (!l.free(n) || seen[static_cast<std::size_t>(n.y)][static_cast<std::size_t>(n.x)]) continue;
        seen[static_cast<std::size_t>(n.y)][static_cast<std::size_t>(n.x)] = true;
        todo.push_back(n);
      }
    }
    auto reached = [&](GridCell c) { return seen[static_cast<std::size_t>(c.y)][static_cast<std::size_t>(c.x)]; };
    const std::string unreachable = " cannot be reached from home " + cell_text(l.home) +
                                    " over free cells (4-neighbour); open a path in /map";
    if (!reached(l.ioport_pickup)) fail("/ioport/pickup", "the pickup cell " + cell_text(l.ioport_pickup) + unreachable);
    for (std::size_t i = 0; i < l.slots.size(); ++i)
      if (l.slots[i].pose && !reached(*l.slots[i].pose))
        fail("/slots/" + std::to_string(i) + "/pose",
             "the pose " + cell_text(*l.slots[i].pose) + " of " + l.slots[i].name + unreachable);
    return l;
  }
};

}  // namespace

LayoutDef parse_layout(const json& j, const std::string& file, const std::string& pointer_prefix) {
  return LayoutParser{file, pointer_prefix}.parse(j);
}

LayoutDef load_layout_file(const std::string& path) {
  const std::string text = read_text_file(path, path, "");
  const json j = parse_json_text(text, path);
  LayoutDef l = parse_layout(j, path, "");
  // a file without a name is named after itself
  if (j.is_object() && !j.contains("name")) l.name = std::filesystem::path(path).stem().string();
  return l;
}

json layout_json(const LayoutDef& l) {
  auto cell = [](GridCell c) { return json::array({c.x, c.y}); };
  json j;
  j["name"] = l.name;
  j["cell_m"] = l.cell_m;
  j["map"] = l.map;
  j["home"] = {{"cell", cell(l.home)}, {"facing", to_string(l.home_facing)}};
  j["ioport"] = {{"cell", cell(l.ioport_cell)}, {"pickup", cell(l.ioport_pickup)}, {"facing", to_string(l.ioport_facing)}};
  j["slots"] = json::array();
  for (const auto& s : l.slots) {
    json js = {{"name", s.name}, {"cell", cell(s.cell)}};
    if (s.pose) {
      js["pose"] = cell(*s.pose);
      js["facing"] = to_string(s.facing);
    }
    if (s.permanently_full) js["permanently_full"] = true;
    j["slots"].push_back(js);
  }
  return j;
}

const char* tf25_json() { return k_tf25; }

std::vector<std::string> builtin_layout_names() { return {"tf25"}; }

const std::map<std::string, std::vector<std::string>>& layout_keys() {
  static const std::map<std::string, std::vector<std::string>> keys = {
      {"layout", k_layout_keys}, {"home", k_home_keys}, {"ioport", k_ioport_keys}, {"slot", k_slot_keys}};
  return keys;
}

bool is_builtin_layout(const std::string& name) { return name == "tf25"; }

LayoutDef builtin_layout(const std::string& name) {
  if (name == "tf25") return parse_layout(json::parse(k_tf25), "<built-in tf25>", "");
  std::string msg = "no built-in layout named \"" + name + "\"";
  const std::string hint = did_you_mean(name, builtin_layout_names());
  if (!hint.empty()) msg += " (did you mean \"" + hint + "\"?)";
  throw InputError("", "", msg + "; allowed: " + join(builtin_layout_names()));
}

}  // namespace cargotwin::hold
