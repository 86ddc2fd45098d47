#include "perception/grasp.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace twinpick::perception {

double fold_yaw(double yaw) {
  constexpr double kPi = 3.14159265358979323846;
  yaw = std::remainder(yaw, kPi);  // (-pi/2, pi/2]
  if (yaw <= -kPi / 2) yaw += kPi;
  return yaw;
}

double yaw_difference(double a, double b) { return std::abs(fold_yaw(a - b)); }

ParcelDetection detection_from_corners(const std::array<Eigen::Vector3d, 4>& corners_W,
                                       const Eigen::Vector3d& p_W_viewer) {
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < i; ++j) {
      if ((corners_W[i] - corners_W[j]).norm() < 1e-3) {
        throw std::invalid_argument("degenerate face: corners closer than 1 mm");
      }
    }
  }
  std::array<Eigen::Vector3d, 4> c = corners_W;
  // counter-clockwise as seen from the viewer: n = (B-A)x(C-A) toward the viewer
  const Eigen::Vector3d centroid = (c[0] + c[1] + c[2] + c[3]) / 4.0;
  const Eigen::Vector3d n0 = (c[1] - c[0]).cross(c[2] - c[0]) + (c[2] - c[0]).cross(c[3] - c[0]);
  if (n0.dot(p_W_viewer - centroid) < 0.0) std::swap(c[1], c[3]);
  // start at the corner that makes AB a long side (mean of the two opposite sides)
  const double ab = (c[1] - c[0]).norm() + (c[3] - c[2]).norm();
  const double bc = (c[2] - c[1]).norm() + (c[0] - c[3]).norm();
  if (bc > ab) c = {c[1], c[2], c[3], c[0]};
  const Eigen::Vector3d& A = c[0];
  const Eigen::Vector3d& B = c[1];
  const Eigen::Vector3d& C = c[2];
  const Eigen::Vector3d& D = c[3];

  ParcelDetection det;
  det.corners_W = c;
  // the paper's normal (B-A)x(C-A); averaged with (C-A)x(D-A) so a non-planar quad stays fair
  Eigen::Vector3d n = (B - A).cross(C - A) + (C - A).cross(D - A);
  n.normalize();
  // long axis: mean direction of AB and DC, projected onto the face plane
  Eigen::Vector3d x = (B - A) + (C - D);
  x -= n * n.dot(x);
  x.normalize();
  // fold so that the long axis points toward +x of W (or +y when it is perpendicular)
  if (x.x() < -1e-9 || (std::abs(x.x()) <= 1e-9 && x.y() < 0.0)) x = -x;
  const Eigen::Vector3d y = n.cross(x);

  det.X_WP.linear().col(0) = x;
  det.X_WP.linear().col(1) = y;
  det.X_WP.linear().col(2) = n;
  det.X_WP.translation() = centroid;
  det.size = Eigen::Vector3d(0.5 * ab, 0.5 * bc, 0.0);
  if (det.size.y() > det.size.x()) std::swap(det.size.x(), det.size.y());
  det.yaw = fold_yaw(std::atan2(x.y(), x.x()));

  GraspPose& g = det.grasp;
  g.p_WO = centroid;
  g.p_WE = 0.5 * (A + B);
  g.p_WF = 0.5 * (C + D);
  g.normal_W = n;
  g.jaw_width = (g.p_WE - g.p_WF).norm();
  // approach z = -n, x along the long side, y = z cross x (right-handed)
  g.X_WG.linear().col(0) = x;
  g.X_WG.linear().col(2) = -n;
  g.X_WG.linear().col(1) = (-n).cross(x);
  g.X_WG.translation() = centroid;
  return det;
}

std::vector<Eigen::Vector3d> inscribed_circle(const std::array<Eigen::Vector3d, 4>& corners_W, int n) {
  const Eigen::Vector3d centre = (corners_W[0] + corners_W[1] + corners_W[2] + corners_W[3]) / 4.0;
  // half-diagonals to the side middles: u toward side 01, v toward side 12
  const Eigen::Vector3d u = 0.5 * (corners_W[0] + corners_W[1]) - centre;
  const Eigen::Vector3d v = 0.5 * (corners_W[1] + corners_W[2]) - centre;
  std::vector<Eigen::Vector3d> rim;
  rim.reserve(static_cast<size_t>(std::max(0, n)));
  constexpr double kPi = 3.14159265358979323846;
  for (int k = 0; k < n; ++k) {
    const double a = 2.0 * kPi * k / n;
    rim.push_back(centre + std::cos(a) * u + std::sin(a) * v);
  }
  return rim;
}

std::vector<Eigen::Vector3d> face_outline(const ParcelDetection& det) {
  if (det.round) return inscribed_circle(det.corners_W, 32);
  return {det.corners_W.begin(), det.corners_W.end()};
}

}  // namespace twinpick::perception
