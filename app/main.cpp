#include "scenarios/cli.hpp"
#include "serve/server.hpp"

// the command: the scenarios' subcommands plus the one of the folder above them (serve)
int main(int argc, char** argv) { return cargotwin::scenarios::cli_main(argc, argv, {cargotwin::serve::serve_command()}); }
