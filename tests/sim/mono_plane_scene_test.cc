// MonoPlanePipeline on rendered single-layer scenes: top-face centres and yaws against ground
// truth (the top-face fit at the known height, and the paper's silhouette rectangle).
// TWINPICK_OVERLAY_DIR writes overlays (truth green, detections red); TWINPICK_MONO_VERBOSE
// prints every matched parcel's error.
#include <catch2/catch.hpp>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "perception/grasp.h"
#include "perception/mono_plane.h"
#include "tests/support/perception_fixtures.h"
#include "tests/support/sim_fixtures.h"

namespace twinpick::perception {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kHeight = 0.06;  // m, every parcel's height

// Single layer: equal heights, a sparse low drop without tilt, only the top camera at 1280x720.
sim::Scenario single_layer(std::uint64_t seed, int count, sim::Palette palette) {
  sim::Scenario s = testing::small_scenario(count, seed, 1280, 720);
  s.parcels.size.x = {0.10, 0.18};
  s.parcels.size.y = {0.07, 0.12};
  s.parcels.size.z = {kHeight, kHeight};
  s.parcels.drop.region.x = {0.30, 0.76};
  s.parcels.drop.region.y = {-0.36, 0.36};
  s.parcels.drop.height = {0.0, 0.005};
  s.parcels.drop.tilt_max_deg = 0.0;
  s.parcels.appearance.palette = palette;
  s.parcels.settle.cache = true;  // in $TWINPICK_CACHE_DIR when set
  std::vector<sim::Camera> cams;
  for (const auto& c : s.cameras)
    if (c.name == "top") cams.push_back(c);
  s.cameras = cams;
  return s;
}

struct Errors {
  std::vector<double> center_mm, yaw_deg;
  int eligible = 0, found = 0, false_positives = 0;
};

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Eligible truth: upright boxes on the table, nothing on them, not on anything, fully seen.
// Each is matched to the nearest detected centre (within 30 mm).
void score(const testing::RenderedScene& rs, const PerceptionResult& res, Errors* e) {
  std::vector<bool> used(res.parcels.size(), false);
  for (const auto& t : rs.truth.parcels) {
    const auto vis = t.visible_fraction.find("top");
    const bool eligible = t.on_table && t.fully_exposed && t.resting_on.empty() &&
                          (t.top_axis == "+z" || t.top_axis == "-z") &&
                          vis != t.visible_fraction.end() && vis->second > 0.98;
    if (!eligible) continue;
    ++e->eligible;
    int best = -1;
    double best_d = 0.03;
    for (std::size_t i = 0; i < res.parcels.size(); ++i) {
      const double d = (res.parcels[i].X_WP.translation() - t.top_center_W).norm();
      if (d < best_d) {
        best_d = d;
        best = static_cast<int>(i);
      }
    }
    if (best < 0) continue;
    used[best] = true;
    ++e->found;
    const ParcelDetection& d = res.parcels[best];
    e->center_mm.push_back(1e3 * (d.X_WP.translation() - t.top_center_W).head<2>().norm());
    if (std::getenv("TWINPICK_MONO_VERBOSE")) {
      const Eigen::Vector3d err = 1e3 * (d.X_WP.translation() - t.top_center_W);
      std::printf("  %s at (%.3f, %.3f, %.3f): error (%.2f, %.2f, %.2f) mm, size %.1f x %.1f mm (truth %.1f x %.1f)\n",
                  t.id.c_str(), t.top_center_W.x(), t.top_center_W.y(), t.top_center_W.z(), err.x(), err.y(), err.z(),
                  1e3 * d.size.x(), 1e3 * d.size.y(), 1e3 * std::max(t.size.x(), t.size.y()), 1e3 * std::min(t.size.x(), t.size.y()));
    }
    // truth yaw: the top face's long side
    const auto& c = t.top_corners_W;
    Eigen::Vector3d ab = c[1] - c[0], bc = c[2] - c[1];
    const Eigen::Vector3d long_side = ab.norm() >= bc.norm() ? ab : bc;
    const double yaw_true = fold_yaw(std::atan2(long_side.y(), long_side.x()));
    e->yaw_deg.push_back(yaw_difference(d.yaw, yaw_true) * 180.0 / kPi);
  }
  // detections far from every truth centre (any truth, eligible or not)
  for (std::size_t i = 0; i < res.parcels.size(); ++i) {
    double nearest = 1e9;
    for (const auto& t : rs.truth.parcels)
      nearest = std::min(nearest, (res.parcels[i].X_WP.translation() - t.top_center_W).norm());
    if (nearest > 0.05) {
      ++e->false_positives;
      if (std::getenv("TWINPICK_MONO_VERBOSE")) {
        const Eigen::Vector3d q = res.parcels[i].X_WP.translation();
        std::printf("  false detection at (%.3f, %.3f), %.0f x %.0f mm\n", q.x(), q.y(),
                    1e3 * res.parcels[i].size.x(), 1e3 * res.parcels[i].size.y());
      }
    }
  }
}

Errors run_scenes(const MonoPlaneParams& params, sim::Palette palette, int scenes, double* ms) {
  Errors e;
  MonoPlanePipeline pipeline(params);
  double total_ms = 0.0;
  int runs = 0;
  for (int k = 0; k < scenes; ++k) {
    const auto rs = testing::render_scene(single_layer(100 + k, 5, palette));
    const PerceptionInput in = rs.input();
    const PerceptionResult res = pipeline.run(in);
    INFO("flags: " << (res.flags.empty() ? "" : res.flags[0]));
    CHECK(res.ok());
    score(rs, res, &e);
    // overlays for a look: $TWINPICK_OVERLAY_DIR/mono_plane_<seed>.png (truth green, found red)
    if (const char* dir = std::getenv("TWINPICK_OVERLAY_DIR")) {
      cv::Mat img = in.frame("top")->bgr.clone();
      for (const auto& t : rs.truth.parcels) {
        std::vector<cv::Point> poly;
        for (const auto& q : t.top_corners_W) {
          cv::Point2d uv;
          if (project(in.frame("top")->model, in.frame("top")->X_WC, q, &uv)) poly.emplace_back(uv);
        }
        cv::polylines(img, poly, true, cv::Scalar(0, 255, 0), 1);
      }
      for (const auto& d : res.parcels) {
        std::vector<cv::Point> poly(d.outline_px.begin(), d.outline_px.end());
        cv::polylines(img, poly, true, cv::Scalar(0, 0, 255), 1);
      }
      cv::imwrite(std::string(dir) + "/mono_plane_" + std::to_string(100 + k) + ".png", img);
    }
    // time per frame: best of 5 (one thread)
    double best = 1e9;
    for (int r = 0; r < 5; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      (void)pipeline.run(in);
      best = std::min(best, std::chrono::duration<double, std::milli>(
                                std::chrono::steady_clock::now() - t0).count());
    }
    total_ms += best;
    ++runs;
  }
  *ms = total_ms / runs;
  return e;
}

void report(const char* what, const Errors& e, double ms) {
  std::vector<double> c = e.center_mm, y = e.yaw_deg;
  std::sort(c.begin(), c.end());
  std::sort(y.begin(), y.end());
  const auto p90 = [](const std::vector<double>& v) { return v.empty() ? 0.0 : v[v.size() * 9 / 10]; };
  std::printf("mono_plane %-28s found %d/%d, false %d, centre median %.2f mm p90 %.2f mm, yaw "
              "median %.2f deg p90 %.2f deg, %.1f ms/frame\n",
              what, e.found, e.eligible, e.false_positives, median(c), p90(c), median(y), p90(y), ms);
}

MonoPlaneParams known_height() {
  MonoPlaneParams p;
  p.top_height = kHeight;
  return p;
}

TEST_CASE("mono_plane: top faces of a single layer at the known height", "[mono_plane][slow]") {
  cv::setNumThreads(1);
  double ms = 0.0;
  const Errors e = run_scenes(known_height(), sim::Palette::kCardboard, 6, &ms);
  report("cardboard, top-face fit", e, ms);
  REQUIRE(e.eligible >= 16);
  CHECK(e.found >= 0.9 * e.eligible);
  CHECK(e.false_positives <= 1);  // seed 100 drops a box leaning on another: not a single layer
  CHECK(median(e.center_mm) <= 1.5);
  CHECK(median(e.yaw_deg) <= 1.0);
  CHECK(ms <= 15.0 * 2.0);  // target 15 ms on one core; margin for a loaded machine
}

TEST_CASE("mono_plane: mixed palette at the known height", "[mono_plane][slow]") {
  cv::setNumThreads(1);
  double ms = 0.0;
  const Errors e = run_scenes(known_height(), sim::Palette::kMixed, 6, &ms);
  report("mixed, top-face fit", e, ms);
  REQUIRE(e.eligible >= 16);
  CHECK(e.found >= 0.8 * e.eligible);
  CHECK(median(e.center_mm) <= 1.5);
  CHECK(median(e.yaw_deg) <= 1.0);
}

TEST_CASE("mono_plane: the paper's silhouette rectangle on the same scenes", "[mono_plane][slow]") {
  // rendered side faces are mostly too dark to be segmented, so the paper's rectangle is close
  // here; its bias far off axis is shown on drawn boxes (tests/perception/mono_plane_test.cc)
  cv::setNumThreads(1);
  MonoPlaneParams paper = known_height();
  paper.refine_top_face = false;
  paper.split_touching = false;
  double ms_paper = 0.0;
  const Errors e = run_scenes(paper, sim::Palette::kCardboard, 6, &ms_paper);
  report("cardboard, paper rectangle", e, ms_paper);
  REQUIRE(e.eligible >= 16);
  CHECK(e.found >= 0.8 * e.eligible);
  CHECK(median(e.center_mm) <= 2.0);
  CHECK(median(e.yaw_deg) <= 1.0);
}

}  // namespace
}  // namespace twinpick::perception
