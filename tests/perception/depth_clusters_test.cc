// depth_clusters without the renderer: ray-cast organized clouds of boxes on a table for the
// plane and face stages, and the pipeline's flags for inputs it must refuse.
#include "perception/depth_clusters.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <opencv2/objdetect.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "tests/support/down_camera.h"

namespace twinpick::perception {
namespace {

// a box resting on z = table_z: footprint centre (x, y), sizes, height; or, with `roll_deg`,
// that box lifted to have its bottom at `z` and turned about the x axis through its centre
// (+y toward +z), held there
struct Box {
  double x, y, sx, sy, h;
  double z = 0.0, roll_deg = 0.0;
};

constexpr double kTableZ = 0.0;
const Eigen::Vector3d kViewer(0.5, 0.0, 1.15);

// ray-casts a downward pinhole camera at kViewer (640x360, f = 434 px, image x along -y W,
// image y along -x W) onto the table and the boxes; Gaussian noise `sigma` (m) along z
cv::Mat cast_cloud(const std::vector<Box>& boxes, double sigma = 0.0, bool table = true) {
  const int w = 640, h = 360;
  const double f = 434.0, cx = (w - 1) / 2.0, cy = (h - 1) / 2.0;
  cv::Mat pts(h, w, CV_32FC3);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, sigma > 0 ? sigma : 1.0);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const Eigen::Vector3d dir(-(v - cy) / f, -(u - cx) / f, -1.0);
      double best = table ? (kViewer.z() - kTableZ) : std::numeric_limits<double>::infinity();
      for (const auto& b : boxes) {
        // slab intersection in the box's frame with [+-sx/2] x [+-sy/2] x [+-h/2]
        const Eigen::Matrix3d R(Eigen::AngleAxisd(b.roll_deg * CV_PI / 180.0, Eigen::Vector3d::UnitX()));
        const Eigen::Vector3d half(b.sx / 2, b.sy / 2, b.h / 2);
        const Eigen::Vector3d centre(b.x, b.y, kTableZ + b.z + b.h / 2);
        const Eigen::Vector3d o = R.transpose() * (kViewer - centre);
        const Eigen::Vector3d d = R.transpose() * dir;
        double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
        for (int k = 0; k < 3; ++k) {
          if (std::abs(d(k)) < 1e-12) {
            if (std::abs(o(k)) > half(k)) t0 = t1 + 1;
            continue;
          }
          double a = (-half(k) - o(k)) / d(k), c = (half(k) - o(k)) / d(k);
          if (a > c) std::swap(a, c);
          t0 = std::max(t0, a);
          t1 = std::min(t1, c);
        }
        if (t0 <= t1 && t0 < best) best = t0;
      }
      if (!std::isfinite(best)) {
        pts.at<cv::Vec3f>(v, u) = cv::Vec3f(nan, nan, nan);
        continue;
      }
      Eigen::Vector3d p = kViewer + best * dir;
      if (sigma > 0) p += dir.normalized() * noise(rng);
      pts.at<cv::Vec3f>(v, u) = cv::Vec3f(static_cast<float>(p.x()), static_cast<float>(p.y()),
                                          static_cast<float>(p.z()));
    }
  }
  return pts;
}

TablePlane nominal_table() {
  TablePlane t;
  t.n_W = Eigen::Vector3d::UnitZ();
  t.d = -kTableZ;
  t.found = true;
  return t;
}

// detect_faces on a cast cloud: no image, the nominal table, seen from kViewer
std::vector<ParcelDetection> faces_of(const cv::Mat& cloud, const DepthClustersParams& params = {}) {
  return detect_faces(cloud, cv::Mat(), nominal_table(), kViewer, params);
}

// the parameters with the hidden-outline rule off: a face seen only in part is kept
DepthClustersParams keeping_partly_seen() {
  DepthClustersParams p;
  p.max_hidden_outline = 1.0;
  return p;
}

// the detection whose centre is nearest (x, y), and its distance
const ParcelDetection* nearest(const std::vector<ParcelDetection>& dets, double x, double y,
                               double* dist) {
  const ParcelDetection* best = nullptr;
  *dist = 1e9;
  for (const auto& d : dets) {
    const double e = (d.X_WP.translation().head<2>() - Eigen::Vector2d(x, y)).norm();
    if (e < *dist) {
      *dist = e;
      best = &d;
    }
  }
  return best;
}

// with the hidden-outline rule off, the faces of `cloud` (there must be `faces` of them), and of
// those the one nearest box b's centre: the part of b's top seen, taken for the whole face
ParcelDetection part_taken_for_face(const cv::Mat& cloud, const Box& b, std::size_t faces) {
  const auto all = faces_of(cloud, keeping_partly_seen());
  REQUIRE(all.size() == faces);
  double dist = 0.0;
  const ParcelDetection* part = nearest(all, b.x, b.y, &dist);
  REQUIRE(part);
  return *part;
}

