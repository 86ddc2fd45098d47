// Scenario and world fixtures for sim tests (header-only: the support library stays free of sim).
#pragma once

#include <string>

#include "sim/scenario.h"
#include "sim/scene.h"
#include "sim/world.h"

namespace twinpick::testing {

// The default scenario with small cameras (fast renders), a given parcel count and seed.
inline sim::Scenario small_scenario(int parcels, std::uint64_t seed = 1, int width = 320,
                                    int height = 180) {
  sim::Scenario s = sim::default_scenario();
  s.seed = seed;
  s.parcels.count = parcels;
  s.parcels.settle.cache = false;
  for (auto& c : s.cameras) {
    c.width = width;
    c.height = height;
  }
  return s;
}

// `parcels` parcels of `size`, dropped flat from 1-2 cm and at least `min_gap` apart, seen at
// 1280x720: every top face whole and alone, for tests of how a face's outline is found.
inline sim::Scenario flat_parcels(int parcels, std::uint64_t seed, const sim::ParcelSize& size, double min_gap) {
  sim::Scenario s = small_scenario(parcels, seed, 1280, 720);
  s.parcels.size = size;
  s.parcels.drop.min_gap = min_gap;
  s.parcels.drop.tilt_max_deg = 0.0;
  s.parcels.drop.height = {0.01, 0.02};
  return s;
}

// Inserts extra MJCF into the scene's worldbody and asset sections (test-only props).
inline sim::SceneSpec with_world_xml(sim::SceneSpec spec, const std::string& xml,
                                     const std::string& asset_xml = "") {
  spec.mjcf.insert(spec.mjcf.rfind("  </worldbody>"), xml);
  if (!asset_xml.empty()) spec.mjcf.insert(spec.mjcf.find("  </asset>"), asset_xml);
  return spec;
}

}  // namespace twinpick::testing
