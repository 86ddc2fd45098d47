#include "control/ik.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

namespace twinpick::control {

namespace {

constexpr double kPi = 3.14159265358979323846;

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// rotation vector (axis * angle, |.| <= pi) of R, robust near 0 and pi
Eigen::Vector3d rotation_vector(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.axis() * aa.angle();
}

// some unit vector perpendicular to a (unit)
Eigen::Vector3d perpendicular(const Eigen::Vector3d& a) {
  const Eigen::Vector3d other =
      std::abs(a.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  return a.cross(other).normalized();
}

// The task error at the kinematics in `kin` (FK done): e (6 x 1, linear then angular, in B;
// the angular part is the rotation vector that would close the error) and the two residuals.
struct TaskError {
  Vector6d e;
  double position_error;
  double rotation_error;
};

TaskError task_error(const Eigen::Isometry3d& X_BT_target, IkMode mode,
                     const Eigen::Vector3d& axis_T, const ChainData& kin) {
  TaskError t;
  t.e.head<3>() = X_BT_target.translation() - kin.X_BT.translation();
  t.position_error = t.e.head<3>().norm();
  switch (mode) {
    case IkMode::kFullPose: {
      t.e.tail<3>() = rotation_vector(X_BT_target.linear() * kin.X_BT.linear().transpose());
      t.rotation_error = t.e.tail<3>().norm();
      break;
    }
    case IkMode::kPositionAxis: {
      const Eigen::Vector3d a = kin.X_BT.linear() * axis_T;
      const Eigen::Vector3d a_target = X_BT_target.linear() * axis_T;
      const Eigen::Vector3d w = a.cross(a_target);
      const double s = w.norm(), c = a.dot(a_target);
      t.rotation_error = std::atan2(s, c);
      if (s > 1e-12) {
        t.e.tail<3>() = w * (t.rotation_error / s);
      } else if (c < 0) {
        t.e.tail<3>() = perpendicular(a) * kPi;
      } else {
        t.e.tail<3>().setZero();
      }
      break;
    }
    case IkMode::kPosition:
      t.e.tail<3>().setZero();
      t.rotation_error = 0.0;
      break;
  }
  return t;
}

// the mode's rows of the Jacobian into J (6 x n): unconstrained directions zeroed
void task_jacobian(IkMode mode, const Eigen::Vector3d& axis_T, ChainData& kin) {
  if (mode == IkMode::kPosition) {
    kin.J.bottomRows<3>().setZero();
  } else if (mode == IkMode::kPositionAxis) {
    // rotation about the tool axis moves nothing the task measures
    const Eigen::Vector3d a = kin.X_BT.linear() * axis_T;
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - a * a.transpose();
    for (int i = 0; i < kin.J.cols(); ++i) kin.J.col(i).tail<3>() = P * kin.J.col(i).tail<3>();
  }
}

bool converged(const TaskError& t, const IkOptions& o) {
  return t.position_error <= o.position_tolerance && t.rotation_error <= o.rotation_tolerance;
}

double cost(const TaskError& t) { return t.e.squaredNorm(); }

void random_configuration(const Chain& chain, std::mt19937_64& rng, Eigen::VectorXd& q) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int i = 0; i < chain.dof(); ++i) {
    double lo = chain.lower()[i], hi = chain.upper()[i];
    if (!std::isfinite(lo)) lo = -kPi;
    if (!std::isfinite(hi)) hi = kPi;
    q[i] = lo + (hi - lo) * unit(rng);
  }
}

// q into the position limits: a revolute joint whose range spans a full turn is wrapped by
// multiples of 2 pi (the same pose), every other joint clamped
void into_limits(const Chain& chain, Eigen::VectorXd& q) {
  for (int i = 0; i < chain.dof(); ++i) {
    const double lo = chain.lower()[i], hi = chain.upper()[i];
    if (q[i] >= lo && q[i] <= hi) continue;
    if (!chain.steps()[i].prismatic && hi - lo >= 2 * kPi) {
      q[i] +=
          2 * kPi *
          (q[i] < lo ? std::ceil((lo - q[i]) / (2 * kPi)) : -std::ceil((q[i] - hi) / (2 * kPi)));
    }
    q[i] = std::min(std::max(q[i], lo), hi);
  }
}

// q moved by multiples of 2 pi on its revolute joints into the limits, if that is possible
bool wrap_into_limits(const Chain& chain, Eigen::VectorXd& q) {
  for (int i = 0; i < chain.dof(); ++i) {
    const double lo = chain.lower()[i], hi = chain.upper()[i];
    if (q[i] >= lo && q[i] <= hi) continue;
    if (chain.steps()[i].prismatic) return false;
    double v = q[i] + 2 * kPi * std::ceil((lo - q[i]) / (2 * kPi));  // smallest value >= lo
    if (v > hi) return false;
    q[i] = v;
  }
  return true;
}

// a seed for the restarts from the caller's seed and the target, so that different targets
// restart from different configurations and the same call always gives the same answer
std::uint64_t mix_seed(std::uint64_t seed, const Eigen::Isometry3d& X) {
  std::uint64_t h = seed ^ 0x9e3779b97f4a7c15ull;
  const double* m = X.matrix().data();
  for (int i = 0; i < 16; ++i) {
    std::uint64_t bits = 0;
    std::memcpy(&bits, m + i, sizeof(bits));
    h ^= bits + 0x9e3779b97f4a7c15ull + (h << 6) + (h >> 2);
  }
  return h;
}

struct SolveOutcome {
  bool converged = false;
  double best_cost = 0.0;
  TaskError best;
  int iterations = 0;
  int restarts = 0;
};

// one Gauss-Newton step from a converged data.q (kinematics in data.kin), kept if it lowers
// the error: residuals end near 1e-12 instead of just under the tolerances
void polish(const Chain& chain, const Eigen::Isometry3d& X_BT_target, const IkOptions& o,
            bool limits, IkData& data, const TaskError& t, SolveOutcome& out) {
  out.converged = true;
  out.best = t;
  data.q_best = data.q;
  jacobian_from_kinematics(chain, data.kin);
  task_jacobian(o.mode, o.axis_T, data.kin);
  const auto& J = data.kin.J;
  Matrix6d A = J * J.transpose();
  A.diagonal().array() += 1e-12;
  const Vector6d y = A.ldlt().solve(t.e);
  data.dq.noalias() = J.transpose() * y;
  data.q_trial = data.q + data.dq;
  if (limits) into_limits(chain, data.q_trial);
  forward_kinematics(chain, data.q_trial, data.kin);
  const TaskError t_trial = task_error(X_BT_target, o.mode, o.axis_T, data.kin);
  if (cost(t_trial) < cost(t) && converged(t_trial, o)) {
    out.best = t_trial;
    data.q_best = data.q_trial;
  }
}

// Levenberg-Marquardt from data.q with random restarts; the best q ends in data.q_best
SolveOutcome levenberg_marquardt(const Chain& chain, const Eigen::Isometry3d& X_BT_target,
                                 const IkOptions& o, bool limits, int budget, IkData& data) {
  SolveOutcome out;
  out.best_cost = std::numeric_limits<double>::infinity();
  while (out.iterations < budget) {
    forward_kinematics(chain, data.q, data.kin);
    TaskError t = task_error(X_BT_target, o.mode, o.axis_T, data.kin);
    double c = cost(t);
    double lambda = o.initial_damping;
    for (int it = 0; it < o.iterations_per_start && out.iterations < budget; ++it) {
      if (c < out.best_cost) {
        out.best_cost = c;
        out.best = t;
        data.q_best = data.q;
      }
      if (converged(t, o)) {
        polish(chain, X_BT_target, o, limits, data, t, out);
        return out;
      }
      ++out.iterations;
      jacobian_from_kinematics(chain, data.kin);
      task_jacobian(o.mode, o.axis_T, data.kin);
      const auto& J = data.kin.J;
      const Matrix6d JJt = J * J.transpose();
      bool accepted = false;
      // raise lambda until a step lowers the cost (a few tries), as Levenberg-Marquardt does
      for (int tries = 0; tries < 4 && !accepted; ++tries) {
        Matrix6d A = JJt;
        A.diagonal().array() += lambda;
        const Vector6d y = A.ldlt().solve(t.e);
        data.dq.noalias() = J.transpose() * y;
        data.q_trial = data.q + data.dq;
        if (limits) into_limits(chain, data.q_trial);
        forward_kinematics(chain, data.q_trial, data.kin);
        const TaskError t_trial = task_error(X_BT_target, o.mode, o.axis_T, data.kin);
        const double c_trial = cost(t_trial);
        if (c_trial < c) {
          accepted = true;
          data.q.swap(data.q_trial);
          t = t_trial;
          c = c_trial;
          lambda = std::max(lambda * 0.1, 1e-12);
        } else {
          lambda *= 10.0;
        }
      }
      if (!accepted) {
        // stalled: restore the kinematics of q and restart
        forward_kinematics(chain, data.q, data.kin);
        break;
      }
    }
    if (c < out.best_cost) {
      out.best_cost = c;
      out.best = t;
      data.q_best = data.q;
    }
    if (converged(t, o)) {
      polish(chain, X_BT_target, o, limits, data, t, out);
      return out;
    }
    if (out.iterations >= budget) break;
    ++out.restarts;
    random_configuration(chain, data.rng, data.q);
  }
  return out;
}

// k-th largest singular value of the task Jacobian at q (k = the task's rank if full)
double task_singular_value(const Chain& chain, const Eigen::VectorXd& q, const IkOptions& o,
                           ChainData& kin) {
  jacobian(chain, q, kin);
  task_jacobian(o.mode, o.axis_T, kin);
  const Matrix6d JJt = kin.J * kin.J.transpose();
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(JJt, Eigen::EigenvaluesOnly);
  const int constraints = o.mode == IkMode::kFullPose ? 6 : o.mode == IkMode::kPositionAxis ? 5 : 3;
  const int rank = std::min(chain.dof(), constraints);
  // eigenvalues ascending: the rank-th largest is at 6 - rank
  return std::sqrt(std::max(eig.eigenvalues()[6 - rank], 0.0));
}

}  // namespace

