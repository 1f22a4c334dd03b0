// render_bench: how fast the hold is drawn, and what pictures cost a whole run.
//
// 1. rendering alone: frames per second of Renderer::render (OSMesa, llvmpipe) of two consecutive
//    scenes from a real run of the default day drawn in turn (the robot carrying a container, HUD
//    on), at 640x480 and
//    1280x720, per camera, without and with 2x anti-aliasing (what the stills use); a renderer
//    draws again only what changed since its last frame, as in a video ("every frame whole": the
//    overview drawn in full each time); one renderer per core at once, each in its own thread (as
//    --video draws); and the PNG encoding of a 1280x720 still;
// 2. the real-time factor (simulated s / wall s) of the default day with no pictures, with the
//    failure evidence only (what every `run` keeps), with --snapshots, and with --video (30 fps,
//    1280x720: rendered and encoded by ffmpeg while the run goes).
// Each figure is measured REPEATS times; median, min and max are printed.
//
// usage: render_bench [REPEATS] [FRAMES] [RUNS]   (defaults 3, 200 and 1; RUNS 0 skips part 2, the whole runs)
//        render_bench --hashes [EVERY]   the pixels of the default day's video frames (30 fps), every
//        EVERY-th frame (default 1) in each camera at 1280x720 and 640x480 (and 2x MSAA at 1280x720),
//        drawn by one renderer per case in sequence as --video does: one FNV-1a hash per frame on
//        stdout and a hash of them all last. Two builds that print the same lines draw the same pixels.
//        render_bench --hashes EVERY whole: the same with every frame drawn whole (RenderOptions::
//        incremental = false): its lines must be those of drawing only what changed.
#include <algorithm>
#include <atomic>
#include <cstdint>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <optional>
#include <memory>
#include <string>
#include <thread>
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

// CPU time of the whole process (every thread: llvmpipe's rasteriser threads too), s
double cpu_now() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// frames per second of rendering one scene n times; *cpu_ms: CPU time per frame, ms (the figure a
// shared machine disturbs least)
// scenes: two consecutive frames of the run, drawn in turn (a scene repeated is not drawn again:
// the renderer reuses its last picture, which would time nothing but the HUD)
double fps(render::Renderer& r, const sim::SceneView* s, int n, double* cpu_ms) {
  r.render(s[0]);  // warm-up: shaders, label textures
  r.render(s[1]);
  const double c0 = cpu_now();
  const auto t0 = Clock::now();
  for (int i = 0; i < n; ++i) r.render(s[i % 2]);
  const double wall = seconds(Clock::now() - t0);
  *cpu_ms = 1000 * (cpu_now() - c0) / n;
  return n / wall;
}

