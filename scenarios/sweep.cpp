#include "scenarios/sweep.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

#include "hold/layout.hpp"
#include "scenarios/batch.hpp"
#include "scenarios/fork.hpp"
#include "scenarios/runner.hpp"
#include "scenarios/scenario.hpp"

namespace cargotwin::scenarios {

namespace fs = std::filesystem;
using nlohmann::ordered_json;
using json = nlohmann::ordered_json;  // documents keep their keys in the order written

VaryDef parse_vary(const std::string& text) {
  // PATH=LO:HI; the pointer may itself hold '=' in a key, so split at the last one
  const auto eq = text.rfind('=');
  if (eq == std::string::npos || eq == 0)
    throw std::invalid_argument("--vary " + text + ": expected PATH=LO:HI, e.g. /timeline/2/delay=4:9");
  VaryDef v;
  v.path = text.substr(0, eq);
  for (std::size_t a = 0; a <= v.path.size();) {
    const auto b = std::min(v.path.find(',', a), v.path.size());
    v.paths.push_back(v.path.substr(a, b - a));
    a = b + 1;
  }
  for (const auto& p : v.paths)
    if (p.empty() || p.front() != '/')
      throw std::invalid_argument("--vary " + text + ": each PATH must be a JSON pointer starting with '/', e.g. /timeline/2/delay");
  const std::string range = text.substr(eq + 1);
  const auto colon = range.find(':', range.empty() ? 0 : 1);  // LO may be negative
  try {
    if (colon == std::string::npos) throw std::invalid_argument("");
    std::size_t used = 0;
    v.lo = std::stod(range.substr(0, colon), &used);
    if (used != colon) throw std::invalid_argument("");
    v.hi = std::stod(range.substr(colon + 1), &used);
    if (used != range.size() - colon - 1) throw std::invalid_argument("");
  } catch (const std::exception&) {
    throw std::invalid_argument("--vary " + text + ": expected PATH=LO:HI with numbers LO <= HI, e.g. /config/floor_friction=0.5:1.0");
  }
  if (!(v.lo <= v.hi) || !std::isfinite(v.lo) || !std::isfinite(v.hi))
    throw std::invalid_argument("--vary " + text + ": LO must be <= HI");
  for (const auto& p : v.paths) {
    try {
      (void)json::json_pointer(p);
    } catch (const std::exception& e) {
      throw std::invalid_argument("--vary " + text + ": " + e.what());
    }
  }
  return v;
}

namespace {

std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

bool integral(double x) { return std::floor(x) == x && std::abs(x) < 9e15; }

// "0.1234" -> 0.1234, trailing zeros gone: what the variant file and the table show
std::string text_of(const json& v) {
  if (v.is_number_integer()) return v.dump();
  char b[32];
  std::snprintf(b, sizeof b, "%.4f", v.get<double>());
  std::string s = b;
  while (s.size() > 1 && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  return s;
}

// the value the pointer names must exist, or its deepest existing ancestor be an object to which the
// missing members are added (/config/floor_friction in a scenario without "config")
void check_path(const json& doc, const std::string& path) {
  json::json_pointer p(path);
  if (doc.contains(p)) return;
  while (!p.empty() && !doc.contains(p)) p = p.parent_pointer();
  if (doc.at(p).is_object()) return;
  throw std::invalid_argument("--vary " + path + ": the scenario has nothing there, and " + (p.empty() ? "/" : p.to_string()) +
                              " is not an object a member could be added to (an array index must exist)");
}

// layout and products files, relative to the scenario's folder, made absolute for the variants
void absolute_paths(json& doc, const fs::path& base) {
  if (doc.contains("layout") && doc["layout"].is_string()) {
    const std::string l = doc["layout"];
    if (!hold::is_builtin_layout(l) && fs::path(l).is_relative()) doc["layout"] = fs::absolute(base / l).lexically_normal().string();
  }
  if (doc.contains("products") && doc["products"].is_object() && doc["products"].contains("file") && doc["products"]["file"].is_string()) {
    const std::string f = doc["products"]["file"];
    if (fs::path(f).is_relative()) doc["products"]["file"] = fs::absolute(base / f).lexically_normal().string();
  }
}

}  // namespace

std::vector<json> sweep_values(const json& doc, const std::vector<VaryDef>& vary, std::uint64_t seed) {
  std::mt19937_64 gen(seed);
  std::vector<json> out;
  for (const auto& v : vary) {
    const double u = static_cast<double>(gen() >> 11) * 0x1.0p-53;  // [0, 1), the same on every platform
    const json::json_pointer p(v.paths.front());
    const bool as_int = doc.contains(p) && doc.at(p).is_number_integer() && integral(v.lo) && integral(v.hi);
    if (as_int) {
      const double span = v.hi - v.lo + 1;
      out.emplace_back(static_cast<std::int64_t>(v.lo + std::min(std::floor(u * span), span - 1)));
    } else {
      out.emplace_back(std::round((v.lo + u * (v.hi - v.lo)) * 1e4) / 1e4);
    }
  }
  return out;
}

namespace {

// `doc` (the scenario `sc` as a document) with every timeline action that the variants make take
// effect at other times at the latest of them: the latest `at` when it is timed in all, the longest
// `delay` when all have the same `on` trigger (the same message, the same nth)
template <class Variants>
json latest_times(const json& doc, const ScenarioDef& sc, const Variants& vars) {
  json out = doc;
  for (std::size_t i = 0; i < sc.timeline.size(); ++i) {
    const ActionDef& b = sc.timeline[i];
    double latest = b.at_s ? *b.at_s : b.delay_s;
    bool alike = true, differs = false;
    for (const auto& v : vars) {
      if (v.sc.timeline.size() != sc.timeline.size()) return doc;
      const ActionDef& a = v.sc.timeline[i];
      alike = b.at_s ? a.at_s.has_value() : !a.at_s && a.on == b.on && a.nth == b.nth;
      if (!alike) break;
      const double t = a.at_s ? *a.at_s : a.delay_s;
      differs = differs || t != latest;
      latest = std::max(latest, t);
    }
    if (alike && differs) out["timeline"][i][b.at_s ? "at" : "delay"] = latest;
  }
  return out;
}

}  // namespace

int run_sweep(const SweepOptions& opt) {
  // the scenario, validated as it is
  ScenarioDef sc;
  try {
    sc = load_scenario_file(opt.scenario);
  } catch (const hold::InputError& e) {
    std::fprintf(stderr, "cargotwin sweep: invalid input: %s\n", e.what());
    return 2;
  }
  if (opt.runs < 1) {
    std::fprintf(stderr, "cargotwin sweep: --runs must be >= 1\n");
    return 2;
  }
  json doc = json::parse(slurp(opt.scenario));
  for (const auto& v : opt.vary) {
    try {
      for (const auto& p : v.paths) check_path(doc, p);
    } catch (const std::invalid_argument& e) {
      std::fprintf(stderr, "cargotwin sweep: %s\n", e.what());
      return 2;
    }
  }
  absolute_paths(doc, fs::path(opt.scenario).parent_path());
  const std::uint64_t base = opt.base_seed.value_or(sc.seed);
  const std::string out = opt.out_dir.empty() ? (fs::path("out") / "sweep" / sc.name).string() : opt.out_dir;
  const fs::path vdir = fs::path(out) / "variants";
  fs::remove_all(vdir);
  fs::create_directories(vdir);

  // the variants: written, then validated all before anything runs
  struct Variant {
    std::size_t index;
    std::uint64_t seed;
    std::string name, file;
    std::vector<json> values;
    ScenarioDef sc;  // the file as loaded: once, here (a sweep of 200 spent ~0.3 s loading them again)
  };
  std::vector<Variant> vars;
  const int width = static_cast<int>(std::to_string(opt.runs - 1).size());
  for (int i = 0; i < opt.runs; ++i) {
    Variant v;
    v.index = static_cast<std::size_t>(i);
    const std::uint64_t draw = base + static_cast<std::uint64_t>(i);
    v.seed = opt.same_seed ? base : draw;
    char num[32];
    std::snprintf(num, sizeof num, "%0*d", width, i);
    v.name = sc.name + "-" + num;
    v.values = sweep_values(doc, opt.vary, draw);
    json d = doc;
    std::string said = "sweep variant " + std::to_string(i) + " of " + std::to_string(opt.runs) + " of " + opt.scenario + ": seed " +
                       std::to_string(v.seed) + (opt.same_seed ? " (values drawn with seed " + std::to_string(draw) + ")" : "");
    for (std::size_t k = 0; k < opt.vary.size(); ++k) {
      for (const auto& p : opt.vary[k].paths) d[json::json_pointer(p)] = v.values[k];
      said += "; " + opt.vary[k].path + "=" + text_of(v.values[k]);
    }
    d["name"] = v.name;
    d["seed"] = v.seed;
    d["description"] = said + ". " + sc.description;
    v.file = (vdir / (v.name + ".json")).string();
    write_file_atomic(v.file, d.dump(2) + "\n");
    try {
      v.sc = load_scenario_file(v.file);
    } catch (const hold::InputError& e) {
      std::fprintf(stderr, "cargotwin sweep: variant %d (%s) is not a valid scenario: %s\n", i, said.c_str(), e.what());
      return 2;
    }
    vars.push_back(std::move(v));
  }

  // the base: the scenario as the variants have it (absolute paths, the base seed), with each
  // timeline action that the variants make take effect at other times at the latest of them. A
  // variant forks off just before the earlier of its own version and the base's: with the file's
  // own time (any value, often the range's middle) every later variant would fork there.
  json base_doc = doc;
  base_doc["seed"] = base;
  const std::string base_file = (fs::path(out) / "base.json").string();
  const json latest_doc = latest_times(base_doc, sc, vars);
  write_file_atomic(base_file, latest_doc.dump(2) + "\n");
  ScenarioDef base_sc;
  try {
    base_sc = load_scenario_file(base_file);
  } catch (const hold::InputError&) {
    // the latest times do not fit the file's other parts (an expectation's time, say): its own times
    write_file_atomic(base_file, base_doc.dump(2) + "\n");
    base_sc = load_scenario_file(base_file);
  }
  std::vector<std::string> why_not(vars.size());
  bool all_fork = true;
  for (std::size_t i = 0; i < vars.size(); ++i) {
    why_not[i] = fork_refusal(base_sc, vars[i].sc);
    all_fork = all_fork && why_not[i].empty();
  }
  const bool forking = opt.fork == SweepOptions::Fork::on || (opt.fork == SweepOptions::Fork::automatic && all_fork);

  // run them: as a batch, or forked off the base
  BatchOptions bo;
  for (const auto& v : vars) bo.paths.push_back(v.file);
  bo.out_dir = out;
  bo.jobs = std::max(1, opt.jobs);
  bo.timeout_s = opt.timeout_s;
  bo.self = opt.self;
  bo.progress = true;
  std::vector<ForkOutcome> outcomes(vars.size());
  double base_wall = 0;
  if (forking) {
    ForkSweepOptions fo;
    fo.out_dir = out;
    fo.jobs = bo.jobs;
    fo.timeout_s = opt.timeout_s;
    fo.self = opt.self;
    std::vector<ForkVariant> fv;
    for (auto& v : vars) fv.push_back({v.index, v.file, v.name, (fs::path(out) / v.name).string(), std::move(v.sc)});
    fs::create_directories(out);
    fs::remove(fs::path(out) / "summary.json");
    const auto fr = run_fork_sweep(base_sc, std::move(fv), fo);
    outcomes = fr.outcomes;
    base_wall = fr.base_wall_s;
    const std::size_t bad = write_batch_summary(bo, fr.runs, fr.wall_s, fr.interrupted, fr.runs.size());
    std::size_t forked = 0;
    for (const auto& o : outcomes) forked += o.forked ? 1 : 0;
    std::printf("sweep: %zu runs (%zu forked off the base), %zu passed, %zu failed in %.1f s (-j%d); %s/summary.json\n", fr.runs.size(),
                forked, fr.runs.size() - bad, bad, fr.wall_s, bo.jobs, out.c_str());
  } else {
    for (std::size_t i = 0; i < vars.size(); ++i)
      outcomes[i].why_not = opt.fork == SweepOptions::Fork::off ? "--no-fork" : why_not[i].empty() ? "another variant cannot fork (see its why_not)" : why_not[i];
    const int rc = run_batch(bo);
    if (rc == 2) return 2;
  }
  const auto summary = nlohmann::json::parse(slurp((fs::path(out) / "summary.json").string()));

  // each variant's result, from the batch summary and its report
  ordered_json all = ordered_json::array();
  std::size_t passed = 0;
  for (std::size_t i = 0; i < vars.size(); ++i) {
    const auto& v = vars[i];
    const nlohmann::json& r = summary["runs"][i];
    ordered_json o;
    o["index"] = v.index;
    o["seed"] = v.seed;
    o["file"] = v.file;
    o["values"] = ordered_json::object();
    for (std::size_t k = 0; k < opt.vary.size(); ++k) o["values"][opt.vary[k].path] = v.values[k];
    o["passed"] = r.value("passed", false);
    o["exit_code"] = r.value("exit_code", -1);
    o["sim_time_s"] = r.value("sim_time_s", 0.0);
    o["wall_time_s"] = r.value("wall_time_s", 0.0);
    o["end_reason"] = r.value("end_reason", "");
    o["failed_expectations"] = r.value("failed_expectations", 0);
    o["invariant_violations"] = r.value("invariant_violations", 0);
    // why it failed, in one line: the run's problem, the first failed expectation, or violation
    std::string why = r.value("problem", "");
    const auto rep = fs::path(out) / r.value("name", v.name) / "report.json";
    if (why.empty() && !o["passed"].get<bool>() && fs::exists(rep)) {
      try {
        const auto report = nlohmann::json::parse(slurp(rep.string()));
        if (report.contains("failure")) why = report["failure"];
        for (const auto& e : report["expectations"])
          if (why.empty() && !e.value("passed", true)) why = e.value("text", "") + ": " + e.value("detail", "");
        for (const auto& x : report["invariant_violations"])
          if (why.empty()) why = "invariant: " + x.value("what", "");
      } catch (const std::exception& e) {
        why = std::string("unreadable report: ") + e.what();
      }
    }
    if (!why.empty()) o["why"] = why;
    if (outcomes[i].forked) o["fork"] = {{"t", std::round(outcomes[i].fork_t * 1e6) / 1e6}};
    else o["fork"] = {{"why_not", outcomes[i].why_not}};
    if (o["passed"].get<bool>()) ++passed;
    all.push_back(o);
  }
  // the worst cases: failed first (index order), then the longest in simulated time
  std::vector<std::size_t> order(all.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    const bool fa = !all[a]["passed"].get<bool>(), fb = !all[b]["passed"].get<bool>();
    if (fa != fb) return fa;
    if (fa) return a < b;
    return all[a]["sim_time_s"].get<double>() > all[b]["sim_time_s"].get<double>();
  });
  const std::size_t nworst = std::min(order.size(), static_cast<std::size_t>(std::max(0, opt.worst)));
  ordered_json worst = ordered_json::array();
  for (std::size_t k = 0; k < nworst; ++k) worst.push_back(all[order[k]]);

