// The second paper's motion-ranging experiment in simulation (Song 2024, Table 2): the improved
// method keeps every distance and diameter error at or below 1 % at the experiment's own
// resolution (1280x720), and the paper-faithful method runs on the same frames.
#include "sim/motion_stereo_experiment.h"

#include <catch2/catch.hpp>
#include <string>

namespace twinpick::sim {

TEST_CASE("paper's Table 2 is copied as data", "[motion_stereo]") {
  const auto& t = paper_motion_stereo_table();
  REQUIRE(t.size() == 10);
  CHECK(t.front().distance_mm == 100);
  CHECK(t.back().distance_mm == 190);
  CHECK(t[5].calc_distance_mm == 153.22);
  CHECK(t[5].distance_error_pct == 1.66);
  CHECK(t[1].distance_error_pct == 10.45);
  CHECK(t[9].diameter_error_pct == 0.45);
  CHECK(t[6].diameter_error_pct == 4.23);
}

TEST_CASE("motion-stereo experiment: improved method within 1 % at every distance",
          "[motion_stereo][slow]") {
  MotionStereoExperimentOptions o;  // the configuration the README reports
  o.faithful_sgbm = false;          // SGBM adds a column, not frames: the improved rows are equal
  const MotionStereoReport r = run_motion_stereo_experiment(o);
  REQUIRE(r.rows.size() == 10);
  REQUIRE(r.methods.size() == 2);
  REQUIRE(r.methods.back() == "improved");
  CHECK(r.camera.size.width == 1280);
  CHECK(r.camera.size.height == 720);
  const int improved = 1;
  for (const auto& row : r.rows) {
    INFO("distance " << row.distance_mm << " mm");
    REQUIRE(row.has_paper);
    const auto& faithful = row.methods[0];
    const auto& m = row.methods[improved];
    REQUIRE(faithful.ok);  // the paper's method measures every row too (its errors are reported)
    REQUIRE(m.ok);
    CHECK(m.pairs == 6);  // every pair of the 4 frames
    CHECK(m.distance_error_pct <= 1.0);
    CHECK(m.diameter_error_pct <= 1.0);
  }
  CHECK(r.max_distance_error_pct(improved) <= 1.0);
  CHECK(r.max_diameter_error_pct(improved) <= 1.0);

  const std::string md = motion_stereo_table_markdown(r);
  CHECK(md.find("| distance mm | paper z | paper D |") != std::string::npos);
  CHECK(md.find("| 190 | 198.45 (4.85") != std::string::npos);
  CHECK(md.find("improved z") != std::string::npos);
}

}  // namespace twinpick::sim
