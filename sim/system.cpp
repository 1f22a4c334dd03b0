#include "sim/system.hpp"

#include <dlfcn.h>

#include <algorithm>
#include <stdexcept>

#include "sim/ct_bridge.hpp"
#include "sim/system_c.h"

namespace cargotwin::sim {

class SystemPorts::Port final : public Actor {
 public:
  Port(SystemPorts& owner, std::string name) : owner_(owner), name_(std::move(name)) {}
  const std::string& name() const override { return name_; }
  void on_message(const Message& m, Bus& bus) override { owner_.system_.on_message(m, name_, bus.now(), owner_.send_fn_); }

 private:
  SystemPorts& owner_;
  std::string name_;
};

SystemPorts::SystemPorts(System& system, Bus& bus) : system_(system), bus_(bus) {
  send_fn_ = [this](MsgType type, const std::string& id, const std::string& from, const std::string& to, const std::string& payload) {
    send(type, id, from, to, payload);
  };
  for (const auto& n : system_.actors()) {
    if (n.empty() || bus_.has(n)) throw std::invalid_argument("system under test: actor name '" + n + "' is empty or taken by the twin");
    ports_.push_back(std::make_unique<Port>(*this, n));
    bus_.attach(ports_.back().get());
  }
}

SystemPorts::~SystemPorts() {
  for (const auto& p : ports_) bus_.detach(p->name());
}

void SystemPorts::tick(double t) { system_.tick(t, send_fn_); }

void SystemPorts::send(MsgType type, const std::string& id, const std::string& from, const std::string& to, const std::string& payload) {
  const auto& mine = system_.actors();
  std::string problem;
  if (std::find(mine.begin(), mine.end(), from) == mine.end()) problem = "its sender '" + from + "' is not one of the system's actors";
  else if (id.empty()) problem = "it has no message id";
  else if (type != MsgType::event && !bus_.has(to)) problem = "its receiver '" + to + "' is no actor of the twin";
  if (!problem.empty()) {
    // bounded: a system that keeps doing it would otherwise fill the report
    if (warnings_.size() < 20)
      warnings_.push_back("t=" + std::to_string(bus_.now()) + ": the system under test sent " + std::string(to_string(type)) + " '" + id +
                          "' and it was dropped: " + problem);
    return;
  }
  bus_.send(type, id, from, type == MsgType::event ? "none" : to, payload);
}

namespace {

// a System behind the C entry point of sim/system_c.h
class LibrarySystem final : public System {
 public:
  LibrarySystem(void* handle, const ct_system_api* api, void* self, std::vector<std::string> actors)
      : handle_(handle), api_(api), self_(self), actors_(std::move(actors)) {}
  ~LibrarySystem() override {
    api_->destroy(self_);
    dlclose(handle_);
  }
  const std::vector<std::string>& actors() const override { return actors_; }
  double period_s() const override { return api_->period_s(self_); }
  void on_message(const Message& m, const std::string& receiver, double now, const SendFn& send) override {
    const ct_message cm = to_ct_message(m, receiver, now);
    api_->on_message(self_, &cm, const_cast<SendFn*>(&send), &send_cb);
  }
  void tick(double t, const SendFn& send) override { api_->tick(self_, t, const_cast<SendFn*>(&send), &send_cb); }

 private:
  static void send_cb(void* ctx, ct_msg_type type, const char* id, const char* from, const char* to, const char* payload) {
    const auto& send = *static_cast<const SendFn*>(ctx);
    // an unknown type is refused by SystemPorts through an empty id
    const bool known = type == CT_REQUEST || type == CT_REPLY || type == CT_DISPATCH || type == CT_EVENT;
    send(known ? static_cast<MsgType>(type) : MsgType::dispatch, known && id ? id : "", from ? from : "", to ? to : "",
         payload ? payload : "");
  }
  void* handle_;
  const ct_system_api* api_;
  void* self_;
  std::vector<std::string> actors_;
};

}  // namespace

static_assert(static_cast<int>(MsgType::request) == CT_REQUEST && static_cast<int>(MsgType::reply) == CT_REPLY &&
              static_cast<int>(MsgType::dispatch) == CT_DISPATCH && static_cast<int>(MsgType::event) == CT_EVENT);

std::unique_ptr<System> load_system_library(const std::string& path, const std::string& config_json) {
  void* h = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!h) throw std::runtime_error(path + ": cannot load the system library: " + dlerror());
  auto fail = [&](const std::string& why) {
    dlclose(h);
    return std::runtime_error(path + ": " + why + " (see sim/system_c.h, docs/PLUGINS.md)");
  };
  auto entry = reinterpret_cast<ct_system_entry_fn>(dlsym(h, "cargotwin_system_v1"));
  if (!entry) throw fail("no symbol cargotwin_system_v1: not a cargo-level plug-in");
  const ct_system_api* api = entry();
  if (!api) throw fail("cargotwin_system_v1 returned NULL");
  if (api->size < sizeof(ct_system_api)) throw fail("ct_system_api.size is " + std::to_string(api->size) + ", expected at least " + std::to_string(sizeof(ct_system_api)));
  if (api->abi_version != CT_SYSTEM_ABI_VERSION) throw fail("abi_version is " + std::to_string(api->abi_version) + ", this twin speaks " + std::to_string(CT_SYSTEM_ABI_VERSION));
  if (!api->create || !api->destroy || !api->period_s || !api->on_message || !api->tick || !api->actors)
    throw fail("the table has a NULL entry (actors, create, destroy, period_s, on_message and tick are all needed)");
  std::vector<std::string> actors;
  for (const char* p = api->actors; *p; p += actors.back().size() + 1) {
    actors.emplace_back(p);
    if (actors.size() > 64) throw fail("more than 64 actor names (is the list ended by an empty name?)");
  }
  if (actors.empty()) throw fail("the library declares no actor");
  char err[512] = {0};
  void* self = api->create(config_json.c_str(), err, sizeof err);
  err[sizeof err - 1] = 0;
  if (!self) throw fail(std::string("the library refused its configuration: ") + (err[0] ? err : "(it gave no reason)"));
  const double p = api->period_s(self);
  if (!(p > 0 && p <= 10)) {
    api->destroy(self);
    throw fail("period_s() is " + std::to_string(p) + " s, allowed (0, 10]");
  }
  return std::make_unique<LibrarySystem>(h, api, self, std::move(actors));
}

}  // namespace cargotwin::sim
