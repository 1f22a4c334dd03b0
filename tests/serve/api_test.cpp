// The HTTP interface of `cargotwin serve` without a socket or a browser: routing, the embedded
// files, and the validation of every control (serve/api.cpp), against a fake twin that records
// what reached it.
#include <catch2/catch.hpp>

#include "serve/api.hpp"

using namespace cargotwin;
using nlohmann::json;

namespace {

struct FakeTwin final : serve::TwinPort {
  scenarios::ScenarioDef sc = scenarios::parse_scenario(
      json::parse(R"({"name": "t", "duration_s": 100, "products": [{"productId": 17, "name": "p17", "weight": 170}]})"), "<test>");
  std::vector<serve::Control> posted;
  std::shared_ptr<const std::vector<std::uint8_t>> jpg;
  const scenarios::ScenarioDef& scenario() const override { return sc; }
  json post(serve::Control c) override {
    posted.push_back(std::move(c));
    return {{"accepted", true}};
  }
  std::string state_json() const override { return R"({"t": 1.5})"; }
  std::shared_ptr<const std::vector<std::uint8_t>> camera_jpeg() const override { return jpg; }
  std::string log = "/tmp/some-log.jsonl";
  std::string log_path() const override { return log; }
  mutable std::vector<std::pair<int, int>> clips_asked;
  std::string whatif_clip(int batch, int k) const override {
    clips_asked.push_back({batch, k});
    return batch == 2 && k == 1 ? "/tmp/clip.mp4" : "";
  }
};

serve::Response post(FakeTwin& twin, const std::string& path, const std::string& body, const std::string& type = "application/json") {
  serve::Request r;
  r.method = "POST";
  r.path = path;
  r.content_type = type;
  r.body = body;
  return serve::handle(r, twin);
}

serve::Response get(FakeTwin& twin, const std::string& path) {
  serve::Request r;
  r.method = "GET";
  r.path = path;
  return serve::handle(r, twin);
}

json body(const serve::Response& r) { return json::parse(r.body); }

}  // namespace

TEST_CASE("serve: the page's files are served from the binary, nothing else", "[serve]") {
  FakeTwin twin;
  const auto page = get(twin, "/");
  CHECK(page.status == 200);
  CHECK(page.content_type.rfind("text/html", 0) == 0);
  CHECK(page.body.find("/app.js") != std::string::npos);
  CHECK(get(twin, "/app.js").content_type.rfind("text/javascript", 0) == 0);
  CHECK(get(twin, "/style.css").status == 200);
  // paths that would reach files if anything looked them up
  for (const char* p : {"/index.html", "/../CMakeLists.txt", "/etc/passwd", "//app.js", "/app.js/", "/%2e%2e/x", "/serve/page/app.js"}) {
    INFO(p);
    const auto r = get(twin, p);
    CHECK(r.status == 404);
    CHECK(body(r)["error"].get<std::string>().find("nothing at") == 0);
    CHECK(body(r)["allowed"].get<std::string>().find("GET /api/state") != std::string::npos);
  }
  CHECK(twin.posted.empty());
}

TEST_CASE("serve: methods and query strings", "[serve]") {
  FakeTwin twin;
  serve::Request r;
  r.method = "DELETE";
  r.path = "/api/state";
  auto res = serve::handle(r, twin);
  CHECK(res.status == 405);
  CHECK(body(res)["allowed"] == "GET");
  r.method = "GET";
  r.path = "/api/action";
  res = serve::handle(r, twin);
  CHECK(res.status == 405);
  CHECK(body(res)["allowed"] == "POST");
  r.path = "/api/state";
  r.query.emplace("x", "1");
  res = serve::handle(r, twin);
  CHECK(res.status == 400);
  CHECK(body(res)["error"].get<std::string>().find("query parameter \"x\"") != std::string::npos);
  r.query.clear();
  res = serve::handle(r, twin);
  CHECK(res.status == 200);
  CHECK(res.body == R"({"t": 1.5})");
  r.path = "/api/events";
  CHECK(serve::handle(r, twin).event_stream);
  r.path = "/api/camera.jpg";
  CHECK(serve::handle(r, twin).status == 503);
  twin.jpg = std::make_shared<std::vector<std::uint8_t>>(std::vector<std::uint8_t>{0xff, 0xd8, 0xff});
  res = serve::handle(r, twin);
  CHECK(res.status == 200);
  CHECK(res.content_type == "image/jpeg");
  CHECK(res.body.size() == 3);
}