TEST_CASE("depth_clusters: the table plane is found near table_z, not elsewhere",
          "[depth_clusters]") {
  const DepthClustersParams params;
  const cv::Mat cloud = cast_cloud({{0.5, 0.05, 0.15, 0.10, 0.06}}, 0.001);
  const TablePlane t = fit_table_plane(cloud, 0.01, params);  // cell says 1 cm higher: within reach
  REQUIRE(t.found);
  CHECK(t.n_W.z() > std::cos(0.5 * CV_PI / 180.0));
  CHECK(std::abs(-t.d - kTableZ) < 0.001);
  // a table expected 10 cm off has no plane within plane_max_offset
  CHECK_FALSE(fit_table_plane(cloud, 0.10, params).found);
  // no points at all
  cv::Mat empty(360, 640, CV_32FC3, cv::Scalar::all(std::numeric_limits<float>::quiet_NaN()));
  CHECK_FALSE(fit_table_plane(empty, 0.0, params).found);
}

TEST_CASE("depth_clusters: touching parcels of different heights separate at the step",
          "[depth_clusters]") {
  // two boxes side by side with no gap, tops 30 mm apart
  const std::vector<Box> boxes = {{0.45, 0.00, 0.16, 0.12, 0.05}, {0.45, 0.12, 0.14, 0.12, 0.08}};
  const cv::Mat cloud = cast_cloud(boxes, 0.0005);
  // the lower top meets the taller box's wall along a whole side (a quarter of its outline):
  // from the cloud alone that is also what a parcel lying on its far end looks like, so by
  // default the lower face is taken for one seen in part and dropped
  const auto by_default = faces_of(cloud);
  REQUIRE(by_default.size() == 1);
  CHECK(by_default[0].X_WP.translation().z() == Approx(boxes[1].h).margin(0.003));
  // the step itself separates the two faces
  const auto dets = faces_of(cloud, keeping_partly_seen());
  REQUIRE(dets.size() == 2);
  for (const auto& b : boxes) {
    double e = 0;
    const ParcelDetection* d = nearest(dets, b.x, b.y, &e);
    REQUIRE(d);
    CHECK(e < 0.004);
    CHECK(std::abs(d->X_WP.translation().z() - b.h) < 0.003);
    // faces grow back over only part of their edge band: about 1 cm short on exact data
    CHECK(d->size.x() == Approx(std::max(b.sx, b.sy) - 0.009).margin(0.006));
    CHECK(d->size.y() == Approx(std::min(b.sx, b.sy) - 0.009).margin(0.006));
    CHECK(d->grasp.normal_W.z() > 0.99);
  }
}

// no points where (x, y) lies in the band |x - x0| < w/2 on the box top at height h (a strip of
// textureless tape across the face: stereo matches nothing there)
void blank_strip(cv::Mat* cloud, double x0, double w, double h) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int i = 0; i < static_cast<int>(cloud->total()); ++i) {
    cv::Vec3f& p = cloud->at<cv::Vec3f>(i);
    if (!std::isnan(p[0]) && std::abs(p[2] - h) < 0.003 && std::abs(p[0] - x0) < w / 2)
      p = cv::Vec3f(nan, nan, nan);
  }
}

TEST_CASE("depth_clusters: a face cut by a strip of tape near its end is one face",
          "[depth_clusters]") {
  // the default parcels' tape: 48 mm wide across the short side, centred a quarter of the long
  // side from the middle, leaving a strip of about 20 mm beyond it (a poorly determined plane)
  const Box b{0.45, 0.05, 0.18, 0.12, 0.07};
  cv::Mat cloud = cast_cloud({b}, 0.0005);
  blank_strip(&cloud, b.x - b.sx / 4, 0.048, b.h);
  const auto dets = faces_of(cloud);
  REQUIRE(dets.size() == 1);
  CHECK((dets[0].X_WP.translation().head<2>() - Eigen::Vector2d(b.x, b.y)).norm() < 0.006);
  // the whole face (the piece short of the tape alone is about 0.11 m long)
  CHECK(dets[0].size.x() == Approx(b.sx).margin(0.02));
  CHECK(dets[0].size.y() == Approx(b.sy).margin(0.012));
}

