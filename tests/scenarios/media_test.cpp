// Tests of scenarios/media.cpp: pictures of real runs. Snapshots are byte-identical across two runs;
// the top camera shows the robot's colour where the robot is and a slot's colour follow its status
// (decoded back from the PNG files written); a failing run leaves evidence from the 10 s before
// its first failure; the video and the snapshot command produce their files.
// The GL checks are skipped (with a warning) where OSMesa cannot start.
#include <catch2/catch.hpp>

#include "tests/tool_required.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>

#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#include <stb/stb_image.h>

#include "render/renderer.hpp"
#include "render/video.hpp"
#include "scenarios/media.hpp"
#include "scenarios/runner.hpp"
#include "scenarios/scenario.hpp"

using namespace cargotwin;
using namespace cargotwin::scenarios;
namespace fs = std::filesystem;

namespace {

// one container loaded into SLOT1 (about 40 s of simulated time)
const char* k_one_load = R"({
  "name": "media-one-load", "duration_s": 90, "layout": "tf25",
  "products": [ { "productId": 17, "name": "p17", "weight": 100 } ],
  "timeline": [
    { "id": "r1", "at": 1.0, "do": "request_load", "pid": 17 },
    { "at": 2.0, "do": "deliver_container", "pid": 17 }
  ],
  "expect": [ { "request": "r1", "outcome": "loaded", "slot": "SLOT1" } ]
})";

ScenarioDef scenario(const std::string& text) { return parse_scenario(nlohmann::json::parse(text), ""); }

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::path(CARGOTWIN_BINARY_DIR) / "media-test" / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

bool gl_or_warn() {
  auto r = render::Renderer::create({});
  if (!r->available()) cargotwin::testing::tool_missing("OSMesa renderer not available: " + r->why_not());
  return r->available();
}

// a PNG decoded back into an Image
render::Image load_png(const fs::path& p) {
  const std::string bytes = slurp(p);
  int w = 0, h = 0, n = 0;
  unsigned char* px = stbi_load_from_memory(reinterpret_cast<const unsigned char*>(bytes.data()), static_cast<int>(bytes.size()),
                                            &w, &h, &n, 3);
  render::Image img;
  if (!px) return img;
  img.width = w;
  img.height = h;
  img.rgb.assign(px, px + static_cast<std::size_t>(w) * h * 3);
  stbi_image_free(px);
  return img;
}

// the median colour of the 5x5 pixels around a point (robust to grid lines and label edges)
render::Rgb8 around(const render::Image& img, render::Point2 p) {
  std::vector<int> r, g, b;
  for (int dy = -2; dy <= 2; ++dy)
    for (int dx = -2; dx <= 2; ++dx) {
      const int x = static_cast<int>(p.x) + dx, y = static_cast<int>(p.y) + dy;
      if (!img.contains(x, y)) continue;
      const auto c = img.pixel(x, y);
      r.push_back(c.r);
      g.push_back(c.g);
      b.push_back(c.b);
    }
  auto med = [](std::vector<int> v) {
    std::sort(v.begin(), v.end());
    return static_cast<std::uint8_t>(v.empty() ? 0 : v[v.size() / 2]);
  };
  return {med(r), med(g), med(b)};
}

std::string str(render::Rgb8 c) {
  std::ostringstream s;
  s << "rgb(" << int(c.r) << "," << int(c.g) << "," << int(c.b) << ")";
  return s.str();
}

// the colours the hold gives (hold/hold_world.cpp), lit: predicates on hue, not exact values
bool deck_blue(render::Rgb8 c) { return c.b > c.r + 60 && c.b > c.g + 60; }        // the robot's deck
bool container_orange(render::Rgb8 c) { return c.r > c.g + 40 && c.g > c.b + 25; }  // a container
bool slot_free(render::Rgb8 c) { return c.g > c.r + 15 && c.g > c.b + 30; }         // green bay
bool slot_reserved(render::Rgb8 c) { return c.r > c.b + 80 && c.g > c.b + 50 && c.r + 10 >= c.g; }
bool slot_occupied(render::Rgb8 c) { return c.b > c.r + 50 && c.b > c.g + 15; }

