// tests of scenarios/fork.cpp: a whole sweep forked off one base run gives, for every variant, the
// outputs a run of its variant file from t = 0 gives (events.jsonl and trace.csv byte for byte, the
// same state_hash, the report equal but for wall times); variants that cannot fork say why.
#include <catch2/catch.hpp>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "cli_fixtures.hpp"
#include "scenarios/fork.hpp"
#include "scenarios/runner.hpp"
#include "scenarios/scenario.hpp"

namespace fs = std::filesystem;
using namespace cargotwin::scenarios::testing;
using namespace cargotwin::scenarios;
using nlohmann::json;

namespace {

// two loads; a sonar noise fault at a time (`at`, varied) and a wheel slip after the first container
// is stored (`on` movedProduct, at ~40.6 s; its delay varied): the noise draws from the world's
// random generator, the slip changes the robot's drive, so a child that did not continue exactly
// would show it. The base has both late (80 s, 20 s after), so the variants fork at either kind.
const char* scenario_text = R"({ "name": "fk", "seed": 5, "duration_s": 90, "layout": "tf25",
  "products": [ { "productId": 10, "name": "grain", "weight": 120 }, { "productId": 11, "name": "timber", "weight": 95 } ],
  "timeline": [
    { "id": "r1", "at": 1, "do": "request_load", "pid": 10 },
    { "at": 3, "do": "deliver_container", "pid": 10 },
    { "id": "noise", "at": 80, "do": "sonar_fault", "mode": "noise", "sigma_cm": 15, "duration_s": 3 },
    { "id": "slip", "on": "movedProduct", "nth": 1, "delay": 20, "do": "wheel_slip", "wheel": "left", "friction": 0.3, "duration_s": 2 },
    { "id": "r2", "on": "loadedProduct", "nth": 1, "delay": 2, "do": "request_load", "pid": 11 },
    { "on": "loadedProduct", "nth": 1, "delay": 4, "do": "deliver_container", "pid": 11 } ],
  "expect": [ { "request": "r1", "outcome": "loaded" }, { "message": "loadedProduct", "count": 2 } ] })";

json report_without_wall(const fs::path& p) {
  json r = json::parse(slurp(p));
  r.erase("wall_time_s");
  return r;
}

// a forked sweep of `text` (its variants in out/), and the same variant files run from scratch by a
// batch (in ref/): what each test compares
struct SweepAndBatch {
  json sweep;
  fs::path out, ref;
};
SweepAndBatch sweep_and_batch(const std::string& name, const char* text, int runs, const std::string& vary) {
  const auto dir = scratch(name);
  std::ofstream(dir / "s.json") << text;
  SweepAndBatch r{json(), dir / "out", dir / "ref"};
  const int rc = sh_quiet(bin + " sweep " + (dir / "s.json").string() + " --runs " + std::to_string(runs) + " --same-seed --fork -j2 " +
                          vary + " --out " + r.out.string());
  REQUIRE((rc == 0 || rc == 1));
  r.sweep = json::parse(slurp(r.out / "sweep.json"));
  REQUIRE(r.sweep["variants"].size() == static_cast<std::size_t>(runs));
  const int brc = sh_quiet(bin + " batch " + (r.out / "variants").string() + " -j2 --out " + r.ref.string());
  REQUIRE((brc == 0 || brc == 1));
  return r;
}

// a forked variant's outputs (a) against its run from scratch (b): events, trace, and the report but
// for wall times; returns b's report
json check_same_outputs(const fs::path& a, const fs::path& b) {
  REQUIRE(fs::exists(a / "report.json"));
  REQUIRE(fs::exists(b / "report.json"));
  CHECK(slurp(a / "events.jsonl") == slurp(b / "events.jsonl"));
  CHECK(slurp(a / "trace.csv") == slurp(b / "trace.csv"));
  const json ra = report_without_wall(a / "report.json"), rb = report_without_wall(b / "report.json");
  CHECK(ra["state_hash"] == rb["state_hash"]);
  CHECK(ra["end_reason"] == rb["end_reason"]);
  CHECK(ra == rb);
  return rb;
}

}  // namespace

