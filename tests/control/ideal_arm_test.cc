// The ideal kinematic arm and the lifecycle every ArmDriver shares: misuse and malformed
// commands are refused with messages that name what is wrong.
#include "control/ideal_arm.h"

#include <catch2/catch.hpp>
#include <cmath>

#include "control/chain.h"
#include "control/robot_description.h"
#include "tests/support/arm_fixtures.h"

namespace twinpick::control {
namespace {

using Catch::Matchers::Contains;
using testing::ur5e_chain;

Eigen::VectorXd home() {
  Eigen::VectorXd q(6);
  q << 3.14159, -2.2, 1.6, -1.44, -1.5708, 0.0;
  return q;
}

ArmCommand hold(const Eigen::VectorXd& q) { return {q, Eigen::VectorXd(), ToolCommand{}}; }

TEST_CASE("ideal arm: the lifecycle is enforced with clear messages", "[driver]") {
  ManualClock clock;
  IdealArm arm(ur5e_chain(), home(), clock, {});
  CHECK(arm.status().state == DriverState::kClosed);
  CHECK_THROWS_WITH(arm.read(), Contains("read()") && Contains("closed"));
  CHECK_THROWS_WITH(arm.enable(), Contains("enable()") && Contains("closed"));
  CHECK_THROWS_WITH(arm.write(hold(home())), Contains("write()") && Contains("enabled"));
  arm.open();
  CHECK_THROWS_WITH(arm.open(), Contains("open()") && Contains("open (disabled)"));
  CHECK(arm.read().q == home());  // encoders are readable before the servos are on
  CHECK_THROWS_WITH(arm.write(hold(home())),
                    Contains("write() needs a driver that is enabled; it is open (disabled)"));
  arm.enable();
  CHECK(arm.status().state == DriverState::kEnabled);
  CHECK(arm.status().ok());
  arm.write(hold(home()));
  CHECK_THROWS_WITH(arm.close(), Contains("close()") && Contains("enabled"));
  arm.disable();
  CHECK_THROWS_WITH(arm.disable(), Contains("disable()"));
  arm.close();
  CHECK(arm.status().state == DriverState::kClosed);
}

TEST_CASE("ideal arm with a lag: the joints trail the goal as a first-order servo does", "[driver]") {
  ManualClock clock;
  IdealArm::Options o;
  o.lag = 0.1;
  IdealArm arm(ur5e_chain(), home(), clock, o);
  arm.open();
  arm.enable();
  Eigen::VectorXd goal = home();
  goal[0] += 0.5;
  arm.write(hold(goal));
  CHECK(arm.read().q == home());  // no time has passed
  clock.advance(0.1);
  JointState js = arm.read();
  CHECK(js.q[0] == Approx(home()[0] + 0.5 * (1.0 - std::exp(-1.0))).epsilon(1e-12));
  CHECK(js.qd[0] == Approx(0.5 * std::exp(-1.0) / 0.1).epsilon(1e-12));
  CHECK(js.q.tail(5) == home().tail(5));
  // a new goal starts from where the joint has got to, whatever the reads in between
  clock.advance(0.2);
  arm.write(hold(home()));
  clock.advance(1.0);
  js = arm.read();
  const double at_write = home()[0] + 0.5 * (1.0 - std::exp(-3.0));
  CHECK(js.q[0] == Approx(home()[0] + (at_write - home()[0]) * std::exp(-10.0)).epsilon(1e-12));
  // disabled, it holds where it is
  arm.disable();
  const double there = arm.read().q[0];
  clock.advance(1.0);
  CHECK(arm.read().q[0] == there);
  CHECK(arm.read().qd.isZero());
}

TEST_CASE("ideal arm: wrong-size and non-finite commands are rejected", "[driver]") {
  ManualClock clock;
  IdealArm arm(ur5e_chain(), home(), clock, {});
  arm.open();
  arm.enable();
  CHECK_THROWS_AS(arm.write(hold(Eigen::VectorXd::Zero(5))), std::invalid_argument);
  CHECK_THROWS_WITH(arm.write(hold(Eigen::VectorXd::Zero(5))),
                    Contains("command.q has 5 entries, the arm has 6 joints (shoulder_pan_joint"));
  ArmCommand c = hold(home());
  c.qd = Eigen::VectorXd::Zero(7);
  CHECK_THROWS_WITH(arm.write(c),
                    Contains("command.qd has 7 entries") && Contains("leave it empty for none"));
  c = hold(home());
  c.q[2] = std::nan("");
  CHECK_THROWS_WITH(arm.write(c), Contains("q[2] (elbow_joint) is not finite"));
  // a rejected command changed nothing
  CHECK(arm.read().q == home());
  CHECK_THROWS_AS(IdealArm(ur5e_chain(), Eigen::VectorXd::Zero(3), clock, {}),
                  std::invalid_argument);
}

TEST_CASE("ideal arm: q follows the command exactly, clamped into the limits", "[driver]") {
  ManualClock clock(1.5);
  IdealArm arm(ur5e_chain(), home(), clock, {});
  arm.open();
  arm.enable();
  ArmCommand c = hold(home());
  c.q[1] = -2.0;
  c.q[2] = 4.0;  // beyond the elbow's +pi
  c.qd = Eigen::VectorXd::Constant(6, 0.5);
  arm.write(c);
  const JointState s = arm.read();
  CHECK(s.t == 1.5);
  CHECK(s.q[1] == -2.0);
  CHECK(s.q[2] == ur5e_chain().upper()[2]);
  CHECK(s.qd[1] == 0.5);
  CHECK(s.qd[2] == 0.0);  // stopped at the limit
  CHECK(ur5e_chain().within_limits(s.q));
}

TEST_CASE("ideal arm: the ideal tool holds when there is something to hold", "[driver]") {
  ManualClock clock;
  IdealArm::Options suction;
  IdealArm cup(ur5e_chain(), home(), clock, suction);
  cup.open();
  cup.enable();
  cup.read();
  CHECK(cup.tool_state().kind == ToolKind::kSuction);
  CHECK_FALSE(cup.tool_state().holding());
  cup.write({home(), {}, ToolCommand::hold(true)});
  cup.read();
  CHECK(cup.tool_state().vacuum);
  CHECK(cup.tool_state().sealed);
  cup.set_object_at_tool(false);
  cup.read();
  CHECK_FALSE(cup.tool_state().sealed);

  IdealArm::Options jaw;
  jaw.tool = ToolKind::kJaw;
  IdealArm gripper(ur5e_chain(), home(), clock, jaw);
  gripper.open();
  gripper.enable();
  gripper.read();
  CHECK(gripper.tool_state().jaw_position == jaw.jaw_open);
  gripper.write({home(), {}, ToolCommand::hold(true)});
  gripper.read();
  CHECK(gripper.tool_state().gripping);
  CHECK(gripper.tool_state().jaw_position == jaw.object_jaw_position);
  gripper.set_object_at_tool(false);
  gripper.read();
  CHECK_FALSE(gripper.tool_state().gripping);
  CHECK(gripper.tool_state().jaw_position == jaw.jaw_closed);
}

TEST_CASE("ideal arm: faults and the e-stop stop writes until cleared", "[driver]") {
  ManualClock clock;
  IdealArm arm(ur5e_chain(), home(), clock, {});
  arm.open();
  arm.enable();
  arm.inject_fault("wrist_2_joint: over temperature (82 C)");
  CHECK_FALSE(arm.status().ok());
  CHECK(arm.status().state == DriverState::kFault);
  CHECK_THROWS_WITH(arm.write(hold(home())),
                    Contains("in fault") && Contains("wrist_2_joint: over temperature"));
  CHECK_THROWS_WITH(arm.enable(), Contains("enable()"));
  arm.read();  // encoders still answer
  arm.disable();
  arm.enable();
  arm.press_estop("e-stop chain open (pendant)");
  CHECK(arm.status().state == DriverState::kEStop);
  arm.disable();
  CHECK_THROWS_WITH(arm.enable(), Contains("e-stop") && Contains("release it first"));
  arm.release_estop();
  arm.enable();
  CHECK(arm.status().ok());
}

TEST_CASE("manual clock: sleep_until jumps ahead, never back", "[driver]") {
  ManualClock clock(2.0);
  clock.sleep_until(1.0);
  CHECK(clock.now() == 2.0);
  clock.sleep_until(2.5);
  CHECK(clock.now() == 2.5);
  clock.advance(0.5);
  CHECK(clock.now() == 3.0);
}

}  // namespace
}  // namespace twinpick::control
