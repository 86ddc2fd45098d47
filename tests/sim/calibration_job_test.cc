// The simulated calibration session, calibrated by the same code as a physical rig, against the
// simulator's truth.
#include "sim/calibration_job.h"

#include <catch2/catch.hpp>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "perception/calibration.h"
#include "sim/scene.h"
#include "sim/world.h"
#include "tests/support/perception_fixtures.h"
#include "tests/support/sim_fixtures.h"
#include "tests/support/temp_dir.h"

namespace twinpick::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

double angle_deg(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) {
  return Eigen::AngleAxisd(A.transpose() * B).angle() * 180.0 / kPi;
}

perception::RigCalibration truth_of(const Scenario& scenario) {
  Scenario s = scenario;
  s.parcels.count = 0;
  World world(build_scene(s));
  world.set_robot_home();
  mj_forward(world.model(), world.data());
  return testing::truth_calibration(world);
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// the calibration against truth_calibration, with the targets scaled by `slack`
void check_against_truth(const perception::RigCalibration& cal, const perception::RigCalibration& truth,
                         double slack) {
  REQUIRE(cal.cameras.size() == truth.cameras.size());
  for (const auto& t : truth.cameras) {
    INFO(t.name);
    const auto* c = cal.camera(t.name);
    REQUIRE(c);
    CHECK(c->parent == t.parent);
    CHECK(c->rms_px <= 0.15 * slack);
    CHECK(std::abs(c->model.K(0, 0) / t.model.K(0, 0) - 1) <= 0.003 * slack);
    CHECK(std::abs(c->model.K(1, 1) / t.model.K(1, 1) - 1) <= 0.003 * slack);
    CHECK(std::abs(c->model.K(0, 2) / t.model.K(0, 2) - 1) <= 0.003 * slack);
    CHECK(std::abs(c->model.K(1, 2) / t.model.K(1, 2) - 1) <= 0.003 * slack);
    if (!t.parent.empty()) {
      CHECK((c->X_LC.translation() - t.X_LC.translation()).norm() <= 0.0015 * slack);
      CHECK(angle_deg(c->X_LC.linear(), t.X_LC.linear()) <= 0.15 * slack);
    } else {
      // no target in the issue: a few mm / tenths of a degree from one table plane
      CHECK((c->X_WC.translation() - t.X_WC.translation()).norm() <= 0.005 * slack);
      CHECK(angle_deg(c->X_WC.linear(), t.X_WC.linear()) <= 0.3 * slack);
    }
  }
  REQUIRE(cal.stereo.size() == truth.stereo.size());
  for (const auto& t : truth.stereo) {
    INFO(t.name);
    const auto* p = cal.pair(t.name);
    REQUIRE(p);
    CHECK(std::abs(p->baseline() - t.baseline()) <= 0.0003 * slack);
    CHECK(p->rms_px <= 0.15 * slack);
  }
}

}  // namespace

TEST_CASE("calibration job: a small session calibrates every camera of the cell", "[calibration]") {
  testing::TempDir dir("calibration_job_small");
  setenv("TWINPICK_CACHE_DIR", (dir.path() / "cache").c_str(), 1);
  Scenario s = testing::small_scenario(0, 1, 640, 360);
  CalibrationJobOptions options;
  // TWINPICK_KEEP_CALIBRATION=<dir> keeps the session and the report there, to look at
  const char* keep = std::getenv("TWINPICK_KEEP_CALIBRATION");
  options.out_dir = keep ? std::string(keep) : (dir.path() / "out").string();
  options.board_poses = 9;
  options.table_poses = 2;
  options.arm_poses = 8;
  options.calibrate.min_intrinsic_views = 6;
  options.use_cache = false;
  const CalibrationJobReport r = run_calibration_job(s, options);
  CHECK_FALSE(r.from_cache);
  CHECK(r.cache_dir.empty());
  // stereo pair 2 x 9 + top 9 + table views + wrist 8
  CHECK(r.images >= 2 * 9 + 9 + 8 + 2);
  // the session folder is what a physical rig would write
  const perception::Session session = perception::read_session(r.session_dir);
  CHECK(session.cameras.size() == 4);
  CHECK(session.stereo.size() == 1);
  CHECK(session.arm_poses.size() == 8);
  CHECK(session.table_boards.size() == 2);
  CHECK(std::filesystem::exists(std::filesystem::path(r.session_dir) / "wrist" / "arm_000.png"));
  const cv::Mat first = cv::imread(r.session_dir + "/top/board_000.png");
  CHECK(first.cols == 640);
  CHECK(perception::detect_board(first, session.board).found);
  // every step ran, and the result is close to the truth even at this size
  int hand_eye = 0, stereo = 0, extrinsics = 0, intrinsics = 0;
  for (const auto& step : r.steps) {
    hand_eye += step.step == "hand_eye";
    stereo += step.step == "stereo";
    extrinsics += step.step == "extrinsics";
    intrinsics += step.step == "intrinsics";
  }
  CHECK(intrinsics == 4);
  CHECK(stereo == 1);
  CHECK(extrinsics == 3);
  CHECK(hand_eye == 1);
  const perception::RigCalibration cal = perception::read_calibration(r.calibration_file);
  check_against_truth(cal, truth_of(s), 3.0);
  // the report says the same as the struct
  const auto j = nlohmann::json::parse(read_text(options.out_dir + "/calibration_report.json"));
  CHECK(j.at("meets_targets").get<bool>() == r.meets_targets);
  CHECK(j.at("cameras").size() == 4);
  unsetenv("TWINPICK_CACHE_DIR");
}

