#include "sim/sim_arm.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace twinpick::sim {

namespace {

// the jaw holds an object when, commanded closed, it stopped this far short of its closed stop
constexpr double kGripMargin = 0.05;  // rad
constexpr double kGripStill = 0.1;    // rad/s

int find(const mjModel* m, mjtObj type, const std::string& name, const char* what) {
  const int id = mj_name2id(m, type, name.c_str());
  if (id < 0)
    throw std::invalid_argument("SimArm: the scene has no " + std::string(what) + " '" + name +
                                "' (the robot's joints get one each)");
  return id;
}

}  // namespace

void SimClock::sleep_until(double t) {
  mjModel* m = world_.model();
  mjData* d = world_.data();
  const double until = t - 0.5 * m->opt.timestep;
  while (d->time < until) {
    for (auto& [id, hook] : hooks_) hook();
    world_.step();
  }
}

int SimClock::add_hook(std::function<void()> hook) {
  hooks_.emplace(next_id_, std::move(hook));
  return next_id_++;
}

SimArm::SimArm(World& world, SimClock& clock)
    : world_(world), clock_(clock), names_(world.spec().robot.joints) {
  const mjModel* m = world.model();
  const RobotSpec& robot = world.spec().robot;
  const auto n = static_cast<Eigen::Index>(names_.size());
  lower_.resize(n);
  upper_.resize(n);
  kv_over_kp_.resize(n);
  constexpr double kInf = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < n; ++i) {
    const int j = find(m, mjOBJ_JOINT, names_[i], "joint");
    const int a = find(m, mjOBJ_ACTUATOR, names_[i], "actuator");
    qpos_.push_back(m->jnt_qposadr[j]);
    dofs_.push_back(m->jnt_dofadr[j]);
    actuators_.push_back(a);
    // the scene carries the URDF's exact ranges (sim/scene.cc restores them after the import)
    lower_[i] = m->jnt_limited[j] ? m->jnt_range[2 * j] : -kInf;
    upper_[i] = m->jnt_limited[j] ? m->jnt_range[2 * j + 1] : kInf;
    // the servo: force = kp (ctrl - q) - kv qd, so ctrl = q* + kv/kp qd* tracks (q*, qd*)
    const double kp = m->actuator_gainprm[a * mjNGAIN];
    const double kv = -m->actuator_biasprm[a * mjNBIAS + 2];
    kv_over_kp_[i] = kp > 0 ? kv / kp : 0.0;
  }
  if (robot.tool == ToolKind::kSuction) {
    tool_kind_ = control::ToolKind::kSuction;
    suction_.emplace(world);
  } else if (robot.tool == ToolKind::kJaw) {
    tool_kind_ = control::ToolKind::kJaw;
    const int j = find(m, mjOBJ_JOINT, robot.gripper_joint, "gripper joint");
    jaw_qpos_ = m->jnt_qposadr[j];
    jaw_dof_ = m->jnt_dofadr[j];
    jaw_actuator_ = find(m, mjOBJ_ACTUATOR, robot.gripper_joint, "gripper actuator");
    jaw_lower_ = m->jnt_limited[j] ? m->jnt_range[2 * j] : -kInf;
    jaw_upper_ = m->jnt_limited[j] ? m->jnt_range[2 * j + 1] : kInf;
  }
  hook_ = clock_.add_hook([this] { before_step(); });
}

SimArm::~SimArm() { clock_.remove_hook(hook_); }

void SimArm::before_step() {
  // the arm's own controller: gravity and Coriolis compensation (the bias of the last step)
  mjData* d = world_.data();
  for (int dof : world_.robot_dofs()) d->qfrc_applied[dof] = d->qfrc_bias[dof];
  if (suction_) suction_->update();
}

void SimArm::on_enable() {
  // the servos hold where the arm is
  mjData* d = world_.data();
  for (std::size_t i = 0; i < actuators_.size(); ++i) {
    d->ctrl[actuators_[i]] = std::clamp(d->qpos[qpos_[i]], lower_[i], upper_[i]);
  }
}

control::JointState SimArm::on_read(control::ToolState& tool) {
  const mjData* d = world_.data();
  const auto n = static_cast<Eigen::Index>(names_.size());
  control::JointState s{d->time, Eigen::VectorXd(n), Eigen::VectorXd(n), Eigen::VectorXd(n)};
  for (Eigen::Index i = 0; i < n; ++i) {
    s.q[i] = d->qpos[qpos_[i]];
    s.qd[i] = d->qvel[dofs_[i]];
    s.effort[i] = d->actuator_force[actuators_[i]];
    if (!std::isfinite(s.q[i]) || !std::isfinite(s.qd[i])) {
      fault(names_[i] + ": encoder reads a non-finite value (the simulation diverged)");
    }
  }
  tool.kind = tool_kind_;
  if (suction_) {
    tool.vacuum = suction_->vacuum();
    tool.sealed = suction_->sealed();
  }
  if (jaw_qpos_ >= 0) {
    const RobotSpec& robot = world_.spec().robot;
    tool.jaw_position = d->qpos[jaw_qpos_];
    const bool still = std::abs(d->qvel[jaw_dof_]) < kGripStill;
    const bool short_of_stop = std::abs(tool.jaw_position - robot.gripper_closed) > kGripMargin;
    tool.gripping = jaw_closing_ && still && short_of_stop;
  }
  return s;
}

void SimArm::on_write(const control::ArmCommand& command) {
  mjData* d = world_.data();
  for (std::size_t i = 0; i < actuators_.size(); ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    const double ff = command.qd.size() ? kv_over_kp_[k] * command.qd[k] : 0.0;
    // never a target beyond the joint's limits
    d->ctrl[actuators_[i]] = std::clamp(command.q[k] + ff, lower_[k], upper_[k]);
  }
  if (suction_) suction_->set_vacuum(command.tool.vacuum);
  if (jaw_actuator_ >= 0) {
    const RobotSpec& robot = world_.spec().robot;
    using Jaw = control::ToolCommand::Jaw;
    const double target = command.tool.jaw == Jaw::kOpen     ? robot.gripper_open
                          : command.tool.jaw == Jaw::kClosed ? robot.gripper_closed
                                                             : command.tool.jaw_position;
    d->ctrl[jaw_actuator_] = std::clamp(target, jaw_lower_, jaw_upper_);
    jaw_closing_ = command.tool.jaw == Jaw::kClosed;
  }
}

}  // namespace twinpick::sim