// the centre of a slot's bed (its largest part) in the scene
std::array<double, 2> slot_centre(const sim::SceneView& s, const std::string& name) {
  const sim::VisualBody* bed = nullptr;
  for (const auto& b : s.bodies)
    if (b.role == sim::BodyRole::slot && b.label == name && (!bed || b.half[0] * b.half[1] > bed->half[0] * bed->half[1])) bed = &b;
  REQUIRE(bed);
  return {bed->pos[0], bed->pos[1]};
}

struct Shot {
  double t = 0;
  std::string caption;
  sim::SceneView scene;
};

// a run with Media; the scenes of the snapshots are kept too (through a hook set before Media's)
struct MediaRun {
  RunResult result;
  std::vector<std::string> written;
  std::vector<Shot> shots;
  std::vector<std::string> warnings;
};
MediaRun run_with_media(const ScenarioDef& sc, MediaOptions mo) {
  MediaRun out;
  RunOptions opt;
  opt.on_hold_change = [&](double t, const sim::Message& m, const sim::SceneView& s) {
    out.shots.push_back({t, m.id + "(" + payload_inside(m.payload) + ")", s});
  };
  Media media(mo);
  media.hook(opt);
  out.result = run_scenario(sc, opt);
  out.written = media.finish(sc, out.result);
  out.warnings = media.warnings();
  return out;
}

bool has(const std::vector<std::string>& v, const std::string& s) { return std::find(v.begin(), v.end(), s) != v.end(); }

}  // namespace

TEST_CASE("the same run twice gives byte-identical snapshots, contact sheet and trajectory", "[media]") {
  if (!gl_or_warn()) return;
  const ScenarioDef sc = scenario(k_one_load);
  MediaOptions mo;
  mo.snapshots = true;
  mo.width = 480;
  mo.height = 270;
  std::map<std::string, std::string> first;
  for (int run = 0; run < 2; ++run) {
    mo.out_dir = fresh_dir("twice-" + std::to_string(run)).string();
    const MediaRun r = run_with_media(sc, mo);
    REQUIRE(r.result.passed);
    CHECK(r.warnings.empty());
    REQUIRE(has(r.written, "contact-sheet.png"));
    REQUIRE(has(r.written, "trajectory.png"));
    // a snapshot per hold-changing message, each named after it
    REQUIRE(r.written.size() == r.shots.size() + 2);
    CHECK(has(r.written, "snapshots/0001-0001.00-slot_changed-SLOT1-reserved.png"));
    std::map<std::string, std::string> files;
    for (const auto& f : r.written) {
      REQUIRE(fs::exists(fs::path(mo.out_dir) / f));
      files[f] = slurp(fs::path(mo.out_dir) / f);
    }
    if (run == 0) {
      first = files;
      continue;
    }
    REQUIRE(files.size() == first.size());
    for (const auto& [name, bytes] : files) {
      INFO(name);
      REQUIRE(first.count(name));
      CHECK(bytes.size() > 1000);
      CHECK(bytes == first.at(name));
    }
  }
}