TEST_CASE("calibration job: a chessboard session works too", "[calibration][slow]") {
  testing::TempDir dir("calibration_job_chess");
  Scenario s = testing::small_scenario(0, 1, 800, 450);
  CalibrationJobOptions options;
  options.out_dir = (dir.path() / "out").string();
  options.board = perception::BoardKind::kChessboard;
  options.board_poses = 8;
  options.table_poses = 1;
  options.arm_poses = 8;
  options.calibrate.min_intrinsic_views = 6;
  options.use_cache = false;
  const CalibrationJobReport r = run_calibration_job(s, options);
  CHECK(perception::read_session(r.session_dir).board.kind == perception::BoardKind::kChessboard);
  check_against_truth(perception::read_calibration(r.calibration_file), truth_of(s), 3.0);
}

TEST_CASE("calibration job: the fingerprint ignores parcels, the seed and the perception settings, not the cameras",
          "[calibration]") {
  const Scenario a = default_scenario();
  Scenario b = a;
  b.parcels.count = 3;
  b.seed = 99;
  b.name = "other";
  b.perception.pipeline = "stereo_quad";
  b.perception.settings.depth_clusters.max_side = 0.3;
  b.perception.settings.stereo_quad.canny_low = 10;
  b.perception.calibration_error.focal_scale = 0.01;
  Scenario c = a;
  c.cameras[0].fovy = 50.0;
  CalibrationJobOptions o;
  CHECK(calibration_fingerprint(a, o) == calibration_fingerprint(b, o));
  CHECK(calibration_fingerprint(a, o) != calibration_fingerprint(c, o));
  CalibrationJobOptions chess = o;
  chess.board = perception::BoardKind::kChessboard;
  CHECK(calibration_fingerprint(a, o) != calibration_fingerprint(a, chess));
}

TEST_CASE("calibration job: the default cell at 1280x720 meets the issue's targets (cached rerun)",
          "[calibration][slow]") {
  testing::TempDir dir("calibration_job_full");
  setenv("TWINPICK_CACHE_DIR", (dir.path() / "cache").c_str(), 1);
  const Scenario s = default_scenario();
  CalibrationJobOptions options;
  options.out_dir = (dir.path() / "out").string();
  const auto t0 = std::chrono::steady_clock::now();
  const CalibrationJobReport r = run_calibration_job(s, options);
  const double fresh_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (const auto& f : r.target_failures) WARN(f);
  for (const auto& c : r.cameras)
    WARN(c.camera << ": fx " << c.fx_rel << " fy " << c.fy_rel << " cx " << c.cx_rel << " cy "
                  << c.cy_rel << " rms " << c.rms_px << " px, pose " << c.translation_mm << " mm "
                  << c.rotation_deg << " deg");
  for (const auto& p : r.stereo)
    WARN(p.pair << ": baseline " << p.baseline_mm << " mm, t " << p.translation_mm << " mm, R "
                << p.rotation_deg << " deg, rms " << p.rms_px);
  WARN("fresh " << fresh_s << " s (render " << r.render_s << " s, calibrate " << r.calibrate_s
                << " s, " << r.images << " images)");
  CHECK(r.meets_targets);
  CHECK_FALSE(r.cache_dir.empty());
  check_against_truth(perception::read_calibration(r.calibration_file), truth_of(s), 1.0);

  // again: from the cache, the same calibration
  const std::string first = read_text(r.calibration_file);
  const auto t1 = std::chrono::steady_clock::now();
  const CalibrationJobReport again = run_calibration_job(s, options);
  const double cached_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  WARN("cached " << cached_s << " s");
  CHECK(again.from_cache);
  CHECK(again.steps.size() == r.steps.size());
  CHECK(again.meets_targets == r.meets_targets);
  CHECK(read_text(again.calibration_file) == first);
  CHECK(cached_s < fresh_s / 5);
  unsetenv("TWINPICK_CACHE_DIR");
}

}  // namespace twinpick::sim
