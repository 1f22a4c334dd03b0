#pragma once
// The twin behind `cargotwin serve`: one scenario run stepped in scaled real time on a thread of
// its own, driven by the page's controls and published as JSON for the page.
//
// time   : the run's simulated time advances speed x wall time (speed 0 = paused, 1, 5, 20). When
//          the machine cannot keep up, the twin runs as fast as it can and says so ("lagging").
// inputs : post(Control) from any thread: queued, applied between two physics steps. An action
//          goes through scenarios::Run::inject, the timeline's own code; reset builds the run anew.
// outputs: the state (slots with PID, weight and status; containers; the robot's pose; load and
//          MaxLoad; LED; sonar; requests; recent messages and sonar readings) as a JSON "snapshot",
//          and every publish_s of wall time an "update" with what changed and the new messages and
//          sonar readings; camera frames as JPEG every 1/camera_fps of wall time when rendering works.
// log    : every message of the session goes to out_dir/log.jsonl as it is published (events.jsonl's
//          form, one JSON object a line, written in whole lines with one write() each, so a reader
//          never sees half a line; a reset writes {"reset": GENERATION} and the new run's messages,
//          seq from 1 again, follow); GET /api/log.jsonl downloads it.
// memory : a session may run for hours, so what grows with time is bounded or on disk: the bus log
//          keeps its last kept_log messages once they are in the file (Run::forget_log); the run
//          keeps no trace samples; the page gets the last kept_messages messages, history_s of sonar
//          readings, the last 20 requests and violations, kept_updates updates; what-ifs: WhatIfs::kept.
//          Still one record per request (the observer's, the cargo service's: a few hundred bytes
//          each), per delivered container (32 bytes) and per warning: they grow with what the
//          session does, not with its time. On disk: log.jsonl (~170 bytes a message, ~100 MB in
//          8 h) and each what-if's folder. serve_main sets glibc's malloc to return large blocks
//          (serve/server.cpp). tests/serve/soak.py measures it.
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <array>
#include <vector>

#include "render/renderer.hpp"
#include "scenarios/runner.hpp"
#include "serve/api.hpp"

namespace cargotwin::serve {

struct LiveOptions {
  double speed = 1;           // initial speed, one of allowed_speeds()
  double publish_s = 0.1;     // wall seconds between updates
  double camera_fps = 4;      // camera frames per wall second (0 = none)
  int camera_width = 640, camera_height = 360;
  render::CameraView camera = render::CameraView::overview;
  render::Backend render_backend = render::Backend::automatic;  // null: no camera
  std::string system_path;              // a cargo-level plug-in; "" = the built-in cargo logic
  std::string out_dir;                  // the session's folder (log.jsonl); "" = out/serve/<scenario>
  std::string clip_program;             // renders the what-ifs' clips (serve/clip.hpp); "" = no clips
  scenarios::RunOptions run_options;    // what every run (and a reset's new one) starts from (serve --wenv)
  // more log.jsonl lines (whole JSON objects, no newline) that are not bus messages: the QAK wire's
  // entries (serve --system qak:); drained at every publish, on the run's thread
  std::function<std::vector<std::string>()> outer_log;
};

class LiveTwin final : public TwinPort {
 public:
  // sc: the scenario as given; it is run open-ended (no idle stop, no expectations)
  LiveTwin(scenarios::ScenarioDef sc, LiveOptions opt);
  ~LiveTwin() override;

  void start();  // the sim thread
  void stop();   // joins it; wakes every waiting stream

  const scenarios::ScenarioDef& scenario() const override { return sc_; }
  nlohmann::json post(Control c) override;
  std::string state_json() const override;
  std::shared_ptr<const std::vector<std::uint8_t>> camera_jpeg() const override;

  // for the event stream: the next update after `after` (an update number), waiting up to
  // timeout_s. Returns "" on timeout or stop; sets *snapshot when the stream must start over
  // (first call with after = 0, a reset, or the stream fell behind the kept updates).
  struct Event {
    std::uint64_t seq = 0;
    std::uint64_t generation = 0;
    std::string name;  // snapshot | update
    std::string data;  // JSON
  };
  std::optional<Event> next_event(std::uint64_t after, std::uint64_t generation, double timeout_s);
  bool stopping() const { return stop_.load(); }
  std::string renderer_info() const;
  std::string whatif_json() const override;  // serve/whatif.hpp
  std::string whatif_clip(int batch, int k) const override;
  std::string log_path() const override { return log_fd_ >= 0 ? log_path_ : ""; }
  static constexpr std::size_t kept_log = 2000;  // messages the bus keeps (about 100 s of the sonar's readings)

 private:
  void loop();
  void build_run();
  void apply(Control& c);
  void publish(bool full);
  void write_log();  // the new messages to the file, then the bus forgets all but its last kept_log
  nlohmann::json state(bool full) const;  // sim thread only
  void sample_sonar();
  void render_frame();

  scenarios::ScenarioDef sc_;
  LiveOptions opt_;
  std::unique_ptr<scenarios::Run> run_;  // sim thread only (built before start)
  std::thread thread_;
  std::atomic<bool> stop_{false};

  // the page's controls, waiting for the sim thread
  std::mutex in_mu_;
  std::deque<Control> inbox_;

  // published: the latest snapshot and the recent updates
  mutable std::mutex out_mu_;
  std::condition_variable out_cv_;
  std::string snapshot_;
  std::uint64_t seq_ = 0;         // number of the latest update
  std::uint64_t generation_ = 1;  // bumped by each reset
  std::deque<Event> updates_;     // the last kept_updates
  std::shared_ptr<const std::vector<std::uint8_t>> jpeg_;
  std::string renderer_info_;

  // sim thread state
  double speed_ = 1;
  bool lagging_ = false;
  std::size_t log_published_ = 0;  // messages already sent to the pages
  std::vector<std::array<double, 2>> sonar_new_;        // (t, cm) since the last update
  std::deque<std::array<double, 2>> sonar_history_;    // the last history_s
  double next_sonar_t_ = 0;
  double frame_t_ = -1;       // simulated time of the latest camera frame
  bool frame_due_ = true;     // a control changed something: a new frame even when paused
  std::string last_warning_;
  std::size_t warnings_seen_ = 0;
  std::deque<std::string> warnings_;
  std::deque<nlohmann::json> messages_;  // the last messages, for a page that joins late
  std::unique_ptr<class FrameMaker> frames_;
  std::unique_ptr<class WhatIfs> whatifs_;  // forked off run_ by the sim thread (serve/whatif.hpp)
  std::string log_path_;
  int log_fd_ = -1;             // the session's log file, written by the sim thread
  std::string log_pending_;     // lines not yet written (a short write is retried at the next publish)
};

}  // namespace cargotwin::serve