TEST_CASE("top-camera snapshots show the robot where it is and SLOT1 coloured by its status", "[media]") {
  if (!gl_or_warn()) return;
  const ScenarioDef sc = scenario(k_one_load);
  MediaOptions mo;
  mo.snapshots = true;
  mo.camera = render::CameraView::top;
  mo.width = 800;
  mo.height = 450;
  mo.out_dir = fresh_dir("pixels").string();
  const MediaRun r = run_with_media(sc, mo);
  REQUIRE(r.result.passed);
  REQUIRE(r.shots.size() + 2 == r.written.size());

  render::RenderOptions ro;
  ro.width = mo.width;
  ro.height = mo.height;
  ro.camera = render::CameraView::top;  // the HUD is on, as in the snapshots
  auto picture = [&](const std::string& caption) -> std::pair<const Shot*, render::Image> {
    for (std::size_t i = 0; i < r.shots.size(); ++i)
      if (r.shots[i].caption == caption) return {&r.shots[i], load_png(fs::path(mo.out_dir) / r.written[i])};
    FAIL("no snapshot for " << caption);
    return {nullptr, {}};
  };

  // SLOT1 reserved at t=1: the robot waits at HOME (deck blue there), SLOT1 amber, SLOT2 green
  {
    const auto [shot, img] = picture("slot_changed(SLOT1,reserved)");
    REQUIRE(img.width == mo.width);
    const auto tf = render::plan_transform(shot->scene, ro);
    const auto robot = around(img, tf.to_px(shot->scene.robot_x, shot->scene.robot_y));
    INFO("robot at (" << shot->scene.robot_x << ", " << shot->scene.robot_y << "): " << str(robot));
    CHECK(deck_blue(robot));
    // and not elsewhere: the mirror image of its place (across the hold) is not the deck
    const auto mirror = around(img, tf.to_px(shot->scene.hold_w_m - shot->scene.robot_x, shot->scene.hold_h_m - shot->scene.robot_y));
    INFO("mirror: " << str(mirror));
    CHECK_FALSE(deck_blue(mirror));
    // a bay's corner (beside the centre, where a container and the label would sit)
    const double q = 0.4 * sc.layout.cell_m;
    const auto s1 = slot_centre(shot->scene, "SLOT1"), s2 = slot_centre(shot->scene, "SLOT2");
    const auto c1 = around(img, tf.to_px(s1[0] - q, s1[1] - q)), c2 = around(img, tf.to_px(s2[0] - q, s2[1] - q));
    INFO("SLOT1 " << str(c1) << ", SLOT2 " << str(c2));
    CHECK(slot_reserved(c1));
    CHECK(slot_free(c2));
  }
  // the container taken at the IOPort: the robot there, orange on its deck
  {
    const auto [shot, img] = picture("containertaken(ioport)");
    const auto tf = render::plan_transform(shot->scene, ro);
    const auto robot = around(img, tf.to_px(shot->scene.robot_x, shot->scene.robot_y));
    INFO("robot at (" << shot->scene.robot_x << ", " << shot->scene.robot_y << "): " << str(robot));
    CHECK(container_orange(robot));
  }
  // SLOT1 occupied: blue bay, the container in it, the robot gone from it
  {
    const auto [shot, img] = picture("slot_changed(SLOT1,occupied)");
    const auto tf = render::plan_transform(shot->scene, ro);
    const double q = 0.4 * sc.layout.cell_m;
    const auto s1 = slot_centre(shot->scene, "SLOT1");
    const auto corner = around(img, tf.to_px(s1[0] - q, s1[1] - q));
    INFO("SLOT1 corner " << str(corner));
    CHECK(slot_occupied(corner));
    // the container's top (beside its label, at the centre)
    const auto box = around(img, tf.to_px(s1[0], s1[1] + 0.11));
    INFO("SLOT1 container " << str(box));
    CHECK(container_orange(box));
    const auto robot = around(img, tf.to_px(shot->scene.robot_x, shot->scene.robot_y));
    INFO("robot at (" << shot->scene.robot_x << ", " << shot->scene.robot_y << "): " << str(robot));
    CHECK(deck_blue(robot));
  }
}

