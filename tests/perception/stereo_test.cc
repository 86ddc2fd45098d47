#include "perception/stereo.h"

#include <catch2/catch.hpp>

#include "perception/camera.h"

namespace twinpick::perception {
namespace {

// a downward-looking pair like the default rig: 1280x720, f = 869 px, baseline 0.12 m
struct Rig {
  CalibratedCamera left, right;
  StereoPair pair;
};

Rig make_rig(double k1 = 0.0) {
  Rig r;
  CameraModel m;
  m.size = {1280, 720};
  m.K = cv::Matx33d(869.0, 0, 639.5, 0, 869.0, 359.5, 0, 0, 1);
  m.dist.at<double>(0) = k1;
  r.left.name = "s_left";
  r.right.name = "s_right";
  r.left.model = r.right.model = m;
  r.left.X_WC.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();  // looking down
  r.left.X_WC.translation() = Eigen::Vector3d(0.5, 0.06, 1.15);
  r.pair.name = "s";
  r.pair.left = "s_left";
  r.pair.right = "s_right";
  r.pair.X_LR.translation() = Eigen::Vector3d(0.12, 0.0, 0.0);
  r.right.X_WC = r.left.X_WC * r.pair.X_LR;
  return r;
}

}  // namespace

TEST_CASE("rectified stereo triangulates projected points back", "[stereo]") {
  for (double k1 : {0.0, -0.05}) {
    const Rig r = make_rig(k1);
    const RectifiedStereo rig = make_rectified_stereo(r.left, r.right, r.pair);
    CHECK(rig.baseline == Approx(0.12));
    for (const Eigen::Vector3d& p_W : {Eigen::Vector3d(0.5, 0.0, 0.0), Eigen::Vector3d(0.7, -0.2, 0.1),
                                      Eigen::Vector3d(0.3, 0.25, 0.05)}) {
      cv::Point2d ul, ur;
      REQUIRE(project(r.left.model, r.left.X_WC, p_W, &ul));
      REQUIRE(project(r.right.model, r.right.X_WC, p_W, &ur));
      const cv::Point2d rl = rectify_point(rig, true, ul);
      const cv::Point2d rr = rectify_point(rig, false, ur);
      CHECK(rl.y == Approx(rr.y).margin(1e-6));  // same row after rectification
      const Eigen::Vector3d q = triangulate_W(rig, rl, rl.x - rr.x);
      CHECK((q - p_W).norm() < 1e-6);
    }
  }
}

TEST_CASE("disparity range and depth resolution follow z = f b / d", "[stereo]") {
  const Rig r = make_rig();
  const RectifiedStereo rig = make_rectified_stereo(r.left, r.right, r.pair);
  const auto [d_min, d_max] = disparity_range(rig, 0.5, 1.2, 0);
  CHECK(d_min == static_cast<int>(std::floor(rig.f * 0.12 / 1.2)));
  CHECK(d_max == static_cast<int>(std::ceil(rig.f * 0.12 / 0.5)));
  // dz = z^2 dd / (f b): 1.15^2 * 0.1 / (869 * 0.12) = 1.27 mm
  CHECK(depth_resolution(rig, 1.15, 0.1) == Approx(1.15 * 1.15 * 0.1 / (rig.f * 0.12)));
  CHECK(depth_resolution(rig, 1.15, 0.1) == Approx(0.00127).epsilon(0.01));
  // the table below the rig's centre is 1.15 m away
  CHECK(plane_depth(rig, {rig.cx, rig.cy}, 0.0) == Approx(1.15).epsilon(1e-6));
}

TEST_CASE("make_rectified_stereo rejects a zero baseline and unequal sizes", "[stereo]") {
  Rig r = make_rig();
  r.pair.X_LR.translation().setZero();
  CHECK_THROWS_AS(make_rectified_stereo(r.left, r.right, r.pair), std::invalid_argument);
  r = make_rig();
  r.right.model.size = {640, 480};
  CHECK_THROWS_AS(make_rectified_stereo(r.left, r.right, r.pair), std::invalid_argument);
}

}  // namespace twinpick::perception
