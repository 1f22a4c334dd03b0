#pragma once
// Pictures and videos of a run (render/ driven by the runner's hooks): video.mp4, snapshots/*.png at
// every message that changes the hold, contact-sheet.png, trajectory.png, and failure evidence.
//
// Use: make a Media for the run, hook(opt) before run_scenario (it sets RunOptions' frame hooks),
// then finish(result) after it. Rendering samples the world through SceneView copies; it never
// steps or changes the simulation.
//
// outputs (in out_dir; finish() returns these paths relative to it, in this order):
//   video.mp4                         --video: H.264 yuv420p, fps frames per simulated second,
//                                     rendered and piped to ffmpeg while the run goes
//   snapshots/NNNN-TTTT.TT-<message>.png   --snapshots: one per hold-changing message, e.g.
//                                     snapshots/0004-0039.81-slot_changed-SLOT1-occupied.png
//   contact-sheet.png                 --snapshots: thumbnails with time and message
//   trajectory.png                    --snapshots: top plan, the robot's path coloured by time,
//                                     pick-ups, drops, faults and invariant violations marked
//   evidence/evidence.mp4             on failure (evidence on): the frames of the last
//                                     evidence_window_s simulated seconds before the first failure,
//                                     evidence_hz per simulated second, with a banner saying what
//                                     failed (when ffmpeg is there)
//   evidence/NNNN-TTTT.TT.png         those frames as PNGs: every 1/evidence_png_hz s and the last
//                                     one (every frame when there is no clip)
//   evidence/index.txt                "# " lines saying what failed and when, then one path per
//                                     line (relative to out_dir) of the evidence files
// Earlier snapshots/ and evidence/ folders in out_dir are removed by hook(): they would mislead.
// Memory: SceneViews for the evidence are kept for the whole run at evidence_hz, at most
// evidence_max_frames of them (beyond it every second one is dropped and the rate halves);
// snapshots keep only a thumbnail each. Video frames are never buffered.
// Determinism: the same run gives byte-identical PNG files (same Mesa).
// fails  : the constructor throws std::invalid_argument for bad options (the message names the
//          fix); nothing else throws for want of ffmpeg or OpenGL: what could not be made is
//          said in warnings() and the rest is written.
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "render/renderer.hpp"
#include "scenarios/runner.hpp"

namespace cargotwin::scenarios {

struct MediaOptions {
  std::string out_dir;
  bool video = false;
  bool snapshots = false;
  int fps = 30;                     // video frames per simulated second, 1..240
  int width = 1280, height = 720;   // px, 16..8192
  render::CameraView camera = render::CameraView::overview;
  bool evidence = true;   // on failure: the last 10 s before the first failure, as PNGs / a clip
  // stills (snapshots, trajectory) are anti-aliased; video and evidence frames are not (3-4x cheaper)
  int still_samples = 2;                     // 1, 2 or 4
  int evidence_samples = 1;                  // 1, 2 or 4
  double evidence_hz = 5;                    // SceneViews kept per simulated second
  double evidence_png_hz = 2;                // evidence PNGs per simulated second (PNG costs ~0.1 s)
  double evidence_window_s = 10;             // s before the first failure
  std::size_t evidence_max_frames = 10000;   // memory bound of the kept SceneViews
  std::string ffmpeg = "ffmpeg";             // the encoder program (a name in PATH or a path)
  render::Backend backend = render::Backend::automatic;
  // threads drawing the video's frames, each with a renderer of its own; 0: one per core, at most 4
  int video_workers = 0;
};

class Media {
 public:
  explicit Media(MediaOptions o);
  ~Media();
  // sets opt.frame_hz and the frame hooks (hooks already set are still called, first); opens the
  // video; clears earlier snapshots/ and evidence/ in out_dir
  void hook(RunOptions& opt);
  // a forked run (scenarios/fork.hpp) goes on as another scenario's: its outputs go into out_dir
  // (whose evidence/ is removed, as hook() does), and the frames kept so far carry that scenario's
  // name in their HUD, as a run of it from t = 0 would have drawn them. Video and snapshots, which
  // are written while the run goes, cannot be rebased: std::logic_error.
  void rebase(const std::string& out_dir, const std::string& scenario_name);
  // for a process that runs go on from by fork() (scenarios/fork.hpp), before the run: does once
  // what each failed child's evidence would do first, so that the children inherit it instead of
  // doing it each: at the first frame a thread of its own loads the video encoder's libraries
  // (or looks for ffmpeg) and the OpenGL library, makes the evidence renderer and draws with it,
  // while the run goes on. before_first_fork() joins it: no thread is left behind (the context is
  // made with LP_NUM_THREADS=0 unless that is set; a renderer that made threads anyway is not
  // kept). The evidence's bytes do not change.
  void prepare_fork();
  // for that process, before each fork (only the first call that finds a kept scene does
  // anything; none without prepare_fork's renderer): prepare_fork's thread joined, its renderer
  // taken over, and the latest kept scene drawn with it once more. A scene of the day's start lacks
  // much a later one has (a container on the deck, the LED, labels), and llvmpipe compiles code for
  // each new kind of drawing when it first meets it: here once, instead of in every failed child
  // (~0.07 s each).
  void before_first_fork();
  // writes what was asked for; returns paths of what it wrote (relative to out_dir), for the report
  std::vector<std::string> finish(const ScenarioDef& sc, const RunResult& r);
  // what could not be made and why (ffmpeg missing, no OpenGL, a file not written), for stderr
  const std::vector<std::string>& warnings() const;
  // the first failure's time and what it was ("" and -1 when the run did not fail), after finish()
  double failure_time() const;
  const std::string& failure_what() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The first failure of a run: the earliest of the first invariant violation, the failed
// expectations' t_fail (the run's end for those without one), and the run's end when the run
// itself failed. Returns -1 (and leaves *what alone) for a run that passed or was interrupted.
double first_failure(const RunResult& r, std::string* what = nullptr);

// `cargotwin snapshot`: runs sc headless up to the first controller tick at or after at_s (or its
// end, when it ends before), renders that moment with the camera and writes a PNG.
struct SnapshotOptions {
  double at_s = 0;
  render::CameraView camera = render::CameraView::overview;
  int width = 1280, height = 720;
  int samples = 2;
  std::string png;           // the file to write
  render::Backend backend = render::Backend::automatic;
};
struct SnapshotResult {
  bool ok = false;
  double t = 0;              // the time shown, s
  std::string note;          // e.g. "the run ended (idle) at t=195.5 s, before t=300 s"
  std::string error;         // why not ok
};
// throws std::invalid_argument for bad options (at_s < 0 or after the scenario's duration, a bad
// size) and what run_scenario throws
SnapshotResult snapshot(const ScenarioDef& sc, const SnapshotOptions& so, RunOptions opt = {});

}  // namespace cargotwin::scenarios
