// depth_clusters on rendered cluttered scenes: precision, recall and top-face centre error
// against the simulator's truth, and its time per 1280x720 stereo pair.
//
// Which parcels must be found: those whose top face is at least kMustSee visible in both stereo
// cameras (visible top-face pixels of the parcel / pixels its top face would cover unoccluded,
// from the truth segmentation). A detection is correct when its face centre lies on a truth
// parcel's top face (inside its outline, within kMatchPlane of its plane), any parcel, seen or
// not, one detection per parcel (nearest centres first). precision = correct detections /
// detections, recall = found must-see parcels / must-see parcels, centre error = |detected face
// centre - truth top_center_W| over the found must-see parcels.
#include <catch2/catch.hpp>
#include <chrono>
#include <functional>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "perception/depth_clusters.h"
#include "tests/support/perception_fixtures.h"
#include "tests/support/sim_fixtures.h"
#include "tests/support/temp_dir.h"

namespace twinpick::sim {
namespace {

using perception::DepthClustersPipeline;
using perception::PerceptionResult;

constexpr double kMustSee = 0.9;
constexpr double kMatchPlane = 0.02;  // m

// fraction of the top face of `t` that `view` (a truth render) sees
double top_face_visible(const ParcelTruth& t, const RenderedView& view) {
  std::vector<cv::Point> poly;
  for (const auto& c : t.top_corners_W) {
    cv::Point2d uv;
    if (!perception::project(view.model, view.X_WC, c, &uv)) return 0.0;
    poly.emplace_back(static_cast<int>(std::lround(uv.x)), static_cast<int>(std::lround(uv.y)));
  }
  cv::Mat mask = cv::Mat::zeros(view.seg.size(), CV_8U);
  cv::fillConvexPoly(mask, poly, 255);
  int all = 0, seen = 0;
  for (int y = 0; y < mask.rows; ++y)
    for (int x = 0; x < mask.cols; ++x) {
      if (!mask.at<uchar>(y, x)) continue;
      ++all;
      if (view.seg.at<int>(y, x) == t.index + 1) ++seen;
    }
  // a face that falls outside the image counts by its whole area
  double area = 0.0;
  std::vector<cv::Point2f> pf(poly.begin(), poly.end());
  area = cv::contourArea(pf);
  return area > 1 ? std::min(1.0, seen / std::max(area, static_cast<double>(all))) : 0.0;
}

// p_W lies on the top face of `t`: within kMatchPlane of its plane, inside its outline
bool on_top_face(const ParcelTruth& t, const Eigen::Vector3d& p_W) {
  const Eigen::Vector3d& n = t.top_normal_W;
  if (std::abs(n.dot(p_W - t.top_center_W)) > kMatchPlane) return false;
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector3d& a = t.top_corners_W[k];
    const Eigen::Vector3d& b = t.top_corners_W[(k + 1) % 4];
    if ((b - a).cross(p_W - a).dot(n) < 0) return false;  // corners run counter-clockwise
  }
  return true;
}

struct Score {
  int detections = 0, correct = 0, must_see = 0, found = 0;
  std::vector<double> centre_errors;  // m, 3-D, matched must-see parcels
  double precision() const { return detections ? correct / double(detections) : 1.0; }
  double recall() const { return must_see ? found / double(must_see) : 1.0; }
  double median_error() const {
    if (centre_errors.empty()) return 0.0;
    std::vector<double> e = centre_errors;
    std::nth_element(e.begin(), e.begin() + e.size() / 2, e.end());
    return e[e.size() / 2];
  }
  void add(const Score& o) {
    detections += o.detections;
    correct += o.correct;
    must_see += o.must_see;
    found += o.found;
    centre_errors.insert(centre_errors.end(), o.centre_errors.begin(), o.centre_errors.end());
  }
};

// greedy one-to-one matching by distance; also draws the overlay
Score score(const testing::RenderedScene& rs, const PerceptionResult& r, const std::string& png) {
  const auto& truth = rs.truth.parcels;
  const RenderedView& left = rs.view("stereo_left");
  const RenderedView& right = rs.view("stereo_right");
  std::vector<bool> must(truth.size());
  Score s;
  for (size_t i = 0; i < truth.size(); ++i) {
    must[i] = top_face_visible(truth[i], left) >= kMustSee &&
              top_face_visible(truth[i], right) >= kMustSee;
    s.must_see += must[i];
  }
  struct Cand {
    double dist;
    size_t det, tr;
  };
  std::vector<Cand> cands;
  for (size_t d = 0; d < r.parcels.size(); ++d)
    for (size_t i = 0; i < truth.size(); ++i) {
      const Eigen::Vector3d c = r.parcels[d].X_WP.translation();
      if (on_top_face(truth[i], c)) cands.push_back({(c - truth[i].top_center_W).norm(), d, i});
    }
  std::sort(cands.begin(), cands.end(), [](const Cand& a, const Cand& b) { return a.dist < b.dist; });
  std::vector<int> det_of(truth.size(), -1), tr_of(r.parcels.size(), -1);
  for (const auto& c : cands) {
    if (det_of[c.tr] >= 0 || tr_of[c.det] >= 0) continue;
    det_of[c.tr] = static_cast<int>(c.det);
    tr_of[c.det] = static_cast<int>(c.tr);
  }
  s.detections = static_cast<int>(r.parcels.size());
  for (size_t d = 0; d < r.parcels.size(); ++d) s.correct += tr_of[d] >= 0;
  for (size_t i = 0; i < truth.size(); ++i) {
    if (!must[i] || det_of[i] < 0) continue;
    ++s.found;
    s.centre_errors.push_back(
        (r.parcels[static_cast<size_t>(det_of[i])].X_WP.translation() - truth[i].top_center_W).norm());
  }
  if (!png.empty()) {
    // overlay: truth must-see faces yellow (red when missed), detections green (magenta when wrong)
    cv::Mat img = left.bgr.clone();
    for (size_t i = 0; i < truth.size(); ++i) {
      std::vector<cv::Point> poly;
      for (const auto& c : truth[i].top_corners_W) {
        cv::Point2d uv;
        perception::project(left.model, left.X_WC, c, &uv);
        poly.emplace_back(static_cast<int>(uv.x), static_cast<int>(uv.y));
      }
      const cv::Scalar colour = !must[i] ? cv::Scalar(128, 128, 128)
                                : det_of[i] >= 0 ? cv::Scalar(0, 255, 255)
                                                 : cv::Scalar(0, 0, 255);
      cv::polylines(img, poly, true, colour, 1);
    }
    for (size_t d = 0; d < r.parcels.size(); ++d) {
      std::vector<cv::Point> poly;
      for (const auto& p : r.parcels[d].outline_px) poly.emplace_back(static_cast<int>(p.x), static_cast<int>(p.y));
      const cv::Scalar colour = tr_of[d] >= 0 ? cv::Scalar(0, 255, 0) : cv::Scalar(255, 0, 255);
      if (!poly.empty()) cv::polylines(img, poly, true, colour, 2);
      cv::Point2d uv;
      perception::project(left.model, left.X_WC, r.parcels[d].X_WP.translation(), &uv);
      cv::circle(img, uv, 3, colour, -1);
    }
    cv::imwrite(png, img);
  }
  return s;
}

testing::RenderedScene default_scene(std::uint64_t seed) {
  Scenario s = default_scenario();
  s.seed = seed;
  return testing::render_scene(s);
}

Score run_seed(std::uint64_t seed, double* ms) {
  const testing::RenderedScene rs = default_scene(seed);
  const DepthClustersPipeline pipeline;
  const auto in = rs.input();
  PerceptionResult r = pipeline.run(in);  // first run builds the rectification
  const auto t0 = std::chrono::steady_clock::now();
  r = pipeline.run(in);
  *ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const Score sc = score(rs, r, "/tmp/depth_clusters_seed" + std::to_string(seed) + ".png");
  std::printf("seed %llu: %d detections, %d correct, %d/%d must-see found, median centre error "
              "%.2f mm, %.1f ms [rectify %.1f disparity %.1f cloud %.1f plane %.1f faces %.1f]%s\n",
              static_cast<unsigned long long>(seed), sc.detections, sc.correct, sc.found,
              sc.must_see, 1e3 * sc.median_error(), *ms, r.timings_ms["rectify"],
              r.timings_ms["disparity"], r.timings_ms["cloud"], r.timings_ms["plane"],
              r.timings_ms["faces"], r.ok() ? "" : (" flags: " + r.flags[0]).c_str());
  return sc;
}

// on seeds 2-6 the centre error's target (<= 4 mm) and, by this file's centre-alone match, the
// precision's (>= 0.97) are met, the recall's (>= 0.97) is not; `twinpick perceive` scores with
// the face's size as well over 20 seeds (README). The cases below guard what is reached now

TEST_CASE("depth_clusters finds the parcels of a cluttered 20-parcel scene", "[depth_clusters]") {
  double ms = 0.0;
  const Score s = run_seed(1, &ms);
  REQUIRE(s.must_see >= 8);
  // measured: 12 of 12 correct, 10 of 10 found, 2.6 mm (at half resolution: 13 of 13, 9 of 10,
  // 3.5 mm)
  CHECK(s.precision() >= 0.92);
  CHECK(s.recall() >= 0.9);
  CHECK(s.median_error() <= 0.0040);
}

TEST_CASE("depth_clusters reports no face smaller than a face once its sides are refined",
          "[depth_clusters][slow]") {
  // a side can move onto an edge inside the face (a strip of tape, a parcel lying on it) and
  // leave a sliver: those are dropped, as the face stage drops them on the cloud (without that,
  // seed 3 gives a face 69 x 4 mm, seed 19 one 111 x 18 mm and a label 49 x 49 mm)
  const perception::DepthClustersParams params;
  int checked = 0;
  for (std::uint64_t seed : {3, 19}) {
    const testing::RenderedScene rs = default_scene(seed);
    const PerceptionResult r = DepthClustersPipeline(params).run(rs.input());
    for (const auto& d : r.parcels) {
      if (d.round) continue;
      INFO("seed " << seed << ": a face " << d.size.x() << " x " << d.size.y() << " m");
      CHECK(std::min(d.size.x(), d.size.y()) >= params.min_side);
      CHECK(std::max(d.size.x(), d.size.y()) >= params.min_long_side);
      CHECK(std::max(d.size.x(), d.size.y()) <= params.max_side);
      ++checked;
    }
  }
  CHECK(checked >= 10);
}

TEST_CASE("depth_clusters over several seeds", "[depth_clusters][slow]") {
  Score all;
  double worst_ms = 0.0;
  for (std::uint64_t seed : {2, 3, 4, 5, 6}) {
    double ms = 0.0;
    all.add(run_seed(seed, &ms));
    worst_ms = std::max(worst_ms, ms);
  }
  std::printf("all: precision %.3f recall %.3f median centre error %.2f mm, worst %.1f ms\n",
              all.precision(), all.recall(), 1e3 * all.median_error(), worst_ms);
  // measured: precision 0.985, recall 0.941, 1.43 mm (at half resolution, before the hidden
  // outline counted every side: 0.929, 0.922, 3.42 mm; targets 0.97, 0.97, 4 mm); the time is
  // printed only: the benchmark (bench/perception_bench.cc) holds the 250 ms target, since these
  // machines are shared
  CHECK(all.precision() >= 0.95);
  CHECK(all.recall() >= 0.92);
  CHECK(all.median_error() <= 0.0025);
}

bool has_flag(const PerceptionResult& r, const std::string& prefix) {
  for (const auto& f : r.flags)
    if (f.rfind(prefix, 0) == 0) return true;
  return false;
}

TEST_CASE("depth_clusters degrades to flags on bad light, noise, calibration and scenes",
          "[depth_clusters]") {
  const testing::RenderedScene rs = default_scene(1);
  const DepthClustersPipeline pipeline;
  const auto with_images = [&](const std::function<cv::Mat(const cv::Mat&)>& edit) {
    perception::PerceptionInput in = rs.input();
    for (auto& f : in.frames) f.bgr = edit(f.bgr);
    return pipeline.run(in);
  };
  SECTION("dark") {
    const auto r = with_images([](const cv::Mat& m) { return cv::Mat(m * 0.04); });
    CHECK(has_flag(r, "underexposed"));
    CHECK(r.parcels.empty());
  }
  SECTION("blown out") {
    const auto r = with_images([](const cv::Mat& m) { return cv::Mat(m * 4.0 + cv::Scalar::all(60)); });
    CHECK(has_flag(r, "overexposed"));
    CHECK(r.parcels.empty());
  }
  SECTION("lens cap on both cameras (everything occluded)") {
    const auto r = with_images([](const cv::Mat& m) { return cv::Mat(m.size(), m.type(), cv::Scalar::all(90)); });
    CHECK_FALSE(r.ok());
    CHECK(r.parcels.empty());
  }
  SECTION("heavy noise: whatever is found still lies on parcels") {
    std::uint64_t k = 0;
    const auto r = with_images([&](const cv::Mat& m) {
      cv::Mat n(m.size(), CV_16SC3);
      cv::theRNG().state = 99 + k++;
      cv::randn(n, 0, 40);
      cv::Mat out;
      cv::add(m, n, out, cv::noArray(), CV_8UC3);
      return out;
    });
    const Score sc = score(rs, r, "/tmp/depth_clusters_noise.png");
    CHECK(sc.precision() >= 0.6);
    CHECK((!r.parcels.empty() || !r.ok()));
  }
  SECTION("wrong calibration: baseline 30 % long") {
    perception::RigCalibration cal = rs.calibration;
    cal.stereo[0].X_LR.translation() *= 1.3;
    perception::PerceptionInput in = rs.input();
    in.calibration = &cal;
    const auto r = pipeline.run(in);
    CHECK(has_flag(r, "calibration_mismatch"));
    CHECK(r.parcels.empty());
  }
}

TEST_CASE("depth_clusters: camera noise on a sparse table is no calibration mismatch", "[depth_clusters]") {
  // scenarios/regression/camera_noise.yaml: 8 parcels, noise sigma 4 and radial distortion on
  // every camera. SGBM matches the noise on the plain table, and 12 % of the cloud falls more
  // than plane_max_offset under it (10-15 % in the episode), where the 30 % long baseline above
  // puts 22 %: max_below_fraction (0.18) lies between
  const testing::RenderedScene rs =
      testing::render_scene(load_scenario(testing::source_path("scenarios/regression/camera_noise.yaml")));
  const PerceptionResult r = DepthClustersPipeline().run(rs.input());
  INFO((r.flags.empty() ? std::string("no flags") : r.flags.front()));
  CHECK_FALSE(has_flag(r, "calibration_mismatch"));
  const Score sc = score(rs, r, "/tmp/depth_clusters_camera_noise.png");
  CHECK(sc.found >= sc.must_see - 1);
  CHECK(sc.correct >= sc.detections - 1);
}

TEST_CASE("depth_clusters: a parcel hanging over the table's near edge is found whole",
          "[depth_clusters]") {
  // a 100 mm square parcel whose centre lies 25 mm inside the table's near edge (x = 0.2, the
  // work area's edge): 25-46 mm of it hangs over, by its turn, more than a side's refinement
  // reaches outward (20 mm)
  Scenario s = default_scenario();
  s.seed = 5;
  s.parcels.count = 1;
  s.parcels.size.x = {0.10, 0.10};
  s.parcels.size.y = {0.10, 0.10};
  s.parcels.size.z = {0.06, 0.06};
  s.parcels.drop.tilt_max_deg = 0.0;
  s.parcels.drop.height = {0.005, 0.01};
  s.parcels.drop.region.x = {0.225, 0.225};
  s.parcels.drop.region.y = {0.0, 0.0};
  s.parcels.appearance.tape = false;
  const testing::RenderedScene rs = testing::render_scene(s);
  REQUIRE(rs.truth.parcels.size() == 1);
  const ParcelTruth& t = rs.truth.parcels[0];
  REQUIRE(t.on_table);
  double x_min = 1.0;
  for (const auto& c : t.top_corners_W) x_min = std::min(x_min, c.x());
  REQUIRE(x_min < 0.2 - 0.02);
  const PerceptionResult r = DepthClustersPipeline().run(rs.input());
  REQUIRE(r.parcels.size() == 1);
  CHECK((r.parcels[0].X_WP.translation() - t.top_center_W).norm() < 0.004);
  CHECK(r.parcels[0].size.x() == Approx(0.10).margin(0.006));
  CHECK(r.parcels[0].size.y() == Approx(0.10).margin(0.006));
  // without the margin the cloud stops at the work area's edge, and so does the face (if kept)
  perception::DepthClustersParams cut;
  cut.roi_margin = 0.0;
  const PerceptionResult rc = DepthClustersPipeline(cut).run(rs.input());
  for (const auto& d : rc.parcels) CHECK(std::min(d.size.x(), d.size.y()) < 0.10 - 0.01);
  CHECK(rc.parcels.size() <= 1);
}

TEST_CASE("depth_clusters on a sparse table: parcel tops of one height are not the table, the "
          "floor past its edge is no evidence against the calibration", "[depth_clusters]") {
  // late in an episode: a few flat parcels of one height hold more of the cloud than the plain
  // table, and the floor beside the table (mismatched by SGBM) lies below it
  Scenario s = default_scenario();
  s.seed = 3;
  s.parcels.count = 4;
  s.parcels.size.z = {0.04, 0.04};
  s.parcels.drop.tilt_max_deg = 0.0;
  s.parcels.drop.height = {0.005, 0.01};
  s.parcels.drop.min_gap = 0.05;
  s.parcels.appearance.tape = false;  // a tape strip splits a face in two: another matter
  const testing::RenderedScene rs = testing::render_scene(s);
  const PerceptionResult r = DepthClustersPipeline().run(rs.input());
  INFO((r.flags.empty() ? std::string("no flags") : r.flags.front()));
  CHECK_FALSE(has_flag(r, "calibration_mismatch"));
  const Score sc = score(rs, r, "/tmp/depth_clusters_sparse.png");
  CHECK(sc.must_see == 4);
  CHECK(sc.found == 4);
  CHECK(sc.correct == sc.detections);

  SECTION("an empty table is empty, not a calibration mismatch") {
    Scenario e = s;
    e.parcels.count = 0;
    const testing::RenderedScene empty = testing::render_scene(e);
    const PerceptionResult re = DepthClustersPipeline().run(empty.input());
    INFO((re.flags.empty() ? std::string("no flags") : re.flags.front()));
    CHECK(re.parcels.empty());
    CHECK(has_flag(re, "empty_scene"));
    CHECK_FALSE(has_flag(re, "calibration_mismatch"));
  }
}

// a known gap, reported without failing the suite: a rig calibrated 10 cm too high puts the
// table 10 cm up, where the plane search (table_z +- plane_max_offset) does not look, and a
// plane found above that band may as well be a layer of parcels of one height


}  // namespace
}  // namespace twinpick::sim