TEST_CASE("depth_clusters: a face shorter than the cell's parcels' faces is no parcel",
          "[depth_clusters]") {
  // a label-sized patch: 55 x 50 mm (found about 9 mm short), a face no default parcel has
  const std::vector<Box> boxes = {{0.45, 0.05, 0.055, 0.05, 0.06}};
  CHECK(faces_of(cast_cloud(boxes, 0.0005)).empty());
  // a cell of smaller parcels says so
  DepthClustersParams small;
  small.min_long_side = 0.03;
  CHECK(faces_of(cast_cloud(boxes, 0.0005), small).size() == 1);
}

TEST_CASE("depth_clusters: a face partly hidden behind a taller parcel is dropped",
          "[depth_clusters]") {
  // the taller box stands between the camera's nadir (y = 0) and the lower one, whose near
  // side it hides: a 45 mm strip of the lower top is not seen, the rest is a smaller rectangle
  const Box tall{0.50, 0.13, 0.16, 0.10, 0.25}, low{0.50, 0.24, 0.16, 0.12, 0.05};
  const cv::Mat cloud = cast_cloud({tall, low}, 0.0005);
  const auto dets = faces_of(cloud);
  REQUIRE(dets.size() == 1);
  CHECK(dets[0].X_WP.translation().z() == Approx(tall.h).margin(0.003));
  // without the rule the visible part of the lower face is taken for a face
  CHECK(faces_of(cloud, keeping_partly_seen()).size() == 2);
}

TEST_CASE("depth_clusters: a face whose far end a parcel lies on is dropped", "[depth_clusters]") {
  // the upper box lies across the lower one's far end (away from the camera's nadir, y = 0):
  // the lower top is seen from y = 0.04 to 0.12 only, a 160 x 80 mm rectangle of a 160 x 120
  // face, bounded on its far side by the upper box's wall (a third of its outline)
  const Box low{0.50, 0.10, 0.16, 0.12, 0.05}, upper{0.50, 0.17, 0.20, 0.10, 0.10};
  const cv::Mat cloud = cast_cloud({low, upper}, 0.0005);
  const auto dets = faces_of(cloud);
  REQUIRE(dets.size() == 1);
  CHECK(dets[0].X_WP.translation().z() == Approx(upper.h).margin(0.003));
  // without the rule the part seen is taken for the whole face
  CHECK(part_taken_for_face(cloud, low, 2).size.y() < 0.09);
}

TEST_CASE("depth_clusters: a face a parcel leans on, its low end standing on the face, is dropped",
          "[depth_clusters]") {
  // the leaning box's near end (tilted 60 deg, toward the camera's nadir) stands on the lower
  // top at y = 0.03 and rises from it; its top leans away. The lower top is seen from -0.07 to
  // 0.03 only, 100 of its 140 mm
  const Box low{0.50, 0.0, 0.16, 0.14, 0.06}, leaning{0.50, 0.0883, 0.14, 0.10, 0.06, 0.031, -30.0};
  const cv::Mat cloud = cast_cloud({low, leaning}, 0.0005);
  const auto dets = faces_of(cloud);
  for (const auto& d : dets) CHECK(d.X_WP.translation().z() > low.h + 0.02);
  // without the rule the part seen is taken for the whole face
  const ParcelDetection* part = nullptr;
  const auto all = faces_of(cloud, keeping_partly_seen());
  for (const auto& d : all)
    if (std::abs(d.X_WP.translation().z() - low.h) < 0.003) part = &d;
  REQUIRE(part);
  CHECK(part->size.y() < 0.11);
}

TEST_CASE("depth_clusters: a face the image's border cuts is dropped", "[depth_clusters]") {
  // the camera sees x up to about 0.955 m at the box's height; the box reaches 1.0 m, so its top
  // is seen from 0.84 m to the image's top row only, 115 of its 160 mm
  const Box cut{0.92, 0.0, 0.16, 0.12, 0.05}, whole{0.50, 0.20, 0.16, 0.12, 0.05};
  const cv::Mat cloud = cast_cloud({cut, whole}, 0.0005);
  const auto dets = faces_of(cloud);
  REQUIRE(dets.size() == 1);
  CHECK(dets[0].X_WP.translation().x() == Approx(whole.x).margin(0.003));
  // without the rule the part seen is taken for the whole face
  CHECK(part_taken_for_face(cloud, cut, 2).size.x() < 0.125);
}

