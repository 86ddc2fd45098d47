// Tests for sim/sweep.cc: overrides and their messages, plans and flags, the episode pool with
// made-up reports (rows byte-identical whatever --jobs and sharding), error rows, merging, and
// the process runner (with /bin/sh standing in for `twinpick run`).
#include "sim/sweep.h"

#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "sim/scenario.h"
#include "tests/support/temp_dir.h"

namespace twinpick::sim {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;

// line numbers matter: the messages below name them
constexpr const char* kBase = R"(name: "base"
seed: 4
parcels:
  count: 6
cameras:
  - name: top
    kind: fixed
    pose: {position: [0.5, 0, 1.2], look_at: [0.5, 0, 0], up: [1, 0, 0]}
  - name: pair
    kind: stereo
    baseline: 0.1
    pose: {position: [0.5, 0.06, 1.1], look_at: [0.5, 0.06, 0], up: [1, 0, 0]}
)";

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::size_t count_lines(const std::string& text) {
  return static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
}

// what() of the E that `f` throws ("" when it throws nothing)
template <class E, class F>
std::string message_of(F&& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "";
}

std::vector<std::string> override_errors(
    const std::vector<std::pair<std::string, std::string>>& sets) {
  try {
    apply_overrides(kBase, sets, "base.yaml");
  } catch (const ScenarioError& e) {
    return e.messages();
  }
  return {};
}

bool starts_with(const std::string& s, const std::string& prefix) {
  return s.compare(0, prefix.size(), prefix) == 0;
}

// a sweep request on kBase, written to `dir`
SweepRequest request_in(const TempDir& dir, const std::string& seeds,
                        const std::vector<std::string>& sets, const std::string& shard = "") {
  SweepRequest r;
  r.scenario_file = testing::write_file(dir, "base.yaml", kBase);
  r.seeds = seeds;
  r.sets = sets;
  r.shard = shard;
  return r;
}

// A report made up from the episode's scenario, deterministic in its seed and set values; the
// wall-clock figures are not (they must stay out of the rows).
nlohmann::json fake_report(const Scenario& s) {
  const int total = s.parcels.count;
  const int sorted = total - static_cast<int>(s.seed % 3);
  const bool mono = s.perception.pipeline == "mono_plane";
  const double cycle = 3.0 + 0.1 * static_cast<double>(s.seed) + (mono ? 0.5 : 0.0);
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  nlohmann::json summary = nlohmann::json::object();
  for (const std::string& k : summary_keys()) summary[k] = nullptr;
  summary["parcels_total"] = total;
  summary["sorted"] = sorted;
  summary["left"] = total - sorted;
  summary["sorted_fraction"] = static_cast<double>(sorted) / total;
  summary["cycle_mean_s"] = cycle;
  summary["picks_per_hour"] = 3600.0 / cycle;
  summary["centre_error_median_mm"] =
      s.seed % 4 == 0 ? nlohmann::json() : nlohmann::json(1.0 / 3.0 + 0.1 * (s.seed % 7));
  summary["wall_time_s"] = wall;
  summary["real_time_factor"] = wall / 7.0;
  summary["perception_wall_ms_mean"] = wall * 1e-3;
  return {{"schema", "twinpick.episode/1"},
          {"scenario", {{"name", s.name}, {"seed", s.seed}}},
          {"result",
           {{"passed", sorted == total},
            {"stop_reason", sorted == total ? "table_clear" : "attempt_budget"},
            {"message", sorted == total ? "" : "gave up, \"twice\""}}},
          {"summary", summary},
          {"parcels", nlohmann::json::array()}};
}

// the fake report, after a few milliseconds that depend on the seed (so that episodes finish
// out of order with several jobs)
nlohmann::json slow_fake_runner(const std::string& scenario_path, const std::string&) {
  const Scenario s = load_scenario(scenario_path);
  std::this_thread::sleep_for(std::chrono::milliseconds((s.seed * 7) % 5));
  return fake_report(s);
}