TEST_CASE("a failing run leaves the frames of the 10 s before its first failure", "[media]") {
  if (!gl_or_warn()) return;
  // loaded by t=20 s is impossible (it takes about 40 s): the expectation fails at its deadline
  std::string text = k_one_load;
  text.replace(text.find(R"("slot": "SLOT1" })"), 17, R"("slot": "SLOT1", "by_s": 20 })");
  const ScenarioDef sc = scenario(text);
  MediaOptions mo;
  mo.width = 320;
  mo.height = 180;
  mo.out_dir = fresh_dir("evidence").string();
  const MediaRun r = run_with_media(sc, mo);
  REQUIRE_FALSE(r.result.passed);
  REQUIRE(r.result.expectations.size() == 1);
  CHECK(r.result.expectations[0].t_fail == Approx(20));
  std::string what;
  CHECK(first_failure(r.result, &what) == Approx(20));
  CHECK_THAT(what, Catch::Matchers::Contains("by t=20 s"));

  REQUIRE(has(r.written, "evidence/index.txt"));
  const std::string index = slurp(fs::path(mo.out_dir) / "evidence/index.txt");
  CHECK_THAT(index, Catch::Matchers::StartsWith("# first failure at t=20.000 s: expectation 0 failed"));
  // frames from t=10 to t=20 s, in the files listed: the clip at 5 Hz and PNGs at 2 Hz, or
  // PNGs at 5 Hz without ffmpeg
  std::vector<std::string> pngs;
  for (const auto& f : r.written)
    if (f.rfind("evidence/", 0) == 0 && f.size() > 4 && f.substr(f.size() - 4) == ".png") pngs.push_back(f);
  const bool clip = render::VideoWriter::ffmpeg_available();
  CHECK(pngs.size() >= (clip ? 20u : 48u));
  CHECK(pngs.size() <= (clip ? 22u : 52u));
  REQUIRE_FALSE(pngs.empty());
  for (const auto& f : pngs) {
    // evidence/NNNN-TTTT.TT.png
    const double t = std::stod(f.substr(14, 7));
    CHECK(t >= 9.99);
    CHECK(t <= 20.01);
    CHECK(index.find(f + "\n") != std::string::npos);
    CHECK(fs::file_size(fs::path(mo.out_dir) / f) > 1000);
  }
  CHECK(pngs.back().substr(14, 7) == "0020.00");  // the last frame before the failure is always there
  if (clip) CHECK(has(r.written, "evidence/evidence.mp4"));

  // a run that passes into the same folder takes the stale evidence away
  mo.width = 320;
  const MediaRun ok = run_with_media(scenario(k_one_load), mo);
  REQUIRE(ok.result.passed);
  CHECK(ok.written.empty());
  CHECK_FALSE(fs::exists(fs::path(mo.out_dir) / "evidence"));
}

TEST_CASE("the kept frames stay within their bound on a long run, thinned evenly", "[media]") {
  if (!gl_or_warn()) return;
  std::string text = k_one_load;
  text.replace(text.find(R"("slot": "SLOT1" })"), 17, R"("slot": "SLOT1", "by_s": 20 })");
  MediaOptions mo;
  mo.width = 160;
  mo.height = 90;
  mo.evidence_max_frames = 16;  // about 40 s at 5 Hz would be 200: the grid coarsens to 1/3.2 s
  mo.out_dir = fresh_dir("thinned").string();
  const MediaRun r = run_with_media(scenario(text), mo);
  REQUIRE_FALSE(r.result.passed);
  std::vector<double> ts;
  for (const auto& f : r.written)
    if (f.size() > 4 && f.substr(f.size() - 4) == ".png") ts.push_back(std::stod(f.substr(14, 7)));
  // 10 s at one frame per 3.2 s (the grid's points 12.8, 16 and 19.2 s)
  REQUIRE(ts.size() == 3);
  CHECK(ts[0] == Approx(12.8).margin(0.03));
  CHECK(ts[1] == Approx(16.0).margin(0.03));
  CHECK(ts[2] == Approx(19.2).margin(0.03));
  const std::string index = slurp(fs::path(mo.out_dir) / "evidence/index.txt");
  CHECK_THAT(index, Catch::Matchers::Contains("0.312 per simulated second"));
}

