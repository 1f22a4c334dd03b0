#include "serve/live_twin.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <numbers>

#include "scenarios/observer.hpp"
#include "hold/hold_world.hpp"
#include "render/image.hpp"
#include "render/renderer.hpp"
#include "sim/term.hpp"
#include "serve/whatif.hpp"

namespace cargotwin::serve {

using nlohmann::json;
using clock_type = std::chrono::steady_clock;

namespace {
constexpr std::size_t kept_updates = 64;      // an event stream further behind gets a new snapshot
constexpr std::size_t kept_messages = 400;    // messages in a snapshot
constexpr double history_s = 60;              // sonar readings in a snapshot, s of simulated time
constexpr double sonar_sample_s = 0.05;       // the chart's resolution, s of simulated time
constexpr double max_step_wall_s = 0.05;      // wall time spent stepping before the twin looks at its inbox again
constexpr std::size_t kept_warnings = 20;

double r3(double v) { return std::round(v * 1000) / 1000; }

json message_json(const sim::Message& m) {
  return {{"t", r3(m.t)}, {"seq", m.seq}, {"type", std::string(sim::to_string(m.type))}, {"id", m.id},
          {"from", m.from}, {"to", m.to}, {"payload", m.payload}, {"qak", m.qak()}};
}
}  // namespace

// camera frames: the renderer lives on the sim thread, where it was made
class FrameMaker {
 public:
  explicit FrameMaker(const LiveOptions& o) {
    render::RenderOptions ro;
    ro.width = o.camera_width;
    ro.height = o.camera_height;
    ro.camera = o.camera;
    ro.backend = o.render_backend;
    ro.shadows = false;  // a live view: frame rate before beauty
    renderer = render::Renderer::create(ro);
  }
  std::unique_ptr<render::Renderer> renderer;
};

LiveTwin::LiveTwin(scenarios::ScenarioDef sc, LiveOptions opt) : sc_(std::move(sc)), opt_(std::move(opt)) {
  // open-ended: the person at the page decides when it is over
  sc_.stop_when_idle = false;
  sc_.duration_s = std::max(sc_.duration_s, 1e6);
  sc_.expect.clear();
  speed_ = opt_.speed;
  whatifs_ = std::make_unique<WhatIfs>("out/whatif/" + sc_.name, opt_.render_backend == render::Backend::null ? "" : opt_.clip_program);
  const std::string dir = opt_.out_dir.empty() ? "out/serve/" + sc_.name : opt_.out_dir;
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  log_path_ = (std::filesystem::path(dir) / "log.jsonl").string();
  log_fd_ = ::open(log_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  const std::string why = log_fd_ < 0 ? std::strerror(errno) : "";
  build_run();
  if (log_fd_ < 0) {
    warnings_.push_back("no log file: cannot write " + log_path_ + ": " + why + " (the bus keeps its last messages only)");
    std::fprintf(stderr, "cargotwin serve: %s\n", warnings_.back().c_str());
  }
  publish(true);
}

LiveTwin::~LiveTwin() {
  stop();
  if (log_fd_ >= 0) ::close(log_fd_);
}

std::string LiveTwin::whatif_json() const { return whatifs_->json(); }
std::string LiveTwin::whatif_clip(int batch, int k) const { return whatifs_->clip(batch, k); }

void LiveTwin::build_run() {
  scenarios::RunOptions ro = opt_.run_options;
  ro.record_samples = false;
  ro.system_path = opt_.system_path;
  if (run_) {
    // a reset: the old run's last messages, then the mark
    const auto& log = run_->bus().log();
    for (; log_published_ < log.size(); ++log_published_)
      if (log_fd_ >= 0) log_pending_ += scenarios::event_line(log[log_published_]);
    if (log_fd_ >= 0) log_pending_ += "{\"reset\":" + std::to_string(generation_ + 1) + "}\n";
  }
  run_ = std::make_unique<scenarios::Run>(sc_, ro);
  log_published_ = 0;
  sonar_new_.clear();
  sonar_history_.clear();
  messages_.clear();
  warnings_.clear();
  warnings_seen_ = 0;
  next_sonar_t_ = 0;
}

void LiveTwin::start() {
  stop_ = false;
  thread_ = std::thread([this] { loop(); });
}

void LiveTwin::stop() {
  stop_ = true;
  out_cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

json LiveTwin::post(Control c) {
  json reply{{"accepted", true}};
  if (const auto* s = std::get_if<SetSpeed>(&c)) reply["speed"] = s->speed;
  if (const auto* a = std::get_if<Inject>(&c)) reply["do"] = scenarios::to_string(a->action.kind);
  if (std::holds_alternative<Reset>(c)) reply["reset"] = true;
  if (const auto* w = std::get_if<WhatIf>(&c)) reply["whatifs"] = w->n;
  std::lock_guard<std::mutex> lk(in_mu_);
  if (inbox_.size() >= 256) return {{"accepted", false}, {"error", "too many controls waiting"}, {"allowed", "at most 256 at once"}};
  inbox_.push_back(std::move(c));
  return reply;
}

std::string LiveTwin::state_json() const {
  std::lock_guard<std::mutex> lk(out_mu_);
  return snapshot_;
}

std::shared_ptr<const std::vector<std::uint8_t>> LiveTwin::camera_jpeg() const {
  std::lock_guard<std::mutex> lk(out_mu_);
  return jpeg_;
}

std::string LiveTwin::renderer_info() const {
  std::lock_guard<std::mutex> lk(out_mu_);
  return renderer_info_;
}

std::optional<LiveTwin::Event> LiveTwin::next_event(std::uint64_t after, std::uint64_t generation, double timeout_s) {
  std::unique_lock<std::mutex> lk(out_mu_);
  auto snapshot_due = [&] {
    return generation != generation_ || after == 0 || updates_.empty() || after + 1 < updates_.front().seq || after > seq_;
  };
  if (snapshot_due()) return Event{seq_, generation_, "snapshot", snapshot_};
  out_cv_.wait_for(lk, std::chrono::duration<double>(timeout_s), [&] { return stop_.load() || seq_ > after || generation != generation_; });
  if (stop_) return std::nullopt;
  if (snapshot_due()) return Event{seq_, generation_, "snapshot", snapshot_};
  for (const auto& u : updates_)
    if (u.seq == after + 1) return u;
  return std::nullopt;
}

void LiveTwin::apply(Control& c) {
  if (const auto* s = std::get_if<SetSpeed>(&c)) {
    speed_ = s->speed;
  } else if (auto* a = std::get_if<Inject>(&c)) {
    if (!run_->done()) run_->inject(std::move(a->action));
  } else if (const auto* w = std::get_if<WhatIf>(&c)) {
    if (const auto why = whatifs_->fork_from(*run_, *w); !why.empty()) warnings_.push_back("what-if not forked: " + why);
  } else {
    build_run();
    {
      std::lock_guard<std::mutex> lk(out_mu_);
      ++generation_;
    }
    publish(true);
  }
}

void LiveTwin::sample_sonar() {
  const double t = run_->time();
  if (t + 1e-9 < next_sonar_t_) return;
  next_sonar_t_ = t + sonar_sample_s;
  const double cm = run_->world().last_sonar_valid() ? r3(run_->world().last_sonar_cm()) : -1;
  sonar_new_.push_back({r3(t), cm});
  sonar_history_.push_back({r3(t), cm});
  while (!sonar_history_.empty() && sonar_history_.front()[0] < t - history_s) sonar_history_.pop_front();
}

json LiveTwin::state(bool full) const {
  const auto& sc = sc_;
  const auto& hw = run_->world();
  const auto& obs = run_->observer();
  json j;
  j["t"] = r3(run_->time());
  j["speed"] = speed_;
  j["lagging"] = lagging_;
  j["ended"] = run_->done();
  // the hold
  // what the twin sees: the physical hold, the replies and the system's slot_changed events
  json slots = json::array();
  for (const auto& s : obs.slots())
    slots.push_back({{"name", s.name}, {"status", to_string(s.status)}, {"pid", s.pid ? json(s.pid) : json(nullptr)},
                     {"weight_kg", s.pid ? json(s.weight_kg) : json(nullptr)}});
  j["slots"] = slots;
  j["load_kg"] = r3(obs.load_kg());
  j["max_load_kg"] = sc.config.max_load_kg;
  j["led"] = run_->led_on() ? "on" : "off";
  j["sonar"] = {{"cm", r3(hw.last_sonar_cm())}, {"valid", hw.last_sonar_valid()}, {"dfree_cm", sc.config.dfree_cm}};
  // the robot
  const auto tr = hw.robot().truth();
  const double yaw = std::remainder(tr.yaw_rad, 2 * std::numbers::pi);
  const double cell = sc.layout.cell_m;
  j["robot"] = {{"x_m", r3(tr.x_m)},
                {"y_m", r3(tr.y_m)},
                {"yaw_deg", r3(yaw * 180 / std::numbers::pi)},
                {"cell", {static_cast<int>(std::floor(tr.x_m / cell)), static_cast<int>(std::floor(tr.y_m / cell))}},
                {"speed_mps", r3(tr.speed_mps)},
                {"task", obs.robot_task()}};
  // the containers, from ground truth
  json ks = json::array();
  for (const auto& k : hw.containers()) {
    if (!k.present) continue;
    const auto pl = hw.place(k);
    const auto pose = hw.world().pose(k.body);
    const char* where = pl.where == hold::ContainerPlace::ioport  ? "ioport"
                        : pl.where == hold::ContainerPlace::robot ? "robot"
                        : pl.where == hold::ContainerPlace::in_slot ? "slot"
                        : pl.where == hold::ContainerPlace::floor   ? "floor"
                                                                    : "moving";
    ks.push_back({{"pid", k.pid}, {"mass_kg", k.mass_kg}, {"x_m", r3(pose.pos[0])}, {"y_m", r3(pose.pos[1])}, {"where", where},
                  {"slot", pl.slot_name}});
  }
  j["containers"] = ks;
  // the requests, newest last (the last 20)
  json rq = json::array();
  {
    const auto all = obs.records({});
    for (std::size_t i = all.size() > 20 ? all.size() - 20 : 0; i < all.size(); ++i) {
      const auto& r = all[i];
      rq.push_back({{"seq", r.seq}, {"pid", r.pid}, {"outcome", scenarios::to_string(r.outcome)}, {"reason", r.reason},
                    {"slot", r.slot}});
    }
  }
  j["requests"] = rq;
  // the last 20 (the run records each one; the page shows the latest)
  j["violations"] = json::array();
  const auto& vs = run_->record().violations;
  for (std::size_t i = vs.size() > 20 ? vs.size() - 20 : 0; i < vs.size(); ++i) j["violations"].push_back({{"t", vs[i].t}, {"what", vs[i].what}});
  j["violations_total"] = vs.size();
  j["warnings"] = warnings_;
  if (full) {
    json L;
    L["name"] = sc.layout.name;
    L["cols"] = sc.layout.cols;
    L["rows"] = sc.layout.rows;
    L["cell_m"] = sc.layout.cell_m;
    L["map"] = sc.layout.map;
    L["home"] = {sc.layout.home.x, sc.layout.home.y};
    L["ioport"] = {{"cell", {sc.layout.ioport_cell.x, sc.layout.ioport_cell.y}}, {"pickup", {sc.layout.ioport_pickup.x, sc.layout.ioport_pickup.y}}};
    L["slots"] = json::array();
    for (const auto& s : sc.layout.slots) {
      json o{{"name", s.name}, {"cell", {s.cell.x, s.cell.y}}, {"permanently_full", s.permanently_full}};
      if (s.pose) o["pose"] = {s.pose->x, s.pose->y};
      L["slots"].push_back(o);
    }
    j["layout"] = L;
    j["scenario"] = sc.name;
    j["speeds"] = allowed_speeds();
    j["messages"] = json(messages_);
    json hist = json::array();
    for (const auto& s : sonar_history_) hist.push_back(s);
    j["sonar_samples"] = hist;
  }
  return j;
}

void LiveTwin::publish(bool full) {
  // the new messages and warnings since the last publish
  json fresh = json::array();
  const auto& log = run_->bus().log();
  for (; log_published_ < log.size(); ++log_published_) {
    if (log_fd_ >= 0) log_pending_ += scenarios::event_line(log[log_published_]);
    // the sonar device's readings (20 a second) are the page's sonar chart, not lines of its message list
    if (log[log_published_].id == "sonardata") continue;
    json m = message_json(log[log_published_]);
    fresh.push_back(m);
    messages_.push_back(std::move(m));
    if (messages_.size() > kept_messages) messages_.pop_front();
  }
  if (opt_.outer_log)
    for (const auto& line : opt_.outer_log())
      if (log_fd_ >= 0) log_pending_ += line + "\n";
  write_log();
  const auto& ws = run_->warnings();
  for (; warnings_seen_ < ws.size(); ++warnings_seen_) warnings_.push_back(ws[warnings_seen_]);
  while (warnings_.size() > kept_warnings) warnings_.pop_front();
  json u = state(false);
  u["messages"] = fresh;
  json sn = json::array();
  for (const auto& s : sonar_new_) sn.push_back(s);
  u["sonar_samples"] = sn;
  sonar_new_.clear();
  std::string snap = state(true).dump(-1, ' ', false, json::error_handler_t::replace);
  {
    std::lock_guard<std::mutex> lk(out_mu_);
    snapshot_ = std::move(snap);
    if (!full) {
      ++seq_;
      updates_.push_back({seq_, generation_, "update", u.dump(-1, ' ', false, json::error_handler_t::replace)});
      if (updates_.size() > kept_updates) updates_.pop_front();
    } else {
      // a new start: the streams begin over from the snapshot
      ++seq_;
      updates_.clear();
    }
  }
  out_cv_.notify_all();
}

void LiveTwin::write_log() {
  if (log_fd_ >= 0) {
    // whole lines, all of them before the next publish; a file that cannot be written is closed
    std::size_t done = 0;
    while (done < log_pending_.size()) {
      const ssize_t n = ::write(log_fd_, log_pending_.data() + done, log_pending_.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        warnings_.push_back(std::string("the log file: ") + std::strerror(errno) + " (" + log_path_ + "); the bus keeps its last messages only");
        ::close(log_fd_);
        log_fd_ = -1;
        break;
      }
      done += static_cast<std::size_t>(n);
    }
    log_pending_.clear();
  }
  // the file has them: the bus keeps a window (hysteresis: erasing the front of the log is linear)
  if (run_->bus().log().size() > 2 * kept_log) log_published_ -= run_->forget_log(kept_log);
}

void LiveTwin::render_frame() {
  if (!frames_) {
    frames_ = std::make_unique<FrameMaker>(opt_);
    std::lock_guard<std::mutex> lk(out_mu_);
    renderer_info_ = frames_->renderer->available() ? frames_->renderer->info() : "no camera: " + frames_->renderer->why_not();
  }
  if (!frames_->renderer->available()) return;
  const auto img = frames_->renderer->render(run_->scene());
  auto jpg = std::make_shared<const std::vector<std::uint8_t>>(render::encode_jpeg(img, 75));
  std::lock_guard<std::mutex> lk(out_mu_);
  jpeg_ = std::move(jpg);
}

void LiveTwin::loop() {
  auto last = clock_type::now();
  auto next_publish = last;
  auto next_frame = last;
  double owed_s = 0;  // simulated time owed to the wall clock
  while (!stop_) {
    // the page's controls, between two steps
    std::deque<Control> in;
    {
      std::lock_guard<std::mutex> lk(in_mu_);
      in.swap(inbox_);
    }
    if (!in.empty()) frame_due_ = true;
    whatifs_->poll();
    for (auto& c : in) {
      try {
        apply(c);
      } catch (const std::exception& e) {
        warnings_.push_back(std::string("a control failed: ") + e.what());
      }
    }
    const auto now = clock_type::now();
    owed_s += speed_ * std::chrono::duration<double>(now - last).count();
    last = now;
    // step until the run has caught up with the wall clock, or a slice of wall time is spent
    const double target = run_->time() + owed_s;
    const auto slice_end = now + std::chrono::duration_cast<clock_type::duration>(std::chrono::duration<double>(max_step_wall_s));
    bool caught_up = true;
    try {
      while (run_->time() + 1e-9 < target && !run_->done()) {
        run_->step();
        sample_sonar();
        if (clock_type::now() >= slice_end) {
          caught_up = run_->time() + 1e-9 >= target;
          break;
        }
      }
    } catch (const std::exception& e) {
      // a broken invariant of the engine: the run stops here, the server stays up
      warnings_.push_back(std::string("the run stopped: ") + e.what());
      speed_ = 0;
    }
    // a step overshoots the target by up to one physics step: that is owed back (negative), else
    // the twin would run fast by a step per loop. Owed time that could not be simulated is
    // forgotten: the twin runs as fast as it can
    owed_s = target - run_->time();
    lagging_ = !caught_up;
    if (owed_s > 0.5 * std::max(speed_, 1.0)) owed_s = 0;
    if (run_->done() || speed_ == 0) owed_s = 0;
    const auto after = clock_type::now();
    if (after >= next_publish) {
      try {
        publish(false);
      } catch (const std::exception& e) {
        warnings_.push_back(std::string("publishing the state failed: ") + e.what());
      }
      next_publish = after + std::chrono::duration_cast<clock_type::duration>(std::chrono::duration<double>(opt_.publish_s));
    }
    // a frame when the hold may have changed (paused and untouched: the last one stands)
    if (opt_.camera_fps > 0 && after >= next_frame && opt_.render_backend != render::Backend::null && (frame_due_ || run_->time() != frame_t_)) {
      frame_t_ = run_->time();
      frame_due_ = false;
      try {
        render_frame();
      } catch (const std::exception& e) {
        warnings_.push_back(std::string("camera: ") + e.what());
        opt_.camera_fps = 0;
      }
      next_frame = clock_type::now() + std::chrono::duration_cast<clock_type::duration>(std::chrono::duration<double>(1.0 / opt_.camera_fps));
    }
    if (caught_up) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

}  // namespace cargotwin::serve