TEST_CASE("a forked sweep: every variant's outputs equal a run of its variant file from t = 0", "[fork][sweep][cli]") {
  const int runs = 10;
  const auto [s, out, ref] = sweep_and_batch("fork-sweep", scenario_text, runs, "--vary /timeline/2/at=45:80 --vary /timeline/3/delay=0.5:20");
  CHECK(s["fork"]["mode"] == "fork");
  CHECK(s["fork"]["forked"] == runs);
  int later = 0, by_message = 0;
  for (const auto& v : s["variants"]) {
    const std::string name = fs::path(v["file"].get<std::string>()).stem().string();
    INFO(name << " " << v.dump());
    REQUIRE(v.contains("fork"));
    REQUIRE(v["fork"].contains("t"));
    // forked just before its first differing action: never after the varied `at`
    CHECK(v["fork"]["t"].get<double>() <= v["values"]["/timeline/2/at"].get<double>() + 1e-9);
    if (v["fork"]["t"].get<double>() > 40.0) ++later;
    if (v["fork"]["t"].get<double>() + 1e-9 < v["values"]["/timeline/2/at"].get<double>()) ++by_message;
    const auto a = out / name, b = ref / name;
    const json rb = check_same_outputs(a, b);
    const json ra = report_without_wall(a / "report.json");
    CHECK(ra["scenario"] == name);
    CHECK(ra["manifest"]["scenario_sha256"] == rb["manifest"]["scenario_sha256"]);
    CHECK(v["passed"] == rb["passed"]);
  }
  CHECK(later == runs);  // each shared 40 s or more of its past with the base
  CHECK(by_message > 0);  // some forked at the slip's `on` trigger, before their noise
  CHECK(by_message < runs);
  // the base ran once, and its file reproduces it
  CHECK(fs::exists(out / "base" / "report.json"));
}

TEST_CASE("a sweep's base has each varied action at the latest time: each variant forks just before its own", "[fork][sweep][cli]") {
  // the file's noise at 50 s and slip 1 s after its trigger, below most of their ranges: a base with
  // them there would fork every later variant at the earlier of them. The base has each at the
  // latest variant's time instead, and forks each variant just before its own first one
  json doc = json::parse(scenario_text);
  doc["timeline"][2]["at"] = 50;
  doc["timeline"][3]["delay"] = 1;
  const int runs = 6;
  const auto [s, out, ref] = sweep_and_batch("fork-latest", doc.dump().c_str(), runs, "--vary /timeline/2/at=45:80 --vary /timeline/3/delay=0.5:20");
  CHECK(s["fork"]["forked"] == runs);
  double latest_at = 50, latest_delay = 1;
  for (const auto& v : s["variants"]) {
    latest_at = std::max(latest_at, v["values"]["/timeline/2/at"].get<double>());
    latest_delay = std::max(latest_delay, v["values"]["/timeline/3/delay"].get<double>());
  }
  const json base = json::parse(slurp(out / "base.json"));
  CHECK(base["timeline"][2]["at"].get<double>() == latest_at);
  CHECK(base["timeline"][3]["delay"].get<double>() == latest_delay);
  CHECK(latest_at > 60);  // the draws reach well past the file's times
  CHECK(latest_delay > 10);
  for (const auto& v : s["variants"]) {
    const std::string name = fs::path(v["file"].get<std::string>()).stem().string();
    INFO(name << " " << v.dump());
    REQUIRE(v["fork"].contains("t"));
    // the slip's trigger, as the run from t = 0 logged it
    double moved = -1;
    std::ifstream ev(ref / name / "events.jsonl");
    for (std::string line; moved < 0 && std::getline(ev, line);)
      if (const json e = json::parse(line); e.value("id", "") == "movedProduct") moved = e["t"].get<double>();
    REQUIRE(moved > 0);
    const double at = v["values"]["/timeline/2/at"].get<double>(), delay = v["values"]["/timeline/3/delay"].get<double>();
    const double own = std::min(at, moved + delay), t = v["fork"]["t"].get<double>();
    // at the first controller tick (every 5 physics steps of 1/240 s) at or after its own first
    // time, or at the base's end for a variant that is the base (the latest of both)
    if (at == latest_at && delay == latest_delay) CHECK(t >= own - 1e-9);
    else CHECK((t >= own - 1e-9 && t < own + 5.0 / 240 + 1e-9));
    check_same_outputs(out / name, ref / name);
  }
}

namespace {

// a crate on the way to the IOPort as the robot sets off, for a varied while (the six drawn with
// seeds 1..6: 1.4 s, then 4.1 to 6.4 s; the catalog's 2.5 s is waited out, 3.6 s is not): a short
// one the robot waits out, a long one fails the request (path_blocked_to_ioport, for good). r2
// comes only after a stored container: a passed variant ends idle, a failed one (its timeline
// never spent) ends quiet_after_failure, the same in a forked run and one from t = 0
const char* blocked_text = R"({ "name": "fq", "seed": 1, "duration_s": 120, "layout": "tf25",
  "products": [ { "productId": 31, "name": "pallet-31", "weight": 120 } ],
  "timeline": [
    { "id": "r1", "at": 0.5, "do": "request_load", "pid": 31 },
    { "id": "d1", "at": 0.5, "do": "deliver_container", "pid": 31 },
    { "id": "b1", "on": "move_product", "delay": 0.5, "do": "block_cell", "cell": [0, 2], "duration_s": 2.5 },
    { "id": "r2", "on": "movedProduct", "nth": 1, "delay": 1, "do": "request_load", "pid": 77 } ],
  "expect": [ { "request": "r1", "outcome": "loaded", "slot": "SLOT1" }, { "request": "r2", "outcome": "rejected" } ] })";

}  // namespace