// frames per second of `workers` renderers drawing at once, each in a thread of its own (as --video
// draws its frames), n frames each of the two scenes in turn; *cpu_ms: CPU time per frame, ms
double fps_parallel(const render::RenderOptions& ro, const sim::SceneView* s, int workers, int n, double* cpu_ms) {
  std::vector<std::unique_ptr<render::Renderer>> rs;
  for (int w = 0; w < workers; ++w) rs.push_back(render::Renderer::create(ro));
  // warm-up in the threads that draw (shaders, label textures), then all start together
  std::atomic<int> ready{0};
  std::atomic<bool> go{false};
  double c0 = 0;
  Clock::time_point t0;
  std::vector<std::thread> ts;
  for (int w = 0; w < workers; ++w)
    ts.emplace_back([&, w] {
      rs[w]->render(s[0]);
      rs[w]->render(s[1]);
      if (++ready == workers) {
        c0 = cpu_now();
        t0 = Clock::now();
        go = true;
      }
      while (!go) std::this_thread::yield();
      for (int i = 0; i < n; ++i) rs[w]->render(s[i % 2]);
    });
  for (auto& t : ts) t.join();
  const double wall = seconds(Clock::now() - t0);
  *cpu_ms = 1000 * (cpu_now() - c0) / (static_cast<double>(n) * workers);
  return n * workers / wall;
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

// FNV-1a, 64 bits
std::uint64_t fnv(const std::uint8_t* p, std::size_t n, std::uint64_t h = 1469598103934665603ull) {
  for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
  return h;
}

int hashes(int every, bool whole) {
  const scenarios::ScenarioDef sc = scenarios::default_scenario();
  std::vector<sim::SceneView> scenes;
  {
    scenarios::RunOptions opt;
    opt.frame_hz = 30;
    int k = 0;
    opt.on_frame = [&](double, const sim::SceneView& s) {
      if (k++ % every == 0) scenes.push_back(s);
    };
    scenarios::run_scenario(sc, opt);
  }
  struct Case {
    int w, h, samples;
    const char* camera;
  };
  const Case cases[] = {{1280, 720, 1, "overview"}, {640, 480, 1, "overview"}, {1280, 720, 1, "top"},
                        {640, 480, 1, "top"},       {1280, 720, 1, "follow"},  {640, 480, 1, "follow"},
                        {1280, 720, 2, "overview"}};
  std::uint64_t all = 1469598103934665603ull;
  for (const Case& c : cases) {
    render::RenderOptions ro;
    ro.width = c.w, ro.height = c.h, ro.samples = c.samples, ro.camera = render::parse_camera(c.camera);
    ro.incremental = !whole;
    auto r = render::Renderer::create(ro);
    if (!r->available()) {
      std::fprintf(stderr, "render_bench: the OSMesa renderer is not available: %s\n", r->why_not().c_str());
      return 1;
    }
    for (std::size_t i = 0; i < scenes.size(); ++i) {
      const render::Image img = r->render(scenes[i]);
      const std::uint64_t h = fnv(img.rgb.data(), img.rgb.size());
      all = fnv(reinterpret_cast<const std::uint8_t*>(&h), sizeof h, all);
      std::printf("%dx%d %s %dx frame %zu t=%.4f %016llx\n", c.w, c.h, c.camera, c.samples, i * every, scenes[i].hud.t,
                  static_cast<unsigned long long>(h));
    }
  }
  std::printf("all %zu scenes x %zu cases: %016llx\n", scenes.size(), std::size(cases), static_cast<unsigned long long>(all));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc > 1 && std::string(argv[1]) == "--hashes")
    return hashes(argc > 2 ? std::max(1, std::atoi(argv[2])) : 1, argc > 3 && std::string(argv[3]) == "whole");
  const int repeats = argc > 1 ? std::atoi(argv[1]) : 3;
  const int frames = argc > 2 ? std::atoi(argv[2]) : 200;
  const bool runs = argc > 3 ? std::atoi(argv[3]) != 0 : true;
  if (repeats < 1 || frames < 1) {
    std::fprintf(stderr, "render_bench: usage: render_bench [REPEATS >= 1] [FRAMES >= 1]\n");
    return 2;
  }
  const scenarios::ScenarioDef sc = scenarios::default_scenario();

  // a scene from a real run: the first frame with a container on the robot's deck
  // and the next frame (0.1 s later: the robot has moved)
  std::optional<sim::SceneView> scene, next;
  {
    scenarios::RunOptions opt;
    std::atomic<bool> stop{false};
    bool found = false;
    opt.frame_hz = 10;
    opt.on_frame = [&](double, const sim::SceneView& s) {
      if (stop) return;
      if (found) {
        next = s;
        stop = true;
        return;
      }
      scene = s;
      found = !s.hud.robot_task.empty() && s.hud.robot_task.find("carry") != std::string::npos;
    };
    opt.interrupt = &stop;
    scenarios::run_scenario(sc, opt);
  }
  if (!scene || !next) {
    std::fprintf(stderr, "render_bench: the default day gave no frame\n");
    return 1;
  }
  const sim::SceneView pair[2] = {*scene, *next};
  std::printf("render_bench: scenes at t=%.2f and %.2f s in turn (%zu bodies, task \"%s\"), %d frames per figure, %d repeats\n", scene->hud.t, next->hud.t,
              scene->bodies.size(), scene->hud.robot_task.c_str(), frames, repeats);

  // 1. rendering alone
  struct Case {
    int w, h, samples;
    std::string camera;
    bool whole = false;  // every frame drawn whole (RenderOptions::incremental = false)
  };
  const std::vector<Case> cases = {{640, 480, 1, "overview"}, {1280, 720, 1, "overview"},
                                   {640, 480, 1, "overview", true}, {1280, 720, 1, "overview", true}, {640, 480, 1, "top"},
                                   {1280, 720, 1, "top"},     {640, 480, 1, "follow"},    {1280, 720, 1, "follow"},
                                   {1280, 720, 2, "overview"}};
  bool gl = true;
  std::printf("rendering alone (HUD on, shadows on), frames/s:\n");
  for (const Case& c : cases) {
    render::RenderOptions ro;
    ro.width = c.w;
    ro.height = c.h;
    ro.camera = render::parse_camera(c.camera);
    ro.samples = c.samples;
    ro.incremental = !c.whole;
    auto r = render::Renderer::create(ro);
    if (!r->available()) {
      std::printf("  the OSMesa renderer is not available: %s\n", r->why_not().c_str());
      gl = false;
      break;
    }
    if (&c == &cases.front()) std::printf("  (%s)\n", r->info().c_str());
    std::vector<double> v, cpu;
    for (int i = 0; i < repeats; ++i) {
      double ms = 0;
      v.push_back(fps(*r, pair, frames, &ms));
      cpu.push_back(ms);
    }
    const std::string name = std::to_string(c.w) + "x" + std::to_string(c.h) + " " + c.camera + (c.samples > 1 ? " 2x MSAA" : "") +
                             (c.whole ? ", every frame whole" : "");
    row(name, v, "frames/s");
    row(name + ", CPU per frame", cpu, "ms");
  }

  // several renderers at once, one per core, as --video draws its frames
  const int cores = static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 4u));
  if (gl && cores > 1) {
    std::printf("rendering with %d renderers at once, each in its own thread (as --video draws), frames/s of them all:\n", cores);
    for (const Case& c : {cases[0], cases[1]}) {
      render::RenderOptions ro;
      ro.width = c.w;
      ro.height = c.h;
      ro.camera = render::parse_camera(c.camera);
      ro.samples = c.samples;
      std::vector<double> v, cpu;
      for (int i = 0; i < repeats; ++i) {
        double ms = 0;
        v.push_back(fps_parallel(ro, pair, cores, frames, &ms));
        cpu.push_back(ms);
      }
      const std::string name = std::to_string(c.w) + "x" + std::to_string(c.h) + " " + c.camera + ", " + std::to_string(cores) + " renderers";
      row(name, v, "frames/s");
      row(name + ", CPU per frame", cpu, "ms");
    }
  }

  // what a still costs besides rendering: the PNG (zlib)
  if (gl) {
    render::RenderOptions ro;
    ro.samples = 2;
    auto r = render::Renderer::create(ro);
    const render::Image img = r->render(*scene);
    std::vector<double> v, cpu;
    std::size_t bytes = 0;
    for (int i = 0; i < repeats; ++i) {
      const int n = std::max(1, frames / 10);
      const double c0 = cpu_now();
      const auto t0 = Clock::now();
      for (int k = 0; k < n; ++k) bytes = render::encode_png(img).size();
      v.push_back(n / seconds(Clock::now() - t0));
      cpu.push_back(1000 * (cpu_now() - c0) / n);
    }
    row("PNG encoding 1280x720 (" + std::to_string(bytes / 1024) + " KB)", v, "images/s");
    row("PNG encoding 1280x720, CPU per image", cpu, "ms");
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
