#pragma once
// The bus's Message as the C plug-in levels see it (sim/ct_message.h), for both library adapters
// (sim/controller.cpp, sim/system.cpp). The result points into m and receiver: valid while they live.
#include <string>

#include "sim/bus.hpp"
#include "sim/ct_message.h"

namespace cargotwin::sim {

inline ct_message to_ct_message(const Message& m, const std::string& receiver, double now) {
  ct_message cm{};
  cm.size = sizeof cm;
  cm.t = m.t;
  cm.seq = m.seq;
  cm.type = static_cast<ct_msg_type>(m.type);
  cm.id = m.id.c_str();
  cm.from = m.from.c_str();
  cm.to = m.to.c_str();
  cm.payload = m.payload.c_str();
  cm.receiver = receiver.c_str();
  cm.now = now;
  return cm;
}

}  // namespace cargotwin::sim
