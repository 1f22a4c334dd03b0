#include "scenarios/media.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <deque>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <string_view>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <thread>

#include "render/image.hpp"
#include "render/renderer.hpp"
#include "render/video.hpp"
#include "scenarios/fork.hpp"

namespace cargotwin::scenarios {

namespace fs = std::filesystem;

namespace {

constexpr double k_inf = std::numeric_limits<double>::infinity();
// the contact sheet keeps at most this many thumbnails (beyond it every second one is dropped)
constexpr std::size_t k_max_thumbs = 240;
constexpr int k_thumb_w = 320;

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

// "0039.81": simulated time in names, zero-padded so that names sort by time
std::string time_tag(double t) { return fmt("%07.2f", std::max(0.0, t)); }

std::string counter(int n) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%04d", n);
  return buf;
}

// a message as a file name part: "slot_changed-SLOT1-occupied"
std::string name_part(const sim::Message& m) {
  std::string s = m.id;
  const std::string args = payload_inside(m.payload);
  if (!args.empty() && args != m.payload) s += "-" + args;
  std::string out;
  for (char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '.';
    const char r = ok ? c : '-';
    if (r == '-' && (out.empty() || out.back() == '-')) continue;
    out += r;
  }
  while (!out.empty() && out.back() == '-') out.pop_back();
  if (out.size() > 48) out.resize(48);
  return out.empty() ? "message" : out;
}

std::string caption_of(const sim::Message& m) { return m.id + "(" + payload_inside(m.payload) + ")"; }

void check_view_options(int w, int h) {
  if (w < 16 || h < 16 || w > 8192 || h > 8192)
    throw std::invalid_argument("image size " + std::to_string(w) + "x" + std::to_string(h) +
                                " is outside 16x16..8192x8192: give --size WxH within it, e.g. 1280x720");
}

bool write_bytes(const std::string& path, const std::vector<std::uint8_t>& bytes, std::string* error) {
  try {
    write_file_atomic(path, std::string(bytes.begin(), bytes.end()));
    return true;
  } catch (const std::exception& e) {
    if (error) *error = e.what();
    return false;
  }
}

// the robot's pose at time t (the last sample at or before it), from the record
const TraceSample* sample_at(const std::vector<TraceSample>& s, double t) {
  if (s.empty()) return nullptr;
  auto it = std::upper_bound(s.begin(), s.end(), t + 1e-9, [](double v, const TraceSample& x) { return v < x.t; });
  return it == s.begin() ? &s.front() : &*(it - 1);
}

// a red banner over the top of the scene area saying what failed and when (two lines of it at most)
void failure_banner(render::Image& img, double t_now, double t_fail, const std::string& what) {
  const int sidebar = render::hud_sidebar_width(img.width, img.height);
  const int w = img.width - sidebar;
  const double px = std::max(12.0, img.height / 40.0), small = px * 0.85;
  const double room = w - px * 1.2;
  // words into lines that fit
  std::vector<std::string> lines(1);
  std::istringstream words(what);
  for (std::string word; words >> word;) {
    const std::string longer = lines.back().empty() ? word : lines.back() + " " + word;
    if (lines.back().empty() || render::text_width(longer, render::Font::sans, small) <= room) lines.back() = longer;
    else lines.push_back(word);
  }
  if (lines.size() > 2) {
    lines.resize(2);
    lines[1] += " ...";
  }
  for (auto& l : lines)
    while (l.size() > 3 && render::text_width(l, render::Font::sans, small) > room) l.erase(l.size() - 4, 1);
  const int h = static_cast<int>(px * 1.6 + small * 1.25 * static_cast<double>(lines.size()));
  render::fill_rect(img, 0, 0, w, h, {150, 20, 20}, 0.82f);
  const std::string head = "FAILURE at t=" + fmt("%.2f", t_fail) + " s" +
                           (t_now < t_fail - 0.005 ? "  (this frame: " + fmt("%.2f", t_fail - t_now) + " s before)" : "");
  render::draw_text(img, px * 0.6, px * 1.1, head, render::Font::sans_bold, px, {255, 255, 255});
  for (std::size_t i = 0; i < lines.size(); ++i)
    render::draw_text(img, px * 0.6, px * 1.1 + small * 1.25 * static_cast<double>(i + 1), lines[i], render::Font::sans, small,
                      {255, 235, 235});
}

// PNG files encoded and written by worker threads: zlib costs about three times what rendering a
// still does, and it needs no GL context. Each file is independent, so the bytes do not depend on
// the order the workers take the jobs in. submit() blocks while max_queued jobs wait (memory).
class PngPool {
 public:
  ~PngPool() { wait(); }
  // one image into one or more files (the same picture under several names)
  void submit(std::shared_ptr<const render::Image> img, std::vector<std::string> paths) { push({std::move(img), {}, std::move(paths)}); }
  // the same for an image the caller gives up: once written, spare() hands it out again
  void submit_spare(std::unique_ptr<render::Image> img, std::vector<std::string> paths) { push({{}, std::move(img), std::move(paths)}); }
  // a written image given up by submit_spare, or a new one: frames drawn into storage that is
  // already there (a fresh 1280x720 image cost more in page faults than drawing it did)
  std::unique_ptr<render::Image> spare() {
    std::lock_guard lk(mu_);
    if (spare_.empty()) return std::make_unique<render::Image>();
    auto img = std::move(spare_.back());
    spare_.pop_back();
    return img;
  }
  // waits for every job; returns the errors, and the paths that were not written
  void wait() {
    {
      std::lock_guard lk(mu_);
      closing_ = true;
    }
    ready_.notify_all();
    for (auto& w : workers_) w.join();
    workers_.clear();
    closing_ = false;
  }
  std::vector<std::string> errors;
  std::set<std::string> failed;
  static constexpr std::size_t max_queued = 4;

