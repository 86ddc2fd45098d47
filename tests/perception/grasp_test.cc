#include "perception/grasp.h"

#include <catch2/catch.hpp>
#include <cmath>

namespace twinpick::perception {
namespace {

constexpr double kPi = 3.14159265358979323846;

// a 0.2 x 0.1 face at height 0.05, long side along `yaw`, corners in the given cyclic order
std::array<Eigen::Vector3d, 4> face(double yaw, bool clockwise) {
  const Eigen::Vector3d c(0.5, 0.1, 0.05);
  const Eigen::Vector3d u(std::cos(yaw) * 0.1, std::sin(yaw) * 0.1, 0.0);
  const Eigen::Vector3d v(-std::sin(yaw) * 0.05, std::cos(yaw) * 0.05, 0.0);
  std::array<Eigen::Vector3d, 4> f = {c + u + v, c - u + v, c - u - v, c + u - v};
  if (clockwise) std::swap(f[1], f[3]);
  return f;
}

}  // namespace

TEST_CASE("detection_from_corners: the first paper's O, E, F and normal", "[grasp]") {
  const Eigen::Vector3d viewer(0.5, 0.0, 1.2);
  for (bool clockwise : {false, true}) {
    for (double yaw : {0.0, 0.4, -1.2, 1.5}) {
      const ParcelDetection d = detection_from_corners(face(yaw, clockwise), viewer);
      const auto& c = d.corners_W;
      // AB and CD are the long sides, counter-clockwise seen from above (n toward the viewer)
      CHECK((c[1] - c[0]).norm() == Approx(0.2));
      CHECK((c[3] - c[2]).norm() == Approx(0.2));
      CHECK((c[1] - c[0]).cross(c[2] - c[0]).z() > 0.0);
      CHECK(d.grasp.normal_W.isApprox(Eigen::Vector3d::UnitZ(), 1e-12));
      CHECK(d.grasp.p_WO.isApprox(Eigen::Vector3d(0.5, 0.1, 0.05), 1e-12));
      CHECK(d.grasp.p_WE.isApprox(0.5 * (c[0] + c[1]), 1e-12));
      CHECK(d.grasp.p_WF.isApprox(0.5 * (c[2] + c[3]), 1e-12));
      CHECK(d.grasp.jaw_width == Approx(0.1));
      CHECK(d.size.x() == Approx(0.2));
      CHECK(d.size.y() == Approx(0.1));
      CHECK(yaw_difference(d.yaw, yaw) < 1e-9);
      // the approach points into the face; the grasp frame is right-handed
      CHECK(d.grasp.X_WG.linear().col(2).isApprox(-Eigen::Vector3d::UnitZ(), 1e-12));
      CHECK(d.grasp.X_WG.linear().determinant() == Approx(1.0));
      CHECK(d.X_WP.linear().determinant() == Approx(1.0));
    }
  }
}

TEST_CASE("detection_from_corners: the normal faces the viewer below", "[grasp]") {
  const ParcelDetection d = detection_from_corners(face(0.3, false), Eigen::Vector3d(0.5, 0.1, -1));
  CHECK(d.grasp.normal_W.z() == Approx(-1.0));
}

TEST_CASE("detection_from_corners rejects a degenerate face", "[grasp]") {
  auto f = face(0.0, false);
  f[1] = f[0] + Eigen::Vector3d(0.0005, 0, 0);
  CHECK_THROWS_AS(detection_from_corners(f, Eigen::Vector3d(0, 0, 1)), std::invalid_argument);
}

TEST_CASE("fold_yaw folds a yaw into the half-open range from -pi/2 (out) to pi/2 (in)", "[grasp]") {
  CHECK(fold_yaw(kPi) == Approx(0.0).margin(1e-12));
  CHECK(fold_yaw(kPi / 2) == Approx(kPi / 2));
  CHECK(fold_yaw(-kPi / 2) == Approx(kPi / 2));
  CHECK(fold_yaw(3.0) == Approx(3.0 - kPi));
  CHECK(yaw_difference(0.05, kPi - 0.05) == Approx(0.1));
}

}  // namespace twinpick::perception
