// Closed-form IK for UR-class arms (UR3/5/10/16 and their e-Series): six revolute joints with
// standard DH twists (pi/2, 0, 0, pi/2, -pi/2, 0), a1 = a4 = a5 = a6 = 0 and d2 = d3 = 0.
// The DH lengths are read from the chain's geometry at q = 0 and the whole map is verified
// against the chain's FK, so the URDF stays the one source of truth.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>

#include "control/chain.h"
#include "control/ik.h"

namespace twinpick::control {

// Standard DH lengths of a UR-class arm (m); UR's sign convention (a2, a3 < 0).
struct UrDh {
  double d1 = 0, a2 = 0, a3 = 0, d4 = 0, d5 = 0, d6 = 0;
};

using Vector6d = Eigen::Matrix<double, 6, 1>;

// Up to 8 solutions, nearest to the seed first.
struct UrIkSolutions {
  std::array<Vector6d, 8> q;  // chain joint order (rad)
  int count = 0;
};

class UrIk {
 public:
  // Identifies the arm's DH frames in the chain: DH frame 0 in B (X_B0), the tip in DH frame 6
  // (X_6T), the DH lengths and each joint's sign (q_i = sign_i * theta_i). Throws UrdfError
  // naming the URDF and the joint if the chain is not UR-class or its FK does not match the DH
  // map to 1e-9 at random configurations.
  explicit UrIk(const Chain& chain);

  const UrDh& dh() const { return dh_; }
  const Eigen::Isometry3d& X_B0() const { return X_B0_; }
  const Eigen::Isometry3d& X_6T() const { return X_6T_; }

  // Every solution for the tip pose X_BT (up to 8), each joint moved by multiples of 2 pi to
  // the value nearest q_seed within the joint limits; solutions with a joint that cannot be
  // brought within the limits are dropped unless `within_limits` is false (then each joint is
  // only wrapped nearest the seed). Sorted by distance to q_seed. At a wrist singularity
  // (sin theta5 = 0) theta6 is taken from the seed; on the shoulder axis theta1 too.
  // Returns the number of real solutions before the limit filter (0: unreachable).
  int solve_all(const Eigen::Isometry3d& X_BT, const Eigen::Ref<const Vector6d>& q_seed,
                UrIkSolutions& out, bool within_limits = true) const;

  // The solution nearest q_seed into q (6 x 1, resized if needed). kUnreachable if no real
  // solution exists, kJointLimits if none is within the limits; residuals as in IkResult
  // (computed from the DH map, not the chain). iterations = number of solutions found.
  IkResult solve(const Eigen::Isometry3d& X_BT, const Eigen::Ref<const Vector6d>& q_seed,
                 Eigen::VectorXd& q) const;

  // Tip pose from the DH map (the same as the chain's FK to 1e-9, checked at construction).
  Eigen::Isometry3d fk(const Eigen::Ref<const Vector6d>& q) const;

 private:
  UrDh dh_;
  Eigen::Isometry3d X_B0_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d X_6T_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d X_0B_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d X_T6_ = Eigen::Isometry3d::Identity();
  Vector6d sign_ = Vector6d::Ones();
  Vector6d lower_, upper_;
};

}  // namespace twinpick::control
