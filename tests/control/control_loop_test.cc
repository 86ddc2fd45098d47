// The fixed-rate loop: ticks on the Clock, read -> update -> write, stops safely on a fault or
// an e-stop, counts overruns.
#include "control/control_loop.h"

#include <catch2/catch.hpp>

#include "control/chain.h"
#include "control/ideal_arm.h"
#include "control/robot_description.h"
#include "tests/support/arm_fixtures.h"

namespace twinpick::control {
namespace {

using Catch::Matchers::Contains;
using testing::ur5e_chain;

struct Fixture {
  ManualClock clock{10.0};
  IdealArm arm{ur5e_chain(), Eigen::VectorXd::Zero(6), clock, {}};
  Fixture() {
    arm.open();
    arm.enable();
  }
};

TEST_CASE("control loop: fixed rate, read -> update -> write", "[loop]") {
  Fixture f;
  ControlLoop loop(f.arm, f.clock);  // 500 Hz
  std::vector<double> times;
  const LoopResult r = loop.run(
      [&](double t, const JointState& s, const ToolState&) {
        times.push_back(t);
        ArmCommand c{s.q, {}, {}};
        c.q[0] = t - 10.0;  // the command of this tick is what the next tick reads
        if (times.size() > 1) CHECK(s.q[0] == Approx(times[times.size() - 2] - 10.0));
        return c;
      },
      1.0);
  CHECK(r.end == LoopEnd::kDuration);
  CHECK(r.stats.ticks == 500);
  REQUIRE(times.size() == 500);
  for (std::size_t k = 0; k < times.size(); ++k) CHECK(times[k] == Approx(10.0 + 0.002 * k));
  CHECK(r.stats.overruns == 0);
  CHECK(r.stats.max_lateness == 0.0);
  CHECK(r.last_command.q[0] == Approx(0.998));
}

TEST_CASE("control loop: a fault or an e-stop ends the loop, the last command held", "[loop]") {
  for (bool estop : {false, true}) {
    Fixture f;
    ControlLoop loop(f.arm, f.clock, 0.01);
    int ticks = 0;
    const LoopResult r = loop.run([&](double, const JointState& s, const ToolState&) {
      if (++ticks == 5) {
        if (estop) {
          f.arm.press_estop("e-stop chain open");
        } else {
          f.arm.inject_fault("elbow_joint: encoder lost");
        }
      }
      ArmCommand c{s.q, {}, {}};
      c.q[2] += 0.01;
      return c;
    });
    CHECK(r.end == (estop ? LoopEnd::kEStop : LoopEnd::kFault));
    CHECK_THAT(r.status.message, Contains(estop ? "e-stop" : "elbow_joint"));
    // the tick that faulted wrote nothing: the arm holds the command of tick 4
    CHECK(r.stats.ticks == 4);
    CHECK(f.arm.read().q[2] == Approx(0.04));
    CHECK(r.last_command.q[2] == Approx(0.04));
  }
}

TEST_CASE("control loop: stop requests, overruns and misuse", "[loop]") {
  Fixture f;
  ControlLoop loop(f.arm, f.clock, 0.01);
  int ticks = 0;
  LoopResult r = loop.run([&](double, const JointState& s, const ToolState&) {
    if (++ticks == 3) loop.request_stop();
    return ArmCommand{s.q, {}, {}};
  });
  CHECK(r.end == LoopEnd::kStopRequested);
  CHECK(r.stats.ticks == 3);

  // a controller that takes 2.5 periods every 10th tick
  ticks = 0;
  r = loop.run(
      [&](double, const JointState& s, const ToolState&) {
        if (++ticks % 10 == 0) f.clock.advance(0.025);
        return ArmCommand{s.q, {}, {}};
      },
      1.0);
  CHECK(r.end == LoopEnd::kDuration);
  // each slow tick skips the 2 ticks it ran into: 12 slots per 10 ticks, 100 slots in 1 s
  CHECK(r.stats.overruns == 8);
  CHECK(r.stats.missed_ticks == 16);
  CHECK(r.stats.ticks == 84);
  CHECK(r.stats.max_work == Approx(0.025));

  CHECK_THROWS_AS(ControlLoop(f.arm, f.clock, 0.0), std::invalid_argument);
  f.arm.disable();
  CHECK_THROWS_WITH(loop.run([](double, const JointState& s, const ToolState&) {
    return ArmCommand{s.q, {}, {}};
  }),
                    Contains("must be enabled"));
}

TEST_CASE("wall clock: sleeps until the time asked", "[loop]") {
  WallClock clock;
  const double t0 = clock.now();
  clock.sleep_until(t0 + 0.005);
  CHECK(clock.now() >= t0 + 0.005);
  clock.sleep_until(t0);  // in the past: at once
}

}  // namespace
}  // namespace twinpick::control
