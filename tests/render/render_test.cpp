// Tests of render/renderer.cpp: the OSMesa backend against a hand-built scene (pixel checks in
// the top plan, orientation in the overview, determinism), the null backend, option errors, and
// sample pictures of the tf25-like scene written under the build folder.
#include <catch2/catch.hpp>

#include "tests/tool_required.hpp"

#include <chrono>
#include <cmath>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "render/renderer.hpp"
#include "test_scene.hpp"

using namespace cargotwin;
using namespace cargotwin::render;

namespace {

std::unique_ptr<Renderer> make(int w, int h, const std::string& camera, bool hud = false, int samples = 1) {
  RenderOptions o;
  o.samples = samples;
  o.width = w;
  o.height = h;
  o.camera = parse_camera(camera);
  o.hud = hud;
  return Renderer::create(o);
}

// skip the GL checks (with a warning) when OSMesa is not built in or cannot start here
bool gl_or_warn(const Renderer& r) {
  if (!r.available()) cargotwin::testing::tool_missing("OSMesa renderer not available: " + r.why_not());
  return r.available();
}

Rgb8 at(const Image& img, Point2 p) { return img.pixel(static_cast<int>(p.x), static_cast<int>(p.y)); }

bool magenta(Rgb8 c) { return c.r > 110 && c.b > 100 && c.g * 2 < c.r; }
bool orange(Rgb8 c) { return c.r > 120 && c.g > 40 && c.b * 2 < c.g && c.g * 10 < c.r * 8; }

std::vector<std::uint8_t> file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::string sample_dir() {
  const std::string d = std::string(CARGOTWIN_BINARY_DIR) + "/render-samples";
  std::filesystem::create_directories(d);
  return d;
}

const sim::Rgba kMagenta{0.85f, 0.10f, 0.80f, 1};

}  // namespace

TEST_CASE("top camera puts the robot's colour where plan_transform says", "[render]") {
  auto r = make(320, 240, "top");
  if (!gl_or_warn(*r)) return;
  test::SceneParams p;
  p.chassis = kMagenta;
  p.robot_col = 1;
  p.robot_row = 4;
  p.container = test::SceneParams::Container::ioport;
  const sim::SceneView s = test::tf25_scene(p);
  const Image img = r->render(s);
  REQUIRE(img.width == 320);
  REQUIRE(img.height == 240);
  REQUIRE(img.rgb.size() == 320u * 240u * 3u);
  const PlanTransform tf = plan_transform(s, r->options());
  CHECK(magenta(at(img, tf.to_px(s.robot_x, s.robot_y))));
  // and not somewhere else: the mirror image of the robot's place holds floor, not robot
  CHECK_FALSE(magenta(at(img, tf.to_px(s.robot_x, s.hold_h_m - s.robot_y))));
  CHECK_FALSE(magenta(at(img, tf.to_px(s.hold_w_m - s.robot_x, s.robot_y))));
  // the container waits at the IOPort, bottom left in the plan
  const Point2 io = tf.to_px(0.25, 2.75);
  CHECK(io.x < 160);
  CHECK(io.y > 120);
  CHECK(orange(at(img, tf.to_px(0.25, 2.75 + 0.11))));  // beside the label "17"
}

TEST_CASE("a slot box changes colour from free to occupied", "[render]") {
  auto r = make(320, 240, "top");
  if (!gl_or_warn(*r)) return;
  test::SceneParams p;
  p.slot1_color = {0.20f, 0.75f, 0.25f, 1};  // free: green
  const sim::SceneView free_s = test::tf25_scene(p);
  p.slot1_color = {0.90f, 0.25f, 0.15f, 1};  // occupied: red
  const sim::SceneView occ_s = test::tf25_scene(p);
  const Image a = r->render(free_s), b = r->render(occ_s);
  const PlanTransform tf = plan_transform(free_s, r->options());
  // SLOT1 at cell (2, 1); a point on its top face clear of the label text
  const Rgb8 ca = at(a, tf.to_px(1.25, 0.75 + 0.17)), cb = at(b, tf.to_px(1.25, 0.75 + 0.17));
  INFO("free " << int(ca.r) << "," << int(ca.g) << "," << int(ca.b) << "  occupied " << int(cb.r) << "," << int(cb.g)
               << "," << int(cb.b));
  CHECK(ca.g > ca.r + 40);
  CHECK(cb.r > cb.g + 60);
  // SLOT2 did not change
  CHECK(at(a, tf.to_px(1.75, 0.92)) == at(b, tf.to_px(1.75, 0.92)));
}

