#include "control/robot_description.h"

#include <console_bridge/console.h>
#include <urdf_parser/urdf_parser.h>

#include <cctype>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <set>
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

// urdfdom reports why a parse failed only through console_bridge; collect its errors so that
// UrdfError can name the joint or link at fault (everything else goes to the previous handler)
class ErrorCollector : public console_bridge::OutputHandler {
 public:
  explicit ErrorCollector(console_bridge::OutputHandler* previous) : previous_(previous) {}
  void log(const std::string& text, console_bridge::LogLevel level, const char* filename,
           int line) override {
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_ERROR) {
      if (!errors_.empty()) errors_ += "; ";
      errors_ += text;
    } else if (previous_ != nullptr) {
      previous_->log(text, level, filename, line);
    }
  }
  const std::string& errors() const { return errors_; }

 private:
  console_bridge::OutputHandler* previous_;
  std::string errors_;
};

// parses with urdfdom; on failure the urdfdom messages (empty if none) are in `errors`
urdf::ModelInterfaceSharedPtr parse_urdf(const std::string& xml, std::string& errors) {
  // the console_bridge handler is process-wide: one parse at a time
  static std::mutex mutex;
  const std::lock_guard<std::mutex> lock(mutex);
  ErrorCollector collector(console_bridge::getOutputHandler());
  console_bridge::useOutputHandler(&collector);
  urdf::ModelInterfaceSharedPtr model;
  try {
    model = urdf::parseURDF(xml);
  } catch (const std::exception& e) {
    errors = e.what();
  }
  console_bridge::restorePreviousOutputHandler();
  if (errors.empty()) errors = collector.errors();
  return model;
}

// value of attribute `key` in the text of one start tag, e.g. `<joint name="a" type="fixed">`
std::string attribute(const std::string& tag, const std::string& key) {
  std::size_t pos = 0;
  while ((pos = tag.find(key, pos)) != std::string::npos) {
    const bool starts_word = pos > 0 && std::isspace(static_cast<unsigned char>(tag[pos - 1]));
    std::size_t at = pos + key.size();
    while (at < tag.size() && std::isspace(static_cast<unsigned char>(tag[at]))) ++at;
    if (starts_word && at < tag.size() && tag[at] == '=') {
      ++at;
      while (at < tag.size() && std::isspace(static_cast<unsigned char>(tag[at]))) ++at;
      if (at < tag.size() && (tag[at] == '"' || tag[at] == '\'')) {
        const std::size_t end = tag.find(tag[at], at + 1);
        if (end != std::string::npos) return tag.substr(at + 1, end - at - 1);
      }
    }
    pos += key.size();
  }
  return "";
}

// names of the <joint> elements that are children of the root element, in document order.
// urdfdom keeps joints in a map, but joint order is the order of q everywhere in twinpick.
// Only direct children count: <transmission> and <gazebo> blocks hold <joint name=...> too.
// The text is well formed (urdfdom parsed it), so a scanner that skips comments, CDATA,
// processing instructions and quoted attribute values is enough.
std::vector<std::string> top_level_joint_names(const std::string& s) {
  std::vector<std::string> names;
  std::set<std::string> seen;
  int depth = 0;  // number of open elements
  std::size_t pos = 0;
  const auto skip_past = [&](const char* end) {
    const std::size_t at = s.find(end, pos);
    pos = at == std::string::npos ? s.size() : at + std::char_traits<char>::length(end);
  };
  while ((pos = s.find('<', pos)) != std::string::npos) {
    if (s.compare(pos, 4, "<!--") == 0) {
      skip_past("-->");
    } else if (s.compare(pos, 9, "<![CDATA[") == 0) {
      skip_past("]]>");
    } else if (s.compare(pos, 2, "<?") == 0) {
      skip_past("?>");
    } else if (s.compare(pos, 2, "<!") == 0) {
      skip_past(">");
    } else if (s.compare(pos, 2, "</") == 0) {
      --depth;
      skip_past(">");
    } else {
      // a start tag: find its end outside quoted attribute values
      std::size_t end = pos + 1;
      char quote = 0;
      for (; end < s.size(); ++end) {
        if (quote != 0) {
          if (s[end] == quote) quote = 0;
        } else if (s[end] == '"' || s[end] == '\'') {
          quote = s[end];
        } else if (s[end] == '>') {
          break;
        }
      }
      if (end >= s.size()) break;
      const std::string tag = s.substr(pos, end - pos + 1);
      std::size_t name_end = 1;
      while (name_end < tag.size() && !std::isspace(static_cast<unsigned char>(tag[name_end])) &&
             tag[name_end] != '/' && tag[name_end] != '>') {
        ++name_end;
      }
      if (depth == 1 && tag.compare(1, name_end - 1, "joint") == 0 && name_end == 6) {
        const std::string name = attribute(tag, "name");
        if (!name.empty() && seen.insert(name).second) names.push_back(name);
      }
      if (tag[tag.size() - 2] != '/') ++depth;
      pos = end + 1;
    }
  }
  return names;
}

}  // namespace

RobotDescription load_robot_description(const std::string& urdf_path) {
  std::ifstream in(urdf_path);
  if (!in) {
    throw UrdfError(urdf_path +
                    ": cannot open URDF (check the path, or robot.model in the scenario)");
  }
  std::stringstream text;
  text << in.rdbuf();
  std::string parse_errors;
  const urdf::ModelInterfaceSharedPtr model = parse_urdf(text.str(), parse_errors);
  if (!model) {
    throw UrdfError(urdf_path + ": not a valid URDF (urdfdom: " +
                    (parse_errors.empty() ? std::string("no details") : parse_errors) +
                    "; check the XML, every joint's parent/child links, <limit> on revolute and "
                    "prismatic joints, and a single root link)");
  }
  RobotDescription robot;
  robot.name = model->getName();
  robot.source = urdf_path;
  robot.root_link = model->getRoot() ? model->getRoot()->name : "";

  // urdfdom keeps links and joints in maps; recover document order from the file for joints
  // so that joint order is the author's (it is the order of q everywhere in twinpick)
  const std::vector<std::string> joint_order = top_level_joint_names(text.str());
  for (const auto& [name, link] : model->links_) {
    LinkDescription l;
    l.name = name;
    if (link->inertial) l.mass = link->inertial->mass;
    robot.links.push_back(l);
  }
  for (const auto& name : joint_order) {
    const auto it = model->joints_.find(name);
    if (it == model->joints_.end()) continue;  // not a joint urdfdom kept
    const urdf::Joint& j = *it->second;
    JointDescription d;
    d.name = j.name;
    d.parent_link = j.parent_link_name;
    d.child_link = j.child_link_name;
    d.X_PJ = to_isometry(j.parent_to_joint_origin_transform);
    switch (j.type) {
      case urdf::Joint::REVOLUTE:
        d.type = JointType::kRevolute;
        break;
      case urdf::Joint::CONTINUOUS:
        d.type = JointType::kContinuous;
        break;
      case urdf::Joint::PRISMATIC:
        d.type = JointType::kPrismatic;
        break;
      case urdf::Joint::FIXED:
        d.type = JointType::kFixed;
        break;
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
  if (robot.joints.size() != model->joints_.size()) {
    throw UrdfError(urdf_path + ": found " + std::to_string(robot.joints.size()) + " of the " +
                    std::to_string(model->joints_.size()) +
                    " joints as children of <robot> (joint order is document order; keep every "
                    "<joint> directly under <robot>)");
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
