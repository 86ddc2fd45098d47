// Collision geometry: capsule-box and capsule-capsule signed distances against brute force;
// planned paths through the table are caught (first sample, link, obstacle, depth), clear ones
// pass; the grasped parcel and adjacent links can be excluded; both arms.
#include "control/collision.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <random>
#include <stdexcept>

#include "control/cartesian_path.h"
#include "control/chain.h"
#include "control/robot_description.h"
#include "control/trajectory.h"
#include "control/ur_ik.h"
#include "tests/support/arm_fixtures.h"

namespace twinpick::control {
namespace {

using testing::kPi;
using testing::so101_chain;
using testing::ur5e_chain;

Box make_box(const std::string& name, const Eigen::Vector3d& center, const Eigen::Vector3d& half,
             const Eigen::Matrix3d& R = Eigen::Matrix3d::Identity()) {
  Box b;
  b.name = name;
  b.X_BO.linear() = R;
  b.X_BO.translation() = center;
  b.half_size = half;
  return b;
}

// the default cell's table as a solid block: top at z = 0, x from 0.2 to 1.0, 0.75 m to the floor
Box table() { return make_box("table", {0.6, 0.0, -0.375}, {0.4, 0.6, 0.375}); }

TEST_CASE("capsule-box and capsule-capsule distances agree with brute force", "[collision]") {
  const Box box = make_box("b", {0, 0, 0}, {0.1, 0.2, 0.05});
  // known values: above the top face, and sunk into it
  CHECK(capsule_box_distance({-0.5, 0, 0.15}, {0.5, 0, 0.15}, 0.02, box) == Approx(0.08));
  CHECK(capsule_box_distance({0, 0, 0.04}, {0, 0, 0.3}, 0.0, box) == Approx(-0.01));
  CHECK(point_box_distance({0.0, 0.0, 0.0}, box) == Approx(-0.05));
  CHECK(point_box_distance({0.2, 0.0, 0.0}, box) == Approx(0.1));
  CHECK(capsule_capsule_distance({0, 0, 0}, {1, 0, 0}, 0.1, {0.5, -1, 0.5}, {0.5, 1, 0.5}, 0.1) ==
        Approx(0.3));
  CHECK(capsule_capsule_distance({0, 0, 0}, {1, 0, 0}, 0.1, {2, 0, 0}, {3, 0, 0}, 0.1) ==
        Approx(0.8));
  // random segments against random rotated boxes
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  double worst_box = 0, worst_capsule = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const Eigen::Matrix3d R =
        Eigen::Quaterniond(Eigen::Vector4d::Random().normalized()).toRotationMatrix();
    const Box b =
        make_box("b", {u(rng), u(rng), u(rng)},
                 {0.05 + std::abs(u(rng)), 0.05 + std::abs(u(rng)), 0.05 + std::abs(u(rng))}, R);
    const Eigen::Vector3d a(u(rng), u(rng), u(rng)), c(u(rng), u(rng), u(rng));
    const Eigen::Vector3d a1(u(rng), u(rng), u(rng)), c1(u(rng), u(rng), u(rng));
    double brute_box = 1e9, brute_capsule = 1e9;
    for (int k = 0; k <= 4000; ++k) {
      const Eigen::Vector3d p = a + (c - a) * (k / 4000.0);
      brute_box = std::min(brute_box, point_box_distance(p, b) - 0.03);
      for (int j = 0; j <= 200; ++j) {
        if (k % 20) break;
        const Eigen::Vector3d p1 = a1 + (c1 - a1) * (j / 200.0);
        brute_capsule = std::min(brute_capsule, (p - p1).norm() - 0.05);
      }
    }
    worst_box = std::max(worst_box, std::abs(capsule_box_distance(a, c, 0.03, b) - brute_box));
    const double exact = capsule_capsule_distance(a, c, 0.02, a1, c1, 0.03);
    CHECK(exact <= brute_capsule + 1e-12);
    worst_capsule = std::max(worst_capsule, brute_capsule - exact);
  }
  CHECK(worst_box < 2e-4);      // the brute force's own step, 0.25 mm at most
  CHECK(worst_capsule < 5e-3);  // 200 x 200 samples
}

TEST_CASE("open bin: the cavity is free, the walls and floor are solid", "[collision]") {
  Eigen::Isometry3d X_BF = Eigen::Isometry3d::Identity();
  X_BF.translation() = Eigen::Vector3d(0.05, 0.55, 0.0);
  const std::vector<Box> bin = open_bin("bin_1", X_BF, {0.30, 0.25, 0.12});
  REQUIRE(bin.size() == 5);
  auto nearest = [&](const Eigen::Vector3d& p) {
    double d = 1e9;
    for (const Box& b : bin) d = std::min(d, point_box_distance(p, b));
    return d;
  };
  CHECK(nearest({0.05, 0.55, 0.05}) > 0.049);                       // inside the cavity
  CHECK(nearest({0.05, 0.55, -0.004}) < 0);                         // in the floor
  CHECK(nearest({0.05 + 0.146, 0.55, 0.06}) < 0);                   // in a wall
  CHECK(nearest({0.05, 0.55 + 0.121, 0.2}) == Approx(0.2 - 0.12));  // above a wall's top
}

TEST_CASE("UR5e: a path through the table is caught, a clear one passes", "[collision]") {
  const Chain& chain = ur5e_chain();
  const UrIk ur(chain);
  const MotionLimits limits = limits_from_chain(chain);
  CartesianPlanner planner(chain, &ur);
  CartesianOptions options;
  options.X_TE = Eigen::Translation3d(0, 0, 0.1);
  const Eigen::VectorXd q_down =
      (Eigen::VectorXd(6) << kPi, -kPi / 2, kPi / 2, -kPi / 2, -kPi / 2, 0.0).finished();
  // the suction tool (0.1 m, radius 22 mm) on the flange
  CollisionChecker checker(chain, arm_capsules(chain, "ur5e", 0.1, 0.022), {table()});
  CollisionOptions co;
  co.margin = 0.005;
  co.self_collision = false;  // the table alone here
  // the cup starts 0.388 m above the table: 0.15 m down is clear
  const CartesianResult clear = planner.move_by(q_down, {0, 0, -0.15}, limits, options);
  REQUIRE(clear.ok());
  const Collision ok = checker.check_path(clear.q, co);
  CHECK_FALSE(ok.colliding);
  CHECK(ok.distance > 0.15);  // the shoulder over the table's edge
  CHECK(ok.obstacle == "table");
  CHECK_FALSE(checker.check_trajectory(clear.trajectory, 0.01, co).colliding);
  // 0.5 m down goes 0.11 m into it: caught where the cup's rim reaches the margin
  const CartesianResult through = planner.move_by(q_down, {0, 0, -0.5}, limits, options);
  REQUIRE(through.ok());
  const Collision hit = checker.check_path(through.q, co);
  REQUIRE(hit.colliding);
  CHECK(hit.link == "tool");
  CHECK(hit.obstacle == "table");
  // the cup's end sphere (0.022) sits 0.388 - 0.005 * k above the top at sample k
  const int expected = static_cast<int>(std::floor((0.388 - 0.022 - 0.005) / 0.005)) + 1;
  CHECK(std::abs(hit.sample - expected) <= 1);
  CHECK(hit.distance < co.margin);
  // the deepest point of the whole motion
  const Collision end = checker.check(through.q.rightCols(1), co);
  const double z0 = planner.tool_pose(q_down, options).translation().z();
  CHECK(end.penetration() == Approx(0.5 - z0 + 0.022).margin(1e-6));
  const Collision timed = checker.check_trajectory(through.trajectory, 0.005, co);
  CHECK(timed.colliding);
  CHECK(timed.t > 0);
}

TEST_CASE("the grasped parcel and chosen pairs can be excluded", "[collision]") {
  const Chain& chain = ur5e_chain();
  const UrIk ur(chain);
  CartesianPlanner planner(chain, &ur);
  CartesianOptions options;
  options.X_TE = Eigen::Translation3d(0, 0, 0.1);
  const Eigen::VectorXd q_down =
      (Eigen::VectorXd(6) << kPi, -kPi / 2, kPi / 2, -kPi / 2, -kPi / 2, 0.0).finished();
  const Eigen::Vector3d p_BE = planner.tool_pose(q_down, options).translation();
  // a 10 cm parcel whose top the cup touches at the end of a 0.15 m approach, and a neighbour
  const Box parcel = make_box("parcel_3", {p_BE.x(), p_BE.y(), 0.05}, {0.1, 0.08, 0.05});
  const Box neighbour = make_box("parcel_4", {p_BE.x(), p_BE.y() + 0.3, 0.05}, {0.1, 0.08, 0.05});
  CollisionChecker checker(chain, arm_capsules(chain, "ur5e", 0.1, 0.022),
                           {table(), neighbour, parcel});
  const CartesianResult r =
      planner.move_by(q_down, {0, 0, -(p_BE.z() - 0.1)}, limits_from_chain(chain), options);
  REQUIRE(r.ok());
  CollisionOptions co;
  const Collision hit = checker.check_path(r.q, co);
  CHECK(hit.colliding);
  CHECK(hit.obstacle == "parcel_3");
  co.ignore = {"parcel_3"};
  CHECK_FALSE(checker.check_path(r.q, co).colliding);
  co.ignore.clear();
  co.ignore_pairs = {{"tool", "parcel_3"}};
  CHECK_FALSE(checker.check_path(r.q, co).colliding);
  // or the tool left out altogether: the wrist above it stays clear of the parcel
  co.ignore_pairs.clear();
  co.ignore_links = {"tool"};
  CHECK_FALSE(checker.check_path(r.q, co).colliding);
  CHECK(checker.check_path(r.q, co).link != "tool");
}

TEST_CASE("self collision: the folded UR5e wrist against its upper arm", "[collision]") {
  const Chain& chain = ur5e_chain();
  CollisionChecker checker(chain, arm_capsules(chain, "ur5e"), {});
  CollisionOptions co;
  Eigen::VectorXd q(6);
  q << 0.0, -kPi / 2, 0.0, -kPi / 2, 0.0, 0.0;
  CHECK_FALSE(checker.check(q, co).colliding);
  q[2] = 0.97 * kPi;  // the elbow folded all the way back
  const Collision c = checker.check(q, co);
  CHECK(c.colliding);
  CHECK(
      (c.link == "upper_arm_link" || c.obstacle == "upper_arm_link" || c.link == "shoulder_link"));
  co.self_collision = false;
  CHECK_FALSE(checker.check(q, co).colliding);
  // the arms with a capsule table, and their adjacency
  CHECK(has_arm_capsules("ur5e"));
  CHECK(has_arm_capsules("so101"));
  CHECK_FALSE(has_arm_capsules("kuka_kr6"));
  CHECK(arm_self_adjacent("ur5e") == 1);
  CHECK_THROWS_AS(arm_self_adjacent("kuka_kr6"), std::invalid_argument);
}

TEST_CASE("SO-101: a joint move that sweeps the gripper through the table is caught",
          "[collision]") {
  const Chain& chain = so101_chain();
  // the SO-101 stands on the table top (z = 0): the table starts 5 cm in front of it here
  const Box top = make_box("table", {0.35, 0.0, -0.02}, {0.3, 0.3, 0.02});
  CollisionChecker checker(chain, arm_capsules(chain, "so101"), {top});
  CollisionOptions co;
  co.adjacent = arm_self_adjacent("so101");
  CHECK(co.adjacent == 2);
  const Eigen::VectorXd q0 = (Eigen::VectorXd(5) << 0.0, -1.2, 1.0, 1.2, 0.0).finished();
  Eigen::VectorXd q1 = q0;
  q1[1] = 1.6;  // the shoulder pitched forward and down
  q1[2] = 0.0;
  const JointTrajectory tr = plan_joint_move(q0, q1, limits_from_chain(chain, 0.5));
  CHECK_FALSE(checker.check(q0, co).colliding);
  const Collision hit = checker.check_trajectory(tr, 0.01, co);
  REQUIRE(hit.colliding);
  CHECK(hit.obstacle == "table");
  CHECK(hit.t > 0);
  CHECK(hit.t < tr.duration());
}

}  // namespace
}  // namespace twinpick::control
