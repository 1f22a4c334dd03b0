#pragma once
// The `cargotwin` command: run, batch, validate (SCENARIO-FORMAT.md, "Command line").
// Exit status: 0 every expectation held and no invariant was violated; 1 something failed;
// 2 the input is invalid (nothing was simulated); 3 an internal error.
namespace cargotwin::scenarios {
int cli_main(int argc, char** argv);
}