TEST_CASE("serve: speed takes exactly the offered values", "[serve]") {
  FakeTwin twin;
  for (double s : {0.0, 1.0, 5.0, 20.0}) {
    const auto r = post(twin, "/api/speed", json{{"speed", s}}.dump());
    CHECK(r.status == 200);
  }
  REQUIRE(twin.posted.size() == 4);
  CHECK(std::get<serve::SetSpeed>(twin.posted[3]).speed == 20);
  for (const char* b : {R"({"speed": 2})", R"({"speed": -1})", R"({"speed": "fast"})", R"({"speed": null})", R"({})",
                        R"({"speed": 1, "turbo": true})", R"({"speed": 1e999})"}) {
    INFO(b);
    const auto r = post(twin, "/api/speed", b);
    CHECK(r.status == 400);
    CHECK_FALSE(body(r)["error"].get<std::string>().empty());
    CHECK_FALSE(body(r)["allowed"].get<std::string>().empty());
  }
  CHECK(body(post(twin, "/api/speed", R"({"speed": 2})"))["allowed"] == "0, 1, 5, 20 (0 = paused)");
  CHECK(twin.posted.size() == 4);
}

TEST_CASE("serve: a body that is not a small JSON object is refused before anything else", "[serve]") {
  FakeTwin twin;
  CHECK(post(twin, "/api/action", R"({"do": "request_load", "pid": 17})", "text/plain").status == 415);
  CHECK(post(twin, "/api/action", R"({"do": "request_load", "pid": 17})", "application/json; charset=utf-8").status == 200);
  CHECK(post(twin, "/api/action", "").status == 400);
  CHECK(post(twin, "/api/action", "{\"do\": ").status == 400);
  CHECK(body(post(twin, "/api/action", "{\"do\": "))["error"].get<std::string>().find("not valid JSON") != std::string::npos);
  CHECK(post(twin, "/api/action", "[1, 2]").status == 400);
  CHECK(post(twin, "/api/action", "\"request_load\"").status == 400);
  CHECK(post(twin, "/api/action", std::string(20000, ' ') + "{}").status == 413);
  CHECK(post(twin, "/api/action", R"({"do": "request_load", "pid": 17, "x": [[[[[[[[[[1]]]]]]]]]]})").status == 400);
  CHECK(body(post(twin, "/api/action", "\xff\xfe{}"))["error"].get<std::string>().find("not valid JSON") != std::string::npos);
  CHECK(twin.posted.size() == 1);
}

