#pragma once
// The `cargotwin` command: run, batch, validate (docs/SCENARIOS.md, "The command").
// Exit status: 0 every expectation held and no invariant was violated; 1 something failed;
// 2 the input is invalid (nothing was simulated); 3 an internal error.
#include <functional>
#include <vector>

namespace CLI {
class App;
}

namespace cargotwin::scenarios {

// a subcommand that a folder above scenarios/ brings (serve/): add() registers it and its options
// on the app and returns it; run() is called when it was the one parsed, and gives the exit status
struct ExtraCommand {
  std::function<CLI::App*(CLI::App&)> add;
  std::function<int()> run;
};

int cli_main(int argc, char** argv, const std::vector<ExtraCommand>& extra = {});

}  // namespace cargotwin::scenarios
