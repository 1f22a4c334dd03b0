#pragma once
// A read-only picture of the world for renderers: shapes, poses, colours, labels, and a HUD model.
// Built by the world's owner (hold/) each time a frame is wanted; renderers (render/) draw it and
// never see Bullet or the cargo logic. Frame: the hold frame (x right, y down, metres from the
// hold's top-left inner corner) with z up from the floor; rotations as a quaternion in that frame.
#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace cargotwin::sim {

// What a body of the hold is: the hold world's fixtures (floor ... sonar) and what a scene adds
// (the HOME marking, the crates and containers, the robot's parts, the LED). Renderers pick a
// body's look by it; the words are its spelling in clip files and contact descriptions.
enum class BodyRole { floor, wall, block, slot, slot_full, ioport, sonar, home, container, chassis, wheel, caster, led };
inline constexpr BodyRole k_body_roles[] = {BodyRole::floor,  BodyRole::wall,      BodyRole::block,   BodyRole::slot,
                                            BodyRole::slot_full, BodyRole::ioport, BodyRole::sonar,  BodyRole::home,
                                            BodyRole::container, BodyRole::chassis, BodyRole::wheel, BodyRole::caster,
                                            BodyRole::led};
constexpr const char* to_string(BodyRole r) {
  switch (r) {
    case BodyRole::floor: return "floor";
    case BodyRole::wall: return "wall";
    case BodyRole::block: return "block";
    case BodyRole::slot: return "slot";
    case BodyRole::slot_full: return "slot_full";
    case BodyRole::ioport: return "ioport";
    case BodyRole::sonar: return "sonar";
    case BodyRole::home: return "home";
    case BodyRole::container: return "container";
    case BodyRole::chassis: return "chassis";
    case BodyRole::wheel: return "wheel";
    case BodyRole::caster: return "caster";
    case BodyRole::led: return "led";
  }
  return "block";
}
inline std::optional<BodyRole> body_role_from(std::string_view s) {
  for (BodyRole r : k_body_roles)
    if (s == to_string(r)) return r;
  return std::nullopt;
}

// A slot as the HUD shows it: free, reserved (a request holds it, or the system said so),
// occupied (a container rests in it), full (permanently, by the layout).
enum class SlotStatus { free, reserved, occupied, full };
constexpr const char* to_string(SlotStatus s) {
  switch (s) {
    case SlotStatus::free: return "free";
    case SlotStatus::reserved: return "reserved";
    case SlotStatus::occupied: return "occupied";
    case SlotStatus::full: return "full";
  }
  return "free";
}
inline std::optional<SlotStatus> slot_status_from(std::string_view s) {
  for (SlotStatus v : {SlotStatus::free, SlotStatus::reserved, SlotStatus::occupied, SlotStatus::full})
    if (s == to_string(v)) return v;
  return std::nullopt;
}

struct Rgba {
  float r = 1, g = 1, b = 1, a = 1;
};

enum class Shape { box, cylinder, sphere };

struct VisualBody {
  Shape shape = Shape::box;
  // box: half extents (x, y, z); cylinder: {radius, radius, half length} with its axis along local z;
  // sphere: {radius, radius, radius}
  std::array<double, 3> half{0.5, 0.5, 0.5};
  std::array<double, 3> pos{0, 0, 0};       // centre, hold frame, m (z up)
  std::array<double, 4> quat{0, 0, 0, 1};   // x, y, z, w
  Rgba color;
  std::string label;   // drawn on the body's top face when not empty (e.g. a PID)
  BodyRole role = BodyRole::block;  // what it is (a body drawn as a plain block unless said)
  bool emissive = false;  // lit regardless of lighting (the LED when on, the sonar beam)
};

// a segment drawn as a thin beam (the sonar ray), hold frame
struct Beam {
  std::array<double, 3> from{0, 0, 0};
  std::array<double, 3> to{0, 0, 0};
  Rgba color;
};

struct HudSlot {
  std::string name;
  SlotStatus status = SlotStatus::free;
  int pid = 0;         // 0 = none
  double weight_kg = 0;
};

struct Hud {
  double t = 0;                 // simulated time, s
  std::string scenario;
  double load_kg = 0, max_load_kg = 500;
  std::vector<HudSlot> slots;
  bool led_on = false;
  double sonar_cm = 0;
  bool sonar_valid = true;
  double dfree_cm = 30;
  std::string robot_task;       // e.g. "carrying PID 17 to SLOT1"
  std::vector<std::string> last_messages;  // newest last
};

struct SceneView {
  double hold_w_m = 0, hold_h_m = 0;  // inner size of the hold
  double cell_m = 0.5;
  int cols = 0, rows = 0;
  std::vector<VisualBody> bodies;
  std::vector<Beam> beams;
  // robot pose for cameras that follow it
  double robot_x = 0, robot_y = 0, robot_yaw_rad = 0;
  Hud hud;
};

}  // namespace cargotwin::sim
