// Tests of render/image.cpp and render/text.cpp: PNG bytes, resampling, 2D drawing, text,
// contact sheets and trajectory plots. No OpenGL needed.
#include <catch2/catch.hpp>

#include "tests/tool_required.hpp"

#include <filesystem>
#include <fstream>
#include <iterator>

#include "render/detail/text_raster.hpp"
#include "render/image.hpp"
#include "render/renderer.hpp"
#include "test_scene.hpp"

using namespace cargotwin;
using namespace cargotwin::render;

namespace {

Image gradient(int w, int h) {
  Image img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      img.set(x, y, {static_cast<std::uint8_t>(x * 255 / std::max(1, w - 1)),
                     static_cast<std::uint8_t>(y * 255 / std::max(1, h - 1)), 77});
  return img;
}

std::string tmp_dir() {
  const std::string d = std::string(CARGOTWIN_BINARY_DIR) + "/render-test-tmp";
  std::filesystem::create_directories(d);
  return d;
}

int count_if_px(const Image& img, bool (*pred)(Rgb8)) {
  int n = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) n += pred(img.pixel(x, y)) ? 1 : 0;
  return n;
}

}  // namespace

TEST_CASE("PNG encoding is deterministic and a real PNG", "[image]") {
  const Image a = gradient(97, 31), b = gradient(97, 31);
  const auto pa = encode_png(a), pb = encode_png(b);
  REQUIRE(pa.size() > 8);
  CHECK(pa == pb);
  const std::uint8_t sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  CHECK(std::equal(sig, sig + 8, pa.begin()));
  // a different pixel, different bytes
  Image c = a;
  c.set(5, 5, {1, 2, 3});
  CHECK(encode_png(c) != pa);
  // files: written through a temporary and renamed, same bytes as encode_png
  const std::string path = tmp_dir() + "/g.png";
  std::string err;
  REQUIRE(write_png(a, path, &err));
  CHECK(err.empty());
  std::ifstream in(path, std::ios::binary);
  const std::vector<std::uint8_t> file{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  CHECK(file == pa);
  CHECK_FALSE(std::filesystem::exists(path + ".tmp"));
  // failures are reported, not thrown
  CHECK_FALSE(write_png(a, "/nonexistent-dir/x.png", &err));
  CHECK_THAT(err, Catch::Contains("cannot write '/nonexistent-dir/x.png'"));
  CHECK_FALSE(write_png(Image(), path, &err));
  CHECK_THAT(err, Catch::Contains("empty"));
}

TEST_CASE("resize averages areas; thumbnail keeps the aspect ratio", "[image]") {
  Image img(2, 2);
  img.set(0, 0, {0, 0, 0});
  img.set(1, 0, {200, 0, 0});
  img.set(0, 1, {0, 100, 0});
  img.set(1, 1, {0, 0, 40});
  const Image one = resize(img, 1, 1);
  CHECK(one.pixel(0, 0) == Rgb8{50, 25, 10});
  // a flat colour stays exactly that colour at any size
  const Image flat(300, 200, {12, 34, 56});
  const Image small = resize(flat, 37, 23);
  for (int y = 0; y < small.height; ++y)
    for (int x = 0; x < small.width; ++x) REQUIRE(small.pixel(x, y) == Rgb8{12, 34, 56});
  const Image th = thumbnail(gradient(1280, 720), 320, 320);
  CHECK(th.width == 320);
  CHECK(th.height == 180);
  CHECK(thumbnail(gradient(100, 50), 400, 400).width == 100);  // never upscales
  const Image cr = crop(gradient(50, 40), 45, 35, 10, 10);
  CHECK(cr.width == 5);
  CHECK(cr.height == 5);
}

TEST_CASE("lines, polylines and markers land where they are drawn", "[image]") {
  Image img(100, 60, {0, 0, 0});
  draw_line(img, 10, 30, 90, 30, {255, 0, 0}, 3);
  CHECK(img.pixel(50, 30) == Rgb8{255, 0, 0});
  CHECK(img.pixel(50, 10) == Rgb8{0, 0, 0});
  // anti-aliased edge: partly covered pixels get a partial colour
  Image aa(40, 40);
  draw_line(aa, 5, 5, 35, 22, {255, 255, 255}, 1.5);
  bool partial = false;
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 40; ++x) partial |= aa.pixel(x, y).r > 20 && aa.pixel(x, y).r < 235;
  CHECK(partial);
  // a polyline with a colour per point
  Image pl(100, 100);
  draw_polyline(pl, {{10, 10}, {90, 10}, {90, 90}}, {}, 3, {{255, 0, 0}, {255, 0, 0}, {0, 0, 255}});
  CHECK(pl.pixel(50, 10).r == 255);
  CHECK(pl.pixel(90, 50).b > 100);
  for (Marker m : {Marker::circle, Marker::square, Marker::diamond, Marker::triangle, Marker::cross}) {
    Image mk(40, 40);
    draw_marker(mk, 20, 20, m, 16, {0, 255, 0});
    INFO("marker " << static_cast<int>(m));
    CHECK(mk.pixel(20, 20) == Rgb8{0, 255, 0});
    CHECK(mk.pixel(2, 2) == Rgb8{0, 0, 0});
  }
  // semi-transparent fill blends
  Image f(10, 10, {100, 100, 100});
  fill_rect(f, 0, 0, 10, 10, {200, 0, 0}, 0.5f);
  CHECK(f.pixel(5, 5).r == 150);
  CHECK(f.pixel(5, 5).g == 50);
}

