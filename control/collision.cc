#include "control/collision.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace twinpick::control {

std::vector<LinkCapsule> link_capsules(const Chain& chain, const std::vector<double>& radii,
                                       double tool_length, double tool_radius) {
  const int n = chain.dof();
  if (radii.size() != 1 && static_cast<int>(radii.size()) != n) {
    throw std::invalid_argument("link_capsules: " + std::to_string(radii.size()) +
                                " radii for a chain of " + std::to_string(n) + " joints");
  }
  std::vector<LinkCapsule> capsules;
  for (int i = 0; i < n; ++i) {
    LinkCapsule c;
    c.name = chain.joints()[i].child_link;
    c.link = i;
    // the next joint's origin in this link's frame, or the tip's
    c.p_Lb = i + 1 < n ? Eigen::Vector3d(chain.joints()[i + 1].X_PJ.translation())
                       : Eigen::Vector3d(chain.X_LT().translation());
    c.radius = radii.size() == 1 ? radii[0] : radii[i];
    capsules.push_back(c);
  }
  if (tool_length > 0) {
    LinkCapsule c;
    c.name = "tool";
    c.link = n - 1;
    c.p_La = chain.X_LT().translation();
    c.p_Lb = chain.X_LT() * Eigen::Vector3d(0, 0, tool_length);
    c.radius = tool_radius;
    capsules.push_back(c);
  }
  return capsules;
}

bool has_arm_capsules(const std::string& model) { return model == "ur5e" || model == "so101"; }

int arm_self_adjacent(const std::string& model) {
  if (!has_arm_capsules(model)) throw std::invalid_argument("arm_self_adjacent: no capsule table for '" + model + "'");
  return model == "so101" ? 2 : 1;
}

std::vector<LinkCapsule> arm_capsules(const Chain& chain, const std::string& model,
                                      double tool_length, double tool_radius) {
  if (model == "so101") return link_capsules(chain, {0.03}, tool_length, tool_radius);
  if (model != "ur5e" || chain.dof() != 6) {
    throw std::invalid_argument("arm_capsules: no capsule table for '" + model + "' (" +
                                chain.source() + ")");
  }
  // along the collision cylinders of models/ur5e/ur5e.urdf (joint housings and tubes), in each
  // link's frame; a capsule is the cylinder's axis with the largest radius on that link
  using V = Eigen::Vector3d;
  std::vector<LinkCapsule> capsules = {
      {"shoulder_link", 0, V(0, 0, -0.07), V(0, 0, 0.06), 0.06},
      {"upper_arm_link", 1, V(0, 0, 0.138), V(-0.425, 0, 0.138), 0.06},
      {"forearm_link", 2, V(0, 0, 0.007), V(-0.3922, 0, 0.007), 0.05},
      {"wrist_1_link", 3, V(0, 0, -0.057), V(0, 0, 0.045), 0.045},
      {"wrist_2_link", 4, V(0, 0, -0.045), V(0, 0, 0.045), 0.045},
      {"wrist_3_link", 5, V(0, 0, -0.04), V(0, 0, 0.0), 0.0375},
  };
  if (tool_length > 0) {
    capsules.push_back(
        {"tool", 5, chain.X_LT().translation(), chain.X_LT() * V(0, 0, tool_length), tool_radius});
  }
  return capsules;
}

std::vector<Box> open_bin(const std::string& name, const Eigen::Isometry3d& X_BF,
                          const Eigen::Vector3d& size, double wall) {
  const double hx = size.x() / 2, hy = size.y() / 2, hz = size.z() / 2;
  auto box = [&](const std::string& part, const Eigen::Vector3d& p_FO,
                 const Eigen::Vector3d& half) {
    Box b;
    b.name = name + "_" + part;
    b.X_BO = X_BF * Eigen::Translation3d(p_FO);
    b.half_size = half;
    return b;
  };
  return {
      box("floor", {0, 0, -wall / 2}, {hx, hy, wall / 2}),
      box("wall0", {hx - wall / 2, 0, hz}, {wall / 2, hy, hz}),
      box("wall1", {-hx + wall / 2, 0, hz}, {wall / 2, hy, hz}),
      box("wall2", {0, hy - wall / 2, hz}, {hx, wall / 2, hz}),
      box("wall3", {0, -hy + wall / 2, hz}, {hx, wall / 2, hz}),
  };
}

