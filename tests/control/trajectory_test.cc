// Joint trajectories: limits never exceeded (dense sampling), joints synchronized, ends exact
// and at rest, derivatives consistent, acceleration continuous (bounded jerk) for the cycloidal
// profile; the time-optimal profile against the closed-form optimum of a straight line and
// against the cycloidal one on curved splines.
#include "control/trajectory.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "control/chain.h"
#include "control/robot_description.h"
#include "tests/support/arm_fixtures.h"

namespace twinpick::control {
namespace {

using testing::so101_chain;
using testing::ur5e_chain;

// uniform within the joint limits clipped to +-3 rad
Eigen::VectorXd random_q(const Chain& chain, std::mt19937& rng) {
  Eigen::VectorXd q(chain.dof());
  for (int i = 0; i < chain.dof(); ++i) {
    const double lo = std::max(chain.lower()[i], -3.0), hi = std::min(chain.upper()[i], 3.0);
    q[i] = std::uniform_real_distribution<double>(lo, hi)(rng);
  }
  return q;
}

struct Peaks {
  double velocity_ratio = 0;      // max over joints and samples of |qd_i| / v_i
  double acceleration_ratio = 0;  // of |qdd_i| / a_i
  double derivative_error = 0;    // max |finite-difference qd - qd| / v_i
  double acceleration_jump = 0;   // max |qdd_i(t + dt) - qdd_i(t)| / a_i
};

// dense sampling of a trajectory: 20,000 samples over its duration
Peaks sample_densely(const JointTrajectory& tr, const MotionLimits& limits) {
  Peaks p;
  const int samples = 20000;
  const double dt = tr.duration() / samples;
  Eigen::VectorXd q, qd, qdd, q_prev, qd_prev, qdd_prev, qa, qb, dummy1, dummy2;
  for (int k = 0; k <= samples; ++k) {
    const double t = k * dt;
    tr.sample(t, q, qd, qdd);
    p.velocity_ratio =
        std::max(p.velocity_ratio, qd.cwiseAbs().cwiseQuotient(limits.velocity).maxCoeff());
    p.acceleration_ratio = std::max(p.acceleration_ratio,
                                    qdd.cwiseAbs().cwiseQuotient(limits.acceleration).maxCoeff());
    if (k > 0 && k < samples) {
      const double h = 1e-6;
      tr.sample(t - h, qa, dummy1, dummy2);
      tr.sample(t + h, qb, dummy1, dummy2);
      const Eigen::VectorXd fd = (qb - qa) / (2 * h);
      p.derivative_error = std::max(p.derivative_error,
                                    (fd - qd).cwiseAbs().cwiseQuotient(limits.velocity).maxCoeff());
    }
    if (k > 0) {
      p.acceleration_jump =
          std::max(p.acceleration_jump,
                   (qdd - qdd_prev).cwiseAbs().cwiseQuotient(limits.acceleration).maxCoeff());
    }
    qdd_prev = qdd;
  }
  return p;
}

TEST_CASE("time scaling: limits reached, never exceeded, ends exact and at rest", "[trajectory]") {
  for (double length : {0.001, 0.3, 1.0, 7.0}) {
    const TimeScaling ts(length, 1.5, 2.0);
    double s_prev = -1, peak_v = 0, peak_a = 0;
    const int n = 10000;
    for (int k = 0; k <= n; ++k) {
      double s, sd, sdd;
      ts.sample(ts.duration() * k / n, s, sd, sdd);
      CHECK(s >= s_prev);
      s_prev = s;
      peak_v = std::max(peak_v, std::abs(sd));
      peak_a = std::max(peak_a, std::abs(sdd));
    }
    INFO("length " << length);
    CHECK(s_prev == Approx(length).margin(1e-12));
    CHECK(peak_v <= 1.5 * (1 + 1e-12));
    CHECK(peak_a <= 2.0 * (1 + 1e-12));
    // long moves cruise at the velocity limit, short ones peak at the acceleration limit
    CHECK(std::max(peak_v / 1.5, peak_a / 2.0) == Approx(1.0).epsilon(1e-3));
    double s, sd, sdd;
    ts.sample(ts.duration(), s, sd, sdd);
    CHECK(sd == 0.0);
    CHECK(sdd == 0.0);
  }
}

TEST_CASE("random multi-joint moves keep every limit (dense sampling) and finish together",
          "[trajectory]") {
  std::mt19937 rng(7);
  for (const Chain* chain : {&ur5e_chain(), &so101_chain()}) {
    const MotionLimits limits = limits_from_chain(*chain, 0.8, 1.0);
    for (int trial = 0; trial < 30; ++trial) {
      const Eigen::VectorXd q0 = random_q(*chain, rng), q1 = random_q(*chain, rng);
      const JointTrajectory tr = plan_joint_move(q0, q1, limits);
      INFO(chain->source() << " trial " << trial);
      const Peaks p = sample_densely(tr, limits);
      CHECK(p.velocity_ratio <= 1 + 1e-9);
      CHECK(p.acceleration_ratio <= 1 + 1e-9);
      // time-optimal along the line: the slowest joint reaches one of its limits
      CHECK(std::max(p.velocity_ratio, p.acceleration_ratio) > 0.999);
      CHECK(p.derivative_error < 1e-4);
      // bounded jerk: no acceleration step (20,000 samples)
      CHECK(p.acceleration_jump < 0.01);
      // synchronized: every joint's progress is the same fraction at every t
      Eigen::VectorXd q, qd, qdd;
      for (int k = 0; k <= 200; ++k) {
        tr.sample(tr.duration() * k / 200, q, qd, qdd);
        const Eigen::VectorXd progress = (q - q0).cwiseQuotient(q1 - q0);
        CHECK(progress.maxCoeff() - progress.minCoeff() < 1e-9);
      }
      tr.sample(0.0, q, qd, qdd);
      CHECK((q - q0).norm() == 0.0);
      CHECK(qd.norm() == 0.0);
      tr.sample(tr.duration(), q, qd, qdd);
      CHECK((q - q1).norm() < 1e-12);
      CHECK(qd.norm() == 0.0);
      CHECK(qdd.norm() == 0.0);
    }
  }
}

TEST_CASE("limits scale: half the velocity scale never makes a move faster", "[trajectory]") {
  const Chain& chain = ur5e_chain();
  std::mt19937 rng(3);
  const Eigen::VectorXd q0 = random_q(chain, rng), q1 = random_q(chain, rng);
  const double full = plan_joint_move(q0, q1, limits_from_chain(chain)).duration();
  const double half = plan_joint_move(q0, q1, limits_from_chain(chain, 0.5, 0.25)).duration();
  CHECK(half == Approx(2 * full).epsilon(1e-9));
  CHECK_THROWS_AS(limits_from_chain(chain, 0.0), std::invalid_argument);
}

TEST_CASE("waypoints: the trajectory stops at each, in order", "[trajectory]") {
  const Chain& chain = so101_chain();
  const MotionLimits limits = limits_from_chain(chain);
  std::mt19937 rng(11);
  std::vector<Eigen::VectorXd> waypoints;
  for (int k = 0; k < 4; ++k) waypoints.push_back(random_q(chain, rng));
  const JointTrajectory tr = plan_joint_waypoints(waypoints, limits);
  REQUIRE(tr.segments().size() == 3);
  Eigen::VectorXd q, qd, qdd;
  for (std::size_t k = 0; k < tr.segments().size(); ++k) {
    tr.sample(tr.segments()[k].t_start, q, qd, qdd);
    CHECK((q - waypoints[k]).norm() < 1e-12);
    CHECK(qd.norm() < 1e-12);
  }
  CHECK((tr.end() - waypoints.back()).norm() == 0.0);
  const Peaks p = sample_densely(tr, limits);
  CHECK(p.velocity_ratio <= 1 + 1e-9);
  CHECK(p.acceleration_ratio <= 1 + 1e-9);
  CHECK_THROWS_AS(plan_joint_waypoints({waypoints[0]}, limits), std::invalid_argument);
}

TEST_CASE("a curved spline path keeps every limit, its curvature included", "[trajectory]") {
  const Chain& chain = ur5e_chain();
  const MotionLimits limits = limits_from_chain(chain);
  std::mt19937 rng(5);
  const int m = 12;
  Eigen::MatrixXd knots(chain.dof(), m);
  Eigen::VectorXd s(m);
  knots.col(0) = random_q(chain, rng) * 0.3;
  s[0] = 0;
  for (int k = 1; k < m; ++k) {
    knots.col(k) = knots.col(k - 1) + 0.3 * Eigen::VectorXd::Random(chain.dof());
    s[k] = s[k - 1] + 0.05 + 0.1 * (k % 3);
  }
  JointPath path(knots, s);
  // the spline passes its knots
  Eigen::VectorXd q(chain.dof()), dq(chain.dof()), ddq(chain.dof());
  for (int k = 0; k < m; ++k) {
    path.evaluate(s[k], q, dq, ddq);
    CHECK((q - knots.col(k)).norm() < 1e-12);
  }
  JointTrajectory tr;
  tr.append(path, fastest_scaling(path, limits));
  const Peaks p = sample_densely(tr, limits);
  CHECK(p.velocity_ratio <= 1 + 1e-9);
  CHECK(p.acceleration_ratio <= 1 + 1e-9);
  CHECK(p.derivative_error < 1e-4);
  // appending a segment that does not start at the end is refused
  CHECK_THROWS_AS(tr.append(JointPath::line(knots.col(0), knots.col(1)), TimeScaling(1, 1, 1)),
                  std::invalid_argument);
}

// a curved spline through m random knots: s their joint-space distance (as the cell's paths
// have it) or spaced unevenly, far from it (curvature up to 100 rad per unit of s^2)
JointPath random_spline(const Chain& chain, std::mt19937& rng, int m, bool arc_length = false) {
  Eigen::MatrixXd knots(chain.dof(), m);
  Eigen::VectorXd s(m);
  knots.col(0) = random_q(chain, rng) * 0.3;
  s[0] = 0;
  std::uniform_real_distribution<double> step(-0.3, 0.3);
  for (int k = 1; k < m; ++k) {
    for (int i = 0; i < chain.dof(); ++i) knots(i, k) = knots(i, k - 1) + step(rng);
    s[k] = s[k - 1] + (arc_length ? (knots.col(k) - knots.col(k - 1)).norm() : 0.05 + 0.1 * (k % 3));
  }
  return JointPath(knots, s);
}

TEST_CASE("time-optimal: a straight move takes the closed-form optimum of its line", "[trajectory]") {
  std::mt19937 rng(17);
  for (const Chain* chain : {&ur5e_chain(), &so101_chain()}) {
    MotionLimits limits = limits_from_chain(*chain, 0.8, 1.0);
    limits.profile = TimeProfile::kTimeOptimal;
    for (int trial = 0; trial < 20; ++trial) {
      // long moves cruise, short ones (a tenth of the way) do not
      const Eigen::VectorXd q0 = random_q(*chain, rng);
      const Eigen::VectorXd q1 = q0 + (random_q(*chain, rng) - q0) * (trial % 2 ? 1.0 : 0.1);
      const JointTrajectory tr = plan_joint_move(q0, q1, limits);
      // along s in [0, 1]: sd <= V, |sdd| <= A, so the optimum is the constant-acceleration
      // trapezoid (on the limits less the 0.5 % margin)
      double V = 1e300, A = 1e300;
      for (int i = 0; i < chain->dof(); ++i) {
        const double d = std::abs(q1[i] - q0[i]);
        if (d == 0) continue;
        V = std::min(V, 0.995 * limits.velocity[i] / d);
        A = std::min(A, 0.995 * limits.acceleration[i] / d);
      }
      const double optimum = V * V / A < 1 ? 1 / V + V / A : 2 / std::sqrt(A);
      INFO(chain->source() << " trial " << trial);
      CHECK(tr.duration() == Approx(optimum).epsilon(2e-3));
      CHECK(tr.duration() < plan_joint_move(q0, q1, limits_from_chain(*chain, 0.8, 1.0)).duration());
      const Peaks p = sample_densely(tr, limits);
      CHECK(p.velocity_ratio <= 1 + 1e-9);
      CHECK(p.acceleration_ratio <= 1 + 1e-9);
      CHECK(p.derivative_error < 1e-4);
      Eigen::VectorXd q, qd, qdd;
      tr.sample(tr.duration(), q, qd, qdd);
      CHECK((q - q1).norm() < 1e-12);
      CHECK(qd.norm() == 0.0);
      // synchronized: one path, whatever the profile
      tr.sample(0.37 * tr.duration(), q, qd, qdd);
      const Eigen::VectorXd progress = (q - q0).cwiseQuotient(q1 - q0);
      CHECK(progress.maxCoeff() - progress.minCoeff() < 1e-9);
    }
  }
}

TEST_CASE("time-optimal: curved splines keep every limit and some limit binds throughout",
          "[trajectory]") {
  std::mt19937 rng(23);
  for (const Chain* chain : {&ur5e_chain(), &so101_chain()}) {
    MotionLimits smooth = limits_from_chain(*chain), optimal = smooth;
    optimal.profile = TimeProfile::kTimeOptimal;
    for (int trial = 0; trial < 10; ++trial) {
      const bool arc_length = trial % 2 == 0;
      const JointPath path = random_spline(*chain, rng, 4 + 3 * trial, arc_length);
      JointTrajectory tr;
      tr.append(path, fastest_scaling(path, optimal));
      JointTrajectory cycloidal;
      cycloidal.append(path, fastest_scaling(path, smooth));
      INFO(chain->source() << " trial " << trial << ": " << tr.duration() << " s, cycloidal "
                           << cycloidal.duration() << " s");
      CHECK(tr.duration() < cycloidal.duration());
      const Peaks p = sample_densely(tr, optimal);
      CHECK(p.velocity_ratio <= 1 + 1e-9);
      CHECK(p.acceleration_ratio <= 1 + 1e-9);
      CHECK(p.derivative_error < 1e-4);
      // time-optimal: at almost every instant a joint is at (the margin below) one of its limits
      // (on the cell's kind of path: the far-off ones chatter where the limiting joint changes)
      int slack = 0;
      const int samples = 2000;
      Eigen::VectorXd q, qd, qdd;
      for (int k = 1; k < samples; ++k) {
        tr.sample(tr.duration() * k / samples, q, qd, qdd);
        const double used = std::max(qd.cwiseAbs().cwiseQuotient(optimal.velocity).maxCoeff(),
                                     qdd.cwiseAbs().cwiseQuotient(optimal.acceleration).maxCoeff());
        if (used < 0.97) ++slack;  // (the cycloidal profile: every sample)
      }
      if (arc_length) CHECK(slack < samples / 20);
      tr.sample(tr.duration(), q, qd, qdd);
      CHECK((q - path.knots().rightCols(1)).norm() < 1e-9);
      CHECK(qd.norm() == 0.0);
    }
  }
}

TEST_CASE("time-optimal: the path caps, a path that does not move, and bad tables",
          "[trajectory]") {
  const Chain& chain = ur5e_chain();
  MotionLimits limits = limits_from_chain(chain);
  limits.profile = TimeProfile::kTimeOptimal;
  std::mt19937 rng(29);
  const JointPath path = random_spline(chain, rng, 6);
  // caps on s' and s'' hold (to the margin) and slow the move
  const TimeScaling free = time_optimal_scaling(path, limits);
  const TimeScaling capped = time_optimal_scaling(path, limits, 0.5, 2.0);
  CHECK(capped.peak_velocity() <= 0.5);
  CHECK(capped.peak_acceleration() <= 2.0);
  CHECK(capped.duration() > free.duration());
  CHECK(capped.length() == path.length());
  // a path with one posture takes no time
  const Eigen::VectorXd q0 = random_q(chain, rng);
  CHECK(plan_joint_move(q0, q0, limits).duration() == 0.0);
  // tables
  CHECK(TimeScaling::tabulated({0, 1, 2}, {0, 1, 0}).duration() == Approx(4.0));
  CHECK_THROWS_AS(TimeScaling::tabulated({0, 1}, {0, 1, 0}), std::invalid_argument);
  CHECK_THROWS_AS(TimeScaling::tabulated({0, 1, 1}, {0, 1, 0}), std::invalid_argument);
  CHECK_THROWS_AS(TimeScaling::tabulated({0, 1, 2}, {0, 1, 1}), std::invalid_argument);
  CHECK_THROWS_AS(TimeScaling::tabulated({0, 1, 2, 3}, {0, 0, 1, 0}), std::invalid_argument);
  CHECK_THROWS_AS(TimeScaling::tabulated({0, 1, 2}, {0, -1, 0}), std::invalid_argument);
  // the profile's names
  CHECK(time_profile_from_string(to_string(TimeProfile::kTimeOptimal)) == TimeProfile::kTimeOptimal);
  CHECK(time_profile_from_string("cycloidal") == TimeProfile::kCycloidal);
  CHECK_THROWS_WITH(time_profile_from_string("fast"), Catch::Contains("cycloidal, time_optimal"));
}

}  // namespace
}  // namespace twinpick::control
