// Scene generation and settling: determinism, real clutter, builder errors.
#include "sim/scene.h"

#include <catch2/catch.hpp>
#include <cstring>
#include <fstream>
#include <functional>

#include "control/robot_description.h"
#include "sim/ground_truth.h"
#include "sim/settle.h"
#include "sim/world.h"
#include "tests/support/sim_fixtures.h"
#include "tests/support/temp_dir.h"

namespace twinpick::sim {
namespace {

using testing::small_scenario;

std::string first_message(const std::function<void()>& f) {
  try {
    f();
  } catch (const ScenarioError& e) {
    return e.messages().empty() ? "" : e.messages().front();
  }
  return "<no error>";
}

TEST_CASE("the same scenario builds the same scene, another seed another", "[scene]") {
  const Scenario a = small_scenario(12, 5);
  const SceneSpec s1 = build_scene(a);
  const SceneSpec s2 = build_scene(a);
  CHECK(s1.mjcf == s2.mjcf);
  CHECK(s1.assets == s2.assets);
  const SceneSpec s3 = build_scene(small_scenario(12, 6));
  CHECK(s1.mjcf != s3.mjcf);
}

TEST_CASE("parcels.drop.min_gap releases the parcels apart when the region has room", "[scene]") {
  Scenario sc = small_scenario(6, 3);
  sc.parcels.drop.region.x = {0.3, 0.9};
  sc.parcels.drop.region.y = {-0.4, 0.4};
  auto min_gap_of = [](const SceneSpec& spec) {
    double gap = 1e9;
    for (const auto& a : spec.parcels)
      for (const auto& b : spec.parcels) {
        if (a.index >= b.index) continue;
        const double d = (a.X_WP_drop.translation() - b.X_WP_drop.translation()).head<2>().norm();
        const double ra = 0.5 * Eigen::Vector2d(a.size.x(), a.size.y()).norm();
        const double rb = 0.5 * Eigen::Vector2d(b.size.x(), b.size.y()).norm();
        gap = std::min(gap, d - ra - rb);
      }
    return gap;
  };
  sc.parcels.drop.min_gap = 0.05;
  CHECK(min_gap_of(build_scene(sc)) >= 0.05);
  // without it, the same seed puts some closer (the check above is not vacuous)
  sc.parcels.drop.min_gap = 0.0;
  CHECK(min_gap_of(build_scene(sc)) < 0.05);
  // a region without room for the gap asked for: an error naming the key, not a pile
  sc.parcels.drop.region.x = {0.5, 0.55};
  sc.parcels.drop.region.y = {0.0, 0.05};
  sc.parcels.drop.min_gap = 0.05;
  try {
    build_scene(sc);
    FAIL("no error for a min_gap the region has no room for");
  } catch (const ScenarioError& e) {
    const std::string what = e.what();
    CHECK(what.find("parcels.drop.min_gap") != std::string::npos);
    CHECK(what.find("parcel 2 of 6 finds no place 50 mm from the others") != std::string::npos);
    CHECK(what.find("enlarge parcels.drop.region") != std::string::npos);
  }
}

TEST_CASE("parcels carry labels naming non-reject bins, ids P0001..", "[scene]") {
  const SceneSpec spec = build_scene(small_scenario(10, 2));
  REQUIRE(spec.parcels.size() == 10);
  for (const auto& p : spec.parcels) {
    CHECK(p.id == "P" + std::string(4 - std::to_string(p.index + 1).size(), '0') +
                      std::to_string(p.index + 1));
    CHECK(p.has_label);
    CHECK((p.bin_id >= 1 && p.bin_id <= 3));  // bin 4 is the default reject bin
    CHECK(p.payload == "BIN:" + std::to_string(p.bin_id) + ";ID:" + p.id);
    CHECK(p.label_size > 0.0);
    CHECK(p.label_size <= std::min(p.size.x(), p.size.y()));
  }
}

TEST_CASE("the default scene settles into real clutter", "[scene]") {
  const Scenario s = default_scenario();
  REQUIRE(s.parcels.count == 20);
  World world(build_scene(s));
  const SettleReport report = settle(world, s.parcels.settle, "");
  INFO("settle: " << report.sim_time << " s simulated, " << report.wall_time << " s wall");
  CHECK(report.converged);
  const GroundTruth truth = compute_ground_truth(world, s);
  int stacked = 0;
  for (const auto& p : truth.parcels) {
    INFO(p.id << " at " << p.X_WP.translation().transpose());
    CHECK(p.on_table);
    stacked += !p.resting_on.empty();
  }
  CHECK(stacked >= 1);
  CHECK(truth.max_penetration < 0.003);
}

TEST_CASE("settling is bitwise deterministic and the cache returns the same state", "[scene]") {
  const Scenario s = small_scenario(8, 11);
  testing::TempDir dir("settle_cache");
  World a(build_scene(s));
  World b(build_scene(s));
  Settle cached = s.parcels.settle;
  cached.cache = true;
  const SettleReport ra = settle(a, cached, dir.str());
  const SettleReport rb = settle(b, s.parcels.settle, "");
  CHECK_FALSE(ra.from_cache);
  CHECK_FALSE(rb.from_cache);
  const auto qa = a.qpos(), qb = b.qpos();
  REQUIRE(qa.size() == qb.size());
  CHECK(std::memcmp(qa.data(), qb.data(), qa.size() * sizeof(double)) == 0);
  World c(build_scene(s));
  const SettleReport rc = settle(c, cached, dir.str());
  CHECK(rc.from_cache);
  CHECK(rc.sim_time == ra.sim_time);
  const auto qc = c.qpos();
  for (std::size_t i = 0; i < qa.size(); ++i) {
    INFO("qpos[" << i << "] " << std::hexfloat << qa[i] << " " << qc[i]);
    CHECK(std::memcmp(&qa[i], &qc[i], sizeof(double)) == 0);
  }
}

TEST_CASE("a corrupt cache entry is recomputed, not trusted", "[scene]") {
  const Scenario s = small_scenario(3, 4);
  testing::TempDir dir("settle_corrupt");
  Settle cached = s.parcels.settle;
  cached.cache = true;
  World a(build_scene(s));
  const SettleReport ra = settle(a, cached, dir.str());
  REQUIRE_FALSE(ra.cache_file.empty());
  {
    std::ofstream f(ra.cache_file, std::ios::binary | std::ios::trunc);
    f << "garbage";
  }
  World b(build_scene(s));
  const SettleReport rb = settle(b, cached, dir.str());
  CHECK_FALSE(rb.from_cache);
  CHECK(a.qpos() == b.qpos());
}

TEST_CASE("scene builder errors name the scenario field", "[scene]") {
  Scenario s = small_scenario(1);
  s.source.file = "cell.yaml";
  s.source.line_of["robot.model"] = 7;
  s.robot.model = "ur10";
  CHECK(first_message([&] { build_scene(s); }) ==
        "cell.yaml:7: robot.model: unknown robot model 'ur10' (known: so101, ur5e)");

  s = small_scenario(1);
  s.robot.tool = ToolKind::kJaw;
  CHECK(first_message([&] {
          build_scene(s);
        }).find("robot.tool: jaw needs an arm with a gripper") != std::string::npos);

  s = small_scenario(1);
  s.robot.home = {0.0, 0.0};
  CHECK(first_message([&] {
          build_scene(s);
        }).find("robot.home: needs 6 joint positions for ur5e, got 2") != std::string::npos);

  s = small_scenario(1);
  for (auto& c : s.cameras)
    if (c.kind == CameraKind::kWrist) c.parent = "hand";
  CHECK(first_message([&] { build_scene(s); }).find("cameras[2].parent: link 'hand' is not in") !=
        std::string::npos);
}

TEST_CASE("stereo rigs become two cameras a baseline apart", "[scene]") {
  const Scenario s = small_scenario(0);
  World world(build_scene(s));
  const Eigen::Isometry3d L = world.X_WC(world.camera_id("stereo_left"));
  const Eigen::Isometry3d R = world.X_WC(world.camera_id("stereo_right"));
  const Eigen::Isometry3d X_LR = L.inverse() * R;
  CHECK(X_LR.translation().x() == Approx(0.12).margin(1e-12));
  CHECK(X_LR.translation().tail<2>().norm() < 1e-12);
  CHECK((X_LR.linear() - Eigen::Matrix3d::Identity()).norm() < 1e-12);
  // looking down: the optical axis is -z in W
  CHECK(L.linear().col(2).z() == Approx(-1.0));
}

}  // namespace
}  // namespace twinpick::sim

