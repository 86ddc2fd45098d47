// Tracking in simulation: a planned pick motion (joint move to a pre-grasp above the table, a
// straight-line approach down 0.15 m, a lift, a joint move to above a bin; tool speed up to
// 1 m/s) played on the UR5e's position servos in the MuJoCo cell, each physics step, with the
// arm's own controller compensating gravity and Coriolis (as tests/sim/tool_test.cc does).
// The tool tip follows the plan to <= 3 mm RMS and <= 1 mm at the end, and no joint ever
// leaves its limits.
#include <mujoco/mujoco.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include "control/cartesian_path.h"
#include "control/chain.h"
#include "control/collision.h"
#include "control/robot_description.h"
#include "control/trajectory.h"
#include "control/ur_ik.h"
#include "sim/scene.h"
#include "sim/world.h"
#include "tests/support/sim_fixtures.h"

namespace twinpick::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Isometry3d body_pose(const World& w, const std::string& body) {
  const int id = mj_name2id(w.model(), mjOBJ_BODY, body.c_str());
  REQUIRE(id >= 0);
  return w.X_WB(id);
}

Eigen::Vector3d site_position(const World& w, const std::string& site) {
  const int id = mj_name2id(w.model(), mjOBJ_SITE, site.c_str());
  REQUIRE(id >= 0);
  const double* p = w.data()->site_xpos + 3 * id;
  return Eigen::Vector3d(p[0], p[1], p[2]);
}

// the tool pointing straight down (E's z along -z of W), its x along W's x
Eigen::Isometry3d tool_down(const Eigen::Vector3d& p_WE) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()).toRotationMatrix();
  X.translation() = p_WE;
  return X;
}

struct Plan {
  control::JointTrajectory trajectory;
  double peak_tool_speed = 0.0;  // m/s, planned
  control::Collision clearance;  // closest approach to the cell over the plan
};

struct Tracking {
  double rms = 0.0;               // m, tool tip against the plan, every step of the motion
  double worst = 0.0;             // m
  double final_error = 0.0;       // m, at the plan's end
  double settled_error = 0.0;     // m, after 0.2 s holding the end
  double limit_excess = 0.0;      // rad, the most any joint went past its limit (0: never)
  double peak_force_ratio = 0.0;  // servo force (actuator + feed-forward) / URDF effort
};

enum class FeedForward { kNone, kVelocity, kVelocityInertia };

