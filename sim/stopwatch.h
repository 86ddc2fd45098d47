// Wall-clock timing of job stages (reports only; simulated time is the World's).
#pragma once

#include <chrono>

namespace twinpick::sim {

using WallClock = std::chrono::steady_clock;

// Seconds of wall time since t0.
inline double seconds_since(WallClock::time_point t0) {
  return std::chrono::duration<double>(WallClock::now() - t0).count();
}

}  // namespace twinpick::sim
