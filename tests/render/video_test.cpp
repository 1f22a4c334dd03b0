// Tests of render/video.cpp: an mp4 made in-process (libavcodec) and through the ffmpeg program
// (checked with ffprobe when present), odd frame sizes, and clean failures (encoder missing,
// wrong frame size, bad options).
#include <catch2/catch.hpp>

#include "tests/tool_required.hpp"

#include <array>
#include <cstdlib>
#include <vector>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "render/renderer.hpp"
#include "render/video.hpp"
#include "test_scene.hpp"

using namespace cargotwin;
using namespace cargotwin::render;

namespace {

std::string tmp_dir() {
  const std::string d = std::string(CARGOTWIN_BINARY_DIR) + "/render-test-tmp";
  std::filesystem::create_directories(d);
  return d;
}

// stdout of a shell command (for ffprobe)
std::string run(const std::string& cmd) {
  std::string out;
  if (FILE* p = popen(cmd.c_str(), "r")) {
    std::array<char, 256> buf{};
    while (fgets(buf.data(), buf.size(), p)) out += buf.data();
    pclose(p);
  }
  while (!out.empty() && (out.back() == '\n' || out.back() == '\r')) out.pop_back();
  return out;
}

// the encoders a test runs with: each that is there, and under CI each must be
std::vector<VideoEncoder> encoders() {
  std::vector<VideoEncoder> out;
  std::string why;
  if (VideoWriter::library_available(&why)) out.push_back(VideoEncoder::library);
  else cargotwin::testing::tool_missing("the in-process video encoder is not available: " + why);
  if (VideoWriter::ffmpeg_available()) out.push_back(VideoEncoder::program);
  else cargotwin::testing::tool_missing("ffmpeg not found (apt-get install ffmpeg)");
  return out;
}
const char* name(VideoEncoder e) { return e == VideoEncoder::library ? "library" : "program"; }

Image frame(int w, int h, int i) {
  Image img(w, h, {20, 20, 30});
  fill_rect(img, (i * 7) % (w - 20), h / 3, 20, 20, {240, 180, 40});
  return img;
}

}  // namespace

TEST_CASE("the video writer makes a playable H.264 mp4", "[video]") {
  for (const VideoEncoder enc : encoders()) {
    INFO("encoder: " << name(enc));
    const std::string path = tmp_dir() + "/clip-" + name(enc) + ".mp4";
    std::filesystem::remove(path);
    // frames from the renderer when it works, else drawn by hand
    RenderOptions o;
    o.width = 320;
    o.height = 240;
    auto r = Renderer::create(o);
    VideoWriter v;
    REQUIRE(v.open(path, 320, 240, {.fps = 10, .encoder = enc}));
    CHECK(v.is_open());
    CHECK(v.encoder() == enc);
    for (int i = 0; i < 12; ++i) {
      test::SceneParams p;
      p.robot_col = 0.1 * i;
      p.wheel_angle = 0.3 * i;
      const Image img = r->available() ? r->render(test::tf25_scene(p)) : frame(320, 240, i);
      REQUIRE(v.write(img));
    }
    // nothing at the final path until close succeeds
    CHECK_FALSE(std::filesystem::exists(path));
    REQUIRE(v.close());
    INFO(v.error());
    CHECK(v.frames() == 12);
    REQUIRE(std::filesystem::exists(path));
    CHECK_FALSE(std::filesystem::exists(path + ".log"));
    CHECK_FALSE(std::filesystem::exists(tmp_dir() + "/.clip-" + name(enc) + ".mp4.part.mp4"));
    // an ISO media file: "ftyp" at byte 4
    std::ifstream in(path, std::ios::binary);
    std::vector<char> head(12);
    in.read(head.data(), 12);
    CHECK(std::string(head.data() + 4, 4) == "ftyp");
    if (run("command -v ffprobe").empty()) {
      cargotwin::testing::tool_missing("ffprobe not found: only the file's magic was checked");
      continue;
    }
    const std::string info = run("ffprobe -v error -select_streams v:0 -count_frames -show_entries "
                                 "stream=codec_name,width,height,pix_fmt,nb_read_frames,r_frame_rate -of csv=p=0 '" + path + "'");
    CHECK(info == "h264,320,240,yuv420p,10/1,12");
    // faststart: the index (moov) before the frames (mdat)
    std::ifstream all(path, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(all)), {});
    REQUIRE(bytes.find("moov") != std::string::npos);
    CHECK(bytes.find("moov") < bytes.find("mdat"));
  }
}