// plays the plan on the servos: ctrl = q(t), qfrc_applied = qfrc_bias (+ feed-forward)
Tracking play(World& world, const control::Chain& chain, const Plan& plan,
              const Eigen::Isometry3d& X_WB, FeedForward ff) {
  mjModel* m = world.model();
  mjData* d = world.data();
  const int n = chain.dof();
  std::vector<int> act(n), qpos(n), dof(n);
  for (int i = 0; i < n; ++i) {
    const std::string& name = chain.joint_names()[i];
    act[i] = mj_name2id(m, mjOBJ_ACTUATOR, name.c_str());
    const int j = mj_name2id(m, mjOBJ_JOINT, name.c_str());
    REQUIRE(act[i] >= 0);
    REQUIRE(j >= 0);
    qpos[i] = m->jnt_qposadr[j];
    dof[i] = m->jnt_dofadr[j];
  }
  // start at rest on the plan's first configuration
  const Eigen::VectorXd q0 = plan.trajectory.start();
  for (int i = 0; i < n; ++i) {
    d->qpos[qpos[i]] = q0[i];
    d->ctrl[act[i]] = q0[i];
  }
  mju_zero(d->qvel, m->nv);
  mj_forward(m, d);
  control::ChainData kin(chain);
  const Eigen::Isometry3d X_TE(Eigen::Translation3d(0, 0, 0.1));
  Eigen::VectorXd q, qd, qdd;
  std::vector<mjtNum> a(m->nv, 0.0), Ma(m->nv, 0.0);
  Tracking r;
  double sum_sq = 0;
  int count = 0;
  bool ended = false;
  const double t0 = d->time, dt = m->opt.timestep, duration = plan.trajectory.duration();
  auto error_now = [&]() {
    Eigen::VectorXd q_sim(n);
    for (int i = 0; i < n; ++i) q_sim[i] = d->qpos[qpos[i]];
    for (int i = 0; i < n; ++i) {
      r.limit_excess = std::max(r.limit_excess,
                                std::max(q_sim[i] - chain.upper()[i], chain.lower()[i] - q_sim[i]));
    }
    plan.trajectory.sample(d->time - t0, q, qd, qdd);
    const Eigen::Vector3d p_W_plan = X_WB * (control::tip_pose(chain, q, kin) * X_TE).translation();
    return (site_position(world, "tcp") - p_W_plan).norm();
  };
  while (d->time - t0 < duration + 0.2 - 1e-9) {
    // the command for the step being taken: where the plan is at its end
    plan.trajectory.sample(d->time - t0 + dt, q, qd, qdd);
    // feed-forward goes into the position target: the servo's force kp (ctrl - q) - kv qd is
    // clamped to the effort limit, so a separate torque would not survive the clamp. ctrl =
    // q_ref + (kv qd_ref + M qdd_ref) / kp makes it kp e + kv (qd_ref - qd) + M qdd_ref
    std::fill(a.begin(), a.end(), 0.0);
    std::fill(Ma.begin(), Ma.end(), 0.0);
    if (ff == FeedForward::kVelocityInertia) {
      for (int i = 0; i < n; ++i) a[dof[i]] = qdd[i];
      mj_mulM(m, d, Ma.data(), a.data());
    }
    for (int i = 0; i < n; ++i) {
      const double kp = m->actuator_gainprm[mjNGAIN * act[i]];
      const double kv = -m->actuator_biasprm[mjNBIAS * act[i] + 2];
      double lead = 0;
      if (ff != FeedForward::kNone) lead += kv * qd[i];
      lead += Ma[dof[i]];
      d->ctrl[act[i]] = q[i] + lead / kp;
    }
    for (int k = 0; k < m->nv; ++k) d->qfrc_applied[k] = 0;
    for (int i = 0; i < n; ++i) d->qfrc_applied[dof[i]] = d->qfrc_bias[dof[i]];
    mj_step(m, d);
    for (int i = 0; i < n; ++i) {
      const double effort = chain.effort_limits()[i];
      // the servo's own force (gravity compensation comes on top, as on the real arm)
      r.peak_force_ratio =
          std::max(r.peak_force_ratio, std::abs(d->actuator_force[act[i]]) / effort);
    }
    const double e = error_now();
    if (d->time - t0 <= duration + 1e-9) {
      sum_sq += e * e;
      ++count;
      r.worst = std::max(r.worst, e);
    }
    if (!ended && d->time - t0 >= duration - 1e-9) {
      r.final_error = e;
      ended = true;
    }
    r.settled_error = e;
  }
  r.rms = std::sqrt(sum_sq / std::max(count, 1));
  return r;
}