namespace {

// signed distance of a point in the box's frame
double box_sdf(const Eigen::Vector3d& p_O, const Eigen::Vector3d& half) {
  const Eigen::Vector3d d = p_O.cwiseAbs() - half;
  const double outside = d.cwiseMax(0.0).norm();
  const double inside = std::min(d.maxCoeff(), 0.0);
  return outside + inside;
}

}  // namespace

double point_box_distance(const Eigen::Vector3d& p_B, const Box& box) {
  return box_sdf(box.X_BO.inverse() * p_B, box.half_size);
}

double capsule_box_distance(const Eigen::Vector3d& a_B, const Eigen::Vector3d& b_B, double radius,
                            const Box& box, Eigen::Vector3d* p_B_closest) {
  // a box's signed distance is convex and the segment affine in u, so the minimum over u in
  // [0, 1] is found by golden-section search (to 1e-10 of the segment)
  const Eigen::Isometry3d X_OB = box.X_BO.inverse();
  const Eigen::Vector3d a = X_OB * a_B, ab = X_OB * b_B - a;
  auto f = [&](double u) { return box_sdf(a + u * ab, box.half_size); };
  constexpr double kInvPhi = 0.6180339887498949;
  double lo = 0, hi = 1;
  double x1 = hi - kInvPhi * (hi - lo), x2 = lo + kInvPhi * (hi - lo);
  double f1 = f(x1), f2 = f(x2);
  for (int it = 0; it < 48 && hi - lo > 1e-10; ++it) {
    if (f1 <= f2) {
      hi = x2;
      x2 = x1;
      f2 = f1;
      x1 = hi - kInvPhi * (hi - lo);
      f1 = f(x1);
    } else {
      lo = x1;
      x1 = x2;
      f1 = f2;
      x2 = lo + kInvPhi * (hi - lo);
      f2 = f(x2);
    }
  }
  // the ends too (the minimum of a convex function may sit on them)
  double u = 0.5 * (lo + hi), best = f(u);
  for (double end : {0.0, 1.0}) {
    const double fe = f(end);
    if (fe < best) {
      best = fe;
      u = end;
    }
  }
  if (p_B_closest) *p_B_closest = a_B + u * (b_B - a_B);
  return best - radius;
}

double capsule_capsule_distance(const Eigen::Vector3d& a0, const Eigen::Vector3d& b0, double r0,
                                const Eigen::Vector3d& a1, const Eigen::Vector3d& b1, double r1) {
  // closest points of two segments (Ericson, Real-Time Collision Detection 5.1.9)
  const Eigen::Vector3d d1 = b0 - a0, d2 = b1 - a1, r = a0 - a1;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  constexpr double kEps = 1e-18;
  double s = 0, t = 0;
  if (a <= kEps && e <= kEps) {
    s = t = 0;
  } else if (a <= kEps) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= kEps) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2), denom = a * e - b * b;
      s = denom > kEps ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0) {
        t = 0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1) {
        t = 1;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  return ((a0 + s * d1) - (a1 + t * d2)).norm() - r0 - r1;
}

// ---- CollisionChecker -----------------------------------------------------------------------