TEST_CASE("depth_clusters: a tilted parcel's side is no face, a neighbour's corner is no side",
          "[depth_clusters]") {
  SECTION("the top and a side of one tilted parcel: the top, the flatter, is kept") {
    // tilted 42 deg about x: the top's normal 42 deg off vertical, the +y side's 48, both within
    // max_face_tilt_deg; they meet along the top's high side at right angles
    const Box tilted{0.50, 0.10, 0.16, 0.10, 0.08, 0.025, 42.0};
    const cv::Mat cloud = cast_cloud({tilted}, 0.0005);
    const auto dets = faces_of(cloud);
    REQUIRE(dets.size() == 1);
    const Eigen::Vector3d n = dets[0].X_WP.linear().col(2);
    CHECK(n.z() == Approx(std::cos(42.0 * CV_PI / 180.0)).margin(0.02));
    CHECK(n.y() < 0);  // the top leans toward -y; the side toward +y
    CHECK((dets[0].X_WP.translation() - Eigen::Vector3d(0.50, 0.073, 0.095)).norm() < 0.006);
  }
  SECTION("a parcel tilted 40 deg whose top's low corner meets a flat parcel's corner") {
    // the two corners 7 mm apart, the faces 40 deg apart: two parcels, both faces kept
    const Box flat{0.50, 0.0, 0.16, 0.12, 0.06}, tilted{0.65, 0.119, 0.14, 0.10, 0.05, 0.053, 40.0};
    const auto dets = faces_of(cast_cloud({flat, tilted}, 0.0005));
    REQUIRE(dets.size() == 2);
    double e = 0;
    const ParcelDetection* f = nearest(dets, flat.x, flat.y, &e);
    REQUIRE(f);
    CHECK(e < 0.004);
    CHECK(f->X_WP.linear().col(2).z() > 0.99);
    const ParcelDetection* t = &dets[0] == f ? &dets[1] : &dets[0];
    CHECK(t->X_WP.linear().col(2).z() == Approx(std::cos(40.0 * CV_PI / 180.0)).margin(0.02));
  }
}

TEST_CASE("depth_clusters: a stacked parcel and the one under it are two faces",
          "[depth_clusters]") {
  const std::vector<Box> boxes = {{0.50, 0.00, 0.20, 0.15, 0.05}, {0.50, 0.00, 0.07, 0.06, 0.10}};
  const auto dets = faces_of(cast_cloud(boxes));
  REQUIRE(dets.size() == 2);
  double e = 0;
  const ParcelDetection* top = nearest(dets, 0.50, 0.0, &e);
  REQUIRE(top);
  // both centres coincide in xy; tell them apart by height
  const ParcelDetection& hi = dets[0].X_WP.translation().z() > dets[1].X_WP.translation().z() ? dets[0] : dets[1];
  const ParcelDetection& lo = &hi == &dets[0] ? dets[1] : dets[0];
  CHECK(hi.X_WP.translation().z() == Approx(0.10).margin(0.003));
  CHECK(lo.X_WP.translation().z() == Approx(0.05).margin(0.003));
  CHECK(hi.fully_exposed);
  CHECK_FALSE(lo.fully_exposed);
  CHECK(hi.size.x() == Approx(0.07 - 0.009).margin(0.006));
}

// what that camera sees of the plane z = h: `colour(x, y, texture)` gives each point's BGR (on
// one channel, its grey first), `texture` (-4..4, pseudo-random) to add where the surface has
// some; then the lens's blur
template <typename Colour>
cv::Mat plane_image(int channels, double h, const Colour& colour) {
  const testing::DownCamera cam = testing::down_camera(kViewer);
  cv::Mat img(cam.model.size, CV_8UC(channels));
  for (int v = 0; v < img.rows; ++v) {
    uchar* row = img.ptr<uchar>(v);
    for (int u = 0; u < img.cols; ++u) {
      const Eigen::Vector3d p = cam.on_plane(u, v, h);
      const int texture = static_cast<int>((u * 7919u + v * 104729u) % 9u) - 4;
      const cv::Vec3d c = colour(p.x(), p.y(), texture);
      for (int k = 0; k < channels; ++k) row[u * channels + k] = cv::saturate_cast<uchar>(c[k]);
    }
  }
  cv::GaussianBlur(img, img, cv::Size(3, 3), 0.7);
  return img;
}

bool on_face(const Box& b, double x, double y) {
  return std::abs(x - b.x) < b.sx / 2 && std::abs(y - b.y) < b.sy / 2;
}

// what that camera sees of a top face at height `h` (grey 140, a faint texture) on a table
// (grey 90): `paint(x, y)` may give another grey for a point of the face's plane (a label, a
// strip of a neighbour at the face's height), or -1 for the default
template <typename Paint>
cv::Mat face_image(const Box& b, const Paint& paint) {
  return plane_image(1, b.h, [&](double x, double y, int texture) {
    double g = on_face(b, x, y) ? 140.0 + texture : 90.0;
    const double other = paint(x, y);
    if (other >= 0) g = other + texture;
    return cv::Vec3d(g, 0, 0);
  });
}

