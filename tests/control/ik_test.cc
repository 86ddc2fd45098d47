#include "control/ik.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <random>
#include <string>

#include "control/chain.h"
#include "control/robot_description.h"
#include "control/ur_ik.h"
#include "tests/support/arm_fixtures.h"
#include "tests/support/ur5e_dh.h"

namespace twinpick::control {
namespace {

using testing::kPi;
using testing::random_q;
using testing::so101_description;
using testing::ur5e_description;

// the UR5e with every arm joint limited to +-limit (rad)
RobotDescription ur5e_limited(double limit) {
  RobotDescription robot = ur5e_description();
  for (auto& j : robot.joints) {
    if (!j.movable()) continue;
    j.limits.lower = -limit;
    j.limits.upper = limit;
  }
  return robot;
}

// an SO-101 configuration whose tool0 z points straight down: the pitch joints (all about +y)
// sum to pi/2; pan, lift, elbow and roll uniform within the limits, wrist_flex from the sum
Eigen::VectorXd top_down_q(const Chain& chain, std::mt19937& rng) {
  for (;;) {
    Eigen::VectorXd q = random_q(chain, rng);
    q[3] = kPi / 2 - q[1] - q[2];
    if (chain.within_limits(q)) return q;
  }
}

double wrapped_distance(const Vector6d& a, const Eigen::VectorXd& b) {
  double worst = 0;
  for (int i = 0; i < 6; ++i) {
    worst = std::max(worst, std::abs(std::remainder(a[i] - b[i], 2 * kPi)));
  }
  return worst;
}

}  // namespace

TEST_CASE("UrIk: reads UR's DH table from the UR5e URDF", "[kinematics]") {
  const Chain chain(ur5e_description());
  const UrIk ik(chain);
  CHECK(ik.dh().d1 == Approx(0.1625).margin(1e-12));
  CHECK(ik.dh().a2 == Approx(-0.425).margin(1e-12));
  CHECK(ik.dh().a3 == Approx(-0.3922).margin(1e-12));
  CHECK(ik.dh().d4 == Approx(0.1333).margin(1e-12));
  CHECK(ik.dh().d5 == Approx(0.0997).margin(1e-12));
  CHECK(ik.dh().d6 == Approx(0.0996).margin(1e-12));
  CHECK(ik.X_B0().isApprox(Eigen::Isometry3d::Identity(), 1e-12));
  CHECK(ik.X_6T().isApprox(Eigen::Isometry3d::Identity(), 1e-12));

  // a tool further out is folded into X_6T; the 5-DOF arm is refused with a message
  CHECK_THROWS_WITH(UrIk(Chain(so101_description())),
                    Catch::Contains("5 movable joints (6 needed)"));
  CHECK_THROWS_WITH(UrIk(Chain(so101_description(), "jaw")), Catch::Contains("not a UR-class arm"));
}

TEST_CASE("UrIk: all solutions reproduce the pose, q is among them (1,000 random q)",
          "[kinematics]") {
  const Chain chain(ur5e_description());
  const UrIk ik(chain);
  ChainData kin(chain);
  std::mt19937 rng(41);
  double worst_residual = 0, worst_self = 0, worst_other_seed = 0;
  int found_self = 0, solved = 0;
  for (int n = 0; n < 1000; ++n) {
    const Eigen::VectorXd q = random_q(chain, rng);
    const Eigen::Isometry3d X = tip_pose(chain, q, kin);
    UrIkSolutions all;
    ik.solve_all(X, q, all);
    double nearest = 1e9;
    for (int s = 0; s < all.count; ++s) {
      const Eigen::Isometry3d Xs = tip_pose(chain, all.q[s], kin);
      worst_residual = std::max(worst_residual, (Xs.translation() - X.translation()).norm());
      worst_residual =
          std::max(worst_residual, Eigen::AngleAxisd(Xs.linear().transpose() * X.linear()).angle());
      CHECK(chain.within_limits(all.q[s]));
      nearest = std::min(nearest, (all.q[s] - q).cwiseAbs().maxCoeff());
    }
    if (all.count > 0 && (all.q[0] - q).cwiseAbs().maxCoeff() == nearest) ++found_self;
    worst_self = std::max(worst_self, nearest);

    // from another seed: the nearest valid solution, and q modulo 2 pi among all of them
    const Eigen::VectorXd seed = random_q(chain, rng);
    Eigen::VectorXd q_ik;
    const IkResult r = ik.solve(X, seed, q_ik);
    if (r.ok()) ++solved;
    worst_residual = std::max({worst_residual, r.position_error, r.rotation_error});
    const Eigen::Isometry3d X_ik = tip_pose(chain, q_ik, kin);
    worst_residual = std::max(worst_residual, (X_ik.translation() - X.translation()).norm());
    ik.solve_all(X, seed, all);
    double nearest_wrapped = 1e9;
    for (int s = 0; s < all.count; ++s) {
      nearest_wrapped = std::min(nearest_wrapped, wrapped_distance(all.q[s], q));
    }
    worst_other_seed = std::max(worst_other_seed, nearest_wrapped);
  }
  CHECK(solved == 1000);
  CHECK(found_self == 1000);  // sorted: q itself (seed = q) comes first
  CHECK(worst_residual <= 1e-9);
  CHECK(worst_self <= 1e-9);
  CHECK(worst_other_seed <= 1e-9);
}

TEST_CASE("UrIk: 8 distinct solutions well inside the workspace", "[kinematics]") {
  const Chain chain(ur5e_description());
  const UrIk ik(chain);
  ChainData kin(chain);
  // not every pose has 8 (the other shoulder branch may put the wrist out of the elbow's
  // reach); this one, a pick over the table, does
  Eigen::VectorXd q(6);
  q << 0.0, -1.2, 1.4, -1.8, -1.5708, 0.0;
  UrIkSolutions all;
  CHECK(ik.solve_all(tip_pose(chain, q, kin), q, all) == 8);
  REQUIRE(all.count == 8);
  for (int a = 0; a < all.count; ++a) {
    const Eigen::Isometry3d X = tip_pose(chain, all.q[a], kin);
    CHECK((X.translation() - tip_pose(chain, q, kin).translation()).norm() < 1e-9);
    for (int b = a + 1; b < all.count; ++b) CHECK(wrapped_distance(all.q[a], all.q[b]) > 1e-3);
  }
}

TEST_CASE("UrIk: failure reasons", "[kinematics]") {
  const Chain chain(ur5e_description());
  const UrIk ik(chain);
  Eigen::VectorXd q;
  Eigen::Isometry3d far = Eigen::Isometry3d::Identity();
  far.translation() << 2.0, 0.5, 0.3;
  CHECK(ik.solve(far, Vector6d::Zero(), q).status == IkStatus::kUnreachable);
  // inside the shoulder's cylinder of radius d4
  Eigen::Isometry3d inside = Eigen::Isometry3d::Identity();
  inside.translation() << 0.02, 0.0, 0.5;
  CHECK(ik.solve(inside, Vector6d::Zero(), q).status == IkStatus::kUnreachable);

  // reachable only outside +-0.5 rad on every joint
  const RobotDescription tight = ur5e_limited(0.5);
  const Chain tight_chain(tight);
  const UrIk tight_ik(tight_chain);
  ChainData kin(chain);
  Eigen::VectorXd q_out(6);
  q_out << 2.0, -1.0, 1.0, -1.0, 1.0, 0.5;
  const IkResult r = tight_ik.solve(tip_pose(chain, q_out, kin), Vector6d::Zero(), q);
  CHECK(r.status == IkStatus::kJointLimits);
  CHECK(r.iterations > 0);  // real solutions, none within the limits
}

TEST_CASE("solve_ik: UR5e full pose from random seeds (1,000 random reachable poses)",
          "[kinematics]") {
  const Chain chain(ur5e_description());
  IkData data(chain);
  ChainData kin(chain);
  IkOptions options;
  std::mt19937 rng(101);
  int ok = 0;
  double worst_p = 0, worst_r = 0;
  for (int n = 0; n < 1000; ++n) {
    const Eigen::Isometry3d X = tip_pose(chain, random_q(chain, rng), kin);
    const Eigen::VectorXd seed = random_q(chain, rng);
    Eigen::VectorXd q;
    const IkResult r = solve_ik(chain, X, seed, options, data, q);
    if (!r.ok()) continue;
    ++ok;
    CHECK(chain.within_limits(q));
    // the residuals reported are the true ones
    const IkResult check = ik_residuals(chain, X, q, IkMode::kFullPose, options.axis_T, kin);
    CHECK(check.position_error == Approx(r.position_error).margin(1e-15));
    worst_p = std::max(worst_p, check.position_error);
    worst_r = std::max(worst_r, check.rotation_error);
  }
  INFO("successes " << ok << " / 1000");
  CHECK(ok >= 995);
  CHECK(worst_p <= 1e-6);
  CHECK(worst_r <= 1e-5);
}

TEST_CASE("solve_ik: SO-101 top-down grasps, position + tool z down (1,000 targets)",
          "[kinematics]") {
  const Chain chain(so101_description());
  IkData data(chain);
  ChainData kin(chain);
  IkOptions options;
  options.mode = IkMode::kPositionAxis;
  std::mt19937 rng(202);
  int ok = 0;
  double worst_p = 0, worst_r = 0;
  for (int n = 0; n < 1000; ++n) {
    // the target: a position the arm reaches with z down; its yaw is not asked for
    const Eigen::Isometry3d X_reached = tip_pose(chain, top_down_q(chain, rng), kin);
    REQUIRE(X_reached.linear().col(2).z() < -1.0 + 1e-12);
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = X_reached.translation();
    X.linear() = Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()).toRotationMatrix();  // z down
    const Eigen::VectorXd seed = random_q(chain, rng);
    Eigen::VectorXd q;
    const IkResult r = solve_ik(chain, X, seed, options, data, q);
    if (!r.ok()) continue;
    ++ok;
    CHECK(chain.within_limits(q));
    const Eigen::Isometry3d X_q = tip_pose(chain, q, kin);
    worst_p = std::max(worst_p, (X_q.translation() - X.translation()).norm());
    worst_r = std::max(worst_r, std::acos(std::min(1.0, -X_q.linear().col(2).z())));
  }
  INFO("successes " << ok << " / 1000");
  CHECK(ok >= 990);
  CHECK(worst_p <= 1e-6);
  CHECK(worst_r <= 1e-5);
}

