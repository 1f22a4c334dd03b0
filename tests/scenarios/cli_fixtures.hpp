#pragma once
// Test helpers shared by the tests that drive the `cargotwin` binary: its path, a fresh scratch
// folder under the build tree, a whole file read, and a shell command's exit status.
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace cargotwin::scenarios::testing {

inline const std::string bin = std::string(CARGOTWIN_BINARY_DIR) + "/cargotwin";

// BINARY_DIR/test-scratch/NAME, emptied
inline std::filesystem::path scratch(const std::string& name) {
  const std::filesystem::path p = std::filesystem::path(CARGOTWIN_BINARY_DIR) / "test-scratch" / name;
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p;
}

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// runs the command through the shell; its exit status, or -1 when a signal ended it
inline int exit_status(const std::string& cmd) {
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// the same with the command's output thrown away
inline int sh_quiet(const std::string& cmd) { return exit_status(cmd + " > /dev/null 2>&1"); }

}  // namespace cargotwin::scenarios::testing
