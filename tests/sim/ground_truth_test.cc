// Ground truth agrees with the rendered pixels and with itself.
#include "sim/ground_truth.h"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "sim/renderer.h"
#include "sim/scene.h"
#include "sim/settle.h"
#include "tests/support/sim_fixtures.h"

namespace twinpick::sim {
namespace {

struct Settled {
  Scenario scenario;
  std::unique_ptr<World> world;
  GroundTruth truth;
  std::vector<RenderedView> views;
};

Settled settle_and_render(Scenario s) {
  Settled out;
  out.world = std::make_unique<World>(build_scene(s));
  settle(*out.world, s.parcels.settle, "");
  out.truth = compute_ground_truth(*out.world, s);
  Renderer renderer(*out.world, s.render);
  for (const auto& cam : out.world->spec().cameras) {
    out.views.push_back(renderer.render(*out.world, cam, true, 0));
    add_visibility(&out.truth, out.views.back());
  }
  out.scenario = std::move(s);
  return out;
}

TEST_CASE("top-face corners of visible parcels project onto their own pixels", "[ground_truth]") {
  const Settled r = settle_and_render(testing::small_scenario(12, 8, 640, 360));
  const RenderedView* top = nullptr;
  for (const auto& v : r.views)
    if (v.camera == "top") top = &v;
  REQUIRE(top != nullptr);
  int checked = 0;
  for (const auto& p : r.truth.parcels) {
    if (p.visible_fraction.at("top") < 0.98 || !p.fully_exposed) continue;
    // points 3 mm inside each corner of the top face: the parcel's own id in the segmentation
    for (const auto& corner : p.top_corners_W) {
      const Eigen::Vector3d inside = corner + 0.003 * (p.top_center_W - corner).normalized();
      cv::Point2d uv;
      REQUIRE(perception::project(top->model, top->X_WC, inside, &uv));
      const int x = static_cast<int>(std::lround(uv.x)), y = static_cast<int>(std::lround(uv.y));
      INFO(p.id << " corner at " << uv);
      REQUIRE((x >= 0 && y >= 0 && x < top->seg.cols && y < top->seg.rows));
      CHECK(top->seg.at<int>(y, x) == p.index + 1);
    }
    ++checked;
  }
  CHECK(checked >= 3);
}

TEST_CASE("visible fraction: about 1 for a lone parcel, 0 out of view", "[ground_truth]") {
  Scenario s = testing::small_scenario(1, 9, 640, 480);
  s.parcels.drop.region = {{0.5, 0.5}, {0.0, 0.0}};
  s.parcels.drop.tilt_max_deg = 0.0;
  Camera away = s.cameras[1];  // the top camera, turned to look at the floor far away
  away.name = "away";
  away.pose.position = {3.0, 3.0, 1.0};
  away.pose.look_at = Vec3{4.0, 4.0, -0.75};
  s.cameras.push_back(away);
  const Settled r = settle_and_render(s);
  const ParcelTruth& p = r.truth.parcels.at(0);
  CHECK(p.visible_fraction.at("top") > 0.95);
  CHECK(p.visible_fraction.at("top") <= 1.0);
  CHECK(p.visible_fraction.at("away") == 0.0);
  CHECK(p.visible_pixels.at("away") == 0);
  CHECK(p.fully_exposed);
  CHECK(p.resting_on.empty());
  CHECK(p.label_up);
}

TEST_CASE("stacking is consistent: what rests on a parcel unexposes it", "[ground_truth]") {
  Scenario s = default_scenario();
  s.parcels.settle.cache = false;
  World world(build_scene(s));
  settle(world, s.parcels.settle, "");
  const GroundTruth truth = compute_ground_truth(world, s);
  std::map<std::string, const ParcelTruth*> by_id;
  for (const auto& p : truth.parcels) by_id[p.id] = &p;
  int stacked = 0;
  for (const auto& p : truth.parcels) {
    for (const auto& below : p.resting_on) {
      INFO(p.id << " rests on " << below);
      CHECK_FALSE(by_id.at(below)->fully_exposed);
      // the one on top is higher
      CHECK(p.X_WP.translation().z() > by_id.at(below)->X_WP.translation().z());
      ++stacked;
    }
  }
  CHECK(stacked >= 1);
  // the JSON carries the same
  const auto j = nlohmann::json::parse(to_json(truth));
  CHECK(j["summary"]["resting_on_another"].get<int>() >= 1);
  CHECK(j["parcels"].size() == truth.parcels.size());
}

}  // namespace
}  // namespace twinpick::sim
