#include "control/control_loop.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <thread>

namespace twinpick::control {

const char* to_string(LoopEnd end) {
  switch (end) {
    case LoopEnd::kDuration:
      return "duration elapsed";
    case LoopEnd::kStopRequested:
      return "stop requested";
    case LoopEnd::kFault:
      return "driver fault";
    case LoopEnd::kEStop:
      return "e-stop";
  }
  return "?";
}

ControlLoop::ControlLoop(ArmDriver& driver, Clock& clock, double period)
    : driver_(driver), clock_(clock), period_(period) {
  if (!(period > 0.0) || !std::isfinite(period)) {
    throw std::invalid_argument("ControlLoop: the period must be positive and finite, got " +
                                std::to_string(period) + " s");
  }
}

LoopResult ControlLoop::run(const Controller& controller, double duration) {
  if (driver_.status().state != DriverState::kEnabled) {
    throw std::logic_error(std::string("ControlLoop::run(): the driver must be enabled; it is ") +
                           to_string(driver_.status().state));
  }
  stop_ = false;
  LoopResult r;
  const double t0 = clock_.now();
  // ticks k = 0 .. last (a tick within a millionth of a period of the end still runs)
  const double ticks = duration / period_;
  const long last = std::isfinite(ticks) ? static_cast<long>(std::floor(ticks + 1e-6)) - 1
                                         : std::numeric_limits<long>::max();
  double lateness_sum = 0.0;
  auto end = [&](LoopEnd why) {
    r.end = why;
    r.status = driver_.status();
    if (r.stats.ticks > 0) r.stats.mean_lateness = lateness_sum / r.stats.ticks;
    return r;
  };
  auto fault_end = [&]() -> std::optional<LoopEnd> {
    const DriverState s = driver_.status().state;
    if (s == DriverState::kFault) return LoopEnd::kFault;
    if (s == DriverState::kEStop) return LoopEnd::kEStop;
    return std::nullopt;
  };
  for (long k = 0; k <= last; ++k) {
    if (stop_) return end(LoopEnd::kStopRequested);
    const double tick = t0 + static_cast<double>(k) * period_;
    clock_.sleep_until(tick);
    const double woke = clock_.now();
    r.last_state = driver_.read();
    if (const auto why = fault_end()) return end(*why);
    const ArmCommand command = controller(r.last_state.t, r.last_state, driver_.tool_state());
    if (const auto why = fault_end()) return end(*why);
    driver_.write(command);
    r.last_command = command;
    ++r.stats.ticks;
    const double lateness = std::max(0.0, woke - tick);
    const double done = clock_.now();
    lateness_sum += lateness;
    r.stats.max_lateness = std::max(r.stats.max_lateness, lateness);
    r.stats.max_work = std::max(r.stats.max_work, done - woke);
    // an overrun: the next tick is already due; go on with the first tick still ahead
    if (done > tick + period_) {
      ++r.stats.overruns;
      const auto next = static_cast<long>(std::ceil((done - t0) / period_));
      r.stats.missed_ticks += next - k - 1;
      k = next - 1;
    }
  }
  return end(LoopEnd::kDuration);
}

WallClock::WallClock()
    : origin_(std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
                  .count()) {}

double WallClock::now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
             .count() -
         origin_;
}

void WallClock::sleep_until(double t) {
  const double dt = t - now();
  if (dt > 0) std::this_thread::sleep_for(std::chrono::duration<double>(dt));
}

}  // namespace twinpick::control
