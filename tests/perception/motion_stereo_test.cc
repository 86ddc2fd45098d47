// Motion-stereo ranging on synthetic frames: a textured disc above a plain table, ray-traced
// through an ideal pinhole (2x2 supersampled) from known camera poses along a straight line.
#include "perception/motion_stereo.h"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <functional>
#include <opencv2/imgproc.hpp>

namespace twinpick::perception {
namespace {

constexpr double kRadius = 0.03;  // m, disc
constexpr double kTopZ = 0.01;    // m, disc's top face in W (the table is z = 0)
constexpr double kF = 500.0;      // px
const cv::Size kSize(640, 480);

CameraModel model() {
  CameraModel m;
  m.size = kSize;
  m.K = cv::Matx33d(kF, 0, (kSize.width - 1) / 2.0, 0, kF, (kSize.height - 1) / 2.0, 0, 0, 1);
  return m;
}

// a looking-down camera (x_C = x_W, z_C = -z_W) at p_WC
Eigen::Isometry3d camera_at(const Eigen::Vector3d& p_WC) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();
  X.translation() = p_WC;
  return X;
}

// speckle fixed to the disc's surface: one grey value per 1 mm cell
double speckle(double x, double y) {
  const auto ix = static_cast<std::int64_t>(std::floor(x / 0.001));
  const auto iy = static_cast<std::int64_t>(std::floor(y / 0.001));
  std::uint64_t h = static_cast<std::uint64_t>(ix) * 0x9E3779B97F4A7C15ull ^
                    static_cast<std::uint64_t>(iy) * 0xC2B2AE3D27D4EB4Full;
  h ^= h >> 29;
  h *= 0xBF58476D1CE4E5B9ull;
  h ^= h >> 32;
  return static_cast<double>(h % 1000) / 1000.0;  // 0..1
}

// An ideal pinhole view from X_WC, 2x2 supersampled: `shade` gives the colour a ray (origin,
// direction in W) sees.
Frame trace(const Eigen::Isometry3d& X_WC,
            const std::function<cv::Vec3d(const Eigen::Vector3d&, const Eigen::Vector3d&)>& shade) {
  Frame f;
  f.camera = "wrist";
  f.model = model();
  f.X_WC = X_WC;
  const double cx = f.model.K(0, 2), cy = f.model.K(1, 2);
  f.bgr = cv::Mat(kSize, CV_8UC3);
  const Eigen::Vector3d o = X_WC.translation();
  for (int v = 0; v < kSize.height; ++v) {
    for (int u = 0; u < kSize.width; ++u) {
      cv::Vec3d sum(0, 0, 0);
      for (int s = 0; s < 4; ++s) {
        const double du = (s % 2) * 0.5 - 0.25, dv = (s / 2) * 0.5 - 0.25;
        const Eigen::Vector3d ray_C((u + du - cx) / kF, (v + dv - cy) / kF, 1.0);
        sum += shade(o, X_WC.linear() * ray_C);
      }
      const cv::Vec3d c = sum / 4.0;
      f.bgr.at<cv::Vec3b>(v, u) =
          cv::Vec3b(cv::saturate_cast<uchar>(c[0]), cv::saturate_cast<uchar>(c[1]),
                    cv::saturate_cast<uchar>(c[2]));
    }
  }
  return f;
}

const cv::Vec3d kTable(150, 148, 145);

// the view of the disc (centre p_WD, top face at kTopZ) from X_WC
Frame render(const Eigen::Isometry3d& X_WC, const Eigen::Vector2d& p_WD) {
  const cv::Vec3d disc(60, 120, 175);
  return trace(X_WC, [&](const Eigen::Vector3d& o, const Eigen::Vector3d& ray_W) {
    const Eigen::Vector3d hit = o + ray_W * ((kTopZ - o.z()) / ray_W.z());
    if ((hit.head<2>() - p_WD).norm() < kRadius) return cv::Vec3d(disc * (0.75 + 0.5 * speckle(hit.x(), hit.y())));
    return kTable;
  });
}

// K frames along x over `travel`, centred over the disc, camera `distance` above the top face
PerceptionInput sweep(double distance, int frames, double travel, bool reverse = false) {
  PerceptionInput in;
  in.table_z = 0.0;
  const Eigen::Vector2d p_WD(0.5, 0.1);
  for (int k = 0; k < frames; ++k) {
    const int i = reverse ? frames - 1 - k : k;
    const double s = frames > 1 ? -travel / 2 + travel * i / (frames - 1) : 0.0;
    in.frames.push_back(
        render(camera_at(Eigen::Vector3d(p_WD.x() + s, p_WD.y(), kTopZ + distance)), p_WD));
  }
  return in;
}

// boxes lying flat (top faces at different heights), their tops speckled, the table plain; the
// sides are not drawn (the silhouette is the top face)
struct Box {
  Eigen::Vector2d c;  // m, centre in W
  double l, w, yaw, top;  // m, m, rad, m
};

Frame render_boxes(const Eigen::Isometry3d& X_WC, const std::vector<Box>& boxes) {
  const cv::Vec3d card(70, 125, 180);
  std::vector<const Box*> by_height;
  for (const auto& b : boxes) by_height.push_back(&b);
  std::sort(by_height.begin(), by_height.end(), [](const Box* a, const Box* b) { return a->top > b->top; });
  return trace(X_WC, [&](const Eigen::Vector3d& o, const Eigen::Vector3d& ray_W) {
    for (const Box* b : by_height) {
      const Eigen::Vector3d hit = o + ray_W * ((b->top - o.z()) / ray_W.z());
      const Eigen::Vector2d d = hit.head<2>() - b->c;
      const double a = std::cos(b->yaw) * d.x() + std::sin(b->yaw) * d.y();
      const double e = -std::sin(b->yaw) * d.x() + std::cos(b->yaw) * d.y();
      if (std::abs(a) < b->l / 2 && std::abs(e) < b->w / 2) return cv::Vec3d(card * (0.75 + 0.5 * speckle(hit.x(), hit.y())));
    }
    return kTable;
  });
}

// three parcels of different heights, seen from 0.25 m above the table in `frames` frames along
// y over 0.06 m (the camera's image x is -y here: the pairs still run along the image rows)
const std::vector<Box> kBoxes = {{{0.47, 0.06}, 0.05, 0.04, 0.2, 0.03},
                                 {{0.54, 0.13}, 0.06, 0.045, -0.45, 0.045},
                                 {{0.52, 0.02}, 0.045, 0.035, 0.9, 0.02}};

PerceptionInput parcel_scan(int frames) {
  PerceptionInput in;
  in.table_z = 0.0;
  for (int k = 0; k < frames; ++k) {
    const double s = frames > 1 ? -0.03 + 0.06 * k / (frames - 1) : 0.0;
    Eigen::Isometry3d X = camera_at(Eigen::Vector3d(0.5, 0.08 + s, 0.25));
    X.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix() * X.linear();
    in.frames.push_back(render_boxes(X, kBoxes));
  }
  return in;
}

MotionStereoParams parcel_params() {
  MotionStereoParams p = MotionStereoParams::improved();
  p.target = MotionStereoTarget::kParcels;
  p.faces.top_height = 0.03;
  p.faces.roi_x_min = 0.35;
  p.faces.roi_x_max = 0.65;
  p.faces.roi_y_min = -0.1;
  p.faces.roi_y_max = 0.25;
  p.faces.min_side = 0.02;
  return p;
}

bool has_flag(const PerceptionResult& r, const std::string& prefix) {
  for (const auto& f : r.flags)
    if (f.rfind(prefix, 0) == 0) return true;
  return false;
}

}  // namespace

