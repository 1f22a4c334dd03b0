#pragma once
// The scenario runner: builds the twin from a ScenarioDef, runs the loop, fires the timeline,
// watches the invariants, records what happened, and checks the expectations.
//
// The loop (the simulator owns time): every physics step (1/physics_hz) the robot's drives and the
// gripper act and the Bullet world advances one fixed step. Every 1/controller_hz the runner fires
// the timeline actions that are due (so an action's time resolution is the controller period),
// samples the sensors into a SensorView, steps the controller, delivers the bus, records a sample
// and checks the invariants.
//
// inputs : a validated ScenarioDef and RunOptions.
// The end (scenario.stop_when_idle, on by default): idle (the work done, the robot at HOME), or
// quiet_after_failure: the verdict already failed for good and nothing happened for a while
// (docs/SCENARIOS.md, "How a run ends"); else at duration_s.
//
// outputs: RunResult (the RunRecord, expectation results, final hash); write_outputs() writes
//          report.json, events.jsonl, trace.csv, junit.xml into a folder, each through a temporary
//          file renamed when complete, report.json last.
// fails  : std::runtime_error for a controller library that cannot be loaded (an input error);
//          numerical trouble (NaN, a body far outside the hold) ends the run as failed, with the reason.
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "scenarios/expect.hpp"
#include "scenarios/run_record.hpp"
#include "scenarios/scenario.hpp"
#include "sim/scene.hpp"

namespace cargotwin::hold {
class HoldWorld;
struct HoldWorldConfig;
}  // namespace cargotwin::hold

namespace cargotwin::sim {
struct Commands;
class Controller;
class System;
}

namespace cargotwin::scenarios {

class Observer;

struct RunOptions {
  std::optional<std::uint64_t> seed;     // overrides the scenario's seed
  std::string system_path;               // a cargo-level library (sim/system_c.h); "" = the built-in cargo logic
  std::string controller_path;           // a wheel-level library (sim/controller_c.h) replacing the motion layer; "" = built-in
  bool progress = false;                 // progress lines on stderr
  double wall_limit_s = 0;               // 0 = none; else the run ends as failed ("wall_limit")
  const std::atomic<bool>* interrupt = nullptr;  // set by a signal handler: end cleanly, marked interrupted
  // rendering hooks: frames every 1/frame_hz of simulated time (0 = none), and at every message
  // that changes the hold (slot_changed, led_changed, sonar_changed, loadedProduct, movedProduct...)
  double frame_hz = 0;
  std::function<void(double t, const sim::SceneView&)> on_frame;
  std::function<void(double t, const sim::Message&, const sim::SceneView&)> on_hold_change;
  // keep a rolling copy of the last seconds of frames, for failure evidence (0 = off)
  double keep_last_s = 0;
  // keep a sample per controller tick and the trace rows (robot_halts, trace.csv); a run that goes
  // on for hours (`cargotwin serve`) turns it off so that its memory stays bounded
  bool record_samples = true;
  // called just before every physics step with the world and the commands about to act on it
  // (benchmarks record the commands to replay them without the twin); read-only
  std::function<void(const hold::HoldWorld&, const sim::Commands&)> on_physics_step;
  // a wheel-level controller in place of the built-in cargo logic (the WEnv executor of wenv/, for
  // `run --wenv`), made once the world exists: it may read the world for the environment's own parts
  // (contacts, container handling), never to move a body. Takes precedence over controller_path.
  std::function<std::unique_ptr<sim::Controller>(const hold::HoldWorld&)> wheel_controller;
  // the system under test made by the caller once the world exists (the QAK wire's proxies,
  // qakenv/, for `--system qak:`); takes precedence over system_path and wheel_controller's NoSystem
  std::function<std::unique_ptr<sim::System>(const hold::HoldWorld&)> system_factory;
};

struct RunResult {
  std::uint64_t seed = 1;
  RunRecord record;
  std::vector<ExpectationResult> expectations;
  bool passed = false;
  bool interrupted = false;
  std::string failure;        // why the run itself failed (numerical trouble, wall limit), "" otherwise
  std::string state_hash;     // hex
  double wall_time_s = 0;
  std::uint64_t steps = 0;
  std::vector<std::string> warnings;
  std::vector<std::string> media;  // pictures and videos written for this run (relative to its folder)
  int fixture_contacts = 0;   // physics steps with the robot touching a wall, block or bay
  // more top-level report.json keys from the run's owner (the QAK wire's figures, the pacing lag)
  nlohmann::ordered_json extra = nlohmann::ordered_json::object();
};

// A run stepped by its owner. run_scenario() steps one to its end; `cargotwin serve` steps one in
// scaled real time and injects actions while it runs. The world, the controller and the bus are the
// run's own; the accessors give read-only views of them between two steps (never during one).
// Threads: a Run is used from one thread at a time.
class Run {
 public:
  // builds the world and the controller; throws like run_scenario
  Run(const ScenarioDef& sc, const RunOptions& opt = {});
  ~Run();
  Run(const Run&) = delete;
  Run& operator=(const Run&) = delete;