SweepResult sweep_into(const SweepPlan& plan, const fs::path& out, int jobs,
                       const EpisodeRunner& runner = slow_fake_runner) {
  SweepOptions o;
  o.out_dir = out.string();
  o.jobs = jobs;
  return run_sweep(plan, runner, o);
}

// ---- overrides -----------------------------------------------------------------------------

TEST_CASE("overrides set keys by path, create missing mappings and keep quoted strings quoted",
          "[sweep]") {
  const std::string text = apply_overrides(kBase,
                                           {{"parcels.count", "3"},
                                            {"perception.pipeline", "mono_plane"},
                                            {"cameras[1].noise_sigma", "2.5"},
                                            {"parcels.size.x", "[0.1, 0.3]"},
                                            {"name", "\"42\""}},
                                           "base.yaml");
  const Scenario s = parse_scenario(text, "t.yaml");
  CHECK(s.parcels.count == 3);
  CHECK(s.perception.pipeline == "mono_plane");
  REQUIRE(s.cameras.size() == 2);
  CHECK(s.cameras[0].name == "top");
  CHECK(s.cameras[1].noise_sigma == 2.5);
  CHECK(s.cameras[1].baseline == 0.1);
  CHECK(s.parcels.size.x == Range{0.1, 0.3});
  CHECK(s.parcels.size.y == Range{0.06, 0.15});  // the rest of the mapping keeps its defaults
  CHECK(s.name == "42");
  CHECK(s.seed == 4);

  // no overrides: the file as it is
  CHECK(to_yaml(parse_scenario(apply_overrides(kBase, {}, "base.yaml"), "t.yaml")) ==
        to_yaml(parse_scenario(kBase, "base.yaml")));
}

TEST_CASE("a list the file leaves out is written out with its defaults before an index",
          "[sweep]") {
  const Scenario defaults = default_scenario();
  const std::string text =
      apply_overrides("parcels:\n  count: 2\n", {{"cameras[1].noise_sigma", "2"}}, "short.yaml");
  const Scenario s = parse_scenario(text, "t.yaml");
  REQUIRE(s.cameras.size() == defaults.cameras.size());
  CHECK(s.cameras[0] == defaults.cameras[0]);
  CHECK(s.cameras[1].name == defaults.cameras[1].name);
  CHECK(s.cameras[1].noise_sigma == 2.0);
  CHECK(s.parcels.count == 2);
  // an empty file is the default scenario
  CHECK(parse_scenario(apply_overrides("", {{"seed", "9"}}, "empty.yaml"), "t.yaml").seed == 9);
}

