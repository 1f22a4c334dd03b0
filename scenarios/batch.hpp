#pragma once
// `cargotwin batch`: many scenarios, each in its own process (so a crash or a hang of one run is a
// failed test case, not the end of the batch), -j at a time, each in DIR/<name>/, then
// DIR/summary.json and the merged DIR/junit.xml.
//
// A run that exits with a signal, or exceeds timeout_s of wall time (then it is killed), becomes a
// failed test case with the reason. Input errors are found before anything runs: exit 2.
// Exit status: 0 all passed, 1 some failed, 2 invalid input.
//
// Shards (--shard K/N): the files are listed as above (each folder's files sorted, the arguments in
// order), run names are made unique over that whole list, and file i (0-based) goes to shard
// i % N + 1 (round robin, so similar neighbours spread over the machines). A shard runs only its
// files; its summary.json says {"shard": {"k", "n", "files"}} and each run carries its "index" in
// the whole list (a batch without --shard carries the same indices). Every file is in exactly one
// shard; a shard may be empty (N larger than the number of files).
//
// Merge (cargotwin merge DIR...): the summary.json and junit.xml of shard outputs become one: the
// runs in index order, totals recounted, the test suites in the same order. The result equals the
// single-machine batch's except for wall times and "jobs" (the sum of the shards'), plus a "merged"
// record of where each part came from. It refuses (exit 2) a missing or repeated shard, shards of
// different N or file lists, or a run index seen twice; exit 1 when a merged run failed, else 0.
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

namespace cargotwin::scenarios {

struct BatchOptions {
  std::vector<std::string> paths;
  std::string out_dir = "out/batch";
  int jobs = 1;
  std::string junit;          // extra copy of the merged junit.xml
  double timeout_s = 600;
  std::string self;           // the cargotwin executable
  bool progress = true;
  int shard_k = 0, shard_n = 0;  // run only shard K of N (1-based); 0/0: all files
};

// "K/N" with 1 <= K <= N -> {K, N}; throws std::invalid_argument naming what is wrong
std::pair<int, int> parse_shard(const std::string& text);

struct MergeOptions {
  std::vector<std::string> dirs;   // batch (shard) output folders
  std::string out_dir = "out/merged";
  std::string junit;               // extra copy of the merged junit.xml
};

// one finished run of a batch, as its summary.json lists it (also the forked variants of a sweep)
struct BatchRunResult {
  std::size_t index = 0;  // position in the whole (unsharded) file list
  std::string file, name, dir;
  double wall_s = 0;
  int exit_code = -1;     // -1: never ran
  std::string problem;    // crash / timeout / not run
};
// DIR/summary.json and the merged DIR/junit.xml (and opt.junit) of finished runs, each run's
// figures read from its report.json; returns how many failed
std::size_t write_batch_summary(const BatchOptions& opt, const std::vector<BatchRunResult>& runs, double wall_s, bool interrupted,
                                std::size_t files_total);

// files and folders -> the scenario files, sorted; a folder means every *.json under it
std::vector<std::string> expand_paths(const std::vector<std::string>& paths);
int run_batch(const BatchOptions& opt);
int run_merge(const MergeOptions& opt);

}  // namespace cargotwin::scenarios
