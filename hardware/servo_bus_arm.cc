#include "hardware/servo_bus_arm.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "hardware/dynamixel.h"
#include "hardware/feetech.h"

namespace twinpick::hardware {

const char* to_string(SafeState s) {
  switch (s) {
    case SafeState::kHold:
      return "hold";
    case SafeState::kTorqueOff:
      return "torque off";
  }
  return "?";
}

namespace {

std::string rad(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f rad", v);
  return buf;
}

void check_options(const ServoBusArmOptions& o) {
  auto positive = [](double v, const char* name) {
    if (!(v > 0) || !std::isfinite(v)) {
      throw std::invalid_argument(std::string("ServoBusArm: options.") + name + " must be > 0");
    }
  };
  positive(o.period, "period");
  positive(o.max_velocity, "max_velocity");
  positive(o.jaw_max_velocity, "jaw_max_velocity");
  positive(o.full_load_torque, "full_load_torque");
  if (o.telemetry_every < 1) {
    throw std::invalid_argument("ServoBusArm: options.telemetry_every must be >= 1");
  }
  if (o.max_following_error < 0 || o.following_error_reads < 1) {
    throw std::invalid_argument(
        "ServoBusArm: options.max_following_error must be >= 0 (0: off) and "
        "following_error_reads >= 1");
  }
  if (o.bus.retries < 0) throw std::invalid_argument("ServoBusArm: options.bus.retries < 0");
}

}  // namespace

ServoBusArm::ServoBusArm(ServoCalibration calibration, PortFactory connect, control::Clock& clock,
                         ServoBusArmOptions options)
    : calibration_(std::move(calibration)),
      connect_(std::move(connect)),
      clock_(clock),
      options_(std::move(options)),
      regs_(servo_registers(calibration_.protocol)) {
  validate(calibration_, "ServoBusArm calibration");
  check_options(options_);
  if (!connect_) throw std::invalid_argument("ServoBusArm: no port to connect to");
  names_ = calibration_.joint_names();
  ids_ = calibration_.ids();
  const size_t m = ids_.size();
  q_.assign(m, 0.0);
  qd_.assign(m, 0.0);
  load_.assign(m, 0.0);
  telemetry_.resize(m);
  for (size_t k = 0; k < m; ++k) {
    telemetry_[k].id = ids_[k];
    telemetry_[k].joint = servo_calibration(k).name;
  }
  goal_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(names_.size()));
  following_.assign(names_.size(), 0);
}

ServoBusArm::ServoBusArm(ServoCalibration calibration, SerialConfig serial, control::Clock& clock,
                         ServoBusArmOptions options)
    : ServoBusArm(
          std::move(calibration),
          [serial] { return std::unique_ptr<BytePort>(new SerialPort(serial)); }, clock,
          std::move(options)) {}

ServoBusArm::~ServoBusArm() = default;

const JointCalibration& ServoBusArm::servo_calibration(size_t k) const {
  return k < calibration_.joints.size() ? calibration_.joints[k] : *calibration_.gripper;
}

std::string ServoBusArm::where(size_t k) const {
  return "servo " + std::to_string(ids_[k]) + " (" + servo_calibration(k).name + ")";
}

