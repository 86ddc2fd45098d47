// Fixtures for driving an arm through the driver seam (header-only; the sim parts need
// twinpick_sim): a waypoint controller that runs unchanged on any ArmDriver, and the small
// scene helpers for putting one parcel under a tool.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "control/arm_driver.h"
#include "sim/scene.h"
#include "sim/world.h"
#include "tests/support/sim_fixtures.h"

namespace twinpick::testing {

// rest-to-rest quintic 0 -> 1 on [0, 1] and its derivative
inline double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * x * (10 - 15 * x + 6 * x * x);
}
inline double smoothstep_rate(double x) {
  if (x <= 0.0 || x >= 1.0) return 0.0;
  return 30 * x * x * (1 - x) * (1 - x);
}

// Moves through joint waypoints from wherever the arm is when it first runs: segment i goes from
// waypoint i-1 (the first state read, for i = 0) to waypoints[i].q along a quintic in
// waypoints[i].duration s, commanding waypoints[i].tool throughout; then holds the last one.
// Keeps a log of every tick. Pass it to ControlLoop::run by std::ref.
class WaypointController {
 public:
  struct Waypoint {
    Eigen::VectorXd q;
    double duration = 1.0;  // s
    control::ToolCommand tool;
  };
  struct Tick {
    control::JointState joints;
    control::ToolState tool;
    control::ArmCommand command;
  };

  explicit WaypointController(std::vector<Waypoint> waypoints) : waypoints_(std::move(waypoints)) {}

  control::ArmCommand operator()(double t, const control::JointState& s,
                                 const control::ToolState& tool) {
    if (log_.empty()) {
      t0_ = t;
      start_ = s.q;
    }
    control::ArmCommand c;
    double begin = t0_;
    Eigen::VectorXd from = start_;
    c.q = waypoints_.back().q;
    c.qd = Eigen::VectorXd::Zero(s.q.size());
    c.tool = waypoints_.back().tool;
    for (const Waypoint& w : waypoints_) {
      if (t < begin + w.duration) {
        const double x = (t - begin) / w.duration;
        c.q = from + smoothstep(x) * (w.q - from);
        c.qd = smoothstep_rate(x) / w.duration * (w.q - from);
        c.tool = w.tool;
        break;
      }
      begin += w.duration;
      from = w.q;
    }
    log_.push_back({s, tool, c});
    return c;
  }

  double duration() const {
    double d = 0.0;
    for (const Waypoint& w : waypoints_) d += w.duration;
    return d;
  }
  const std::vector<Tick>& log() const { return log_; }
  // the last tick read at or before t (s after the first tick)
  const Tick& at(double t) const {
    const Tick* best = &log_.front();
    for (const Tick& k : log_)
      if (k.joints.t - t0_ <= t + 1e-9) best = &k;
    return *best;
  }

 private:
  std::vector<Waypoint> waypoints_;
  std::vector<Tick> log_;
  double t0_ = 0.0;
  Eigen::VectorXd start_;
};

inline std::string num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.10g", v);
  return buf;
}

// Pose of a site in W.
inline Eigen::Isometry3d site_pose(const sim::World& w, const std::string& site) {
  const int id = mj_name2id(w.model(), mjOBJ_SITE, site.c_str());
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  if (id < 0) return X;
  for (int r = 0; r < 3; ++r) {
    X.translation()[r] = w.data()->site_xpos[3 * id + r];
    for (int c = 0; c < 3; ++c) X.linear()(r, c) = w.data()->site_xmat[9 * id + 3 * r + c];
  }
  return X;
}

// The scenario with one unlabelled parcel of exactly `size` (m) and `mass` (kg).
inline sim::Scenario one_parcel(sim::Scenario s, const Eigen::Vector3d& size, double mass) {
  s.parcels.count = 1;
  s.parcels.size.x = {size.x(), size.x()};
  s.parcels.size.y = {size.y(), size.y()};
  s.parcels.size.z = {size.z(), size.z()};
  s.parcels.mass = sim::Range{mass, mass};
  s.parcels.labels.mode = sim::LabelMode::kNone;
  return s;
}

// The scene plus a thin support column whose top is at z_top under (x, y).
inline sim::SceneSpec with_support(const sim::Scenario& s, double x, double y, double z_top) {
  return with_world_xml(sim::build_scene(s),
                        "    <geom name=\"support\" type=\"box\" size=\"0.012 0.012 " +
                            num(z_top / 2) + "\" pos=\"" + num(x) + " " + num(y) + " " +
                            num(z_top / 2) + "\" rgba=\"0.3 0.3 0.3 1\"/>\n");
}

// Puts parcel 0 at X_WP with zero velocity.
inline void place_parcel(sim::World& w, const Eigen::Isometry3d& X_WP) {
  std::vector<double> q = w.qpos();
  const int a = w.parcel_qpos(0);
  const Eigen::Quaterniond quat(X_WP.linear());
  for (int k = 0; k < 3; ++k) q[a + k] = X_WP.translation()[k];
  q[a + 3] = quat.w();
  q[a + 4] = quat.x();
  q[a + 5] = quat.y();
  q[a + 6] = quat.z();
  w.set_state(q);
}

// Puts the arm joints at q (n, spec().robot.joints order) at rest, servo targets there too.
inline void set_arm(sim::World& w, const Eigen::VectorXd& q) {
  const mjModel* m = w.model();
  mjData* d = w.data();
  const auto& joints = w.spec().robot.joints;
  for (std::size_t i = 0; i < joints.size(); ++i) {
    const int j = mj_name2id(m, mjOBJ_JOINT, joints[i].c_str());
    const int a = mj_name2id(m, mjOBJ_ACTUATOR, joints[i].c_str());
    d->qpos[m->jnt_qposadr[j]] = q[static_cast<Eigen::Index>(i)];
    d->qvel[m->jnt_dofadr[j]] = 0.0;
    d->ctrl[a] = q[static_cast<Eigen::Index>(i)];
  }
  mj_forward(m, d);
}

}  // namespace twinpick::testing
