// The built-in cargo logic as a cargo-level plug-in (build/libcargo.so): hold::ReferenceCargo behind
// the C entry point of sim/system_c.h, so that `cargotwin run --system build/libcargo.so` runs the
// very code the in-process default runs, through the boundary a team's library uses.
#include <cstring>
#include <exception>
#include <string>

#include <nlohmann/json.hpp>

#include "hold/reference_cargo.hpp"
#include "sim/system_c.h"

namespace {

using cargotwin::hold::ReferenceCargo;

struct Ctx {
  void* engine;
  ct_system_send_fn send;
};

cargotwin::sim::SendFn to_c(const Ctx& c) {
  return [&c](cargotwin::sim::MsgType type, const std::string& id, const std::string& from, const std::string& to,
              const std::string& payload) {
    c.send(c.engine, static_cast<ct_msg_type>(type), id.c_str(), from.c_str(), to.c_str(), payload.c_str());
  };
}

void* create(const char* config_json, char* err, size_t err_len) {
  try {
    return new ReferenceCargo(nlohmann::json::parse(config_json ? config_json : ""));
  } catch (const std::exception& e) {
    if (err && err_len > 0) {
      std::strncpy(err, e.what(), err_len - 1);
      err[err_len - 1] = 0;
    }
    return nullptr;
  }
}
void destroy(void* self) { delete static_cast<ReferenceCargo*>(self); }
double period_s(void* self) { return static_cast<ReferenceCargo*>(self)->period_s(); }
void on_message(void* self, const ct_message* m, void* engine, ct_system_send_fn send) {
  cargotwin::sim::Message msg;
  msg.t = m->t;
  msg.seq = m->seq;
  msg.type = static_cast<cargotwin::sim::MsgType>(m->type);
  msg.id = m->id;
  msg.from = m->from;
  msg.to = m->to;
  msg.payload = m->payload;
  const Ctx c{engine, send};
  static_cast<ReferenceCargo*>(self)->on_message(msg, m->receiver, m->now, to_c(c));
}
void tick(void* self, double t, void* engine, ct_system_send_fn send) {
  const Ctx c{engine, send};
  static_cast<ReferenceCargo*>(self)->tick(t, to_c(c));
}

const ct_system_api api = {sizeof(ct_system_api), CT_SYSTEM_ABI_VERSION, "cargoservice\0cargorobot\0sonarwatcher\0",
                           create, destroy, period_s, on_message, tick};

}  // namespace

extern "C" __attribute__((visibility("default"))) const ct_system_api* cargotwin_system_v1(void) { return &api; }
