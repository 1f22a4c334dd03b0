#include "scenarios/cli.hpp"
#include "serve/server.hpp"

// the command, with the subcommand of the folder above scenarios/ (serve)
int main(int argc, char** argv) { return cargotwin::scenarios::cli_main(argc, argv, {cargotwin::serve::serve_command()}); }
