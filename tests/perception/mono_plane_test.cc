// MonoPlanePipeline on drawn images: boxes projected through a pinhole (optionally distorted)
// camera looking down at a grey table; top faces at the known height, touching boxes, and the
// images that must give flags instead of parcels.
#include "perception/mono_plane.h"

#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "perception/grasp.h"

namespace twinpick::perception {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Box {
  double x, y, yaw, length, width, height;
  cv::Scalar top{70, 130, 185}, side{45, 85, 125};  // BGR cardboard
};

CameraModel camera_model(double k1 = 0.0) {
  CameraModel m;
  m.size = {1280, 720};
  const double f = 360.0 / std::tan(22.5 * kPi / 180.0);
  m.K = cv::Matx33d(f, 0, 639.5, 0, f, 359.5, 0, 0, 1);
  m.dist = (cv::Mat_<double>(1, 5) << k1, 0, 0, 0, 0);
  return m;
}

// looking straight down from 1.25 m above (0.52, 0), image up = +x of W
Eigen::Isometry3d camera_pose() {
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
  X_WC.linear().col(0) = Eigen::Vector3d(0, -1, 0);
  X_WC.linear().col(1) = Eigen::Vector3d(-1, 0, 0);
  X_WC.linear().col(2) = Eigen::Vector3d(0, 0, -1);
  X_WC.translation() = Eigen::Vector3d(0.52, 0.0, 1.25);
  return X_WC;
}

std::array<Eigen::Vector3d, 4> face(const Box& b, double z) {
  const Eigen::Vector2d u(std::cos(b.yaw), std::sin(b.yaw)), v(-std::sin(b.yaw), std::cos(b.yaw));
  const Eigen::Vector2d c(b.x, b.y);
  const double l = b.length / 2, w = b.width / 2;
  std::array<Eigen::Vector3d, 4> out;
  const Eigen::Vector2d q[4] = {c - l * u - w * v, c + l * u - w * v, c + l * u + w * v, c - l * u + w * v};
  for (int i = 0; i < 4; ++i) out[i] = Eigen::Vector3d(q[i].x(), q[i].y(), z);
  return out;
}

constexpr int kSuper = 4;  // images are drawn at 4x and averaged down (exact pixel coverage)

// a polygon in W drawn with its edges subdivided (so distortion bends them) on the 4x canvas
void fill_world_polygon(cv::Mat* img, const Frame& f, const std::vector<Eigen::Vector3d>& poly,
                        const cv::Scalar& colour) {
  constexpr int kShift = 4;
  std::vector<cv::Point> pts;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    for (int k = 0; k < 16; ++k) {
      const Eigen::Vector3d q = poly[i] + (poly[(i + 1) % poly.size()] - poly[i]) * (k / 16.0);
      cv::Point2d uv;
      if (!project(f.model, f.X_WC, q, &uv)) continue;
      // pixel centres: x_big = kSuper * (x + 0.5) - 0.5
      const double bx = kSuper * (uv.x + 0.5) - 0.5, by = kSuper * (uv.y + 0.5) - 0.5;
      pts.emplace_back(cvRound(bx * (1 << kShift)), cvRound(by * (1 << kShift)));
    }
  }
  cv::fillPoly(*img, std::vector<std::vector<cv::Point>>{pts}, colour, cv::LINE_8, kShift);
}

Frame draw(const std::vector<Box>& boxes, double k1 = 0.0) {
  Frame f;
  f.camera = "top";
  f.model = camera_model(k1);
  f.X_WC = camera_pose();
  cv::Mat canvas(f.model.size * kSuper, CV_8UC3, cv::Scalar(150, 148, 146));
  for (const auto& b : boxes) {
    // side faces (each quad between the bottom and top edges), then the top face
    const auto bottom = face(b, 0.0), top = face(b, b.height);
    for (int i = 0; i < 4; ++i) {
      fill_world_polygon(&canvas, f, {bottom[i], bottom[(i + 1) % 4], top[(i + 1) % 4], top[i]}, b.side);
    }
    fill_world_polygon(&canvas, f, {top[0], top[1], top[2], top[3]}, b.top);
  }
  cv::resize(canvas, f.bgr, f.model.size, 0, 0, cv::INTER_AREA);
  return f;
}

PerceptionResult run(const MonoPlanePipeline& p, const Frame& f, RigCalibration* cal) {
  PerceptionInput in;
  in.frames = {f};
  in.calibration = cal;
  in.table_z = 0.0;
  return p.run(in);
}

const ParcelDetection* nearest(const PerceptionResult& r, const Box& b) {
  const ParcelDetection* best = nullptr;
  double best_d = 0.03;
  for (const auto& d : r.parcels) {
    const double e = (d.X_WP.translation().head<2>() - Eigen::Vector2d(b.x, b.y)).norm();
    if (e < best_d) {
      best_d = e;
      best = &d;
    }
  }
  return best;
}

MonoPlaneParams known_height(double h) {
  MonoPlaneParams p;
  p.top_height = h;
  return p;
}

