// Joint-space trajectories: a path q(s) in joint space (a natural cubic spline through knots,
// a straight line for a point-to-point move) timed by one rest-to-rest scaling s(t) shared by
// all joints, so they start and finish together. Two profiles keep every joint within its
// velocity and acceleration limits everywhere:
// - cycloidal: a trapezoid in velocity whose ramps are cycloidal (acceleration sin^2-shaped:
//   continuous, bounded jerk), sized from the path's global bounds on |q'(s)| and |q''(s)|;
// - time-optimal: the fastest s(t) under the limits at every point of the path (time-optimal
//   path parameterization by reachability analysis, Pham & Pham 2018), s'' piecewise constant
//   on a grid of s: bang-bang, so the joints' acceleration jumps (unbounded jerk).
//
// Units: rad (or m for prismatic joints), s; q, qd, qdd are n x 1 in the chain's joint order.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "control/chain.h"

namespace twinpick::control {

// How fastest_scaling times a path (see the top of this file).
enum class TimeProfile { kCycloidal, kTimeOptimal };
// "cycloidal" / "time_optimal"; from_string throws std::invalid_argument naming the known ones.
std::string to_string(TimeProfile profile);
TimeProfile time_profile_from_string(const std::string& name);

// Per-joint motion limits (n x 1 each, all > 0), and the profile every planner that takes
// them times its paths with.
struct MotionLimits {
  Eigen::VectorXd velocity;      // rad/s or m/s
  Eigen::VectorXd acceleration;  // rad/s^2 or m/s^2
  TimeProfile profile = TimeProfile::kCycloidal;
};

// The chain's URDF velocity limits times velocity_scale. A URDF has no acceleration limit:
// acceleration_i = URDF velocity_i / ramp_time * acceleration_scale (ramp_time in s; the UR5e's
// pi rad/s gives 2 pi rad/s^2 by default). Throws std::invalid_argument for a scale or ramp_time
// <= 0 or a joint without a positive, finite velocity limit (naming the URDF and the joint).
MotionLimits limits_from_chain(const Chain& chain, double velocity_scale = 1.0,
                               double acceleration_scale = 1.0, double ramp_time = 0.5);

// A rest-to-rest time scaling of s over [0, length]. Either a trapezoid (peak velocity <=
// max_velocity, peak acceleration <= max_acceleration, both reached only where they bind,
// cycloidal ramps) or a table (see tabulated).
class TimeScaling {
 public:
  TimeScaling() = default;
  // Throws std::invalid_argument for length < 0 or limits <= 0.
  TimeScaling(double length, double max_velocity, double max_acceleration);
  // s' given at grid points s[0] = 0 < s[1] < ... (the last is the length), s'' constant
  // between them; rest to rest: sd.front() = sd.back() = 0. Throws std::invalid_argument on
  // sizes that differ or are < 2, s not increasing from 0, sd not finite or < 0, or an interval
  // that s' never leaves 0 in.
  static TimeScaling tabulated(const std::vector<double>& s, const std::vector<double>& sd);
  double duration() const { return table_t_.empty() ? 2 * ramp_ + cruise_ : table_t_.back(); }
  double length() const { return length_; }
  double peak_velocity() const { return v_; }
  double peak_acceleration() const { return a_; }
  // s, s', s'' at t (clamped to [0, duration()]).
  void sample(double t, double& s, double& sd, double& sdd) const;
  // A table's grid: s, s' there and the time it is reached (all empty for a trapezoid).
  const std::vector<double>& table_s() const { return table_s_; }
  const std::vector<double>& table_sd() const { return table_sd_; }
  const std::vector<double>& table_t() const { return table_t_; }

 private:
  double length_ = 0.0, v_ = 0.0, a_ = 0.0, ramp_ = 0.0, cruise_ = 0.0;
  // the table: grid s, s' there, the time it is reached, s'' after it
  std::vector<double> table_s_, table_sd_, table_t_, table_sdd_;
};

// A path in joint space: q(s) for s in [0, length], a natural cubic spline through knots
// (C2: q'' is continuous and piecewise linear). Two knots give a straight line.
class JointPath {
 public:
  JointPath() = default;
  // knots: n x m (m >= 2 columns, one per knot), s: m increasing values starting at 0.
  // Throws std::invalid_argument on a size mismatch or non-increasing s.
  JointPath(Eigen::MatrixXd knots, Eigen::VectorXd s);
  // The straight line from q0 to q1, s in [0, 1].
  static JointPath line(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1);