 private:
  struct Job {
    std::shared_ptr<const render::Image> img;
    std::unique_ptr<render::Image> own;  // or this one, kept for spare() once written
    std::vector<std::string> paths;
  };
  void push(Job j) {
    std::unique_lock lk(mu_);
    if (workers_.empty()) {
      const unsigned n = std::clamp(std::thread::hardware_concurrency(), 1u, 4u);
      for (unsigned i = 0; i < n; ++i) workers_.emplace_back([this] { work(); });
    }
    room_.wait(lk, [&] { return jobs_.size() < max_queued; });
    jobs_.push_back(std::move(j));
    ready_.notify_one();
  }
  void work() {
    for (;;) {
      Job j;
      {
        std::unique_lock lk(mu_);
        ready_.wait(lk, [&] { return !jobs_.empty() || closing_; });
        if (jobs_.empty()) return;
        j = std::move(jobs_.front());
        jobs_.pop_front();
        room_.notify_one();
      }
      const std::vector<std::uint8_t> png = render::encode_png(j.own ? *j.own : *j.img);
      for (const auto& p : j.paths) {
        std::string err;
        if (write_bytes(p, png, &err)) continue;
        std::lock_guard lk(mu_);
        errors.push_back(err);
        failed.insert(p);
      }
      if (j.own) {
        std::lock_guard lk(mu_);
        spare_.push_back(std::move(j.own));
      }
    }
  }
  std::mutex mu_;
  std::condition_variable ready_, room_;
  std::deque<Job> jobs_;
  std::vector<std::unique_ptr<render::Image>> spare_;
  std::vector<std::thread> workers_;
  bool closing_ = false;
};

// The video's frames drawn by worker threads fed with copies of the run's scenes, and handed to
// ffmpeg in their order: the run (physics, controllers) goes on while frames are drawn, the
// workers draw several frames at once (llvmpipe's own threads only share out the rasterising of
// one frame: its vertex work, set-up, read-back, the HUD and the yuv conversion are serial), and
// ffmpeg encodes in its own process. Each worker makes its renderer itself (an OpenGL context is
// current in one thread). A frame's pixels depend on its scene alone (a renderer that reuses its
// last picture gives a fresh renderer's bytes), so which worker draws which frame changes
// nothing. push() blocks while max_in_flight() frames wait or are drawn (memory stays bounded).
class VideoPipeline {
 public:
  ~VideoPipeline() { stop(); }
  // opts: the renderers'; the writer is open and written only by the workers until stop()
  void start(render::RenderOptions opts, render::VideoWriter* writer, unsigned workers) {
    opts_ = std::move(opts);
    writer_ = writer;
    workers_ = std::max(1u, workers);
    for (unsigned i = 0; i < workers_; ++i) threads_.emplace_back([this] { work(); });
  }
  bool running() const { return !threads_.empty(); }
  void push(const sim::SceneView& s) {
    std::unique_lock lk(mu_);
    room_.wait(lk, [&] { return in_flight() < max_in_flight() || failed_; });
    if (failed_) return;  // the video is already given up: the scene is not needed
    jobs_.push_back({next_in_++, s});
    ready_.notify_one();
  }
  // every scene drawn and written (or dropped after a failure); the workers joined; a failed
  // writer aborted (no half file left)
  void stop() {
    if (threads_.empty()) return;
    {
      std::lock_guard lk(mu_);
      closing_ = true;
    }
    ready_.notify_all();
    for (auto& t : threads_) t.join();
    threads_.clear();
    if (failed_) writer_->abort();
  }
  // after stop(): whether the video failed (the writer is then aborted), and what to tell the user
  bool failed() const { return failed_; }
  std::vector<std::string> warnings;

