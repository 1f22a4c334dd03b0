// render_bench: how fast the hold is drawn, and what pictures cost a whole run.
//
// 1. rendering alone: frames per second of Renderer::render (OSMesa, llvmpipe) of one scene from
//    a real run of the default day (the robot carrying a container, HUD on), at 640x480 and
//    1280x720, per camera, without and with 2x anti-aliasing (what the stills use);
//    and the PNG encoding of a 1280x720 still;
// 2. the real-time factor (simulated s / wall s) of the default day with no pictures, with the
//    failure evidence only (what every `run` keeps), with --snapshots, and with --video (30 fps,
//    1280x720: rendered and encoded by ffmpeg while the run goes).
// Each figure is measured REPEATS times; median, min and max are printed.
//
// usage: render_bench [REPEATS] [FRAMES] [RUNS]   (defaults 3, 200 and 1; RUNS 0 skips part 2, the whole runs)
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "bench/bench_stats.hpp"
#include "render/image.hpp"
#include "render/renderer.hpp"
#include "render/video.hpp"
#include "scenarios/media.hpp"
#include "scenarios/runner.hpp"
#include "scenarios/scenario.hpp"

using namespace cargotwin;
using namespace cargotwin::bench;

namespace {


void row(const std::string& what, const std::vector<double>& v, const char* unit) {
  const Stats s = stats(v);
  std::printf("  %-46s median %8.1f  min %8.1f  max %8.1f  %s\n", what.c_str(), s.median, s.min, s.max, unit);
  std::fflush(stdout);
}

// frames per second of rendering one scene n times
double fps(render::Renderer& r, const sim::SceneView& s, int n) {
  r.render(s);  // warm-up: shaders, label textures
  const auto t0 = Clock::now();
  for (int i = 0; i < n; ++i) r.render(s);
  return n / seconds(Clock::now() - t0);
}

// the real-time factor of one run of sc, with the pictures media asks for (none when empty)
double rtf(const scenarios::ScenarioDef& sc, const std::optional<scenarios::MediaOptions>& media) {
  scenarios::RunOptions opt;
  std::optional<scenarios::Media> m;
  const auto t0 = Clock::now();
  if (media) {
    m.emplace(*media);
    m->hook(opt);
  }
  const scenarios::RunResult r = scenarios::run_scenario(sc, opt);
  if (m) {
    m->finish(sc, r);
    for (const auto& w : m->warnings()) std::fprintf(stderr, "render_bench: warning: %s\n", w.c_str());
  }
  return r.record.sim_time_s / seconds(Clock::now() - t0);
}

}  // namespace

int main(int argc, char** argv) {
  const int repeats = argc > 1 ? std::atoi(argv[1]) : 3;
  const int frames = argc > 2 ? std::atoi(argv[2]) : 200;
  const bool runs = argc > 3 ? std::atoi(argv[3]) != 0 : true;
  if (repeats < 1 || frames < 1) {
    std::fprintf(stderr, "render_bench: usage: render_bench [REPEATS >= 1] [FRAMES >= 1]\n");
    return 2;
  }
  const scenarios::ScenarioDef sc = scenarios::default_scenario();

  // a scene from a real run: the first frame with a container on the robot's deck
  std::optional<sim::SceneView> scene;
  {
    scenarios::RunOptions opt;
    std::atomic<bool> stop{false};
    opt.frame_hz = 10;
    opt.on_frame = [&](double, const sim::SceneView& s) {
      if (stop) return;
      scene = s;
      stop = !s.hud.robot_task.empty() && s.hud.robot_task.find("carry") != std::string::npos;
    };
    opt.interrupt = &stop;
    scenarios::run_scenario(sc, opt);
  }
  if (!scene) {
    std::fprintf(stderr, "render_bench: the default day gave no frame\n");
    return 1;
  }
  std::printf("render_bench: scene at t=%.2f s (%zu bodies, task \"%s\"), %d frames per figure, %d repeats\n", scene->hud.t,
              scene->bodies.size(), scene->hud.robot_task.c_str(), frames, repeats);

  // 1. rendering alone
  struct Case {
    int w, h, samples;
    std::string camera;
  };
  const std::vector<Case> cases = {{640, 480, 1, "overview"}, {1280, 720, 1, "overview"}, {640, 480, 1, "top"},
                                   {1280, 720, 1, "top"},     {640, 480, 1, "follow"},    {1280, 720, 1, "follow"},
                                   {1280, 720, 2, "overview"}};
  bool gl = true;
  std::printf("rendering alone (HUD on, shadows on), frames/s:\n");
  for (const Case& c : cases) {
    render::RenderOptions ro;
    ro.width = c.w;
    ro.height = c.h;
    ro.camera = c.camera;
    ro.samples = c.samples;
    auto r = render::Renderer::create(ro);
    if (!r->available()) {
      std::printf("  the OSMesa renderer is not available: %s\n", r->why_not().c_str());
      gl = false;
      break;
    }
    if (&c == &cases.front()) std::printf("  (%s)\n", r->info().c_str());
    std::vector<double> v;
    for (int i = 0; i < repeats; ++i) v.push_back(fps(*r, *scene, frames));
    row(std::to_string(c.w) + "x" + std::to_string(c.h) + " " + c.camera + (c.samples > 1 ? " 2x MSAA" : ""), v, "frames/s");
  }

  // what a still costs besides rendering: the PNG (zlib)
  if (gl) {
    render::RenderOptions ro;
    ro.samples = 2;
    auto r = render::Renderer::create(ro);
    const render::Image img = r->render(*scene);
    std::vector<double> v;
    std::size_t bytes = 0;
    for (int i = 0; i < repeats; ++i) {
      const int n = std::max(1, frames / 10);
      const auto t0 = Clock::now();
      for (int k = 0; k < n; ++k) bytes = render::encode_png(img).size();
      v.push_back(n / seconds(Clock::now() - t0));
    }
    row("PNG encoding 1280x720 (" + std::to_string(bytes / 1024) + " KB)", v, "images/s");
  }

  // 2. whole runs of the default day
  if (!runs) return 0;
  const std::string out = (std::filesystem::temp_directory_path() / "cargotwin-render-bench").string();
  std::printf("the default day, real-time factor (simulated s / wall s):\n");
  {
    std::vector<double> v;
    for (int i = 0; i < repeats; ++i) v.push_back(rtf(sc, std::nullopt));
    row("no pictures", v, "x real time");
  }
  scenarios::MediaOptions mo;
  mo.out_dir = out;
  {
    std::vector<double> v;
    for (int i = 0; i < repeats; ++i) v.push_back(rtf(sc, mo));
    row("failure evidence kept (every run)", v, "x real time");
  }
  if (gl) {
    mo.snapshots = true;
    std::vector<double> v;
    for (int i = 0; i < repeats; ++i) v.push_back(rtf(sc, mo));
    row("--snapshots", v, "x real time");
    mo.snapshots = false;
  }
  if (gl && render::VideoWriter::ffmpeg_available()) {
    mo.video = true;
    std::vector<double> v;
    for (int i = 0; i < repeats; ++i) v.push_back(rtf(sc, mo));
    row("--video (30 fps, 1280x720)", v, "x real time");
    mo.width = 640;
    mo.height = 480;
    v.clear();
    for (int i = 0; i < repeats; ++i) v.push_back(rtf(sc, mo));
    row("--video --size 640x480", v, "x real time");
  } else {
    std::printf("  --video: skipped (%s)\n", gl ? "ffmpeg not found" : "no renderer");
  }
  std::error_code ec;
  std::filesystem::remove_all(out, ec);
  return 0;
}