// the same in colour (BGR): the face kraft brown of grey 128 (R - B 100) on a neutral table of
// that grey; `paint(x, y)` may give another colour for a point of the face's plane, or a
// negative first value for the default
template <typename Paint>
cv::Mat colour_face_image(const Box& b, const Paint& paint) {
  return plane_image(3, b.h, [&](double x, double y, int texture) {
    cv::Vec3d c = on_face(b, x, y) ? cv::Vec3d(70, 118, 170) : cv::Vec3d(128, 128, 128);
    const cv::Vec3d other = paint(x, y);
    if (other[0] >= 0) c = other;
    return c + cv::Vec3d::all(texture);
  });
}

// the face's corners with each side (+x, +y, -x, -y of the box) moved outward by d[k] m
std::array<Eigen::Vector3d, 4> face_corners(const Box& b, const std::array<double, 4>& d) {
  const double x0 = b.x - b.sx / 2 - d[2], x1 = b.x + b.sx / 2 + d[0];
  const double y0 = b.y - b.sy / 2 - d[3], y1 = b.y + b.sy / 2 + d[1];
  return {Eigen::Vector3d(x0, y0, b.h), Eigen::Vector3d(x1, y0, b.h), Eigen::Vector3d(x1, y1, b.h),
          Eigen::Vector3d(x0, y1, b.h)};
}

double worst_corner_error(const std::array<Eigen::Vector3d, 4>& a, const std::array<Eigen::Vector3d, 4>& b) {
  double e = 0;
  for (int i = 0; i < 4; ++i) e = std::max(e, (a[i] - b[i]).norm());
  return e;
}