CollisionChecker::CollisionChecker(const Chain& chain, std::vector<LinkCapsule> capsules,
                                   std::vector<Box> obstacles)
    : chain_(chain),
      capsules_(std::move(capsules)),
      obstacles_(std::move(obstacles)),
      kin_(chain),
      a_B_(capsules_.size()),
      b_B_(capsules_.size()) {
  for (const LinkCapsule& c : capsules_) {
    if (c.link < -1 || c.link >= chain.dof()) {
      throw std::invalid_argument("CollisionChecker: capsule '" + c.name + "' on link " +
                                  std::to_string(c.link) + " of a chain of " +
                                  std::to_string(chain.dof()) + " joints");
    }
  }
}

Collision CollisionChecker::check(const Eigen::Ref<const Eigen::VectorXd>& q,
                                  const CollisionOptions& options) {
  forward_kinematics(chain_, q, kin_);
  for (std::size_t i = 0; i < capsules_.size(); ++i) {
    const LinkCapsule& c = capsules_[i];
    if (c.link < 0) {
      a_B_[i] = c.p_La;
      b_B_[i] = c.p_Lb;
    } else {
      a_B_[i] = kin_.R_BL[c.link] * c.p_La + kin_.p_BL[c.link];
      b_B_[i] = kin_.R_BL[c.link] * c.p_Lb + kin_.p_BL[c.link];
    }
  }
  auto skipped = [&](const std::string& link, const std::string& other) {
    for (const auto& [l, o] : options.ignore_pairs) {
      if ((l == link && o == other) || (l == other && o == link)) return true;
    }
    return false;
  };
  Collision closest;
  auto consider = [&](double distance, const std::string& link, const std::string& other) {
    if (distance < closest.distance) {
      closest.distance = distance;
      closest.link = link;
      closest.obstacle = other;
    }
  };
  auto left_out = [&](const std::string& link) {
    return std::find(options.ignore_links.begin(), options.ignore_links.end(), link) != options.ignore_links.end();
  };
  for (std::size_t i = 0; i < capsules_.size(); ++i) {
    const LinkCapsule& c = capsules_[i];
    if (left_out(c.name)) continue;
    for (const Box& box : obstacles_) {
      if (std::find(options.ignore.begin(), options.ignore.end(), box.name) !=
          options.ignore.end()) {
        continue;
      }
      if (skipped(c.name, box.name)) continue;
      consider(capsule_box_distance(a_B_[i], b_B_[i], c.radius, box), c.name, box.name);
    }
    if (!options.self_collision) continue;
    for (std::size_t j = i + 1; j < capsules_.size(); ++j) {
      const LinkCapsule& o = capsules_[j];
      if (std::abs(c.link - o.link) <= options.adjacent || left_out(o.name)) continue;
      if (skipped(c.name, o.name)) continue;
      consider(capsule_capsule_distance(a_B_[i], b_B_[i], c.radius, a_B_[j], b_B_[j], o.radius),
               c.name, o.name);
    }
  }
  closest.colliding = closest.distance < options.margin;
  return closest;
}

Collision CollisionChecker::check_path(const Eigen::MatrixXd& q_samples,
                                       const CollisionOptions& options) {
  Collision closest;
  for (int k = 0; k < q_samples.cols(); ++k) {
    Collision c = check(q_samples.col(k), options);
    c.sample = k;
    if (c.colliding) return c;
    if (c.distance < closest.distance) closest = c;
  }
  return closest;
}

Collision CollisionChecker::check_trajectory(const JointTrajectory& trajectory, double dt,
                                             const CollisionOptions& options) {
  if (!(dt > 0)) throw std::invalid_argument("check_trajectory: dt must be > 0");
  Collision closest;
  Eigen::VectorXd q, qd, qdd;
  const double total = trajectory.duration();
  const int steps = static_cast<int>(std::ceil(total / dt));
  for (int k = 0; k <= steps; ++k) {
    const double t = std::min(k * dt, total);
    trajectory.sample(t, q, qd, qdd);
    Collision c = check(q, options);
    c.sample = k;
    c.t = t;
    if (c.colliding) return c;
    if (c.distance < closest.distance) closest = c;
  }
  return closest;
}

}  // namespace twinpick::control