TEST_CASE("the overview is not mirrored: IOPort bottom left, LED top right", "[render]") {
  auto r = make(640, 360, "overview");
  if (!gl_or_warn(*r)) return;
  test::SceneParams p;
  p.chassis = kMagenta;
  p.robot_col = 5;
  p.robot_row = 0;  // the top-right cell, at the back
  p.container = test::SceneParams::Container::ioport;
  const Image img = r->render(test::tf25_scene(p));
  // centroids of the orange container (IOPort) and the magenta robot
  double ox = 0, oy = 0, on = 0, mx = 0, my = 0, mn = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const Rgb8 c = img.pixel(x, y);
      if (orange(c)) ox += x, oy += y, ++on;
      if (magenta(c)) mx += x, my += y, ++mn;
    }
  REQUIRE(on > 20);
  REQUIRE(mn > 20);
  CHECK(ox / on < img.width * 0.4);
  CHECK(oy / on > img.height * 0.6);
  CHECK(mx / mn > img.width * 0.55);
  CHECK(my / mn < img.height * 0.45);
}

TEST_CASE("the follow camera sees the robot", "[render]") {
  auto r = make(320, 240, "follow");
  if (!gl_or_warn(*r)) return;
  test::SceneParams p;
  p.chassis = kMagenta;
  p.robot_col = 2;
  p.robot_row = 2;
  p.robot_yaw = 0.7;
  p.container = test::SceneParams::Container::none;
  const Image img = r->render(test::tf25_scene(p));
  int n = 0;
  double cx = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      if (magenta(img.pixel(x, y))) ++n, cx += x;
  CHECK(n > 300);
  CHECK(std::abs(cx / std::max(n, 1) - 160) < 50);
}

TEST_CASE("the same scene renders to the same bytes", "[render]") {
  RenderOptions o;
  o.width = 320;
  o.height = 240;
  o.camera = CameraView::overview;
  auto r1 = Renderer::create(o);
  if (!gl_or_warn(*r1)) return;
  const sim::SceneView s = test::tf25_scene();
  const Image a = r1->render(s), b = r1->render(s);
  CHECK(a == b);
  // a fresh context, and other scenes in between, change nothing
  auto r2 = Renderer::create(o);
  r2->render(test::tf25_scene({.robot_col = 3, .robot_row = 4}));
  CHECK(r2->render(s) == a);
  // a repeated scene reuses the last picture (nothing drawn again): still the bytes of a fresh
  // renderer, and a change of one body after repeats is drawn (not the stale picture)
  sim::SceneView moved = s;
  REQUIRE(!moved.bodies.empty());
  moved.bodies.back().pos[0] += 0.25;
  auto r3 = Renderer::create(o);
  const Image m1 = r3->render(moved);
  CHECK(m1 != a);
  CHECK(r2->render(s) == a);
  CHECK(r2->render(moved) == m1);
  CHECK(r2->render(moved) == m1);
  CHECK(r2->render(s) == a);
  CHECK(r2->render(s, CameraView::top) != a);  // another camera is drawn anew
  // the PNG files written twice are byte-identical
  const std::string d = sample_dir();
  REQUIRE(write_png(a, d + "/det-a.png"));
  REQUIRE(write_png(b, d + "/det-b.png"));
  const auto fa = file_bytes(d + "/det-a.png"), fb = file_bytes(d + "/det-b.png");
  CHECK(!fa.empty());
  CHECK(fa == fb);
}