TEST_CASE("monocular range by similar triangles", "[motion_stereo]") {
  CHECK(monocular_range(200.0, 0.06, 500.0) == Approx(0.15));
  CHECK(monocular_range(100.0, 0.06, 500.0) == Approx(0.30));
  CHECK(monocular_range(0.0, 0.06, 500.0) == 0.0);
}

TEST_CASE("improved motion stereo recovers depth, diameter and position", "[motion_stereo]") {
  const double distance = 0.15;
  const PerceptionInput in = sweep(distance, 5, 0.08);
  const MotionStereoPipeline pipeline(MotionStereoParams::improved());
  const MotionStereoMeasurement m = pipeline.measure(in);
  REQUIRE(m.ok);
  CHECK(m.pairs.size() == 10);  // every pair of 5 frames
  CHECK(m.reference == 2);      // the frame straight above the disc
  CHECK(m.range == Approx(distance).epsilon(0.001));
  CHECK(m.diameter == Approx(2 * kRadius).epsilon(0.003));
  CHECK((m.p_W - Eigen::Vector3d(0.5, 0.1, kTopZ)).norm() < 0.0005);
  // every pair agrees with f*b/z
  for (const auto& pp : m.pairs) {
    CHECK(pp.disparity == Approx(pp.f * pp.baseline / distance).epsilon(0.001));
  }

  const PerceptionResult r = pipeline.run(in);
  REQUIRE(r.ok());
  REQUIRE(r.parcels.size() == 1);
  const ParcelDetection& det = r.parcels[0];
  CHECK(det.size.x() == Approx(2 * kRadius).epsilon(0.003));
  CHECK(det.size.z() == Approx(kTopZ).margin(0.0005));  // height above the table
  CHECK(det.range == Approx(distance).epsilon(0.002));
  CHECK(det.X_WP.linear().col(2).z() == Approx(1.0));  // face normal up, toward the camera
  CHECK(!det.outline_px.empty());
}