TEST_CASE("override problems name the --set key, or the file's line for a problem it causes",
          "[sweep]") {
  SECTION("an unknown key") {
    const auto e = override_errors({{"parcels.cont", "3"}});
    REQUIRE(e.size() == 1);
    CHECK(starts_with(e[0], "--set parcels.cont=3: unknown key 'cont' (known: count,"));
  }
  SECTION("a value the field refuses, and a quoted number (a string)") {
    auto e = override_errors({{"parcels.count", "many"}});
    REQUIRE(e.size() == 1);
    CHECK(starts_with(e[0], "--set parcels.count=many: "));
    CHECK(e[0].find("<overrides>") == std::string::npos);
    e = override_errors({{"parcels.count", "\"3\""}});
    REQUIRE(e.size() == 1);
    CHECK(starts_with(e[0], "--set parcels.count=\"3\": "));
  }
  SECTION("an index past the end of a list") {
    CHECK(override_errors({{"cameras[2].fovy", "30"}}) ==
          std::vector<std::string>{
              "--set cameras[2].fovy=30: cameras has 2 entries (cameras[0] to cameras[1])"});
  }
  SECTION("a key through a value") {
    CHECK(override_errors({{"parcels.count.x", "1"}}) ==
          std::vector<std::string>{
              "--set parcels.count.x=1: parcels.count is the value '6', not a mapping"});
  }
  SECTION("not a key, not YAML") {
    auto e = override_errors({{"parcels..count", "1"}});
    REQUIRE(e.size() == 1);
    CHECK(starts_with(e[0], "--set parcels..count=1: 'parcels..count' is not a key"));
    e = override_errors({{"parcels.size.x", "[0.1"}});
    REQUIRE(e.size() == 1);
    CHECK(starts_with(e[0], "--set parcels.size.x=[0.1: the value is not valid YAML"));
  }
  SECTION("a problem the override causes elsewhere: the file's line, and the override") {
    CHECK(override_errors({{"cameras[1].kind", "fixed"}}) ==
          std::vector<std::string>{
              "base.yaml:11: cameras[1].baseline: only for stereo cameras (kind is fixed) "
              "(with --set cameras[1].kind=fixed)"});
  }
  SECTION("a problem of the file itself keeps its own line") {
    const std::string bad = "seed: 1\nparcels:\n  count: -1\n";
    const std::string m = message_of<ScenarioError>([&] {
      apply_overrides(bad, {{"perception.pipeline", "qr"}}, "bad.yaml");
    });
    CHECK(starts_with(m, "bad.yaml:3: parcels.count: "));
  }
}

// ---- plans and flags -----------------------------------------------------------------------

TEST_CASE("a plan: seeds outermost, then the sets in order, the last one fastest", "[sweep]") {
  TempDir dir("sweep_plan");
  const SweepPlan plan = plan_sweep(request_in(
      dir, "3:5",
      {"perception.pipeline=stereo_quad,mono_plane", "parcels.size.x=[0.08, 0.2],[0.1, 0.3]"}));
  CHECK(plan.scenario_name == "base");
  CHECK(plan.fingerprint.size() == 16);
  REQUIRE(plan.sets.size() == 2);
  CHECK(plan.sets[1].values == std::vector<std::string>{"[0.08, 0.2]", "[0.1, 0.3]"});
  REQUIRE(plan.episodes() == 12);
  const auto e = [&](std::size_t k) { return plan_episode(plan, k); };
  CHECK(e(0).seed == 3);
  CHECK(e(0).values == std::vector<std::string>{"stereo_quad", "[0.08, 0.2]"});
  CHECK(e(1).values == std::vector<std::string>{"stereo_quad", "[0.1, 0.3]"});
  CHECK(e(2).values == std::vector<std::string>{"mono_plane", "[0.08, 0.2]"});
  CHECK(e(4).seed == 4);
  CHECK(e(11).seed == 5);
  CHECK(e(11).values == std::vector<std::string>{"mono_plane", "[0.1, 0.3]"});
  CHECK(e(7).id == "e0007");
  CHECK(episode_id(12345) == "e12345");
  CHECK_THROWS_AS(e(12), std::out_of_range);

  const Scenario s = parse_scenario(resolve_episode(plan, e(3)), "t.yaml");
  CHECK(s.seed == 3);
  CHECK(s.perception.pipeline == "mono_plane");
  CHECK(s.parcels.size.x == Range{0.1, 0.3});

  // a shard: every N-th episode from i
  SweepRequest r = request_in(
      dir, "3:5", {"perception.pipeline=stereo_quad,mono_plane", "parcels.count=1,2"}, "1/3");
  std::vector<std::size_t> indices;
  for (const auto& x : shard_episodes(plan_sweep(r))) indices.push_back(x.index);
  CHECK(indices == std::vector<std::size_t>{1, 4, 7, 10});

  // no --seeds: the scenario's own seed
  const SweepPlan one = plan_sweep(request_in(dir, "", {}));
  CHECK(one.episodes() == 1);
  CHECK(plan_episode(one, 0).seed == 4);
  CHECK(plan_sweep(request_in(dir, "7", {})).seed_first == 7);
}