 private:
  struct Job {
    std::int64_t n = 0;  // the frame's place in the video
    sim::SceneView scene;
  };
  std::size_t max_in_flight() const { return 2 * static_cast<std::size_t>(workers_) + 2; }
  std::size_t in_flight() const { return jobs_.size() + drawing_ + done_.size(); }
  void fail_locked(const std::string& why) {
    if (!failed_) warnings.push_back(why);
    failed_ = true;
    jobs_.clear();
    done_.clear();
    room_.notify_all();
    ready_.notify_all();
  }
  void work() {
    std::unique_ptr<render::Renderer> r;
    // the picture and the converted bytes are drawn into storage used again and again: fresh
    // megabytes per frame cost more in page faults than the conversion itself
    render::Image picture;
    std::vector<std::uint8_t> bytes;
    render::Yuv420pSequence yuv;  // this worker's frames, in their order: only what changed is converted
    for (;;) {
      Job j;
      {
        std::unique_lock lk(mu_);
        ready_.wait(lk, [&] { return !jobs_.empty() || closing_ || failed_; });
        if (failed_ || jobs_.empty()) return;
        j = std::move(jobs_.front());
        jobs_.pop_front();
        ++drawing_;
        if (bytes.empty() && !spare_.empty()) {
          bytes = std::move(spare_.back());
          spare_.pop_back();
        }
      }
      std::string why;
      if (!r) {
        r = render::Renderer::create(opts_);
        if (!r->available()) why = "no pictures: the renderer is not available (" + r->why_not() + ")";
      }
      if (why.empty()) {
        r->render(j.scene, picture);
        if (!writer_->convert(picture, bytes, &yuv)) why = "video.mp4 not written: a frame of the wrong size";
      }
      std::unique_lock lk(mu_);
      --drawing_;
      if (!why.empty()) {
        fail_locked(why);
        return;
      }
      if (failed_) return;
      done_.emplace(j.n, std::move(bytes));
      bytes = {};
      // one worker at a time writes the frames that are next in order, the others go on drawing
      if (writing_) continue;
      writing_ = true;
      while (!failed_ && !done_.empty() && done_.begin()->first == next_out_) {
        auto frame = done_.extract(done_.begin());
        lk.unlock();
        const bool ok = writer_->write_converted(frame.mapped());
        lk.lock();
        spare_.push_back(std::move(frame.mapped()));
        ++next_out_;
        if (!ok) fail_locked("video.mp4 not written: " + writer_->error());
        room_.notify_all();
      }
      writing_ = false;
    }
  }
  render::RenderOptions opts_;
  render::VideoWriter* writer_ = nullptr;
  unsigned workers_ = 1;
  std::vector<std::thread> threads_;
  std::mutex mu_;
  std::condition_variable ready_, room_;
  std::deque<Job> jobs_;
  std::map<std::int64_t, std::vector<std::uint8_t>> done_;  // drawn, waiting for their turn
  std::vector<std::vector<std::uint8_t>> spare_;            // written: storage for the next ones
  std::int64_t next_in_ = 0, next_out_ = 0;
  std::size_t drawing_ = 0;
  bool writing_ = false, closing_ = false, failed_ = false;
};

struct Kept {
  double t = 0;          // the tick's time, s
  std::int64_t k = 0;    // its place on the grid of 1/evidence_hz
  sim::SceneView scene;
};

}  // namespace

double first_failure(const RunResult& r, std::string* what) {
  if (r.passed || r.interrupted) return -1;
  const double end = r.record.sim_time_s;
  double best = k_inf;
  std::string why;
  for (const auto& v : r.record.violations)
    if (v.t < best) {
      best = v.t;
      why = "invariant violated: " + v.what;
    }
  for (const auto& e : r.expectations) {
    if (e.passed) continue;
    const double t = e.t_fail >= 0 ? std::min(e.t_fail, end) : end;
    if (t < best) {
      best = t;
      why = "expectation " + std::to_string(e.index) + " failed: " + e.text + " - " + e.detail;
    }
  }
  if (!r.failure.empty() && end < best) {
    best = end;
    why = r.failure;
  }
  if (!std::isfinite(best)) {
    best = end;
    why = "the run failed";
  }
  if (what) *what = why;
  return best;
}

struct Media::Impl {
  MediaOptions o;
  std::vector<std::string> warnings;

  // renderers, made when first needed: stills and evidence (the video's is the video thread's)
  std::unique_ptr<render::Renderer> still_r, evidence_r;
  bool gl_failed = false;

  render::VideoWriter video;
  bool video_on = false;
  VideoPipeline video_thread;  // draws the video's frames (declared after the writer: stopped first)

  // snapshots: written as they come; a thumbnail of each kept for the contact sheet
  int snap_n = 0;
  std::vector<std::string> snap_files;
  std::vector<render::SheetItem> thumbs;
  std::size_t thumb_stride = 1;
  double snap_t = -1;
  std::shared_ptr<const render::Image> snap_img;  // the last tick's picture, and its names
  std::vector<std::string> snap_names;
  render::Image snap_thumb;
  PngPool pngs;

