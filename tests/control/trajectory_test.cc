// Joint trajectories: limits never exceeded (dense sampling), joints synchronized, ends exact
// and at rest, derivatives consistent, acceleration continuous (bounded jerk).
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

}  // namespace
}  // namespace twinpick::control