TEST_CASE("bad --seeds, --shard and --set are refused, naming the flag", "[sweep]") {
  TempDir dir("sweep_flags");
  const auto plan_error = [&](const std::string& seeds, const std::vector<std::string>& sets,
                              const std::string& shard = "") {
    return message_of<SweepError>([&] { plan_sweep(request_in(dir, seeds, sets, shard)); });
  };
  CHECK(starts_with(plan_error("5:3", {}), "--seeds 5:3: A > B"));
  CHECK(starts_with(plan_error("-1:3", {}), "--seeds -1:3: expected A:B"));
  CHECK(starts_with(plan_error("1-3", {}), "--seeds 1-3: expected A:B"));
  CHECK(starts_with(plan_error("0:2000000", {}), "--seeds/--set: more than 1000000 episodes"));
  for (const char* shard : {"2/2", "1", "0/0", "-1/2", "a/b"}) {
    INFO(shard);
    CHECK(
        starts_with(plan_error("", {}, shard), std::string("--shard ") + shard + ": expected i/N"));
  }
  CHECK(starts_with(plan_error("", {"perception.pipeline"}),
                    "--set perception.pipeline: expected key=value"));
  CHECK(starts_with(plan_error("", {"parcels.count=1,,2"}),
                    "--set parcels.count=1,,2: value 2 is empty"));
  CHECK(starts_with(plan_error("", {"parcels.count=1,1"}),
                    "--set parcels.count=1,1: value '1' is given twice"));
  CHECK(starts_with(plan_error("", {"seed=1,2"}), "--set seed=1,2: vary the seed with --seeds"));
  CHECK(starts_with(plan_error("", {"parcels.size.x=[0.1, 0.2"}),
                    "--set parcels.size.x=[0.1, 0.2: unbalanced"));
  CHECK(plan_error("", {"parcels.count=1", "parcels.count=2"}) ==
        "--set parcels.count: given twice");
  CHECK(starts_with(plan_error("", {"parcels.size=~", "parcels.size.x=[0.1, 0.2]"}),
                    "--set parcels.size.x: overlaps --set parcels.size"));

  // the values are checked against the scenario before anything runs
  const auto scenario_error = [&](const std::vector<std::string>& sets) {
    return message_of<ScenarioError>([&] { plan_sweep(request_in(dir, "1:2", sets)); });
  };
  CHECK(
      starts_with(scenario_error({"parcels.cont=3"}), "--set parcels.cont=3: unknown key 'cont'"));
  CHECK(starts_with(scenario_error({"perception.pipeline=qr", "parcels.count=3,many"}),
                    "--set parcels.count=many: "));
  const SweepRequest r = request_in(dir, "1:2", {});
  CHECK(scenario_error({"cameras[1].kind=fixed"}) ==
        r.scenario_file +
            ":11: cameras[1].baseline: only for stereo cameras (kind is fixed) (with --set "
            "cameras[1].kind=fixed)");
  SweepRequest missing;
  missing.scenario_file = (dir.path() / "nope.yaml").string();
  CHECK(message_of<ScenarioError>([&] { plan_sweep(missing); }) ==
        missing.scenario_file + ": cannot open scenario file");
}

// ---- running -------------------------------------------------------------------------------