TEST_CASE("drawing only what changed gives the bytes of drawing every frame whole", "[render]") {
  // a robot driving, turning, picking up and putting down, the LED blinking, slots changing
  // colour and a label going: each frame of an incremental renderer against a whole-frame one
  std::vector<sim::SceneView> seq;
  for (int i = 0; i < 24; ++i) {
    test::SceneParams p;
    p.robot_col = 1.0 + 0.13 * i;
    p.robot_row = 2.0 + (i > 12 ? 0.21 * (i - 12) : 0.0);
    p.robot_yaw = i > 8 ? 0.09 * (i - 8) : 0.0;
    p.wheel_angle = 0.3 * i;
    p.led_on = (i / 3) % 2 == 0;
    p.slot1_color = i < 10 ? sim::Rgba{0.27f, 0.50f, 0.22f, 1} : sim::Rgba{0.85f, 0.65f, 0.20f, 1};
    p.slot_labels = i < 18;
    p.container = i < 6 ? test::SceneParams::Container::ioport : i < 16 ? test::SceneParams::Container::robot
                                                                       : test::SceneParams::Container::none;
    seq.push_back(test::tf25_scene(p));
    if (i % 5 == 4) seq.push_back(seq.back());  // a repeat: the last picture reused
  }
  for (const char* cam : {"overview", "top", "follow"})
    for (bool hud : {false, true}) {
      RenderOptions o;
      o.width = 320;
      o.height = 240;
      o.camera = parse_camera(cam);
      o.hud = hud;
      auto inc = Renderer::create(o);
      if (!gl_or_warn(*inc)) return;
      o.incremental = false;
      auto whole = Renderer::create(o);
      int differ = 0;
      for (const auto& s : seq) differ += inc->render(s) == whole->render(s) ? 0 : 1;
      INFO(cam << (hud ? " with HUD" : ""));
      CHECK(differ == 0);
    }
}

TEST_CASE("wheels show their rotation and labels show on top faces", "[render]") {
  auto r = make(320, 240, "follow");
  if (!gl_or_warn(*r)) return;
  test::SceneParams p;
  p.robot_col = 2;
  p.robot_row = 2;
  const Image a = r->render(test::tf25_scene(p));
  p.wheel_angle = 0.4;
  const Image b = r->render(test::tf25_scene(p));
  CHECK_FALSE(a == b);
  // labels: the top plan with and without the slot names differs on the slot boxes only
  auto top = make(320, 240, "top");
  test::SceneParams q;
  q.slot_labels = false;
  const Image plain = top->render(test::tf25_scene(q));
  const Image named = top->render(test::tf25_scene());
  const PlanTransform tf = plan_transform(test::tf25_scene(), top->options());
  int changed = 0;
  const Point2 c = tf.to_px(1.25, 0.75);
  for (int y = -8; y <= 8; ++y)
    for (int x = -14; x <= 14; ++x)
      changed += named.pixel(int(c.x) + x, int(c.y) + y) == plain.pixel(int(c.x) + x, int(c.y) + y) ? 0 : 1;
  CHECK(changed > 20);
  const Point2 f = tf.to_px(3.0, 2.0);  // bare floor
  CHECK(at(named, f) == at(plain, f));
}

TEST_CASE("the HUD sidebar is drawn when asked", "[render]") {
  auto off = make(640, 360, "overview", false);
  if (!gl_or_warn(*off)) return;
  auto on = make(640, 360, "overview", true);
  const sim::SceneView s = test::tf25_scene();
  const Image a = off->render(s), b = on->render(s);
  const int sw = hud_sidebar_width(640, 360);
  // bright text pixels in the sidebar, and the scene re-fitted to the left of it
  int bright = 0;
  for (int y = 0; y < 360; ++y)
    for (int x = 640 - sw; x < 640; ++x) {
      const Rgb8 c = b.pixel(x, y);
      bright += (c.r > 180 && c.g > 180 && c.b > 180) ? 1 : 0;
    }
  CHECK(bright > 60);
  CHECK_FALSE(a == b);
}

TEST_CASE("degenerate scenes render without trouble", "[render]") {
  auto r = make(160, 120, "overview", true);
  if (!gl_or_warn(*r)) return;
  for (const char* cam : {"overview", "top", "follow"}) {
    const Image empty = r->render(sim::SceneView{}, parse_camera(cam));  // no hold, no bodies
    CHECK(empty.width == 160);
    CHECK(empty.rgb.size() == 160u * 120u * 3u);
  }
  // bodies with NaN poses, zero sizes, a zero quaternion and a zero-length beam are skipped
  sim::SceneView s = test::tf25_scene();
  const Image good = r->render(s);
  sim::VisualBody nan_body = s.bodies.back(), flat = s.bodies.back(), unrotated = s.bodies.back();
  nan_body.pos[0] = std::nan("");
  flat.half = {0, 0.1, 0.1};
  unrotated.quat = {0, 0, 0, 0};
  s.bodies.push_back(nan_body);
  s.bodies.push_back(flat);
  s.beams.push_back({});
  CHECK(r->render(s) == good);
  s.bodies.push_back(unrotated);  // drawn unrotated: a zero quaternion means no rotation
  CHECK(r->render(s).width == 160);
}

