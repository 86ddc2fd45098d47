#include "control/arm_driver.h"

#include <cmath>
#include <stdexcept>

namespace twinpick::control {

const char* to_string(DriverState s) {
  switch (s) {
    case DriverState::kClosed:
      return "closed";
    case DriverState::kOpen:
      return "open (disabled)";
    case DriverState::kEnabled:
      return "enabled";
    case DriverState::kFault:
      return "in fault";
    case DriverState::kEStop:
      return "e-stopped";
  }
  return "?";
}

namespace {

std::logic_error misuse(const char* call, const char* need, const DriverStatus& status) {
  std::string what = std::string("ArmDriver::") + call + " needs a driver that is " + need +
                     "; it is " + to_string(status.state);
  if (!status.message.empty()) what += " (" + status.message + ")";
  return std::logic_error(what);
}

}  // namespace

void ArmDriver::transition(const char* call, DriverState from, DriverState to,
                           void (ArmDriver::*hook)()) {
  if (status_.state != from) throw misuse(call, to_string(from), status_);
  (this->*hook)();
  status_ = {to, ""};
}

void ArmDriver::open() {
  transition("open()", DriverState::kClosed, DriverState::kOpen, &ArmDriver::on_open);
}

void ArmDriver::estop(std::string message) {
  status_ = {DriverState::kEStop, std::move(message)};
  estop_latched_ = true;
}

void ArmDriver::enable() {
  if (estop_latched_ || status_.state == DriverState::kEStop) {
    throw std::logic_error("ArmDriver::enable(): the e-stop is pressed (" + status_.message +
                           "); release it first");
  }
  transition("enable()", DriverState::kOpen, DriverState::kEnabled, &ArmDriver::on_enable);
}

JointState ArmDriver::read() {
  if (status_.state == DriverState::kClosed) throw misuse("read()", "open", status_);
  return on_read(tool_);
}

void ArmDriver::write(const ArmCommand& command) {
  if (status_.state != DriverState::kEnabled) throw misuse("write()", "enabled", status_);
  const auto& names = joint_names();
  const auto n = static_cast<Eigen::Index>(names.size());
  auto check = [&](const Eigen::VectorXd& v, const char* what, bool may_be_empty) {
    if (v.size() == n || (may_be_empty && v.size() == 0)) {
      for (Eigen::Index i = 0; i < n && v.size(); ++i) {
        if (!std::isfinite(v[i])) {
          throw std::invalid_argument("ArmDriver::write(): " + std::string(what) + "[" +
                                      std::to_string(i) + "] (" + names[i] + ") is not finite");
        }
      }
      return;
    }
    std::string list;
    for (const auto& j : names) list += (list.empty() ? "" : ", ") + j;
    throw std::invalid_argument("ArmDriver::write(): command." + std::string(what) + " has " +
                                std::to_string(v.size()) + " entries, the arm has " +
                                std::to_string(n) + " joints (" + list + ")" +
                                (may_be_empty ? "; leave it empty for none" : ""));
  };
  check(command.q, "q", false);
  check(command.qd, "qd", true);
  if (!std::isfinite(command.tool.jaw_position)) {
    throw std::invalid_argument("ArmDriver::write(): command.tool.jaw_position is not finite");
  }
  on_write(command);
}

void ArmDriver::disable() {
  const DriverState s = status_.state;
  if (s == DriverState::kClosed || s == DriverState::kOpen) {
    throw misuse("disable()", "enabled, in fault or e-stopped", status_);
  }
  on_disable();
  if (s == DriverState::kEStop) {
    status_.state = DriverState::kOpen;  // keeps the e-stop's message until enable()
  } else {
    status_ = {DriverState::kOpen, ""};
  }
}

void ArmDriver::close() {
  if (status_.state == DriverState::kEnabled) throw misuse("close()", "disabled", status_);
  if (status_.state == DriverState::kClosed) throw misuse("close()", "open", status_);
  on_close();
  status_ = {DriverState::kClosed, ""};
}

}  // namespace twinpick::control
