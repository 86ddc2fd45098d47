#include "control/trajectory.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace twinpick::control {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kHuge = 1e300;

// throws std::invalid_argument, naming `who`, unless `limits` has one entry per joint of `path`
void check_sizes(const JointPath& path, const MotionLimits& limits, const char* who) {
  const int n = path.dof();
  if (limits.velocity.size() != n || limits.acceleration.size() != n) {
    throw std::invalid_argument(std::string(who) + ": limits have " + std::to_string(limits.velocity.size()) +
                                " joints, the path " + std::to_string(n));
  }
}
}  // namespace

std::string to_string(TimeProfile profile) {
  switch (profile) {
    case TimeProfile::kCycloidal: return "cycloidal";
    case TimeProfile::kTimeOptimal: return "time_optimal";
  }
  return "?";
}

TimeProfile time_profile_from_string(const std::string& name) {
  if (name == "cycloidal") return TimeProfile::kCycloidal;
  if (name == "time_optimal") return TimeProfile::kTimeOptimal;
  throw std::invalid_argument("unknown time profile '" + name + "' (known: cycloidal, time_optimal)");
}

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

TimeScaling TimeScaling::tabulated(const std::vector<double>& s, const std::vector<double>& sd) {
  if (s.size() != sd.size() || s.size() < 2) {
    throw std::invalid_argument("TimeScaling::tabulated: needs >= 2 grid points and one s' per point");
  }
  if (s.front() != 0.0) throw std::invalid_argument("TimeScaling::tabulated: s must start at 0");
  if (sd.front() != 0.0 || sd.back() != 0.0) {
    throw std::invalid_argument("TimeScaling::tabulated: s' must be 0 at both ends (rest to rest)");
  }
  TimeScaling ts;
  ts.length_ = s.back();
  ts.table_s_ = s;
  ts.table_sd_ = sd;
  ts.table_t_.assign(s.size(), 0.0);
  ts.table_sdd_.assign(s.size(), 0.0);
  for (std::size_t k = 0; k + 1 < s.size(); ++k) {
    const std::string at = " (grid point " + std::to_string(k + 1) + ")";
    if (!(s[k + 1] > s[k])) throw std::invalid_argument("TimeScaling::tabulated: s must increase" + at);
    if (!std::isfinite(sd[k + 1]) || !(sd[k + 1] >= 0)) {
      throw std::invalid_argument("TimeScaling::tabulated: s' must be finite and >= 0" + at);
    }
    const double h = s[k + 1] - s[k];
    const double v = sd[k] + sd[k + 1];
    if (!(v > 0)) throw std::invalid_argument("TimeScaling::tabulated: s' stays 0 up to" + at);
    ts.table_t_[k + 1] = ts.table_t_[k] + 2 * h / v;
    ts.table_sdd_[k] = (sd[k + 1] * sd[k + 1] - sd[k] * sd[k]) / (2 * h);
    ts.v_ = std::max(ts.v_, sd[k + 1]);
    ts.a_ = std::max(ts.a_, std::abs(ts.table_sdd_[k]));
  }
  return ts;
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
  if (!table_t_.empty()) {
    // the interval t is in: s'' constant there
    const auto it = std::upper_bound(table_t_.begin(), table_t_.end(), t);
    const std::size_t k = std::min<std::size_t>(static_cast<std::size_t>(it - table_t_.begin()) - 1,
                                                table_t_.size() - 2);
    const double tau = t - table_t_[k];
    sdd = table_sdd_[k];
    sd = std::max(0.0, table_sd_[k] + sdd * tau);
    s = std::clamp(table_s_[k] + table_sd_[k] * tau + 0.5 * sdd * tau * tau, table_s_[k], table_s_[k + 1]);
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
  check_sizes(path, limits, "fastest_scaling");
  const int n = path.dof();
  if (limits.profile == TimeProfile::kTimeOptimal) {
    return time_optimal_scaling(path, limits, path_velocity, path_acceleration);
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

TimeScaling time_optimal_scaling(const JointPath& path, const MotionLimits& limits, double path_velocity,
                                 double path_acceleration) {
  check_sizes(path, limits, "time_optimal_scaling");
  const int n = path.dof();
  const double length = path.length();
  // (a path that does not move the joints takes no time)
  if (!(length > 0) || path.max_first_derivative().maxCoeff() == 0) return TimeScaling(0.0, 1.0, 1.0);
  // the grid, and the limits shrunk for the spline between its points
  constexpr double kShrink = 0.995;
  // no cap: x = s'^2 (where no joint moves) and |s''| (no path_acceleration) are free up to this
  constexpr double kFree = 1e12;
  constexpr int kMaxGrid = 4096;
  constexpr double kBetween = 0.999;  // the most of a limit used where the grid is checked between
  const int intervals = static_cast<int>(path.s().size()) - 1;
  const Eigen::VectorXd v = limits.velocity * kShrink, a = limits.acceleration * kShrink;
  const double u_cap = path_acceleration < 1e150 ? path_acceleration * kShrink : kFree;
  const double x_path = path_velocity < 1e6 ? std::pow(path_velocity * kShrink, 2) : kFree;
  Eigen::VectorXd q(n), dq(n), ddq(n);
  // the worst use of a limit inside the grid's intervals (at eighths of each interval's time),
  // where the collocation does not look
  auto worst_between = [&](const TimeScaling& ts) {
    double worst = 0.0;
    for (std::size_t k = 0; k + 1 < ts.table_t().size(); ++k) {
      for (int f8 = 1; f8 < 8; ++f8) {
        const double f = f8 / 8.0;
        double s_at, sd, sdd;
        ts.sample(ts.table_t()[k] + f * (ts.table_t()[k + 1] - ts.table_t()[k]), s_at, sd, sdd);
        path.evaluate(s_at, q, dq, ddq);
        worst = std::max({worst, sd / path_velocity, std::abs(sdd) / path_acceleration,
                          (dq * sd).cwiseAbs().cwiseQuotient(limits.velocity).maxCoeff(),
                          (dq * sdd + ddq * (sd * sd)).cwiseAbs().cwiseQuotient(limits.acceleration).maxCoeff()});
      }
    }
    return worst;
  };
  auto scaling_on_grid = [&](int N) {
    const double h = length / N;
    Eigen::MatrixXd d1(n, N + 1), d2(n, N + 1);
    std::vector<double> x_cap(N + 1), grid(N + 1);
    for (int k = 0; k <= N; ++k) {
      grid[k] = k == N ? length : k * h;
      path.evaluate(grid[k], q, dq, ddq);
      d1.col(k) = dq;
      d2.col(k) = ddq;
      double cap = x_path;
      for (int i = 0; i < n; ++i) {
        if (dq[i] != 0) cap = std::min(cap, std::pow(v[i] / std::abs(dq[i]), 2));
      }
      x_cap[k] = cap;
    }
    // the u that keep the step from grid point k (at x) to k + 1 within the limits at both ends
    // and x(k + 1) in [0, x_next]: [lo, hi], empty if lo > hi
    auto u_range = [&](int k, double x, double x_next, double& lo, double& hi) {
      const double step = grid[k + 1] - grid[k];
      lo = std::max(-u_cap, -x / (2 * step));
      hi = std::min(u_cap, (x_next - x) / (2 * step));
      auto bound = [&](double c, double r, double A) {  // |c u + r| <= A
        if (c > 0) {
          lo = std::max(lo, (-A - r) / c);
          hi = std::min(hi, (A - r) / c);
        } else if (c < 0) {
          lo = std::max(lo, (A - r) / c);
          hi = std::min(hi, (-A - r) / c);
        } else if (std::abs(r) > A) {
          lo = std::numeric_limits<double>::infinity();
        }
      };
      for (int i = 0; i < n; ++i) {
        bound(d1(i, k), d2(i, k) * x, a[i]);
        bound(d1(i, k + 1) + 2 * step * d2(i, k + 1), d2(i, k + 1) * x, a[i]);
      }
    };
    // backward: the largest x at each grid point from which the path still stops at its end
    // (x = 0 always can: u = 0 keeps it there, so the set is [0, x_max])
    std::vector<double> x_max(N + 1, 0.0);
    for (int k = N - 1; k >= 0; --k) {
      double lo, hi;
      auto feasible = [&](double x) {
        u_range(k, x, x_max[k + 1], lo, hi);
        return lo <= hi;
      };
      if (feasible(x_cap[k])) {
        x_max[k] = x_cap[k];
        continue;
      }
      double ok = 0.0, bad = x_cap[k];
      for (int it = 0; it < 100 && bad - ok > 1e-12 * std::max(1.0, bad); ++it) {
        const double mid = 0.5 * (ok + bad);
        (feasible(mid) ? ok : bad) = mid;
      }
      x_max[k] = ok;
    }
    // forward: from rest, the largest u that stays inside the backward sets
    std::vector<double> sd(N + 1, 0.0);
    double x = 0.0;
    for (int k = 0; k < N; ++k) {
      double lo, hi;
      u_range(k, x, x_max[k + 1], lo, hi);
      const double step = grid[k + 1] - grid[k];
      // (lo > hi only by rounding: then as much as keeps x inside its set)
      const double u = std::max(hi, -x / (2 * step));
      x = std::clamp(x + 2 * step * u, 0.0, x_max[k + 1]);
      sd[k + 1] = std::sqrt(x);
    }
    sd[N] = 0.0;
    return TimeScaling::tabulated(grid, sd);
  };
  // a grid fine enough that the limits hold between its points too (doubled until they do)
  for (int N = std::clamp(8 * intervals, 256, kMaxGrid);; N *= 2) {
    const TimeScaling scaling = scaling_on_grid(N);
    const double worst = worst_between(scaling);
    if (worst <= kBetween) return scaling;
    if (2 * N > kMaxGrid) {
      // the finest grid still overshoots somewhere: slow the whole move by just enough
      std::vector<double> sd = scaling.table_sd();
      for (double& value : sd) value *= std::sqrt(kBetween / worst);
      return TimeScaling::tabulated(scaling.table_s(), sd);
    }
  }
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