TEST_CASE("depth_clusters: a face's sides move onto its edges in the image", "[depth_clusters]") {
  const Box b{0.52, 0.03, 0.16, 0.11, 0.08};
  const testing::DownCamera down = testing::down_camera(kViewer);
  const CameraModel& cam = down.model;
  const Eigen::Isometry3d& X_WC = down.X_WC;
  const DepthClustersParams params;
  const auto truth = face_corners(b, {0, 0, 0, 0});

  SECTION("spread over the depth step, short of it, grown onto a neighbour at its height") {
    // a lighter neighbour (a strip of tape on it) touches the face's +x side; the cloud's
    // rectangle took 15 mm of it
    const cv::Mat img = face_image(b, [&](double x, double y) {
      return x > b.x + b.sx / 2 && x < b.x + b.sx / 2 + 0.04 && std::abs(y - b.y) < b.sy / 2 ? 185.0 : -1.0;
    });
    auto c = face_corners(b, {0.015, 0.008, -0.006, 0.004});
    CHECK(refine_sides(img, cam, X_WC, params, &c) == 4);
    CHECK(worst_corner_error(c, truth) < 0.001);
  }
  SECTION("a label's edge near a side is not the side") {
    // a small face (90 x 70 mm) whose 50 mm label's edge runs 5 mm inside its +y side; the
    // cloud put that side 9 mm inside it
    const Box small{0.52, 0.03, 0.09, 0.07, 0.08};
    const double edge = small.y + small.sy / 2;
    const cv::Mat img = face_image(small, [&](double x, double y) {
      return std::abs(x - small.x) < 0.025 && y > edge - 0.055 && y < edge - 0.005 ? 235.0 : -1.0;
    });
    auto c = face_corners(small, {0, -0.009, 0, 0});
    refine_sides(img, cam, X_WC, params, &c);
    CHECK(worst_corner_error(c, face_corners(small, {0, 0, 0, 0})) < 0.001);
    // without the test of what lies inside an edge, the label's edge is the nearest
    DepthClustersParams any = params;
    any.edge_face_grey = 255;
    c = face_corners(small, {0, -0.009, 0, 0});
    refine_sides(img, cam, X_WC, any, &c);
    CHECK(worst_corner_error(c, face_corners(small, {0, 0, 0, 0})) > 0.003);
  }
  SECTION("a QR code's edge, of the face's grey on its inner side, is not the side") {
    // an 80 x 70 mm face of grey 120 on a darker table (a weak edge), its 50 mm label a QR
    // code (1.72 mm modules of ink 22 on paper 214, as the default scene renders them: 1.4 px
    // a module here, blurred to about the face's grey just inside the code's edge); the
    // cloud put every side 4 mm outside the face
    const Box small{0.52, 0.03, 0.08, 0.07, 0.08};
    cv::Mat code;
    cv::QRCodeEncoder::create()->encode("BIN:3;ID:P0016", code);
    REQUIRE(!code.empty());
    cv::copyMakeBorder(code, code, 2, 2, 2, 2, cv::BORDER_CONSTANT, cv::Scalar(255));
    const double module = 0.05 / code.rows;
    const cv::Mat img = face_image(small, [&](double x, double y) {
      const double dx = x - small.x, dy = y - small.y;
      if (std::abs(dx) > small.sx / 2 || std::abs(dy) > small.sy / 2) return 100.0;  // table
      if (std::abs(dx) >= 0.025 || std::abs(dy) >= 0.025) return 120.0;             // cardboard
      const int mx = std::clamp(static_cast<int>((dx + 0.025) / module), 0, code.cols - 1);
      const int my = std::clamp(static_cast<int>((dy + 0.025) / module), 0, code.rows - 1);
      return code.at<uchar>(my, mx) > 127 ? 214.0 : 22.0;
    });
    const auto cloud = face_corners(small, {0.004, 0.004, 0.004, 0.004});
    auto c = cloud;
    refine_sides(img, cam, X_WC, params, &c);
    CHECK(worst_corner_error(c, face_corners(small, {0, 0, 0, 0})) < 0.0015);
    // without the texture test, the code's edge takes a side
    DepthClustersParams any = params;
    any.edge_face_texture = 1000;
    c = cloud;
    refine_sides(img, cam, X_WC, any, &c);
    CHECK(worst_corner_error(c, face_corners(small, {0, 0, 0, 0})) > 0.01);
  }
  SECTION("on a table of the face's grey, the sides are the face's colour's edges") {
    const auto none = [](double, double) { return cv::Vec3d(-1, 0, 0); };
    const cv::Mat bgr = colour_face_image(b, none);
    cv::Mat grey;
    cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
    const auto cloud = face_corners(b, {0.008, -0.006, 0.005, 0.01});
    auto c = cloud;
    CHECK(refine_sides(bgr, cam, X_WC, params, &c) == 4);
    CHECK(worst_corner_error(c, truth) < 0.001);
    // the grey image alone has no edge there
    c = cloud;
    CHECK(refine_sides(grey, cam, X_WC, params, &c) == 0);
  }
  SECTION("a neighbour of the face's grey in another colour is not the face") {
    // a neutral neighbour of the face's grey (a grey mailer) 40 mm wide touches the +x side, on
    // a dark table; the cloud put the side 25 mm out on it, 15 mm from its far edge
    const cv::Mat bgr = colour_face_image(b, [&](double x, double y) {
      if (std::abs(x - b.x) < b.sx / 2 && std::abs(y - b.y) < b.sy / 2) return cv::Vec3d(-1, 0, 0);
      if (x > b.x && x < b.x + b.sx / 2 + 0.04 && std::abs(y - b.y) < b.sy / 2)
        return cv::Vec3d(128, 128, 128);
      return cv::Vec3d(60, 60, 60);
    });
    const auto cloud = face_corners(b, {0.025, 0, 0, 0});
    auto c = cloud;
    refine_sides(bgr, cam, X_WC, params, &c);
    CHECK(worst_corner_error(c, truth) < 0.001);
    // without the colour test the neighbour's far edge, the nearest, is taken
    DepthClustersParams any = params;
    any.edge_face_colour = 255;
    c = cloud;
    refine_sides(bgr, cam, X_WC, any, &c);
    CHECK(worst_corner_error(c, truth) > 0.03);
  }
  SECTION("no edge, or refinement off: the sides stay") {
    const cv::Mat flat(cam.size, CV_8UC1, cv::Scalar(120));
    auto c = face_corners(b, {0.01, 0, 0, 0});
    const auto before = c;
    CHECK(refine_sides(flat, cam, X_WC, params, &c) == 0);
    CHECK(worst_corner_error(c, before) == 0.0);
    DepthClustersParams off = params;
    off.edge_search = 0;
    CHECK(refine_sides(face_image(b, [](double, double) { return -1.0; }), cam, X_WC, off, &c) == 0);
    CHECK(worst_corner_error(c, before) == 0.0);
  }
}

// what the down camera sees of a disc (a cylinder's cap at height h, cardboard brown with a
// faint texture) with a white label square turned 45 deg on it, off its centre, on a neutral
// table of the cardboard's own grey level (BGR)
cv::Mat disc_image(double x, double y, double r, double h) {
  const double lx = x + 0.004, ly = y - 0.003, half = 0.018;  // the label
  return plane_image(3, h, [&](double px, double py, int texture) {
    cv::Vec3d bgr(149, 149, 149);  // grey 149, as the cardboard's
    if (std::hypot(px - x, py - y) < r) {
      bgr = cv::Vec3d(90, 140, 190);
      const double a = (px - lx + py - ly) / std::sqrt(2.0);
      const double b = (px - lx - py + ly) / std::sqrt(2.0);
      if (std::abs(a) < half && std::abs(b) < half) bgr = cv::Vec3d(235, 235, 235);
    }
    return bgr + cv::Vec3d::all(texture);
  });
}

