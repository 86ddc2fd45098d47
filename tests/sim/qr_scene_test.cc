// QrPipeline on rendered scenes: every readable label seen with >= 4 px per module is decoded,
// no payload is ever wrong, and label poses land on the truth label centres.
#include <catch2/catch.hpp>
#include <chrono>
#include <cstdio>
#include <opencv2/core.hpp>
#include <cstdlib>
#include <opencv2/imgcodecs.hpp>
#include <set>

#include "perception/qr.h"
#include "sim/labels.h"
#include "tests/support/perception_fixtures.h"
#include "tests/support/sim_fixtures.h"

namespace twinpick::perception {
namespace {

// Upright parcels under two close cameras straight above (modules ~4-5 px at 1280x720) and a
// farther one (~3 px).
sim::Scenario label_scene(std::uint64_t seed) {
  sim::Scenario s = testing::small_scenario(7, seed, 1280, 720);
  s.parcels.size.x = {0.09, 0.16};
  s.parcels.size.y = {0.08, 0.12};
  s.parcels.size.z = {0.05, 0.07};
  s.parcels.drop.region.x = {0.50, 0.70};
  s.parcels.drop.region.y = {-0.22, 0.22};
  s.parcels.drop.height = {0.0, 0.01};
  s.parcels.drop.tilt_max_deg = 10.0;
  s.parcels.settle.cache = true;
  s.cameras.clear();
  const auto camera = [](const std::string& name, double y, double z, double fovy) {
    sim::Camera c;
    c.name = name;
    c.width = 1280;
    c.height = 720;
    c.fovy = fovy;
    c.pose.position = {0.6, y, z};
    c.pose.look_at = sim::Vec3{0.6, y, 0.0};
    c.pose.up = {1.0, 0.0, 0.0};
    return c;
  };
  s.cameras.push_back(camera("close_left", 0.12, 0.40, 45.0));
  s.cameras.push_back(camera("close_right", -0.12, 0.40, 45.0));
  s.cameras.push_back(camera("far", 0.0, 0.62, 45.0));
  return s;
}

struct Tally {
  int eligible = 0, decoded = 0, wrong = 0, misplaced = 0, small_seen = 0, small_decoded = 0;
  std::vector<double> pose_mm;
  double ms = 0.0;
  int frames = 0;
};

// module size of a truth label in a view, px
double truth_module_px(const sim::ParcelTruth& t, double label_size, const Frame& f) {
  const int n = sim::qr_modules(t.payload);
  const double symbol = label_size * n / (n + 4.0);
  const Eigen::Vector3d x = t.X_WP.linear().col(0) * (0.5 * symbol);
  cv::Point2d a, b;
  if (!project(f.model, f.X_WC, t.label_center_W - x, &a) || !project(f.model, f.X_WC, t.label_center_W + x, &b))
    return 0.0;
  return std::hypot(a.x - b.x, a.y - b.y) / n;
}

void score_scene(const testing::RenderedScene& rs, const QrPipeline& pipeline, Tally* tally) {
  PerceptionInput in = rs.input();
  const auto t0 = std::chrono::steady_clock::now();
  const PerceptionResult res = pipeline.run(in);
  tally->ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  tally->frames += static_cast<int>(pipeline.cameras().size());
  std::set<std::string> truth_payloads;
  for (const auto& t : rs.truth.parcels)
    if (t.has_label) truth_payloads.insert(t.payload);
  for (const auto& b : rs.scenario.cell.bins)
    truth_payloads.insert(b.label.empty() ? "BIN:" + std::to_string(b.id) : b.label);
  for (const auto& l : res.labels) {
    if (!truth_payloads.count(l.payload)) {
      ++tally->wrong;
      std::printf("  wrong payload '%s' on %s\n", l.payload.c_str(), l.camera.c_str());
    }
  }
  for (const std::string& cam : pipeline.cameras()) {
    const Frame* f = in.frame(cam);
    REQUIRE(f != nullptr);
    for (std::size_t i = 0; i < rs.truth.parcels.size(); ++i) {
      const auto& t = rs.truth.parcels[i];
      const auto vis = t.visible_fraction.find(cam);
      if (!t.label_readable || !t.label_up || !t.fully_exposed || vis == t.visible_fraction.end() ||
          vis->second < 0.98)
        continue;
      const double label_size = rs.world->spec().parcels[i].label_size;
      const double module = truth_module_px(t, label_size, *f);
      cv::Point2d uv;
      if (!project(f->model, f->X_WC, t.label_center_W, &uv) || uv.x < 40 || uv.y < 40 ||
          uv.x > f->bgr.cols - 40 || uv.y > f->bgr.rows - 40)
        continue;
      const LabelReading* read = nullptr;
      for (const auto& l : res.labels)
        if (l.camera == cam && l.payload == t.payload) read = &l;
      if (module < 4.0) {
        ++tally->small_seen;
        tally->small_decoded += read != nullptr;
        continue;
      }
      ++tally->eligible;
      if (!read) {
        // a look at what was missed: $TWINPICK_OVERLAY_DIR/qr_missed_<payload>_<camera>.png
        if (const char* dir = std::getenv("TWINPICK_OVERLAY_DIR")) {
          std::string name = t.payload;
          for (char& ch : name)
            if (ch == ':' || ch == ';') ch = '_';
          cv::imwrite(std::string(dir) + "/qr_missed_" + name + "_" + cam + ".png", f->bgr);
        }
        std::printf("  missed '%s' on %s (%.1f px/module)\n", t.payload.c_str(), cam.c_str(), module);
        continue;
      }
      ++tally->decoded;
      if (std::hypot(read->center_px.x - uv.x, read->center_px.y - uv.y) > 3.0 * module) ++tally->misplaced;
      if (read->X_WL) tally->pose_mm.push_back(1e3 * (read->X_WL->translation() - t.label_center_W).norm());
    }
  }
}

TEST_CASE("qr: labels with >= 4 px per module are decoded, never wrongly", "[qr][slow]") {
  cv::setNumThreads(1);
  QrParams params;
  params.cameras = {"close_left", "close_right", "far"};
  params.payload_regex = "BIN:[0-9]+(;ID:P[0-9]{4})?";
  const QrPipeline pipeline(params);
  Tally tally;
  for (int k = 0; k < 12; ++k) score_scene(testing::render_scene(label_scene(200 + k)), pipeline, &tally);
  std::sort(tally.pose_mm.begin(), tally.pose_mm.end());
  const double pose_median = tally.pose_mm.empty() ? 1e9 : tally.pose_mm[tally.pose_mm.size() / 2];
  std::printf("qr: decoded %d/%d (>= 4 px/module), %d/%d below 4 px/module, wrong %d, misplaced %d, "
              "pose median %.2f mm, %.1f ms/frame\n",
              tally.decoded, tally.eligible, tally.small_decoded, tally.small_seen, tally.wrong,
              tally.misplaced, pose_median, tally.ms / std::max(1, tally.frames));
  REQUIRE(tally.eligible >= 15);
  CHECK(tally.decoded >= 0.99 * tally.eligible);
  CHECK(tally.wrong == 0);
  CHECK(tally.misplaced == 0);
  CHECK(pose_median < 5.0);
}

}  // namespace
}  // namespace twinpick::perception