  const double wall = summary.value("wall_time_s", 0.0);
  ordered_json sj;
  sj["scenario"] = sc.name;
  sj["file"] = opt.scenario;
  sj["runs"] = vars.size();
  sj["base_seed"] = base;
  sj["vary"] = ordered_json::array();
  for (const auto& v : opt.vary) sj["vary"].push_back({{"path", v.path}, {"lo", v.lo}, {"hi", v.hi}});
  // an interrupted sweep (SIGINT / SIGTERM to the batch) says so: its pass rate counts the
  // variants never run as failed, and is not a measurement
  const bool interrupted = summary.value("interrupted", false);
  if (interrupted) sj["interrupted"] = true;
  sj["passed"] = passed;
  sj["failed"] = vars.size() - passed;
  sj["pass_rate"] = std::round(1e4 * static_cast<double>(passed) / static_cast<double>(vars.size())) / 1e4;
  sj["jobs"] = bo.jobs;
  {
    std::size_t forked = 0;
    for (const auto& o : outcomes) forked += o.forked ? 1 : 0;
    sj["fork"] = {{"mode", forking ? "fork" : "scratch"}, {"forked", forked}, {"from_scratch", vars.size() - forked}};
    if (forking) sj["fork"]["base"] = {{"file", base_file}, {"wall_time_s", std::round(base_wall * 1000) / 1000}};
  }
  sj["wall_time_s"] = wall;
  sj["worst"] = worst;
  sj["variants"] = all;
  write_file_atomic((fs::path(out) / "sweep.json").string(), sj.dump(2) + "\n");