TEST_CASE("serve: actions are validated by the timeline's own rules", "[serve]") {
  FakeTwin twin;
  struct Case {
    const char* body;
    const char* where;
    const char* says;
  };
  const Case bad[] = {
      {R"({"pid": 17})", "/", "missing required key \"do\""},
      {R"({"do": "teleport"})", "/do", "unknown action \"teleport\""},
      {R"({"do": "request_load"})", "/", "missing required key \"pid\""},
      {R"({"do": "request_load", "pid": "17"})", "/pid", "integer"},
      {R"({"do": "request_load", "pid": 17, "at": 3})", "/at", "timeline trigger"},
      {R"({"do": "request_load", "pid": 17, "on": "movedProduct"})", "/on", "timeline trigger"},
      {R"({"do": "request_load", "pid": 17, "mode": "stuck"})", "/mode", "parameter of do \"sonar_fault\""},
      {R"({"do": "sonar_fault", "mode": "loud", "duration_s": 3})", "/mode", "loud"},
      {R"({"do": "sonar_fault", "mode": "out_of_range"})", "/", "duration_s"},
      {R"({"do": "sonar_fault", "mode": "out_of_range", "duration_s": -1})", "/duration_s", ""},
      {R"({"do": "sonar_fault", "mode": "stuck", "duration_s": 3, "sigma_cm": 2})", "/sigma_cm", "noise"},
      {R"({"do": "block_cell", "cell": [9, 9]})", "/cell", ""},
      {R"({"do": "block_cell", "cell": "1,2"})", "/cell", ""},
      {R"({"do": "wheel_slip", "wheel": "front", "friction": 0.1, "duration_s": 2})", "/wheel", "front"},
      {R"({"do": "wheel_slip", "wheel": "left", "friction": 9, "duration_s": 2})", "/friction", ""},
      {R"({"do": "create_product", "product": {"productId": 0, "name": "x", "weight": 3}})", "/product/productId", ""},
      {R"({"do": "create_product", "product": {"productId": 5, "name": "x", "weight": 0}})", "/product/weight", ""},
      {R"({"do": "create_product", "product": {"productId": 5, "name": "x"}})", "/product", "weight"},
      {R"({"do": "deliver_container", "pid": -3})", "/pid", ""},
  };
  for (const auto& c : bad) {
    INFO(c.body);
    const auto r = post(twin, "/api/action", c.body);
    CHECK(r.status == 400);
    const json j = body(r);
    CHECK(j["where"] == c.where);
    CHECK(j["error"].get<std::string>().find(c.says) != std::string::npos);
    CHECK(j.contains("allowed"));
  }
  CHECK(twin.posted.empty());

  // the good ones reach the twin as the ActionDefs the timeline would have made
  const char* good[] = {
      R"({"do": "create_product", "product": {"productId": 42, "name": "crate", "weight": 120}})",
      R"({"do": "request_load", "pid": 42})",
      R"({"do": "deliver_container"})",
      R"({"do": "sonar_fault", "mode": "out_of_range", "duration_s": 6})",
      R"({"do": "block_cell", "cell": [1, 2], "duration_s": 5})",
      R"({"do": "wheel_slip", "wheel": "both", "friction": 0.05, "duration_s": 4})",
  };
  for (const char* g : good) {
    INFO(g);
    CHECK(post(twin, "/api/action", g).status == 200);
  }
  REQUIRE(twin.posted.size() == 6);
  const auto& p = std::get<serve::Inject>(twin.posted[0]).action;
  CHECK(p.kind == scenarios::ActionKind::create_product);
  CHECK(p.product.pid == 42);
  CHECK(p.product.weight == 120);
  CHECK(std::get<serve::Inject>(twin.posted[1]).action.pid == 42);
  CHECK_FALSE(std::get<serve::Inject>(twin.posted[2]).action.pid.has_value());
  const auto& f = std::get<serve::Inject>(twin.posted[3]).action;
  CHECK(f.kind == scenarios::ActionKind::sonar_fault);
  CHECK(f.mode == scenarios::SonarFault::out_of_range);
  CHECK(f.duration_s == 6);
  CHECK(std::get<serve::Inject>(twin.posted[4]).action.cell.x == 1);
  CHECK(std::get<serve::Inject>(twin.posted[5]).action.friction == Approx(0.05));
}

TEST_CASE("serve: reset takes nothing", "[serve]") {
  FakeTwin twin;
  CHECK(post(twin, "/api/reset", "").status == 200);
  CHECK(post(twin, "/api/reset", "{}").status == 200);
  CHECK(post(twin, "/api/reset", R"({"seed": 3})").status == 400);
  REQUIRE(twin.posted.size() == 2);
  CHECK(std::holds_alternative<serve::Reset>(twin.posted[0]));
}

TEST_CASE("serve: the whole log and the what-ifs' clips are the twin's files, named by it", "[serve]") {
  FakeTwin twin;
  auto r = get(twin, "/api/log.jsonl");
  CHECK(r.status == 200);
  CHECK(r.file == twin.log);
  CHECK(r.whole_lines);
  CHECK(r.content_type == "application/x-ndjson");
  twin.log.clear();
  CHECK(get(twin, "/api/log.jsonl").status == 404);

  r = get(twin, "/api/whatif/2-1/clip.mp4");
  CHECK(r.status == 200);
  CHECK(r.file == "/tmp/clip.mp4");
  CHECK(r.content_type == "video/mp4");
  CHECK(get(twin, "/api/whatif/2-0/clip.mp4").status == 404);  // no clip (yet)
  REQUIRE(twin.clips_asked.size() == 2);
  CHECK(twin.clips_asked[1] == std::pair<int, int>{2, 0});
  // only B-K with digits reaches the twin: nothing of the path is a file name
  twin.clips_asked.clear();
  for (const char* p : {"/api/whatif/../clip.mp4", "/api/whatif/2-/clip.mp4", "/api/whatif/-1/clip.mp4", "/api/whatif/2-1x/clip.mp4",
                        "/api/whatif/1234567-1/clip.mp4", "/api/whatif/2-1/clip.mp4/", "/api/whatif//clip.mp4", "/api/whatif/2--1/clip.mp4"})
    CHECK(get(twin, p).status == 404);
  CHECK(twin.clips_asked.empty());
  r = post(twin, "/api/whatif/2-1/clip.mp4", "{}");
  CHECK(r.status == 405);
}
