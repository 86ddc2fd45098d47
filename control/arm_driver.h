// The driver seam: one small read/write contract that the simulated arm (sim::SimArm), an ideal
// kinematic arm (control::IdealArm) and a servo bus implement alike, so code above it never
// knows which it drives. It speaks only what real hardware speaks: encoders, the servos' own
// load, the tool's own switches; never ground truth.
//
// Lifecycle (enforced here, the same for every driver; misuse throws std::logic_error naming
// the call and the state):
//   kClosed --open()--> kOpen --enable()--> kEnabled --disable()--> kOpen --close()--> kClosed
//   open():    connect (port, model); nothing moves; read() works from here on.
//   enable():  servos on, holding the position they are at; write() works only in kEnabled.
//   read():    samples joints and tool once (one bus transaction); tool_state() is that sample.
//   write():   sets the targets that the servos track until the next write().
//   kFault / kEStop: entered by the driver (a servo error, the e-stop chain); the servos hold or
//   brake as the hardware does, write() throws, read() still works; disable() leaves them for
//   kOpen (an e-stop must be released first, or enable() throws again).
// Units: SI (rad or m, rad/s or m/s, N m or N), joints in joint_names() order.
#pragma once

#include <Eigen/Core>
#include <string>
#include <utility>
#include <vector>

namespace twinpick::control {

enum class ToolKind { kNone, kSuction, kJaw };

// What the tool should do: a suction tool reads `vacuum`, a jaw reads `jaw`.
struct ToolCommand {
  enum class Jaw { kOpen, kClosed, kPosition };
  bool vacuum = false;
  Jaw jaw = Jaw::kOpen;
  double jaw_position = 0.0;  // rad, the jaw target when jaw == kPosition
  // hold / let go, whichever tool it is: vacuum on + jaw closed, or vacuum off + jaw open
  static ToolCommand hold(bool on) { return {on, on ? Jaw::kClosed : Jaw::kOpen, 0.0}; }
};

// The tool's own sensing, as of the last read().
struct ToolState {
  ToolKind kind = ToolKind::kNone;
  bool vacuum = false;        // suction: the valve is open (as commanded)
  bool sealed = false;        // suction: the vacuum switch reports a seal
  bool gripping = false;      // jaw: commanded closed and stopped short of its closed stop
  double jaw_position = 0.0;  // jaw: its encoder, rad
  bool holding() const { return sealed || gripping; }
};

struct JointState {
  double t = 0.0;          // s, on the driver's Clock
  Eigen::VectorXd q;       // position (n)
  Eigen::VectorXd qd;      // velocity (n)
  Eigen::VectorXd effort;  // the servos' own torque or force (n; empty if the bus has none)
};

struct ArmCommand {
  Eigen::VectorXd q;   // position targets (n); drivers clamp them into the joint limits
  Eigen::VectorXd qd;  // velocity feed-forward (n, or empty for none)
  ToolCommand tool;
};

enum class DriverState { kClosed, kOpen, kEnabled, kFault, kEStop };
const char* to_string(DriverState s);

struct DriverStatus {
  DriverState state = DriverState::kClosed;
  std::string message;  // kFault / kEStop: which joint or servo and why
  bool ok() const { return state != DriverState::kFault && state != DriverState::kEStop; }
};

class ArmDriver {
 public:
  virtual ~ArmDriver() = default;
  virtual const std::vector<std::string>& joint_names() const = 0;
  virtual ToolKind tool_kind() const = 0;

  void open();
  void enable();
  // Throws std::logic_error when closed.
  JointState read();
  const ToolState& tool_state() const { return tool_; }
  // Throws std::logic_error unless enabled, std::invalid_argument for a command of the wrong
  // size or with a non-finite entry (naming the joint).
  void write(const ArmCommand& command);
  void disable();
  void close();
  const DriverStatus& status() const { return status_; }

 protected:
  virtual void on_open() {}
  virtual void on_enable() {}  // servos on, holding the current position
  virtual JointState on_read(ToolState& tool) = 0;
  virtual void on_write(const ArmCommand& command) = 0;
  virtual void on_disable() {}
  virtual void on_close() {}
  // A driver reports a fault (joint or servo and cause) or an e-stop; clear_estop() on release.
  void fault(std::string message) { status_ = {DriverState::kFault, std::move(message)}; }
  void estop(std::string message);
  void clear_estop() { estop_latched_ = false; }

 private:
  void transition(const char* call, DriverState from, DriverState to, void (ArmDriver::*hook)());
  DriverStatus status_;
  ToolState tool_;
  bool estop_latched_ = false;
};

// Time as the driver sees it: wall time on hardware, simulated time in simulation.
class Clock {
 public:
  virtual ~Clock() = default;
  virtual double now() = 0;                // s
  virtual void sleep_until(double t) = 0;  // returns at once if t <= now()
};

}  // namespace twinpick::control
