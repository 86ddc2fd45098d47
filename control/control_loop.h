// A fixed-rate control loop over the driver seam: every period, sleep until the tick on the
// Clock, read() the arm, ask the controller, write() its command. On hardware the Clock is wall
// time (WallClock); in simulation sleeping advances physics, so the same loop runs in lockstep.
#pragma once

#include <atomic>
#include <functional>
#include <limits>

#include "control/arm_driver.h"

namespace twinpick::control {

// The controller: the state just read at time t (s) in, the command for this tick out.
using Controller =
    std::function<ArmCommand(double t, const JointState& joints, const ToolState& tool)>;

struct LoopStats {
  long ticks = 0;              // controller updates written
  long overruns = 0;           // ticks whose read-update-write ended after the next tick was due
  long missed_ticks = 0;       // ticks skipped after an overrun (the loop never runs to catch up)
  double max_lateness = 0.0;   // s, largest wake-up time after its tick
  double mean_lateness = 0.0;  // s
  double max_work = 0.0;       // s, longest read + update + write
};

enum class LoopEnd { kDuration, kStopRequested, kFault, kEStop };
const char* to_string(LoopEnd end);

struct LoopResult {
  LoopEnd end = LoopEnd::kDuration;
  DriverStatus status;      // the driver's status when the loop ended
  JointState last_state;    // the last state read
  ArmCommand last_command;  // the last command written (what the servos still hold)
  LoopStats stats;
};

class ControlLoop {
 public:
  // period: s (default 500 Hz). Throws std::invalid_argument for a period that is not positive.
  ControlLoop(ArmDriver& driver, Clock& clock, double period = 0.002);

  // Runs ticks at t0 + k * period (t0 = clock.now() at the call) for `duration` s, or until
  // request_stop(), or until the driver reports a fault or an e-stop. Throws std::logic_error
  // if the driver is not enabled. Exceptions from the controller or the driver propagate.
  //
  // Stopping is safe: the loop writes nothing more, so the servos keep the last command written
  // (a fault or an e-stop found on read() stops the tick before the controller runs). It does
  // not disable the driver: that is the caller's decision.
  LoopResult run(const Controller& controller,
                 double duration = std::numeric_limits<double>::infinity());

  // Ends run() after the current tick; safe to call from the controller or another thread.
  void request_stop() { stop_ = true; }
  double period() const { return period_; }

 private:
  ArmDriver& driver_;
  Clock& clock_;
  double period_;
  std::atomic<bool> stop_{false};
};

// Wall time (std::chrono::steady_clock), seconds since construction: the hardware Clock.
class WallClock : public Clock {
 public:
  WallClock();
  double now() override;
  void sleep_until(double t) override;

 private:
  double origin_;  // steady_clock seconds at construction
};

}  // namespace twinpick::control