TEST_CASE("text is drawn with the DejaVu fonts", "[image]") {
  if (!detail::font_available(Font::sans)) {
    cargotwin::testing::tool_missing("DejaVu fonts not found in " + std::string(detail::font_dir()) + " (apt-get install fonts-dejavu-core)");
    return;
  }
  Image img(200, 40);
  const double w = draw_text(img, 5, 28, "SLOT1 17 kg", Font::sans, 20, {255, 255, 255});
  CHECK(w > 80);
  CHECK(w < 190);
  CHECK(w == Approx(text_width("SLOT1 17 kg", Font::sans, 20)));
  CHECK(count_if_px(img, [](Rgb8 c) { return c.r > 200; }) > 60);
  // monospace: every character advances the same
  CHECK(text_width("iiii", Font::mono, 14) == Approx(text_width("WWWW", Font::mono, 14)));
  CHECK(detail::fit_text("a very long message that does not fit", Font::sans, 12, 80).ends_with("..."));
  CHECK(text_width(detail::fit_text("a very long message that does not fit", Font::sans, 12, 80), Font::sans, 12) <= 80);
  const detail::AlphaBitmap bm = detail::rasterize_text("HOME", Font::sans_bold, 48, 4);
  CHECK(bm.w > bm.h);
  CHECK(bm.a.size() == static_cast<size_t>(bm.w) * bm.h);
}

TEST_CASE("a contact sheet lays out thumbnails with time and caption", "[image]") {
  std::vector<SheetItem> items;
  for (int i = 0; i < 6; ++i) items.push_back({Image(640, 360, {static_cast<std::uint8_t>(40 * i), 90, 200}), 1.5 * i, "frame " + std::to_string(i)});
  const Image sheet = contact_sheet(items, 4, 160, "tf25 run");
  // 4 columns, 2 rows of 160 x 90 thumbnails plus captions and a title
  CHECK(sheet.width == 12 + 4 * (160 + 12));
  CHECK(sheet.height == 12 + 36 + 2 * (90 + 40 + 12));
  // the second thumbnail's colour sits in its cell
  const int cx = 12 + (160 + 12) + 80, cy = 12 + 36 + 45;
  CHECK(sheet.pixel(cx, cy) == Rgb8{40, 90, 200});
  CHECK(contact_sheet({}, 4, 160).empty());
  const std::string path = tmp_dir() + "/sheet.png";
  CHECK(write_png(sheet, path));
}

TEST_CASE("a trajectory plot colours the path by time and marks events", "[image]") {
  const sim::SceneView s = test::tf25_scene();
  RenderOptions o;
  o.width = 700;
  o.height = 600;
  o.hud = false;
  const PlanTransform tf = plan_transform(s, o);
  // the hold's corners map inside the image, the origin top left
  const Point2 a = tf.to_px(0, 0), b = tf.to_px(s.hold_w_m, s.hold_h_m);
  CHECK(a.x > 0);
  CHECK(a.y > 0);
  CHECK(b.x < 700);
  CHECK(b.y < 600);
  CHECK(b.x > a.x);
  CHECK(b.y > a.y);
  std::vector<TrackPoint> path;
  for (int i = 0; i <= 50; ++i) path.push_back({0.25 + 3.0 * i / 50, 0.25 + 2.5 * i / 50, 0.2 * i});
  const Image plan(700, 600, {30, 30, 30});
  const Image plot = trajectory_plot(plan, tf, path, {{1.25, 0.75, "SLOT1", {230, 60, 50}, Marker::diamond}});
  // early points dark purple, late ones yellow
  const Point2 p0 = tf.to_px(path[3].x_m, path[3].y_m), p1 = tf.to_px(path[47].x_m, path[47].y_m);
  const Rgb8 c0 = plot.pixel(int(p0.x), int(p0.y)), c1 = plot.pixel(int(p1.x), int(p1.y));
  CHECK(c0.b > c0.g);
  CHECK(c1.r > 180);
  CHECK(c1.g > 180);
  const Point2 m = tf.to_px(1.25, 0.75);
  CHECK(plot.pixel(int(m.x), int(m.y)) == Rgb8{230, 60, 50});
  CHECK(write_png(plot, tmp_dir() + "/trajectory.png"));
}
