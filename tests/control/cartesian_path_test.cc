// Cartesian straight lines through IK: on the line at every sample (1e-6 m) and close to it in
// between, continuous, within the tool's speed cap and the joints' limits, for the UR5e (closed
// form and numeric) and the SO-101 (numeric, position + approach axis); failures say why.
#include "control/cartesian_path.h"

#include <catch2/catch.hpp>
#include <cmath>

#include "control/chain.h"
#include "control/robot_description.h"
#include "control/ur_ik.h"
#include "tests/support/arm_fixtures.h"

namespace twinpick::control {
namespace {

using testing::kPi;
using testing::so101_chain;
using testing::ur5e_chain;

Eigen::VectorXd vec(std::initializer_list<double> v) {
  Eigen::VectorXd q(v.size());
  int i = 0;
  for (double x : v) q[i++] = x;
  return q;
}

// distance of p from the segment a..b
double line_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double u = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (a + u * ab - p).norm();
}

struct LineCheck {
  double sample_deviation = 0;   // m, at the IK samples
  double between_deviation = 0;  // m, densely in time
  double peak_speed = 0;         // m/s of E
  double velocity_ratio = 0, acceleration_ratio = 0;
  double max_joint_step = 0;  // rad between IK samples
  bool within_position_limits = true;
};

LineCheck check_line(const Chain& chain, const CartesianResult& r, const MotionLimits& limits,
                     const CartesianOptions& options) {
  LineCheck c;
  ChainData kin(chain);
  const Eigen::Vector3d a = r.X_BE.front().translation(), b = r.X_BE.back().translation();
  for (int k = 0; k < r.q.cols(); ++k) {
    const Eigen::Vector3d p = (tip_pose(chain, r.q.col(k), kin) * options.X_TE).translation();
    c.sample_deviation = std::max(c.sample_deviation, (p - r.X_BE[k].translation()).norm());
    if (k > 0) {
      c.max_joint_step =
          std::max(c.max_joint_step, (r.q.col(k) - r.q.col(k - 1)).cwiseAbs().maxCoeff());
    }
  }
  const JointTrajectory& tr = r.trajectory;
  const int samples = 5000;
  const double dt = tr.duration() / samples;
  Eigen::VectorXd q, qd, qdd;
  Eigen::Vector3d last = a;
  for (int k = 0; k <= samples; ++k) {
    tr.sample(k * dt, q, qd, qdd);
    const Eigen::Vector3d p = (tip_pose(chain, q, kin) * options.X_TE).translation();
    c.between_deviation = std::max(c.between_deviation, line_distance(p, a, b));
    // E's speed from the Jacobian: v_E = v_T + w_T x p_TE (in B)
    jacobian(chain, q, kin);
    const Eigen::Vector3d v_T = kin.J.topRows<3>() * qd, w_T = kin.J.bottomRows<3>() * qd;
    const Eigen::Vector3d v_E = v_T + w_T.cross(kin.X_BT.linear() * options.X_TE.translation());
    c.peak_speed = std::max(c.peak_speed, v_E.norm());
    c.velocity_ratio =
        std::max(c.velocity_ratio, qd.cwiseAbs().cwiseQuotient(limits.velocity).maxCoeff());
    c.acceleration_ratio = std::max(c.acceleration_ratio,
                                    qdd.cwiseAbs().cwiseQuotient(limits.acceleration).maxCoeff());
    c.within_position_limits = c.within_position_limits && chain.within_limits(q, 1e-9);
    last = p;
  }
  return c;
}

// the suction tool: its face 0.1 m along tool0's z
CartesianOptions suction_options() {
  CartesianOptions o;
  o.X_TE = Eigen::Translation3d(0, 0, 0.1);
  return o;
}

const Eigen::VectorXd kUrDown = vec({kPi, -kPi / 2, kPi / 2, -kPi / 2, -kPi / 2, 0.0});

TEST_CASE("UR5e approach and retreat: on the line, continuous, within limits", "[cartesian]") {
  const Chain& chain = ur5e_chain();
  const UrIk ur(chain);
  const MotionLimits limits = limits_from_chain(chain);
  for (const UrIk* solver : {&ur, static_cast<const UrIk*>(nullptr)}) {
    INFO((solver ? "closed form" : "numeric"));
    CartesianPlanner planner(chain, solver);
    CartesianOptions options = suction_options();
    const CartesianResult down = planner.move_by(kUrDown, {0, 0, -0.15}, limits, options);
    REQUIRE(down.ok());
    CHECK(down.length == Approx(0.15));
    CHECK(down.q.cols() == 31);  // 5 mm steps
    const LineCheck c = check_line(chain, down, limits, options);
    CHECK(c.sample_deviation <= 1e-6);
    CHECK(c.between_deviation <= 1e-5);
    CHECK(c.peak_speed <= options.max_speed);
    CHECK(c.velocity_ratio <= 1 + 1e-9);
    CHECK(c.acceleration_ratio <= 1 + 1e-9);
    CHECK(c.max_joint_step < 0.05);
    CHECK(c.within_position_limits);
    // and back up, from where the approach ended
    const CartesianResult up =
        planner.move_by(down.trajectory.end(), {0, 0, 0.15}, limits, options);
    REQUIRE(up.ok());
    CHECK((up.trajectory.end() - kUrDown).cwiseAbs().maxCoeff() < 1e-5);
  }
}

TEST_CASE("UR5e lines at 1 m/s and 0.25 m/s: the speed caps hold", "[cartesian]") {
  const Chain& chain = ur5e_chain();
  const UrIk ur(chain);
  const MotionLimits limits = limits_from_chain(chain);
  CartesianPlanner planner(chain, &ur);
  CartesianOptions options = suction_options();
  const Eigen::Vector3d kLong(-0.3, 0.2, 0.0);
  const CartesianResult r = planner.move_by(kUrDown, kLong, limits, options);
  REQUIRE(r.ok());
  const LineCheck c = check_line(chain, r, limits, options);
  INFO("peak speed " << c.peak_speed << " m/s, duration " << r.trajectory.duration() << " s");
  CHECK(c.sample_deviation <= 1e-6);
  CHECK(c.between_deviation <= 1e-5);
  CHECK(c.peak_speed <= 1.0);
  CHECK(c.velocity_ratio <= 1 + 1e-9);
  CHECK(c.acceleration_ratio <= 1 + 1e-9);
  // a slower cap makes a slower motion
  options.max_speed = 0.25;
  const CartesianResult slow = planner.move_by(kUrDown, kLong, limits, options);
  REQUIRE(slow.ok());
  CHECK(check_line(chain, slow, limits, options).peak_speed <= 0.25);
  CHECK(slow.trajectory.duration() > r.trajectory.duration());
}

TEST_CASE("UR5e pose interpolation: position linear, orientation slerp", "[cartesian]") {
  const Chain& chain = ur5e_chain();
  const UrIk ur(chain);
  const MotionLimits limits = limits_from_chain(chain);
  CartesianPlanner planner(chain, &ur);
  const CartesianOptions options = suction_options();
  const Eigen::Isometry3d X_BE0 = planner.tool_pose(kUrDown, options);
  Eigen::Isometry3d X_BE1 = X_BE0;
  X_BE1.translation() += Eigen::Vector3d(0.1, -0.1, 0.05);
  X_BE1.linear() = X_BE0.linear() * Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitZ()) *
                   Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX());
  const CartesianResult r = planner.line(kUrDown, X_BE1, limits, options);
  REQUIRE(r.ok());
  ChainData kin(chain);
  const Eigen::Quaterniond quat0(X_BE0.linear()), quat1(X_BE1.linear());
  double rotation_error = 0;
  for (int k = 0; k < r.q.cols(); ++k) {
    const Eigen::Isometry3d X = tip_pose(chain, r.q.col(k), kin) * options.X_TE;
    const double s = static_cast<double>(k) / (r.q.cols() - 1);
    rotation_error = std::max(
        rotation_error, Eigen::Quaterniond(X.linear()).angularDistance(quat0.slerp(s, quat1)));
  }
  CHECK(rotation_error <= 1e-5);
  const LineCheck c = check_line(chain, r, limits, options);
  CHECK(c.sample_deviation <= 1e-6);
  CHECK(c.between_deviation <= 1e-5);
  CHECK((tip_pose(chain, r.trajectory.end(), kin) * options.X_TE).isApprox(X_BE1, 1e-6));
}

