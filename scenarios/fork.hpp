#pragma once
// Checkpoint and fork: variants of a scenario that share their past with a base run. Bullet cannot
// restore a saved world bit for bit; a process can: fork() copies the whole twin (solver caches,
// random generators, the bus and its log), so a child that goes on from a step boundary continues
// exactly as a run from t = 0 would.
//
// The rule: a variant may be forked off a run of the base only when the two documents agree on
// everything that acts from t = 0 (seed, duration, layout, config, products, the number of timeline
// actions; start_difference) and its differing timeline actions (differing_actions) have not
// fired yet, in the base nor in the variant. The child swaps those actions, its expectations and
// its document in (scenarios::Run::rebase), then runs to the end headless and writes its outputs as
// `cargotwin run FILE --out DIR --quiet` would: events.jsonl byte-identical, the same state_hash,
// the report naming the variant's file and hash (only wall times differ).
//
// run_fork_sweep: the base runs once, in this process; at each controller tick the variants whose
// differing action is due there (due_by: an `at` time reached, or the delay after the nth message
// of an `on` trigger passed, on the shared log) are forked off before the tick, so each shares as
// much of the past as it can. Children run in parallel, at most `jobs` of them; the base waits for
// a free one before each fork (with jobs = 1 it waits for each child), so it adds only the short
// stretches of simulation between two forks.
// A base that ends quiet_after_failure (an end its own expectations decide) is forked no more: the
// variants not forked by then run from scratch.
// A variant that cannot fork runs from scratch (`cargotwin run`, like a batch) and says why. A
// child that finds out it came too late (Run::rebase refuses: exit 4) is run again from scratch.
// Each run is killed after timeout_s of wall time (for a child: from its fork).
//
// threads: run_fork_sweep forks only from a process without other threads (the sweep's); a child
// does its run, writes its files and leaves with _exit.
#include <cstddef>
#include <string>
#include <vector>

#include "scenarios/batch.hpp"
#include "scenarios/scenario.hpp"
#include "sim/bus.hpp"

namespace cargotwin::scenarios {

// "" when the two documents agree on everything that acts from t = 0, except the seed (compared
// by the caller against the run's): else what differs, e.g. "its \"config\" differs from the base's"
std::string start_difference(const ScenarioDef& base, const ScenarioDef& variant);
// the indices of the timeline actions that differ (as written); both have as many actions
std::vector<std::size_t> differing_actions(const ScenarioDef& base, const ScenarioDef& variant);

// whether action `a` fires at or before the controller tick at time t (s), judged on the log as the
// runner sees it at that tick: `at` <= t, or the delay after its nth `on` message has passed.
// The watcher counts the log incrementally (call it with the same action and a growing log).
struct DueWatch {
  const ActionDef* a = nullptr;
  std::size_t scanned = 0;  // log entries looked at
  int seen = 0;
  double due = -1;
  bool due_by(const std::vector<sim::Message>& log, double t);
};

// the threads of this process (Linux: /proc/self/task), 0 when that cannot be read. fork() copies
// only the calling thread, so a process is forked off only while this is 1.
std::size_t threads_in_process();

struct ForkVariant {
  std::size_t index = 0;
  std::string file, name, dir;  // its variant file, run name, output folder
  ScenarioDef sc;               // the file as loaded (load_scenario_file), done once by the caller
};

struct ForkSweepOptions {
  std::string out_dir;   // summary.json, junit.xml; the base's outputs in out_dir/base/
  int jobs = 1;
  double timeout_s = 600;
  std::string self;      // the cargotwin executable, for the variants run from scratch
  bool progress = true;
  bool scratch_all = false;  // every variant from scratch (--no-fork): the same loop, no fork
};

struct ForkOutcome {
  bool forked = false;
  double fork_t = -1;   // simulated time at which it was forked off the base, s
  std::string why_not;  // why it ran from scratch
};

struct ForkSweepResult {
  std::vector<BatchRunResult> runs;   // by variant, in order (for write_batch_summary)
  std::vector<ForkOutcome> outcomes;  // by variant
  double wall_s = 0;
  double base_wall_s = 0;             // the base run's own wall time, s
  bool interrupted = false;
};

// why `variant` cannot be forked off a run of `base` ("" when it can)
std::string fork_refusal(const ScenarioDef& base, const ScenarioDef& variant);

// runs the variants as described above; writes nothing but the runs' own folders and out_dir/base/
ForkSweepResult run_fork_sweep(const ScenarioDef& base, std::vector<ForkVariant> variants, const ForkSweepOptions& opt);

}  // namespace cargotwin::scenarios
