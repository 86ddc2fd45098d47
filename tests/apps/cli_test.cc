// The twinpick CLI as a user runs it: help for every subcommand, clear errors, exit codes.
#include <sys/wait.h>

#include <catch2/catch.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <chrono>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <thread>

#include "tests/support/temp_dir.h"

namespace {

struct Run {
  int code = -1;
  std::string output;  // stdout and stderr
};

Run twinpick(const std::string& args) {
  const std::string cmd =
      std::string(TWINPICK_BINARY_DIR) + "/apps/twinpick/twinpick " + args + " 2>&1";
  Run r;
  FILE* p = popen(cmd.c_str(), "r");
  REQUIRE(p != nullptr);
  char buf[4096];
  std::size_t n;
  while ((n = fread(buf, 1, sizeof(buf), p)) > 0) r.output.append(buf, n);
  const int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

TEST_CASE("every subcommand has --help", "[cli]") {
  for (const char* sub : {"", "render", "scenario", "calibrate", "perceive", "experiment", "experiment motion-stereo",
                          "run", "sweep", "merge", "emulate", "calibrate-servos", "deploy"}) {
    const Run r = twinpick(std::string(sub) + " --help");
    INFO(sub << ": " << r.output);
    CHECK(r.code == 0);
    CHECK(r.output.find("Usage") != std::string::npos);
  }
  CHECK(twinpick("render --help").output.find("--out") != std::string::npos);
}

TEST_CASE("no subcommand or an unknown one is an error", "[cli]") {
  CHECK(twinpick("").code != 0);
  CHECK(twinpick("fly").code != 0);
}

TEST_CASE("a bad scenario exits 2 with file:line: field: message", "[cli]") {
  twinpick::testing::TempDir dir("cli_bad");
  const std::string path = (dir.path() / "bad.yaml").string();
  std::ofstream(path) << "seed: 3\ncameras:\n  - name: top\n    fovy: 200\n";
  const Run r = twinpick("render " + path + " --out " + (dir.path() / "out").string());
  CHECK(r.code == 2);
  CHECK(r.output.find(path + ":4: cameras[0].fovy: must be in (0, 160), got 200") !=
        std::string::npos);
  // the resolved scenario is only written for a valid scenario
  CHECK_FALSE(std::filesystem::exists(dir.path() / "out" / "scenario.resolved.yaml"));
}

TEST_CASE("a missing scenario file exits 2 naming the file", "[cli]") {
  const Run r = twinpick("scenario /nonexistent/cell.yaml");
  CHECK(r.code == 2);
  CHECK(r.output.find("/nonexistent/cell.yaml: cannot open scenario file") != std::string::npos);
}

TEST_CASE("twinpick scenario prints the resolved scenario", "[cli]") {
  const Run r = twinpick("scenario");
  CHECK(r.code == 0);
  CHECK(r.output.find("seed: 1") != std::string::npos);
  CHECK(r.output.find("stereo") != std::string::npos);
}

TEST_CASE("twinpick render writes its outputs and says where", "[cli]") {
  twinpick::testing::TempDir dir("cli_render");
  const std::string path = (dir.path() / "small.yaml").string();
  std::ofstream(path)
      << "seed: 4\nparcels:\n  count: 3\n  settle: {cache: false}\n"
         "cameras:\n  - {name: top, width: 160, height: 120, pose: {position: [0.5, 0, 1.2], "
         "look_at: [0.5, 0, 0], up: [1, 0, 0]}}\n";
  const std::string out = (dir.path() / "out").string();
  const Run r = twinpick("render " + path + " --out " + out + " --no-previews");
  INFO(r.output);
  CHECK(r.code == 0);
  CHECK(r.output.find("outputs in " + out) != std::string::npos);
  for (const char* f : {"top/rgb.png", "top/depth.tiff", "top/seg.png", "cameras.yaml",
                        "ground_truth.json", "scenario.resolved.yaml", "overview.png"}) {
    INFO(f);
    CHECK(std::filesystem::exists(std::filesystem::path(out) / f));
  }
  CHECK_FALSE(std::filesystem::exists(std::filesystem::path(out) / "top" / "seg_preview.png"));
}

TEST_CASE("perceive: an unknown pipeline exits 2 and lists the known ones", "[cli]") {
  twinpick::testing::TempDir dir("cli_perceive");
  const Run r = twinpick("perceive --pipeline stereo-quad --out " + (dir.path() / "p").string());
  INFO(r.output);
  CHECK(r.code == 2);
  CHECK(r.output.find("unknown pipeline 'stereo-quad' (known: stereo_quad, mono_plane, "
                      "motion_stereo, qr, depth_clusters)") != std::string::npos);
}

TEST_CASE("perceive: a missing calibration file exits 1 naming it", "[cli]") {
  twinpick::testing::TempDir dir("cli_perceive_cal");
  const std::string missing = (dir.path() / "nope.yaml").string();
  const Run r = twinpick("perceive --calibration " + missing + " --out " + (dir.path() / "p").string());
  INFO(r.output);
  CHECK(r.code == 1);
  CHECK(r.output.find(missing) != std::string::npos);
  // the resolved scenario was written before the failure
  CHECK(std::filesystem::exists(dir.path() / "p" / "scenario.resolved.yaml"));
}

TEST_CASE("calibrate: a missing session folder exits 1 naming it", "[cli]") {
  twinpick::testing::TempDir dir("cli_calibrate");
  const std::string missing = (dir.path() / "no_session").string();
  const Run r = twinpick("calibrate --session " + missing + " --out " + (dir.path() / "c").string());
  INFO(r.output);
  CHECK(r.code == 1);
  CHECK(r.output.find(missing) != std::string::npos);
}

TEST_CASE("run: a missing calibration file exits 1 naming it", "[cli]") {
  twinpick::testing::TempDir dir("cli_run_cal");
  const std::string missing = (dir.path() / "nope.yaml").string();
  const std::string path = (dir.path() / "cell.yaml").string();
  std::ofstream(path) << "parcels: {count: 2}\nperception: {calibration: \"" << missing << "\"}\n";
  const Run r = twinpick("run " + path + " --out " + (dir.path() / "r").string());
  INFO(r.output);
  CHECK(r.code == 1);
  CHECK(r.output.find(missing) != std::string::npos);
  CHECK(std::filesystem::exists(dir.path() / "r" / "scenario.resolved.yaml"));
}

TEST_CASE("run: a failed expect: check exits 3 and the report is still written", "[cli][slow]") {
  twinpick::testing::TempDir dir("cli_run_expect");
  const std::string path = (dir.path() / "empty.yaml").string();
  // an empty table: the episode ends at once with table_clear; min_sorted 1 cannot hold
  std::ofstream(path) << "name: empty\nparcels: {count: 0}\nexpect: {min_sorted: 1, stop_reason: table_clear}\n";
  const std::string out = (dir.path() / "r").string();
  const Run r = twinpick("run " + path + " --out " + out);
  INFO(r.output);
  CHECK(r.code == 3);
  CHECK(r.output.find("stopped: table_clear") != std::string::npos);
  CHECK(r.output.find("expect min_sorted") != std::string::npos);
  CHECK(r.output.find("FAILED") != std::string::npos);
  for (const char* f : {"report.json", "junit.xml", "report.html", "scenario.resolved.yaml"})
    CHECK(std::filesystem::exists(std::filesystem::path(out) / f));
  std::ifstream junit(std::filesystem::path(out) / "junit.xml");
  const std::string xml((std::istreambuf_iterator<char>(junit)), std::istreambuf_iterator<char>());
  CHECK(xml.find("name=\"min_sorted\">\n    <failure") != std::string::npos);
  CHECK(xml.find("name=\"stop_reason\"></testcase>") != std::string::npos);
  // with the check it meets, the same episode passes
  std::ofstream(path) << "name: empty\nparcels: {count: 0}\nexpect: {stop_reason: table_clear}\n";
  CHECK(twinpick("run " + path + " --out " + out + " --quiet").code == 0);
}

TEST_CASE("run: parcels the scene left off the table are no part of the task", "[cli][slow]") {
  twinpick::testing::TempDir dir("cli_run_off_table");
  const std::string path = (dir.path() / "off.yaml").string();
  // dropped past the table's far edge (x 0.2..1.0): both land on the floor
  std::ofstream(path) << "name: off\nparcels: {count: 2, drop: {region: {x: [1.15, 1.25], y: [-0.1, 0.1]}}}\n"
                         "expect: {stop_reason: table_clear}\n";
  const std::string out = (dir.path() / "r").string();
  const Run r = twinpick("run " + path + " --out " + out + " --quiet --no-html");
  INFO(r.output);
  CHECK(r.code == 0);
  std::ifstream in(std::filesystem::path(out) / "report.json");
  const nlohmann::json report = nlohmann::json::parse(std::string(std::istreambuf_iterator<char>(in), {}));
  CHECK(report["summary"]["parcels_total"] == 0);
  CHECK(report["summary"]["parcels_off_table"] == 2);
  CHECK(report["summary"]["dropped"] == 0);
  for (const auto& p : report["parcels"]) {
    CHECK(p["outcome"] == "off_table");
    CHECK(p["reason"].get<std::string>().find("when the episode began") != std::string::npos);
  }
  std::ifstream junit(std::filesystem::path(out) / "junit.xml");
  const std::string xml((std::istreambuf_iterator<char>(junit)), std::istreambuf_iterator<char>());
  CHECK(xml.find("failures=\"0\" skipped=\"2\"") != std::string::npos);
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void write(const std::filesystem::path& p, const std::string& text) { std::ofstream(p) << text; }

TEST_CASE("deploy: a config that cannot work exits 2 naming the file and the key", "[cli]") {
  twinpick::testing::TempDir dir("cli_deploy");
  const std::string scenario = std::string(TWINPICK_SOURCE_DIR) + "/scenarios/so101_jaw.yaml";
  const auto file = dir.path() / "deploy.yaml";
  write(file, "scenario: " + scenario + "\ncalibration: cal.yaml\nservos: {calibration: s.yaml, port: /dev/null}\n"
              "cameras: {top: 0}\nspeed: 3\n");
  Run r = twinpick("deploy " + file.string());
  CHECK(r.code == 2);
  CHECK(r.output.find("deploy.yaml: speed: unknown key") != std::string::npos);
  write(file, "scenario: " + scenario + "\ncalibration: cal.yaml\ncameras: {top: 0}\n");
  r = twinpick("deploy " + file.string());
  CHECK(r.code == 2);
  CHECK(r.output.find("servos: missing") != std::string::npos);
  r = twinpick("deploy " + (dir.path() / "nothing.yaml").string());
  CHECK(r.code == 2);
  CHECK(r.output.find("nothing.yaml: cannot read the deploy file") != std::string::npos);
}

TEST_CASE("deploy drives the twin through its pty and its MJPEG streams, as run drives the sim", "[cli][hil]") {
  namespace fs = std::filesystem;
  twinpick::testing::TempDir dir("cli_deploy");
  const fs::path d = dir.path();
  const std::string scenario = std::string(TWINPICK_SOURCE_DIR) + "/scenarios/so101_jaw.yaml";
  // what the cell does in simulation
  REQUIRE(twinpick("run " + scenario + " --out " + (d / "run").string() + " --quiet --no-html").code == 0);
  const nlohmann::json run = nlohmann::json::parse(slurp(d / "run" / "report.json"));
  std::set<std::pair<std::string, int>> in_sim;
  for (const auto& p : run["parcels"])
    if (p["outcome"] == "sorted") in_sim.insert({p["id"].get<std::string>(), p["chosen_bin"].get<int>()});
  REQUIRE(in_sim.size() >= 4);  // issue 6: at least four parcels sorted through the wire
  REQUIRE(twinpick("calibrate " + scenario + " --out " + (d / "cal").string()).code == 0);
  // the twin: servos on a pty, cameras on a free port, for at most 240 s
  const std::string bin = std::string(TWINPICK_BINARY_DIR) + "/apps/twinpick/twinpick";
  const std::string emu = bin + " emulate " + scenario + " --protocol feetech --calibration-out " +
                          (d / "servos.yaml").string() + " --link " + (d / "tty").string() +
                           " --mjpeg 0 --duration 240 > " + (d / "emulate.log").string() + " 2>&1 & echo $!";
  FILE* p = popen(emu.c_str(), "r");
  REQUIRE(p != nullptr);
  char pid[32] = {0};
  REQUIRE(fgets(pid, sizeof pid, p) != nullptr);
  pclose(p);
  std::smatch m;
  std::string log;
  const std::regex url("camera top: http://127\\.0\\.0\\.1:([0-9]+)/top\\.mjpg");
  for (int i = 0; i < 600 && !std::regex_search(log, m, url); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    log = slurp(d / "emulate.log");
  }
  INFO(log);
  REQUIRE(std::regex_search(log, m, url));
  const std::string port = m[1];
  // (servo goals limited to 2 rad/s: the twin's servos do not follow the plans' 4.7 rad/s)
  write(d / "deploy.yaml", "scenario: " + scenario + "\ncalibration: cal/calibration.yaml\n"
                           "servos: {calibration: servos.yaml, port: " + (d / "tty").string() + ", max_velocity: 2.0}\n"
                           "cameras:\n  top: http://127.0.0.1:" + port + "/top.mjpg\n"
                           "  wrist: http://127.0.0.1:" + port + "/wrist.mjpg\n"
                           "out: out\ntime_budget: 150\n");
  const Run r = twinpick("deploy " + (d / "deploy.yaml").string() + " -q");
  std::system(("kill -INT " + std::string(pid) + " 2>/dev/null; sleep 1").c_str());
  INFO(r.output);
  if (r.code != 0) dir.keep();
  CHECK(r.code == 0);
  const std::string report = slurp(d / "out" / "deploy.json");
  REQUIRE(!report.empty());
  const nlohmann::json deployed = nlohmann::json::parse(report);
  CHECK(deployed["perception_calls"].get<int>() >= 1);
  // the same parcels to the same bins (the parcel named by the label the cell read)
  std::set<std::pair<std::string, int>> on_the_bus;
  for (const auto& pick : deployed["picks"]) {
    if (pick["outcome"] != "sorted") continue;
    const std::string label = pick["label"];
    const auto at = label.find("ID:");
    on_the_bus.insert({at == std::string::npos ? label : label.substr(at + 3), pick["bin"].get<int>()});
  }
  auto listed = [](const std::set<std::pair<std::string, int>>& v) {
    std::string out;
    for (const auto& [id, bin] : v) out += (out.empty() ? "" : ", ") + id + " -> " + std::to_string(bin);
    return out;
  };
  INFO("run: " << listed(in_sim) << "; deploy: " << listed(on_the_bus));
  // (a different episode keeps what both wrote, to see why)
  if (on_the_bus != in_sim || deployed["stop_reason"] != run["result"]["stop_reason"]) dir.keep();
  INFO("the test's files: " << d.string());
  CHECK(on_the_bus == in_sim);
  CHECK(on_the_bus.size() >= 4);
  CHECK(deployed["stop_reason"] == run["result"]["stop_reason"]);
  // and the emulator saw goals, none beyond the calibrated limits
  const std::string emulated = slurp(d / "emulate.log");
  INFO(emulated);
  CHECK(std::regex_search(emulated, std::regex("[1-9][0-9]* goals written \\(0 outside the calibrated range\\)")));
}

}  // namespace
