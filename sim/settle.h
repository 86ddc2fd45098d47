// Settling: the parcels fall from their release poses and come to rest in clutter.
//
// Criterion: every parcel's linear speed < settle.linear_tol and angular speed <
// settle.angular_tol for settle.hold_time in a row, or settle.max_time (simulated) passes.
// While settling, the parcels' free joints carry a velocity damping (like air drag, time
// constant 0.25 s) that removes the endless rocking of soft box contacts; the arm is held at
// home. The result is the settled configuration with zero velocity: the settled state.
// It is cached per scene (MJCF + assets + release poses + settle parameters + MuJoCo version),
// so a cached and a fresh run give identical bytes downstream.
#pragma once

#include <string>

#include "sim/scenario.h"
#include "sim/world.h"

namespace twinpick::sim {

struct SettleReport {
  bool converged = false;  // the criterion held (false: max_time ran out)
  bool from_cache = false;
  double sim_time = 0.0;   // s simulated (from cache: as when it was computed)
  double wall_time = 0.0;  // s
  int steps = 0;
  double max_linear = 0.0;   // m/s at the end
  double max_angular = 0.0;  // rad/s at the end
  std::string cache_file;    // "" when caching is off or unavailable
};

// The cache directory: $TWINPICK_CACHE_DIR, else $XDG_CACHE_HOME/twinpick, else
// ~/.cache/twinpick, else "" (no cache).
std::string settle_cache_dir();

// Settles the world in place. With settings.cache and a cache dir, reads/writes
// <dir>/settle/<key>.qpos (written atomically; an unreadable entry is recomputed).
SettleReport settle(World& world, const Settle& settings, const std::string& cache_dir);

}  // namespace twinpick::sim