TEST_CASE("the null renderer gives a blank image and says so", "[render]") {
  RenderOptions o;
  o.width = 64;
  o.height = 48;
  auto r = Renderer::create_null(o);
  CHECK_FALSE(r->available());
  CHECK(r->why_not() == "null backend requested");
  const Image img = r->render(test::tf25_scene());
  CHECK(img.width == 64);
  CHECK(img.height == 48);
  CHECK(img == Image(64, 48));
}

// $CARGOTWIN_OSMESA_LIB set for one scope, the previous value (or its absence) put back after
struct OsmesaLibEnv {
  explicit OsmesaLibEnv(const char* value) {
    if (const char* old = std::getenv(kName)) {
      had_ = true;
      old_ = old;
    }
    setenv(kName, value, 1);
  }
  ~OsmesaLibEnv() {
    if (had_) setenv(kName, old_.c_str(), 1);
    else unsetenv(kName);
  }
  OsmesaLibEnv(const OsmesaLibEnv&) = delete;
  OsmesaLibEnv& operator=(const OsmesaLibEnv&) = delete;
  static constexpr const char* kName = "CARGOTWIN_OSMESA_LIB";
  bool had_ = false;
  std::string old_;
};

// libOSMesa is loaded when the first OSMesa renderer is made: when it cannot be, "auto" falls back
// to the null backend naming the library, and "osmesa" refuses with the same reason. The same
// holds whether or not the real library was loaded by this process before (here it is, if present).
TEST_CASE("a libOSMesa that cannot be loaded gives the null backend, with the library named", "[render]") {
  RenderOptions o;
  o.width = 64;
  o.height = 48;
  auto real = Renderer::create(o);
  if (!real->available() && real->why_not().find("CARGOTWIN_WITH_RENDER=OFF") != std::string::npos) {
    WARN("built without OpenGL: nothing is loaded");
    return;
  }
  const char* missing = "libcargotwin-no-such-osmesa.so.8";
  {
    OsmesaLibEnv env(missing);
    auto r = Renderer::create(o);
    CHECK_FALSE(r->available());
    CHECK_THAT(r->why_not(), Catch::StartsWith("OpenGL: cannot load libcargotwin-no-such-osmesa.so.8: "));
    CHECK_THAT(r->why_not(), Catch::Contains("No such file"));  // dlerror()'s own words
    CHECK(r->render(test::tf25_scene()) == Image(64, 48));
    RenderOptions named = o;
    named.backend = Backend::osmesa;
    CHECK_THROWS_WITH(Renderer::create(named),
                      Catch::StartsWith("the OSMesa renderer cannot start: OpenGL: cannot load libcargotwin-no-such-osmesa.so.8"));
  }
  // with the variable gone, the library of the first renderer is used again
  auto again = Renderer::create(o);
  CHECK(again->available() == real->available());
  CHECK(again->why_not() == real->why_not());
}

TEST_CASE("bad render options are refused with the fix in the message", "[render]") {
  // a camera is named by the user (--camera): the name is checked where it becomes a CameraView
  CHECK_THROWS_WITH(parse_camera("birdseye"), Catch::Contains("use overview, top or follow"));
  CHECK(parse_camera("follow") == CameraView::follow);
  for (CameraView c : {CameraView::overview, CameraView::top, CameraView::follow}) CHECK(camera_from(to_string(c)) == c);
  RenderOptions o;
  o.width = 4;
  CHECK_THROWS_WITH(Renderer::create(o), Catch::Contains("16..8192"));
  o = {};
  o.samples = 3;
  CHECK_THROWS_WITH(Renderer::create(o), Catch::Contains("samples"));
  auto r = Renderer::create_null();
  CHECK_THROWS_WITH(parse_camera("side"), Catch::Contains("unknown camera 'side'"));
  CHECK(r->render(test::tf25_scene(), CameraView::top).width == r->options().width);
}