TEST_CASE("odd frame sizes are padded to even ones", "[video]") {
  for (const VideoEncoder enc : encoders()) {
    INFO("encoder: " << name(enc));
    const std::string path = tmp_dir() + "/odd-" + name(enc) + ".mp4";
    VideoWriter v;
    REQUIRE(v.open(path, 101, 75, {.encoder = enc}));
    for (int i = 0; i < 3; ++i) REQUIRE(v.write(frame(101, 75, i)));
    // the two-halves form too: converted bytes of the padded size
    std::vector<std::uint8_t> bytes;
    REQUIRE(v.convert(frame(101, 75, 3), bytes));
    REQUIRE(v.write_converted(bytes));
    REQUIRE(v.close());
    CHECK(v.frames() == 4);
    if (!run("command -v ffprobe").empty())
      CHECK(run("ffprobe -v error -count_frames -show_entries stream=width,height,nb_read_frames -of csv=p=0 '" + path + "'") == "102,76,4");
  }
}

TEST_CASE("video failures are reported, not crashed on", "[video]") {
  const std::string path = tmp_dir() + "/never.mp4";
  std::filesystem::remove(path);
  SECTION("ffmpeg missing") {
    VideoWriter v;
    CHECK_FALSE(v.open(path, 64, 64, {.ffmpeg = "/nonexistent/ffmpeg", .encoder = VideoEncoder::program}));
    CHECK_THAT(v.error(), Catch::Contains("cannot start '/nonexistent/ffmpeg'"));
    CHECK_THAT(v.error(), Catch::Contains("apt-get install ffmpeg"));
    CHECK_FALSE(v.is_open());
    CHECK_FALSE(v.write(Image(64, 64)));
    CHECK_FALSE(VideoWriter::ffmpeg_available("/nonexistent/ffmpeg"));
  }
  SECTION("the in-process encoder asked for, ffmpeg or not") {
    std::string why;
    VideoWriter v;
    if (VideoWriter::library_available(&why)) {
      REQUIRE(v.open(path, 64, 64, {.ffmpeg = "/nonexistent/ffmpeg", .encoder = VideoEncoder::library}));
      CHECK(v.encoder() == VideoEncoder::library);
      v.abort();
    } else {
      cargotwin::testing::tool_missing("the in-process video encoder is not available: " + why);
      CHECK_FALSE(v.open(path, 64, 64, {.encoder = VideoEncoder::library}));
      CHECK_THAT(v.error(), Catch::Contains("in-process video encoder is not available"));
    }
  }
  SECTION("a frame of the wrong size") {
    for (const VideoEncoder enc : encoders()) {
      INFO("encoder: " << name(enc));
      VideoWriter v;
      REQUIRE(v.open(path, 64, 64, {.encoder = enc}));
      CHECK_FALSE(v.write(Image(32, 32)));
      CHECK_THAT(v.error(), Catch::Contains("does not match"));
      CHECK_FALSE(v.write_converted(std::vector<std::uint8_t>(10)));
      CHECK_THAT(v.error(), Catch::Contains("does not match"));
      v.abort();
      CHECK_FALSE(v.is_open());
    }
  }
  SECTION("the encoder refusing its options") {
    for (const VideoEncoder enc : encoders()) {
      INFO("encoder: " << name(enc));
      VideoWriter v;
      bool ok = v.open(path, 64, 64, {.preset = "no-such-preset", .encoder = enc});
      if (enc == VideoEncoder::library) {
        // refused at once, with the option named
        CHECK_FALSE(ok);
        CHECK_THAT(v.error(), Catch::Contains("preset 'no-such-preset'"));
      } else {
        REQUIRE(ok);  // the program refuses only once it has started
        for (int i = 0; i < 50 && ok; ++i) ok = v.write(Image(64, 64));  // may see the broken pipe
        if (ok) ok = v.close();
        CHECK_FALSE(ok);
        CHECK_THAT(v.error(), Catch::Contains("ffmpeg"));
      }
      CHECK_FALSE(v.is_open());
      CHECK_FALSE(std::filesystem::exists(tmp_dir() + "/.never.mp4.part.mp4"));
    }
  }
  SECTION("a bad CARGOTWIN_VIDEO_ENCODER") {
    setenv("CARGOTWIN_VIDEO_ENCODER", "gpu", 1);
    VideoWriter v;
    CHECK_FALSE(v.open(path, 64, 64));
    CHECK_THAT(v.error(), Catch::Contains("CARGOTWIN_VIDEO_ENCODER = 'gpu': allowed are library, program and automatic"));
    unsetenv("CARGOTWIN_VIDEO_ENCODER");
  }
  CHECK_FALSE(std::filesystem::exists(path));
  CHECK_FALSE(std::filesystem::exists(path + ".log"));
  CHECK(VideoWriter().close() == false);
  CHECK(VideoWriter::ffmpeg_available("/nonexistent/ffmpeg") == false);
  CHECK(VideoWriter().error().empty());
  CHECK(VideoWriter().frames() == 0);
  VideoWriter bad;
  CHECK_FALSE(bad.open(path, 0, 10));
  CHECK_THAT(bad.error(), Catch::Contains("must be positive"));
  CHECK_FALSE(bad.open(path, 10, 10, {.fps = 0}));
  CHECK_THAT(bad.error(), Catch::Contains("fps"));
  CHECK_FALSE(bad.open(path, 10, 10, {.threads = -1}));
  CHECK_THAT(bad.error(), Catch::Contains("threads = -1 must be >= 0"));
}

