// control::Chain's FK against MuJoCo's own kinematics of the same URDF: the two stacks that
// must agree on where the tool is.
#include <mujoco/mujoco.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <random>
#include <string>

#include "control/chain.h"
#include "control/robot_description.h"
#include "sim/urdf_import.h"
#include "sim/world.h"
#include "tests/support/temp_dir.h"

namespace twinpick::sim {
namespace {

Eigen::Isometry3d body_pose(const mjModel* m, const mjData* d, const std::string& body) {
  const int b = mj_name2id(m, mjOBJ_BODY, body.c_str());
  REQUIRE(b >= 0);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(d->xpos[3 * b], d->xpos[3 * b + 1], d->xpos[3 * b + 2]);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) X.linear()(r, c) = d->xmat[9 * b + 3 * r + c];
  }
  return X;
}

// max of the position error (m) and the rotation angle between A and B (rad)
double pose_error(const Eigen::Isometry3d& A, const Eigen::Isometry3d& B) {
  return std::max((A.translation() - B.translation()).norm(),
                  Eigen::AngleAxisd(A.linear().transpose() * B.linear()).angle());
}

}  // namespace

TEST_CASE("Chain FK equals MuJoCo's kinematics of the same URDF (1,000 random q, both arms)",
          "[kinematics]") {
  for (const char* urdf : {"models/ur5e/ur5e.urdf", "models/so101/so101.urdf"}) {
    INFO(urdf);
    const std::string path = testing::source_path(urdf);
    const control::RobotDescription robot = control::load_robot_description(path);
    const control::Chain chain(robot, "tool0");
    control::ChainData kin(chain);
    const ModelPtr m = compile_mjcf(urdf_to_mjcf(path), {});
    const DataPtr d(mj_makeData(m.get()));
    std::vector<int> qpos_of_joint;
    for (const auto& name : chain.joint_names()) {
      const int j = mj_name2id(m.get(), mjOBJ_JOINT, name.c_str());
      REQUIRE(j >= 0);
      qpos_of_joint.push_back(m->jnt_qposadr[j]);
    }
    std::mt19937 rng(2024);
    double worst_tip = 0, worst_link = 0;
    Eigen::VectorXd q(chain.dof());
    for (int n = 0; n < 1000; ++n) {
      // every MuJoCo joint random within its range (the jaw too: it must not move tool0)
      for (int j = 0; j < m->njnt; ++j) {
        d->qpos[m->jnt_qposadr[j]] = std::uniform_real_distribution<double>(
            m->jnt_range[2 * j], m->jnt_range[2 * j + 1])(rng);
      }
      for (int i = 0; i < chain.dof(); ++i) q[i] = d->qpos[qpos_of_joint[i]];
      mj_kinematics(m.get(), d.get());
      forward_kinematics(chain, q, kin);
      worst_tip = std::max(worst_tip, pose_error(kin.X_BT, body_pose(m.get(), d.get(), "tool0")));
      for (int i = 0; i < chain.dof(); ++i) {
        worst_link = std::max(
            worst_link, pose_error(control::link_pose(kin, i),
                                   body_pose(m.get(), d.get(), chain.joints()[i].child_link)));
      }
    }
    CHECK(worst_tip <= 1e-9);
    CHECK(worst_link <= 1e-9);
  }
}

}  // namespace twinpick::sim