std::string to_string(IkStatus status) {
  switch (status) {
    case IkStatus::kOk:
      return "ok";
    case IkStatus::kUnreachable:
      return "unreachable";
    case IkStatus::kJointLimits:
      return "joint limits";
    case IkStatus::kSingular:
      return "singular";
    case IkStatus::kIterationBudget:
      return "iteration budget";
  }
  return "unknown";
}

IkData::IkData(const Chain& chain)
    : kin(chain),
      q(chain.dof()),
      q_trial(chain.dof()),
      q_best(chain.dof()),
      dq(chain.dof()),
      rng(1) {}

IkResult ik_residuals(const Chain& chain, const Eigen::Isometry3d& X_BT_target,
                      const Eigen::Ref<const Eigen::VectorXd>& q, IkMode mode,
                      const Eigen::Vector3d& axis_T, ChainData& kin) {
  forward_kinematics(chain, q, kin);
  const TaskError t = task_error(X_BT_target, mode, axis_T, kin);
  IkResult r;
  r.status = IkStatus::kOk;
  r.position_error = t.position_error;
  r.rotation_error = t.rotation_error;
  return r;
}

IkResult solve_ik(const Chain& chain, const Eigen::Isometry3d& X_BT_target,
                  const Eigen::Ref<const Eigen::VectorXd>& q_seed, const IkOptions& options,
                  IkData& data, Eigen::VectorXd& q) {
  const int n = chain.dof();
  q.resize(n);
  data.rng.seed(mix_seed(options.seed, X_BT_target));
  data.q = q_seed;
  chain.clamp(data.q);

  IkResult result;
  // beyond the reach of every configuration: no search
  forward_kinematics(chain, data.q, data.kin);
  if (!chain.steps()[0].prismatic) {
    const double distance = (X_BT_target.translation() - data.kin.p_BL[0]).norm();
    if (distance > chain.reach() * (1.0 + 1e-9) + options.position_tolerance) {
      q = data.q;
      result = ik_residuals(chain, X_BT_target, q, options.mode, options.axis_T, data.kin);
      result.status = IkStatus::kUnreachable;
      return result;
    }
  }

  const SolveOutcome limited =
      levenberg_marquardt(chain, X_BT_target, options, true, options.max_iterations, data);
  q = data.q_best;
  result.position_error = limited.best.position_error;
  result.rotation_error = limited.best.rotation_error;
  result.iterations = limited.iterations;
  result.restarts = limited.restarts;
  if (limited.converged) {
    result.status = IkStatus::kOk;
    return result;
  }
  if (!options.diagnose_failure) {
    result.status = IkStatus::kIterationBudget;
    return result;
  }

  // why: does the target have a solution outside the limits?
  bool limited_chain = false;
  for (int i = 0; i < n; ++i) {
    limited_chain =
        limited_chain || std::isfinite(chain.lower()[i]) || std::isfinite(chain.upper()[i]);
  }
  if (limited_chain) {
    data.q = q;
    const SolveOutcome free =
        levenberg_marquardt(chain, X_BT_target, options, false, options.max_iterations, data);
    result.iterations += free.iterations;
    if (free.converged && wrap_into_limits(chain, data.q_best)) {
      // a solution a few turns away from the limits' range: the same pose within them
      q = data.q_best;
      const IkResult wrapped =
          ik_residuals(chain, X_BT_target, q, options.mode, options.axis_T, data.kin);
      result.position_error = wrapped.position_error;
      result.rotation_error = wrapped.rotation_error;
      result.status = IkStatus::kOk;
      return result;
    }
    if (free.converged) {
      result.status = IkStatus::kJointLimits;
      return result;
    }
  }
  const double sigma = task_singular_value(chain, q, options, data.kin);
  if (result.position_error > 1e-3 || result.rotation_error > 1e-2) {
    result.status = IkStatus::kUnreachable;
  } else if (sigma < 1e-4) {
    result.status = IkStatus::kSingular;
  } else {
    result.status = IkStatus::kIterationBudget;
  }
  return result;
}

}  // namespace twinpick::control