namespace twinpick::sim {
namespace {

// MuJoCo 2.2.2's render context holds at most 100 textures (more corrupt it: labels rendered
// as parcel skins, found on a 50-parcel scene). Labels share one atlas, skins a small pool.
TEST_CASE("any number of labelled parcels stays within MuJoCo's texture limit", "[scene]") {
  Scenario s = small_scenario(200, 2);
  World world(build_scene(s));
  CHECK(world.model()->ntex <= 12);
  CHECK(world.model()->nmesh == 200 + 4);  // a label mesh per parcel and per bin
}

}  // namespace
}  // namespace twinpick::sim

namespace twinpick::sim {
namespace {

// Found on the cylinders scenario: discs on the box table top rocked on a single contact, sank
// 3-4 mm into it and rolled off the table. They rest on the table plane now.
TEST_CASE("discs settle flat on the table without sinking", "[scene]") {
  Scenario s = load_scenario(testing::source_path("scenarios/cylinders.yaml"));
  s.parcels.settle.cache = false;
  World world(build_scene(s));
  const SettleReport report = settle(world, s.parcels.settle, "");
  CHECK(report.converged);
  const GroundTruth truth = compute_ground_truth(world, s);
  for (const auto& p : truth.parcels) {
    INFO(p.id << " at " << p.X_WP.translation().transpose());
    CHECK(p.shape == ParcelShape::kCylinder);
    CHECK(p.on_table);
    CHECK(p.top_axis == "+z");
    CHECK(p.X_WP.translation().z() == Approx(p.size.z() / 2).margin(0.0005));
  }
  CHECK(truth.max_penetration < 0.0005);
}

}  // namespace
}  // namespace twinpick::sim

