#include "control/robot_description.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "tests/support/arm_fixtures.h"
#include "tests/support/temp_dir.h"
#include "tests/support/ur5e_dh.h"

namespace twinpick::control {
namespace {

using testing::source_path;
using testing::TempDir;
using testing::write_file;

using testing::kPi;
using testing::pose_error;

std::vector<std::string> movable_names(const RobotDescription& robot) {
  std::vector<std::string> names;
  for (const auto& j : robot.joints)
    if (j.movable()) names.push_back(j.name);
  return names;
}

std::vector<std::string> names_of(const std::vector<const JointDescription*>& chain) {
  std::vector<std::string> names;
  for (const auto* j : chain) names.push_back(j->name);
  return names;
}

// X_root_tip: the product of X_PJ * Rot(axis, q) over every joint (fixed ones too) from the
// root link to `tip`; q by joint name, missing joints at 0
Eigen::Isometry3d chain_pose(const RobotDescription& robot, const std::string& tip,
                             const std::map<std::string, double>& q) {
  std::map<std::string, const JointDescription*> joint_of_child;
  for (const auto& j : robot.joints) joint_of_child[j.child_link] = &j;
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (std::string link = tip; link != robot.root_link;) {
    const JointDescription* j = joint_of_child.at(link);
    Eigen::Isometry3d X_PC = j->X_PJ;
    if (j->movable()) {
      const auto it = q.find(j->name);
      X_PC.rotate(Eigen::AngleAxisd(it == q.end() ? 0.0 : it->second, j->axis));
    }
    X = X_PC * X;
    link = j->parent_link;
  }
  return X;
}

Eigen::Isometry3d ur5e_dh(const std::vector<double>& q) { return testing::ur5e_dh(q.data()); }

std::map<std::string, double> random_q(const RobotDescription& robot, std::mt19937& rng) {
  std::map<std::string, double> q;
  for (const auto& j : robot.joints) {
    if (!j.movable()) continue;
    q[j.name] = std::uniform_real_distribution<double>(j.limits.lower, j.limits.upper)(rng);
  }
  return q;
}

std::string error_of(const std::string& path) {
  try {
    load_robot_description(path);
  } catch (const UrdfError& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace

TEST_CASE("UR5e URDF: joints, limits and chain", "[urdf]") {
  const RobotDescription robot = load_robot_description(source_path("models/ur5e/ur5e.urdf"));
  CHECK(robot.name == "ur5e");
  CHECK(robot.root_link == "base_link");
  const std::vector<std::string> arm = {"shoulder_pan_joint", "shoulder_lift_joint",
                                        "elbow_joint",        "wrist_1_joint",
                                        "wrist_2_joint",      "wrist_3_joint"};
  CHECK(movable_names(robot) == arm);
  CHECK(names_of(robot.chain_to("tool0")) == arm);
  REQUIRE(robot.joints.size() == 7);
  CHECK(robot.joints.back().name == "tool0_joint");
  CHECK(robot.joints.back().type == JointType::kFixed);
  CHECK(robot.joints.back().child_link == "tool0");

  const double effort[6] = {150, 150, 150, 28, 28, 28};
  for (int i = 0; i < 6; ++i) {
    const JointDescription& j = robot.joints[i];
    INFO(j.name);
    CHECK(j.type == JointType::kRevolute);
    CHECK(j.axis.isApprox(Eigen::Vector3d::UnitZ()));
    const double range = j.name == "elbow_joint" ? kPi : 2 * kPi;
    CHECK(j.limits.lower == Approx(-range).margin(1e-12));
    CHECK(j.limits.upper == Approx(range).margin(1e-12));
    CHECK(j.limits.velocity == Approx(kPi).margin(1e-12));
    CHECK(j.limits.effort == effort[i]);
    CHECK(j.damping > 0);
    CHECK(j.damping < 1);
  }
  // UR's published link masses
  const std::map<std::string, double> mass = {{"shoulder_link", 3.761}, {"upper_arm_link", 8.058},
                                              {"forearm_link", 2.846},  {"wrist_1_link", 1.37},
                                              {"wrist_2_link", 1.3},    {"wrist_3_link", 0.365}};
  CHECK(robot.links.size() == 8);
  for (const auto& l : robot.links) {
    if (mass.count(l.name)) CHECK(l.mass == mass.at(l.name));
  }
  CHECK(robot.has_link("tool0"));
}

TEST_CASE("UR5e URDF: FK of tool0 is the standard DH product", "[urdf]") {
  const RobotDescription robot = load_robot_description(source_path("models/ur5e/ur5e.urdf"));
  const std::vector<std::string> arm = movable_names(robot);
  // q = 0: stretched along -x, flange facing -y
  const Eigen::Isometry3d X0 = chain_pose(robot, "tool0", {});
  CHECK((X0.translation() - Eigen::Vector3d(-0.8172, -0.2329, 0.0628)).norm() < 1e-12);
  CHECK(pose_error(X0, ur5e_dh(std::vector<double>(6, 0.0))) < 1e-12);

  std::mt19937 rng(7);
  double worst = 0;
  for (int n = 0; n < 200; ++n) {
    const auto q = random_q(robot, rng);
    std::vector<double> qv;
    for (const auto& name : arm) qv.push_back(q.at(name));
    worst = std::max(worst, pose_error(chain_pose(robot, "tool0", q), ur5e_dh(qv)));
  }
  CHECK(worst < 1e-12);
}

TEST_CASE("SO-101 URDF: joints, limits and chains", "[urdf]") {
  const RobotDescription robot = load_robot_description(source_path("models/so101/so101.urdf"));
  CHECK(robot.name == "so101");
  CHECK(robot.root_link == "base");
  const std::vector<std::string> arm = {"shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex",
                                        "wrist_roll"};
  std::vector<std::string> all = arm;
  all.push_back("gripper");
  CHECK(movable_names(robot) == all);
  CHECK(names_of(robot.chain_to("tool0")) == arm);  // tool0 is on the gripper (wrist-roll) link
  CHECK(names_of(robot.chain_to("jaw")) == all);
  for (const char* link :
       {"base", "shoulder", "upper_arm", "lower_arm", "wrist", "gripper", "jaw", "tool0"}) {
    CHECK(robot.has_link(link));
  }
  CHECK(robot.links.size() == 8);

  // published ranges (TheRobotStudio so101_new_calib.urdf), rad
  const std::map<std::string, std::pair<double, double>> range = {
      {"shoulder_pan", {-1.91986, 1.91986}}, {"shoulder_lift", {-1.74533, 1.74533}},
      {"elbow_flex", {-1.69, 1.69}},         {"wrist_flex", {-1.65806, 1.65806}},
      {"wrist_roll", {-2.79253, 2.79253}},   {"gripper", {-0.174533, 1.74533}}};
  for (const auto& name : all) {
    const JointDescription& j = *robot.joint(name);
    INFO(name);
    CHECK(j.type == JointType::kRevolute);
    CHECK(j.limits.lower == range.at(name).first);
    CHECK(j.limits.upper == range.at(name).second);
    // STS3215: 0.222 s / 60 deg no load, ~2.9 N*m stall at 12 V
    CHECK(j.limits.velocity == Approx((kPi / 3) / 0.222).epsilon(1e-4));
    CHECK(j.limits.effort == Approx(2.9));
  }
  // every link but tool0 has a mass; the arm weighs what the real one does (~0.6 kg)
  double total = 0;
  for (const auto& l : robot.links) {
    INFO(l.name);
    if (l.name != "tool0") CHECK(l.mass > 0.005);
    total += l.mass;
  }
  CHECK(total == Approx(0.632).margin(0.01));
}

TEST_CASE("SO-101 URDF: kinematics are the published ones", "[urdf]") {
  const RobotDescription robot = load_robot_description(source_path("models/so101/so101.urdf"));
  // TheRobotStudio SO-ARM100 Simulation/SO101/so101_new_calib.urdf joint origins (parent ->
  // child, xyz, rpy) as published; all axes are the joint frames' z
  struct Origin {
    Eigen::Vector3d xyz, rpy;
  };
  const Origin published[5] = {
      {{0.0207909, -0.0230745, 0.0948817}, {-3.14159, 6.03684e-16, 1.5708}},
      {{-0.0303992, -0.0182778, -0.0542}, {-1.5708, -1.5708, 0}},
      {{-0.11257, -0.028, 2.46331e-16}, {-1.22818e-15, 5.75928e-16, 1.5708}},
      {{-0.1349, 0.0052, 1.65232e-16}, {3.2474e-15, 2.86219e-15, -1.5708}},
      {{0, -0.0611, 0.0181}, {1.5708, -9.38083e-08, 3.14159}}};
  const auto frame = [](const Origin& o) {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = o.xyz;
    X.linear() = (Eigen::AngleAxisd(o.rpy.z(), Eigen::Vector3d::UnitZ()) *
                  Eigen::AngleAxisd(o.rpy.y(), Eigen::Vector3d::UnitY()) *
                  Eigen::AngleAxisd(o.rpy.x(), Eigen::Vector3d::UnitX()))
                     .toRotationMatrix();
    return X;
  };
  // our base frame in the published one: on its 'baseframe' plane under the pan axis, x along
  // the published -y (the reach direction at q = 0)
  Eigen::Isometry3d X_pub_base = Eigen::Isometry3d::Identity();
  X_pub_base.translation() = Eigen::Vector3d(0.0207909, -0.0230745, 0.0324817);
  X_pub_base.linear() = Eigen::AngleAxisd(-kPi / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();

  const std::vector<std::string> arm = {"shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex",
                                        "wrist_roll"};
  std::mt19937 rng(3);
  double worst_position = 0;
  for (int n = 0; n < 200; ++n) {
    const auto q = random_q(robot, rng);
    Eigen::Isometry3d X_pub = Eigen::Isometry3d::Identity();
    for (int i = 0; i < 5; ++i) {
      X_pub =
          X_pub * frame(published[i]) * Eigen::AngleAxisd(q.at(arm[i]), Eigen::Vector3d::UnitZ());
    }
    const Eigen::Vector3d p_base_gripper = (X_pub_base.inverse() * X_pub).translation();
    worst_position = std::max(
        worst_position, (chain_pose(robot, "gripper", q).translation() - p_base_gripper).norm());
  }
  // the published rpy are rounded (1.5708 for pi/2): a few micrometres
  CHECK(worst_position < 1e-5);
}

TEST_CASE("SO-101 URDF: tool0 at the grasp centre, z along the approach", "[urdf]") {
  const RobotDescription robot = load_robot_description(source_path("models/so101/so101.urdf"));
  const Eigen::Isometry3d X_BT = chain_pose(robot, "tool0", {});
  CHECK((X_BT.translation() - Eigen::Vector3d(0.3433992, -0.0001778, 0.22657)).norm() < 1e-12);
  CHECK(X_BT.linear().col(2).isApprox(Eigen::Vector3d::UnitX(), 1e-12));   // approach: forward
  CHECK(X_BT.linear().col(0).isApprox(-Eigen::Vector3d::UnitZ(), 1e-12));  // closing: down
  // the jaw closes toward the fixed jaw: positive gripper angles lift the jaw's tip
  const Eigen::Isometry3d X_GJ0 = chain_pose(robot, "jaw", {});
  const Eigen::Isometry3d X_GJ1 = chain_pose(robot, "jaw", {{"gripper", 0.5}});
  const Eigen::Vector3d p_JTip(0.055, 0, -0.041);
  CHECK((X_GJ1 * p_JTip).z() > (X_GJ0 * p_JTip).z() + 0.02);
}

TEST_CASE("load_robot_description: errors name the file and the cause", "[urdf]") {
  const TempDir dir("robot_description");
  SECTION("missing file") {
    const std::string path = (dir.path() / "nope.urdf").string();
    const std::string e = error_of(path);
    CHECK_THAT(e, Catch::Contains(path) && Catch::Contains("cannot open"));
  }
  SECTION("broken XML") {
    const std::string path = write_file(dir, "broken.urdf", "<robot name=\"x\"><link name=\"a\">");
    const std::string e = error_of(path);
    CHECK_THAT(e, Catch::Contains(path) && Catch::Contains("not a valid URDF"));
  }
  SECTION("revolute joint without <limit>") {
    const std::string path = write_file(dir, "nolimit.urdf", R"(<robot name="x">
  <link name="a"/><link name="b"/>
  <joint name="elbow" type="revolute">
    <parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
  </joint>
</robot>)");
    const std::string e = error_of(path);
    CHECK_THAT(e, Catch::Contains(path) && Catch::Contains("elbow") &&
                      Catch::Contains("does not specify limits"));
  }
  SECTION("joint with an unknown child link") {
    const std::string path = write_file(dir, "nochild.urdf", R"(<robot name="x">
  <link name="a"/>
  <joint name="j" type="fixed"><parent link="a"/><child link="ghost"/></joint>
</robot>)");
    const std::string e = error_of(path);
    CHECK_THAT(e, Catch::Contains(path) && Catch::Contains("ghost"));
  }
  SECTION("chain_to an unknown link") {
    const RobotDescription robot = load_robot_description(source_path("models/ur5e/ur5e.urdf"));
    CHECK_THROWS_WITH(robot.chain_to("flange"), Catch::Contains("flange"));
  }
}

// regression: joints named inside <transmission> (and comments) were counted twice or out of
// order; the SO-101 file TheRobotStudio publishes interleaves such blocks with the joints
TEST_CASE("load_robot_description: joint order is the order of the <joint> elements", "[urdf]") {
  const TempDir dir("robot_description");
  const std::string path = write_file(dir, "order.urdf", R"(<?xml version="1.0"?>
<!-- <joint name="b_to_c" type="fixed"> in a comment -->
<robot name="order">
  <link name="a"/><link name="b"/><link name="c"/>
  <transmission name="t"><type>SimpleTransmission</type>
    <joint name="b_to_c"><hardwareInterface>PositionJointInterface</hardwareInterface></joint>
    <actuator name="m"/>
  </transmission>
  <joint type="revolute" name='b_to_c'>
    <parent link="b"/><child link="c"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <joint name="a_to_b" type="continuous"><parent link="a"/><child link="b"/></joint>
  <transmission name="t2"><joint name="a_to_b"/></transmission>
</robot>)");
  const RobotDescription robot = load_robot_description(path);
  REQUIRE(robot.joints.size() == 2);
  CHECK(robot.joints[0].name == "b_to_c");
  CHECK(robot.joints[1].name == "a_to_b");
  CHECK(std::isinf(robot.joints[1].limits.upper));
  CHECK(names_of(robot.chain_to("c")) == std::vector<std::string>{"a_to_b", "b_to_c"});
}

}  // namespace twinpick::control
