#include "control/chain.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

namespace twinpick::control {

namespace {

std::string joint_type_name(JointType type) {
  switch (type) {
    case JointType::kRevolute:
      return "revolute";
    case JointType::kContinuous:
      return "continuous";
    case JointType::kPrismatic:
      return "prismatic";
    case JointType::kFixed:
      return "fixed";
  }
  return "unknown";
}

}  // namespace

Chain::Chain(const RobotDescription& robot, const std::string& tip)
    : source_(robot.source), root_link_(robot.root_link), tip_link_(tip) {
  const std::string where =
      (source_.empty() ? robot.name : source_) + ": chain " + root_link_ + " -> " + tip + ": ";
  if (!robot.has_link(tip)) {
    std::string names;
    for (const auto& l : robot.links) names += (names.empty() ? "" : ", ") + l.name;
    throw UrdfError(where + "no link named '" + tip + "' (links: " + names + ")");
  }
  // every joint from the root to the tip, fixed ones included, root first
  std::map<std::string, const JointDescription*> joint_of_child;
  for (const auto& j : robot.joints) joint_of_child[j.child_link] = &j;
  std::vector<const JointDescription*> path;
  for (std::string link = tip; link != root_link_;) {
    const auto it = joint_of_child.find(link);
    if (it == joint_of_child.end()) {
      throw UrdfError(where + "link '" + link + "' has no parent joint and is not the root '" +
                      root_link_ + "'");
    }
    if (path.size() > robot.joints.size()) throw UrdfError(where + "the joints form a loop");
    path.insert(path.begin(), it->second);
    link = it->second->parent_link;
  }

  // fold fixed joints into the next movable joint's origin, or into the tool offset
  Eigen::Isometry3d X_fixed = Eigen::Isometry3d::Identity();
  for (const JointDescription* j : path) {
    if (!j->movable()) {
      X_fixed = X_fixed * j->X_PJ;
      continue;
    }
    if (j->type != JointType::kRevolute && j->type != JointType::kContinuous &&
        j->type != JointType::kPrismatic) {
      throw UrdfError(where + "joint '" + j->name + "': unsupported type " +
                      joint_type_name(j->type));
    }
    if (std::abs(j->axis.norm() - 1.0) > 1e-9) {
      throw UrdfError(where + "joint '" + j->name + "': axis is not unit length");
    }
    ChainJoint c;
    c.name = j->name;
    c.type = j->type;
    c.child_link = j->child_link;
    c.X_PJ = X_fixed * j->X_PJ;
    c.axis = j->axis;
    c.limits = j->limits;
    joints_.push_back(c);
    X_fixed = Eigen::Isometry3d::Identity();
  }
  X_LT_ = X_fixed;
  if (joints_.empty()) {
    throw UrdfError(where + "no movable joint between the root and the tip (a chain needs at " +
                    "least one revolute, continuous or prismatic joint)");
  }

  const int n = dof();
  lower_.resize(n);
  upper_.resize(n);
  velocity_.resize(n);
  effort_.resize(n);
  reach_ = 0.0;
  for (int i = 0; i < n; ++i) {
    const ChainJoint& c = joints_[i];
    joint_names_.push_back(c.name);
    lower_[i] = c.limits.lower;
    upper_[i] = c.limits.upper;
    velocity_[i] = c.limits.velocity;
    effort_[i] = c.limits.effort;
    Step s;
    s.R_PJ = c.X_PJ.linear();
    s.p_PJ = c.X_PJ.translation();
    s.axis = c.axis;
    s.axis_index = -1;
    s.axis_sign = 1.0;
    for (int k = 0; k < 3; ++k) {
      if (c.axis[(k + 1) % 3] == 0.0 && c.axis[(k + 2) % 3] == 0.0) {
        s.axis_index = k;
        s.axis_sign = c.axis[k] > 0 ? 1.0 : -1.0;
      }
    }
    s.prismatic = c.type == JointType::kPrismatic;
    steps_.push_back(s);
    // reach: every link length after the first joint, plus prismatic travel
    if (i > 0) reach_ += s.p_PJ.norm();
    if (s.prismatic) {
      const double travel = std::max(std::abs(c.limits.lower), std::abs(c.limits.upper));
      reach_ += std::isfinite(travel) ? travel : std::numeric_limits<double>::infinity();
    }
  }
  R_LT_ = X_LT_.linear();
  p_LT_ = X_LT_.translation();
  reach_ += p_LT_.norm();
}

bool Chain::within_limits(const Eigen::Ref<const Eigen::VectorXd>& q, double tolerance) const {
  for (int i = 0; i < dof(); ++i) {
    if (!(q[i] >= lower_[i] - tolerance && q[i] <= upper_[i] + tolerance)) return false;
  }
  return true;
}

void Chain::clamp(Eigen::Ref<Eigen::VectorXd> q) const {
  for (int i = 0; i < dof(); ++i) q[i] = std::min(std::max(q[i], lower_[i]), upper_[i]);
}

ChainData::ChainData(const Chain& chain)
    : R_BL(chain.dof()), p_BL(chain.dof()), z_B(chain.dof()), J(6, chain.dof()) {
  J.setZero();
}

void forward_kinematics(const Chain& chain, const Eigen::Ref<const Eigen::VectorXd>& q,
                        ChainData& data) {
  const auto& steps = chain.steps();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const Chain::Step& s = steps[i];
    p += R * s.p_PJ;
    R = R * s.R_PJ;
    if (s.prismatic) {
      data.z_B[i] = R * s.axis;
      p += data.z_B[i] * q[i];
    } else if (s.axis_index >= 0) {
      // R * Rot(+-e_k, q): columns a = k+1 and b = k+2 turn
      data.z_B[i] = s.axis_sign * R.col(s.axis_index);
      const double angle = s.axis_sign * q[i];
      const double c = std::cos(angle), sn = std::sin(angle);
      const int a = (s.axis_index + 1) % 3, b = (s.axis_index + 2) % 3;
      const Eigen::Vector3d col_a = R.col(a);
      R.col(a) = c * col_a + sn * R.col(b);
      R.col(b) = c * R.col(b) - sn * col_a;
    } else {
      data.z_B[i] = R * s.axis;
      R = R * Eigen::AngleAxisd(q[i], s.axis).toRotationMatrix();
    }
    data.R_BL[i] = R;
    data.p_BL[i] = p;
  }
  data.X_BT.linear() = R * chain.R_LT();
  data.X_BT.translation() = p + R * chain.p_LT();
}

