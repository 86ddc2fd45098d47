// The simulated arm behind the driver seam, and the Clock that advances its physics.
//
// SimArm speaks only what the real arm speaks: write() sets the joints' position servos
// (MuJoCo actuators named after the joints, PD with effort limits) and the tool; read() gives
// the encoders (joint positions and velocities), the servos' own torque, and the tool's own
// sensing (the suction cup's vacuum switch; the jaw's encoder and whether it stopped on an
// object). Ground truth stays in sim::GroundTruth.
//
// SimClock runs physics in lockstep with the control loop: sleep_until(t) steps the World until
// its time reaches t, running the registered per-step hooks before every mj_step (SimArm's:
// the arm controller's gravity and Coriolis compensation, as UR and servo controllers do, and
// the suction tool's update). Deterministic: the same World and commands give the same bits.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "control/arm_driver.h"
#include "sim/suction.h"
#include "sim/world.h"

namespace twinpick::sim {

class SimClock : public control::Clock {
 public:
  explicit SimClock(World& world) : world_(world) {}
  double now() override { return world_.data()->time; }
  // Steps until time >= t - timestep / 2 (so ticks at multiples of the timestep take whole
  // steps despite rounding). Returns at once if t is not ahead.
  void sleep_until(double t) override;

  // Hooks run, in registration order, before every mj_step; remove_hook() with the returned id.
  int add_hook(std::function<void()> hook);
  void remove_hook(int id) { hooks_.erase(id); }

 private:
  World& world_;
  std::map<int, std::function<void()>> hooks_;
  int next_id_ = 0;
};

class SimArm : public control::ArmDriver {
 public:
  // The World's robot (spec().robot: arm joints, then the tool) stepped by `clock`; registers
  // its per-step hook there until destroyed. Both must outlive the SimArm.
  SimArm(World& world, SimClock& clock);
  ~SimArm() override;
  SimArm(const SimArm&) = delete;
  SimArm& operator=(const SimArm&) = delete;

  const std::vector<std::string>& joint_names() const override { return names_; }
  control::ToolKind tool_kind() const override { return tool_kind_; }
  // Position limits of the arm joints (n; +-inf for unlimited joints): the model's, which the
  // scene builder sets to the URDF's exact values. write() clamps every target into them.
  const Eigen::VectorXd& lower() const { return lower_; }
  const Eigen::VectorXd& upper() const { return upper_; }

 protected:
  void on_enable() override;
  control::JointState on_read(control::ToolState& tool) override;
  void on_write(const control::ArmCommand& command) override;

 private:
  void before_step();

  World& world_;
  SimClock& clock_;
  int hook_ = -1;
  std::vector<std::string> names_;
  control::ToolKind tool_kind_ = control::ToolKind::kNone;
  std::vector<int> qpos_, dofs_, actuators_;  // arm joints (n)
  Eigen::VectorXd lower_, upper_;             // (n)
  Eigen::VectorXd kv_over_kp_;                // servo velocity feed-forward gain, s (n)
  std::optional<SuctionTool> suction_;
  int jaw_qpos_ = -1, jaw_dof_ = -1, jaw_actuator_ = -1;
  double jaw_lower_ = 0.0, jaw_upper_ = 0.0;
  bool jaw_closing_ = false;  // the last jaw command was kClosed
};

}  // namespace twinpick::sim
