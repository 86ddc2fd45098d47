#include "perception/pipelines.h"

#include <catch2/catch.hpp>
#include <set>

namespace twinpick::perception {

TEST_CASE("every registered pipeline is made by its name and says its cameras", "[pipelines]") {
  const PipelineSettings settings;
  std::set<std::string> names;
  for (const auto& info : pipelines()) {
    INFO(info.name);
    CHECK(names.insert(info.name).second);
    CHECK(has_pipeline(info.name));
    const auto p = make_pipeline(info.name, settings);
    CHECK(p->name() == info.name);
    CHECK_FALSE(p->cameras().empty());
  }
  CHECK(names == std::set<std::string>{"stereo_quad", "mono_plane", "motion_stereo", "qr", "depth_clusters"});
}

TEST_CASE("the face pipelines say the face sizes they accept, from their settings", "[pipelines]") {
  PipelineSettings settings;
  settings.depth_clusters.max_side = 0.3;
  const auto dc = face_sides("depth_clusters", settings);
  REQUIRE(dc);
  CHECK(dc->least == settings.depth_clusters.min_long_side);
  CHECK(dc->most == 0.3);
  CHECK(dc->least_key == "min_long_side");
  CHECK(dc->most_key == "max_side");
  for (const char* name : {"stereo_quad", "mono_plane"}) {
    INFO(name);
    const auto sides = face_sides(name, settings);
    REQUIRE(sides);
    CHECK(sides->least_key == "min_side");
    CHECK(sides->least < sides->most);
  }
  CHECK(face_sides("stereo_quad", settings)->most == settings.stereo_quad.max_side);
  CHECK(face_sides("mono_plane", settings)->least == settings.mono_plane.min_side);
  CHECK_FALSE(face_sides("qr", settings));
  CHECK_FALSE(face_sides("motion_stereo", settings));
  CHECK_FALSE(face_sides("stereo-quad", settings));
}

TEST_CASE("an unknown pipeline name lists the known ones", "[pipelines]") {
  CHECK_FALSE(has_pipeline("stereo-quad"));
  CHECK_THROWS_WITH(make_pipeline("stereo-quad", {}),
                    "unknown pipeline 'stereo-quad' (known: stereo_quad, mono_plane, "
                    "motion_stereo, qr, depth_clusters)");
}

TEST_CASE("a pipeline without its frames flags it instead of failing", "[pipelines]") {
  RigCalibration cal;
  PerceptionInput input;
  input.calibration = &cal;
  for (const auto& info : pipelines()) {
    INFO(info.name);
    const auto result = make_pipeline(info.name, {})->run(input);
    CHECK(result.parcels.empty());
    CHECK_FALSE(result.flags.empty());
  }
}

}  // namespace twinpick::perception
