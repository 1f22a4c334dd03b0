#include "sim/controller.hpp"

#include <dlfcn.h>

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "sim/controller_c.h"
#include "sim/ct_bridge.hpp"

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

const char* to_string(GripperFault f) {
  switch (f) {
    case GripperFault::none: return "";
    case GripperFault::no_container_in_reach: return "no_container_in_reach";
    case GripperFault::jammed_taking: return "jammed_taking";
    case GripperFault::jammed_releasing: return "jammed_releasing";
    case GripperFault::nothing_to_release: return "nothing_to_release";
  }
  return "";
}

namespace {
std::map<std::string, ControllerFactory>& registry() {
  static std::map<std::string, ControllerFactory> r;
  return r;
}

// a wheel command checked at the boundary: a finite number within the limit, else the run ends
// with the field, the value and the limit named (NaN never reaches Bullet)
void check_wheel(const char* field, double v, double limit) {
  if (!std::isfinite(v) || std::fabs(v) > limit) {
    char b[256];
    std::snprintf(b, sizeof b, "the wheel-level controller commanded %s = %g rad/s; allowed: a finite number within +-%g rad/s (the motors' no-load speed)",
                  field, v, limit);
    throw CommandError(b);
  }
}

MsgType type_of(const char* t) {
  const std::string s = t ? t : "dispatch";
  return s == "request" ? MsgType::request : s == "reply" ? MsgType::reply : s == "event" ? MsgType::event : MsgType::dispatch;
}

// adapts a C controller (either version) to the C++ interface; it is an actor on the bus under actor_name
class LibraryController final : public Controller, public Actor {
 public:
  LibraryController(void* handle, const ct_controller_api* v1, const ct_controller_api_v2* v2, std::string name, double max_wheel)
      : handle_(handle), v1_(v1), v2_(v2), name_(std::move(name)), max_wheel_(max_wheel) {}
  ~LibraryController() override {
    if (self_) v2_ ? v2_->destroy(self_) : v1_->destroy(self_);
    if (bus_) bus_->detach(name_);
    dlclose(handle_);
  }
  void configure(const nlohmann::json& config) override {
    if (v2_) {
      char err[512] = {0};
      self_ = v2_->create(config.dump().c_str(), name_.c_str(), err, sizeof err);
      err[sizeof err - 1] = 0;
      if (!self_) throw std::invalid_argument(std::string("the controller library refused its configuration: ") + (err[0] ? err : "(it gave no reason)"));
    } else {
      self_ = v1_->create(config.dump().c_str());
      if (!self_) throw std::invalid_argument("the controller library (v1) refused its configuration (v1 gives no reason)");
    }
    period_ = v2_ ? v2_->period_s(self_) : v1_->period_s(self_);
    if (!(period_ > 0 && period_ <= 10)) throw std::invalid_argument("the controller library's period_s() is " + std::to_string(period_) + " s; allowed (0, 10]");
  }
  double period_s() const override { return period_; }
  const std::string& name() const override { return name_; }
  void on_message(const Message& m, Bus& bus) override {
    if (v2_) {
      const ct_message cm = to_ct_message(m, name_, bus.now());
      v2_->on_message(self_, &cm, this, &LibraryController::send_v2);
    } else {
      v1_->on_message(self_, m.t, std::string(to_string(m.type)).c_str(), m.id.c_str(), m.from.c_str(), m.to.c_str(), m.payload.c_str());
    }
  }
  void start(Bus& bus) override {
    bus_ = &bus;
    bus.attach(this);
  }
  void step(const SensorView& v, Commands& out, Bus&) override {
    double wl = 0, wr = 0;
    int brake = 0, grip = 0;
    if (v2_) {
      ct_sensor_view_v2 cv{};
      cv.size = sizeof cv;
      cv.t = v.t;
      cv.enc_left_rad = v.enc_left_rad;
      cv.enc_right_rad = v.enc_right_rad;
      cv.enc_left_ticks = v.enc_left_ticks;
      cv.enc_right_ticks = v.enc_right_ticks;
      cv.gyro_z_rad_s = v.gyro_z_rad_s;
      cv.fix_fresh = v.fix_fresh ? 1 : 0;
      cv.fix_x_m = v.fix_x_m;
      cv.fix_y_m = v.fix_y_m;
      cv.fix_yaw_rad = v.fix_yaw_rad;
      cv.front_range_m = v.front_range_m;
      cv.front_range_max_m = v.front_range_max_m;
      cv.sonar_fresh = v.sonar_fresh ? 1 : 0;
      cv.sonar_valid = v.sonar_valid ? 1 : 0;
      cv.sonar_cm = v.sonar_cm;
      cv.gripper = static_cast<ct_gripper_state>(v.gripper);
      cv.gripper_detail = to_string(v.gripper_fault);
      ct_commands_v2 cc{};
      cc.size = sizeof cc;
      cc.wheel_left_rad_s = out.wheel_left_rad_s;
      cc.wheel_right_rad_s = out.wheel_right_rad_s;
      cc.brake = out.brake ? 1 : 0;
      cc.gripper = CT_GRIP_NONE;
      cc.gripper_hold = out.gripper_hold ? 1 : 0;
      cc.max_wheel_rad_s = max_wheel_;
      v2_->step(self_, &cv, &cc, this, &LibraryController::send_v2);
      if (cc.gripper_hold != 0 && cc.gripper_hold != 1)
        throw CommandError("the wheel-level controller commanded gripper_hold = " + std::to_string(cc.gripper_hold) + "; allowed: 0 or 1");
      out.gripper_hold = cc.gripper_hold == 1;
      wl = cc.wheel_left_rad_s;
      wr = cc.wheel_right_rad_s;
      brake = cc.brake;
      grip = static_cast<int>(cc.gripper);
    } else {
      ct_sensor_view cv{v.t, v.enc_left_rad, v.enc_right_rad, v.gyro_z_rad_s, v.fix_fresh ? 1 : 0, v.fix_x_m, v.fix_y_m,
                        v.fix_yaw_rad, v.front_range_m, v.sonar_fresh ? 1 : 0, v.sonar_valid ? 1 : 0, v.sonar_cm,
                        static_cast<int>(v.gripper)};
      ct_commands cc{out.wheel_left_rad_s, out.wheel_right_rad_s, out.brake ? 1 : 0, 0, 0};
      v1_->step(self_, &cv, &cc, this, &LibraryController::send_v1);
      wl = cc.wheel_left_rad_s;
      wr = cc.wheel_right_rad_s;
      brake = cc.brake;
      grip = cc.gripper;
    }
    check_wheel("wheel_left_rad_s", wl, max_wheel_);
    check_wheel("wheel_right_rad_s", wr, max_wheel_);
    if (brake != 0 && brake != 1) throw CommandError("the wheel-level controller commanded brake = " + std::to_string(brake) + "; allowed: 0 or 1");
    if (grip < 0 || grip > 2)
      throw CommandError("the wheel-level controller commanded gripper = " + std::to_string(grip) + "; allowed: 0 none, 1 take, 2 release");
    out.wheel_left_rad_s = wl;
    out.wheel_right_rad_s = wr;
    out.brake = brake == 1;
    out.gripper = grip == 1 ? GripperCommand::take : grip == 2 ? GripperCommand::release : GripperCommand::none;
  }

