// An ideal kinematic arm: the second ArmDriver, proving the seam is real. Its joints are
// exactly where the last command put them (clamped into the chain's limits), with the
// commanded velocity, or (Options::lag) trail it as servos do; its tool does at once what it
// is told. With a ManualClock it runs
// controllers without physics, as fast as the CPU allows.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "control/arm_driver.h"
#include "control/chain.h"

namespace twinpick::control {

// A Clock whose time moves only when told: sleep_until(t) jumps to t.
class ManualClock : public Clock {
 public:
  explicit ManualClock(double t0 = 0.0) : t_(t0) {}
  double now() override { return t_; }
  void sleep_until(double t) override;
  void advance(double dt) { sleep_until(t_ + dt); }

 private:
  double t_;
};

class IdealArm : public ArmDriver {
 public:
  struct Options {
    ToolKind tool = ToolKind::kSuction;
    double jaw_open = 1.2;    // rad, where kOpen puts the jaw
    double jaw_closed = 0.0;  // rad, where kClosed puts it with nothing in between
    // what the tool finds when it closes or sucks: an object (it holds) or nothing
    bool object_at_tool = true;
    double object_jaw_position = 0.4;  // rad, where the jaw stops on that object
    // a jaw that bounces off the object, as a real (or MuJoCo) jaw does: once it is closed on
    // it, `gripping` reads true once (the first contact), then false for this many reads (the
    // jaw springing back), then true. 0: true from the first read
    int grip_bounce_reads = 0;
    // s: the joints follow the commanded position as a servo does, a first-order lag with this
    // time constant on the Clock (read() reports where they have got to, and their velocity);
    // 0: exactly where the last command put them
    double lag = 0.0;
  };

  // The chain's joints (names and limits) at q0 (n; clamped into the limits), time from clock.
  // Throws std::invalid_argument if q0 has the wrong size.
  IdealArm(const Chain& chain, const Eigen::VectorXd& q0, Clock& clock, Options options);

  const std::vector<std::string>& joint_names() const override { return names_; }
  ToolKind tool_kind() const override { return options_.tool; }

  // Test hooks (a mock's outputs; no real arm has them): a servo fault, the e-stop, the object.
  void inject_fault(const std::string& message) { fault(message); }
  void press_estop(const std::string& message) { estop(message); }
  void release_estop() { clear_estop(); }
  void set_object_at_tool(bool present) { options_.object_at_tool = present; }

 protected:
  JointState on_read(ToolState& tool) override;
  void on_write(const ArmCommand& command) override;
  void on_enable() override;
  void on_disable() override { on_enable(); }  // (holds where it is)

 private:
  void follow();  // Options::lag: q_ and qd_ brought up to the clock's now

  std::vector<std::string> names_;
  Eigen::VectorXd lower_, upper_;  // position limits (n)
  int closed_reads_ = 0;            // reads since the jaw closed on the object
  Clock& clock_;
  Options options_;
  Eigen::VectorXd q_, qd_;  // (n)
  Eigen::VectorXd goal_;    // the last command's position (n; options_.lag > 0)
  double t_moved_ = 0.0;    // clock time q_ was brought up to (options_.lag > 0)
  ToolCommand tool_command_;
};

}  // namespace twinpick::control
