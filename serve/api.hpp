#pragma once
// The HTTP interface of `cargotwin serve`, apart from any HTTP library: a request goes in as plain
// data, a response comes out. The server (serve/server.cpp) only moves bytes between cpp-httplib
// and this; the tests (tests/serve/) call it directly, without a socket or a browser.
//
// routes (every other path is 404, every other method 405; no route takes a query string):
//   GET  /  /app.js  /style.css   the embedded page (compiled in: no path reaches the file system)
//   GET  /api/state               the whole live state (JSON)
//   GET  /api/events              server-sent events: "snapshot" (the whole state) first, then "update"s
//   GET  /api/camera.jpg          the latest rendered camera frame (JPEG; 503 before the first)
//   GET  /api/log.jsonl           the session's whole message log, as the twin writes it to its file
//                                 (serve/live_twin.hpp): complete lines only
//   GET  /api/whatif/B-K/clip.mp4 what-if K of batch B's clip (serve/whatif.hpp; 404 while it has none)
//   POST /api/speed   {"speed": 0 | 1 | 5 | 20}       0 = paused
//   POST /api/action  {"do": ..., parameters}        a timeline action, fired now (docs/SCENARIOS.md)
//   POST /api/reset   {} or no body                  back to the scenario's start
//   POST /api/whatif  {"action": {"do": ..., parameters}, "n": 1..8, "delay": [LO, HI], "horizon_s": H}
//                     fork n headless what-ifs from now (serve/whatif.hpp); GET /api/whatif: their verdicts
// errors: JSON {"error": what is wrong, "allowed": what is allowed, "where": JSON pointer?} with
// 400 (bad JSON or values), 404, 405, 413 (body over max_body_bytes), 415 (not application/json).
// A request that fails validation changes nothing.
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "scenarios/scenario.hpp"

namespace cargotwin::serve {

inline constexpr std::size_t max_body_bytes = 16 * 1024;  // a control request's body, bytes
inline constexpr int max_json_depth = 8;                  // nesting of a control request's JSON
inline const std::vector<double>& allowed_speeds() {
  static const std::vector<double> v{0, 1, 5, 20};
  return v;
}

// what a validated control asks the twin to do
struct SetSpeed {
  double speed = 1;
};
struct Inject {
  scenarios::ActionDef action;
};
struct Reset {};
// "fork N what-ifs from now" (serve/whatif.hpp): the action k of n fires delay_lo + k (hi - lo) / (n - 1)
// s after the fork, in a headless copy of the run that goes on until horizon_s after it
struct WhatIf {
  scenarios::ActionDef action;
  int n = 4;
  double delay_lo = 0, delay_hi = 0;
  double horizon_s = 60;
};
inline constexpr int max_whatifs = 8;            // n, per request
inline constexpr double max_whatif_horizon_s = 600;
using Control = std::variant<SetSpeed, Inject, Reset, WhatIf>;

// the twin as the interface sees it (serve/live_twin.hpp; a fake in the tests)
class TwinPort {
 public:
  virtual ~TwinPort() = default;
  virtual const scenarios::ScenarioDef& scenario() const = 0;  // the context actions are validated in
  virtual nlohmann::json post(Control c) = 0;                  // queues it; what to tell the page
  virtual std::string state_json() const = 0;
  virtual std::shared_ptr<const std::vector<std::uint8_t>> camera_jpeg() const = 0;  // nullptr: none yet
  virtual std::string whatif_json() const { return "{\"whatifs\":[]}"; }            // GET /api/whatif
  virtual std::string log_path() const { return ""; }                             // the log file, "" = none
  virtual std::string whatif_clip(int /*batch*/, int /*k*/) const { return ""; }  // a clip's file, "" = none
};

struct Request {
  std::string method;  // GET, POST, ...
  std::string path;    // without the query string
  std::multimap<std::string, std::string> query;
  std::string content_type;  // "" when absent
  std::string body;
};

struct Response {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  bool event_stream = false;  // GET /api/events: the server streams the twin's updates instead
  // the server sends this file instead of body, up to its last complete line when whole_lines (a
  // path the twin chose, never one from the request)
  std::string file;
  bool whole_lines = false;
  std::vector<std::pair<std::string, std::string>> headers;
};

// an embedded file of the page
struct PageFile {
  const char* path;  // "/", "/app.js", "/style.css"
  const char* content_type;
  const char* text;
};
const std::vector<PageFile>& page_files();  // serve/page_files.cpp, generated at configure time

// the JSON error body and response
Response error(int status, const std::string& what, const std::string& allowed, const std::string& where = "");

// parse and validate a control body for a POST route ("/api/speed", "/api/action", "/api/reset");
// on success the control, else the error response (nothing queued)
std::variant<Control, Response> parse_control(const std::string& path, const std::string& content_type, const std::string& body,
                                              const scenarios::ScenarioDef& sc);

// the body of POST /api/whatif, already a JSON object
std::variant<Control, Response> parse_whatif(const nlohmann::json& j, const scenarios::ScenarioDef& sc);

// the whole interface: route, validate, act on the twin
Response handle(const Request& req, TwinPort& twin);

}  // namespace cargotwin::serve
