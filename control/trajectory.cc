#include "control/trajectory.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace twinpick::control {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kHuge = 1e300;
}  // namespace

MotionLimits limits_from_chain(const Chain& chain, double velocity_scale, double acceleration_scale,
                               double ramp_time) {
  if (!(velocity_scale > 0) || !(acceleration_scale > 0) || !(ramp_time > 0)) {
    throw std::invalid_argument("limits_from_chain: scales and ramp_time must be > 0");
  }
  MotionLimits limits;
  limits.velocity.resize(chain.dof());
  limits.acceleration.resize(chain.dof());
  for (int i = 0; i < chain.dof(); ++i) {
    const double v = chain.velocity_limits()[i];
    if (!(v > 0) || !std::isfinite(v)) {
      throw std::invalid_argument(chain.source() + ": joint '" + chain.joint_names()[i] +
                                  "' has no positive velocity limit");
    }
    limits.velocity[i] = v * velocity_scale;
    limits.acceleration[i] = v / ramp_time * acceleration_scale;
  }
  return limits;
}

// ---- TimeScaling ----------------------------------------------------------------------------

TimeScaling::TimeScaling(double length, double max_velocity, double max_acceleration)
    : length_(length) {
  if (!(length >= 0) || !(max_velocity > 0) || !(max_acceleration > 0)) {
    throw std::invalid_argument("TimeScaling: length must be >= 0 and limits > 0");
  }
  if (length == 0) return;
  // cycloidal ramp to v in 2 v / a (peak acceleration a) covers v^2 / a
  a_ = max_acceleration;
  v_ = max_velocity;
  if (2 * v_ * v_ / a_ > length) v_ = std::sqrt(a_ * length / 2);
  ramp_ = 2 * v_ / a_;
  cruise_ = std::max(0.0, (length - 2 * v_ * v_ / a_) / v_);
}

void TimeScaling::sample(double t, double& s, double& sd, double& sdd) const {
  if (length_ == 0 || t <= 0) {
    s = 0;
    sd = sdd = 0;
    return;
  }
  const double total = duration();
  if (t >= total) {
    s = length_;
    sd = sdd = 0;
    return;
  }
  const double w = 2 * kPi / ramp_;
  // the ramp up, tau in [0, ramp_]
  auto up = [&](double tau, double& p, double& v, double& a) {
    const double c = std::cos(w * tau);
    a = 0.5 * a_ * (1 - c);
    v = 0.5 * a_ * (tau - std::sin(w * tau) / w);
    p = 0.5 * a_ * (0.5 * tau * tau - (1 - c) / (w * w));
  };
  if (t < ramp_) {
    up(t, s, sd, sdd);
  } else if (t <= ramp_ + cruise_) {
    s = v_ * v_ / a_ + v_ * (t - ramp_);
    sd = v_;
    sdd = 0;
  } else {
    up(total - t, s, sd, sdd);
    s = length_ - s;
    sdd = -sdd;
  }
}

// ---- JointPath ------------------------------------------------------------------------------