  // the table
  std::printf("\nsweep %s%s: %zu runs, %zu passed (%.1f%%), %zu failed, %.1f s wall (-j%d); %s/sweep.json\n", sc.name.c_str(),
              interrupted ? " (interrupted: the variants not run count as failed)" : "", vars.size(),
              passed, 100.0 * static_cast<double>(passed) / static_cast<double>(vars.size()), vars.size() - passed, wall, bo.jobs,
              out.c_str());
  if (nworst) {
    std::printf("worst cases (failed first, then the longest in simulated time):\n");
    std::printf("  %5s %8s %-6s %8s %7s", "#", "seed", "result", "sim_s", "wall_s");
    for (const auto& v : opt.vary) std::printf("  %s", v.path.c_str());
    std::printf("\n");
    for (const auto& w : worst) {
      std::printf("  %5zu %8llu %-6s %8.1f %7.2f", w["index"].get<std::size_t>(), static_cast<unsigned long long>(w["seed"].get<std::uint64_t>()),
                  w["passed"].get<bool>() ? "passed" : "FAILED", w["sim_time_s"].get<double>(), w["wall_time_s"].get<double>());
      for (const auto& v : opt.vary) std::printf("  %*s", static_cast<int>(v.path.size()), text_of(w["values"][v.path]).c_str());
      std::printf("\n");
      if (w.contains("why")) std::printf("        why: %s\n", w["why"].get<std::string>().c_str());
      std::printf("        reproduce: cargotwin run %s   (seed %llu)\n", w["file"].get<std::string>().c_str(),
                  static_cast<unsigned long long>(w["seed"].get<std::uint64_t>()));
    }
  }
  return passed == vars.size() ? 0 : 1;
}

}  // namespace cargotwin::scenarios
