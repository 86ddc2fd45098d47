// The twinpick CLI as a user runs it: help for every subcommand, clear errors, exit codes.
#include <sys/wait.h>

#include <catch2/catch.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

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
  for (const char* sub : {"", "render", "scenario", "calibrate", "perceive", "experiment", "experiment motion-stereo"}) {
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

}  // namespace
