#pragma once
// `cargotwin batch`: many scenarios, each in its own process (so a crash or a hang of one run is a
// failed test case, not the end of the batch), -j at a time, each in DIR/<name>/, then
// DIR/summary.json and the merged DIR/junit.xml.
//
// A run that exits with a signal, or exceeds timeout_s of wall time (then it is killed), becomes a
// failed test case with the reason. Input errors are found before anything runs: exit 2.
// Exit status: 0 all passed, 1 some failed, 2 invalid input.
#include <string>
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
};

// files and folders -> the scenario files, sorted; a folder means every *.json under it
std::vector<std::string> expand_paths(const std::vector<std::string>& paths);
int run_batch(const BatchOptions& opt);

}  // namespace cargotwin::scenarios
