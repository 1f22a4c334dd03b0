#pragma once
// Pictures and videos of a run (render/ driven by the runner's hooks): video.mp4, snapshots/*.png at
// every message that changes the hold, contact-sheet.png, trajectory.png, and failure evidence.
//
// Use: make a Media for the run, hook(opt) before run_scenario (it sets RunOptions' frame hooks),
// then finish(result) after it. Rendering samples the world through SceneView copies; it never
// steps or changes the simulation.
#include <memory>
#include <string>

#include "scenarios/runner.hpp"

namespace cargotwin::scenarios {

struct MediaOptions {
  std::string out_dir;
  bool video = false;
  bool snapshots = false;
  int fps = 30;
  int width = 1280, height = 720;
  std::string camera = "overview";
  bool evidence = true;   // on failure: the last 10 s before the first failure, as PNGs / a clip
};

class Media {
 public:
  explicit Media(MediaOptions o);
  ~Media();
  void hook(RunOptions& opt);
  // writes what was asked for; returns paths of what it wrote (relative to out_dir), for the report
  std::vector<std::string> finish(const ScenarioDef& sc, const RunResult& r);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cargotwin::scenarios