TEST_CASE("SO-101 top-down approach: numeric IK, position + approach axis", "[cartesian]") {
  const Chain& chain = so101_chain();
  const MotionLimits limits = limits_from_chain(chain, 0.5);
  CartesianPlanner planner(chain);
  CartesianOptions options;
  options.ik.mode = IkMode::kPositionAxis;
  options.ik.axis_T = Eigen::Vector3d::UnitZ();
  options.max_speed = 0.3;
  // tool pointing straight down above the table in front of the arm
  Eigen::Isometry3d X_BT = Eigen::Isometry3d::Identity();
  X_BT.linear() = Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitY()).toRotationMatrix();
  X_BT.translation() = Eigen::Vector3d(0.2, 0.0, 0.07);
  IkData ik(chain);
  Eigen::VectorXd q_start;
  IkOptions io = options.ik;
  REQUIRE(solve_ik(chain, X_BT, Eigen::VectorXd::Zero(chain.dof()), io, ik, q_start).ok());
  const CartesianResult r = planner.move_by(q_start, {0, 0, -0.05}, limits, options);
  INFO(r.message);
  REQUIRE(r.ok());
  const LineCheck c = check_line(chain, r, limits, options);
  CHECK(c.sample_deviation <= 1e-6);
  CHECK(c.between_deviation <= 1e-5);
  CHECK(c.peak_speed <= 0.3);
  CHECK(c.velocity_ratio <= 1 + 1e-9);
  CHECK(c.acceleration_ratio <= 1 + 1e-9);
  CHECK(c.max_joint_step < 0.05);
  // the approach axis stays down at every sample
  ChainData kin(chain);
  for (int k = 0; k < r.q.cols(); ++k) {
    CHECK(tip_pose(chain, r.q.col(k), kin).linear().col(2).z() < -1 + 1e-9);
  }
}