TEST_CASE("solve_ik: position only", "[kinematics]") {
  const Chain chain(so101_description());
  IkData data(chain);
  ChainData kin(chain);
  IkOptions options;
  options.mode = IkMode::kPosition;
  std::mt19937 rng(303);
  int ok = 0;
  for (int n = 0; n < 200; ++n) {
    const Eigen::Isometry3d X = tip_pose(chain, random_q(chain, rng), kin);
    Eigen::VectorXd q;
    const IkResult r = solve_ik(chain, X, Eigen::VectorXd::Zero(5), options, data, q);
    if (r.ok()) {
      ++ok;
      CHECK((tip_pose(chain, q, kin).translation() - X.translation()).norm() <= 1e-6);
      CHECK(r.rotation_error == 0.0);
    }
  }
  CHECK(ok == 200);
}

TEST_CASE("solve_ik: failure reasons and determinism", "[kinematics]") {
  const Chain chain(ur5e_description());
  IkData data(chain);
  ChainData kin(chain);
  IkOptions options;
  Eigen::VectorXd q;

  Eigen::Isometry3d far = Eigen::Isometry3d::Identity();
  far.translation() << 3.0, 0.0, 0.5;
  const IkResult unreachable = solve_ik(chain, far, Eigen::VectorXd::Zero(6), options, data, q);
  CHECK(unreachable.status == IkStatus::kUnreachable);
  CHECK(unreachable.position_error > 1.5);
  CHECK(to_string(unreachable.status) == "unreachable");

  // within the reach bound but outside the workspace: found out by the search
  Eigen::Isometry3d just_out = Eigen::Isometry3d::Identity();
  just_out.translation() << 1.05, 0.0, 0.16;
  CHECK(solve_ik(chain, just_out, Eigen::VectorXd::Zero(6), options, data, q).status ==
        IkStatus::kUnreachable);

  const RobotDescription tight = ur5e_limited(0.5);
  const Chain tight_chain(tight);
  IkData tight_data(tight_chain);
  Eigen::VectorXd q_out(6);
  q_out << 2.0, -1.0, 1.0, -1.0, 1.0, 0.5;
  const Eigen::Isometry3d X_out = tip_pose(chain, q_out, kin);
  const IkResult limits =
      solve_ik(tight_chain, X_out, Eigen::VectorXd::Zero(6), options, tight_data, q);
  CHECK(limits.status == IkStatus::kJointLimits);
  CHECK(tight_chain.within_limits(q));  // the best q found stays within the limits

  // same inputs, same outputs
  std::mt19937 rng(7);
  const Eigen::Isometry3d X = tip_pose(chain, random_q(chain, rng), kin);
  const Eigen::VectorXd seed = random_q(chain, rng);
  Eigen::VectorXd q1, q2;
  const IkResult r1 = solve_ik(chain, X, seed, options, data, q1);
  const IkResult r2 = solve_ik(chain, X, seed, options, data, q2);
  CHECK(r1.ok());
  CHECK(r1.iterations == r2.iterations);
  CHECK(q1 == q2);
}

}  // namespace twinpick::control