  // evidence: SceneViews of the whole run at a low rate
  std::vector<Kept> kept;
  std::int64_t next_k = 0, stride = 1;  // the next grid point to keep, and the grid's step
  std::optional<sim::SceneView> last_scene;
  // the scenario named in the HUD of the frames kept so far, when a rebase has changed it ("":
  // as kept). Applied when one is drawn: rewriting every kept frame made a forked child copy a
  // page for each of them (~800 copy-on-write faults), to draw 50
  std::string hud_scenario;
  const sim::SceneView& named(const sim::SceneView& s, std::optional<sim::SceneView>& copy) const {
    if (hud_scenario.empty() || s.hud.scenario == hud_scenario) return s;
    copy = s;
    copy->hud.scenario = hud_scenario;
    return *copy;
  }

  double fail_t = -1;
  std::string fail_what;

  explicit Impl(MediaOptions opts) : o(std::move(opts)) {}
  // a run that never reached finish() (it threw) leaves no half video behind
  ~Impl() {
    if (warm_thread.joinable()) warm_thread.join();
    video_thread.stop();
    if (video_on) video.abort();
  }

  std::string path(const std::string& rel) const { return (fs::path(o.out_dir) / rel).string(); }

  render::RenderOptions view_options(int samples) const {
    render::RenderOptions ro;
    ro.width = o.width;
    ro.height = o.height;
    ro.camera = o.camera;
    ro.samples = samples;
    ro.backend = o.backend;
    return ro;
  }

  unsigned video_workers() const {
    if (o.video_workers > 0) return static_cast<unsigned>(o.video_workers);
    return std::clamp(std::thread::hardware_concurrency(), 1u, 4u);
  }

  // a renderer that draws, or null (said once in warnings) when OpenGL is not there
  render::Renderer* renderer(std::unique_ptr<render::Renderer>& slot, int samples) {
    if (gl_failed) return nullptr;
    if (!slot) {
      slot = render::Renderer::create(view_options(samples));
      if (!slot->available()) {
        warnings.push_back("no pictures: the renderer is not available (" + slot->why_not() + ")");
        gl_failed = true;
        return nullptr;
      }
    }
    return slot.get();
  }

  // evidence drawn like the stills shares their renderer
  std::unique_ptr<render::Renderer>& evidence_slot() { return o.evidence_samples == o.still_samples ? still_r : evidence_r; }
  render::Renderer* evidence_renderer() { return renderer(evidence_slot(), o.evidence_samples); }

  // prepare_fork's renderer: made, and one frame drawn (shaders compiled, label textures made),
  // in the process children are forked off, so that a failed child draws its evidence with it as
  // it is. Made by a thread of its own while the run goes on (~0.3 s that the base would spend
  // before its first fork, with the other core idle), handed over to this thread at the first
  // fork (join_warm; an OpenGL context is current in one thread at a time, and the one that made
  // it has ended). fork() copies only the calling thread: a renderer that leaves a thread behind
  // (llvmpipe rasterising in threads of its own) cannot be shared, and is not kept.
  bool warm_for_fork = false;
  bool drawn_before_fork = false;  // before_first_fork() has drawn
  std::thread warm_thread;
  std::unique_ptr<render::Renderer> warm_r;  // the thread's renderer, until joined
  bool set_lp = false, set_cache = false;    // environment variables set for the thread's context
  void start_warm(const sim::SceneView& s) {
    warm_for_fork = false;
    // llvmpipe rasterising in the caller's thread (its pixels do not depend on it), without
    // Mesa's on-disk shader cache (written by a thread of its own; the children compile nothing):
    // read when the process's first context is made, so set only until it is, and never over the
    // user's own setting (then no renderer is made here)
    set_lp = !std::getenv("LP_NUM_THREADS");
    set_cache = !std::getenv("MESA_SHADER_CACHE_DISABLE");
    if (set_lp) setenv("LP_NUM_THREADS", "0", 0);
    if (set_cache) setenv("MESA_SHADER_CACHE_DISABLE", "true", 0);
    const auto is = [](const char* var, std::string_view v) { return std::string_view(std::getenv(var)) == v; };
    if (!is("LP_NUM_THREADS", "0") || !is("MESA_SHADER_CACHE_DISABLE", "true")) return unset_warm_env();
    warm_thread = std::thread([this, scene = s, ro = view_options(o.evidence_samples), vo = evidence_video()] {
      render::VideoWriter::available(vo);  // the encoder's libraries loaded (or ffmpeg looked for)
      try {
        auto r = render::Renderer::create(ro);
        if (!r->available()) return;  // each child then finds out and says so, as a run would
        render::Image scratch;
        r->render(scene, scratch);
        warm_r = std::move(r);
      } catch (const std::exception&) {
        // bad options: each child's evidence says so, as a run's would
      }
    });
  }
  void unset_warm_env() {
    if (set_lp) unsetenv("LP_NUM_THREADS");
    if (set_cache) unsetenv("MESA_SHADER_CACHE_DISABLE");
    set_lp = set_cache = false;
  }
  void join_warm() {
    if (!warm_thread.joinable()) return;
    warm_thread.join();
    unset_warm_env();
    if (warm_r && !evidence_slot()) evidence_slot() = std::move(warm_r);
    warm_r.reset();
    if (threads_in_process() != 1) evidence_slot().reset();
  }

