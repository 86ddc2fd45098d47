// Arm fixtures for kinematics tests and benchmarks (header-only; control/ and Eigen only): the
// two arms' descriptions and chains loaded once, random in-limit configurations and a pose
// difference. The loaders need twinpick_test_support (source_path); the rest needs nothing.
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <random>

#include "control/chain.h"
#include "control/robot_description.h"
#include "tests/support/temp_dir.h"

namespace twinpick::testing {

inline constexpr double kPi = 3.14159265358979323846;

// models/ur5e/ur5e.urdf and models/so101/so101.urdf, loaded on first use.
inline const control::RobotDescription& ur5e_description() {
  static const control::RobotDescription robot =
      control::load_robot_description(source_path("models/ur5e/ur5e.urdf"));
  return robot;
}
inline const control::RobotDescription& so101_description() {
  static const control::RobotDescription robot =
      control::load_robot_description(source_path("models/so101/so101.urdf"));
  return robot;
}

// Their chains from the root link to tool0.
inline const control::Chain& ur5e_chain() {
  static const control::Chain chain(ur5e_description(), "tool0");
  return chain;
}
inline const control::Chain& so101_chain() {
  static const control::Chain chain(so101_description(), "tool0");
  return chain;
}

// A configuration uniform within the chain's joint limits.
inline Eigen::VectorXd random_q(const control::Chain& chain, std::mt19937& rng) {
  Eigen::VectorXd q(chain.dof());
  for (int i = 0; i < chain.dof(); ++i) {
    q[i] = std::uniform_real_distribution<double>(chain.lower()[i], chain.upper()[i])(rng);
  }
  return q;
}

// The largest absolute difference between A and B's translations and rotation-matrix entries.
inline double pose_error(const Eigen::Isometry3d& A, const Eigen::Isometry3d& B) {
  return std::max((A.translation() - B.translation()).cwiseAbs().maxCoeff(),
                  (A.linear() - B.linear()).cwiseAbs().maxCoeff());
}

}  // namespace twinpick::testing
