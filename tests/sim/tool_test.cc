// The tools hold what they pick: a 2 kg parcel under the suction cup and a 0.2 kg parcel in the
// jaw stay within 2 mm of the tool through 5 s of brisk arm motion.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <functional>

#include "sim/scene.h"
#include "sim/suction.h"
#include "sim/world.h"
#include "tests/support/pick_fixtures.h"
#include "tests/support/sim_fixtures.h"

namespace twinpick::sim {
namespace {

using testing::one_parcel;
using testing::place_parcel;
using testing::small_scenario;
using testing::smoothstep;
using testing::with_support;

Eigen::Isometry3d body_pose(const World& w, const std::string& body) {
  const int id = mj_name2id(w.model(), mjOBJ_BODY, body.c_str());
  REQUIRE(id >= 0);
  return w.X_WB(id);
}

// testing::site_pose, for a site that must exist
Eigen::Isometry3d site_pose(const World& w, const std::string& site) {
  REQUIRE(mj_name2id(w.model(), mjOBJ_SITE, site.c_str()) >= 0);
  return testing::site_pose(w, site);
}

// the UR5e with its cup pointing down
const std::vector<double> kCupDown = {M_PI, -M_PI / 2, M_PI / 2, -M_PI / 2, -M_PI / 2, 0.0};

// the arm's joint offsets from kCupDown that raise the cup by about 0.2 m x s
std::vector<double> lift_offsets(double s) { return {0.0, -0.35 * s, -0.25 * s, 0.6 * s, 0.0, 0.0}; }

// the world of `s` (its robot at kCupDown, one parcel `height` tall) with the parcel's top face
// against the cup's pad (0.2 mm under it), standing on a column
World parcel_under_cup(const Scenario& s, double height) {
  const Eigen::Isometry3d X_WT = site_pose(World(build_scene(s)), "tcp");
  REQUIRE(X_WT.linear().col(2).z() < -0.999);
  Eigen::Isometry3d X_WP = Eigen::Isometry3d::Identity();
  X_WP.translation() = X_WT.translation() - Eigen::Vector3d(0, 0, height / 2 + 0.0002);
  World world(with_support(s, X_WP.translation().x(), X_WP.translation().y(),
                           X_WP.translation().z() - height / 2));
  place_parcel(world, X_WP);
  return world;
}

struct Hold {
  double drift = 0.0;       // m, largest displacement of the parcel relative to the tool frame
  double lifted = 0.0;      // m, highest rise of the parcel
  double peak_speed = 0.0;  // m/s of the tool frame
};

// steps the world while the arm follows home + offsets(t) on its position servos (the arm's own
// controller compensates gravity and Coriolis, as UR and servo controllers do)
Hold follow(World& world, const std::string& tool_body, double duration,
            const std::function<void(double, std::vector<double>&)>& offsets,
            const std::function<void()>& before_step) {
  mjModel* m = world.model();
  mjData* d = world.data();
  const std::vector<double> home = world.spec().robot.home;
  std::vector<int> acts;
  for (const auto& j : world.spec().robot.joints)
    acts.push_back(mj_name2id(m, mjOBJ_ACTUATOR, j.c_str()));
  std::vector<double> q(home.size());
  const double z0 = world.X_WP(0).translation().z();
  const Eigen::Vector3d p_TP0 =
      (body_pose(world, tool_body).inverse() * world.X_WP(0)).translation();
  Eigen::Vector3d last = body_pose(world, tool_body).translation();
  Hold h;
  const double t0 = d->time;
  while (d->time - t0 < duration) {
    offsets(d->time - t0, q);
    for (std::size_t i = 0; i < home.size(); ++i) d->ctrl[acts[i]] = home[i] + q[i];
    for (int dof : world.robot_dofs()) d->qfrc_applied[dof] = d->qfrc_bias[dof];
    before_step();
    mj_step(m, d);
    const Eigen::Isometry3d X_WT = body_pose(world, tool_body);
    const Eigen::Vector3d p_TP = (X_WT.inverse() * world.X_WP(0)).translation();
    h.drift = std::max(h.drift, (p_TP - p_TP0).norm());
    h.lifted = std::max(h.lifted, world.X_WP(0).translation().z() - z0);
    h.peak_speed = std::max(h.peak_speed, (X_WT.translation() - last).norm() / m->opt.timestep);
    last = X_WT.translation();
  }
  return h;
}

TEST_CASE("suction holds a 2 kg parcel within 2 mm through 5 s of motion", "[tool]") {
  Scenario s = one_parcel(small_scenario(0), {0.20, 0.15, 0.10}, 2.0);
  s.robot.home = kCupDown;
  World world = parcel_under_cup(s, 0.10);
  SuctionTool cup(world);
  // lift 0.2 m in the first second, then swing all joints (tool up to ~1 m/s)
  auto motion = [](double t, std::vector<double>& q) {
    const double lift = smoothstep(t);
    const double swing = t < 1.0 ? 0.0 : smoothstep((t - 1.0) / 0.5) * std::sin(M_PI * (t - 1.0));
    q = {0.8 * swing, -0.35 * lift, 0.2 * swing - 0.25 * lift, 0.6 * lift + 0.3 * swing,
         0.3 * swing, 0.5 * swing};
  };
  // settle on the column, vacuum on, seal
  follow(
      world, "suction_cup", 0.2,
      [](double, std::vector<double>& q) { std::fill(q.begin(), q.end(), 0.0); },
      [&] { cup.update(); });
  cup.set_vacuum(true);
  follow(
      world, "suction_cup", 0.2,
      [](double, std::vector<double>& q) { std::fill(q.begin(), q.end(), 0.0); },
      [&] { cup.update(); });
  REQUIRE(cup.sealed());
  CHECK(cup.held_parcel() == 0);
  CHECK(sealed_parcel(world) == 0);
  const Hold h = follow(world, "suction_cup", 5.0, motion, [&] { cup.update(); });
  INFO("drift " << h.drift * 1000 << " mm, lifted " << h.lifted << " m, peak tool speed "
                << h.peak_speed << " m/s");
  CHECK(h.lifted > 0.15);
  CHECK(h.peak_speed > 0.8);
  CHECK(cup.sealed());
  CHECK(h.drift <= 0.002);
}

TEST_CASE("without vacuum the parcel stays behind, and too heavy a parcel breaks the seal", "[tool]") {
  Scenario s = small_scenario(0);
  s.robot.home = kCupDown;
  auto lift = [](double t, std::vector<double>& q) { q = lift_offsets(smoothstep(t)); };
  for (double mass : {2.0, 12.0}) {
    for (bool vacuum : {false, true}) {
      if (mass > 2.0 && !vacuum) continue;
      World world = parcel_under_cup(one_parcel(s, {0.20, 0.15, 0.10}, mass), 0.10);
      SuctionTool cup(world);
      cup.set_vacuum(vacuum);
      const Hold h = follow(world, "suction_cup", 1.5, lift, [&] { cup.update(); });
      INFO("mass " << mass << " vacuum " << vacuum << " lifted " << h.lifted);
      if (mass > 2.0) {
        // 12 kg weighs 118 N > 75 N: the seal breaks and the parcel stays down
        CHECK(cup.seal_breaks() == 1);
        CHECK_FALSE(cup.sealed());
        CHECK(sealed_parcel(world) == -1);
        CHECK(h.lifted < 0.05);
      } else {
        CHECK(vacuum == (h.lifted > 0.15));
      }
    }
  }
}

TEST_CASE("a seal made while the cup presses on a light parcel holds through the lift", "[tool]") {
  // the guarded touch ends pushing the pad into the face; the squeeze is the rim's, not a load:
  // a 60 g parcel pressed with tens of newtons must come up with the cup
  Scenario s = one_parcel(small_scenario(0), {0.11, 0.08, 0.045}, 0.06);
  s.robot.home = kCupDown;
  World world = parcel_under_cup(s, 0.045);
  SuctionTool cup(world);
  // press 6 mm past the face in 0.3 s, vacuum on while pressed, then lift 0.2 m
  constexpr double kPress = -0.03;  // of the lift's joint offsets: about 6 mm down
  const auto offsets = lift_offsets;
  follow(world, "suction_cup", 0.3, [&](double t, std::vector<double>& q) { q = offsets(kPress * smoothstep(t / 0.3)); },
         [&] { cup.update(); });
  // the column's push on the parcel: the normal forces of their contacts
  const int support = mj_name2id(world.model(), mjOBJ_GEOM, "support");
  double push = 0.0;
  for (int i = 0; i < world.data()->ncon; ++i) {
    const mjContact& c = world.data()->contact[i];
    if (c.geom1 != support && c.geom2 != support) continue;
    mjtNum f[6];
    mj_contactForce(world.model(), world.data(), i, f);
    push += f[0];
  }
  INFO("the column carries " << push << " N");
  REQUIRE(push > 10.0);  // pressed well beyond the parcel's weight (0.6 N)
  cup.set_vacuum(true);
  follow(world, "suction_cup", 0.2, [&](double, std::vector<double>& q) { q = offsets(kPress); },
         [&] { cup.update(); });
  REQUIRE(cup.sealed());
  const Hold h = follow(world, "suction_cup", 1.5, [&](double t, std::vector<double>& q) { q = offsets(kPress + (1 - kPress) * smoothstep(t)); },
                        [&] { cup.update(); });
  INFO("lifted " << h.lifted << " m, drift " << h.drift * 1000 << " mm");
  CHECK(cup.seal_breaks() == 0);
  CHECK(cup.sealed());
  CHECK(h.lifted > 0.15);
}

TEST_CASE("the cup comes down on a light disc with its vacuum on, seals, lifts it and lets it go",
          "[tool]") {
  // a 40 g disc 60 mm across and 20 mm thick, 4 mm under the pad, on a plane (a cylinder's
  // table): the cup presses 8 mm down with its vacuum already on, as the cell's guarded touch
  // does. The pad meets the disc's core (a box) in a patch of contacts; it once met the cylinder
  // in MuJoCo's one general-convex point, and the pull on it flipped the disc off its plane.
  Scenario s = one_parcel(small_scenario(0), {0.06, 0.06, 0.02}, 0.04);
  s.parcels.shapes = {0.0, 1.0};
  s.robot.home = kCupDown;
  const Eigen::Isometry3d X_WT = site_pose(World(build_scene(s)), "tcp");
  Eigen::Isometry3d X_WP = Eigen::Isometry3d::Identity();
  X_WP.translation() = X_WT.translation() - Eigen::Vector3d(0, 0, 0.01 + 0.004);
  const double z_plane = X_WP.translation().z() - 0.01;
  World world(testing::with_world_xml(
      build_scene(s), "    <geom name=\"support\" type=\"plane\" size=\"0.1 0.1 0.01\" pos=\"" +
                          testing::num(X_WP.translation().x()) + " " + testing::num(X_WP.translation().y()) +
                          " " + testing::num(z_plane) + "\" contype=\"8\" conaffinity=\"2\"/>\n"));
  place_parcel(world, X_WP);
  SuctionTool cup(world);
  cup.set_vacuum(true);
  constexpr double kPress = -0.04;  // of the lift's joint offsets: about 8 mm down
  const auto offsets = lift_offsets;
  follow(world, "suction_cup", 0.4, [&](double t, std::vector<double>& q) { q = offsets(kPress * smoothstep(t / 0.3)); },
         [&] { cup.update(); });
  const Eigen::Isometry3d X_WP_sealed = world.X_WP(0);
  INFO("the disc at the seal: " << X_WP_sealed.translation().transpose() << ", axis z "
                                << X_WP_sealed.linear().col(2).z());
  REQUIRE(cup.sealed());
  CHECK(X_WP_sealed.linear().col(2).z() > std::cos(2.0 * M_PI / 180.0));  // flat
  CHECK((X_WP_sealed.translation() - X_WP.translation()).head<2>().norm() < 0.005);  // not pushed away
  const Hold h = follow(world, "suction_cup", 1.5, [&](double t, std::vector<double>& q) { q = offsets(kPress + (1 - kPress) * smoothstep(t)); },
                        [&] { cup.update(); });
  INFO("lifted " << h.lifted << " m, drift " << h.drift * 1000 << " mm");
  CHECK(cup.sealed());
  CHECK(h.lifted > 0.15);
  CHECK(h.drift < 0.002);
  // let go up there: the disc falls back onto its plane
  cup.set_vacuum(false);
  follow(world, "suction_cup", 0.6, [&](double, std::vector<double>& q) { q = offsets(1.0); }, [&] { cup.update(); });
  CHECK_FALSE(cup.sealed());
  CHECK(world.X_WP(0).translation().z() < z_plane + 0.02);
}

TEST_CASE("the jaw holds a 0.2 kg parcel within 2 mm through 5 s of motion", "[tool]") {
  // a hobby servo arm moves slower than a UR: the motion peaks at about 0.5 m/s at the tool
  Scenario s = small_scenario(0);
  s.robot.model = "so101";
  s.robot.tool = ToolKind::kJaw;
  s.cameras.clear();
  // forearm level, jaws closing horizontally (wrist rolled a quarter turn)
  s.robot.home = {0.0, 0.0, 0.0, 0.0, M_PI / 2};
  s = one_parcel(s, {0.03, 0.04, 0.04}, 0.2);
  const World probe(build_scene(s));
  const Eigen::Isometry3d X_WT = body_pose(probe, "tool0");
  // box axes along the tool's, x along the closing direction, its face 0.3 mm off the fixed pad
  // (the pad face is 20 mm from tool0 along x: models/README.md)
  Eigen::Isometry3d X_WP = Eigen::Isometry3d::Identity();
  X_WP.linear() = X_WT.linear();
  X_WP.translation() = X_WT.translation() + (0.020 - 0.015 - 0.0003) * X_WT.linear().col(0);
  const double half_height =
      0.5 * (X_WP.linear().cwiseAbs() * Eigen::Vector3d(0.03, 0.04, 0.04)).z();
  World world(with_support(s, X_WP.translation().x(), X_WP.translation().y(),
                           X_WP.translation().z() - half_height - 0.0002));
  place_parcel(world, X_WP);
  mjModel* m = world.model();
  mjData* d = world.data();
  const int gripper = mj_name2id(m, mjOBJ_ACTUATOR, world.spec().robot.gripper_joint.c_str());
  REQUIRE(gripper >= 0);
  const int gripper_joint = mj_name2id(m, mjOBJ_JOINT, world.spec().robot.gripper_joint.c_str());
  const double closed = world.spec().robot.gripper_closed;
  auto hold_still = [](double, std::vector<double>& q) { std::fill(q.begin(), q.end(), 0.0); };
  auto close = [&] { d->ctrl[gripper] = closed; };
  follow(world, "tool0", 0.5, hold_still, close);
  // the jaw stops on the parcel (30 mm: 0.465 rad less the pads' give), not at the closed stop
  CHECK(d->qpos[m->jnt_qposadr[gripper_joint]] > closed + 0.3);
  auto motion = [](double t, std::vector<double>& q) {
    const double lift = smoothstep(t);
    const double swing = t < 1.0 ? 0.0 : smoothstep((t - 1.0) / 0.5) * std::sin(M_PI * (t - 1.0));
    q = {0.45 * swing, -0.4 * lift, 0.15 * swing, 0.15 * swing, 0.2 * swing};
  };
  const Hold h = follow(world, "tool0", 5.0, motion, close);
  INFO("drift " << h.drift * 1000 << " mm, lifted " << h.lifted << " m, peak tool speed "
                << h.peak_speed << " m/s");
  CHECK(h.lifted > 0.1);
  CHECK(h.peak_speed > 0.4);
  CHECK(h.drift <= 0.002);
}

}  // namespace
}  // namespace twinpick::sim