// the square round a disc of radius r at (x, y, h), its sides along W x and y
std::array<Eigen::Vector3d, 4> disc_square(double x, double y, double r, double h) {
  return face_corners(Box{x, y, 2 * r, 2 * r, h}, {0, 0, 0, 0});
}

TEST_CASE("depth_clusters: a disc's rim is found on the image, and a square face is no disc",
          "[depth_clusters]") {
  const testing::DownCamera down = testing::down_camera(kViewer);
  const CameraModel& cam = down.model;
  const Eigen::Isometry3d& X_WC = down.X_WC;
  const DepthClustersParams params;
  const double x = 0.52, y = 0.03, r = 0.03, h = 0.025;
  const cv::Mat img = disc_image(x, y, r, h);

  SECTION("from the cloud's outline, off centre and short of the rim") {
    // the cloud saw mostly the label: 6 mm off, 8 mm short
    auto c = disc_square(x + 0.005, y - 0.0035, r - 0.008, h);
    CHECK(refine_disc(img, cam, X_WC, params, &c) >= 36);
    const Eigen::Vector3d o = (c[0] + c[1] + c[2] + c[3]) / 4.0;
    CHECK((o - Eigen::Vector3d(x, y, h)).norm() < 0.0007);
    CHECK((c[1] - c[0]).norm() / 2 == Approx(r).margin(0.0007));
    // in grey alone the rim does not show against a table of the cardboard's grey: no disc
    cv::Mat grey;
    cv::cvtColor(img, grey, cv::COLOR_BGR2GRAY);
    auto g = disc_square(x + 0.005, y - 0.0035, r - 0.008, h);
    CHECK(refine_disc(grey, cam, X_WC, params, &g) == 0);
  }
  SECTION("a square face's sides are not one circle") {
    const Box b{0.52, 0.03, 0.07, 0.07, 0.08};
    auto c = face_corners(b, {0.004, 0, -0.003, 0});
    const auto before = c;
    CHECK(refine_disc(face_image(b, [](double, double) { return -1.0; }), cam, X_WC, params, &c) == 0);
    CHECK(worst_corner_error(c, before) == 0.0);
  }
  SECTION("refinement off, or no image") {
    DepthClustersParams off = params;
    off.edge_search = 0;
    auto c = disc_square(x, y, r - 0.005, h);
    CHECK(refine_disc(img, cam, X_WC, off, &c) == 0);
    CHECK(refine_disc(cv::Mat(), cam, X_WC, params, &c) == 0);
  }
}

TEST_CASE("depth_clusters: under a layer of parcels on a plain table, the table is the plane",
          "[depth_clusters]") {
  // eight flat parcels 25 mm tall; the plain table gives a point in a hundred of its pixels, so
  // their tops hold more of the cloud than the table does (and lie within plane_max_offset),
  // while the table holds more than a quarter as much
  std::vector<Box> layer;
  for (int i = 0; i < 8; ++i) layer.push_back({0.36 + 0.1 * (i % 4), -0.07 + 0.14 * (i / 4), 0.08, 0.08, 0.025});
  cv::Mat cloud = cast_cloud(layer, 0.0005);
  int table_points = 0, top_points = 0;
  for (int i = 0; i < static_cast<int>(cloud.total()); ++i) {
    cv::Vec3f& p = cloud.at<cv::Vec3f>(i);
    if (p[2] < 0.005) {
      if (i % 100 != 0) p = cv::Vec3f::all(std::numeric_limits<float>::quiet_NaN());
      else ++table_points;
    } else if (p[2] > 0.02) {
      ++top_points;
    }
  }
  REQUIRE(top_points > 2 * table_points);
  REQUIRE(table_points > top_points / 4);
  const TablePlane t = fit_table_plane(cloud, kTableZ, DepthClustersParams{});
  REQUIRE(t.found);
  CHECK(std::abs(t.z_at(0.5, 0.0) - kTableZ) < 0.002);
}

TEST_CASE("depth_clusters: an empty table and a thin rim give no faces", "[depth_clusters]") {
  const DepthClustersParams params;
  CHECK(faces_of(cast_cloud({}, 0.001), params).empty());
  // a 10 mm wide wall is narrower than min_side
  CHECK(detect_faces(cast_cloud({{0.5, 0.0, 0.20, 0.01, 0.12}}), cv::Mat(), nominal_table(),
                     kViewer, params)
            .empty());
  // noise far above the face tolerance: no face is trusted
  CHECK(detect_faces(cast_cloud({{0.5, 0.0, 0.15, 0.10, 0.06}}, 0.02), cv::Mat(), nominal_table(),
                     kViewer, params)
            .size() <= 1);
}