JointPath::JointPath(Eigen::MatrixXd knots, Eigen::VectorXd s)
    : knots_(std::move(knots)), s_(std::move(s)) {
  const int n = static_cast<int>(knots_.rows());
  const int m = static_cast<int>(knots_.cols());
  if (m < 2 || s_.size() != m || n < 1) {
    throw std::invalid_argument("JointPath: needs >= 2 knots (columns) and one s per knot");
  }
  if (s_[0] != 0.0) throw std::invalid_argument("JointPath: s must start at 0");
  for (int k = 1; k < m; ++k) {
    if (!(s_[k] > s_[k - 1])) {
      throw std::invalid_argument("JointPath: s must increase (knot " + std::to_string(k) + ")");
    }
  }
  // natural cubic spline: tridiagonal system for the interior second derivatives (Thomas)
  m2_ = Eigen::MatrixXd::Zero(n, m);
  if (m > 2) {
    Eigen::VectorXd c(m);     // modified super-diagonal
    Eigen::MatrixXd d(n, m);  // modified right-hand side
    for (int i = 1; i < m - 1; ++i) {
      const double h0 = s_[i] - s_[i - 1], h1 = s_[i + 1] - s_[i];
      const double diag = 2 * (h0 + h1);
      const Eigen::VectorXd rhs =
          6 * ((knots_.col(i + 1) - knots_.col(i)) / h1 - (knots_.col(i) - knots_.col(i - 1)) / h0);
      if (i == 1) {
        c[i] = h1 / diag;
        d.col(i) = rhs / diag;
      } else {
        const double denom = diag - h0 * c[i - 1];
        c[i] = h1 / denom;
        d.col(i) = (rhs - h0 * d.col(i - 1)) / denom;
      }
    }
    m2_.col(m - 2) = d.col(m - 2);
    for (int i = m - 3; i >= 1; --i) m2_.col(i) = d.col(i) - c[i] * m2_.col(i + 1);
  }
  // exact maxima: q'' is linear per segment (max at knots), q' quadratic (endpoints, vertex)
  max_d2_ = m2_.cwiseAbs().rowwise().maxCoeff();
  max_d1_ = Eigen::VectorXd::Zero(n);
  for (int k = 0; k + 1 < m; ++k) {
    const double h = s_[k + 1] - s_[k];
    for (int j = 0; j < n; ++j) {
      const double slope = (knots_(j, k + 1) - knots_(j, k)) / h;
      const double mk = m2_(j, k), mk1 = m2_(j, k + 1);
      auto d1 = [&](double b) {
        const double a = 1 - b;
        return slope - (3 * a * a - 1) / 6 * h * mk + (3 * b * b - 1) / 6 * h * mk1;
      };
      double best = std::max(std::abs(d1(0.0)), std::abs(d1(1.0)));
      if (mk != mk1) {
        const double b = mk / (mk - mk1);
        if (b > 0 && b < 1) best = std::max(best, std::abs(d1(b)));
      }
      max_d1_[j] = std::max(max_d1_[j], best);
    }
  }
}

JointPath JointPath::line(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1) {
  if (q0.size() != q1.size()) throw std::invalid_argument("JointPath::line: size mismatch");
  Eigen::MatrixXd knots(q0.size(), 2);
  knots.col(0) = q0;
  knots.col(1) = q1;
  return JointPath(std::move(knots), Eigen::Vector2d(0.0, 1.0));
}

void JointPath::evaluate(double s, Eigen::Ref<Eigen::VectorXd> q, Eigen::Ref<Eigen::VectorXd> dq,
                         Eigen::Ref<Eigen::VectorXd> ddq) const {
  const int m = static_cast<int>(s_.size());
  s = std::clamp(s, 0.0, length());
  int k = static_cast<int>(std::upper_bound(s_.data(), s_.data() + m, s) - s_.data()) - 1;
  k = std::clamp(k, 0, m - 2);
  const double h = s_[k + 1] - s_[k];
  const double b = (s - s_[k]) / h, a = 1 - b;
  const auto y0 = knots_.col(k), y1 = knots_.col(k + 1);
  const auto m0 = m2_.col(k), m1 = m2_.col(k + 1);
  q = a * y0 + b * y1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * (h * h / 6);
  dq = (y1 - y0) / h - ((3 * a * a - 1) / 6 * h) * m0 + ((3 * b * b - 1) / 6 * h) * m1;
  ddq = a * m0 + b * m1;
}

// ---- JointTrajectory ------------------------------------------------------------------------

double JointTrajectory::duration() const {
  if (segments_.empty()) return 0.0;
  return segments_.back().t_start + segments_.back().scaling.duration();
}

void JointTrajectory::append(JointPath path, const TimeScaling& scaling) {
  if (!segments_.empty()) {
    if (path.dof() != dof()) throw std::invalid_argument("JointTrajectory::append: dof differs");
    const Eigen::VectorXd gap = path.knots().col(0) - segments_.back().path.knots().rightCols(1);
    if (gap.cwiseAbs().maxCoeff() > 1e-9) {
      throw std::invalid_argument(
          "JointTrajectory::append: the segment does not start where the trajectory ends");
    }
  }
  const double t0 = duration();
  segments_.push_back(Segment{std::move(path), scaling, t0});
}

void JointTrajectory::append(const JointTrajectory& other) {
  for (const Segment& seg : other.segments_) append(seg.path, seg.scaling);
}

