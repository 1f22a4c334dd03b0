// The corpus of invalid inputs (tests/bad-inputs/): for every file listed in expected.tsv, both
// `cargotwin validate FILE` and `cargotwin run FILE` exit 2 and say on stderr which file, which JSON
// pointer and what is wrong (the listed fragment); `run` simulates nothing and writes nothing.
#include <sys/wait.h>

#include <catch2/catch.hpp>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "cli_fixtures.hpp"

namespace fs = std::filesystem;
using namespace cargotwin::scenarios::testing;

namespace {

const fs::path corpus = fs::path(CARGOTWIN_SOURCE_DIR) / "tests" / "bad-inputs";

struct Case {
  std::string file, pointer, fragment, named;
};

std::vector<Case> manifest() {
  std::vector<Case> v;
  std::ifstream in(corpus / "expected.tsv");
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, '\t');) f.push_back(x);
    REQUIRE(f.size() >= 3);
    v.push_back({f[0], f[1], f[2], f.size() > 3 ? f[3] : f[0]});
  }
  return v;
}

// runs the command with stderr to err; returns the exit status (-1 when killed by a signal)
int sh(const std::string& cmd, const fs::path& err) { return exit_status(cmd + " >/dev/null 2>'" + err.string() + "'"); }

}  // namespace

TEST_CASE("bad inputs: every file of the corpus is listed, and there are at least 40", "[bad-inputs]") {
  std::set<std::string> listed;
  for (const auto& c : manifest()) {
    CHECK(fs::is_regular_file(corpus / c.file));
    CHECK(listed.insert(c.file).second);  // listed once
  }
  std::set<std::string> present;
  for (const auto& e : fs::directory_iterator(corpus))
    if (e.path().extension() == ".json") present.insert(e.path().filename().string());
  CHECK(present == listed);
  CHECK(listed.size() >= 40);
}

TEST_CASE("bad inputs: validate and run exit 2 naming the file, the pointer and what is wrong", "[bad-inputs][cli]") {
  const fs::path scratch = fs::path(CARGOTWIN_BINARY_DIR) / "test-scratch" / "bad-inputs";
  fs::remove_all(scratch);
  fs::create_directories(scratch);
  for (const auto& c : manifest()) {
    const std::string path = (corpus / c.file).string();
    // the message names the file where the mistake is (the scenario, or a file it refers to)
    const std::string where = (corpus / c.named).lexically_normal().string() + ": " + c.pointer + ": ";
    DYNAMIC_SECTION(c.file) {
      const fs::path err = scratch / (c.file + ".validate.err");
      CHECK(sh("'" + bin + "' validate '" + path + "'", err) == 2);
      const std::string v = slurp(err);
      INFO("validate stderr: " << v);
      CHECK(v.find(where) != std::string::npos);
      CHECK(v.find(c.fragment) != std::string::npos);

      const fs::path out = scratch / (c.file + ".out");
      const fs::path err2 = scratch / (c.file + ".run.err");
      CHECK(sh("'" + bin + "' run '" + path + "' --quiet --out '" + out.string() + "'", err2) == 2);
      const std::string r = slurp(err2);
      INFO("run stderr: " << r);
      CHECK(r.find("invalid input: " + where) != std::string::npos);
      CHECK(r.find(c.fragment) != std::string::npos);
      CHECK_FALSE(fs::exists(out));  // nothing simulated, nothing written
    }
  }
}
