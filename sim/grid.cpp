#include "sim/grid.hpp"

#include <numbers>

namespace cargotwin::sim {

const char* to_string(Dir d) {
  switch (d) {
    case Dir::up: return "up";
    case Dir::right: return "right";
    case Dir::down: return "down";
    case Dir::left: return "left";
  }
  return "up";
}

std::optional<Dir> dir_from_string(const std::string& s) {
  if (s == "up") return Dir::up;
  if (s == "right") return Dir::right;
  if (s == "down") return Dir::down;
  if (s == "left") return Dir::left;
  return std::nullopt;
}

Dir turn_left(Dir d) { return static_cast<Dir>((static_cast<int>(d) + 3) % 4); }
Dir turn_right(Dir d) { return static_cast<Dir>((static_cast<int>(d) + 1) % 4); }
int dx(Dir d) { return d == Dir::right ? 1 : d == Dir::left ? -1 : 0; }
int dy(Dir d) { return d == Dir::down ? 1 : d == Dir::up ? -1 : 0; }

double dir_yaw(Dir d) {
  switch (d) {
    case Dir::right: return 0.0;
    case Dir::down: return std::numbers::pi / 2;
    case Dir::left: return std::numbers::pi;
    case Dir::up: return -std::numbers::pi / 2;
  }
  return 0.0;
}

}  // namespace cargotwin::sim