TEST_CASE("a planned pick motion tracks within 3 mm RMS and 1 mm at the end", "[tracking]") {
  Scenario s = testing::small_scenario(0);
  s.cameras.clear();
  World world(build_scene(s));
  const SceneSpec& spec = world.spec();
  const control::RobotDescription robot = control::load_robot_description(spec.robot.urdf_path);
  const control::Chain chain(robot, "tool0");
  const control::UrIk ur(chain);
  control::ChainData kin(chain);
  // B in W, and the tool point E (the suction cup's face, the "tcp" site) 0.1 m along tool0's z
  const Eigen::Isometry3d X_WB = body_pose(world, chain.root_link());
  const Eigen::Isometry3d X_BW = X_WB.inverse();
  const Eigen::Isometry3d X_TE(Eigen::Translation3d(0, 0, 0.1));
  Eigen::VectorXd q_home(chain.dof());
  for (int i = 0; i < chain.dof(); ++i) q_home[i] = spec.robot.home[i];
  REQUIRE((X_WB * (control::tip_pose(chain, q_home, kin) * X_TE).translation() -
           site_position(world, "tcp"))
              .norm() < 1e-9);

  // the plan: pre-grasp 0.15 m above a point 5 cm over the table, down, up, over bin 1
  const Table& table = s.cell.table;
  const Bin& bin = s.cell.bins.front();
  const Eigen::Vector3d p_W_grasp(table.center[0] - 0.05, table.center[1] + 0.15,
                                  table.top_z + 0.05);
  const Eigen::Vector3d p_W_bin(bin.position[0], bin.position[1], bin.position[2] + 0.30);
  const control::MotionLimits limits = control::limits_from_chain(chain, 0.6, 0.6);
  control::CartesianPlanner planner(chain, &ur);
  control::CartesianOptions options;
  options.X_TE = X_TE;
  options.max_speed = 1.0;
  Eigen::VectorXd q_pre, q_above_bin;
  const Eigen::Isometry3d X_ET = X_TE.inverse();
  REQUIRE(ur.solve(X_BW * tool_down(p_W_grasp + Eigen::Vector3d(0, 0, 0.15)) * X_ET, q_home, q_pre)
              .ok());
  Plan plan;
  plan.trajectory = control::plan_joint_move(q_home, q_pre, limits);
  const control::CartesianResult down = planner.move_by(q_pre, {0, 0, -0.15}, limits, options);
  INFO(down.message);
  REQUIRE(down.ok());
  plan.trajectory.append(down.trajectory);
  const control::CartesianResult up =
      planner.move_by(down.trajectory.end(), {0, 0, 0.15}, limits, options);
  INFO(up.message);
  REQUIRE(up.ok());
  plan.trajectory.append(up.trajectory);
  REQUIRE(ur.solve(X_BW * tool_down(p_W_bin) * X_ET, up.trajectory.end(), q_above_bin).ok());
  plan.trajectory.append(control::plan_joint_move(up.trajectory.end(), q_above_bin, limits));

  // the plan is clear of the cell (table and bins as boxes, in B)
  std::vector<control::Box> cell;
  control::Box top;
  top.name = "table";
  top.X_BO =
      X_BW * Eigen::Translation3d(table.center[0], table.center[1], table.top_z - table.height / 2);
  top.half_size = Eigen::Vector3d(table.size[0] / 2, table.size[1] / 2, table.height / 2);
  cell.push_back(top);
  for (const Bin& b : s.cell.bins) {
    const auto walls =
        control::open_bin("bin_" + std::to_string(b.id),
                          X_BW * Eigen::Translation3d(b.position[0], b.position[1], b.position[2]),
                          Eigen::Vector3d(b.size[0], b.size[1], b.size[2]), kBinWall);
    cell.insert(cell.end(), walls.begin(), walls.end());
  }
  control::CollisionChecker checker(chain, control::arm_capsules(chain, "ur5e", 0.1, 0.022), cell);
  control::CollisionOptions co;
  co.margin = 0.01;
  plan.clearance = checker.check_trajectory(plan.trajectory, 0.01, co);
  INFO("closest approach " << plan.clearance.distance << " m (" << plan.clearance.link << " - "
                           << plan.clearance.obstacle << ")");
  CHECK_FALSE(plan.clearance.colliding);

  // planned tool speed (from the Jacobian), densely
  {
    Eigen::VectorXd q, qd, qdd;
    for (double t = 0; t <= plan.trajectory.duration(); t += 0.001) {
      plan.trajectory.sample(t, q, qd, qdd);
      control::jacobian(chain, q, kin);
      const Eigen::Vector3d v =
          kin.J.topRows<3>() * qd +
          (kin.J.bottomRows<3>() * qd).cross(kin.X_BT.linear() * X_TE.translation());
      plan.peak_tool_speed = std::max(plan.peak_tool_speed, v.norm());
    }
  }
  INFO("plan: " << plan.trajectory.duration() << " s, peak tool speed " << plan.peak_tool_speed
                << " m/s");
  CHECK(plan.peak_tool_speed <= 1.0);
  CHECK(plan.peak_tool_speed > 0.5);

  // the servos as the scene makes them (position only), then as an arm controller drives them:
  // the command's velocity fed forward, and the inertia too. Run with -s to see the figures.
  const char* names[] = {"position only", "velocity feed-forward", "velocity + inertia"};
  Tracking results[3];
  for (int k = 0; k < 3; ++k) {
    World w(build_scene(s));
    results[k] = play(w, chain, plan, X_WB, static_cast<FeedForward>(k));
    const Tracking& r = results[k];
    INFO(names[k] << ": RMS " << r.rms * 1000 << " mm, worst " << r.worst * 1000 << " mm, final "
                  << r.final_error * 1000 << " mm, after 0.2 s " << r.settled_error * 1000
                  << " mm, peak servo force " << r.peak_force_ratio << " x effort");
    CHECK(r.limit_excess <= 0.0);  // every step, every joint
    CHECK(r.final_error <= 0.001);
    // without feed-forward the servo's damping (kv qd, against the motion) needs a lag of
    // kv qd / kp = 14.6 ms x qd to balance: about 5 mm RMS here, over the target
    if (k == 0) {
      CHECK(r.rms > 0.003);
    } else {
      CHECK(r.rms <= 0.003);
    }
  }
}

}  // namespace
}  // namespace twinpick::sim
