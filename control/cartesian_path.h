// Cartesian straight-line motion: the tool point E moves along a line from its pose at q_start
// to a goal pose (position linear, orientation slerp), solved by IK at dense steps, each seeded
// from the previous solution, checked for continuity (a joint that jumps more than
// max_joint_step between neighbouring samples is a branch flip), then timed so that the tool's
// linear and angular speed and acceleration caps and every joint's velocity and acceleration
// limits hold everywhere (control/trajectory.h).
//
// Frames: B is the chain's root (the robot base), T its tip link, E the tool point (X_TE fixed,
// e.g. the suction cup's face). Poses X_BE, SI units.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "control/chain.h"
#include "control/ik.h"
#include "control/trajectory.h"
#include "control/ur_ik.h"

namespace twinpick::control {

struct CartesianOptions {
  double max_speed = 1.0;                 // m/s of E along the line
  double max_acceleration = 4.0;          // m/s^2 of E along the line
  double max_angular_speed = 2.0;         // rad/s of E's rotation
  double max_angular_acceleration = 8.0;  // rad/s^2
  double step = 0.005;                    // m between IK samples (at most)
  double step_angle = 0.02;               // rad between IK samples (at most)
  double max_joint_step = 0.1;            // rad (or m) per sample; more is a branch flip
  Eigen::Isometry3d X_TE = Eigen::Isometry3d::Identity();  // the tool point in the tip frame
  // IK: full pose (UR-class arms) or position + approach axis (5-DOF arms: rotation about
  // ik.axis_T is left free, so only E's position and that axis follow the line).
  IkOptions ik;
};

enum class CartesianStatus {
  kOk,
  kUnreachable,   // a sample has no IK solution (reach, or numeric IK did not converge)
  kJointLimits,   // a sample is reachable only outside the joint limits
  kBranchFlip,    // a joint moved more than max_joint_step between two samples
  kInvalidInput,  // bad options or sizes
};
std::string to_string(CartesianStatus status);

struct CartesianResult {
  CartesianStatus status = CartesianStatus::kInvalidInput;
  std::string message;                  // what failed, at which sample (and joint), in words
  int failed_sample = -1;               // index of the sample that failed (-1: none)
  int failed_joint = -1;                // the joint that jumped (kBranchFlip), else -1
  double joint_step = 0.0;              // the jump (rad or m) at the failure (kBranchFlip)
  std::vector<Eigen::Isometry3d> X_BE;  // the sampled poses along the line (samples)
  Eigen::MatrixXd q;                    // n x samples: the IK solutions
  JointTrajectory trajectory;           // the timed motion (kOk only)
  double length = 0.0;                  // m, the line's length
  double angle = 0.0;                   // rad, the rotation from start to goal
  bool ok() const { return status == CartesianStatus::kOk; }
};

// Plans straight-line segments for one chain. Holds IK scratch: one per thread.
class CartesianPlanner {
 public:
  // ur_ik (optional, must outlive the planner): closed-form IK nearest to the seed for full-pose
  // lines; without it the numeric solver runs (from the previous sample, no restarts needed).
  explicit CartesianPlanner(const Chain& chain, const UrIk* ur_ik = nullptr);

  // From E's pose at q_start to X_BE_goal.
  CartesianResult line(const Eigen::VectorXd& q_start, const Eigen::Isometry3d& X_BE_goal,
                       const MotionLimits& limits, const CartesianOptions& options);
  // Approach / retreat: E translated by p_displacement_B (in B) with its orientation kept.
  CartesianResult move_by(const Eigen::VectorXd& q_start, const Eigen::Vector3d& displacement_B,
                          const MotionLimits& limits, const CartesianOptions& options);
  // E's pose at q (runs FK).
  Eigen::Isometry3d tool_pose(const Eigen::VectorXd& q, const CartesianOptions& options);

 private:
  const Chain& chain_;
  const UrIk* ur_ik_;
  IkData ik_;
};

}  // namespace twinpick::control