TEST_CASE("paper-faithful motion stereo (BM and SGBM) ranges the disc", "[motion_stereo]") {
  const double distance = 0.12;
  const PerceptionInput in = sweep(distance, 4, 0.06);
  for (const auto matcher : {DisparityMatcher::kBlockMatching, DisparityMatcher::kSemiGlobal}) {
    MotionStereoParams p = MotionStereoParams::paper();
    p.matcher = matcher;
    const MotionStereoMeasurement m = MotionStereoPipeline(p).measure(in);
    REQUIRE(m.ok);
    CHECK(m.pairs.size() == 3);  // consecutive pairs only
    CHECK(m.reference == 0);
    // z = f*b/d_m with b = 20 mm
    CHECK(m.d_m == Approx(kF * 0.02 / distance).epsilon(0.02));
    CHECK(m.range == Approx(distance).epsilon(0.02));
    CHECK(m.diameter == Approx(2 * kRadius).epsilon(0.03));
  }
}

TEST_CASE("motion direction does not matter", "[motion_stereo]") {
  const MotionStereoPipeline pipeline(MotionStereoParams::improved());
  const auto forward = pipeline.measure(sweep(0.2, 3, 0.06));
  const auto backward = pipeline.measure(sweep(0.2, 3, 0.06, true));
  REQUIRE(forward.ok);
  REQUIRE(backward.ok);
  CHECK(forward.range == Approx(0.2).epsilon(0.003));
  CHECK(backward.range == Approx(forward.range).epsilon(1e-3));
  CHECK(backward.diameter == Approx(forward.diameter).epsilon(1e-3));
}

TEST_CASE("monocular mode ranges an object of known size", "[motion_stereo]") {
  MotionStereoParams p = MotionStereoParams::improved();
  p.mode = MotionStereoMode::kMonocular;
  p.known_size = 2 * kRadius;
  const PerceptionInput one = sweep(0.15, 1, 0.0);
  const PerceptionResult r = MotionStereoPipeline(p).run(one);
  REQUIRE(r.ok());
  REQUIRE(r.parcels.size() == 1);
  CHECK(r.parcels[0].range == Approx(0.15).epsilon(0.005));
  CHECK((r.parcels[0].X_WP.translation() - Eigen::Vector3d(0.5, 0.1, kTopZ)).norm() < 0.001);

  p.known_size = 0.0;
  const PerceptionResult unknown = MotionStereoPipeline(p).run(one);
  CHECK(unknown.parcels.empty());
  CHECK(has_flag(unknown, "unknown_size"));
}