  void frame(double t, const sim::SceneView& s) {
    if (warm_for_fork) start_warm(s);
    if (video_on) {
      if (!video_thread.running()) video_thread.start(view_options(1), &video, video_workers());
      video_thread.push(s);
    }
    // the low-rate grid (the same ticks whatever the video's rate): the evidence, and the last
    // scene (the plan under the trajectory), so that neither depends on --video or --fps
    const double base_dt = 1.0 / o.evidence_hz;
    if (t + 1e-9 < static_cast<double>(next_k) * base_dt) return;
    const std::int64_t k = next_k;
    while (static_cast<double>(next_k) * base_dt <= t + 1e-9) next_k += stride;
    last_scene = s;
    if (!o.evidence) return;
    kept.push_back({t, k, s});
    if (kept.size() >= std::max<std::size_t>(2, o.evidence_max_frames)) {
      // bounded memory: the frames off the coarser grid go, the rate halves
      stride *= 2;
      std::erase_if(kept, [&](const Kept& f) { return f.k % stride != 0; });
      next_k = (next_k + stride - 1) / stride * stride;
    }
  }

  void hold_change(double t, const sim::Message& m, const sim::SceneView& s) {
    auto* r = renderer(still_r, o.still_samples);
    if (!r) return;
    // messages of one tick share the scene: render it once, write it under each message's name
    if (t != snap_t || !snap_img) {
      flush_snapshot();
      auto img = std::make_shared<const render::Image>(r->render(s));
      snap_thumb = render::thumbnail(*img, k_thumb_w, k_thumb_w * img->height / std::max(1, img->width));
      snap_img = std::move(img);
      snap_t = t;
    }
    const std::string rel = "snapshots/" + counter(++snap_n) + "-" + time_tag(t) + "-" + name_part(m) + ".png";
    snap_names.push_back(path(rel));
    snap_files.push_back(rel);
    if ((static_cast<std::size_t>(snap_n) - 1) % thumb_stride != 0) return;
    thumbs.push_back({snap_thumb, t, caption_of(m)});
    if (thumbs.size() >= k_max_thumbs) {
      std::vector<render::SheetItem> half;
      for (std::size_t i = 0; i < thumbs.size(); i += 2) half.push_back(std::move(thumbs[i]));
      thumbs = std::move(half);
      thumb_stride *= 2;
    }
  }

  void flush_snapshot() {
    if (snap_img && !snap_names.empty()) pngs.submit(snap_img, std::move(snap_names));
    snap_names.clear();
  }

  // the snapshots written (the workers done), and what could not be written said
  std::vector<std::string> snapshots_written() {
    flush_snapshot();
    pngs.wait();
    for (const auto& e : pngs.errors) warnings.push_back("snapshot not written: " + e);
    std::vector<std::string> out;
    for (const auto& f : snap_files)
      if (!pngs.failed.count(path(f))) out.push_back(f);
    pngs.errors.clear();
    pngs.failed.clear();
    return out;
  }

  bool png(const render::Image& img, const std::string& rel, std::vector<std::string>& written) {
    std::string err;
    if (!render::write_png(img, path(rel), &err)) {
      warnings.push_back(rel + " not written: " + err);
      return false;
    }
    written.push_back(rel);
    return true;
  }

  void contact(const ScenarioDef& sc, std::vector<std::string>& written) {
    if (thumbs.empty()) return;
    std::string title = sc.name + ": " + std::to_string(snap_n) + " snapshots at the messages that change the hold";
    if (thumb_stride > 1) title += " (one in " + std::to_string(thumb_stride) + " shown)";
    png(render::contact_sheet(thumbs, 4, k_thumb_w, title), "contact-sheet.png", written);
  }

