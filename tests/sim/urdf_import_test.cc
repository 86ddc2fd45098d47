#include "sim/urdf_import.h"

#include <mujoco/mujoco.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "control/robot_description.h"
#include "sim/world.h"
#include "tests/support/arm_fixtures.h"
#include "tests/support/temp_dir.h"
#include "tests/support/ur5e_dh.h"

namespace twinpick::sim {
namespace {

using testing::kPi;
using testing::pose_error;
using testing::source_path;
using testing::TempDir;
using testing::ur5e_dh;
using testing::write_file;

// compiles MJCF text the way a scene would (from memory)
ModelPtr load_mjcf(const std::string& mjcf) {
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  REQUIRE(mj_makeEmptyFileVFS(vfs.get(), "robot.xml", static_cast<int>(mjcf.size())) == 0);
  std::memcpy(vfs->filedata[mj_findFileVFS(vfs.get(), "robot.xml")], mjcf.data(), mjcf.size());
  char error[1024] = "";
  ModelPtr m(mj_loadXML("robot.xml", vfs.get(), error, sizeof(error)));
  mj_deleteVFS(vfs.get());
  INFO(error);
  REQUIRE(m);
  return m;
}

Eigen::Isometry3d body_pose(const mjModel* m, const mjData* d, const char* body) {
  const int b = mj_name2id(m, mjOBJ_BODY, body);
  REQUIRE(b >= 0);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(d->xpos[3 * b], d->xpos[3 * b + 1], d->xpos[3 * b + 2]);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) X.linear()(r, c) = d->xmat[9 * b + 3 * r + c];  // row-major
  return X;
}

// X_root_tip from the description: X_PJ * Rot(axis, q) over every joint from the root to `tip`
Eigen::Isometry3d chain_pose(const control::RobotDescription& robot, const std::string& tip,
                             const std::map<std::string, double>& q) {
  std::map<std::string, const control::JointDescription*> joint_of_child;
  for (const auto& j : robot.joints) joint_of_child[j.child_link] = &j;
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (std::string link = tip; link != robot.root_link;) {
    const control::JointDescription* j = joint_of_child.at(link);
    Eigen::Isometry3d X_PC = j->X_PJ;
    if (j->movable()) X_PC.rotate(Eigen::AngleAxisd(q.at(j->name), j->axis));
    X = X_PC * X;
    link = j->parent_link;
  }
  return X;
}

// sets qpos uniformly within the joint ranges; returns q by joint name
std::map<std::string, double> random_qpos(const mjModel* m, mjData* d, std::mt19937& rng) {
  std::map<std::string, double> q;
  for (int j = 0; j < m->njnt; ++j) {
    const double v =
        std::uniform_real_distribution<double>(m->jnt_range[2 * j], m->jnt_range[2 * j + 1])(rng);
    d->qpos[m->jnt_qposadr[j]] = v;
    q[mj_id2name(m, mjOBJ_JOINT, j)] = v;
  }
  return q;
}

// contacts between geoms of bodies with these ids
std::string contacts(const mjModel* m, const mjData* d) {
  std::string s;
  for (int i = 0; i < d->ncon; ++i) {
    s += std::string(mj_id2name(m, mjOBJ_BODY, m->geom_bodyid[d->contact[i].geom1])) + " - " +
         mj_id2name(m, mjOBJ_BODY, m->geom_bodyid[d->contact[i].geom2]) + "; ";
  }
  return s;
}

int ncon_at(const mjModel* m, const std::vector<double>& q, std::string* which) {
  DataPtr d(mj_makeData(m));
  for (int i = 0; i < m->nq; ++i) d->qpos[i] = q[i];
  mj_forward(m, d.get());
  *which = contacts(m, d.get());
  return d->ncon;
}

std::string error_of(const std::string& path) {
  try {
    urdf_to_mjcf(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "(no error)";
}

struct Arm {
  const char* urdf;
  const char* root;
};
const Arm kArms[] = {{"models/ur5e/ur5e.urdf", "base_link"}, {"models/so101/so101.urdf", "base"}};

}  // namespace

TEST_CASE("import_urdf: bodies are links, joints are the URDF's movable joints", "[urdf]") {
  for (const Arm& arm : kArms) {
    INFO(arm.urdf);
    const auto robot = control::load_robot_description(source_path(arm.urdf));
    const UrdfImport imported = import_urdf(source_path(arm.urdf));
    CHECK(imported.model_name == robot.name);
    CHECK(imported.root_body == arm.root);
    CHECK(imported.root_body == robot.root_link);
    // every link is a body, tool0 included (fusestatic="false")
    CHECK(std::set<std::string>(imported.bodies.begin(), imported.bodies.end()).size() ==
          robot.links.size());
    for (const auto& b : imported.bodies) CHECK(robot.has_link(b));
    // MuJoCo's qpos order is the URDF joint order
    std::vector<std::string> movable;
    for (const auto& j : robot.joints)
      if (j.movable()) movable.push_back(j.name);
    CHECK(imported.joints == movable);

    const ModelPtr m = load_mjcf(imported.mjcf);
    CHECK(m->nq == 6);
    CHECK(m->nv == 6);
    CHECK(m->njnt == 6);
    CHECK(m->nbody == 9);  // world + 8 links
    CHECK(m->nu == 0);     // actuators are the scene's job
    CHECK(m->body_parentid[mj_name2id(m.get(), mjOBJ_BODY, arm.root)] == 0);
    CHECK(m->body_mass[mj_name2id(m.get(), mjOBJ_BODY, "tool0")] == 0);
    CHECK(m->body_parentid[mj_name2id(m.get(), mjOBJ_BODY, "tool0")] ==
          mj_name2id(m.get(), mjOBJ_BODY,
                     arm.root == std::string("base") ? "gripper" : "wrist_3_link"));
  }
}

TEST_CASE("import_urdf: ranges, damping, friction and masses survive", "[urdf]") {
  for (const Arm& arm : kArms) {
    INFO(arm.urdf);
    const auto robot = control::load_robot_description(source_path(arm.urdf));
    const ModelPtr m = load_mjcf(urdf_to_mjcf(source_path(arm.urdf)));
    for (const auto& j : robot.joints) {
      if (!j.movable()) continue;
      INFO(j.name);
      const int id = mj_name2id(m.get(), mjOBJ_JOINT, j.name.c_str());
      REQUIRE(id >= 0);
      CHECK(m->jnt_type[id] == mjJNT_HINGE);
      CHECK(m->jnt_limited[id] == 1);
      // the saved MJCF keeps 6 significant digits
      CHECK(m->jnt_range[2 * id] == Approx(j.limits.lower).epsilon(1e-5));
      CHECK(m->jnt_range[2 * id + 1] == Approx(j.limits.upper).epsilon(1e-5));
      CHECK(m->dof_damping[m->jnt_dofadr[id]] == Approx(j.damping));
      CHECK(m->dof_frictionloss[m->jnt_dofadr[id]] == Approx(j.friction).margin(1e-12));
    }
    for (const auto& l : robot.links) {
      INFO(l.name);
      const int b = mj_name2id(m.get(), mjOBJ_BODY, l.name.c_str());
      CHECK(m->body_mass[b] == Approx(l.mass).margin(1e-12));
    }
  }
}

TEST_CASE("import_urdf: visuals draw, collisions collide, colours become rgba", "[urdf]") {
  for (const Arm& arm : kArms) {
    INFO(arm.urdf);
    const ModelPtr m = load_mjcf(urdf_to_mjcf(source_path(arm.urdf)));
    std::map<int, int> visuals, collisions;  // per body
    for (int g = 0; g < m->ngeom; ++g) {
      INFO("geom " << g);
      const bool visual = m->geom_group[g] == 1;
      if (visual) {
        CHECK(m->geom_contype[g] == 0);
        CHECK(m->geom_conaffinity[g] == 0);
        ++visuals[m->geom_bodyid[g]];
      } else {
        CHECK(m->geom_group[g] == 0);
        CHECK(m->geom_contype[g] == 1);
        CHECK(m->geom_conaffinity[g] == 1);
        ++collisions[m->geom_bodyid[g]];
        // our URDFs give each collision right after its visual twin: same shape, same colour
        REQUIRE(g > 0);
        CHECK(m->geom_group[g - 1] == 1);
        CHECK(m->geom_type[g] == m->geom_type[g - 1]);
        for (int k = 0; k < 4; ++k) CHECK(m->geom_rgba[4 * g + k] == m->geom_rgba[4 * (g - 1) + k]);
        for (int k = 0; k < 3; ++k) CHECK(m->geom_size[3 * g + k] == m->geom_size[3 * (g - 1) + k]);
      }
      CHECK(mj_id2name(m.get(), mjOBJ_GEOM, g) == nullptr);  // URDF geom names are dropped
      CHECK(m->geom_matid[g] == -1);                         // colours are rgba, no materials
      CHECK(m->geom_type[g] != mjGEOM_MESH);
    }
    CHECK(visuals == collisions);
    CHECK(m->nmat == 0);
  }
  // the UR5e materials: light grey links, dark blue-grey housings
  const ModelPtr m = load_mjcf(urdf_to_mjcf(source_path("models/ur5e/ur5e.urdf")));
  std::set<std::vector<float>> colours;
  for (int g = 0; g < m->ngeom; ++g)
    colours.insert({m->geom_rgba[4 * g], m->geom_rgba[4 * g + 1], m->geom_rgba[4 * g + 2]});
  CHECK(colours == std::set<std::vector<float>>{{0.78f, 0.79f, 0.80f}, {0.20f, 0.25f, 0.31f}});
}

// pins down MuJoCo 2.2.2's colour rules, which the header documents
TEST_CASE("import_urdf: how MuJoCo 2.2.2 assigns URDF colours", "[urdf]") {
  const TempDir dir("urdf_import");
  const std::string path = write_file(dir, "colours.urdf", R"(<robot name="colours">
  <material name="red"><color rgba="1 0 0 1"/></material>
  <link name="a">
    <collision><geometry><sphere radius="0.01"/></geometry></collision>
    <visual><geometry><sphere radius="0.01"/></geometry><material name="red"/></visual>
    <collision><geometry><sphere radius="0.01"/></geometry></collision>
    <visual><geometry><box size="0.01 0.01 0.01"/></geometry>
      <material name="inline"><color rgba="0 0 1 1"/></material></visual>
    <collision><geometry><box size="0.01 0.01 0.01"/></geometry></collision>
  </link>
  <link name="b">
    <collision><origin xyz="1 0 0"/>
      <geometry><cylinder radius="0.01" length="0.1"/></geometry></collision>
  </link>
  <joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint>
</robot>)");
  const ModelPtr m = load_mjcf(urdf_to_mjcf(path));
  REQUIRE(m->ngeom == 6);
  const auto rgba = [&](int g) {
    return std::vector<float>(m->geom_rgba + 4 * g, m->geom_rgba + 4 * g + 4);
  };
  const std::vector<float> grey = {0.5f, 0.5f, 0.5f, 1}, red = {1, 0, 0, 1}, blue = {0, 0, 1, 1};
  CHECK(rgba(0) == grey);  // collision before any visual: MuJoCo's default
  CHECK(rgba(1) == red);   // visual, named top-level material
  CHECK(rgba(2) == red);   // collision: colour of the last visual before it
  CHECK(rgba(3) == blue);  // visual, inline colour
  CHECK(rgba(4) == blue);
  CHECK(rgba(5) == grey);  // the next link starts afresh
  CHECK(m->geom_type[5] == mjGEOM_CYLINDER);
}

TEST_CASE("import_urdf: UR5e tool0 FK in MuJoCo is the standard DH product", "[urdf]") {
  const ModelPtr m = load_mjcf(urdf_to_mjcf(source_path("models/ur5e/ur5e.urdf")));
  const DataPtr d(mj_makeData(m.get()));
  mj_kinematics(m.get(), d.get());
  const Eigen::Isometry3d X0 = body_pose(m.get(), d.get(), "tool0");
  CHECK((X0.translation() - Eigen::Vector3d(-0.8172, -0.2329, 0.0628)).norm() < 1e-12);
  std::mt19937 rng(11);
  double worst = 0;
  for (int n = 0; n < 200; ++n) {
    random_qpos(m.get(), d.get(), rng);
    mj_kinematics(m.get(), d.get());
    worst = std::max(worst, pose_error(body_pose(m.get(), d.get(), "tool0"), ur5e_dh(d->qpos)));
  }
  CHECK(worst <= 1e-9);
}

TEST_CASE("import_urdf: SO-101 FK in MuJoCo is the description's chain product", "[urdf]") {
  const auto robot = control::load_robot_description(source_path("models/so101/so101.urdf"));
  const ModelPtr m = load_mjcf(urdf_to_mjcf(source_path("models/so101/so101.urdf")));
  const DataPtr d(mj_makeData(m.get()));
  std::mt19937 rng(5);
  double worst = 0;
  for (int n = 0; n < 200; ++n) {
    const auto q = random_qpos(m.get(), d.get(), rng);
    mj_kinematics(m.get(), d.get());
    for (const char* link : {"tool0", "jaw", "wrist"}) {
      worst = std::max(worst,
                       pose_error(body_pose(m.get(), d.get(), link), chain_pose(robot, link, q)));
    }
  }
  CHECK(worst <= 1e-9);
}

TEST_CASE("import_urdf: no self-contacts at the reference poses", "[urdf]") {
  const auto check_no_contacts = [](const mjModel* m, const std::vector<double>& q,
                                    const char* pose) {
    std::string which;
    const int n = ncon_at(m, q, &which);
    INFO(pose << ": " << which);
    CHECK(n == 0);
  };
  SECTION("UR5e, also between adjacent links, with 2 mm to spare") {
    const ModelPtr m = load_mjcf(urdf_to_mjcf(source_path("models/ur5e/ur5e.urdf")));
    const std::vector<double> zero(6, 0.0);
    const std::vector<double> bent = {0, -kPi / 2, kPi / 2, -kPi / 2, -kPi / 2, 0};
    check_no_contacts(m.get(), zero, "q = 0");
    check_no_contacts(m.get(), bent, "q = (0, -pi/2, pi/2, -pi/2, -pi/2, 0)");
    m->opt.disableflags |= mjDSBL_FILTERPARENT;
    for (int g = 0; g < m->ngeom; ++g) m->geom_margin[g] = 0.002;
    check_no_contacts(m.get(), zero, "q = 0, parent-child pairs too, 2 mm margin");
    check_no_contacts(m.get(), bent, "bent, parent-child pairs too, 2 mm margin");
  }
  SECTION("SO-101 (parent-child pairs filtered, as MuJoCo does by default)") {
    const ModelPtr m = load_mjcf(urdf_to_mjcf(source_path("models/so101/so101.urdf")));
    check_no_contacts(m.get(), std::vector<double>(6, 0.0), "q = 0 (middle of every range)");
    check_no_contacts(m.get(), {0, 0, 0, 0, 0, 1.2}, "q = 0, gripper open");
    check_no_contacts(m.get(), {0.3, 0, 0.5, 1.0, 0.5, 0.4},
                      "top-down grasp on the table in front");
  }
}

// pad gap = distance from the moving pad (a cylinder along the hinge) to the fixed pad face,
// along the closing direction, as models/README.md and the URDF comment state it
TEST_CASE("import_urdf: SO-101 jaw pad gap follows the documented formula", "[urdf]") {
  const ModelPtr m = load_mjcf(urdf_to_mjcf(source_path("models/so101/so101.urdf")));
  const int jaw = mj_name2id(m.get(), mjOBJ_BODY, "jaw");
  const int gripper = mj_name2id(m.get(), mjOBJ_BODY, "gripper");
  const int tool0 = mj_name2id(m.get(), mjOBJ_BODY, "tool0");
  int pad = -1, fixed_pad = -1;
  for (int g = 0; g < m->ngeom; ++g) {
    if (m->geom_group[g] != 0) continue;
    if (m->geom_bodyid[g] == jaw && m->geom_type[g] == mjGEOM_CYLINDER) pad = g;
    // the fixed pad: the thinnest box on the gripper link
    if (m->geom_bodyid[g] == gripper && m->geom_type[g] == mjGEOM_BOX &&
        (fixed_pad < 0 || m->geom_size[3 * g + 2] < m->geom_size[3 * fixed_pad + 2])) {
      fixed_pad = g;
    }
  }
  REQUIRE(pad >= 0);
  REQUIRE(fixed_pad >= 0);
  const DataPtr d(mj_makeData(m.get()));
  const int q_gripper = m->jnt_qposadr[mj_name2id(m.get(), mjOBJ_JOINT, "gripper")];
  const auto gap_at = [&](double q) {
    mj_resetData(m.get(), d.get());
    d->qpos[q_gripper] = q;
    mj_kinematics(m.get(), d.get());
    // closing direction: tool0's x (down at q = 0); the fixed pad face is its top (+z) face
    const Eigen::Vector3d x_closing(d->xmat[9 * tool0], d->xmat[9 * tool0 + 3],
                                    d->xmat[9 * tool0 + 6]);
    const Eigen::Vector3d p_pad(d->geom_xpos[3 * pad], d->geom_xpos[3 * pad + 1],
                                d->geom_xpos[3 * pad + 2]);
    const Eigen::Vector3d p_fixed(d->geom_xpos[3 * fixed_pad], d->geom_xpos[3 * fixed_pad + 1],
                                  d->geom_xpos[3 * fixed_pad + 2]);
    const double face = -m->geom_size[3 * fixed_pad + 2];  // along x_closing from the centre
    return (p_fixed - p_pad).dot(x_closing) + face - m->geom_size[3 * pad];
  };
  for (double q = 0; q <= 1.74533; q += 0.05) {
    INFO("q = " << q);
    CHECK(gap_at(q) ==
          Approx(0.001 + 0.055 * std::sin(q) + 0.041 * (1 - std::cos(q))).margin(1e-9));
  }
  CHECK(gap_at(0) == Approx(0.001).margin(1e-9));  // closed
  CHECK(gap_at(1.74533) > 0.1);                    // fully open: a 60 mm box fits easily
  CHECK(gap_at(0.3145) == Approx(0.020).margin(2e-4));
  CHECK(gap_at(0.9067) == Approx(0.060).margin(2e-4));
}

TEST_CASE("urdf_to_mjcf: errors name the URDF and MuJoCo's message", "[urdf]") {
  const TempDir dir("urdf_import");
  SECTION("missing file") {
    const std::string path = (dir.path() / "nope.urdf").string();
    CHECK_THAT(error_of(path), Catch::Contains(path) && Catch::Contains("cannot open"));
  }
  SECTION("empty file") {
    const std::string path = write_file(dir, "empty.urdf", "");
    CHECK_THAT(error_of(path), Catch::Contains(path) && Catch::Contains("empty"));
  }
  SECTION("broken XML") {
    const std::string path = write_file(dir, "broken.urdf", "<robot name=\"x\"><link name=\"a\">");
    CHECK_THAT(error_of(path), Catch::Contains(path) && Catch::Contains("MuJoCo could not load") &&
                                   Catch::Contains("XML parse error"));
  }
  SECTION("MuJoCo compile error") {
    const std::string path = write_file(dir, "nochild.urdf", R"(<robot name="x">
  <link name="a"/>
  <joint name="j" type="fixed"><parent link="a"/><child link="ghost"/></joint>
</robot>)");
    CHECK_THAT(error_of(path),
               Catch::Contains(path) && Catch::Contains("URDF joint parent or child missing"));
  }
  SECTION("moving link without <inertial>") {
    const std::string path = write_file(dir, "massless.urdf", R"(<robot name="x">
  <link name="a"/>
  <link name="b"><collision><geometry><sphere radius="0.1"/></geometry></collision></link>
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>)");
    CHECK_THAT(error_of(path), Catch::Contains(path) && Catch::Contains("mass"));
  }
  SECTION("an MJCF file") {
    const std::string path = write_file(dir, "scene.xml", "<mujoco><worldbody/></mujoco>");
    CHECK_THAT(error_of(path), Catch::Contains(path) && Catch::Contains("not a URDF"));
  }
}

TEST_CASE("urdf_to_mjcf: keeps the URDF's own <mujoco> block, leaves no temp files", "[urdf]") {
  const TempDir dir("urdf_import");
  const std::string path = write_file(dir, "own.urdf", R"(<robot name="own">
  <mujoco>
    <compiler fusestatic="true"/>
    <option timestep="0.005"/>
  </mujoco>
  <link name="a"/><link name="b"/>
  <joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint>
</robot>)");
  const std::string prefix = "twinpick_urdf_" + std::to_string(::getpid()) + "_";
  const auto leftovers = [&] {
    int n = 0;
    for (const auto& e :
         std::filesystem::directory_iterator(std::filesystem::temp_directory_path()))
      if (e.path().filename().string().rfind(prefix, 0) == 0) ++n;
    return n;
  };
  const ModelPtr m = load_mjcf(urdf_to_mjcf(path));
  CHECK(m->opt.timestep == 0.005);  // the URDF's own option
  CHECK(m->nbody == 3);             // fusestatic="false" wins: b stays a body
  CHECK(leftovers() == 0);
  CHECK_THROWS(urdf_to_mjcf((dir.path() / "missing.urdf").string()));
  CHECK(leftovers() == 0);
}

TEST_CASE("urdf_to_mjcf: MuJoCo's line numbers are the file's", "[urdf]") {
  const TempDir dir("urdf_import");
  SECTION("no <mujoco> block of its own") {
    const std::string path = write_file(dir, "a.urdf", R"(<?xml version="1.0"?>
<robot name="x">
  <link name="a"/>
  <joint name="j" type="fixed"><parent link="a"/><child link="ghost"/></joint>
</robot>)");
    CHECK_THAT(error_of(path), Catch::Contains("line 4"));
  }
  SECTION("with a <mujoco> block over several lines") {
    const std::string path = write_file(dir, "b.urdf", R"(<robot name="x">
  <mujoco>
    <compiler discardvisual="true"/>
  </mujoco>
  <link name="a"/>
  <joint name="j" type="fixed"><parent link="a"/><child link="ghost"/></joint>
</robot>)");
    CHECK_THAT(error_of(path), Catch::Contains("line 6"));
  }
}

}  // namespace twinpick::sim