TEST_CASE("motion stereo ranges every parcel of a work area (parcels target)", "[motion_stereo]") {
  const MotionStereoPipeline pipeline(parcel_params());
  const PerceptionResult r = pipeline.run(parcel_scan(3));
  INFO((r.flags.empty() ? std::string() : r.flags.front()));
  CHECK(r.ok());
  REQUIRE(r.parcels.size() == kBoxes.size());
  for (const Box& b : kBoxes) {
    const ParcelDetection* found = nullptr;
    for (const auto& d : r.parcels)
      if ((d.X_WP.translation().head<2>() - b.c).norm() < 0.01) found = &d;
    REQUIRE(found);
    // the heights the cell did not know (the faces were first found at 3 cm), and the sizes
    // that follow from them
    CHECK(found->size.z() == Approx(b.top).margin(0.001));
    CHECK(found->X_WP.translation().z() == Approx(b.top).margin(0.001));
    CHECK((found->X_WP.translation().head<2>() - b.c).norm() < 0.001);
    CHECK(found->size.x() == Approx(b.l).margin(0.0015));
    CHECK(found->size.y() == Approx(b.w).margin(0.0015));
    CHECK(found->score > 0.8);
    CHECK(found->camera == "wrist");
  }
}

TEST_CASE("motion stereo (parcels target) flags what it cannot range", "[motion_stereo]") {
  const MotionStereoPipeline pipeline(parcel_params());
  SECTION("faces in the reference frame only") {
    PerceptionInput in = parcel_scan(3);
    in.frames[0].bgr.setTo(cv::Scalar(150, 148, 145));
    in.frames[2].bgr.setTo(cv::Scalar(150, 148, 145));
    const auto r = pipeline.run(in);
    CHECK(r.parcels.empty());
    CHECK(has_flag(r, "not_ranged: 3 face(s)"));
  }
  SECTION("too few frames") {
    const auto r = pipeline.run(parcel_scan(2));
    CHECK(r.parcels.empty());
    CHECK(has_flag(r, "too_few_frames: 2 < 3"));
  }
  SECTION("an empty table") {
    PerceptionInput in = parcel_scan(3);
    for (auto& f : in.frames) f.bgr.setTo(cv::Scalar(150, 148, 145));
    const auto r = pipeline.run(in);
    CHECK(r.parcels.empty());
    CHECK(has_flag(r, "empty_scene"));
  }
}

TEST_CASE("motion stereo flags bad input instead of guessing", "[motion_stereo]") {
  const MotionStereoPipeline pipeline(MotionStereoParams::improved());

  SECTION("no frames of the camera") {
    PerceptionInput in = sweep(0.15, 3, 0.06);
    for (auto& f : in.frames) f.camera = "top";
    const auto r = pipeline.run(in);
    CHECK(r.parcels.empty());
    CHECK(has_flag(r, "no_frame: wrist"));
  }
  SECTION("too few frames") {
    const auto r = pipeline.run(sweep(0.15, 2, 0.06));
    CHECK(r.parcels.empty());
    CHECK(has_flag(r, "too_few_frames: 2 < 3"));
  }
  SECTION("the camera did not move") {
    const auto r = pipeline.run(sweep(0.15, 4, 0.001));
    CHECK(r.parcels.empty());
    CHECK(has_flag(r, "no_motion"));
  }
  SECTION("nothing on the table") {
    PerceptionInput in = sweep(0.15, 3, 0.06);
    for (auto& f : in.frames) f.bgr.setTo(cv::Scalar(150, 148, 145));
    const auto r = pipeline.run(in);
    CHECK(r.parcels.empty());
    CHECK(has_flag(r, "object_not_found"));
  }
  SECTION("poses that contradict the images") {
    // the reported poses claim a move along the camera's optical axis only: no parallax to use
    PerceptionInput in = sweep(0.15, 3, 0.06);
    for (std::size_t k = 0; k < in.frames.size(); ++k)
      in.frames[k].X_WC = camera_at(Eigen::Vector3d(0.5, 0.1, 0.16 + 0.02 * k));
    const auto r = pipeline.run(in);
    CHECK(r.parcels.empty());
    CHECK(!r.ok());
  }
  SECTION("frames of different sizes") {
    PerceptionInput in = sweep(0.15, 3, 0.06);
    cv::resize(in.frames[1].bgr, in.frames[1].bgr, cv::Size(320, 240));
    const auto r = pipeline.run(in);
    CHECK(has_flag(r, "image_size_mismatch"));
  }
}

}  // namespace twinpick::perception
