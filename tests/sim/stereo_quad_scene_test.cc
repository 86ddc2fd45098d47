// stereo_quad on rendered default scenes, scored against ground truth.
#include <algorithm>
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
    // what the method achieves today (README "Perception"): the centre median holds; recall
    // (0.60-0.82 of the exposed faces of seeds 1-3; the paper's matching alone: 0.25-0.55) is
    // far from the 95 % target
    CHECK(score.precision >= 0.75);
    CHECK(score.recall >= 0.58);
    CHECK(score.center_mm.median <= 2.0);
    // at most three faces far off: seed 3 has three, all faces that another parcel partly
    // covers (not counted as exposed), 5.7, 10.9 and 11.0 mm off; the last (P0001) is a piece
    // that the neck split (neck_px) took apart from its cover, where it had two before
    int far_off = 0;
    for (const auto& p : score.parcels) far_off += p.detection >= 0 && p.center_error > 0.005;
    CHECK(far_off <= 3);
    CHECK(score.normal_deg.median <= 2.0);
  }
}

}  // namespace twinpick

namespace twinpick {

TEST_CASE("stereo_quad: faces closed in one view only, or joined to a sliver, are found",
          "[stereo_quad]") {
  // a face that a neighbour touches in one view has a region that does not close there; a gap in
  // a face's edges joins it to a sliver of what lies beside it. The guided match and the corner
  // subsets find those; the paper's matching of quads closed in both views does not.
  perception::StereoQuadParams paper;
  paper.guided_match = false;
  paper.corner_subsets = false;
  int found = 0, found_paper = 0;
  for (std::uint64_t seed : {1, 2, 3}) {
    const auto all = run_seed(seed, {}, false);
    const auto strict = run_seed(seed, paper, false);
    found += all.expected - all.missed;
    found_paper += strict.expected - strict.missed;
  }
  INFO("found " << found << " of the exposed faces of seeds 1-3, " << found_paper
                << " with the paper's matching");
  CHECK(found >= found_paper + 3);
}

TEST_CASE("stereo_quad: a face cut in two by packing tape is found whole", "[stereo_quad]") {
  // long parcels, apart and flat, each with its tape across and its label beside the tape: the
  // tape's edges close a quad on each side of it, and its glossy strip is no face
  auto rs = testing::render_scene(testing::flat_parcels(3, 5, {{0.22, 0.26}, {0.10, 0.14}, {0.05, 0.08}}, 0.02));
  sim::EvalOptions opt;
  opt.cameras = perception::StereoQuadPipeline().cameras();
  opt.exposed_only = true;
  // faces found within 3 mm of their centre, and detections in all
  const auto whole = [&](const perception::StereoQuadParams& params) {
    const auto result = perception::StereoQuadPipeline(params).run(rs.input());
    const auto score = sim::score_perception(result, rs.truth, rs.views, opt);
    int n = 0;
    for (const auto& p : score.parcels) n += p.expected && p.detection >= 0 && p.center_error <= 0.003;
    return std::make_pair(n, score.detections);
  };
  const auto [found, detections] = whole({});
  CHECK(found == 3);
  CHECK(detections == 3);
  perception::StereoQuadParams apart;
  apart.join_across_tape = false;
  const auto [found_apart, detections_apart] = whole(apart);
  CHECK(found_apart == 0);
  CHECK(detections_apart >= 5);
}

TEST_CASE("stereo_quad: the plane checks drop quads whose pixels do not lie on their plane",
          "[stereo_quad]") {
  // a quad whose corners span a top face and a strip of its side (a fold), or a face and what
  // covers it, triangulates to a plausible rectangle; its pixels say otherwise
  perception::StereoQuadParams unchecked;
  unchecked.min_plane_zncc = -1.0;
  unchecked.max_plane_offset_px = -1.0;
  int far_checked = 0, far_unchecked = 0, found_checked = 0, found_unchecked = 0;
  for (std::uint64_t seed : {1, 2, 3}) {
    const auto count = [](const sim::PerceptionScore& score, int* far, int* found) {
      for (const auto& p : score.parcels) {
        *far += p.detection >= 0 && p.center_error > 0.005;
        *found += p.expected && p.detection >= 0 && p.center_error <= 0.005;
      }
    };
    count(run_seed(seed, {}, false), &far_checked, &found_checked);
    count(run_seed(seed, unchecked, false), &far_unchecked, &found_unchecked);
  }
  INFO("far off: " << far_checked << " checked, " << far_unchecked << " unchecked; found "
                   << found_checked << ", " << found_unchecked);
  CHECK(far_checked < far_unchecked);
  // and no good face is lost (seeds 1-3: 18 found within 5 mm either way, 2 far off against 3;
  // the 2 left are partly covered faces of seed 3)
  CHECK(found_checked >= found_unchecked);
}

TEST_CASE("stereo_quad: a face is plane-checked as refitted, not where its corners first put it", "[stereo_quad]") {
  // seed 11's P0018: along the plane through its corners' own depths its pixels correlate
  // under min_plane_zncc; refitted to its pixels' offset field, it passes the same check. Of
  // seeds 1-20, the only exposed face that checking before the refit loses (within 5 mm)
  const auto score = run_seed(11, {}, false);
  const auto p = std::find_if(score.parcels.begin(), score.parcels.end(),
                              [](const sim::ParcelScore& s) { return s.id == "P0018"; });
  REQUIRE(p != score.parcels.end());
  CHECK(p->expected);
  CHECK(p->detection >= 0);
  CHECK(p->center_error < 0.005);
}

TEST_CASE("stereo_quad: a face joined to its neighbour through a gap in its edges is split off",
          "[stereo_quad]") {
  // where a side's edge breaks for a few pixels the face's region runs on into what lies beside
  // it, and no quad fits the two; opened with a disc of neck_px, the region comes apart at the
  // gap. Seeds 1-20 (simulated calibration): 115 of 178 exposed faces without, 121 with.
  perception::StereoQuadParams none;
  none.neck_px = 0;
  int found = 0, found_none = 0, false_pos = 0, false_pos_none = 0;
  for (std::uint64_t seed : {3, 8, 12}) {
    const auto with = run_seed(seed, {}, false);
    const auto without = run_seed(seed, none, false);
    found += with.expected - with.missed;
    found_none += without.expected - without.missed;
    false_pos += with.false_positives;
    false_pos_none += without.false_positives;
  }
  INFO("seeds 3, 8, 12: " << found << " exposed faces found, " << found_none << " without; "
                          << false_pos << " and " << false_pos_none << " false");
  CHECK(found >= found_none + 2);
  CHECK(false_pos <= false_pos_none);
}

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
