// A serial kinematic chain from a robot's root link to a tip link, read from a RobotDescription:
// the const model that forward kinematics, Jacobians and IK run over. Per-thread scratch and
// results live in ChainData (model and data apart, as Pinocchio's Model/Data).
//
// Frames: B is the root link (the robot base), L_i the child link of movable joint i (its frame
// is the joint frame turned by q_i), T the tip link. Poses X_BT, points p_BQ, SI units.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "control/robot_description.h"

namespace twinpick::control {

// One movable joint of a chain, with the fixed joints before it folded into X_PJ.
struct ChainJoint {
  std::string name;
  JointType type = JointType::kRevolute;  // kRevolute, kContinuous or kPrismatic
  std::string child_link;
  Eigen::Isometry3d X_PJ = Eigen::Isometry3d::Identity();  // joint frame in the previous
                                                           // movable joint's child link (or B)
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();         // in the joint frame, unit length
  JointLimits limits;
  bool revolute() const { return type != JointType::kPrismatic; }
};

class Chain {
 public:
  // The movable joints from robot.root_link to `tip`, root first. Throws UrdfError (naming the
  // URDF file, the tip and what is wrong) for an unknown tip, a tip not below the root, or a
  // chain without a movable joint.
  explicit Chain(const RobotDescription& robot, const std::string& tip = "tool0");

  int dof() const { return static_cast<int>(joints_.size()); }
  const std::vector<ChainJoint>& joints() const { return joints_; }
  const std::vector<std::string>& joint_names() const { return joint_names_; }
  const std::string& root_link() const { return root_link_; }
  const std::string& tip_link() const { return tip_link_; }
  const std::string& source() const { return source_; }  // the URDF file path
  // Fixed offset of the tip in the last movable joint's child link (identity if that is the tip).
  const Eigen::Isometry3d& X_LT() const { return X_LT_; }

  // Limits, one entry per joint (n x 1): position (rad or m; continuous joints +-inf),
  // velocity (rad/s or m/s), effort (N*m or N).
  const Eigen::VectorXd& lower() const { return lower_; }
  const Eigen::VectorXd& upper() const { return upper_; }
  const Eigen::VectorXd& velocity_limits() const { return velocity_; }
  const Eigen::VectorXd& effort_limits() const { return effort_; }
  // True if every q_i is within [lower_i - tolerance, upper_i + tolerance].
  bool within_limits(const Eigen::Ref<const Eigen::VectorXd>& q, double tolerance = 0.0) const;
  // q clamped into the position limits.
  void clamp(Eigen::Ref<Eigen::VectorXd> q) const;
  // Upper bound on the distance from the first joint's origin to the tip over all q (m).
  double reach() const { return reach_; }

  // Internal fast representation, used by the kinematics functions.
  struct Step {
    Eigen::Matrix3d R_PJ;
    Eigen::Vector3d p_PJ;
    Eigen::Vector3d axis;
    int axis_index;  // 0/1/2 when axis is +-x/+-y/+-z, -1 otherwise
    double axis_sign;
    bool prismatic;
  };
  const std::vector<Step>& steps() const { return steps_; }
  const Eigen::Matrix3d& R_LT() const { return R_LT_; }
  const Eigen::Vector3d& p_LT() const { return p_LT_; }

 private:
  std::string source_, root_link_, tip_link_;
  std::vector<ChainJoint> joints_;
  std::vector<std::string> joint_names_;
  std::vector<Step> steps_;
  Eigen::Isometry3d X_LT_ = Eigen::Isometry3d::Identity();
  Eigen::Matrix3d R_LT_;
  Eigen::Vector3d p_LT_;
  Eigen::VectorXd lower_, upper_, velocity_, effort_;
  double reach_ = 0.0;
};

// Scratch and results of the kinematics functions for one chain; one per thread. Sized at
// construction, so the functions below never allocate.
struct ChainData {
  explicit ChainData(const Chain& chain);

  std::vector<Eigen::Matrix3d> R_BL;  // orientation of each joint's child link in B (n)
  std::vector<Eigen::Vector3d> p_BL;  // origin of each joint's child link (= joint origin) (n)
  std::vector<Eigen::Vector3d> z_B;   // each joint axis in B (n)
  Eigen::Isometry3d X_BT = Eigen::Isometry3d::Identity();  // tip pose
  Eigen::Matrix<double, 6, Eigen::Dynamic> J;              // geometric Jacobian of the tip (6 x n):
                                               // rows 0-2 linear (m/s), 3-5 angular (rad/s), in B
};

// Forward kinematics at q (n x 1): fills R_BL, p_BL, z_B and X_BT of `data`.
void forward_kinematics(const Chain& chain, const Eigen::Ref<const Eigen::VectorXd>& q,
                        ChainData& data);
// X_BT at q (runs forward_kinematics).
const Eigen::Isometry3d& tip_pose(const Chain& chain, const Eigen::Ref<const Eigen::VectorXd>& q,
                                  ChainData& data);
// Pose of joint i's child link in B at the q of the last forward_kinematics call.
Eigen::Isometry3d link_pose(const ChainData& data, int i);
// The geometric Jacobian of the tip origin at q into data.J (runs forward_kinematics):
// v_BT = J.topRows<3>() * qd, w_BT = J.bottomRows<3>() * qd, both in B.
const Eigen::Matrix<double, 6, Eigen::Dynamic>& jacobian(const Chain& chain,
                                                         const Eigen::Ref<const Eigen::VectorXd>& q,
                                                         ChainData& data);
// data.J from the kinematics already in data (after forward_kinematics at the same q).
void jacobian_from_kinematics(const Chain& chain, ChainData& data);
// Yoshikawa's manipulability sqrt(det(J J^T)) at q (for n < 6 the 6x6 determinant is 0, so
// this uses sqrt(det(J^T J)) there, the product of J's singular values either way).
double manipulability(const Chain& chain, const Eigen::Ref<const Eigen::VectorXd>& q,
                      ChainData& data);

// The push (N) along the unit axis z_T (in the tip frame T) at the point X_TE of the tip that a
// change of joint effort d_tau (n x 1, N*m or N) stands for: the least-squares fit of
// d_tau = J_E^T z_B f, i.e. f = (J_E^T z_B) . d_tau / |J_E^T z_B|^2, with J_E the point's
// translational Jacobian. A full 3-D fit (J_E J_E^T)^-1 J_E d_tau amplifies by up to
// 1/sigma_min what no push explains (gravity's share changing as the arm moves): a guarded move
// with the arm folded near its base then reads a push that is not there. 0 where no joint
// feels a push along that axis.
double axial_push(const Chain& chain, const Eigen::Ref<const Eigen::VectorXd>& q,
                  const Eigen::Isometry3d& X_TE, const Eigen::Vector3d& z_T,
                  const Eigen::Ref<const Eigen::VectorXd>& d_tau, ChainData& data);

}  // namespace twinpick::control