void ServoBusArm::on_open() {
  bus_ = std::make_unique<ServoBus>(connect_(), calibration_.protocol, options_.bus);
  try {
    const std::string bus_name =
        bus_->port().name() + " (" + protocol_file_name(calibration_.protocol) + ")";
    for (size_t k = 0; k < ids_.size(); ++k) {
      const PingResult p = bus_->ping(ids_[k]);
      // a servo error bit still proves the servo is there
      if (!p.ok() && p.error != BusError::kServoError) {
        throw std::runtime_error("ServoBusArm: " + where(k) + " does not answer PING on " +
                                 bus_name + ": " + describe(p) +
                                 " (is it powered, on this bus, at this baud rate and id?)");
      }
    }
    // position control; the mode is EEPROM and changes only with the torque off
    for (size_t k = 0; k < ids_.size(); ++k) {
      const uint8_t id = ids_[k];
      const ValueResult mode = bus_->read_register(id, regs_.operating_mode);
      if (!mode.ok() && mode.error != BusError::kServoError) {
        throw std::runtime_error("ServoBusArm: " + where(k) + ": cannot read " +
                                 regs_.operating_mode.name + ": " + describe(mode));
      }
      if (mode.value == regs_.position_mode) continue;
      std::vector<BusResult> steps;
      steps.push_back(bus_->write_register(id, regs_.torque_enable, 0));
      if (regs_.eeprom_lock) steps.push_back(bus_->write_register(id, *regs_.eeprom_lock, 0));
      steps.push_back(bus_->write_register(id, regs_.operating_mode, regs_.position_mode));
      if (regs_.eeprom_lock) steps.push_back(bus_->write_register(id, *regs_.eeprom_lock, 1));
      for (const BusResult& r : steps) {
        if (!r.ok()) {
          throw std::runtime_error("ServoBusArm: " + where(k) +
                                   ": cannot switch to position mode: " + describe(r));
        }
      }
    }
    // error bits do not stop open(): read() reports them, enable() refuses them
    std::vector<Problem> problems = sample(true);
    problems.erase(
        std::remove_if(problems.begin(), problems.end(),
                       [](const Problem& p) { return p.error == BusError::kServoError; }),
        problems.end());
    if (!problems.empty()) throw std::runtime_error("ServoBusArm: " + join(problems));
  } catch (...) {
    bus_.reset();
    throw;
  }
  reads_ = 0;
}

void ServoBusArm::on_close() { bus_.reset(); }

std::string ServoBusArm::cause(size_t k, const ReadResult& r) {
  std::string attempts = r.attempts > 1 ? " after " + std::to_string(r.attempts) + " attempts" : "";
  switch (r.error) {
    case BusError::kTimeout:
      return "no reply (" + r.detail + ")" + attempts;
    case BusError::kChecksum:
      return "checksum error (" + r.detail + ")" + attempts;
    case BusError::kServoError: {
      if (is_feetech(calibration_.protocol)) return feetech::describe_status_error(r.servo_error);
      // the alert bit says there is a hardware error; the register says which
      if (!(r.servo_error & dynamixel::kAlertBit) || !regs_.hardware_error) {
        return dynamixel::describe_status_error(r.servo_error);
      }
      // (that read's status packet carries the alert too, with valid data)
      const Register& reg = *regs_.hardware_error;
      const ReadResult h = bus_->read(ids_[k], reg.address, reg.size);
      const bool valid = (h.ok() || h.error == BusError::kServoError) && h.data.size() == reg.size;
      std::string s = valid ? "hardware error " + dynamixel::describe_hardware_error(h.data[0])
                            : "alert (Hardware Error Status unreadable: " + describe(h) + ")";
      if (r.servo_error & 0x7F) {
        s += ", " + dynamixel::describe_status_error(r.servo_error & 0x7F);
      }
      return s;
    }
    default:
      return std::string(to_string(r.error)) + (r.detail.empty() ? "" : " (" + r.detail + ")") +
             attempts;
  }
}

std::string ServoBusArm::join(const std::vector<Problem>& problems) {
  std::string all;
  for (const auto& p : problems) all += (all.empty() ? "" : "; ") + p.text;
  return all;
}

std::vector<ServoBusArm::Problem> ServoBusArm::sample(bool telemetry) {
  const uint16_t address = telemetry ? regs_.slow_address : regs_.fast_address;
  const uint16_t length = telemetry ? regs_.slow_length : regs_.fast_length;
  const std::vector<ReadResult> results = bus_->sync_read(address, length, ids_);
  std::vector<Problem> problems;
  for (size_t k = 0; k < ids_.size(); ++k) {
    const ReadResult& r = results[k];
    const bool data = (r.ok() || r.error == BusError::kServoError) && r.data.size() == length;
    if (!r.ok()) problems.push_back({k, r.error, where(k) + ": " + cause(k, r)});
    if (!data) continue;
    const JointCalibration& c = servo_calibration(k);
    auto value = [&](const Register& reg) {
      return static_cast<double>(bus_->decode(reg, r.data, reg.address - address));
    };
    q_[k] = c.to_radians(value(regs_.present_position));
    qd_[k] = c.direction * value(regs_.present_speed) * regs_.speed_unit / c.ticks_per_radian;
    load_[k] = c.direction * value(regs_.present_load) * regs_.load_unit;
    telemetry_[k].load = load_[k];
    if (telemetry) {
      telemetry_[k].voltage = value(regs_.present_voltage) * regs_.voltage_unit;
      telemetry_[k].temperature = value(regs_.present_temperature);
    }
  }
  return problems;
}

