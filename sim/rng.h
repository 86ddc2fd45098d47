// Deterministic random numbers for scene generation: the same seed gives the same draws with
// any standard library (std:: distributions are implementation-defined, so they are not used).
#pragma once

#include <cmath>
#include <cstdint>
#include <random>

namespace twinpick::sim {

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(seed) {}
  // a child stream for one purpose ("parcels", "lights", ...), independent of draw order
  Rng fork(std::uint64_t salt) const {
    std::mt19937_64 copy = engine_;
    return Rng(copy() ^ (salt * 0x9E3779B97F4A7C15ull));
  }
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }  // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  int index(int n) { return static_cast<int>(uniform() * n) % n; }  // [0, n)
  double normal() {                                                 // Box-Muller
    const double u1 = 1.0 - uniform();
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  std::mt19937_64 engine_;
};

}  // namespace twinpick::sim