  void trajectory(const RunResult& r, std::vector<std::string>& written) {
    if (!last_scene || gl_failed) return;
    render::RenderOptions po = view_options(o.still_samples);
    po.camera = render::CameraView::top;
    po.hud = false;
    auto pr = render::Renderer::create(po);
    if (!pr->available()) {
      warnings.push_back("trajectory.png not made: the renderer is not available (" + pr->why_not() + ")");
      return;
    }
    std::optional<sim::SceneView> renamed;
    const render::Image plan = pr->render(named(*last_scene, renamed));
    const render::PlanTransform tf = render::plan_transform(*last_scene, po);
    // the path at 10 Hz is smooth enough and keeps the plot light
    const auto& smp = r.record.samples;
    std::vector<render::TrackPoint> path;
    for (const auto& s : smp)
      if (path.empty() || s.t - path.back().t >= 0.1 - 1e-9 || &s == &smp.back()) path.push_back({s.x_m, s.y_m, s.t});
    // events where the robot was when they happened
    std::vector<render::PlotMarker> marks;
    auto mark = [&](double t, const std::string& label, render::Rgb8 c, render::Marker shape) {
      if (const TraceSample* s = sample_at(smp, t)) marks.push_back({s->x_m, s->y_m, label, c, shape});
    };
    for (const auto& m : r.record.log) {
      const std::string args = payload_inside(m.payload);
      const std::string when = fmt("%.0f s", m.t);
      if (m.id == "containertaken") mark(m.t, "", {250, 190, 40}, render::Marker::diamond);
      else if (m.id == "containerreleased") mark(m.t, args + " " + when, {70, 200, 100}, render::Marker::square);
      else if (m.id == "moveProductFailed") mark(m.t, "move failed " + when, {230, 50, 40}, render::Marker::cross);
      else if (m.id == "led_changed" && args == "on") mark(m.t, "LED on " + when, {255, 60, 40}, render::Marker::triangle);
      else if (m.id == "sonar_error") mark(m.t, "sonar error " + when, {255, 140, 30}, render::Marker::triangle);
    }
    for (const auto& v : r.record.violations)
      mark(v.t, "! " + v.what.substr(0, v.what.find(':')) + " " + fmt("%.0f s", v.t), {230, 30, 30}, render::Marker::cross);
    png(render::trajectory_plot(plan, tf, path, marks), "trajectory.png", written);
  }

  // the kept frames per simulated second (the grid thins as the run grows)
  double evidence_rate() const { return o.evidence_hz / static_cast<double>(stride); }
  render::VideoOptions evidence_video() const {
    render::VideoOptions vo;
    vo.fps = std::max(1, static_cast<int>(std::lround(evidence_rate())));
    vo.ffmpeg = o.ffmpeg;
    vo.threads = 1;  // a short clip, often made beside other runs (a sweep's): the same file on any machine
    return vo;
  }

  void evidence(const RunResult& r, std::vector<std::string>& written) {
    if (fail_t < 0 || !o.evidence || kept.empty()) return;
    // the frames of the window before the first failure (at least the one nearest before it)
    const double lo = fail_t - o.evidence_window_s, hi = fail_t + 1e-6;
    std::vector<const Kept*> frames;
    for (const auto& k : kept)
      if (k.t >= lo - 1e-9 && k.t <= hi) frames.push_back(&k);
    if (frames.empty()) {
      const Kept* best = &kept.front();
      for (const auto& k : kept)
        if (k.t <= hi) best = &k;
      frames.push_back(best);
    }
    auto* rr = evidence_renderer();
    if (!rr) return;
    std::error_code ec;
    fs::create_directories(path("evidence"), ec);
    render::VideoWriter clip;
    const render::VideoOptions vo = evidence_video();
    const double rate = evidence_rate();
    bool clip_on = render::VideoWriter::available(vo) && clip.open(path("evidence/evidence.mp4"), o.width, o.height, vo);
    // PNGs (the costly part: zlib) at evidence_png_hz and of the last frame, when the clip has
    // every frame; of every frame when there is no clip
    const double png_dt = clip_on ? 1.0 / o.evidence_png_hz : 0.0;
    double next_png = frames.front()->t;
    std::vector<std::string> files;
    int n = 0;
    std::unique_ptr<render::Image> img;  // drawn into again by the next frame unless it goes to a PNG
    for (const Kept* k : frames) {
      const bool as_png = k == frames.back() || k->t + 1e-9 >= next_png;
      if (!as_png && !clip_on) continue;
      if (!img) img = pngs.spare();
      std::optional<sim::SceneView> renamed;
      rr->render(named(k->scene, renamed), *img);
      failure_banner(*img, k->t, fail_t, fail_what);
      if (clip_on && !clip.write(*img)) {
        warnings.push_back("evidence/evidence.mp4 not written: " + clip.error());
        clip.abort();
        clip_on = false;
      }
      if (!as_png) continue;
      while (next_png <= k->t + 1e-9) next_png += std::max(png_dt, 1e-6);
      const std::string rel = "evidence/" + counter(++n) + "-" + time_tag(k->t) + ".png";
      files.push_back(rel);
      pngs.submit_spare(std::move(img), {path(rel)});
    }
    pngs.wait();
    for (const auto& e : pngs.errors) warnings.push_back("evidence not written: " + e);
    std::erase_if(files, [&](const std::string& f) { return pngs.failed.count(path(f)) > 0; });
    written.insert(written.end(), files.begin(), files.end());
    if (clip_on) {
      if (clip.close()) {
        written.push_back("evidence/evidence.mp4");
        files.push_back("evidence/evidence.mp4");
      } else {
        warnings.push_back("evidence/evidence.mp4 not written: " + clip.error());
      }
    }
    std::string index = "# first failure at t=" + fmt("%.3f", fail_t) + " s: " + fail_what + "\n";
    index += "# frames from t=" + fmt("%.2f", frames.front()->t) + " to " + fmt("%.2f", frames.back()->t) + " s, " +
             fmt("%.3g", rate) + " per simulated second" + (png_dt > 0 ? " (PNGs every " + fmt("%.3g", png_dt) + " s)" : "") +
             "; run ended at t=" + fmt("%.2f", r.record.sim_time_s) + " s\n";
    for (const auto& f : files) index += f + "\n";
    try {
      write_file_atomic(path("evidence/index.txt"), index);
      written.push_back("evidence/index.txt");
    } catch (const std::exception& e) {
      warnings.push_back(std::string("evidence/index.txt not written: ") + e.what());
    }
  }
};