TEST_CASE("a forked sweep whose failed variants end quiet_after_failure: each equals its variant run from t = 0", "[fork][sweep][cli]") {
  const int runs = 6;
  const auto [s, out, ref] = sweep_and_batch("fork-quiet", blocked_text, runs, "--vary /timeline/2/duration_s=0.5:7");
  CHECK(s["fork"]["forked"] == runs);
  int quiet = 0, passed = 0, with_evidence = 0;
  for (const auto& v : s["variants"]) {
    const std::string name = fs::path(v["file"].get<std::string>()).stem().string();
    INFO(name << " " << v.dump());
    const auto a = out / name, b = ref / name;
    const json rb = check_same_outputs(a, b);
    // the failure evidence too, byte for byte: a forked child draws it with the renderer the base
    // made before forking (Media::prepare_fork), a run from t = 0 with a renderer of its own
    const bool ea = fs::exists(a / "evidence" / "index.txt"), eb = fs::exists(b / "evidence" / "index.txt");
    CHECK(ea == eb);
    if (ea && eb) {
      ++with_evidence;
      CHECK(slurp(a / "evidence" / "index.txt") == slurp(b / "evidence" / "index.txt"));
      for (const auto& f : fs::directory_iterator(b / "evidence")) {
        INFO(f.path().filename());
        CHECK(slurp(f.path()) == slurp(a / "evidence" / f.path().filename()));
      }
    }
    if (rb["end_reason"] == "quiet_after_failure") {
      ++quiet;
      CHECK_FALSE(rb["passed"].get<bool>());
      CHECK(rb["sim_time_s"].get<double>() < 60);
    }
    if (rb["passed"].get<bool>()) ++passed;
  }
  CHECK(quiet > 0);   // some waited too long and failed
  CHECK(passed > 0);  // some waited the crate out
  // without OSMesa or ffmpeg there is less evidence, the same both ways; CI has both
  if (std::getenv("CI")) CHECK(with_evidence == runs - passed);
}

TEST_CASE("a sweep whose variants differ from t = 0 runs them from scratch and says why", "[fork][sweep][cli]") {
  const auto dir = scratch("fork-refused");
  std::ofstream(dir / "s.json") << scenario_text;
  SECTION("--fork with a varied config: each variant from scratch, the reason in sweep.json") {
    const auto out = dir / "out";
    sh_quiet(bin + " sweep " + (dir / "s.json").string() + " --runs 2 --same-seed --fork -j2 --vary /config/floor_friction=0.7:0.9 --out " +
             out.string());
    const json s = json::parse(slurp(out / "sweep.json"));
    REQUIRE(s["variants"].size() == 2);
    CHECK(s["fork"]["forked"] == 0);
    for (const auto& v : s["variants"]) {
      REQUIRE(v["fork"].contains("why_not"));
      CHECK(v["fork"]["why_not"].get<std::string>().find("\"config\"") != std::string::npos);
      CHECK(fs::exists(out / fs::path(v["file"].get<std::string>()).stem() / "report.json"));
    }
  }
  SECTION("seeds per variant (no --same-seed): the default is from scratch, the seed named") {
    const auto out = dir / "out2";
    sh_quiet(bin + " sweep " + (dir / "s.json").string() + " --runs 2 -j2 --vary /timeline/2/at=2:30 --out " + out.string());
    const json s = json::parse(slurp(out / "sweep.json"));
    CHECK(s["fork"]["mode"] == "scratch");
    // variant 0 has the base seed itself and could fork; variant 1 cannot, and so none does
    CHECK(s["variants"][0]["fork"]["why_not"].get<std::string>().find("another variant cannot fork") != std::string::npos);
    CHECK(s["variants"][1]["fork"]["why_not"].get<std::string>().find("seed") != std::string::npos);
  }
}

TEST_CASE("fork_refusal and differing_actions: what acts from t = 0, and which actions differ", "[fork]") {
  const json base = json::parse(scenario_text);
  const auto b = parse_scenario(base, "<base>");
  json v = base;
  v["name"] = "other";
  v["description"] = "another text";
  v["timeline"][2]["at"] = 82;
  v["expect"][1]["message"] = "slot_changed";
  const auto sv = parse_scenario(v, "<v>");
  CHECK(fork_refusal(b, sv).empty());
  CHECK(differing_actions(b, sv) == std::vector<std::size_t>{2});
  json seed = v;
  seed["seed"] = 6;
  CHECK(fork_refusal(b, parse_scenario(seed, "<v>")).find("seed") != std::string::npos);
  json dur = v;
  dur["duration_s"] = 85;
  CHECK(fork_refusal(b, parse_scenario(dur, "<v>")).find("duration_s") != std::string::npos);
  json prod = v;
  prod["products"][0]["weight"] = 121;
  CHECK(fork_refusal(b, parse_scenario(prod, "<v>")).find("products") != std::string::npos);
  json more = v;
  more["timeline"].push_back(json::parse(R"({ "at": 20, "do": "remove_container" })"));
  CHECK(fork_refusal(b, parse_scenario(more, "<v>")).find("timeline has 7 actions") != std::string::npos);
}

