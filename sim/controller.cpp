#include "sim/controller.hpp"

#include <dlfcn.h>

#include <stdexcept>

#include "sim/controller_c.h"

namespace cargotwin::sim {

const char* to_string(GripperState s) {
  switch (s) {
    case GripperState::empty: return "empty";
    case GripperState::taking: return "taking";
    case GripperState::holding: return "holding";
    case GripperState::releasing: return "releasing";
    case GripperState::failed: return "failed";
  }
  return "empty";
}

namespace {
std::map<std::string, ControllerFactory>& registry() {
  static std::map<std::string, ControllerFactory> r;
  return r;
}

// adapts a C controller to the C++ interface; it is an actor on the bus under actor_name
class LibraryController final : public Controller, public Actor {
 public:
  LibraryController(void* handle, const ct_controller_api* api, std::string name)
      : handle_(handle), api_(api), name_(std::move(name)) {}
  ~LibraryController() override {
    if (self_) api_->destroy(self_);
    if (bus_) bus_->detach(name_);
    dlclose(handle_);
  }
  void configure(const nlohmann::json& config) override {
    self_ = api_->create(config.dump().c_str());
    if (!self_) throw std::invalid_argument("controller library refused its configuration");
  }
  double period_s() const override { return api_->period_s(self_); }
  const std::string& name() const override { return name_; }
  void on_message(const Message& m, Bus&) override {
    api_->on_message(self_, m.t, std::string(to_string(m.type)).c_str(), m.id.c_str(), m.from.c_str(), m.to.c_str(),
                     m.payload.c_str());
  }
  void start(Bus& bus) override {
    bus_ = &bus;
    bus.attach(this);
  }
  void step(const SensorView& v, Commands& out, Bus&) override {
    ct_sensor_view cv{v.t, v.enc_left_rad, v.enc_right_rad, v.gyro_z_rad_s, v.fix_fresh ? 1 : 0, v.fix_x_m, v.fix_y_m,
                      v.fix_yaw_rad, v.front_range_m, v.sonar_fresh ? 1 : 0, v.sonar_valid ? 1 : 0, v.sonar_cm,
                      static_cast<int>(v.gripper)};
    ct_commands cc{out.wheel_left_rad_s, out.wheel_right_rad_s, out.brake ? 1 : 0, 0, out.led_on ? 1 : 0};
    api_->step(self_, &cv, &cc, this, &LibraryController::send_cb);
    out.wheel_left_rad_s = cc.wheel_left_rad_s;
    out.wheel_right_rad_s = cc.wheel_right_rad_s;
    out.brake = cc.brake != 0;
    out.gripper = cc.gripper == 1 ? GripperCommand::take : cc.gripper == 2 ? GripperCommand::release : GripperCommand::none;
    out.led_on = cc.led_on != 0;
  }

 private:
  static void send_cb(void* engine, const char* type, const char* id, const char* to, const char* payload) {
    auto* self = static_cast<LibraryController*>(engine);
    const std::string t = type ? type : "dispatch";
    MsgType mt = t == "request" ? MsgType::request : t == "reply" ? MsgType::reply : t == "event" ? MsgType::event : MsgType::dispatch;
    self->bus_->send(mt, id ? id : "", self->name_, mt == MsgType::event ? "none" : (to ? to : ""), payload ? payload : "");
  }
  void* handle_;
  const ct_controller_api* api_;
  std::string name_;
  void* self_ = nullptr;
  Bus* bus_ = nullptr;
};
}  // namespace

void register_controller(const std::string& name, ControllerFactory f) { registry()[name] = std::move(f); }

std::unique_ptr<Controller> make_controller(const std::string& name) {
  auto it = registry().find(name);
  if (it == registry().end()) return nullptr;
  return it->second();
}

std::vector<std::string> controller_names() {
  std::vector<std::string> out;
  for (auto& [k, v] : registry()) out.push_back(k);
  return out;
}

std::unique_ptr<Controller> load_controller_library(const std::string& path, const std::string& actor_name) {
  void* h = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!h) throw std::runtime_error(path + ": cannot load controller library: " + dlerror());
  auto entry = reinterpret_cast<ct_entry_fn>(dlsym(h, "cargotwin_controller_v1"));
  if (!entry) {
    dlclose(h);
    throw std::runtime_error(path + ": no symbol cargotwin_controller_v1 (see sim/controller_c.h)");
  }
  const ct_controller_api* api = entry();
  if (!api || api->abi_version != 1 || !api->create || !api->destroy || !api->period_s || !api->step || !api->on_message) {
    dlclose(h);
    throw std::runtime_error(path + ": cargotwin_controller_v1 returned an incomplete table or abi_version != 1");
  }
  return std::make_unique<LibraryController>(h, api, actor_name);
}

}  // namespace cargotwin::sim
