#include "scenarios/cli.hpp"

int main(int argc, char** argv) { return cargotwin::scenarios::cli_main(argc, argv); }