namespace twinpick::sim {
namespace {

// the 50-parcel benchmark scene: dense clutter that still settles cleanly (about 10 s of wall).
// A pile this high sheds a parcel over the table edge now and then, as a real dump does; the
// ground truth says so (on_table false) and it may happen to at most 2 of 50.
TEST_CASE("50 parcels settle into piles without interpenetrating", "[scene][slow]") {
  Scenario s = load_scenario(testing::source_path("scenarios/dense_50.yaml"));
  s.parcels.settle.cache = false;
  World world(build_scene(s));
  const SettleReport report = settle(world, s.parcels.settle, "");
  INFO("settle: " << report.sim_time << " s simulated, " << report.wall_time << " s wall");
  CHECK(report.converged);
  const GroundTruth truth = compute_ground_truth(world, s);
  int stacked = 0, exposed = 0, on_table = 0;
  for (const auto& p : truth.parcels) {
    stacked += !p.resting_on.empty();
    exposed += p.fully_exposed;
    on_table += p.on_table;
  }
  CHECK(on_table >= 48);
  CHECK(stacked >= 5);
  CHECK(exposed >= 10);
  CHECK(truth.max_penetration < 0.003);
}

}  // namespace
}  // namespace twinpick::sim

namespace twinpick::sim {
namespace {

// MuJoCo's URDF import saves ranges with 6 digits (2 pi -> 6.28319); the scene restores them
TEST_CASE("the scene's joint ranges are the URDF's, exactly", "[scene]") {
  for (const char* model : {"ur5e", "so101"}) {
    Scenario s = small_scenario(0);
    s.robot.model = model;
    if (std::string(model) == "so101") {
      s.robot.tool = ToolKind::kJaw;
      s.cameras.clear();
    }
    const World world(build_scene(s));
    const auto urdf = control::load_robot_description(world.spec().robot.urdf_path);
    for (const auto& j : urdf.joints) {
      if (!j.movable()) continue;
      INFO(model << " " << j.name);
      const int id = mj_name2id(world.model(), mjOBJ_JOINT, j.name.c_str());
      REQUIRE(id >= 0);
      CHECK(world.model()->jnt_range[2 * id] == j.limits.lower);
      CHECK(world.model()->jnt_range[2 * id + 1] == j.limits.upper);
    }
  }
}

}  // namespace
}  // namespace twinpick::sim
