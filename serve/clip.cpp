#include "serve/clip.hpp"

#include <signal.h>
#include <sys/prctl.h>

#include <cstdio>
#include <fstream>
#include <stdexcept>

#include "render/renderer.hpp"
#include "render/video.hpp"

namespace cargotwin::serve {

using nlohmann::json;

namespace {

json rgba(const sim::Rgba& c) { return {c.r, c.g, c.b, c.a}; }

const json& at(const json& j, const char* key) {
  if (!j.is_object() || !j.contains(key)) throw std::invalid_argument(std::string("missing \"") + key + "\"");
  return j.at(key);
}
template <typename T>
T get(const json& j, const char* key) {
  try {
    return at(j, key).get<T>();
  } catch (const json::exception&) {
    throw std::invalid_argument(std::string("\"") + key + "\" has the wrong type");
  }
}
sim::Rgba rgba_of(const json& j, const char* key) {
  const auto v = get<std::array<float, 4>>(j, key);
  return {v[0], v[1], v[2], v[3]};
}

}  // namespace

std::string scene_line(const sim::SceneView& s) {
  json b = json::array();
  for (const auto& v : s.bodies)
    b.push_back({{"shape", static_cast<int>(v.shape)}, {"half", v.half}, {"pos", v.pos}, {"quat", v.quat}, {"color", rgba(v.color)},
                 {"label", v.label}, {"role", to_string(v.role)}, {"emissive", v.emissive}});
  json beams = json::array();
  for (const auto& v : s.beams) beams.push_back({{"from", v.from}, {"to", v.to}, {"color", rgba(v.color)}});
  json slots = json::array();
  for (const auto& v : s.hud.slots) slots.push_back({{"name", v.name}, {"status", to_string(v.status)}, {"pid", v.pid}, {"weight_kg", v.weight_kg}});
  const auto& h = s.hud;
  json hud{{"t", h.t}, {"scenario", h.scenario}, {"load_kg", h.load_kg}, {"max_load_kg", h.max_load_kg}, {"slots", slots},
           {"led_on", h.led_on}, {"sonar_cm", h.sonar_cm}, {"sonar_valid", h.sonar_valid}, {"dfree_cm", h.dfree_cm},
           {"robot_task", h.robot_task}, {"last_messages", h.last_messages}};
  json j{{"hold_w_m", s.hold_w_m}, {"hold_h_m", s.hold_h_m}, {"cell_m", s.cell_m}, {"cols", s.cols}, {"rows", s.rows},
         {"bodies", b}, {"beams", beams}, {"robot", {s.robot_x, s.robot_y, s.robot_yaw_rad}}, {"hud", hud}};
  return j.dump(-1, ' ', false, json::error_handler_t::replace) + "\n";
}

sim::SceneView scene_from_json(const json& j) {
  sim::SceneView s;
  s.hold_w_m = get<double>(j, "hold_w_m");
  s.hold_h_m = get<double>(j, "hold_h_m");
  s.cell_m = get<double>(j, "cell_m");
  s.cols = get<int>(j, "cols");
  s.rows = get<int>(j, "rows");
  for (const auto& v : at(j, "bodies")) {
    sim::VisualBody b;
    const int shape = get<int>(v, "shape");
    if (shape < 0 || shape > 2) throw std::invalid_argument("\"shape\" must be 0 (box), 1 (cylinder) or 2 (sphere)");
    b.shape = static_cast<sim::Shape>(shape);
    b.half = get<std::array<double, 3>>(v, "half");
    b.pos = get<std::array<double, 3>>(v, "pos");
    b.quat = get<std::array<double, 4>>(v, "quat");
    b.color = rgba_of(v, "color");
    b.label = get<std::string>(v, "label");
    const auto role = sim::body_role_from(get<std::string>(v, "role"));
    if (!role) throw std::invalid_argument("\"role\" is none of the body roles (floor, wall, block, slot, ...)");
    b.role = *role;
    b.emissive = get<bool>(v, "emissive");
    s.bodies.push_back(std::move(b));
  }
  for (const auto& v : at(j, "beams")) s.beams.push_back({get<std::array<double, 3>>(v, "from"), get<std::array<double, 3>>(v, "to"), rgba_of(v, "color")});
  const auto r = get<std::array<double, 3>>(j, "robot");
  s.robot_x = r[0];
  s.robot_y = r[1];
  s.robot_yaw_rad = r[2];
  const auto& h = at(j, "hud");
  s.hud.t = get<double>(h, "t");
  s.hud.scenario = get<std::string>(h, "scenario");
  s.hud.load_kg = get<double>(h, "load_kg");
  s.hud.max_load_kg = get<double>(h, "max_load_kg");
  for (const auto& v : at(h, "slots")) {
    const auto status = sim::slot_status_from(get<std::string>(v, "status"));
    if (!status) throw std::invalid_argument("\"status\" is none of free, reserved, occupied, full");
    s.hud.slots.push_back({get<std::string>(v, "name"), *status, get<int>(v, "pid"), get<double>(v, "weight_kg")});
  }
  s.hud.led_on = get<bool>(h, "led_on");
  s.hud.sonar_cm = get<double>(h, "sonar_cm");
  s.hud.sonar_valid = get<bool>(h, "sonar_valid");
  s.hud.dfree_cm = get<double>(h, "dfree_cm");
  s.hud.robot_task = get<std::string>(h, "robot_task");
  s.hud.last_messages = get<std::vector<std::string>>(h, "last_messages");
  return s;
}

int render_clip(const std::string& scenes_path, const std::string& mp4_path, const ClipFormat& f) {
  // a what-if's helper: it goes when the what-if that started it is killed
  prctl(PR_SET_PDEATHSIG, SIGKILL);
  std::ifstream in(scenes_path);
  if (!in) {
    std::fprintf(stderr, "cargotwin serve --render-clip: cannot read %s\n", scenes_path.c_str());
    return 2;
  }
  render::RenderOptions ro;
  ro.width = f.width;
  ro.height = f.height;
  ro.camera = render::CameraView::overview;
  ro.shadows = false;
  const auto renderer = render::Renderer::create(ro);
  if (!renderer->available()) {
    std::fprintf(stderr, "no renderer: %s\n", renderer->why_not().c_str());
    return 1;
  }
  render::VideoOptions vo;
  vo.fps = f.fps;
  vo.crf = 28;  // a small file for a page
  render::VideoWriter video;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    sim::SceneView s;
    try {
      s = scene_from_json(json::parse(line));
    } catch (const std::exception& e) {
      std::fprintf(stderr, "cargotwin serve --render-clip: %s line %d: %s (allowed: lines written by serve's what-ifs)\n", scenes_path.c_str(), n, e.what());
      video.abort();
      return 2;
    }
    if (!video.is_open() && !video.open(mp4_path, f.width, f.height, vo)) break;
    if (!video.write(renderer->render(s))) break;
  }
  if (n == 0) {
    std::fprintf(stderr, "cargotwin serve --render-clip: %s has no scenes\n", scenes_path.c_str());
    return 2;
  }
  if (!video.error().empty() || !video.close()) {
    std::fprintf(stderr, "the clip: %s\n", video.error().c_str());
    return 1;
  }
  return 0;
}

}  // namespace cargotwin::serve