TEST_CASE("failures say why: unreachable sample, branch flip through the wrist singularity",
          "[cartesian]") {
  const Chain& chain = ur5e_chain();
  const UrIk ur(chain);
  const MotionLimits limits = limits_from_chain(chain);
  CartesianPlanner planner(chain, &ur);
  CartesianOptions options = suction_options();
  SECTION("a line out of reach fails at the first sample beyond it") {
    // the elbow straightens ever faster toward the edge of reach: allow big steps to get there
    options.max_joint_step = 0.5;
    const CartesianResult r = planner.move_by(kUrDown, {1.5, 0, 0}, limits, options);
    CHECK(r.status == CartesianStatus::kUnreachable);
    CHECK(r.failed_sample > 1);
    CHECK(r.q.cols() == r.failed_sample);  // the samples before it
    CHECK_THAT(r.message, Catch::Contains("sample") && Catch::Contains("unreachable"));
  }
  SECTION("a line through the wrist singularity flips wrist 1 and 3") {
    // wrist 2 at +0.05 rad from the singularity, the goal the same pose with it at -0.05
    Eigen::VectorXd q0 = kUrDown, q1 = kUrDown;
    q0[4] = 0.05;
    q1[4] = -0.05;
    ChainData kin(chain);
    const Eigen::Isometry3d X_BE1 = tip_pose(chain, q1, kin) * options.X_TE;
    const CartesianResult r = planner.line(q0, X_BE1, limits, options);
    INFO(r.message);
    CHECK(r.status == CartesianStatus::kBranchFlip);
    CHECK(r.failed_joint >= 3);
    CHECK(r.joint_step > options.max_joint_step);
    CHECK_THAT(r.message, Catch::Contains("jumps") && Catch::Contains("wrist"));
  }
  SECTION("bad input") {
    CHECK(planner.move_by(Eigen::VectorXd::Zero(3), {0, 0, 0.1}, limits, options).status ==
          CartesianStatus::kInvalidInput);
  }
}

TEST_CASE("SO-101: a line out of reach fails with the sample that cannot be reached",
          "[cartesian]") {
  const Chain& chain = so101_chain();
  CartesianPlanner planner(chain);
  CartesianOptions options;
  options.ik.mode = IkMode::kPositionAxis;
  options.max_joint_step = 0.5;  // let it run to the edge of reach
  const Eigen::VectorXd q0 = vec({0.0, 0.2, 0.2, 1.15, 0.0});
  const CartesianResult r = planner.move_by(q0, {0.5, 0.0, 0.0}, limits_from_chain(chain), options);
  INFO(r.message);
  CHECK_FALSE(r.ok());
  CHECK((r.status == CartesianStatus::kUnreachable || r.status == CartesianStatus::kJointLimits));
  CHECK(r.failed_sample > 0);
  CHECK_THAT(r.message, Catch::Contains("sample " + std::to_string(r.failed_sample)));
  CHECK(r.trajectory.empty());
  // the same request gives the same answer, to the bit
  const CartesianResult again =
      planner.move_by(q0, {0.5, 0.0, 0.0}, limits_from_chain(chain), options);
  CHECK(again.failed_sample == r.failed_sample);
  CHECK(again.q == r.q);
}

}  // namespace
}  // namespace twinpick::control
