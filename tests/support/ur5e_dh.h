// The UR5e's forward kinematics from Universal Robots' published standard DH table: the oracle
// the URDF (models/ur5e/ur5e.urdf) and everything built on it are checked against.
#pragma once

#include <Eigen/Geometry>

namespace twinpick::testing {

// Pose of the flange (DH frame 6) in the base frame for joint angles q[0..5] (rad).
inline Eigen::Isometry3d ur5e_dh(const double* q) {
  constexpr double kHalfPi = 1.57079632679489661923;
  const double d[6] = {0.1625, 0, 0, 0.1333, 0.0997, 0.0996};
  const double a[6] = {0, -0.425, -0.3922, 0, 0, 0};
  const double alpha[6] = {kHalfPi, 0, 0, kHalfPi, -kHalfPi, 0};
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 6; ++i) {
    X = X * Eigen::AngleAxisd(q[i], Eigen::Vector3d::UnitZ()) *
        Eigen::Translation3d(a[i], 0, d[i]) * Eigen::AngleAxisd(alpha[i], Eigen::Vector3d::UnitX());
  }
  return X;
}

}  // namespace twinpick::testing
