#pragma once
// A test that needs a tool the machine may lack (OSMesa, ffmpeg, ffprobe, the DejaVu fonts): on a
// developer's machine it warns and goes on without it; in CI (env CI set) it fails, so a CI machine
// missing the tool cannot pass a test that never ran.
#include <catch2/catch.hpp>
#include <cstdlib>
#include <string>

namespace cargotwin::testing {

inline void tool_missing(const std::string& what) {
  const char* ci = std::getenv("CI");
  if (ci && *ci) FAIL(what << " (env CI is set: a missing tool fails the test; scripts/setup.sh installs it)");
  WARN(what);
}

}  // namespace cargotwin::testing
