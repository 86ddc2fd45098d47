// Collision checks with simple geometry: the arm as capsules (one per link, a segment fixed in
// that link's frame with a radius), the cell and perceived parcels as boxes. Signed distances
// (negative: penetration depth) between capsules and boxes and between capsules; checks of one
// configuration and of a sampled path that report the first collision: which sample, which
// link, which obstacle (or other link), how deep.
//
// Frames: everything in B, the chain's root (the robot base). Obstacles in W are brought to B by
// the caller (X_BO = X_BW * X_WO). SI units.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <string>
#include <utility>
#include <vector>

#include "control/chain.h"
#include "control/trajectory.h"

namespace twinpick::control {

// A capsule on a link: the segment p_La..p_Lb in link L's frame, swept by a sphere of radius.
struct LinkCapsule {
  std::string name;
  int link = 0;  // -1: the root B; 0..n-1: the child link of movable joint i
  Eigen::Vector3d p_La = Eigen::Vector3d::Zero(), p_Lb = Eigen::Vector3d::Zero();
  double radius = 0.0;  // m
};

// A solid box: centre and axes X_BO, half extents (m).
struct Box {
  std::string name;
  Eigen::Isometry3d X_BO = Eigen::Isometry3d::Identity();
  Eigen::Vector3d half_size = Eigen::Vector3d::Zero();
};

// The arm's capsules: for each movable joint i, from its origin to the next joint's origin (the
// last to the tip T, extended by `tool` when given: a segment in T, e.g. a suction tool), with
// radii[i] (one per joint; a single value applies to all). Throws std::invalid_argument if the
// radii count is neither 1 nor dof.
std::vector<LinkCapsule> link_capsules(const Chain& chain, const std::vector<double>& radii,
                                       double tool_length = 0.0, double tool_radius = 0.0);
// The capsules of a known arm by model name: "ur5e" (radii from its links' tube geometry:
// 0.075 m shoulder and upper arm, 0.06 forearm, 0.05 wrists) or "so101" (0.03 m). Throws
// std::invalid_argument for an unknown name.
std::vector<LinkCapsule> arm_capsules(const Chain& chain, const std::string& model,
                                      double tool_length = 0.0, double tool_radius = 0.0);
// Whether arm_capsules knows `model`.
bool has_arm_capsules(const std::string& model);
// For a known arm's self-collision checks (CollisionOptions::adjacent): capsule pairs this close
// along the chain overlap at their joints by design and are not checked (1 for the UR5e, 2 for
// the SO-101, whose links are short for their capsules' radius). Throws std::invalid_argument
// for an unknown name.
int arm_self_adjacent(const std::string& model);

// An open bin as five boxes (floor and four walls): X_BF the centre of its inner floor (top face
// of the floor plate), outer size x, y and wall height z, wall and floor thickness.
std::vector<Box> open_bin(const std::string& name, const Eigen::Isometry3d& X_BF,
                          const Eigen::Vector3d& size, double wall = 0.008);

// Signed distance between a point and a box (negative inside: minus the depth to the nearest face).
double point_box_distance(const Eigen::Vector3d& p_B, const Box& box);
// Signed distance between the capsule a..b (radius, points in B) and a box; p_B_closest: the
// capsule axis point that is closest.
double capsule_box_distance(const Eigen::Vector3d& a_B, const Eigen::Vector3d& b_B, double radius,
                            const Box& box, Eigen::Vector3d* p_B_closest = nullptr);
// Signed distance between two capsules.
double capsule_capsule_distance(const Eigen::Vector3d& a0, const Eigen::Vector3d& b0, double r0,
                                const Eigen::Vector3d& a1, const Eigen::Vector3d& b1, double r1);

struct CollisionOptions {
  double margin = 0.0;              // m: closer than this counts as a collision
  std::vector<std::string> ignore;  // obstacle names to skip (e.g. the parcel being grasped)
  bool self_collision = true;       // capsule pairs of the arm itself
  int adjacent = 1;                 // self pairs with |link_i - link_j| <= adjacent skipped
  // (link, obstacle) pairs to skip, e.g. the tool capsule and the parcel it touches
  std::vector<std::pair<std::string, std::string>> ignore_pairs;
  // capsules left out of the check altogether (against obstacles and the arm), e.g. the tool
  std::vector<std::string> ignore_links;
};

struct Collision {
  bool colliding = false;
  int sample = -1;          // the path sample (check_path), else -1
  double t = 0.0;           // s, its time (check_trajectory)
  std::string link;         // the capsule's name
  std::string obstacle;     // the box's name, or the other capsule's name (self collision)
  double distance = 1e300;  // m, signed: < margin when colliding; -distance is the penetration
  double penetration() const { return std::max(0.0, -distance); }
};

// The arm with obstacles, one per thread (holds FK scratch).
class CollisionChecker {
 public:
  CollisionChecker(const Chain& chain, std::vector<LinkCapsule> capsules,
                   std::vector<Box> obstacles);

  const std::vector<LinkCapsule>& capsules() const { return capsules_; }
  const std::vector<Box>& obstacles() const { return obstacles_; }
  void set_obstacles(std::vector<Box> obstacles) { obstacles_ = std::move(obstacles); }
  void add_obstacle(Box box) { obstacles_.push_back(std::move(box)); }

  // The closest pair at q (the deepest, if any penetrate); colliding if closer than the margin.
  Collision check(const Eigen::Ref<const Eigen::VectorXd>& q, const CollisionOptions& options);
  // Every column of q_samples (n x m) in order: the first colliding sample, or the closest
  // approach over the path with colliding = false.
  Collision check_path(const Eigen::MatrixXd& q_samples, const CollisionOptions& options);
  // The trajectory sampled every dt seconds (and at its end).
  Collision check_trajectory(const JointTrajectory& trajectory, double dt,
                             const CollisionOptions& options);

 private:
  const Chain& chain_;
  std::vector<LinkCapsule> capsules_;
  std::vector<Box> obstacles_;
  ChainData kin_;
  std::vector<Eigen::Vector3d> a_B_, b_B_;  // capsule end points in B (capsules)
};

}  // namespace twinpick::control