const Eigen::Isometry3d& tip_pose(const Chain& chain, const Eigen::Ref<const Eigen::VectorXd>& q,
                                  ChainData& data) {
  forward_kinematics(chain, q, data);
  return data.X_BT;
}

Eigen::Isometry3d link_pose(const ChainData& data, int i) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = data.R_BL[i];
  X.translation() = data.p_BL[i];
  return X;
}

void jacobian_from_kinematics(const Chain& chain, ChainData& data) {
  const Eigen::Vector3d p_BT = data.X_BT.translation();
  for (int i = 0; i < chain.dof(); ++i) {
    if (chain.steps()[i].prismatic) {
      data.J.col(i).head<3>() = data.z_B[i];
      data.J.col(i).tail<3>().setZero();
    } else {
      data.J.col(i).head<3>() = data.z_B[i].cross(p_BT - data.p_BL[i]);
      data.J.col(i).tail<3>() = data.z_B[i];
    }
  }
}

const Eigen::Matrix<double, 6, Eigen::Dynamic>& jacobian(const Chain& chain,
                                                         const Eigen::Ref<const Eigen::VectorXd>& q,
                                                         ChainData& data) {
  forward_kinematics(chain, q, data);
  jacobian_from_kinematics(chain, data);
  return data.J;
}

double manipulability(const Chain& chain, const Eigen::Ref<const Eigen::VectorXd>& q,
                      ChainData& data) {
  jacobian(chain, q, data);
  double det = 0.0;
  if (chain.dof() >= 6) {
    const Eigen::Matrix<double, 6, 6> JJt = data.J * data.J.transpose();
    det = JJt.determinant();
  } else {
    // n < 6: the nonzero singular values of J are those of J^T J (n x n, n <= 5)
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 5, 5> JtJ =
        data.J.transpose() * data.J;
    det = JtJ.determinant();
  }
  return std::sqrt(std::max(det, 0.0));
}

double axial_push(const Chain& chain, const Eigen::Ref<const Eigen::VectorXd>& q,
                  const Eigen::Isometry3d& X_TE, const Eigen::Vector3d& z_T,
                  const Eigen::Ref<const Eigen::VectorXd>& d_tau, ChainData& data) {
  jacobian(chain, q, data);
  const Eigen::Matrix3d R_BT = data.X_BT.linear();
  const Eigen::Vector3d r_B = R_BT * X_TE.translation();
  const Eigen::Vector3d z_B = R_BT * z_T.normalized();
  // joint efforts per newton along z_B at the point: J_E^T z_B, J_E = J_v - [r]x J_w
  Eigen::VectorXd g(chain.dof());
  for (int i = 0; i < chain.dof(); ++i) {
    const Eigen::Vector3d jv = data.J.col(i).head<3>() - r_B.cross(Eigen::Vector3d(data.J.col(i).tail<3>()));
    g(i) = jv.dot(z_B);
  }
  const double gg = g.squaredNorm();
  return gg > 1e-12 ? g.dot(d_tau) / gg : 0.0;
}

}  // namespace twinpick::control