TEST_CASE("rows are byte-identical whatever --jobs and however the plan is sharded", "[sweep]") {
  TempDir dir("sweep_rows");
  const auto request = [&](const std::string& shard) {
    return request_in(dir, "1:6",
                      {"parcels.count=4,5", "perception.pipeline=stereo_quad,mono_plane"}, shard);
  };
  const SweepPlan plan = plan_sweep(request(""));
  REQUIRE(plan.episodes() == 24);
  const SweepResult one = sweep_into(plan, dir.path() / "jobs1", 1);
  const SweepResult four = sweep_into(plan, dir.path() / "jobs4", 4);
  sweep_into(plan_sweep(request("0/2")), dir.path() / "shard0", 3);
  sweep_into(plan_sweep(request("1/2")), dir.path() / "shard1", 2);
  const MergeResult merged =
      merge_sweeps((dir.path() / "merged").string(),
                   {(dir.path() / "shard1").string(), (dir.path() / "shard0").string()});

  for (const char* file : {"rows.csv", "rows.json"}) {
    INFO(file);
    const std::string a = slurp(dir.path() / "jobs1" / file);
    CHECK(count_lines(a) == (std::string(file) == "rows.csv" ? 25u : 26u));
    CHECK(a == slurp(dir.path() / "jobs4" / file));
    CHECK(a == slurp(dir.path() / "merged" / file));
  }
  CHECK(one.rows.size() == 24);
  CHECK(one.passed + one.failed == 24);
  CHECK(one.errors == 0);
  CHECK(one.passed == 8);  // seed % 3 == 0
  CHECK(four.aggregate == one.aggregate);
  CHECK(merged.aggregate == one.aggregate);
  CHECK(merged.episodes == 24);
  CHECK(merged.passed == one.passed);

  // the columns: no wall-clock figure in the rows; those are in timing.csv
  const std::string csv = slurp(dir.path() / "jobs1" / "rows.csv");
  const std::string header = csv.substr(0, csv.find('\n'));
  CHECK(starts_with(header,
                    "index,id,seed,parcels.count,perception.pipeline,status,passed,stop_reason,"
                    "parcels_total,parcels_off_table,sorted,mis_sorted,dropped,left,sorted_fraction,"));
  CHECK(header.find("wall") == std::string::npos);
  CHECK(header.find("real_time_factor") == std::string::npos);
  CHECK(header.substr(header.size() - 8) == ",message");
  const std::string timing = slurp(dir.path() / "jobs1" / "timing.csv");
  CHECK(starts_with(timing,
                    "index,id,episode_wall_s,wall_time_s,real_time_factor,"
                    "perception_wall_ms_mean,planning_wall_ms_mean\n"));
  CHECK(count_lines(timing) == 25);
  CHECK(count_lines(slurp(dir.path() / "merged" / "timing.csv")) == 25);

  // the values, by row
  const nlohmann::json rows = nlohmann::json::parse(slurp(dir.path() / "jobs1" / "rows.json"));
  REQUIRE(rows.size() == 24);
  for (std::size_t k = 0; k < rows.size(); ++k) CHECK(rows[k]["index"] == k);
  const nlohmann::json& r3 = rows[3];  // seed 1, count 5, mono_plane
  CHECK(r3["id"] == "e0003");
  CHECK(r3["seed"] == 1);
  CHECK(r3["parcels.count"] == "5");
  CHECK(r3["perception.pipeline"] == "mono_plane");
  CHECK(r3["status"] == "failed");
  CHECK(r3["passed"] == false);
  CHECK(r3["stop_reason"] == "attempt_budget");
  CHECK(r3["parcels_total"] == 5);
  CHECK(r3["sorted_fraction"] == 0.8);
  CHECK(r3["mis_sorted"].is_null());
  CHECK(r3["message"] == "gave up, \"twice\"");
  CHECK(rows[12]["centre_error_median_mm"].is_null());  // seed 4
  // CSV: shortest round-trip numbers, empty for null, quotes doubled
  const std::string line3 = slurp(dir.path() / "jobs1" / "rows.csv").substr(0);
  CHECK(line3.find("\n3,e0003,1,5,mono_plane,failed,false,attempt_budget,5,,4,,,1,0.8,") !=
        std::string::npos);
  CHECK(line3.find(",\"gave up, \"\"twice\"\"\"\n") != std::string::npos);

  // each episode's folder holds the scenario it ran
  const Scenario s =
      load_scenario((dir.path() / "jobs4" / "episodes" / "e0003" / "scenario.yaml").string());
  CHECK(s.seed == 1);
  CHECK(s.parcels.count == 5);
  CHECK(s.perception.pipeline == "mono_plane");
  CHECK(fs::exists(dir.path() / "shard1" / "episodes" / "e0003"));
  CHECK_FALSE(fs::exists(dir.path() / "shard0" / "episodes" / "e0003"));

  // sweep.json describes the plan
  const nlohmann::json d = nlohmann::json::parse(slurp(dir.path() / "shard1" / "sweep.json"));
  CHECK(d["schema"] == "twinpick.sweep/1");
  CHECK(d["episodes"] == 24);
  CHECK(d["shard"] == nlohmann::json({{"index", 1}, {"count", 2}, {"episodes", 12}}));
  CHECK(d["seeds"] == nlohmann::json({{"first", 1}, {"last", 6}}));
  CHECK(d["scenario"]["fingerprint"] == plan.fingerprint);
}

