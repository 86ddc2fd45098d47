// A robot as its URDF describes it: links, joints and limits, read with urdfdom.
// This is the one source of truth for an arm: control/ builds kinematic chains from it and
// sim/ loads the same file into MuJoCo and adds actuators from the limits read here.
#pragma once

#include <Eigen/Geometry>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace twinpick::control {

enum class JointType { kRevolute, kContinuous, kPrismatic, kFixed };

struct JointLimits {
  double lower = 0.0;     // rad or m (continuous joints: -inf)
  double upper = 0.0;     // rad or m (continuous joints: +inf)
  double velocity = 0.0;  // rad/s or m/s
  double effort = 0.0;    // N*m or N
};

struct JointDescription {
  std::string name;
  JointType type = JointType::kFixed;
  std::string parent_link;
  std::string child_link;
  Eigen::Isometry3d X_PJ = Eigen::Isometry3d::Identity();  // joint frame in the parent link
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();         // in the joint frame, unit length
  JointLimits limits;
  double damping = 0.0;
  double friction = 0.0;
  bool movable() const { return type != JointType::kFixed; }
};

struct LinkDescription {
  std::string name;
  double mass = 0.0;  // kg
};

struct RobotDescription {
  std::string name;
  std::string source;  // the URDF file path
  std::string root_link;
  std::vector<LinkDescription> links;
  std::vector<JointDescription> joints;  // in URDF document order

  // Movable joints from the root to `tip` link, root first. Throws if tip is not a link.
  std::vector<const JointDescription*> chain_to(const std::string& tip) const;
  const JointDescription* joint(const std::string& name) const;  // nullptr if absent
  bool has_link(const std::string& name) const;
};

// Thrown for a missing, unparsable or unsupported URDF. The message names the file and the
// link or joint at fault and says what to do.
class UrdfError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

RobotDescription load_robot_description(const std::string& urdf_path);

}  // namespace twinpick::control