  int dof() const { return static_cast<int>(knots_.rows()); }
  double length() const { return s_.size() ? s_[s_.size() - 1] : 0.0; }
  const Eigen::MatrixXd& knots() const { return knots_; }
  const Eigen::VectorXd& s() const { return s_; }
  // q(s), q'(s), q''(s) (n x 1 each; s clamped to [0, length]); no allocation.
  void evaluate(double s, Eigen::Ref<Eigen::VectorXd> q, Eigen::Ref<Eigen::VectorXd> dq,
                Eigen::Ref<Eigen::VectorXd> ddq) const;
  // Exact maxima over s of |q_i'(s)| and |q_i''(s)| (n x 1 each).
  const Eigen::VectorXd& max_first_derivative() const { return max_d1_; }
  const Eigen::VectorXd& max_second_derivative() const { return max_d2_; }

 private:
  Eigen::MatrixXd knots_;  // n x m
  Eigen::MatrixXd m2_;     // n x m, q'' at the knots
  Eigen::VectorXd s_;      // m
  Eigen::VectorXd max_d1_, max_d2_;
};

// A timed joint trajectory: segments played one after another, each a JointPath with its own
// TimeScaling, at rest at every segment boundary.
class JointTrajectory {
 public:
  struct Segment {
    JointPath path;
    TimeScaling scaling;
    double t_start = 0.0;  // s, from the trajectory's start
  };

  int dof() const { return segments_.empty() ? 0 : segments_.front().path.dof(); }
  bool empty() const { return segments_.empty(); }
  double duration() const;
  const std::vector<Segment>& segments() const { return segments_; }
  // Appends a segment after the last one. Throws std::invalid_argument if its dof differs or
  // its start is not where the trajectory ends (to 1e-9).
  void append(JointPath path, const TimeScaling& scaling);
  // Appends all of other's segments.
  void append(const JointTrajectory& other);
  // q, qd, qdd at t (clamped to [0, duration()]; n x 1 each, resized if needed). Throws
  // std::logic_error on an empty trajectory.
  void sample(double t, Eigen::VectorXd& q, Eigen::VectorXd& qd, Eigen::VectorXd& qdd) const;
  Eigen::VectorXd start() const;  // q at t = 0
  Eigen::VectorXd end() const;    // q at duration()

 private:
  std::vector<Segment> segments_;
};

// The fastest scaling of `path` in limits.profile such that every joint stays within
// `limits` everywhere; path_velocity / path_acceleration cap sd and |sdd| further (path units
// per second). Throws std::invalid_argument on a size mismatch.
// - cycloidal: over a scan of peak path speeds, by the exact spline bounds
//   |qd_i| <= max|q_i'| sd and |qdd_i| <= max|q_i''| sd^2 + max|q_i'| |sdd|;
// - time-optimal: time_optimal_scaling.
TimeScaling fastest_scaling(const JointPath& path, const MotionLimits& limits,
                            double path_velocity = 1e300, double path_acceleration = 1e300);

// The time-optimal scaling of `path` (TOPP-RA: Pham & Pham, "A new approach to time-optimal
// path parameterization based on reachability analysis", IEEE T-RO 2018). On a grid of s
// (at least 8 intervals per spline interval, 256 in all, at most 4096), x = sd^2 and u = sdd
// with x' = 2u; the limits |q_i' sd| <= v_i and |q_i' u + q_i'' x| <= a_i hold at both ends of
// every interval (collocation), on the limits shrunk by 0.5 % for the spline between grid
// points. A backward pass finds the largest x from which the path can still stop at its end,
// a forward pass takes the largest u that stays inside it.
TimeScaling time_optimal_scaling(const JointPath& path, const MotionLimits& limits,
                                 double path_velocity = 1e300, double path_acceleration = 1e300);

// Point-to-point: a straight line in joint space, all joints finishing together.
JointTrajectory plan_joint_move(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1,
                                const MotionLimits& limits);
// Through waypoints (>= 2), stopping at each: one straight segment per pair.
JointTrajectory plan_joint_waypoints(const std::vector<Eigen::VectorXd>& waypoints,
                                     const MotionLimits& limits);

}  // namespace twinpick::control