TEST_CASE("sample pictures of the tf25-like scene", "[render][sample]") {
  auto r = make(1280, 720, "overview", true, 4);
  if (!gl_or_warn(*r)) return;
  const std::string d = sample_dir();
  const sim::SceneView s = test::tf25_scene();  // robot at (0, 0)
  for (const char* cam : {"overview", "top", "follow"}) {
    const Image img = r->render(s, parse_camera(cam));
    std::string err;
    CHECK(write_png(img, d + "/tf25-" + cam + ".png", &err));
    CHECK(err.empty());
  }
  auto bare = make(1280, 720, "overview", false, 4);
  CHECK(write_png(bare->render(s), d + "/tf25-overview-nohud.png"));
  // a trip from HOME to the IOPort and on to SLOT1: a contact sheet and the plan of the path
  const double trip[][3] = {{0, 0, 1.5708}, {0, 1.5, 1.5708}, {0, 3.2, 1.5708}, {0, 4, 1.5708},
                            {0.5, 3.6, -0.6}, {1.2, 2.4, -1.2}, {1.5, 1.6, -1.5708}, {1.5, 1.0, -1.5708}};
  std::vector<SheetItem> items;
  std::vector<TrackPoint> path;
  for (size_t i = 0; i < std::size(trip); ++i) {
    test::SceneParams p;
    p.robot_col = trip[i][0];
    p.robot_row = trip[i][1];
    p.robot_yaw = trip[i][2];
    p.wheel_angle = 0.8 * static_cast<double>(i);
    p.container = i < 4 ? test::SceneParams::Container::ioport : test::SceneParams::Container::robot;
    sim::SceneView f = test::tf25_scene(p);
    f.hud.t = 4.0 * static_cast<double>(i);
    items.push_back({bare->render(f), f.hud.t, i < 4 ? "to the IOPort" : "carrying PID 17 to SLOT1"});
    path.push_back({f.robot_x, f.robot_y, f.hud.t});
  }
  CHECK(write_png(contact_sheet(items, 4, 300, "tf25: HOME -> IOPort -> SLOT1"), d + "/tf25-sheet.png"));
  auto plan = make(1000, 860, "top", false, 4);
  const Image top = plan->render(s);
  const Image plot = trajectory_plot(top, plan_transform(s, plan->options()), path,
                                     {{0.25, 2.75, "pick up PID 17", {250, 140, 40}, Marker::diamond},
                                      {1.25, 1.25, "deliver", {230, 60, 50}, Marker::triangle}});
  CHECK(write_png(plot, d + "/tf25-trajectory.png"));
  INFO("renderer: " << r->info());
  SUCCEED("samples in " << d);
}

TEST_CASE("render speed", "[.bench]") {
  const sim::SceneView s = test::tf25_scene();
  for (auto [w, h] : {std::pair{640, 480}, std::pair{1280, 720}})
    for (int samples : {4, 1})
      for (bool hud : {false, true}) {
        RenderOptions o;
        o.width = w;
        o.height = h;
        o.samples = samples;
        o.hud = hud;
        auto r = Renderer::create(o);
        if (!gl_or_warn(*r)) return;
        r->render(s);  // warm up: shader compilation
        const int n = 200;
        const auto t0 = std::chrono::steady_clock::now();
        const std::clock_t c0 = std::clock();
        for (int i = 0; i < n; ++i) r->render(s);
        const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        const double cpu = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
        // wall-clock rate, and the CPU time per frame summed over llvmpipe's threads
        std::printf("%4dx%-4d msaa %d hud %-3s: %7.1f frames/s  %6.2f ms CPU/frame  (%s)\n", w, h, samples,
                    hud ? "on" : "off", n / dt, 1000 * cpu / n, r->info().c_str());
      }
}

TEST_CASE("preload loads the OpenGL library exactly when a renderer could start", "[render]") {
  CHECK(Renderer::preload(Backend::null));
  RenderOptions o;
  o.width = 64;
  o.height = 48;
  const bool can = Renderer::create(o)->available();
  if (!can) cargotwin::testing::tool_missing("OSMesa renderer not available");
  CHECK(Renderer::preload() == can);
  CHECK(Renderer::preload(Backend::osmesa) == can);
}