TEST_CASE("a runner that throws or returns a bad report gives an error row, never a lost one",
          "[sweep]") {
  TempDir dir("sweep_errors");
  const SweepPlan plan = plan_sweep(request_in(dir, "1:5", {}));
  const EpisodeRunner runner = [](const std::string& path, const std::string& episode_dir) {
    const Scenario s = load_scenario(path);
    nlohmann::json report = fake_report(s);
    switch (s.seed) {
      case 2:
        throw std::runtime_error("boom in " + episode_dir + "\nsecond line");
      case 3:
        report["result"].erase("passed");
        report["summary"].erase("sorted");
        break;
      case 4:
        report["summary"]["sorted"] = "many";
        break;
      case 5:
        report["schema"] = "twinpick.episode/9";
        break;
      default:
        break;
    }
    return report;
  };
  const SweepResult r = sweep_into(plan, dir.path() / "out", 2, runner);
  REQUIRE(r.rows.size() == 5);
  CHECK(r.errors == 4);
  CHECK(r.rows[0].status == "failed");  // seed 1: 5 of 6 sorted
  CHECK(r.rows[1].status == "error");
  CHECK(r.rows[1].message == "boom in episodes/e0001 | second line");
  CHECK(r.rows[2].message == "report.json: missing result.passed, summary.sorted");
  CHECK(r.rows[3].message == "report.json: wrong type: summary.sorted (expected a number or null)");
  CHECK(r.rows[4].message ==
        "report.json: schema \"twinpick.episode/9\", expected \"twinpick.episode/1\"");
  const std::string csv = slurp(dir.path() / "out" / "rows.csv");
  CHECK(count_lines(csv) == 6);
  CHECK(csv.find("\n1,e0001,2,error,,,,,,,") != std::string::npos);
}

// ---- merging -------------------------------------------------------------------------------