void ServoBusArm::write_goals(const Eigen::VectorXd& goal, double jaw_goal) {
  std::vector<SyncWriteEntry> entries;
  for (size_t k = 0; k < calibration_.joints.size(); ++k) {
    const JointCalibration& c = calibration_.joints[k];
    // the last line of defence: whatever the caller did, never a goal outside the range
    const int ticks = c.to_ticks(c.clamp(goal[static_cast<Eigen::Index>(k)]));
    entries.push_back({ids_[k], bus_->encode(regs_.goal_position, ticks)});
  }
  if (calibration_.gripper) {
    const GripperCalibration& g = *calibration_.gripper;
    entries.push_back(
        {ids_.back(), bus_->encode(regs_.goal_position, g.to_ticks(g.clamp(jaw_goal)))});
  }
  bus_->sync_write(regs_.goal_position.address, regs_.goal_position.size, entries);
  goal_ = goal;
  jaw_goal_ = jaw_goal;
}

void ServoBusArm::torque_all(bool on) {
  // broadcast: one packet, no answers
  bus_->write(kBroadcastId, regs_.torque_enable.address, bus_->encode(regs_.torque_enable, on));
}

void ServoBusArm::enter_safe_state(SafeState s) {
  if (!bus_) return;
  try {
    if (s == SafeState::kTorqueOff) {
      torque_all(false);
      return;
    }
    // hold: every servo told to stay where it was last seen
    Eigen::VectorXd hold(goal_.size());
    for (Eigen::Index i = 0; i < hold.size(); ++i) {
      hold[i] = calibration_.joints[static_cast<size_t>(i)].clamp(q_[static_cast<size_t>(i)]);
    }
    const double jaw = calibration_.gripper ? calibration_.gripper->clamp(q_.back()) : 0.0;
    write_goals(hold, jaw);
  } catch (const PortError&) {
    // the port is gone: nothing more can be sent; the fault message says why
  }
}

void ServoBusArm::on_enable() {
  const auto problems = sample(true);
  if (!problems.empty()) throw std::runtime_error("ServoBusArm::enable(): " + join(problems));
  Eigen::VectorXd hold(goal_.size());
  for (size_t k = 0; k < calibration_.joints.size(); ++k) {
    const JointCalibration& c = calibration_.joints[k];
    const double q = q_[k];
    if (q < c.min - options_.enable_tolerance || q > c.max + options_.enable_tolerance) {
      throw std::runtime_error("ServoBusArm::enable(): joint " + c.name + " (servo " +
                               std::to_string(c.id) + ") is at " + rad(q) +
                               ", outside its calibrated range [" + rad(c.min) + ", " + rad(c.max) +
                               "]; move it back by hand (the torque is off)");
    }
    hold[static_cast<Eigen::Index>(k)] = c.clamp(q);
  }
  const double jaw = calibration_.gripper ? calibration_.gripper->clamp(q_.back()) : 0.0;
  // the goal first: with the torque on a servo heads for whatever goal it holds
  write_goals(hold, jaw);
  for (size_t k = 0; k < ids_.size(); ++k) {
    const BusResult r = bus_->write_register(ids_[k], regs_.torque_enable, 1);
    if (!r.ok()) {
      torque_all(false);
      throw std::runtime_error("ServoBusArm::enable(): " + where(k) +
                               ": torque on failed: " + describe(r));
    }
  }
  jaw_closing_ = false;
  std::fill(following_.begin(), following_.end(), 0);
}

void ServoBusArm::on_disable() {
  if (bus_) torque_all(false);
}