TEST_CASE("a video with a fixed number of x264 threads is the same file each time", "[video]") {
  for (const VideoEncoder enc : encoders()) {
  INFO("encoder: " << name(enc));
  // moving blocks: frames that differ in places, as a run's do (write() converts only what changed)
  auto make = [enc](const std::string& path) {
    VideoWriter v;
    REQUIRE(v.open(path, 96, 64, {.fps = 5, .threads = 1, .encoder = enc}));
    for (int f = 0; f < 12; ++f) {
      Image img(96, 64);
      for (int y = 0; y < 64; ++y)
        for (int x = 0; x < 96; ++x) {
          std::uint8_t* p = &img.rgb[(static_cast<size_t>(y) * 96 + x) * 3];
          const bool block = x >= 4 * f && x < 4 * f + 20 && y >= 10 && y < 40;
          p[0] = block ? 230 : static_cast<std::uint8_t>(x * 2);
          p[1] = block ? 40 : static_cast<std::uint8_t>(y * 3);
          p[2] = 90;
        }
      REQUIRE(v.write(img));
    }
    REQUIRE(v.close());
  };
  const std::string a = tmp_dir() + "/threads1-a.mp4", b = tmp_dir() + "/threads1-b.mp4";
  make(a);
  make(b);
  auto bytes = [](const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  CHECK(!bytes(a).empty());
  CHECK(bytes(a) == bytes(b));
  }
}

TEST_CASE("frames go to ffmpeg in yuv420p as ffmpeg itself would convert them", "[video]") {
  if (!VideoWriter::ffmpeg_available()) {
    cargotwin::testing::tool_missing("ffmpeg not found: conversion test skipped (apt-get install ffmpeg)");
    return;
  }
  // smooth gradients and flat colour blocks, as rendered frames have
  const int w = 64, h = 48;
  Image img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      img.set(x, y, {static_cast<std::uint8_t>(x * 4), static_cast<std::uint8_t>(y * 5), static_cast<std::uint8_t>(255 - x * 2)});
  fill_rect(img, 8, 8, 16, 12, {240, 180, 40});
  fill_rect(img, 40, 24, 16, 16, {20, 20, 30});
  std::vector<std::uint8_t> ours;
  to_yuv420p(img, ours);
  REQUIRE(ours.size() == static_cast<size_t>(w * h * 3 / 2));
  const std::string in = tmp_dir() + "/conv.rgb", out = tmp_dir() + "/conv.yuv";
  {
    std::ofstream f(in, std::ios::binary);
    f.write(reinterpret_cast<const char*>(img.rgb.data()), static_cast<std::streamsize>(img.rgb.size()));
  }
  run("ffmpeg -hide_banner -loglevel error -y -f rawvideo -pix_fmt rgb24 -s 64x48 -i '" + in +
      "' -pix_fmt yuv420p -f rawvideo '" + out + "'");
  std::ifstream f(out, std::ios::binary);
  const std::vector<std::uint8_t> theirs((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  REQUIRE(theirs.size() == ours.size());
  // luma within 1 step of ffmpeg's everywhere. Chroma: ffmpeg's downsampling filter reaches past
  // the 2x2 block, so at a sharp colour edge it differs from the block mean by up to a dozen
  // steps; on average (and so in colour, away from edges) the two agree within a step.
  int worst_y = 0, worst_c = 0;
  double sum_c = 0;
  const size_t ny = static_cast<size_t>(w * h);
  for (size_t i = 0; i < ours.size(); ++i) {
    const int d = std::abs(int(ours[i]) - int(theirs[i]));
    if (i < ny) {
      worst_y = std::max(worst_y, d);
    } else {
      worst_c = std::max(worst_c, d);
      sum_c += d;
    }
  }
  const double mean_c = sum_c / static_cast<double>(ours.size() - ny);
  INFO("chroma: largest difference " << worst_c << ", mean " << mean_c);
  CHECK(worst_y <= 1);
  CHECK(mean_c <= 1.0);
  CHECK(worst_c <= 16);
}

TEST_CASE("a sequence of frames converts to the bytes of converting each frame alone", "[video]") {
  // frames that differ in small moving places, in whole rows, at the edges, and not at all
  Yuv420pSequence seq;
  std::vector<std::uint8_t> alone;
  for (int i = 0; i < 40; ++i) {
    Image img = frame(64, 48, i);
    if (i % 7 == 3) fill_rect(img, 0, 10 + i % 5, 64, 3, {200, 30, 90});                // whole rows
    if (i % 5 == 1) img.set(63, 47, {static_cast<std::uint8_t>(i * 6), 0, 255});         // the last pixel
    if (i % 4 == 2) img.set(0, 0, {255, static_cast<std::uint8_t>(i * 5), 0});           // the first
    if (i == 20) img = frame(64, 48, 19);                                                // the same again
    to_yuv420p(img, alone);
    INFO("frame " << i);
    CHECK(seq.convert(img) == alone);
  }
}