// a minimal calibrated pair looking down at the table: enough for the pipeline's checks
RigCalibration down_pair(int w, int h) {
  RigCalibration cal;
  for (int k = 0; k < 2; ++k) {
    CalibratedCamera c;
    c.name = k == 0 ? "stereo_left" : "stereo_right";
    c.model.size = cv::Size(w, h);
    const double f = (h / 2.0) / std::tan(22.5 * CV_PI / 180.0);
    c.model.K = cv::Matx33d(f, 0, (w - 1) / 2.0, 0, f, (h - 1) / 2.0, 0, 0, 1);
    Eigen::Matrix3d R;
    R << 0, -1, 0, -1, 0, 0, 0, 0, -1;  // x_C = -y_W, y_C = -x_W, z_C = -z_W
    c.X_WC.linear() = R;
    c.X_WC.translation() = Eigen::Vector3d(0.5, 0.0, 1.15) + R.col(0) * (k == 0 ? 0.0 : 0.12);
    cal.cameras.push_back(c);
  }
  StereoPair p;
  p.name = "stereo";
  p.left = "stereo_left";
  p.right = "stereo_right";
  p.X_LR = cal.cameras[0].X_WC.inverse() * cal.cameras[1].X_WC;
  cal.stereo.push_back(p);
  return cal;
}

PerceptionInput input_with(const RigCalibration& cal, const cv::Mat& left, const cv::Mat& right) {
  PerceptionInput in;
  in.calibration = &cal;
  for (const auto* c : {&cal.cameras[0], &cal.cameras[1]}) {
    Frame f;
    f.camera = c->name;
    f.bgr = c == &cal.cameras[0] ? left : right;
    f.model = c->model;
    f.X_WC = c->X_WC;
    if (!f.bgr.empty()) in.frames.push_back(f);
  }
  return in;
}

bool has_flag(const PerceptionResult& r, const std::string& prefix) {
  for (const auto& f : r.flags)
    if (f.rfind(prefix, 0) == 0) return true;
  return false;
}

TEST_CASE("depth_clusters: refused inputs come back flagged, never thrown", "[depth_clusters]") {
  const DepthClustersPipeline pipeline;
  CHECK(pipeline.name() == "depth_clusters");
  CHECK(pipeline.cameras() == std::vector<std::string>{"stereo_left", "stereo_right"});
  const RigCalibration cal = down_pair(320, 180);
  cv::Mat noise(180, 320, CV_8UC3);
  cv::randu(noise, 0, 255);

  PerceptionInput none;
  CHECK_THROWS_AS(pipeline.run(none), std::invalid_argument);

  RigCalibration no_pair = cal;
  no_pair.stereo.clear();
  auto r = pipeline.run(input_with(no_pair, noise, noise));
  CHECK(has_flag(r, "calibration_mismatch: no stereo pair"));
  CHECK(r.parcels.empty());

  r = pipeline.run(input_with(cal, noise, cv::Mat()));
  CHECK(has_flag(r, "no_frame: stereo_right"));

  r = pipeline.run(input_with(cal, cv::Mat(180, 320, CV_8UC3, cv::Scalar::all(3)),
                              cv::Mat(180, 320, CV_8UC3, cv::Scalar::all(3))));
  CHECK(has_flag(r, "underexposed"));
  CHECK(r.parcels.empty());

  r = pipeline.run(input_with(cal, cv::Mat(180, 320, CV_8UC3, cv::Scalar::all(255)),
                              cv::Mat(180, 320, CV_8UC3, cv::Scalar::all(255))));
  CHECK(has_flag(r, "overexposed"));

  cv::Mat big(360, 640, CV_8UC3, cv::Scalar::all(128));
  r = pipeline.run(input_with(cal, big, big));
  CHECK(has_flag(r, "calibration_mismatch: stereo_left image is 640x360"));

  // independent noise in the two images: nothing matches
  cv::Mat noise2(180, 320, CV_8UC3);
  cv::randu(noise2, 0, 255);
  r = pipeline.run(input_with(cal, noise, noise2));
  CHECK_FALSE(r.ok());
  CHECK(r.parcels.empty());
  CHECK(r.timings_ms.count("total") == 1);
}

TEST_CASE("depth_clusters: invalid parameters are refused at construction", "[depth_clusters]") {
  DepthClustersParams p;
  p.downscale = 3;
  CHECK_THROWS_AS(DepthClustersPipeline(p), std::invalid_argument);
  p = {};
  p.sgbm_block = 4;
  CHECK_THROWS_AS(DepthClustersPipeline(p), std::invalid_argument);
}

}  // namespace
}  // namespace twinpick::perception
