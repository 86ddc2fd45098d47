// Inverse kinematics over a control::Chain: the result type shared by every solver and the
// numeric solver for any chain (damped least squares with Levenberg-Marquardt step control,
// joint limits by clamping, seeded random restarts). The closed form for UR-class arms is in
// control/ur_ik.h.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <random>
#include <string>

#include "control/chain.h"

namespace twinpick::control {

enum class IkStatus {
  kOk,               // q reaches the target within the tolerances and the joint limits
  kUnreachable,      // no q reaches the target, even ignoring joint limits (numeric IK:
                     // beyond the chain's reach, or no solve got within 1 mm / 0.01 rad)
  kJointLimits,      // the target is reachable only outside the joint limits (numeric IK:
                     // a solution was found outside them, none within)
  kSingular,         // the solver stalled at a singular configuration near the target
  kIterationBudget,  // no solution found within the iteration budget (it may exist)
};
std::string to_string(IkStatus status);

struct IkResult {
  IkStatus status = IkStatus::kIterationBudget;
  double position_error = 0.0;  // m, |p_target - p(q)| of the returned q
  double rotation_error = 0.0;  // rad: full pose: angle of R_target^T R(q); position + axis:
                                // angle between the tool axes; position only: 0
  int iterations = 0;           // solver iterations (numeric), or solutions tried (analytic)
  int restarts = 0;             // random restarts used (numeric)
  bool ok() const { return status == IkStatus::kOk; }
};

// What of the target pose the solver matches.
enum class IkMode {
  kFullPose,      // position and orientation (6 constraints)
  kPositionAxis,  // position and one tool axis (5 constraints; rotation about the axis free):
                  // a top-down grasp with the yaw left to the arm
  kPosition,      // position only (3 constraints)
};

struct IkOptions {
  IkMode mode = IkMode::kFullPose;
  Eigen::Vector3d axis_T = Eigen::Vector3d::UnitZ();  // kPositionAxis: the tool axis (in T)
                                                      // that must point along the target's
  double position_tolerance = 1e-6;                   // m
  double rotation_tolerance = 1e-5;                   // rad
  int max_iterations = 1000;                          // total over all restarts
  int iterations_per_start = 20;                      // before a random restart
  double initial_damping = 0.1;  // Levenberg-Marquardt lambda (on J J^T, in m^2 / rad^2)
  std::uint64_t seed = 1;        // restarts draw from a std::mt19937_64 seeded, every call,
                                 // from this and the target: same inputs, same q
  // On failure, find out why (a second solve without joint limits): kJointLimits vs
  // kUnreachable / kSingular / kIterationBudget. Off: every failure is kIterationBudget
  // unless the target is beyond the chain's reach (kUnreachable).
  bool diagnose_failure = true;
};

// Scratch of the numeric solver for one chain; one per thread. Sized at construction, so
// solve_ik never allocates.
struct IkData {
  explicit IkData(const Chain& chain);
  ChainData kin;
  Eigen::VectorXd q, q_trial, q_best, dq;  // n x 1
  std::mt19937_64 rng;
};

// Numeric IK: q (n x 1, resized if needed) such that the chain's tip reaches X_BT_target (the
// target pose of T in B; in kPositionAxis only its position and options.axis_T column are
// used, in kPosition only its position), starting from q_seed (n x 1, clamped into the limits).
// On failure q holds the best configuration found (within the limits) and the result says why.
IkResult solve_ik(const Chain& chain, const Eigen::Isometry3d& X_BT_target,
                  const Eigen::Ref<const Eigen::VectorXd>& q_seed, const IkOptions& options,
                  IkData& data, Eigen::VectorXd& q);

// Residuals of q against a target as IkResult reports them (status left kOk); runs FK in kin.
IkResult ik_residuals(const Chain& chain, const Eigen::Isometry3d& X_BT_target,
                      const Eigen::Ref<const Eigen::VectorXd>& q, IkMode mode,
                      const Eigen::Vector3d& axis_T, ChainData& kin);

}  // namespace twinpick::control