 private:
  void send(MsgType mt, const char* id, const char* to, const char* payload) {
    bus_->send(mt, id ? id : "", name_, mt == MsgType::event ? "none" : (to ? to : ""), payload ? payload : "");
  }
  static void send_v1(void* engine, const char* type, const char* id, const char* to, const char* payload) {
    static_cast<LibraryController*>(engine)->send(type_of(type), id, to, payload);
  }
  static void send_v2(void* engine, ct_msg_type type, const char* id, const char* to, const char* payload) {
    const bool known = type == CT_REQUEST || type == CT_REPLY || type == CT_DISPATCH || type == CT_EVENT;
    if (!known) throw CommandError("the wheel-level controller sent a message of type " + std::to_string(static_cast<int>(type)) + "; allowed: CT_REQUEST, CT_REPLY, CT_DISPATCH, CT_EVENT");
    static_cast<LibraryController*>(engine)->send(static_cast<MsgType>(type), id, to, payload);
  }
  void* handle_;
  const ct_controller_api* v1_;
  const ct_controller_api_v2* v2_;
  std::string name_;
  double max_wheel_;
  double period_ = 0.02;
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

std::unique_ptr<Controller> load_controller_library(const std::string& path, const std::string& actor_name, double max_wheel_rad_s) {
  void* h = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!h) throw std::runtime_error(path + ": cannot load controller library: " + dlerror());
  auto fail = [&](const std::string& why) {
    dlclose(h);
    return std::runtime_error(path + ": " + why + " (see sim/controller_c.h, docs/PLUGINS.md)");
  };
  if (auto e2 = reinterpret_cast<ct_entry_v2_fn>(dlsym(h, "cargotwin_controller_v2"))) {
    const ct_controller_api_v2* api = e2();
    if (!api) throw fail("cargotwin_controller_v2 returned NULL");
    if (api->size < sizeof(ct_controller_api_v2))
      throw fail("ct_controller_api_v2.size is " + std::to_string(api->size) + ", expected at least " + std::to_string(sizeof(ct_controller_api_v2)));
    if (api->abi_version != CT_CONTROLLER_ABI_V2) throw fail("cargotwin_controller_v2's abi_version is " + std::to_string(api->abi_version) + ", expected 2");
    if (!api->create || !api->destroy || !api->period_s || !api->step || !api->on_message)
      throw fail("the v2 table has a NULL entry (create, destroy, period_s, on_message and step are all needed)");
    return std::make_unique<LibraryController>(h, nullptr, api, actor_name, max_wheel_rad_s);
  }
  auto entry = reinterpret_cast<ct_entry_fn>(dlsym(h, "cargotwin_controller_v1"));
  if (!entry) throw fail("no symbol cargotwin_controller_v2 (or the older cargotwin_controller_v1): not a wheel-level plug-in");
  const ct_controller_api* api = entry();
  if (!api || api->abi_version != 1 || !api->create || !api->destroy || !api->period_s || !api->step || !api->on_message)
    throw fail("cargotwin_controller_v1 returned an incomplete table or abi_version != 1");
  return std::make_unique<LibraryController>(h, api, nullptr, actor_name, max_wheel_rad_s);
}

}  // namespace cargotwin::sim
