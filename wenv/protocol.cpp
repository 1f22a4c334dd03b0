#include "wenv/protocol.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>

#include <nlohmann/json.hpp>

namespace cargotwin::wenv {

using nlohmann::json;

const char* to_string(MoveKind k) {
  switch (k) {
    case MoveKind::moveForward: return "moveForward";
    case MoveKind::moveBackward: return "moveBackward";
    case MoveKind::turnLeft: return "turnLeft";
    case MoveKind::turnRight: return "turnRight";
    case MoveKind::alarm: return "alarm";
  }
  return "alarm";
}

namespace {
constexpr const char* allowed_moves = "moveForward, moveBackward, turnLeft, turnRight, alarm";

std::optional<MoveKind> move_from(const std::string& s) {
  for (auto k : {MoveKind::moveForward, MoveKind::moveBackward, MoveKind::turnLeft, MoveKind::turnRight, MoveKind::alarm})
    if (s == to_string(k)) return k;
  return std::nullopt;
}

// a time as a JSON number or a numeric string ("330", " 330", "330.0"); nullopt when it is neither
std::optional<double> number_of(const json& v) {
  if (v.is_number()) return v.get<double>();
  if (!v.is_string()) return std::nullopt;
  const std::string s = v.get<std::string>();
  if (s.empty() || s.size() > 32) return std::nullopt;
  errno = 0;
  char* end = nullptr;
  const double d = std::strtod(s.c_str(), &end);
  while (end && (*end == ' ' || *end == '\t')) ++end;
  if (errno != 0 || end == s.c_str() || *end != '\0') return std::nullopt;
  return d;
}

// WEnv's strings are plain ASCII names; a target is one of the hold's names (no quoting needed, but
// nlohmann escapes whatever comes)
std::string obj2(const char* k1, const std::string& v1, const char* k2, const std::string& v2) {
  return "{" + json(k1).dump() + ":" + json(v1).dump() + "," + json(k2).dump() + ":" + json(v2).dump() + "}";
}
}  // namespace

Parsed parse_command(std::string_view text) {
  Parsed p;
  if (text.size() > max_command_bytes) {
    p.error = "the command is " + std::to_string(text.size()) + " bytes; allowed: at most " + std::to_string(max_command_bytes);
    return p;
  }
  json j;
  try {
    // depth: a command is one flat object; the parser's own recursion is bounded by the size limit
    j = json::parse(text);
  } catch (const json::exception& e) {
    p.error = std::string("not JSON (") + e.what() + "); allowed: {\"robotmove\":\"M\",\"time\":T}";
    return p;
  }
  if (!j.is_object()) {
    p.error = "the command is not a JSON object; allowed: {\"robotmove\":\"M\",\"time\":T}";
    return p;
  }
  if (!j.contains("robotmove") || !j["robotmove"].is_string()) {
    p.error = "/robotmove is missing or not a string; allowed: " + std::string(allowed_moves);
    return p;
  }
  const auto k = move_from(j["robotmove"].get<std::string>());
  if (!k) {
    p.error = "/robotmove \"" + j["robotmove"].get<std::string>().substr(0, 40) + "\" is not a move; allowed: " + allowed_moves;
    return p;
  }
  MoveCommand c;
  c.kind = *k;
  if (*k == MoveKind::alarm) {  // its time means nothing
    p.cmd = c;
    return p;
  }
  if (!j.contains("time")) {
    p.error = "/time is missing; allowed: a number of ms (or a numeric string), -1 or 0.." + std::to_string(max_time_ms);
    return p;
  }
  const auto t = number_of(j["time"]);
  if (!t || !std::isfinite(*t)) {
    p.error = "/time " + j["time"].dump().substr(0, 40) + " is not a number; allowed: a number of ms (or a numeric string)";
    return p;
  }
  if (*t == -1) {
    c.time_ms = -1;
  } else if (*t < 0 || *t > static_cast<double>(max_time_ms)) {
    p.error = "/time " + j["time"].dump().substr(0, 40) + " is out of range; allowed: -1 (until an alarm) or 0.." +
              std::to_string(max_time_ms) + " ms";
    return p;
  } else {
    c.time_ms = std::llround(*t);
  }
  p.cmd = c;
  return p;
}

std::string endmove_done(MoveKind k) { return obj2("endmove", "true", "move", to_string(k)); }
std::string collision(MoveKind k, const std::string& target) { return obj2("collision", to_string(k), "target", target); }
std::string endmove_collision(MoveKind k) { return obj2("endmove", "false", "move", std::string(to_string(k)) + "-collision"); }
std::string endmove_interrupted(MoveKind k) { return obj2("endmove", "false", "move", std::string(to_string(k)) + "-interrupted"); }
std::string notallowed_async(MoveKind k) { return obj2("endmove", "false", "move", std::string(to_string(k)) + "_notallowed (asynch)"); }
std::string notallowed_http(MoveKind k) { return obj2("endmove", "notallowed", "move", to_string(k)); }
std::string halt_answer(bool something_ran) { return obj2("endmove", "true", "move", something_ran ? "halt" : "haltnoop"); }
std::string json_error() { return obj2("endmove", "JSON error", "move", "unknown"); }
std::string sonar_message(const std::string& name, long long distance, const std::string& axis) {
  return "{\"sonarName\":" + json(name).dump() + ",\"distance\":" + std::to_string(distance) + ",\"axis\":" + json(axis).dump() + "}";
}

}  // namespace cargotwin::wenv
