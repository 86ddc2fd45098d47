// The simulated arm behind the driver seam: the same controller runs on SimArm + SimClock and on
// IdealArm + ManualClock; both expose the same joints and commands; SimArm never commands
// beyond the joint limits, picks with suction by the cup's own vacuum switch, grips with the
// jaw, and runs bit for bit the same twice.
#include "sim/sim_arm.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <functional>
#include <map>
#include <memory>
#include <utility>

#include "control/chain.h"
#include "control/control_loop.h"
#include "control/ideal_arm.h"
#include "control/robot_description.h"
#include "sim/scene.h"
#include "sim/world.h"
#include "tests/support/pick_fixtures.h"
#include "tests/support/sim_fixtures.h"

namespace twinpick::sim {
namespace {

using Catch::Matchers::Contains;
using control::ArmCommand;
using control::ToolCommand;
using testing::WaypointController;

Eigen::VectorXd vec(const std::vector<double>& v) {
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

// cup pointing down over the table (tests/sim/tool_test.cc), and 0.2 m above it
const std::vector<double> kPickUr5e = {M_PI, -M_PI / 2, M_PI / 2, -M_PI / 2, -M_PI / 2, 0.0};
Eigen::VectorXd up_offset() {
  Eigen::VectorXd dq(6);
  dq << 0.0, -0.35, -0.25, 0.6, 0.0, 0.0;
  return dq;
}

// A 2 kg parcel on a column, its top 0.2 mm under the cup at the pick pose; the arm above it.
struct PickCell {
  std::unique_ptr<World> world;
  Eigen::VectorXd q_pick, q_up;
  PickCell() {
    Scenario s = testing::one_parcel(testing::small_scenario(0), {0.20, 0.15, 0.10}, 2.0);
    s.robot.home = kPickUr5e;
    s.cameras.clear();
    const Eigen::Isometry3d X_WT = testing::site_pose(World(build_scene(s)), "tcp");
    Eigen::Isometry3d X_WP = Eigen::Isometry3d::Identity();
    X_WP.translation() = X_WT.translation() - Eigen::Vector3d(0, 0, 0.05 + 0.0002);
    world = std::make_unique<World>(testing::with_support(
        s, X_WP.translation().x(), X_WP.translation().y(), X_WP.translation().z() - 0.05));
    testing::place_parcel(*world, X_WP);
    q_pick = vec(kPickUr5e);
    q_up = q_pick + up_offset();
    testing::set_arm(*world, q_up);
  }
};

// down onto the parcel, settle, vacuum on, lift
std::vector<WaypointController::Waypoint> pick_script(const Eigen::VectorXd& q_pick,
                                                      const Eigen::VectorXd& q_up) {
  return {{q_pick, 1.0, ToolCommand::hold(false)},
          {q_pick, 0.3, ToolCommand::hold(false)},
          {q_pick, 0.4, ToolCommand::hold(true)},
          {q_up, 1.0, ToolCommand::hold(true)},
          {q_up, 0.3, ToolCommand::hold(true)}};
}

control::LoopResult run(control::ArmDriver& arm, control::Clock& clock,
                        WaypointController& controller) {
  arm.open();
  arm.enable();
  control::ControlLoop loop(arm, clock);  // 500 Hz, one physics step per tick
  const control::LoopResult r = loop.run(std::ref(controller), controller.duration());
  arm.disable();
  arm.close();
  return r;
}

struct SimPick {
  WaypointController controller;
  control::LoopResult result;
  double lifted = 0.0;  // m, ground truth (the test's, never the controller's)
};

SimPick sim_pick() {
  PickCell cell;
  SimClock clock(*cell.world);
  SimArm arm(*cell.world, clock);
  SimPick p{WaypointController(pick_script(cell.q_pick, cell.q_up)), {}, 0.0};
  const double z0 = cell.world->X_WP(0).translation().z();
  p.result = run(arm, clock, p.controller);
  p.lifted = cell.world->X_WP(0).translation().z() - z0;
  return p;
}

const control::Chain& chain_of(const World& world) {
  static std::map<std::string, std::unique_ptr<control::Chain>> chains;
  auto& c = chains[world.spec().robot.urdf_path];
  if (!c) {
    c = std::make_unique<control::Chain>(
        control::load_robot_description(world.spec().robot.urdf_path), "tool0");
  }
  return *c;
}

TEST_CASE("the same controller picks on the simulated and on the ideal arm", "[sim_arm]") {
  const SimPick sim = sim_pick();
  PickCell cell;  // the same start, for the ideal arm
  control::ManualClock clock;
  control::IdealArm ideal(chain_of(*cell.world), cell.q_up, clock, {});
  WaypointController controller(pick_script(cell.q_pick, cell.q_up));
  const control::LoopResult r = run(ideal, clock, controller);

  for (const auto* res : {&sim.result, &r}) {
    CHECK(res->end == control::LoopEnd::kDuration);
    CHECK(res->stats.ticks == 1500);
    CHECK(res->stats.overruns == 0);
  }
  // the ideal arm is exactly where it was told; the simulated one close to it
  const auto& ideal_at_pick = controller.at(1.3);
  const auto& sim_at_pick = sim.controller.at(1.3);
  CHECK((ideal_at_pick.joints.q - cell.q_pick).cwiseAbs().maxCoeff() < 1e-12);
  INFO("sim pick error " << (sim_at_pick.joints.q - cell.q_pick).transpose());
  CHECK((sim_at_pick.joints.q - cell.q_pick).cwiseAbs().maxCoeff() < 2e-3);
  CHECK((r.last_state.q - cell.q_up).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((sim.result.last_state.q - cell.q_up).cwiseAbs().maxCoeff() < 2e-3);
  // tracking along the whole path, tick by tick
  REQUIRE(sim.controller.log().size() == controller.log().size());
  double worst = 0.0;
  for (std::size_t k = 0; k < controller.log().size(); ++k) {
    worst = std::max(
        worst,
        (sim.controller.log()[k].joints.q - controller.log()[k].joints.q).cwiseAbs().maxCoeff());
  }
  INFO("largest sim - ideal joint difference " << worst << " rad");
  CHECK(worst < 0.02);
  // both tools report a seal once the vacuum is on, none before
  for (const WaypointController* c : {&std::as_const(controller), &sim.controller}) {
    CHECK_FALSE(c->at(1.25).tool.sealed);
    CHECK(c->at(1.65).tool.sealed);
    CHECK(c->log().back().tool.sealed);
  }
}

TEST_CASE("SimArm picks a parcel by the cup's vacuum switch", "[sim_arm]") {
  const SimPick p = sim_pick();
  // the vacuum switch closes within the 0.4 s with the vacuum on, and stays closed while lifting
  bool sealed_in_time = false;
  for (const auto& k : p.controller.log()) {
    const double t = k.joints.t - p.controller.log().front().joints.t;
    if (t < 1.3) CHECK_FALSE(k.tool.sealed);
    if (t > 1.3 && t < 1.7 && k.tool.sealed) sealed_in_time = true;
    if (t > 1.7) CHECK(k.tool.sealed);
    // a read shows the tool as the previous tick commanded it
    if (std::abs(t - 1.3) > 0.003) CHECK(k.tool.vacuum == (t > 1.3));
  }
  CHECK(sealed_in_time);
  INFO("lifted " << p.lifted << " m");
  CHECK(p.lifted > 0.15);
}

TEST_CASE("SimArm runs bit for bit the same twice", "[sim_arm]") {
  const SimPick a = sim_pick();
  const SimPick b = sim_pick();
  REQUIRE(a.controller.log().size() == b.controller.log().size());
  bool same = true;
  for (std::size_t k = 0; k < a.controller.log().size(); ++k) {
    const auto& x = a.controller.log()[k].joints;
    const auto& y = b.controller.log()[k].joints;
    same = same && x.t == y.t &&
           std::memcmp(x.q.data(), y.q.data(), sizeof(double) * x.q.size()) == 0 &&
           std::memcmp(x.qd.data(), y.qd.data(), sizeof(double) * x.qd.size()) == 0 &&
           std::memcmp(x.effort.data(), y.effort.data(), sizeof(double) * x.effort.size()) == 0;
  }
  CHECK(same);
}

TEST_CASE("SimArm and IdealArm expose the same joints and commands", "[sim_arm]") {
  for (const char* model : {"ur5e", "so101"}) {
    Scenario s = testing::small_scenario(0);
    s.robot.model = model;
    s.cameras.clear();
    if (std::string(model) == "so101") s.robot.tool = ToolKind::kJaw;
    World world(build_scene(s));
    SimClock sim_clock(world);
    SimArm sim(world, sim_clock);
    const control::Chain& chain = chain_of(world);
    control::ManualClock clock;
    control::IdealArm::Options options;
    options.tool = sim.tool_kind();
    control::IdealArm ideal(chain, vec(world.spec().robot.home), clock, options);
    INFO(model);
    CHECK(sim.joint_names() == ideal.joint_names());
    CHECK(sim.joint_names() == world.spec().robot.joints);
    CHECK(sim.tool_kind() ==
          (std::string(model) == "so101" ? control::ToolKind::kJaw : control::ToolKind::kSuction));
    CHECK(sim.tool_kind() == ideal.tool_kind());
    // the same limits: the URDF's, or MuJoCo's where its import rounded them inwards (to 6
    // digits: 3.14159 < pi), never wider
    CHECK((sim.lower() - chain.lower()).minCoeff() >= 0.0);
    CHECK((chain.upper() - sim.upper()).minCoeff() >= 0.0);
    CHECK((sim.lower() - chain.lower()).cwiseAbs().maxCoeff() < 1e-5);
    CHECK((sim.upper() - chain.upper()).cwiseAbs().maxCoeff() < 1e-5);
    // the same command is accepted by both, the same malformed one refused by both
    const auto n = static_cast<Eigen::Index>(sim.joint_names().size());
    for (control::ArmDriver* arm :
         {static_cast<control::ArmDriver*>(&sim), static_cast<control::ArmDriver*>(&ideal)}) {
      arm->open();
      arm->enable();
      const control::JointState st = arm->read();
      CHECK(st.q.size() == n);
      CHECK(st.qd.size() == n);
      CHECK(arm->tool_state().kind == arm->tool_kind());
      arm->write({vec(world.spec().robot.home), Eigen::VectorXd::Zero(n), ToolCommand::hold(true)});
      CHECK_THROWS_WITH(arm->write({Eigen::VectorXd::Zero(n + 1), {}, {}}),
                        Contains("command.q has " + std::to_string(n + 1) + " entries"));
    }
  }
}

TEST_CASE("SimArm: lifecycle errors and wrong sizes are refused", "[sim_arm]") {
  Scenario s = testing::small_scenario(0);
  s.cameras.clear();
  World world(build_scene(s));
  SimClock clock(world);
  SimArm arm(world, clock);
  CHECK_THROWS_WITH(arm.read(), Contains("read() needs a driver that is open; it is closed"));
  arm.open();
  CHECK_THROWS_WITH(arm.write({vec(world.spec().robot.home), {}, {}}),
                    Contains("write() needs a driver that is enabled"));
  arm.enable();
  CHECK_THROWS_WITH(arm.write({Eigen::VectorXd::Zero(3), {}, {}}),
                    Contains("command.q has 3 entries, the arm has 6 joints"));
  // enabled, the servos hold where the arm is
  const Eigen::VectorXd q0 = arm.read().q;
  clock.sleep_until(0.5);
  CHECK((arm.read().q - q0).cwiseAbs().maxCoeff() < 1e-3);
  CHECK(clock.now() == Approx(0.5).margin(1e-9));
}

TEST_CASE("SimArm never commands beyond the joint limits", "[sim_arm]") {
  Scenario s = testing::small_scenario(0);
  s.cameras.clear();
  s.robot.home = {M_PI, -2.2, 1.6, -1.44, -M_PI / 2, 6.0};  // wrist 3 near its +2 pi
  World world(build_scene(s));
  SimClock clock(world);
  SimArm arm(world, clock);
  Eigen::VectorXd goal = vec(s.robot.home);
  goal[5] = 6.8;  // beyond the limit
  WaypointController controller({{goal, 2.0, {}}, {goal, 0.5, {}}});
  double worst_ctrl = -1.0, worst_q = -1.0;  // largest excess over a limit (m or rad)
  auto excess = [&](const double* v, const std::vector<int>& index) {
    double e = -1e9;
    for (std::size_t i = 0; i < index.size(); ++i) {
      const auto k = static_cast<Eigen::Index>(i);
      e = std::max({e, v[index[i]] - arm.upper()[k], arm.lower()[k] - v[index[i]]});
    }
    return e;
  };
  std::vector<int> acts;
  for (const auto& j : world.spec().robot.joints)
    acts.push_back(mj_name2id(world.model(), mjOBJ_ACTUATOR, j.c_str()));
  arm.open();
  arm.enable();
  control::ControlLoop loop(arm, clock);
  const control::LoopResult r = loop.run(
      [&](double t, const control::JointState& st, const control::ToolState& tool) {
        worst_ctrl = std::max(worst_ctrl, excess(world.data()->ctrl, acts));
        for (Eigen::Index i = 0; i < st.q.size(); ++i)
          worst_q = std::max({worst_q, st.q[i] - arm.upper()[i], arm.lower()[i] - st.q[i]});
        return controller(t, st, tool);
      },
      controller.duration());
  INFO("largest excess: command " << worst_ctrl << ", joint " << worst_q << " rad");
  CHECK(worst_ctrl <= 0.0);
  CHECK(worst_q <= 1e-4);  // MuJoCo's soft joint limit gives a little
  CHECK(r.last_state.q[5] == Approx(2 * M_PI).margin(1e-3));
  CHECK(r.last_state.q[5] <= arm.upper()[5] + 1e-6);
}

TEST_CASE("SimArm's jaw reports a grip only when it stops on an object", "[sim_arm]") {
  for (bool with_parcel : {true, false}) {
    // the setup of tests/sim/tool_test.cc: a 30 mm box between the pads
    Scenario s = testing::small_scenario(0);
    s.robot.model = "so101";
    s.robot.tool = ToolKind::kJaw;
    s.cameras.clear();
    s.robot.home = {0.0, 0.0, 0.0, 0.0, M_PI / 2};
    s = testing::one_parcel(s, {0.03, 0.04, 0.04}, 0.2);
    const World probe(build_scene(s));
    const Eigen::Isometry3d X_WT = probe.X_WB(mj_name2id(probe.model(), mjOBJ_BODY, "tool0"));
    Eigen::Isometry3d X_WP = Eigen::Isometry3d::Identity();
    X_WP.linear() = X_WT.linear();
    X_WP.translation() = X_WT.translation() + (0.020 - 0.015 - 0.0003) * X_WT.linear().col(0);
    const double half_height =
        0.5 * (X_WP.linear().cwiseAbs() * Eigen::Vector3d(0.03, 0.04, 0.04)).z();
    if (!with_parcel) X_WP.translation().y() += 0.3;  // elsewhere, out of the jaw's reach
    World world(testing::with_support(s, X_WP.translation().x(), X_WP.translation().y(),
                                      X_WP.translation().z() - half_height - 0.0002));
    testing::place_parcel(world, X_WP);
    SimClock clock(world);
    SimArm arm(world, clock);
    const Eigen::VectorXd home = vec(s.robot.home);
    WaypointController controller(
        {{home, 0.2, ToolCommand::hold(false)}, {home, 0.6, ToolCommand::hold(true)}});
    arm.open();
    arm.enable();
    control::ControlLoop loop(arm, clock);
    loop.run(std::ref(controller), controller.duration());
    INFO("with parcel " << with_parcel << ", jaw at " << controller.log().back().tool.jaw_position);
    CHECK_FALSE(controller.at(0.15).tool.gripping);
    CHECK(controller.at(0.15).tool.jaw_position ==
          Approx(world.spec().robot.gripper_open).margin(0.05));
    CHECK(controller.log().back().tool.gripping == with_parcel);
    if (with_parcel) CHECK(controller.log().back().tool.jaw_position > 0.3);
  }
}

}  // namespace
}  // namespace twinpick::sim
