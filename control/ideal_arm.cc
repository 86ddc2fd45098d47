#include "control/ideal_arm.h"

#include <cmath>
#include <stdexcept>

namespace twinpick::control {

void ManualClock::sleep_until(double t) {
  if (t > t_) t_ = t;
}

IdealArm::IdealArm(const Chain& chain, const Eigen::VectorXd& q0, Clock& clock, Options options)
    : names_(chain.joint_names()),
      lower_(chain.lower()),
      upper_(chain.upper()),
      clock_(clock),
      options_(options),
      q_(q0),
      qd_(Eigen::VectorXd::Zero(chain.dof())) {
  if (q0.size() != chain.dof()) {
    throw std::invalid_argument("IdealArm: q0 has " + std::to_string(q0.size()) +
                                " entries, the chain " + chain.source() + " has " +
                                std::to_string(chain.dof()) + " joints");
  }
  q_ = q_.cwiseMax(lower_).cwiseMin(upper_);
  goal_ = q_;
  t_moved_ = clock_.now();
}

void IdealArm::follow() {
  if (options_.lag <= 0.0) return;
  // the first-order lag's exact step from t_moved_ to now, toward the last goal
  const double t = clock_.now();
  q_ = goal_ + (q_ - goal_) * std::exp(-(t - t_moved_) / options_.lag);
  qd_ = (goal_ - q_) / options_.lag;
  t_moved_ = t;
}

// servos on (or off): holding where they are
void IdealArm::on_enable() {
  follow();
  goal_ = q_;
  qd_.setZero();
}

JointState IdealArm::on_read(ToolState& tool) {
  follow();
  tool.kind = options_.tool;
  tool.vacuum = options_.tool == ToolKind::kSuction && tool_command_.vacuum;
  tool.sealed = tool.vacuum && options_.object_at_tool;
  if (options_.tool == ToolKind::kJaw) {
    const ToolCommand::Jaw jaw = tool_command_.jaw;
    double target = jaw == ToolCommand::Jaw::kOpen     ? options_.jaw_open
                    : jaw == ToolCommand::Jaw::kClosed ? options_.jaw_closed
                                                       : tool_command_.jaw_position;
    // closing onto the object stops the jaw on it
    const bool closing = (target - options_.object_jaw_position) *
                             (options_.jaw_open - options_.object_jaw_position) <
                         0;
    if (options_.object_at_tool && closing) target = options_.object_jaw_position;
    tool.jaw_position = target;
    const bool on_object = jaw == ToolCommand::Jaw::kClosed && options_.object_at_tool;
    closed_reads_ = on_object ? closed_reads_ + 1 : 0;
    tool.gripping = on_object && (closed_reads_ == 1 || closed_reads_ > 1 + options_.grip_bounce_reads);
  }
  return {clock_.now(), q_, qd_, Eigen::VectorXd()};
}

void IdealArm::on_write(const ArmCommand& command) {
  tool_command_ = command.tool;
  if (options_.lag > 0.0) {
    follow();  // (up to now under the old goal first)
    goal_ = command.q.cwiseMax(lower_).cwiseMin(upper_);
    return;
  }
  q_ = command.q.cwiseMax(lower_).cwiseMin(upper_);
  if (command.qd.size() == 0) {
    qd_.setZero();
  } else {
    // no velocity at a limit the position was clamped to
    for (Eigen::Index i = 0; i < q_.size(); ++i)
      qd_[i] = q_[i] == command.q[i] ? command.qd[i] : 0.0;
  }
}

}  // namespace twinpick::control