Media::Media(MediaOptions o) {
  check_view_options(o.width, o.height);
  if (o.fps < 1 || o.fps > 240) throw std::invalid_argument("--fps " + std::to_string(o.fps) + " is outside 1..240");
  if (o.still_samples != 1 && o.still_samples != 2 && o.still_samples != 4)
    throw std::invalid_argument("still_samples must be 1, 2 or 4");
  if (o.evidence_samples != 1 && o.evidence_samples != 2 && o.evidence_samples != 4)
    throw std::invalid_argument("evidence_samples must be 1, 2 or 4");
  if (!(o.evidence_hz > 0) || !(o.evidence_window_s > 0) || !(o.evidence_png_hz > 0))
    throw std::invalid_argument("evidence_hz, evidence_png_hz and evidence_window_s must be > 0");
  if (o.video_workers < 0 || o.video_workers > 64)
    throw std::invalid_argument("video_workers = " + std::to_string(o.video_workers) + " is outside 0..64 (0: one per core)");
  if (o.out_dir.empty()) o.out_dir = ".";
  impl_ = std::make_unique<Impl>(std::move(o));
}

Media::~Media() = default;

void Media::rebase(const std::string& out_dir, const std::string& scenario_name) {
  Impl& m = *impl_;
  if (m.o.video || m.o.snapshots) throw std::logic_error("Media::rebase: video and snapshots are written while the run goes");
  m.o.out_dir = out_dir;
  std::error_code ec;
  fs::create_directories(m.o.out_dir, ec);
  fs::remove_all(m.path("evidence"), ec);
  m.hud_scenario = scenario_name;
}

void Media::hook(RunOptions& opt) {
  Impl& m = *impl_;
  std::error_code ec;
  fs::create_directories(m.o.out_dir, ec);
  // outputs of an earlier run in this folder would be taken for this one's
  fs::remove_all(m.path("evidence"), ec);
  if (m.o.snapshots) {
    fs::remove_all(m.path("snapshots"), ec);
    fs::create_directories(m.path("snapshots"), ec);
    fs::remove(m.path("contact-sheet.png"), ec);
    fs::remove(m.path("trajectory.png"), ec);
  }
  if (m.o.video && m.video_workers() > 1 && !std::getenv("LP_NUM_THREADS")) {
    // the workers already keep the cores busy: llvmpipe's own rasteriser threads would only add
    // hand-overs (measured on 601 frames of the default day: 19 % less CPU with none, the same
    // video.mp4 bytes; llvmpipe's pixels do not depend on its thread count). Read by Mesa when
    // the process's first OpenGL context is made: set here, before any renderer of the run, and
    // never over the user's own setting.
    setenv("LP_NUM_THREADS", "0", 0);
  }
  if (m.o.video) {
    render::VideoOptions vo;
    vo.fps = m.o.fps;
    vo.ffmpeg = m.o.ffmpeg;
    m.video_on = m.video.open(m.path("video.mp4"), m.o.width, m.o.height, vo);
    if (!m.video_on) m.warnings.push_back("video.mp4 not written: " + m.video.error());
  }
  // frames: the video's rate, or the evidence's (the plan of the trajectory needs a last scene too)
  const bool frames = m.video_on || m.o.evidence || m.o.snapshots;
  if (frames) {
    opt.frame_hz = m.video_on ? m.o.fps : m.o.evidence_hz;
    auto before = std::move(opt.on_frame);
    opt.on_frame = [this, before](double t, const sim::SceneView& s) {
      if (before) before(t, s);
      impl_->frame(t, s);
    };
  }
  if (m.o.snapshots) {
    auto before = std::move(opt.on_hold_change);
    opt.on_hold_change = [this, before](double t, const sim::Message& msg, const sim::SceneView& s) {
      if (before) before(t, msg, s);
      impl_->hold_change(t, msg, s);
    };
  }
}

