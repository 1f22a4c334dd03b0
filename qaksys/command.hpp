#pragma once
// `cargotwin qak-system`: the reference external system's subcommand (qaksys/qak_system.hpp), its
// options and their checks. The scenarios' command line (scenarios/cli.cpp) registers it.
#include <memory>

namespace CLI {
class App;
}

namespace cargotwin::qaksys {

class Command {
 public:
  Command();
  ~Command();
  // registers the subcommand and its options on app
  CLI::App* add(CLI::App& app);
  // runs it (after the app parsed): 0 stopped by SIGINT/SIGTERM or --seconds, 2 invalid input
  int run();

 private:
  struct Args;
  std::unique_ptr<Args> a_;
};

}  // namespace cargotwin::qaksys