TEST_CASE("Run::rebase refuses a variant whose differing action has fired, or would have", "[fork]") {
  json base = json::parse(scenario_text);
  base["timeline"][2]["at"] = 8;
  const auto b = parse_scenario(base, "<base>");
  json v = base;
  v["name"] = "later";
  v["timeline"][2]["at"] = 12;
  const auto later = parse_scenario(v, "<later>");
  v["timeline"][2]["at"] = 7;
  const auto sooner = parse_scenario(v, "<sooner>");
  json cfg = base;
  cfg["config"] = {{"floor_friction", 0.7}};
  const auto other = parse_scenario(cfg, "<cfg>");

  Run run(b);
  while (run.time() < 5.0) run.step();
  CHECK_THROWS_AS(run.rebase(other), std::invalid_argument);  // acts from t = 0
  Run run2(b);
  while (run2.time() < 10.0) run2.step();
  CHECK_THROWS_AS(run2.rebase(later), std::invalid_argument);   // the base's noise fired at 8
  Run run3(b);
  while (run3.time() < 7.5) run3.step();
  REQUIRE_NOTHROW(run3.rebase(later));
  while (run3.step()) {
  }
  const auto r3 = run3.finish();
  // the same as a run of the variant from t = 0
  const auto r = run_scenario(later);
  CHECK(events_jsonl(r3.record) == events_jsonl(r.record));
  CHECK(r3.state_hash == r.state_hash);
  CHECK(report_json(later, r3).find("\"scenario\": \"later\"") != std::string::npos);
  Run run4(b);
  while (run4.time() < 7.5) run4.step();
  CHECK_THROWS_AS(run4.rebase(sooner), std::invalid_argument);  // its noise would have come at 7
}

TEST_CASE("Run::rebase refuses a variant that a run from t = 0 could have ended quiet_after_failure already", "[fork]") {
  // the crate stays 9 s: r1 fails at ~9 s and the robot stands at HOME from then on. The base
  // expects that (it has not failed, and runs on); its ticks at 20 and 25 s are quiet ones
  json base = json::parse(blocked_text);
  base["timeline"][2]["duration_s"] = 9;
  base["expect"] = json::array({{{"request", "r1"}, {"outcome", "failed"}, {"reason", "path_blocked_to_ioport"}}});
  json v = base;
  v["name"] = "strict";
  v["expect"] = json::array({{{"request", "r1"}, {"outcome", "loaded"}}});
  const auto b = parse_scenario(base, "<base>"), strict = parse_scenario(v, "<strict>");
  // from t = 0 the strict one has failed for good and ends at a quiet tick before 26 s
  const auto alone = run_scenario(strict);
  CHECK(alone.record.end_reason == EndReason::quiet_after_failure);
  CHECK(alone.record.sim_time_s < 26);
  Run run(b);
  while (run.time() < 26.0 && run.step()) {
  }
  REQUIRE_FALSE(run.done());
  CHECK_THROWS_AS(run.rebase(strict), std::invalid_argument);
  // the base's own timeline and expectations under another name decided at those ticks as the base
  // did: it forks
  json same = base;
  same["name"] = "same";
  REQUIRE_NOTHROW(run.rebase(parse_scenario(same, "<same>")));

  // with an `at` action of its own still to come its timeline was not waiting at those ticks: it
  // forks, and ends as the run from t = 0 does
  base["timeline"].push_back({{"id", "late"}, {"at", 60}, {"do", "request_load"}, {"pid", 77}});
  v["timeline"] = base["timeline"];
  v["timeline"][4]["at"] = 70;
  const auto b2 = parse_scenario(base, "<base2>"), strict2 = parse_scenario(v, "<strict2>");
  Run run2(b2);
  while (run2.time() < 26.0 && run2.step()) {
  }
  REQUIRE_NOTHROW(run2.rebase(strict2));
  while (run2.step()) {
  }
  const auto r2 = run2.finish();
  const auto r = run_scenario(strict2);
  CHECK(r.record.end_reason == EndReason::quiet_after_failure);
  CHECK(r2.record.end_reason == r.record.end_reason);
  CHECK(r2.record.sim_time_s == r.record.sim_time_s);
  CHECK(events_jsonl(r2.record) == events_jsonl(r.record));
  CHECK(r2.state_hash == r.state_hash);
}