void Media::prepare_fork() {
  Impl& m = *impl_;
  if (!m.o.evidence || m.o.backend == render::Backend::null) return;
  m.warm_for_fork = true;  // at the first frame: a scene to draw
}

void Media::before_first_fork() {
  Impl& m = *impl_;
  m.join_warm();
  if (m.drawn_before_fork || m.kept.empty() || m.warm_for_fork) return;  // warm_for_fork: not warmed yet
  m.drawn_before_fork = true;
  if (render::Renderer* r = m.evidence_slot().get(); r && r->available()) {
    render::Image scratch;
    r->render(m.kept.back().scene, scratch);
  }
}

std::vector<std::string> Media::finish(const ScenarioDef& sc, const RunResult& r) {
  Impl& m = *impl_;
  m.join_warm();
  std::vector<std::string> written;
  if (m.video_on) {
    m.video_on = false;
    m.video_thread.stop();
    for (const auto& w : m.video_thread.warnings)
      if (std::find(m.warnings.begin(), m.warnings.end(), w) == m.warnings.end()) m.warnings.push_back(w);
    if (m.video_thread.failed()) {
      // already aborted by the thread; its reason is in the warnings
    } else if (m.video.close()) {
      written.push_back("video.mp4");
    } else {
      m.warnings.push_back("video.mp4 not written: " + m.video.error());
    }
  }
  if (m.o.snapshots) {
    const auto snaps = m.snapshots_written();
    written.insert(written.end(), snaps.begin(), snaps.end());
    m.contact(sc, written);
    m.trajectory(r, written);
  }
  m.fail_t = first_failure(r, &m.fail_what);
  m.evidence(r, written);
  return written;
}

const std::vector<std::string>& Media::warnings() const { return impl_->warnings; }
double Media::failure_time() const { return impl_->fail_t; }
const std::string& Media::failure_what() const { return impl_->fail_what; }

SnapshotResult snapshot(const ScenarioDef& sc, const SnapshotOptions& so, RunOptions opt) {
  check_view_options(so.width, so.height);
  if (!(so.at_s >= 0)) throw std::invalid_argument("--at must be a time >= 0 s");
  if (so.at_s > sc.duration_s)
    throw std::invalid_argument("--at " + fmt("%g", so.at_s) + " s is after the scenario's end (duration_s = " +
                                fmt("%g", sc.duration_s) + " s): give a time within it");
  if (so.png.empty()) throw std::invalid_argument("no output file: give -o FILE.png");
  // every controller tick hands over its scene; the run stops at the first one at or after at_s
  std::atomic<bool> stop{false};
  std::optional<sim::SceneView> shot;
  double shot_t = 0;
  opt.frame_hz = 1e6;
  opt.on_frame = [&](double t, const sim::SceneView& s) {
    if (stop.load()) return;
    shot = s;
    shot_t = t;
    if (t + 1e-9 >= so.at_s) stop.store(true);
  };
  opt.on_hold_change = nullptr;
  opt.interrupt = &stop;
  opt.progress = false;
  const RunResult r = run_scenario(sc, opt);

  SnapshotResult out;
  if (!shot) {
    out.error = "the run produced no frame (it ended at t=" + fmt("%.2f", r.record.sim_time_s) + " s: " + to_string(r.record.end_reason) + ")";
    return out;
  }
  out.t = shot_t;
  if (shot_t + 1e-9 < so.at_s)
    out.note = "the run ended (" + std::string(to_string(r.record.end_reason)) + ") at t=" + fmt("%.2f", r.record.sim_time_s) + " s, before t=" +
               fmt("%g", so.at_s) + " s: the picture shows its end";
  render::RenderOptions ro;
  ro.width = so.width;
  ro.height = so.height;
  ro.camera = so.camera;
  ro.samples = so.samples;
  ro.backend = so.backend;
  auto rr = render::Renderer::create(ro);
  if (!rr->available()) {
    out.error = "the renderer is not available: " + rr->why_not();
    return out;
  }
  std::error_code ec;
  const fs::path parent = fs::path(so.png).parent_path();
  if (!parent.empty()) fs::create_directories(parent, ec);
  std::string err;
  if (!render::write_png(rr->render(*shot), so.png, &err)) {
    out.error = err;
    return out;
  }
  out.ok = true;
  return out;
}

}  // namespace cargotwin::scenarios
