#include "serve/api.hpp"

#include <algorithm>
#include <cmath>

namespace cargotwin::serve {

using nlohmann::json;

namespace {

struct Route {
  const char* path;
  const char* method;
};

// every route, for routing and for the 404/405 messages
const std::vector<Route>& routes() {
  static const std::vector<Route> r = [] {
    std::vector<Route> v;
    for (const auto& f : page_files()) v.push_back({f.path, "GET"});
    for (const char* p : {"/api/state", "/api/events", "/api/camera.jpg", "/api/log.jsonl", "/api/whatif", "/api/whatif/B-K/clip.mp4"})
      v.push_back({p, "GET"});
    for (const char* p : {"/api/speed", "/api/action", "/api/reset", "/api/whatif"}) v.push_back({p, "POST"});
    return v;
  }();
  return r;
}

std::string list_routes() {
  std::string s;
  for (const auto& r : routes()) s += (s.empty() ? "" : ", ") + std::string(r.method) + " " + r.path;
  return s;
}

// a short, printable excerpt of what the client sent (for error messages)
std::string excerpt(const std::string& s) {
  std::string o;
  for (char c : s.substr(0, 60)) o += (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) ? '?' : c;
  return s.size() > 60 ? o + "..." : o;
}

std::string speeds_text() {
  std::string s;
  for (double v : allowed_speeds()) s += (s.empty() ? "" : ", ") + std::to_string(static_cast<int>(v));
  return s + " (0 = paused)";
}

bool is_json_type(const std::string& ct) {
  std::string base = ct.substr(0, ct.find(';'));
  base.erase(std::remove(base.begin(), base.end(), ' '), base.end());
  std::transform(base.begin(), base.end(), base.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return base == "application/json";
}

// the body as a JSON object: no body means {} (for reset only), size, type, syntax and depth checked
std::variant<json, Response> body_object(const std::string& content_type, const std::string& body, bool empty_ok) {
  if (body.size() > max_body_bytes)
    return error(413, "the body has " + std::to_string(body.size()) + " bytes", "at most " + std::to_string(max_body_bytes) + " bytes");
  if (body.empty()) {
    if (empty_ok) return json::object();
    return error(400, "the body is empty", "a JSON object, Content-Type: application/json");
  }
  if (!is_json_type(content_type))
    return error(415, "Content-Type is \"" + excerpt(content_type) + "\"", "application/json (a JSON object in the body)");
  bool too_deep = false;
  json j;
  try {
    j = json::parse(body, [&](int depth, json::parse_event_t, json&) {
      if (depth > max_json_depth) too_deep = true;
      return true;
    });
  } catch (const json::exception& e) {
    // a syntax error, or a number out of range (1e999)
    return error(400, std::string("the body is not valid JSON: ") + e.what(), "a JSON object, e.g. {\"do\": \"request_load\", \"pid\": 17}");
  }
  if (too_deep) return error(400, "the JSON is nested more than " + std::to_string(max_json_depth) + " levels deep", "a flat JSON object");
  if (!j.is_object()) return error(400, "the body is JSON but not an object (" + std::string(j.type_name()) + ")", "a JSON object");
  return j;
}

// "what; allowed: x" from the scenario parser -> what, x
std::pair<std::string, std::string> split_allowed(const std::string& problem) {
  const auto k = problem.find("; allowed: ");
  if (k == std::string::npos) return {problem, ""};
  return {problem.substr(0, k), problem.substr(k + 11)};
}

}  // namespace

// POST /api/whatif: {"action": {...}, "n": N, "delay": [LO, HI], "horizon_s": H} (serve/whatif.hpp)
std::variant<Control, Response> parse_whatif(const json& j, const scenarios::ScenarioDef& sc) {
  const char* allowed = "{\"action\": {\"do\": ..., parameters}, \"n\": 1..8, \"delay\": [LO, HI] (s, 0 <= LO <= HI <= 600), \"horizon_s\": H (s, > HI, <= 600)}";
  for (auto it = j.begin(); it != j.end(); ++it)
    if (it.key() != "action" && it.key() != "n" && it.key() != "delay" && it.key() != "horizon_s")
      return error(400, "unknown key \"" + excerpt(it.key()) + "\"", allowed, "/" + excerpt(it.key()));
  if (!j.contains("action") || !j["action"].is_object()) return error(400, "\"action\" must be an object", allowed, "/action");
  WhatIf w;
  const json& n = j.value("n", json(4));
  if (!n.is_number_integer() || n.get<std::int64_t>() < 1 || n.get<std::int64_t>() > max_whatifs)
    return error(400, "\"n\" must be an integer 1.." + std::to_string(max_whatifs) + ", got " + excerpt(n.dump()), allowed, "/n");
  w.n = n.get<int>();
  const json& d = j.value("delay", json::array({0, 0}));
  if (!d.is_array() || d.size() != 2 || !d[0].is_number() || !d[1].is_number() || !std::isfinite(d[0].get<double>()) ||
      !std::isfinite(d[1].get<double>()) || d[0].get<double>() < 0 || d[0].get<double>() > d[1].get<double>() || d[1].get<double>() > max_whatif_horizon_s)
    return error(400, "\"delay\" must be [LO, HI] with 0 <= LO <= HI <= 600, got " + excerpt(d.dump()), allowed, "/delay");
  w.delay_lo = d[0].get<double>();
  w.delay_hi = d[1].get<double>();
  const json& h = j.value("horizon_s", json(60));
  if (!h.is_number() || !std::isfinite(h.get<double>()) || h.get<double>() <= w.delay_hi || h.get<double>() > max_whatif_horizon_s)
    return error(400, "\"horizon_s\" must be a number > the delay's HI and <= 600, got " + excerpt(h.dump()), allowed, "/horizon_s");
  w.horizon_s = h.get<double>();
  json a = j["action"];
  for (const char* k : {"at", "on", "nth", "delay"})
    if (a.contains(k))
      return error(400, std::string("\"") + k + "\" is a timeline trigger; a what-if's action fires after its delay", allowed,
                   std::string("/action/") + k);
  a["at"] = 0;
  try {
    w.action = scenarios::parse_action(a, sc, "<request>", "/action");
  } catch (const hold::InputError& e) {
    const auto [what, allow] = split_allowed(e.problem);
    return error(400, what, allow.empty() ? "see docs/SCENARIOS.md, \"Timeline actions\"" : allow, e.pointer.empty() ? "/action" : e.pointer);
  }
  return Control{std::move(w)};
}

Response error(int status, const std::string& what, const std::string& allowed, const std::string& where) {
  json j{{"error", what}, {"allowed", allowed}};
  if (!where.empty()) j["where"] = where;
  Response r;
  r.status = status;
  // the text may quote the client's bytes, valid UTF-8 or not
  r.body = j.dump(-1, ' ', false, json::error_handler_t::replace);
  return r;
}

std::variant<Control, Response> parse_control(const std::string& path, const std::string& content_type, const std::string& body,
                                              const scenarios::ScenarioDef& sc) {
  auto parsed = body_object(content_type, body, path == "/api/reset");
  if (auto* r = std::get_if<Response>(&parsed)) return *r;
  const json& j = std::get<json>(parsed);

  if (path == "/api/speed") {
    for (auto it = j.begin(); it != j.end(); ++it)
      if (it.key() != "speed") return error(400, "unknown key \"" + excerpt(it.key()) + "\"", "only \"speed\"", "/" + excerpt(it.key()));
    if (!j.contains("speed")) return error(400, "missing key \"speed\"", speeds_text(), "/speed");
    const json& v = j["speed"];
    if (!v.is_number() || !std::isfinite(v.get<double>()))
      return error(400, "\"speed\" must be a number, got " + excerpt(v.dump()), speeds_text(), "/speed");
    const double s = v.get<double>();
    if (std::find(allowed_speeds().begin(), allowed_speeds().end(), s) == allowed_speeds().end())
      return error(400, "speed " + excerpt(v.dump()) + " is not offered", speeds_text(), "/speed");
    return Control{SetSpeed{s}};
  }
  if (path == "/api/reset") {
    if (!j.empty()) return error(400, "reset takes no parameters, got key \"" + excerpt(j.begin().key()) + "\"", "{} or an empty body");
    return Control{Reset{}};
  }
  if (path == "/api/action") {
    // the page's actions fire now: a trigger of the timeline has no meaning here
    for (const char* k : {"at", "on", "nth", "delay"})
      if (j.contains(k))
        return error(400, std::string("\"") + k + "\" is a timeline trigger; an action sent by the page fires now",
                     "the action's \"do\" and its parameters, without \"at\", \"on\", \"nth\" or \"delay\"", std::string("/") + k);
    json a = j;
    a["at"] = 0;  // any trigger: Run::inject replaces it by "now"
    try {
      return Control{Inject{scenarios::parse_action(a, sc, "<request>", "")}};
    } catch (const hold::InputError& e) {
      const auto [what, allowed] = split_allowed(e.problem);
      return error(400, what, allowed.empty() ? "see docs/SCENARIOS.md, \"Timeline actions\"" : allowed, e.pointer.empty() ? "/" : e.pointer);
    }
  }
  if (path == "/api/whatif") return parse_whatif(j, sc);
  return error(404, "no control at " + excerpt(path), list_routes());
}

Response handle(const Request& req, TwinPort& twin) {
  // the route: a fixed table; nothing of the path goes anywhere else
  bool path_known = false, method_ok = false;
  std::string methods;
  // /api/whatif/B-K/clip.mp4: B and K decimal numbers of at most 6 digits, nothing else
  int clip_batch = -1, clip_k = -1;
  {
    const std::string pre = "/api/whatif/", post = "/clip.mp4";
    const auto& p = req.path;
    if (p.size() > pre.size() + post.size() && p.compare(0, pre.size(), pre) == 0 && p.compare(p.size() - post.size(), post.size(), post) == 0) {
      const std::string mid = p.substr(pre.size(), p.size() - pre.size() - post.size());
      const auto dash = mid.find('-');
      auto digits = [](const std::string& d) { return !d.empty() && d.size() <= 6 && std::all_of(d.begin(), d.end(), [](char c) { return c >= '0' && c <= '9'; }); };
      if (dash != std::string::npos && digits(mid.substr(0, dash)) && digits(mid.substr(dash + 1))) {
        clip_batch = std::stoi(mid.substr(0, dash));
        clip_k = std::stoi(mid.substr(dash + 1));
      }
    }
  }
  const std::string route_path = clip_batch >= 0 ? "/api/whatif/B-K/clip.mp4" : req.path;
  for (const auto& r : routes())
    if (route_path == r.path) {
      path_known = true;
      methods += (methods.empty() ? "" : ", ") + std::string(r.method);
      if (req.method == r.method || (req.method == "HEAD" && std::string(r.method) == "GET")) method_ok = true;
    }
  if (!path_known) return error(404, "nothing at " + excerpt(req.path), list_routes());
  if (!method_ok) {
    auto r = error(405, "method " + excerpt(req.method) + " not allowed on " + req.path, methods);
    r.headers.push_back({"Allow", methods});
    return r;
  }
  if (!req.query.empty())
    return error(400, "unexpected query parameter \"" + excerpt(req.query.begin()->first) + "\"", "no query string on " + req.path);

  if (req.method == "POST") {
    auto c = parse_control(req.path, req.content_type, req.body, twin.scenario());
    if (auto* r = std::get_if<Response>(&c)) return *r;
    Response r;
    r.body = twin.post(std::get<Control>(std::move(c))).dump(-1, ' ', false, json::error_handler_t::replace);
    return r;
  }
  // GET (or HEAD): a GET carries no body
  if (!req.body.empty()) return error(400, "a GET request with a body", "no body");
  for (const auto& f : page_files())
    if (req.path == f.path) {
      Response r;
      r.content_type = f.content_type;
      r.body = f.text;
      return r;
    }
  if (req.path == "/api/whatif") {
    Response r;
    r.body = twin.whatif_json();
    return r;
  }
  if (clip_batch >= 0) {
    const std::string f = twin.whatif_clip(clip_batch, clip_k);
    if (f.empty()) return error(404, "what-if " + std::to_string(clip_batch) + "-" + std::to_string(clip_k) + " has no clip (yet)", "the clip links GET /api/whatif lists");
    Response r;
    r.content_type = "video/mp4";
    r.file = f;
    return r;
  }
  if (req.path == "/api/log.jsonl") {
    const std::string f = twin.log_path();
    if (f.empty()) return error(404, "this twin writes no log file", "GET /api/state");
    Response r;
    r.content_type = "application/x-ndjson";
    r.file = f;
    r.whole_lines = true;
    std::string name = twin.scenario().name.substr(0, 80);  // a header's value: only safe characters
    for (char& c : name)
      if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_' && c != '.') c = '_';
    r.headers.push_back({"Content-Disposition", "attachment; filename=\"" + name + "-log.jsonl\""});
    return r;
  }
  if (req.path == "/api/state") {
    Response r;
    r.body = twin.state_json();
    return r;
  }
  if (req.path == "/api/events") {
    Response r;
    r.content_type = "text/event-stream";
    r.event_stream = req.method == "GET";  // HEAD: the headers only
    return r;
  }
  // /api/camera.jpg
  const auto jpg = twin.camera_jpeg();
  if (!jpg) return error(503, "no camera frame yet (or rendering is off)", "try again shortly");
  Response r;
  r.content_type = "image/jpeg";
  r.body.assign(jpg->begin(), jpg->end());
  return r;
}

}  // namespace cargotwin::serve
