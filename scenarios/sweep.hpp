#pragma once
// `cargotwin sweep`: one scenario, N seeded variants with randomized parameters, run like a batch
// (each variant in its own process, -j at a time), then a summary of the pass rate and the worst cases.
//
// inputs : SweepOptions: the scenario file, runs N, the --vary list (JSON pointer PATH, LO, HI), the
//          base seed (default: the scenario's seed), jobs, out dir, per-run wall-clock limit.
// outputs: DIR/variants/<name>-<i>.json  the scenario as run: seed = base + i, each varied value
//                                        written at its PATH, the description saying which; so
//                                        `cargotwin run DIR/variants/<name>-<i>.json` reproduces it
//          DIR/<name>-<i>/               each run's outputs (as batch)
//          DIR/summary.json, junit.xml   as batch
//          DIR/sweep.json                scenario, runs, base seed, vary, pass rate, wall time, every
//                                        variant (index, seed, values, result) and the worst cases:
//                                        the failed ones first (in index order), then the passed ones
//                                        longest in simulated time first
//          stdout: the same as a table, with the command that reproduces each worst case.
// fork   : with --fork (the default when every variant can fork) the base (DIR/base.json, outputs in
//          DIR/base/) runs once and each variant is forked off it just before its first differing
//          timeline action takes effect (scenarios/fork.hpp); its outputs are those of
//          `cargotwin run` of its variant file but for wall times. sweep.json says per variant
//          "fork": {"t": the simulated time it was forked at} or {"why_not": why it ran from scratch}.
//          Variants can fork only when they share the seed: --same-seed.
// rules  : variant i (0-based) has seed base + i (--same-seed: the base seed; the values are drawn
//          with base + i all the same). For it a std::mt19937_64 is seeded with that seed,
//          and each --vary, in the order given, draws u = (next() >> 11) * 2^-53 in [0, 1):
//          value = LO + u * (HI - LO), rounded to 4 decimals; when the scenario's value at PATH is
//          an integer and LO and HI are integers, value = LO + floor(u * (HI - LO + 1)) instead.
//          PATH is a JSON pointer (RFC 6901) to an existing value, or to a new member under the deepest
//          existing object on its way (e.g. /config/floor_friction in a scenario without "config");
//          an array index must exist. Several pointers joined by ',' share one drawn value (a payload
//          weight and the final load_kg that expects it: /products/0/weight,/expect/5/final/load_kg);
//          the first one decides whether it is an integer. Paths to a layout or products file inside
//          the scenario are made absolute in the variants.
// fails  : an unreadable or invalid scenario, a malformed --vary, a PATH that names nothing, or a
//          variant that does not validate (the message names the variant and the value): exit 2,
//          nothing is run. Otherwise 0 when every variant passed, 1 when some failed.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace cargotwin::scenarios {

struct VaryDef {
  std::string path;                 // as given: one JSON pointer, or several joined by ','
  std::vector<std::string> paths;   // the pointers: all get the same drawn value
  double lo = 0, hi = 0;
};

// "PATH=LO:HI" or "PATH1,PATH2=LO:HI" -> VaryDef; throws std::invalid_argument naming what is wrong
VaryDef parse_vary(const std::string& text);

struct SweepOptions {
  std::string scenario;        // the scenario file
  int runs = 10;
  std::vector<VaryDef> vary;
  std::optional<std::uint64_t> base_seed;  // default: the scenario's seed
  int jobs = 1;
  std::string out_dir;         // default out/sweep/<name>
  double timeout_s = 600;
  std::string self;            // the cargotwin executable
  int worst = 10;              // how many worst cases to list
  // fork (scenarios/fork.hpp): the base runs once and each variant is forked off it where their
  // pasts part. automatic: when every variant can fork, else all from scratch; on: the ones that
  // can fork do, the others run from scratch; off: all from scratch (as before forks existed)
  enum class Fork { automatic, on, off } fork = Fork::automatic;
  // every variant keeps the base seed (the values are still drawn with seed base + i): a seed
  // acts from t = 0, so variants of different seeds cannot share a past
  bool same_seed = false;
};

// the value variant `seed` gets for each vary (in order), as written into its document: exposed for tests
std::vector<nlohmann::ordered_json> sweep_values(const nlohmann::ordered_json& doc, const std::vector<VaryDef>& vary,
                                                 std::uint64_t seed);

int run_sweep(const SweepOptions& opt);

}  // namespace cargotwin::scenarios
