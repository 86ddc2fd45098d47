// `twinpick render` outputs: complete, readable, exact, and byte-identical for one scenario.
#include "sim/render_job.h"

#include <catch2/catch.hpp>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "perception/camera.h"
#include "sim/renderer.h"
#include "tests/support/sim_fixtures.h"
#include "tests/support/temp_dir.h"

namespace twinpick::sim {
namespace {

namespace fs = std::filesystem;
using testing::small_scenario;

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::map<std::string, std::string> tree(const fs::path& root) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(root))
    if (e.is_regular_file()) files[fs::relative(e.path(), root).string()] = slurp(e.path());
  return files;
}

TEST_CASE("two renders of one scenario are byte-identical, and another seed differs", "[render_job]") {
  testing::TempDir dir("render_det");
  Scenario s = small_scenario(6, 21);
  s.cameras[0].noise_sigma = 2.0;  // noise is seeded too
  RenderJobOptions o;
  o.use_cache = false;
  o.out_dir = (dir.path() / "a").string();
  run_render_job(s, o);
  o.out_dir = (dir.path() / "b").string();
  run_render_job(s, o);
  const auto a = tree(dir.path() / "a");
  const auto b = tree(dir.path() / "b");
  REQUIRE(a.size() == b.size());
  for (const auto& [name, bytes] : a) {
    INFO(name);
    REQUIRE(b.count(name) == 1);
    CHECK(bytes == b.at(name));
  }
  s.seed = 22;
  o.out_dir = (dir.path() / "c").string();
  run_render_job(s, o);
  const auto c = tree(dir.path() / "c");
  CHECK(c.at("top/rgb.png") != a.at("top/rgb.png"));
  CHECK(c.at("ground_truth.json") != a.at("ground_truth.json"));
}

TEST_CASE("render outputs are complete and exact", "[render_job]") {
  testing::TempDir dir("render_out");
  const Scenario s = small_scenario(5, 3);
  RenderJobOptions o;
  o.out_dir = dir.str();
  o.use_cache = false;
  const RenderJobReport report = run_render_job(s, o);
  for (const char* cam : {"stereo_left", "stereo_right", "top", "wrist"}) {
    INFO(cam);
    const fs::path d = dir.path() / cam;
    const cv::Mat rgb = cv::imread((d / "rgb.png").string(), cv::IMREAD_UNCHANGED);
    const cv::Mat depth = cv::imread((d / "depth.tiff").string(), cv::IMREAD_UNCHANGED);
    const cv::Mat seg = cv::imread((d / "seg.png").string(), cv::IMREAD_UNCHANGED);
    CHECK(rgb.type() == CV_8UC3);
    CHECK(depth.type() == CV_32F);
    CHECK(seg.type() == CV_16U);
    CHECK(rgb.size() == cv::Size(320, 180));
    CHECK(depth.size() == rgb.size());
  }
  // cameras.yaml agrees with the renderer's published model
  const auto cams = perception::read_cameras_yaml((dir.path() / "cameras.yaml").string());
  REQUIRE(cams.size() == 4);
  CHECK(cams[0].name == "stereo_left");
  CHECK(cams[0].model.K(0, 0) == Approx(90.0 / std::tan(22.5 * M_PI / 180.0)));
  CHECK(cams[0].model.K(0, 2) == Approx(159.5));
  CHECK(cams[3].parent == "tool0");
  // the resolved scenario loads back to the same scenario
  const Scenario back = load_scenario((dir.path() / "scenario.resolved.yaml").string());
  CHECK(back == s);
  // ground truth: every parcel, with corners and visibility per camera
  const auto gt = nlohmann::json::parse(slurp(dir.path() / "ground_truth.json"));
  REQUIRE(gt["parcels"].size() == 5);
  for (const auto& p : gt["parcels"]) {
    CHECK(p["top_face"]["corners_W"].size() == 4);
    CHECK(p["visible_fraction"].size() == 4);
    CHECK(p["label"]["payload"].get<std::string>().rfind("BIN:", 0) == 0);
  }
  CHECK(report.cameras.size() == 4);
}

TEST_CASE("depth survives the file round trip bit for bit", "[render_job]") {
  testing::TempDir dir("depth_io");
  cv::Mat depth(37, 53, CV_32F);
  cv::randu(depth, 0.1, 3.0);
  depth.at<float>(0, 0) = 0.0f;
  const std::string path = (dir.path() / "depth.tiff").string();
  write_image_atomic(path, depth);
  const cv::Mat back = cv::imread(path, cv::IMREAD_UNCHANGED);
  REQUIRE(back.type() == CV_32F);
  CHECK(std::memcmp(back.data, depth.data, depth.total() * sizeof(float)) == 0);
}

TEST_CASE("an unwritable output directory is a clear error", "[render_job]") {
  testing::TempDir dir("render_bad");
  const fs::path file = dir.path() / "not_a_dir";
  std::ofstream(file) << "x";
  RenderJobOptions o;
  o.out_dir = (file / "sub").string();
  CHECK_THROWS_WITH(run_render_job(small_scenario(0), o),
                    Catch::Contains("cannot create the output directory"));
}

}  // namespace
}  // namespace twinpick::sim
