// tests of scenarios/sweep.cpp: --vary parsing, the values each seed draws (deterministic, in range,
// integers where the scenario has one), and a small sweep end to end: variant files that reproduce
// each run, sweep.json with the pass rate and the worst cases.
#include <sys/wait.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <set>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "scenarios/scenario.hpp"
#include "scenarios/sweep.hpp"
#include "cli_fixtures.hpp"

namespace fs = std::filesystem;
using namespace cargotwin::scenarios::testing;
using nlohmann::json;
using nlohmann::ordered_json;
using namespace cargotwin::scenarios;

namespace {

}  // namespace

TEST_CASE("parse_vary: PATH=LO:HI, several paths sharing one value, errors that say what is wrong", "[sweep]") {
  const auto v = parse_vary("/timeline/2/delay=4:9.5");
  CHECK(v.paths == std::vector<std::string>{"/timeline/2/delay"});
  CHECK(v.lo == 4.0);
  CHECK(v.hi == 9.5);
  const auto n = parse_vary("/x=-3:-1");
  CHECK(n.lo == -3.0);
  CHECK(n.hi == -1.0);
  const auto two = parse_vary("/products/0/weight,/expect/4/final/load_kg=50:450");
  CHECK(two.paths == std::vector<std::string>{"/products/0/weight", "/expect/4/final/load_kg"});
  for (const char* bad : {"/a=1", "/a=x:2", "/a=3:1", "a=1:2", "/a=1:2:3", "=1:2", "/a,b=1:2"}) {
    INFO(bad);
    CHECK_THROWS_AS(parse_vary(bad), std::invalid_argument);
  }
}

TEST_CASE("sweep_values: the same seed draws the same values, in range; integers stay integers", "[sweep]") {
  const auto doc = ordered_json::parse(R"({ "a": 1.5, "n": 3, "cfg": {} })");
  const std::vector<VaryDef> vary = {parse_vary("/a=0.5:1.0"), parse_vary("/n=2:5"), parse_vary("/cfg/new=10:20")};
  std::set<std::int64_t> ints;
  for (std::uint64_t seed = 1; seed <= 200; ++seed) {
    const auto v = sweep_values(doc, vary, seed);
    REQUIRE(v.size() == 3);
    CHECK(v == sweep_values(doc, vary, seed));
    CHECK(v[0].get<double>() >= 0.5);
    CHECK(v[0].get<double>() <= 1.0);
    CHECK(std::abs(std::round(v[0].get<double>() * 1e4) - v[0].get<double>() * 1e4) < 1e-6);  // 4 decimals
    REQUIRE(v[1].is_number_integer());
    ints.insert(v[1].get<std::int64_t>());
    CHECK(v[2].get<double>() >= 10.0);
    CHECK(v[2].get<double>() <= 20.0);
  }
  CHECK(ints == std::set<std::int64_t>{2, 3, 4, 5});  // every integer of [LO, HI], nothing else
  CHECK(sweep_values(doc, vary, 1) != sweep_values(doc, vary, 2));
}

TEST_CASE("a sweep end to end: variant files with their seeds and values, sweep.json, worst cases", "[sweep][cli]") {
  const auto dir = scratch("sweep");
  // an idle hold whose LED must stay off, and a sonar fault whose length is varied: a fault of 3 s
  // or more lights the LED (fails the expectation), a shorter one does not
  std::ofstream(dir / "s.json") << R"({ "name": "sw", "seed": 40, "duration_s": 8, "layout": "tf25",
    "timeline": [ { "id": "f1", "at": 0.5, "do": "sonar_fault", "mode": "out_of_range", "duration_s": 1 } ],
    "expect": [ { "message": "led_changed", "count": 0 } ] })";
  const auto out = dir / "out";
  const int rc = sh_quiet(bin + " sweep " + (dir / "s.json").string() + " --runs 6 -j2 --vary /timeline/0/duration_s=1:5 --vary " +
                    "/config/floor_friction=0.6:0.9 --out " + out.string());
  const json s = json::parse(slurp(out / "sweep.json"));
  REQUIRE(s["variants"].size() == 6);
  CHECK(s["base_seed"] == 40);
  std::size_t failed = 0;
  for (std::size_t i = 0; i < 6; ++i) {
    const auto& v = s["variants"][i];
    CHECK(v["seed"] == 40 + i);
    const double d = v["values"]["/timeline/0/duration_s"];
    // the variant file holds exactly what was run
    const auto sc = load_scenario_file(v["file"].get<std::string>());
    CHECK(sc.seed == 40 + i);
    CHECK(sc.timeline[0].duration_s.value() == d);
    CHECK(sc.config.floor_friction == v["values"]["/config/floor_friction"].get<double>());
    // the rule: 3 s of out-of-range readings are a fault
    CHECK(v["passed"].get<bool>() == (d < 2.9));
    if (!v["passed"].get<bool>()) {
      ++failed;
      CHECK_THAT(v["why"].get<std::string>(), Catch::Matchers::Contains("led_changed"));
    }
  }
  CHECK(s["failed"] == failed);
  CHECK(s["pass_rate"].get<double>() == Approx((6.0 - static_cast<double>(failed)) / 6.0).margin(1e-4));
  CHECK(rc == (failed ? 1 : 0));
  // the worst cases: failed first (in index order), then the longest
  REQUIRE(s["worst"].size() == 6);
  for (std::size_t k = 0; k < failed; ++k) CHECK_FALSE(s["worst"][k]["passed"].get<bool>());
  for (std::size_t k = failed; k < 6; ++k) CHECK(s["worst"][k]["passed"].get<bool>());
  // a variant reruns alone to the same end
  const auto& w = s["worst"][0];
  const auto again = dir / "again";
  CHECK(sh_quiet(bin + " run " + w["file"].get<std::string>() + " --quiet --out " + again.string()) == (w["passed"].get<bool>() ? 0 : 1));
  const json rep = json::parse(slurp(again / "report.json"));
  const json first = json::parse(slurp(out / fs::path(w["file"].get<std::string>()).stem() / "report.json"));
  CHECK(rep["state_hash"] == first["state_hash"]);

  SECTION("a PATH that names nothing is an input error, nothing runs") {
    CHECK(sh_quiet(bin + " sweep " + (dir / "s.json").string() + " --runs 2 --vary /timeline/7/delay=1:2 --out " + (dir / "bad").string()) == 2);
    CHECK(sh_quiet(bin + " sweep " + (dir / "s.json").string() + " --runs 2 --vary /timeline/0/duration_s=-5:-1 --out " + (dir / "bad").string()) == 2);
    CHECK_FALSE(fs::exists(dir / "bad" / "summary.json"));
  }
}