  // one physics step (on controller ticks also the timeline, the controller and the bus);
  // false once the run has ended (duration, idle, failure, interrupt): then only finish() is left
  bool step();
  bool done() const;
  EndReason end_reason() const;  // why it ended, once done()
  double time() const;  // simulated time of the next step, s

  // an action fired at the next controller tick through the timeline, the same code as the
  // scenario's own actions (its trigger is replaced by "now"); validate it with parse_action()
  void inject(ActionDef a);

  // the rest of this run is a run of `variant` (a forked process's sweep variant, scenarios/fork.hpp):
  // its document (name, file, source text, description), its expectations and its timeline actions
  // that differ from this run's take their place, and the wall clock (wall_time_s, wall_limit_s)
  // starts again. Exact only while the past is shared, so it refuses (std::invalid_argument, saying
  // why) a variant that differs from t = 0 (scenarios::start_difference), a differing action that
  // has fired here, or one whose variant would have fired by the last controller tick already, and
  // one that a run from t = 0 might have ended already (quiet_after_failure: this run was quiet
  // long enough at some tick and the variant had no `at` action of its own still to come).
  void rebase(const ScenarioDef& variant);

  // a run that goes on for hours (`cargotwin serve`, which writes the log to a file as it goes):
  // the bus log keeps its last `keep` messages (and any the timeline has not looked at yet); returns
  // how many it dropped. Such a run's record holds only the part kept, and it cannot rebase.
  std::size_t forget_log(std::size_t keep);

  sim::SceneView scene() const;  // for renderers, with the HUD
  const ScenarioDef& scenario() const;
  const sim::Bus& bus() const;
  const hold::HoldWorld& world() const;
  const Observer& observer() const;            // requests and slots as the twin sees them
  bool led_on() const;                         // the LED actuator's command
  const RunRecord& record() const;             // violations and incidents so far
  const std::vector<std::string>& warnings() const;

  // ends the run where it stands: the record, the expectations, the final hash (once)
  RunResult finish();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

RunResult run_scenario(const ScenarioDef& sc, const RunOptions& opt = {});

// the hold world a run of this scenario builds (layout, floor, sonar, physics rate, seed)
hold::HoldWorldConfig world_config(const ScenarioDef& sc, std::uint64_t seed);

// The text of events.jsonl and trace.csv for the first log entries and trace samples of a run,
// made once for the runs that go on from it (the children of a forked sweep, whose past is their
// base's): extend() it as the base's log and trace grow, and each child writes only the rest. A
// record whose first entries are not those (its last line compared) is written whole.
// extend() takes the bus log as it grows (times rounded here as the record rounds them).
struct OutputsPast {
  std::size_t log_n = 0, trace_n = 0;
  std::string events, trace;
  void extend(const std::vector<sim::Message>& log, const std::vector<TraceSample>& samples);
};

// the report object (report.json's content) and the other outputs, as text
std::string report_json(const ScenarioDef& sc, const RunResult& r);
std::string events_jsonl(const RunRecord& rec, const OutputsPast* past = nullptr);
// one bus message as a line of events.jsonl (with its '\n'); serve's log file writes the same
std::string event_line(const sim::Message& m);
std::string trace_csv(const ScenarioDef& sc, const RunRecord& rec, const OutputsPast* past = nullptr);
std::string junit_xml(const ScenarioDef& sc, const RunResult& r);
// writes them all into dir (created if needed); the report last, every file via a temporary name
void write_outputs(const ScenarioDef& sc, const RunResult& r, const std::string& dir, const OutputsPast* past = nullptr);
// write a file atomically: dir/name.tmp then rename
void write_file_atomic(const std::string& path, const std::string& text);
std::string xml_escape(const std::string& s);

}  // namespace cargotwin::scenarios
