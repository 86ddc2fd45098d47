#include "control/cartesian_path.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace twinpick::control {

std::string to_string(CartesianStatus status) {
  switch (status) {
    case CartesianStatus::kOk:
      return "ok";
    case CartesianStatus::kUnreachable:
      return "unreachable";
    case CartesianStatus::kJointLimits:
      return "joint limits";
    case CartesianStatus::kBranchFlip:
      return "branch flip";
    case CartesianStatus::kInvalidInput:
      return "invalid input";
  }
  return "unknown";
}

CartesianPlanner::CartesianPlanner(const Chain& chain, const UrIk* ur_ik)
    : chain_(chain), ur_ik_(ur_ik), ik_(chain) {}

Eigen::Isometry3d CartesianPlanner::tool_pose(const Eigen::VectorXd& q,
                                              const CartesianOptions& options) {
  return tip_pose(chain_, q, ik_.kin) * options.X_TE;
}

CartesianResult CartesianPlanner::move_by(const Eigen::VectorXd& q_start,
                                          const Eigen::Vector3d& displacement_B,
                                          const MotionLimits& limits,
                                          const CartesianOptions& options) {
  if (q_start.size() != chain_.dof()) {
    CartesianResult r;
    r.message = "q_start has " + std::to_string(q_start.size()) + " joints, the chain " +
                std::to_string(chain_.dof());
    return r;
  }
  Eigen::Isometry3d X_BE_goal = tool_pose(q_start, options);
  X_BE_goal.translation() += displacement_B;
  return line(q_start, X_BE_goal, limits, options);
}

CartesianResult CartesianPlanner::line(const Eigen::VectorXd& q_start,
                                       const Eigen::Isometry3d& X_BE_goal,
                                       const MotionLimits& limits,
                                       const CartesianOptions& options) {
  CartesianResult r;
  const int n = chain_.dof();
  if (q_start.size() != n || limits.velocity.size() != n || limits.acceleration.size() != n) {
    r.message = "q_start or limits do not match the chain's " + std::to_string(n) + " joints";
    return r;
  }
  if (!(options.step > 0) || !(options.step_angle > 0) || !(options.max_joint_step > 0) ||
      !(options.max_speed > 0) || !(options.max_acceleration > 0) ||
      !(options.max_angular_speed > 0) || !(options.max_angular_acceleration > 0)) {
    r.message = "steps, speeds and accelerations in CartesianOptions must be > 0";
    return r;
  }
  const bool closed_form = ur_ik_ != nullptr && options.ik.mode == IkMode::kFullPose;
  const Eigen::Isometry3d X_BE0 = tool_pose(q_start, options);
  const Eigen::Isometry3d X_ET = options.X_TE.inverse();
  const Eigen::Vector3d p0 = X_BE0.translation(), p1 = X_BE_goal.translation();
  // the orientation to reach: full pose as given; position + axis: the smallest rotation that
  // turns the start's axis onto the goal's; position only: kept
  const Eigen::Quaterniond quat0(X_BE0.linear());
  Eigen::Quaterniond quat1 = quat0;
  if (options.ik.mode == IkMode::kFullPose) {
    quat1 = Eigen::Quaterniond(X_BE_goal.linear());
  } else if (options.ik.mode == IkMode::kPositionAxis) {
    const Eigen::Vector3d a0 = X_BE0.linear() * options.ik.axis_T;
    const Eigen::Vector3d a1 = X_BE_goal.linear() * options.ik.axis_T;
    quat1 = Eigen::Quaterniond::FromTwoVectors(a0, a1) * quat0;
  }
  if (quat0.dot(quat1) < 0) quat1.coeffs() *= -1;
  r.length = (p1 - p0).norm();
  r.angle = quat0.angularDistance(quat1);
  const int intervals =
      std::max(1, static_cast<int>(std::max(std::ceil(r.length / options.step - 1e-9),
                                            std::ceil(r.angle / options.step_angle - 1e-9))));
  r.q.resize(n, intervals + 1);
  r.X_BE.resize(intervals + 1);
  r.q.col(0) = q_start;
  r.X_BE[0] = X_BE0;
  Eigen::VectorXd q(n);
  for (int k = 1; k <= intervals; ++k) {
    const double s = static_cast<double>(k) / intervals;
    Eigen::Isometry3d X_BE = Eigen::Isometry3d::Identity();
    X_BE.linear() = quat0.slerp(s, quat1).toRotationMatrix();
    X_BE.translation() = p0 + s * (p1 - p0);
    r.X_BE[k] = X_BE;
    const Eigen::Isometry3d X_BT = X_BE * X_ET;
    const Eigen::VectorXd seed = r.q.col(k - 1);
    IkResult ik;
    if (closed_form) {
      ik = ur_ik_->solve(X_BT, seed, q);
    } else {
      ik = solve_ik(chain_, X_BT, seed, options.ik, ik_, q);
    }
    if (!ik.ok()) {
      r.status = ik.status == IkStatus::kJointLimits ? CartesianStatus::kJointLimits
                                                     : CartesianStatus::kUnreachable;
      r.failed_sample = k;
      std::ostringstream msg;
      msg << "sample " << k << " of " << intervals << " (s = " << s
          << ", p_BE = " << X_BE.translation().transpose() << "): IK " << to_string(ik.status)
          << " (residual " << ik.position_error << " m, " << ik.rotation_error << " rad)";
      r.message = msg.str();
      r.q.conservativeResize(n, k);
      r.X_BE.resize(k);
      return r;
    }
    int joint = 0;
    const double jump = (q - seed).cwiseAbs().maxCoeff(&joint);
    if (jump > options.max_joint_step) {
      r.status = CartesianStatus::kBranchFlip;
      r.failed_sample = k;
      r.failed_joint = joint;
      r.joint_step = jump;
      std::ostringstream msg;
      msg << "sample " << k << " of " << intervals << " (s = " << s << "): joint '"
          << chain_.joint_names()[joint] << "' jumps " << jump << " (more than "
          << options.max_joint_step << "): a branch flip or singularity on the line";
      r.message = msg.str();
      r.q.col(k) = q;
      r.q.conservativeResize(n, k + 1);
      r.X_BE.resize(k + 1);
      return r;
    }
    r.q.col(k) = q;
  }
  // time it: the tool's caps in path units (s in [0, 1]), with 0.5 % margin for the spline's
  // deviation from the exact line between samples, and the joints' limits
  double path_velocity = 1e300, path_acceleration = 1e300;
  if (r.length > 0) {
    path_velocity = std::min(path_velocity, 0.995 * options.max_speed / r.length);
    path_acceleration = std::min(path_acceleration, 0.995 * options.max_acceleration / r.length);
  }
  if (r.angle > 0) {
    path_velocity = std::min(path_velocity, 0.995 * options.max_angular_speed / r.angle);
    path_acceleration =
        std::min(path_acceleration, 0.995 * options.max_angular_acceleration / r.angle);
  }
  Eigen::VectorXd s(intervals + 1);
  for (int k = 0; k <= intervals; ++k) s[k] = static_cast<double>(k) / intervals;
  JointPath path(r.q, s);
  const TimeScaling scaling = fastest_scaling(path, limits, path_velocity, path_acceleration);
  r.trajectory.append(std::move(path), scaling);
  r.status = CartesianStatus::kOk;
  return r;
}

}  // namespace twinpick::control
