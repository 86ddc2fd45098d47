#include "control/robot_description.h"

#include <urdf_parser/urdf_parser.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

namespace twinpick::control {

namespace {

Eigen::Isometry3d to_isometry(const urdf::Pose& pose) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(pose.position.x, pose.position.y, pose.position.z);
  const Eigen::Quaterniond q(pose.rotation.w, pose.rotation.x, pose.rotation.y, pose.rotation.z);
  X.linear() = q.normalized().toRotationMatrix();
  return X;
}

}  // namespace

RobotDescription load_robot_description(const std::string& urdf_path) {
  std::ifstream in(urdf_path);
  if (!in) {
    throw UrdfError(urdf_path + ": cannot open URDF (check the path, or robot.model in the scenario)");
  }
  std::stringstream text;
  text << in.rdbuf();
  const urdf::ModelInterfaceSharedPtr model = urdf::parseURDF(text.str());
  if (!model) {
    throw UrdfError(urdf_path + ": not a valid URDF (urdfdom could not parse it; check the XML, "
                                "every joint's parent/child links and a single root link)");
  }
  RobotDescription robot;
  robot.name = model->getName();
  robot.source = urdf_path;
  robot.root_link = model->getRoot() ? model->getRoot()->name : "";

  // urdfdom keeps links and joints in maps; recover document order from the file for joints
  // so that joint order is the author's (it is the order of q everywhere in twinpick)
  std::vector<std::string> joint_order;
  {
    const std::string& s = text.str();
    std::size_t pos = 0;
    while ((pos = s.find("<joint", pos)) != std::string::npos) {
      const std::size_t name_at = s.find("name", pos);
      const std::size_t q1 = s.find_first_of("\"'", name_at);
      const std::size_t q2 = s.find(s[q1], q1 + 1);
      if (name_at == std::string::npos || q1 == std::string::npos || q2 == std::string::npos) break;
      joint_order.push_back(s.substr(q1 + 1, q2 - q1 - 1));
      pos = q2;
    }
  }
  for (const auto& [name, link] : model->links_) {
    LinkDescription l;
    l.name = name;
    if (link->inertial) l.mass = link->inertial->mass;
    robot.links.push_back(l);
  }
  for (const auto& name : joint_order) {
    const auto it = model->joints_.find(name);
    if (it == model->joints_.end()) continue;  // "<joint" inside a comment or another element
    const urdf::Joint& j = *it->second;
    JointDescription d;
    d.name = j.name;
    d.parent_link = j.parent_link_name;
    d.child_link = j.child_link_name;
    d.X_PJ = to_isometry(j.parent_to_joint_origin_transform);
    switch (j.type) {
      case urdf::Joint::REVOLUTE: d.type = JointType::kRevolute; break;
      case urdf::Joint::CONTINUOUS: d.type = JointType::kContinuous; break;
      case urdf::Joint::PRISMATIC: d.type = JointType::kPrismatic; break;
      case urdf::Joint::FIXED: d.type = JointType::kFixed; break;
      default:
        throw UrdfError(urdf_path + ": joint '" + j.name +
                        "': unsupported type (twinpick supports revolute, continuous, prismatic "
                        "and fixed joints)");
    }
    if (d.movable()) {
      const Eigen::Vector3d axis(j.axis.x, j.axis.y, j.axis.z);
      if (axis.norm() < 1e-9) throw UrdfError(urdf_path + ": joint '" + j.name + "': zero axis");
      d.axis = axis.normalized();
      if (d.type == JointType::kContinuous) {
        d.limits.lower = -std::numeric_limits<double>::infinity();
        d.limits.upper = std::numeric_limits<double>::infinity();
      }
      if (j.limits) {
        if (d.type != JointType::kContinuous) {
          d.limits.lower = j.limits->lower;
          d.limits.upper = j.limits->upper;
        }
        d.limits.velocity = j.limits->velocity;
        d.limits.effort = j.limits->effort;
      } else if (d.type != JointType::kContinuous) {
        throw UrdfError(urdf_path + ": joint '" + j.name + "': <limit> is required for " +
                        (d.type == JointType::kRevolute ? "revolute" : "prismatic") + " joints");
      }
      if (d.limits.lower > d.limits.upper) {
        throw UrdfError(urdf_path + ": joint '" + j.name + "': limit lower > upper");
      }
    }
    if (j.dynamics) {
      d.damping = j.dynamics->damping;
      d.friction = j.dynamics->friction;
    }
    robot.joints.push_back(d);
  }
  return robot;
}

const JointDescription* RobotDescription::joint(const std::string& joint_name) const {
  for (const auto& j : joints)
    if (j.name == joint_name) return &j;
  return nullptr;
}

bool RobotDescription::has_link(const std::string& link_name) const {
  for (const auto& l : links)
    if (l.name == link_name) return true;
  return false;
}

std::vector<const JointDescription*> RobotDescription::chain_to(const std::string& tip) const {
  if (!has_link(tip)) throw UrdfError(source + ": no link named '" + tip + "'");
  std::map<std::string, const JointDescription*> joint_of_child;
  for (const auto& j : joints) joint_of_child[j.child_link] = &j;
  std::vector<const JointDescription*> chain;
  std::string link = tip;
  while (link != root_link) {
    const auto it = joint_of_child.find(link);
    if (it == joint_of_child.end()) break;
    if (it->second->movable()) chain.insert(chain.begin(), it->second);
    link = it->second->parent_link;
  }
  return chain;
}

}  // namespace twinpick::control
