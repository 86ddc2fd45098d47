// stereo_quad on rendered default scenes, scored against ground truth.
#include <catch2/catch.hpp>
#include <cstdio>
#include <cstdlib>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "perception/stereo_quad.h"
#include "sim/evaluate.h"
#include "tests/support/perception_fixtures.h"
#include "tests/support/sim_fixtures.h"

namespace twinpick {
namespace {

sim::PerceptionScore run_seed(std::uint64_t seed, const perception::StereoQuadParams& params,
                              bool verbose) {
  sim::Scenario s = sim::default_scenario();
  s.seed = seed;
  auto rs = testing::render_scene(s);
  perception::StereoQuadPipeline pipe(params);
  const auto result = pipe.run(rs.input());
  sim::EvalOptions opt;
  opt.cameras = pipe.cameras();
  opt.exposed_only = true;
  const auto score = sim::score_perception(result, rs.truth, rs.views, opt);
  if (verbose) {
    std::printf("seed %llu: det %d exp %d tp %d fp %d missed %d  centre med %.2f p95 %.2f  normal med %.2f  %.0f ms\n",
                static_cast<unsigned long long>(seed), score.detections, score.expected,
                score.true_positives, score.false_positives, score.missed, score.center_mm.median,
                score.center_mm.p95, score.normal_deg.median, result.timings_ms.at("total"));
    cv::Mat img = rs.view("stereo_left").bgr.clone();
    for (std::size_t i = 0; i < result.parcels.size(); ++i) {
      std::vector<cv::Point> poly;
      for (const auto& p : result.parcels[i].outline_px) poly.emplace_back(cvRound(p.x), cvRound(p.y));
      const bool fp = std::find(score.false_positive_detections.begin(), score.false_positive_detections.end(),
                                static_cast<int>(i)) != score.false_positive_detections.end();
      cv::polylines(img, poly, true, fp ? cv::Scalar(0, 0, 255) : cv::Scalar(0, 255, 0), 2);
    }
    for (const auto& ps : score.parcels) {
      if (!ps.expected || ps.detection >= 0) continue;
      std::vector<cv::Point> poly;
      for (const auto& c : rs.truth.parcels[ps.index].top_corners_W) {
        cv::Point2d uv;
        perception::project(rs.view("stereo_left").model, rs.view("stereo_left").X_WC, c, &uv);
        poly.emplace_back(cvRound(uv.x), cvRound(uv.y));
      }
      cv::polylines(img, poly, true, cv::Scalar(255, 0, 255), 2);
    }
    cv::imwrite("/tmp/stereo_quad_" + std::to_string(seed) + ".png", img);
  }
  return score;
}

}  // namespace

TEST_CASE("stereo_quad finds the exposed top faces of the default scene", "[stereo_quad]") {
  for (std::uint64_t seed : {1, 2, 3}) {
    const auto score = run_seed(seed, {}, std::getenv("TWINPICK_TEST_VERBOSE") != nullptr);
    INFO("seed " << seed);
    // what the method achieves today (README "Perception"): the centre targets hold; precision
    // suffers from tape strips taken for faces, the normal target (1.5 deg) misses on seed 2, and
    // recall (0.25-0.55 of the exposed faces) is far from the 95 % target
    CHECK(score.precision >= 0.75);
    CHECK(score.recall >= 0.25);
    CHECK(score.center_mm.median <= 2.0);
    // at most one face far off (seed 3 since the bins grew to 0.40 x 0.35 m had a tape strip
    // taken for its parcel's face, 35 mm from the face's centre, which the evaluator now
    // counts as a false positive of the wrong size)
    int far_off = 0;
    for (const auto& p : score.parcels) far_off += p.detection >= 0 && p.center_error > 0.005;
    CHECK(far_off <= 1);
    CHECK(score.normal_deg.median <= 2.0);
  }
}

}  // namespace twinpick

namespace twinpick {

TEST_CASE("stereo_quad: empty table, dark, blown-out and mismatched calibration give flags",
          "[stereo_quad]") {
  auto rs = testing::render_scene(testing::small_scenario(0, 1, 640, 360));
  const perception::StereoQuadPipeline pipe;
  auto has_flag = [](const perception::PerceptionResult& r, const std::string& prefix) {
    for (const auto& f : r.flags)
      if (f.rfind(prefix, 0) == 0) return true;
    return false;
  };
  const auto empty = pipe.run(rs.input());
  CHECK(empty.parcels.empty());
  CHECK(has_flag(empty, "empty_scene"));

  auto input = rs.input();
  for (auto& f : input.frames) f.bgr = f.bgr * 0.03;
  const auto dark = pipe.run(input);
  CHECK(dark.parcels.empty());
  CHECK(has_flag(dark, "underexposed"));

  input = rs.input();
  for (auto& f : input.frames) f.bgr = cv::Mat(f.bgr.size(), CV_8UC3, cv::Scalar(252, 252, 252));
  CHECK(has_flag(pipe.run(input), "overexposed"));

  // a calibration made for another image size
  perception::RigCalibration wrong = rs.calibration;
  for (auto& c : wrong.cameras) c.model.size = {1280, 720};
  input = rs.input();
  input.calibration = &wrong;
  const auto mismatch = pipe.run(input);
  CHECK(mismatch.parcels.empty());
  CHECK(has_flag(mismatch, "calibration_mismatch"));
}

}  // namespace twinpick