TEST_CASE("the first failure is the earliest of violations, failed expectations and the run's end", "[media]") {
  RunResult r;
  r.passed = false;
  r.record.sim_time_s = 100;
  ExpectationResult e;
  e.index = 2;
  e.text = "x";
  e.detail = "y";
  e.t_fail = 50;
  r.expectations.push_back(e);
  std::string what;
  CHECK(first_failure(r, &what) == 50);
  CHECK(what == "expectation 2 failed: x - y");
  r.record.violations.push_back({30, "collision: the robot touched a wall"});
  CHECK(first_failure(r, &what) == 30);
  CHECK(what == "invariant violated: collision: the robot touched a wall");
  // no time to name: the run's end
  r.record.violations.clear();
  r.expectations[0].t_fail = -1;
  CHECK(first_failure(r) == 100);
  // a deadline beyond the end is the end
  r.expectations[0].t_fail = 300;
  CHECK(first_failure(r) == 100);
  r.passed = true;
  CHECK(first_failure(r) == -1);
}

TEST_CASE("the video is an H.264 MP4 with fps frames per simulated second, renamed when complete", "[media]") {
  if (!gl_or_warn()) return;
  if (!render::VideoWriter::ffmpeg_available()) {
    cargotwin::testing::tool_missing("ffmpeg not found: video not tested");
    return;
  }
  const ScenarioDef sc = scenario(k_one_load);
  MediaOptions mo;
  mo.video = true;
  mo.fps = 10;
  mo.width = 320;
  mo.height = 180;
  mo.out_dir = fresh_dir("video").string();
  int frames = 0;
  RunOptions opt;
  opt.on_frame = [&](double, const sim::SceneView&) { ++frames; };
  Media media(mo);
  media.hook(opt);
  CHECK(opt.frame_hz == 10);
  const RunResult r = run_scenario(sc, opt);
  const auto written = media.finish(sc, r);
  REQUIRE(has(written, "video.mp4"));
  CHECK(frames == Approx(r.record.sim_time_s * 10).margin(2));
  const std::string mp4 = slurp(fs::path(mo.out_dir) / "video.mp4");
  REQUIRE(mp4.size() > 1000);
  CHECK(mp4.substr(4, 4) == "ftyp");
  CHECK(mp4.find("avc1") != std::string::npos);
  for (const auto& e : fs::directory_iterator(mo.out_dir)) CHECK(e.path().filename().string().find(".part") == std::string::npos);
}

TEST_CASE("snapshot renders the moment asked for, and refuses times outside the run", "[media]") {
  const ScenarioDef sc = scenario(k_one_load);
  SnapshotOptions so;
  so.width = 320;
  so.height = 180;
  so.camera = render::CameraView::top;
  so.png = (fresh_dir("snapshot") / "at10.png").string();
  so.at_s = 100;
  CHECK_THROWS_AS(snapshot(sc, so), std::invalid_argument);
  so.at_s = 10;
  so.width = 8;  // below 16x16
  CHECK_THROWS_AS(snapshot(sc, so), std::invalid_argument);
  so.width = 320;
  if (!gl_or_warn()) return;
  const SnapshotResult res = snapshot(sc, so);
  INFO(res.error);
  REQUIRE(res.ok);
  CHECK(res.t >= 10);
  CHECK(res.t < 10.03);
  CHECK(res.note.empty());
  const render::Image img = load_png(so.png);
  CHECK(img.width == 320);
  CHECK(img.height == 180);
  // past the run's end (it goes idle at about 40 s): its last moment, said in the note
  so.at_s = 85;
  const SnapshotResult late = snapshot(sc, so);
  REQUIRE(late.ok);
  CHECK(late.t < 85);
  CHECK_THAT(late.note, Catch::Matchers::Contains("before t=85 s"));
}
