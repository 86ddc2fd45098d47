// The evaluator against hand-made truth: matching, precision/recall, errors, label checks.
#include "sim/evaluate.h"

#include <catch2/catch.hpp>

#include "perception/grasp.h"
#include "sim/episode.h"

namespace twinpick::sim {
namespace {

ParcelTruth parcel(int index, const Eigen::Vector3d& top_center, bool exposed = true) {
  ParcelTruth t;
  t.index = index;
  t.id = "P000" + std::to_string(index + 1);
  t.on_table = true;
  t.fully_exposed = exposed;
  t.top_center_W = top_center;
  const Eigen::Vector3d u(0.1, 0, 0), v(0, 0.05, 0);
  t.top_corners_W = {top_center + u + v, top_center - u + v, top_center - u - v, top_center + u - v};
  t.has_label = t.label_readable = t.label_up = true;
  t.payload = "BIN:1;ID:" + t.id;
  t.label_center_W = top_center;
  return t;
}

perception::ParcelDetection detect(const ParcelTruth& t, const Eigen::Vector3d& shift) {
  std::array<Eigen::Vector3d, 4> c = t.top_corners_W;
  for (auto& p : c) p += shift;
  return perception::detection_from_corners(c, Eigen::Vector3d(0.5, 0, 1.2));
}

}  // namespace

TEST_CASE("score_perception: matches, misses, false positives and errors", "[evaluate]") {
  GroundTruth truth;
  truth.parcels = {parcel(0, {0.4, 0.0, 0.05}), parcel(1, {0.6, 0.2, 0.08}),
                   parcel(2, {0.6, -0.2, 0.04}, false)};
  perception::PerceptionResult result;
  result.pipeline = "test";
  result.parcels.push_back(detect(truth.parcels[0], {0.002, 0.0, 0.0}));  // 2 mm off
  result.parcels.push_back(detect(truth.parcels[2], {0.0, 0.0, 0.0}));    // exact, not exposed
  result.parcels.push_back(detect(parcel(3, {0.9, 0.4, 0.05}), {0, 0, 0}));  // nothing there
  EvalOptions opt;  // no cameras: visibility is not checked
  opt.top_visible_min = 0.0;
  opt.exposed_only = true;
  const PerceptionScore s = score_perception(result, truth, {}, opt);
  CHECK(s.detections == 3);
  CHECK(s.expected == 2);  // parcel 2 is covered
  CHECK(s.true_positives == 2);
  CHECK(s.false_positives == 1);
  CHECK(s.false_positive_detections == std::vector<int>{2});
  CHECK(s.missed == 1);  // parcel 1
  CHECK(s.precision == Approx(2.0 / 3.0));
  CHECK(s.recall == Approx(0.5));
  CHECK(s.parcels[0].center_error == Approx(0.002));
  CHECK(s.parcels[0].corner_error == Approx(0.002));
  CHECK(s.parcels[0].yaw_error == Approx(0.0).margin(1e-9));
  CHECK(s.parcels[2].center_error == Approx(0.0).margin(1e-12));
  CHECK(s.center_mm.n == 2);
  CHECK(s.center_mm.max == Approx(2.0));
}

TEST_CASE("score_perception: a face found at the right place with the wrong size is no match",
          "[evaluate]") {
  GroundTruth truth;
  truth.parcels = {parcel(0, {0.4, 0.0, 0.05}), parcel(1, {0.6, 0.2, 0.05})};  // 200 x 100 mm tops
  // parcel 0: a detection centred on it but twice as long (two parcels merged); parcel 1: one
  // 25 mm short on each side (within 30 %)
  auto scaled = [](const ParcelTruth& t, double sx, double sy) {
    std::array<Eigen::Vector3d, 4> c = t.top_corners_W;
    for (auto& p : c) {
      const Eigen::Vector3d d = p - t.top_center_W;
      p = t.top_center_W + Eigen::Vector3d(d.x() * sx, d.y() * sy, d.z());
    }
    return perception::detection_from_corners(c, Eigen::Vector3d(0.5, 0, 1.2));
  };
  perception::PerceptionResult result;
  result.parcels = {scaled(truth.parcels[0], 2.0, 1.0), scaled(truth.parcels[1], 0.875, 0.75)};
  EvalOptions opt;
  opt.top_visible_min = 0.0;
  PerceptionScore s = score_perception(result, truth, {}, opt);
  CHECK(s.true_positives == 1);
  CHECK(s.false_positives == 1);
  CHECK(s.wrong_size == 1);
  CHECK(s.false_positive_detections == std::vector<int>{0});
  CHECK(s.parcels[0].detection == -1);
  CHECK(s.parcels[1].detection == 1);
  CHECK(s.missed == 1);
  // the centre alone (size_tolerance 0) takes both
  opt.size_tolerance = 0.0;
  s = score_perception(result, truth, {}, opt);
  CHECK(s.true_positives == 2);
  CHECK(s.wrong_size == 0);
}

TEST_CASE("score_perception: a cylinder's cap is scored as the disc it is", "[evaluate]") {
  // a disc 60 mm across, its cap up at z = 0.03, under a camera looking down from 1.15 m
  ParcelTruth t = parcel(0, {0.5, 0.0, 0.03});
  t.shape = ParcelShape::kCylinder;
  t.top_axis = "+z";
  const double r = 0.03;
  const Eigen::Vector3d o = t.top_center_W, u(r, 0, 0), v(0, r, 0);
  t.top_corners_W = {o + u + v, o - u + v, o - u - v, o + u - v};
  REQUIRE(t.round_top());
  GroundTruth truth;
  truth.parcels = {t};
  RenderedView view;
  view.camera = "top";
  view.model.size = cv::Size(640, 480);
  view.model.K = cv::Matx33d(600, 0, 319.5, 0, 600, 239.5, 0, 0, 1);
  view.X_WC.linear() << 0, -1, 0, -1, 0, 0, 0, 0, -1;
  view.X_WC.translation() = Eigen::Vector3d(0.5, 0.0, 1.15);
  // its segmentation: the disc alone (the square round it is 27 % more)
  view.seg = cv::Mat(view.model.size, CV_32S, cv::Scalar(kSegBackground));
  for (int y = 0; y < view.seg.rows; ++y)
    for (int x = 0; x < view.seg.cols; ++x) {
      const double dx = -(y - 239.5) / 600 * 1.12, dy = -(x - 319.5) / 600 * 1.12;
      if (std::hypot(dx, dy) < r) view.seg.at<int>(y, x) = 1;
    }
  CHECK(top_face_visible(t, view) > 0.97);
  // a round detection 1 mm off, its square turned 30 deg (a disc's square has no yaw), and a
  // square one at the true place
  Eigen::Matrix3d R = Eigen::AngleAxisd(M_PI / 6, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  std::array<Eigen::Vector3d, 4> c;
  for (int k = 0; k < 4; ++k) c[k] = o + Eigen::Vector3d(0.001, 0, 0) + R * (t.top_corners_W[k] - o);
  perception::PerceptionResult result;
  result.parcels.push_back(perception::detection_from_corners(c, view.X_WC.translation()));
  result.parcels.back().round = true;
  EvalOptions opt;
  opt.cameras = {"top"};
  PerceptionScore s = score_perception(result, truth, {view}, opt);
  REQUIRE(s.true_positives == 1);
  CHECK(s.parcels[0].round);
  // the mean distance of two circles 1 mm apart: 2/pi mm
  CHECK(s.parcels[0].corner_error == Approx(0.002 / M_PI).margin(0.0001));
  CHECK(s.yaw_deg.n == 0);
  // the square's corners lie r (sqrt 2 - 1) off the rim
  result.parcels[0] = perception::detection_from_corners(t.top_corners_W, view.X_WC.translation());
  s = score_perception(result, truth, {view}, opt);
  CHECK(s.parcels[0].corner_error == Approx(r * (std::sqrt(2.0) - 1)).margin(0.0005));
}

TEST_CASE("score_perception: a wrong payload is counted, bin labels are not", "[evaluate]") {
  GroundTruth truth;
  truth.parcels = {parcel(0, {0.4, 0.0, 0.05}), parcel(1, {0.6, 0.2, 0.08})};
  perception::PerceptionResult result;
  perception::LabelReading good, wrong, bin;
  good.payload = truth.parcels[0].payload;
  good.X_WL = Eigen::Isometry3d(Eigen::Translation3d(truth.parcels[0].label_center_W));
  wrong.payload = truth.parcels[0].payload;  // read at parcel 1's place
  wrong.X_WL = Eigen::Isometry3d(Eigen::Translation3d(truth.parcels[1].label_center_W));
  bin.payload = "BIN:1";
  result.labels = {good, wrong, bin};
  EvalOptions opt;
  opt.bin_labels = {"BIN:1"};
  const PerceptionScore s = score_perception(result, truth, {}, opt);
  CHECK(s.labels_read == 1);
  CHECK(s.labels_wrong == 1);
}

TEST_CASE("summarize: median, nearest-rank p95, max", "[evaluate]") {
  std::vector<double> v;
  for (int i = 1; i <= 20; ++i) v.push_back(i);
  const Stats s = summarize(v);
  CHECK(s.median == Approx(10.5));
  CHECK(s.p95 == Approx(19.0));
  CHECK(s.max == Approx(20.0));
  CHECK(summarize({}).n == 0);
}

TEST_CASE("expected_bin: the label's bin when it faced up as picked or was read, else reject", "[evaluate]") {
  const Scenario s = default_scenario();  // bins 1-3, reject bin 4
  ParcelTruth p;
  p.bin_id = 2;
  p.label_readable = true;
  p.label_up = true;
  CHECK(expected_bin(p, s, false) == 2);
  // label on a side when picked: the reject bin (whatever way up it lands there)
  p.label_up = false;
  CHECK(expected_bin(p, s, false) == 4);
  // ... unless the stack read it all the same
  CHECK(expected_bin(p, s, true) == 2);
  // a damaged label: the reject bin, up or not
  p.label_readable = false;
  p.label_up = true;
  CHECK(expected_bin(p, s, false) == 4);
}

}  // namespace twinpick::sim

namespace twinpick::sim {

TEST_CASE("PlaceLog: a parcel the tool does not carry is followed off the table and out of its bin",
          "[evaluate]") {
  PlaceLog log({"table", "table", "table"});
  // pick 0 takes parcel 1 to bin 2; its neighbour 0 is knocked off the table on the way up
  log.observe(1.0, "approach", 0, {"table", "table", "table"});
  log.start_carrying(1, 0);
  log.observe(2.0, "grasp", 0, {"table", "table", "table"});
  log.observe(2.5, "lift", 0, {"floor", "table", "table"});
  log.observe(3.5, "transfer", 0, {"floor", "bin 2", "table"});
  log.observe(3.7, "release", 0, {"floor", "bin 2", "table"});
  log.end_carrying(3.7, "release", {"floor", "bin 2", "table"});
  // pick 1's approach bounces parcel 1 out of its bin
  log.observe(4.5, "approach", 1, {"floor", "bin 1", "table"});
  REQUIRE(log.moves(0).size() == 1);
  CHECK(log.moves(0)[0].t == 2.5);
  CHECK(log.moves(0)[0].during == "lift");
  CHECK(log.moves(0)[0].pick == 0);
  CHECK(log.moves(0)[0].from == "table");
  CHECK(log.moves(0)[0].to == "floor");
  // the carried parcel's way to its bin is no move; what happened to it afterwards is
  REQUIRE(log.moves(1).size() == 1);
  CHECK(log.moves(1)[0].from == "bin 2");
  CHECK(log.moves(1)[0].to == "bin 1");
  CHECK(log.moves(1)[0].during == "approach");
  CHECK(log.moves(1)[0].pick == 1);
  CHECK(log.moves(2).empty());
  CHECK(log.carrying_pick() == -1);
}

TEST_CASE("PlaceLog: a grasp that fails carries nothing any more", "[evaluate]") {
  PlaceLog log({"table"});
  log.start_carrying(0, 3);
  CHECK(log.carrying_pick() == 3);
  log.observe(1.0, "lift", 3, {"floor"});  // carried: not a move
  log.end_carrying(1.5, "retry", {"table"});  // it slipped back onto the table
  log.observe(2.0, "approach", 4, {"floor"});
  REQUIRE(log.moves(0).size() == 2);
  CHECK(log.moves(0)[0].from == "tool");
  CHECK(log.moves(0)[0].to == "table");
  CHECK(log.moves(0)[0].during == "retry");
  CHECK(log.moves(0)[0].pick == 3);
  CHECK(log.moves(0)[1].from == "table");
  CHECK(log.moves(0)[1].to == "floor");
}

TEST_CASE("PlaceLog: a parcel let go over its bin that lands beside it is a move from the tool", "[evaluate]") {
  PlaceLog log({"table"});
  log.start_carrying(0, 5);
  log.observe(3.0, "transfer", 5, {"bin 2"});
  log.end_carrying(3.2, "release", {"floor"});
  REQUIRE(log.moves(0).size() == 1);
  CHECK(log.moves(0)[0].from == "tool");
  CHECK(log.moves(0)[0].to == "floor");
  CHECK(log.moves(0)[0].t == 3.2);
}

}  // namespace twinpick::sim