control::JointState ServoBusArm::on_read(control::ToolState& tool) {
  // the e-stop first: it overrides everything
  if (options_.estop_pressed) {
    if (options_.estop_pressed()) {
      // pressed: e-stopped, whatever the state (also after a disable() while it is pressed)
      if (status().state != control::DriverState::kEStop) {
        const bool powered = status().state == control::DriverState::kEnabled ||
                             status().state == control::DriverState::kFault;
        estop("e-stop pressed (servos: " + std::string(to_string(options_.estop_state)) + ")");
        if (powered) enter_safe_state(options_.estop_state);
      }
      estop_active_ = true;
    } else if (estop_active_) {
      estop_active_ = false;
      clear_estop();
    }
  }

  const bool telemetry = reads_ % options_.telemetry_every == 0;
  ++reads_;
  std::vector<Problem> problems;
  try {
    problems = sample(telemetry);
  } catch (const PortError& e) {
    problems.push_back({0, BusError::kTimeout, std::string("port: ") + e.what()});
  }
  if (!problems.empty() && status().ok()) {
    fault(join(problems) + " (servos: " + to_string(options_.fault_state) + ")");
    enter_safe_state(options_.fault_state);
  }
  // a servo that no longer follows its goal: stuck, blocked or unpowered
  if (status().state == control::DriverState::kEnabled && options_.max_following_error > 0) {
    for (size_t k = 0; k < calibration_.joints.size(); ++k) {
      const double error = goal_[static_cast<Eigen::Index>(k)] - q_[k];
      following_[k] = std::abs(error) > options_.max_following_error ? following_[k] + 1 : 0;
      if (following_[k] >= options_.following_error_reads) {
        fault(where(k) + ": following error " + rad(std::abs(error)) + " for " +
              std::to_string(following_[k]) +
              " reads (stuck or blocked?) (servos: " + to_string(options_.fault_state) + ")");
        enter_safe_state(options_.fault_state);
        break;
      }
    }
  }

  const auto n = static_cast<Eigen::Index>(names_.size());
  control::JointState s{clock_.now(), Eigen::VectorXd(n), Eigen::VectorXd(n), Eigen::VectorXd(n)};
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto k = static_cast<size_t>(i);
    s.q[i] = q_[k];
    s.qd[i] = qd_[k];
    s.effort[i] = load_[k] * options_.full_load_torque;
  }
  tool = control::ToolState{};
  tool.kind = tool_kind();
  if (calibration_.gripper) {
    const GripperCalibration& g = *calibration_.gripper;
    const size_t k = ids_.size() - 1;
    tool.jaw_position = q_[k];
    const bool still = std::abs(qd_[k]) < options_.grip_still;
    const bool short_of_closed = std::abs(q_[k] - g.closed) > options_.grip_margin;
    // judged once the (velocity-limited) goal has reached closed: before that a jaw that has
    // not started to move, its load rising with the goal, looks like one stopped on an object
    const bool goal_closed = std::abs(jaw_goal_ - g.clamp(g.closed)) < 1e-3;
    tool.gripping = jaw_closing_ && goal_closed && still && short_of_closed && std::abs(load_[k]) >= g.grip_load;
  }
  return s;
}

void ServoBusArm::on_write(const control::ArmCommand& command) {
  Eigen::VectorXd goal(goal_.size());
  const double step = options_.max_velocity * options_.period;
  for (size_t k = 0; k < calibration_.joints.size(); ++k) {
    const auto i = static_cast<Eigen::Index>(k);
    const JointCalibration& c = calibration_.joints[k];
    const double target = c.clamp(command.q[i]);
    goal[i] = c.clamp(goal_[i] + std::clamp(target - goal_[i], -step, step));
  }
  double jaw = jaw_goal_;
  if (calibration_.gripper) {
    const GripperCalibration& g = *calibration_.gripper;
    using Jaw = control::ToolCommand::Jaw;
    const double target = g.clamp(command.tool.jaw == Jaw::kOpen     ? g.open
                                  : command.tool.jaw == Jaw::kClosed ? g.closed
                                                                     : command.tool.jaw_position);
    const double jaw_step = options_.jaw_max_velocity * options_.period;
    jaw = g.clamp(jaw_goal_ + std::clamp(target - jaw_goal_, -jaw_step, jaw_step));
    jaw_closing_ = command.tool.jaw == Jaw::kClosed;
  }
  try {
    write_goals(goal, jaw);
  } catch (const PortError& e) {
    fault(std::string("port: ") + e.what());
  }
}

}  // namespace twinpick::hardware