TEST_CASE("mono_plane: top faces off the optical axis at the known height", "[mono_plane]") {
  RigCalibration cal;
  const std::vector<Box> boxes = {{0.36, 0.30, 0.3, 0.16, 0.10, 0.08},
                                  {0.75, -0.30, -0.7, 0.14, 0.09, 0.08},
                                  {0.52, 0.00, 1.2, 0.12, 0.08, 0.08},
                                  {0.80, 0.25, 0.05, 0.18, 0.12, 0.08}};
  const Frame f = draw(boxes);
  const PerceptionResult r = run(MonoPlanePipeline(known_height(0.08)), f, &cal);
  REQUIRE(r.ok());
  REQUIRE(r.parcels.size() == boxes.size());
  for (const auto& b : boxes) {
    const ParcelDetection* d = nearest(r, b);
    REQUIRE(d != nullptr);
    CHECK((d->X_WP.translation() - Eigen::Vector3d(b.x, b.y, 0.08)).norm() < 1.0e-3);
    CHECK(yaw_difference(d->yaw, b.yaw) < 0.5 * kPi / 180.0);
    CHECK(d->size.x() == Approx(b.length).margin(2e-3));
    CHECK(d->size.y() == Approx(b.width).margin(2e-3));
    CHECK(d->size.z() == 0.08);
    CHECK(d->camera == "top");
    CHECK(d->outline_px.size() == 4);
    CHECK(d->range == Approx(1.25 - 0.08).margin(1e-3));
    CHECK(d->score > 0.5);
  }
}

TEST_CASE("mono_plane: the paper's rectangle includes the side faces", "[mono_plane]") {
  RigCalibration cal;
  const Box b{0.36, 0.38, 0.2, 0.16, 0.10, 0.10};  // far off axis: wide side faces
  const Frame f = draw({b});
  MonoPlaneParams paper = known_height(0.10);
  paper.refine_top_face = false;
  const PerceptionResult rp = run(MonoPlanePipeline(paper), f, &cal);
  const PerceptionResult rf = run(MonoPlanePipeline(known_height(0.10)), f, &cal);
  REQUIRE(rp.parcels.size() == 1);
  REQUIRE(rf.parcels.size() == 1);
  const Eigen::Vector3d truth(b.x, b.y, 0.10);
  const double e_paper = (rp.parcels[0].X_WP.translation() - truth).norm();
  const double e_fit = (rf.parcels[0].X_WP.translation() - truth).norm();
  CHECK(e_paper > 5e-3);  // pulled toward the nadir by the visible side faces
  CHECK(e_fit < 1e-3);
}

TEST_CASE("mono_plane: side faces the binarization misses (grey boxes)", "[mono_plane]") {
  RigCalibration cal;
  Box b{0.36, -0.30, -0.4, 0.15, 0.10, 0.07};
  b.top = cv::Scalar(235, 235, 235);  // white mailer, sides as grey as the table
  b.side = cv::Scalar(150, 148, 146);
  const PerceptionResult r = run(MonoPlanePipeline(known_height(0.07)), draw({b}), &cal);
  REQUIRE(r.parcels.size() == 1);
  CHECK((r.parcels[0].X_WP.translation() - Eigen::Vector3d(b.x, b.y, 0.07)).norm() < 1.0e-3);
  CHECK(yaw_difference(r.parcels[0].yaw, b.yaw) < 0.5 * kPi / 180.0);
}

TEST_CASE("mono_plane: flat objects on the table plane, with lens distortion", "[mono_plane]") {
  RigCalibration cal;
  const std::vector<Box> boxes = {{0.35, 0.25, 0.6, 0.12, 0.08, 0.0}, {0.70, -0.20, -0.2, 0.15, 0.10, 0.0}};
  const PerceptionResult r = run(MonoPlanePipeline(known_height(0.0)), draw(boxes, -0.12), &cal);
  REQUIRE(r.parcels.size() == 2);
  for (const auto& b : boxes) {
    const ParcelDetection* d = nearest(r, b);
    REQUIRE(d != nullptr);
    CHECK((d->X_WP.translation() - Eigen::Vector3d(b.x, b.y, 0.0)).norm() < 1.0e-3);
    CHECK(yaw_difference(d->yaw, b.yaw) < 0.5 * kPi / 180.0);
  }
}

TEST_CASE("mono_plane: touching boxes are split", "[mono_plane]") {
  RigCalibration cal;
  // an L: the second box touches the first one's end at right angles
  const std::vector<Box> boxes = {{0.45, 0.10, 0.0, 0.16, 0.08, 0.06}, {0.45 + 0.12, 0.10 + 0.10, kPi / 2, 0.12, 0.08, 0.06}};
  const Frame f = draw(boxes);
  MonoPlaneParams no_split = known_height(0.06);
  no_split.split_touching = false;
  const PerceptionResult merged = run(MonoPlanePipeline(no_split), f, &cal);
  CHECK(merged.parcels.empty());  // one L-shaped blob: not a rectangle
  const PerceptionResult r = run(MonoPlanePipeline(known_height(0.06)), f, &cal);
  REQUIRE(r.parcels.size() == 2);
  for (const auto& b : boxes) {
    const ParcelDetection* d = nearest(r, b);
    REQUIRE(d != nullptr);
    CHECK((d->X_WP.translation().head<2>() - Eigen::Vector2d(b.x, b.y)).norm() < 4e-3);
  }
}

