#include "control/chain.h"

#include <Eigen/SVD>
#include <catch2/catch.hpp>
#include <cmath>
#include <random>
#include <string>

#include "control/robot_description.h"
#include "tests/support/arm_fixtures.h"
#include "tests/support/ur5e_dh.h"

namespace twinpick::control {
namespace {

using testing::kPi;
using testing::pose_error;
using testing::random_q;
using testing::so101_description;
using testing::ur5e_description;

std::string error_of(const RobotDescription& robot, const std::string& tip) {
  try {
    const Chain chain(robot, tip);
  } catch (const UrdfError& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace

TEST_CASE("Chain: UR5e joints, limits and tool offset", "[kinematics]") {
  const Chain chain(ur5e_description());
  REQUIRE(chain.dof() == 6);
  CHECK(chain.root_link() == "base_link");
  CHECK(chain.tip_link() == "tool0");
  CHECK(chain.joint_names() == std::vector<std::string>{"shoulder_pan_joint", "shoulder_lift_joint",
                                                        "elbow_joint", "wrist_1_joint",
                                                        "wrist_2_joint", "wrist_3_joint"});
  CHECK(chain.joints()[5].child_link == "wrist_3_link");
  CHECK(chain.X_LT().isApprox(Eigen::Isometry3d::Identity(), 1e-15));
  CHECK(chain.lower()[2] == Approx(-kPi).margin(1e-12));
  CHECK(chain.upper()[0] == Approx(2 * kPi).margin(1e-12));
  CHECK(chain.velocity_limits()[4] == Approx(kPi).margin(1e-12));
  CHECK(chain.effort_limits()[0] == 150);
  CHECK(chain.effort_limits()[5] == 28);
  // reach: the link lengths after the shoulder joint bound the tool's distance from it
  CHECK(chain.reach() > 0.425 + 0.3922);
  CHECK(chain.reach() < 1.2);

  Eigen::VectorXd q = Eigen::VectorXd::Zero(6);
  CHECK(chain.within_limits(q));
  q[2] = 3.2;
  CHECK_FALSE(chain.within_limits(q));
  chain.clamp(q);
  CHECK(q[2] == Approx(kPi).margin(1e-12));

  // the wrist_3 link frame is the tip here (tool0 is identity on it)
  ChainData data(chain);
  forward_kinematics(chain, Eigen::VectorXd::Zero(6), data);
  CHECK((data.X_BT.translation() - Eigen::Vector3d(-0.8172, -0.2329, 0.0628)).norm() < 1e-12);
  CHECK(pose_error(link_pose(data, 5), data.X_BT) < 1e-15);
}

TEST_CASE("Chain: SO-101 arm to tool0 skips the jaw, folds the fixed tool joint", "[kinematics]") {
  const Chain chain(so101_description());
  REQUIRE(chain.dof() == 5);
  CHECK(chain.joint_names() == std::vector<std::string>{"shoulder_pan", "shoulder_lift",
                                                        "elbow_flex", "wrist_flex", "wrist_roll"});
  CHECK((chain.X_LT().translation() - Eigen::Vector3d(0.089, 0, -0.0078)).norm() < 1e-12);
  ChainData data(chain);
  forward_kinematics(chain, Eigen::VectorXd::Zero(5), data);
  // models/README.md: at q = 0 tool0 is at (0.3433992, -0.0001778, 0.22657), z = +x, x = -z
  CHECK((data.X_BT.translation() - Eigen::Vector3d(0.3433992, -0.0001778, 0.22657)).norm() < 1e-9);
  CHECK((data.X_BT.linear().col(2) - Eigen::Vector3d::UnitX()).norm() < 1e-12);
  CHECK((data.X_BT.linear().col(0) + Eigen::Vector3d::UnitZ()).norm() < 1e-12);
  // another tip: the jaw link includes the gripper joint
  const Chain jaw(so101_description(), "jaw");
  CHECK(jaw.dof() == 6);
  CHECK(jaw.joint_names().back() == "gripper");
}

TEST_CASE("Chain: clear errors for a bad tip", "[kinematics]") {
  const std::string unknown = error_of(ur5e_description(), "flange");
  CHECK_THAT(unknown, Catch::Contains("ur5e.urdf"));
  CHECK_THAT(unknown, Catch::Contains("no link named 'flange'"));
  CHECK_THAT(unknown, Catch::Contains("wrist_3_link"));  // lists the links
  const std::string none = error_of(ur5e_description(), "base_link");
  CHECK_THAT(none, Catch::Contains("no movable joint"));
  CHECK_THAT(none, Catch::Contains("base_link -> base_link"));
  CHECK(error_of(ur5e_description(), "shoulder_link") == "(no error)");
}

TEST_CASE("Chain: UR5e FK equals the standard DH product at 1,000 random q", "[kinematics]") {
  const Chain chain(ur5e_description());
  ChainData data(chain);
  std::mt19937 rng(3);
  double worst = 0;
  for (int n = 0; n < 1000; ++n) {
    const Eigen::VectorXd q = random_q(chain, rng);
    worst = std::max(worst, pose_error(tip_pose(chain, q, data), testing::ur5e_dh(q.data())));
  }
  CHECK(worst <= 1e-12);
}

TEST_CASE("Chain: the geometric Jacobian matches finite differences", "[kinematics]") {
  for (const char* arm : {"ur5e", "so101"}) {
    INFO(arm);
    const Chain chain(std::string(arm) == "ur5e" ? ur5e_description() : so101_description());
    ChainData data(chain), probe(chain);
    std::mt19937 rng(17);
    double worst = 0;
    for (int n = 0; n < 100; ++n) {
      const Eigen::VectorXd q = random_q(chain, rng);
      const Eigen::MatrixXd J = jacobian(chain, q, data);
      const Eigen::Isometry3d X = data.X_BT;
      constexpr double h = 1e-6;
      for (int i = 0; i < chain.dof(); ++i) {
        Eigen::VectorXd qp = q, qm = q;
        qp[i] += h;
        qm[i] -= h;
        const Eigen::Isometry3d Xp = tip_pose(chain, qp, probe);
        const Eigen::Isometry3d Xm = tip_pose(chain, qm, probe);
        const Eigen::Vector3d v = (Xp.translation() - Xm.translation()) / (2 * h);
        // angular velocity from dR/dq R^T (skew-symmetric)
        const Eigen::Matrix3d W = (Xp.linear() - Xm.linear()) / (2 * h) * X.linear().transpose();
        const Eigen::Vector3d w(W(2, 1), W(0, 2), W(1, 0));
        worst = std::max(worst, (J.col(i).head<3>() - v).cwiseAbs().maxCoeff());
        worst = std::max(worst, (J.col(i).tail<3>() - w).cwiseAbs().maxCoeff());
      }
    }
    CHECK(worst < 1e-8);
  }
}

TEST_CASE("Chain: manipulability is the product of J's singular values", "[kinematics]") {
  const Chain chain(ur5e_description());
  ChainData data(chain);
  std::mt19937 rng(23);
  for (int n = 0; n < 20; ++n) {
    const Eigen::VectorXd q = random_q(chain, rng);
    const double w = manipulability(chain, q, data);
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(Eigen::MatrixXd(data.J));
    CHECK(w == Approx(svd.singularValues().prod()).epsilon(1e-9));
  }
  // wrist singularity: wrist_2 at 0 lines up wrist_1 and wrist_3
  Eigen::VectorXd q(6);
  q << 0.3, -1.2, 1.4, -0.7, 0.0, 0.5;
  CHECK(manipulability(chain, q, data) < 1e-12);
  q[4] = 1.0;
  CHECK(manipulability(chain, q, data) > 1e-3);

  // 5-DOF: sqrt(det(J^T J))
  const Chain arm(so101_description());
  ChainData small(arm);
  const Eigen::VectorXd q5 = random_q(arm, rng);
  const double w5 = manipulability(arm, q5, small);
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(Eigen::MatrixXd(small.J));
  CHECK(w5 == Approx(svd.singularValues().prod()).epsilon(1e-9));
}

TEST_CASE("Chain: axial_push reads the push along an axis from the efforts it causes", "[kinematics]") {
  std::mt19937 rng(31);
  for (const RobotDescription& robot : {ur5e_description(), so101_description()}) {
    const Chain chain(robot);
    ChainData data(chain);
    Eigen::Isometry3d X_TE = Eigen::Isometry3d::Identity();
    X_TE.translation() = Eigen::Vector3d(0.01, -0.02, 0.10);
    const Eigen::Vector3d z_T(0.0, 0.0, 1.0);
    for (int n = 0; n < 10; ++n) {
      const Eigen::VectorXd q = random_q(chain, rng);
      // the point's Jacobian by central differences, independent of the chain's own
      const auto point = [&](const Eigen::VectorXd& qq) {
        return Eigen::Vector3d(tip_pose(chain, qq, data) * X_TE.translation());
      };
      Eigen::MatrixXd J(3, chain.dof());
      for (int i = 0; i < chain.dof(); ++i) {
        Eigen::VectorXd a = q, b = q;
        a[i] += 1e-6;
        b[i] -= 1e-6;
        J.col(i) = (point(a) - point(b)) / 2e-6;
      }
      const Eigen::Vector3d z_B = tip_pose(chain, q, data).linear() * z_T;
      // 17 N pushed along the axis: the efforts it takes, read back
      const Eigen::VectorXd push = J.transpose() * (17.0 * z_B);
      CHECK(axial_push(chain, q, X_TE, z_T, push, data) == Approx(17.0).epsilon(1e-5));
      // efforts in a pattern no push along the axis makes (gravity's share as the arm moves):
      // none of it reads as a push
      const Eigen::VectorXd g = J.transpose() * z_B;
      Eigen::VectorXd other = Eigen::VectorXd::Zero(chain.dof());
      other[1] = 3.5;
      other -= g * (g.dot(other) / g.squaredNorm());
      CHECK(std::abs(axial_push(chain, q, X_TE, z_T, other, data)) < 1e-6);
      CHECK(std::abs(axial_push(chain, q, X_TE, z_T, push + other, data) - 17.0) < 1e-4);
    }
  }
}

}  // namespace twinpick::control