void JointTrajectory::sample(double t, Eigen::VectorXd& q, Eigen::VectorXd& qd,
                             Eigen::VectorXd& qdd) const {
  if (segments_.empty()) throw std::logic_error("JointTrajectory::sample: empty trajectory");
  const int n = dof();
  if (q.size() != n) q.resize(n);
  if (qd.size() != n) qd.resize(n);
  if (qdd.size() != n) qdd.resize(n);
  // the last segment starting at or before t
  std::size_t k = segments_.size() - 1;
  while (k > 0 && segments_[k].t_start > t) --k;
  const Segment& seg = segments_[k];
  double s, sd, sdd;
  seg.scaling.sample(t - seg.t_start, s, sd, sdd);
  // q' into qd and q'' into qdd first, then the chain rule in place
  seg.path.evaluate(s * (seg.path.length() / std::max(seg.scaling.length(), 1e-300)), q, qd, qdd);
  qdd = qdd * (sd * sd) + qd * sdd;
  qd *= sd;
}

Eigen::VectorXd JointTrajectory::start() const {
  if (segments_.empty()) throw std::logic_error("JointTrajectory::start: empty trajectory");
  return segments_.front().path.knots().col(0);
}

Eigen::VectorXd JointTrajectory::end() const {
  if (segments_.empty()) throw std::logic_error("JointTrajectory::end: empty trajectory");
  return segments_.back().path.knots().rightCols(1);
}

// ---- planning -------------------------------------------------------------------------------

TimeScaling fastest_scaling(const JointPath& path, const MotionLimits& limits, double path_velocity,
                            double path_acceleration) {
  const int n = path.dof();
  if (limits.velocity.size() != n || limits.acceleration.size() != n) {
    throw std::invalid_argument("fastest_scaling: limits have " +
                                std::to_string(limits.velocity.size()) + " joints, the path " +
                                std::to_string(n));
  }
  const Eigen::VectorXd& d1 = path.max_first_derivative();
  const Eigen::VectorXd& d2 = path.max_second_derivative();
  // the largest sd any joint allows (velocity; curvature alone must leave some acceleration)
  double sd_max = path_velocity;
  for (int i = 0; i < n; ++i) {
    if (d1[i] > 0) sd_max = std::min(sd_max, limits.velocity[i] / d1[i]);
    if (d2[i] > 0) sd_max = std::min(sd_max, std::sqrt(limits.acceleration[i] / d2[i]));
  }
  // a path that does not move the joints (and has no other cap) takes unit time scales
  if (sd_max >= kHuge) return TimeScaling(path.length(), 1.0, std::min(1.0, path_acceleration));
  // sdd left at a given sd: |qdd_i| <= d2_i sd^2 + d1_i sdd <= a_i
  auto sdd_at = [&](double sd) {
    double sdd = path_acceleration;
    for (int i = 0; i < n; ++i) {
      if (d1[i] > 0) sdd = std::min(sdd, (limits.acceleration[i] - d2[i] * sd * sd) / d1[i]);
    }
    return sdd >= kHuge ? 1.0 : sdd;
  };
  // the peak speed trades cruising against the acceleration the curvature leaves: scan it
  TimeScaling best;
  double best_duration = kHuge;
  constexpr int kCandidates = 64;
  for (int k = kCandidates; k >= 1; --k) {
    const double sd = sd_max * k / kCandidates;
    const double sdd = sdd_at(sd);
    if (!(sdd > 0)) continue;
    const TimeScaling candidate(path.length(), sd, sdd);
    if (candidate.duration() < best_duration) {
      best_duration = candidate.duration();
      best = candidate;
    }
    if (d2.maxCoeff() == 0) break;  // a straight line: the fastest sd is the largest
  }
  return best;
}

JointTrajectory plan_joint_move(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1,
                                const MotionLimits& limits) {
  JointTrajectory trajectory;
  JointPath path = JointPath::line(q0, q1);
  const TimeScaling scaling = fastest_scaling(path, limits);
  trajectory.append(std::move(path), scaling);
  return trajectory;
}

JointTrajectory plan_joint_waypoints(const std::vector<Eigen::VectorXd>& waypoints,
                                     const MotionLimits& limits) {
  if (waypoints.size() < 2) throw std::invalid_argument("plan_joint_waypoints: needs >= 2");
  JointTrajectory trajectory;
  for (std::size_t k = 0; k + 1 < waypoints.size(); ++k) {
    trajectory.append(plan_joint_move(waypoints[k], waypoints[k + 1], limits));
  }
  return trajectory;
}

}  // namespace twinpick::control