TEST_CASE("merge refuses shards that do not make one sweep, naming the directory", "[sweep]") {
  TempDir dir("sweep_merge");
  const auto shard = [&](const std::string& name, const std::string& sets, const std::string& s) {
    const fs::path out = dir.path() / name;
    sweep_into(plan_sweep(request_in(dir, "1:3", {sets}, s)), out, 1);
    return out.string();
  };
  const std::string sets = "parcels.count=2,3";
  const std::string s0 = shard("s0", sets, "0/3");
  const std::string s1 = shard("s1", sets, "1/3");
  const std::string s2 = shard("s2", sets, "2/3");
  const std::string again = shard("s1_again", sets, "1/3");
  const std::string other = shard("other", "parcels.count=2,4", "1/3");
  const std::string halves = shard("half", sets, "1/2");
  const auto error = [&](const std::vector<std::string>& dirs) {
    return message_of<SweepError>([&] { merge_sweeps((dir.path() / "m").string(), dirs); });
  };

  CHECK(error({s0, s2}) == "merge: 2 of 6 episodes missing (e0001, e0004): shard 1/3 not given");
  CHECK(error({s0, s1, again, s2}) ==
        again + " and " + s1 + " are both shard 1/3: their episodes would come twice");
  CHECK(starts_with(error({s0, other, s2}), other + ": not the same sweep as " + s0 + ": sets "));
  CHECK(error({s0, halves}) ==
        halves + ": not the same sweep as " + s0 + ": shard count 2 here, 3 there");
  CHECK(error({}) == "merge: no shard directories given");
  CHECK(error({(dir.path() / "nothing").string()}) ==
        (dir.path() / "nothing").string() +
            ": no sweep.json (not an output directory of twinpick sweep)");
  CHECK(error({s0, s1, s2, s0}).find("are both shard 0/3") != std::string::npos);
  CHECK(message_of<SweepError>([&] {
          merge_sweeps(s0, {s0, s1, s2});
        }) == s0 + ": is one of the shard directories; merge into another directory");

  // another scenario
  {
    TempDir other_dir("sweep_merge_other");
    SweepRequest r = request_in(other_dir, "1:3", {sets}, "1/3");
    std::ofstream(r.scenario_file, std::ios::app) << "description: \"another\"\n";
    sweep_into(plan_sweep(r), other_dir.path() / "s1", 1);
    CHECK(starts_with(error({s0, (other_dir.path() / "s1").string(), s2}),
                      (other_dir.path() / "s1").string() + ": not the same sweep as " + s0 +
                          ": scenario fingerprint "));
  }

  // the three make the sweep; an unfinished one does not
  const MergeResult m = merge_sweeps((dir.path() / "m").string(), {s2, s0, s1});
  CHECK(m.episodes == 6);
  fs::remove(fs::path(s1) / "rows.json");
  CHECK(error({s0, s1, s2}) == s1 + ": no rows.json (the sweep did not finish)");
}

// ---- the process runner --------------------------------------------------------------------

TEST_CASE("the process runner reads report.json, or gives the exit code and the log's last lines",
          "[sweep]") {
  TempDir dir("sweep_process");
  // /bin/sh stands in for `twinpick run`: $1 scenario, $2 --out, $3 folder, $4 --quiet
  const std::string script = R"(case "$1" in
  *good*) echo "running $4"; printf '{"schema": "twinpick.episode/1"}' > "$3/report.json"; exit 3;;
  *fail*) echo "first line"; echo; echo "t.yaml:3: parcels.count: must be >= 0" >&2; exit 2;;
  *silent*) exit 0;;
  *) kill -9 $$;;
esac)";
  const EpisodeRunner runner = process_runner({"/bin/sh", "-c", script, "sh"});
  const std::string d = dir.str();

  CHECK(runner("good.yaml", d) == nlohmann::json({{"schema", "twinpick.episode/1"}}));
  CHECK(slurp(dir.path() / "log.txt") == "running --quiet\n");

  const std::string failed = message_of<std::runtime_error>([&] { runner("fail.yaml", d); });
  CHECK(failed ==
        "exited with code 2 (a scenario error); log.txt: first line | t.yaml:3: parcels.count: "
        "must be >= 0");

  // a report from an earlier run is not taken for this one's
  CHECK(fs::exists(dir.path() / "report.json") == false);
  std::ofstream(dir.path() / "report.json") << "{}";
  CHECK(message_of<std::runtime_error>([&] { runner("silent.yaml", d); }) ==
        "exited with code 0 but wrote no report.json; log.txt is empty");

  CHECK(starts_with(message_of<std::runtime_error>([&] { runner("other.yaml", d); }),
                    "killed by signal 9"));
  CHECK(starts_with(message_of<std::runtime_error>([&] {
                      process_runner({"/nonexistent/twinpick", "run"})("a.yaml", d);
                    }),
                    "/nonexistent/twinpick: cannot start ("));
}

}  // namespace
}  // namespace twinpick::sim