TEST_CASE("mono_plane: a parcel across the work area's edge is flagged, not measured", "[mono_plane]") {
  RigCalibration cal;
  Box inside{0.52, 0.10, 0.3, 0.12, 0.08, 0.05};
  Box across{0.40, -0.20, 0.5, 0.12, 0.10, 0.05};
  // a white label in the middle of the cut box: splitting its clipped blob used to pass the
  // label for a parcel of its own
  Box label{0.40, -0.20, 0.5, 0.05, 0.05, 0.0505};
  label.top = cv::Scalar(240, 240, 240);
  const Frame f = draw({inside, across, label});
  MonoPlaneParams p = known_height(0.05);
  const PerceptionResult whole = run(MonoPlanePipeline(p), f, &cal);
  CHECK(whole.ok());
  CHECK(whole.parcels.size() == 2);
  p.roi_y_min = -0.20;  // the work area's edge runs through the second box
  const PerceptionResult r = run(MonoPlanePipeline(p), f, &cal);
  REQUIRE(r.parcels.size() == 1);
  CHECK((r.parcels[0].X_WP.translation().head<2>() - Eigen::Vector2d(inside.x, inside.y)).norm() < 1e-3);
  REQUIRE(r.flags.size() == 1);
  CHECK(r.flags[0].rfind("clipped_by_work_area: 1 blob", 0) == 0);
  // nothing but the cut box: flagged, not an empty table
  const PerceptionResult only = run(MonoPlanePipeline(p), draw({across, label}), &cal);
  CHECK(only.parcels.empty());
  REQUIRE(only.flags.size() == 1);
  CHECK(only.flags[0].rfind("clipped_by_work_area", 0) == 0);
}

TEST_CASE("mono_plane: gray Otsu and adaptive binarization", "[mono_plane]") {
  RigCalibration cal;
  Box b{0.60, 0.15, 0.9, 0.14, 0.10, 0.05};
  b.top = cv::Scalar(60, 60, 60);  // darker than the table in grey
  b.side = cv::Scalar(40, 40, 40);
  const Frame f = draw({b});
  for (const auto bin : {Binarization::kOtsu, Binarization::kAdaptive}) {
    MonoPlaneParams p = known_height(0.05);
    p.channel = ForegroundChannel::kGray;
    p.binarization = bin;
    const PerceptionResult r = run(MonoPlanePipeline(p), f, &cal);
    REQUIRE(r.parcels.size() == 1);
    CHECK((r.parcels[0].X_WP.translation() - Eigen::Vector3d(b.x, b.y, 0.05)).norm() < 1.5e-3);
  }
}

TEST_CASE("mono_plane: empty, dark, blown-out and noisy images give flags", "[mono_plane]") {
  RigCalibration cal;
  const MonoPlanePipeline pipeline(known_height(0.06));
  Frame f = draw({});
  PerceptionResult r = run(pipeline, f, &cal);
  CHECK(r.parcels.empty());
  CHECK(r.flags == std::vector<std::string>{"empty_scene"});

  Frame dark = draw({{0.5, 0.0, 0.0, 0.15, 0.1, 0.06}});
  dark.bgr *= 0.1;
  r = run(pipeline, dark, &cal);
  CHECK(r.parcels.empty());
  CHECK(r.flags == std::vector<std::string>{"underexposed"});

  Frame bright = draw({{0.5, 0.0, 0.0, 0.15, 0.1, 0.06}});
  bright.bgr = bright.bgr * 3.0;
  r = run(pipeline, bright, &cal);
  CHECK(r.parcels.empty());
  CHECK(r.flags == std::vector<std::string>{"overexposed"});

  // heavy noise on an empty table: no parcels invented
  Frame noisy = draw({});
  cv::Mat noise(noisy.bgr.size(), CV_16SC3);
  cv::theRNG().state = 12345;
  cv::randn(noise, 0, 60);
  cv::Mat n16;
  noisy.bgr.convertTo(n16, CV_16SC3);
  cv::Mat(n16 + noise).convertTo(noisy.bgr, CV_8UC3);
  r = run(pipeline, noisy, &cal);
  CHECK(r.parcels.empty());
  CHECK(r.flags == std::vector<std::string>{"empty_scene"});

  // nothing to look at
  PerceptionInput none;
  none.calibration = &cal;
  r = pipeline.run(none);
  CHECK(r.flags == std::vector<std::string>{"no_frame: top"});
  none.calibration = nullptr;
  CHECK_THROWS_AS(pipeline.run(none), std::invalid_argument);
  MonoPlaneParams bad;
  bad.adaptive_block = 10;
  CHECK_THROWS_AS(MonoPlanePipeline(bad), std::invalid_argument);
}

}  // namespace
}  // namespace twinpick::perception
