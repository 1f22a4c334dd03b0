// `cargotwin batch --shard K/N` and `cargotwin merge`: the shards cover every scenario exactly once,
// and merging their outputs gives the single-machine batch's summary and junit (minus wall times).
#include <sys/wait.h>

#include <catch2/catch.hpp>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>

#include "scenarios/batch.hpp"
#include "cli_fixtures.hpp"

namespace fs = std::filesystem;
using namespace cargotwin::scenarios::testing;
using nlohmann::json;
using namespace cargotwin::scenarios;

namespace {

// a short scenario (no robot work: a second of an idle hold); `expect` spliced in
std::string tiny(const std::string& name, const std::string& expect) {
  return R"({ "name": ")" + name + R"(", "duration_s": 1.5, "layout": "tf25", "expect": [ )" + expect + " ] }";
}

// a summary without what legitimately differs between one machine and many: wall times, the
// parallelism, and the merge's own record
json comparable(json s) {
  s.erase("wall_time_s");
  s.erase("jobs");
  s.erase("merged");
  for (auto& r : s["runs"]) r.erase("wall_time_s");
  return s;
}

// a junit file without its time attributes
std::string untimed(const std::string& xml) { return std::regex_replace(xml, std::regex(R"( time="[^"]*")"), ""); }

}  // namespace

TEST_CASE("parse_shard: K/N with 1 <= K <= N", "[batch][shard]") {
  CHECK(parse_shard("1/1") == std::pair<int, int>{1, 1});
  CHECK(parse_shard("3/4") == std::pair<int, int>{3, 4});
  for (const char* bad : {"0/3", "4/3", "3", "a/b", "1/0", "1/2x", "-1/2", ""}) {
    INFO(bad);
    CHECK_THROWS_AS(parse_shard(bad), std::invalid_argument);
  }
}

TEST_CASE("shards cover every scenario once; their merge is the single-machine batch", "[batch][shard][cli]") {
  // the inputs and the single-machine batch, once (GENERATE below re-enters the test case per N)
  static const fs::path dir = scratch("shard");
  static bool prepared = false;
  const auto in = dir / "in";
  if (!prepared) {
    fs::create_directories(in / "sub");
    // seven files: one failing, two with the same scenario name (renamed over the whole list), one in a subfolder
    std::ofstream(in / "a.json") << tiny("alpha", R"({ "final": { "led": "off" } })");
    std::ofstream(in / "b.json") << tiny("beta", R"({ "message": "stop", "count": 0 })");
    std::ofstream(in / "c.json") << tiny("gamma", R"({ "final": { "led": "on" } })");  // fails
    std::ofstream(in / "d.json") << tiny("dup", R"({ "final": { "robot_cell": [0, 0] } })");
    std::ofstream(in / "e.json") << tiny("dup", R"({ "final": { "load_kg": 0 } })");
    std::ofstream(in / "f.json") << tiny("zeta", R"({ "message": "sonar_error", "count": 0 })");
    std::ofstream(in / "sub" / "g.json") << tiny("eta", R"({ "final": { "ioport": null, "carrying": null } })");
    // one machine
    CHECK(sh_quiet(bin + " batch " + in.string() + " -j2 --out " + (dir / "single").string()) == 1);
    prepared = true;
  }
  const auto files = expand_paths({in.string()});
  REQUIRE(files.size() == 7);
  const json single = json::parse(slurp(dir / "single" / "summary.json"));
  REQUIRE(single["runs"].size() == 7);

  const int n = GENERATE(1, 3, 9);  // one shard, a few, more shards than files (some empty)
  INFO("N = " << n);
  std::vector<std::string> shard_dirs;
  std::multiset<std::string> covered;
  for (int k = 1; k <= n; ++k) {
    const auto out = dir / ("shard-" + std::to_string(n) + "-" + std::to_string(k));
    const int rc = sh_quiet(bin + " batch " + in.string() + " -j2 --shard " + std::to_string(k) + "/" + std::to_string(n) + " --out " + out.string());
    CHECK((rc == 0 || rc == 1));
    shard_dirs.push_back(out.string());
    const json s = json::parse(slurp(out / "summary.json"));
    CHECK(s["shard"]["k"] == k);
    CHECK(s["shard"]["n"] == n);
    CHECK(s["shard"]["files"] == 7);
    for (const auto& r : s["runs"]) {
      // round robin: file i of the whole list goes to shard i % N + 1
      CHECK(r["index"].get<int>() % n + 1 == k);
      CHECK(r["file"] == files[r["index"].get<std::size_t>()]);
      covered.insert(r["file"].get<std::string>());
    }
  }
  // every file in exactly one shard
  CHECK(covered == std::multiset<std::string>(files.begin(), files.end()));

  // merged = one machine
  std::string cmd = bin + " merge";
  for (const auto& d : shard_dirs) cmd += " " + d;
  const auto merged = dir / ("merged-" + std::to_string(n));
  CHECK(sh_quiet(cmd + " --out " + merged.string() + " --junit " + (dir / "merged.xml").string()) == 1);  // gamma failed
  const json m = json::parse(slurp(merged / "summary.json"));
  CHECK(comparable(m) == comparable(single));
  CHECK(m["merged"]["shards"] == n);
  CHECK(untimed(slurp(merged / "junit.xml")) == untimed(slurp(dir / "single" / "junit.xml")));
  CHECK(slurp(merged / "junit.xml") == slurp(dir / "merged.xml"));
  // the renamed duplicate and the failure made it through
  CHECK(m["runs"][3]["name"] == "dup");
  CHECK(m["runs"][4]["name"] == "dup-2");
  CHECK(m["failed"] == 1);
  CHECK_FALSE(m["runs"][2]["passed"].get<bool>());

  if (n == 3) {
    // a missing or repeated shard, or a folder that is no batch output, is refused: nothing written
    const auto bad = dir / "bad";
    CHECK(sh_quiet(bin + " merge " + shard_dirs[0] + " " + shard_dirs[1] + " --out " + bad.string()) == 2);
    CHECK(sh_quiet(bin + " merge " + shard_dirs[0] + " " + shard_dirs[0] + " " + shard_dirs[1] + " " + shard_dirs[2] + " --out " + bad.string()) == 2);
    CHECK(sh_quiet(bin + " merge " + shard_dirs[0] + " " + (dir / "nothing").string() + " --out " + bad.string()) == 2);
    CHECK_FALSE(fs::exists(bad / "summary.json"));
    // a bad --shard is an input error
    CHECK(sh_quiet(bin + " batch " + in.string() + " --shard 4/3 --out " + bad.string()) == 2);
    CHECK(sh_quiet(bin + " batch " + in.string() + " --shard x --out " + bad.string()) == 2);
  }
}
