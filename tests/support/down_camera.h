// A camera looking straight down, for perception tests that draw their own images (no renderer):
// 1280x720, f = 868 px, no distortion, image x along -y W and image y along -x W.
#pragma once

#include <Eigen/Geometry>

#include "perception/camera.h"

namespace twinpick::testing {

struct DownCamera {
  perception::CameraModel model;
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();

  // the point of the horizontal plane at height z that pixel (u, v) sees
  Eigen::Vector3d on_plane(int u, int v, double z) const {
    const Eigen::Vector3d dir = X_WC.linear() * Eigen::Vector3d((u - 639.5) / 868, (v - 359.5) / 868, 1);
    return X_WC.translation() + dir * ((z - X_WC.translation().z()) / dir.z());
  }
};

inline DownCamera down_camera(const Eigen::Vector3d& position_W) {
  DownCamera c;
  c.model.size = cv::Size(1280, 720);
  c.model.K = cv::Matx33d(868, 0, 639.5, 0, 868, 359.5, 0, 0, 1);
  c.X_WC.linear() << 0, -1, 0, -1, 0, 0, 0, 0, -1;
  c.X_WC.translation() = position_W;
  return c;
}

}  // namespace twinpick::testing
