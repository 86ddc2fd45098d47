#include "sim/world.h"

#include <Eigen/Core>
#include <algorithm>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace twinpick::sim {

namespace {

// times a step is taken again at most
constexpr int kMaxRetakes = 3;

// geom pairs whose contacts World::step leaves out of the step it takes again (this thread's)
thread_local std::vector<std::pair<int, int>> t_excluded;

// the pairs left out, then MuJoCo 2.2.2's own filter (which a user filter replaces): geoms of
// one weld body, or of a body and its parent (unless disabled), and contype/conaffinity
int contact_filter(const mjModel* m, mjData*, int g1, int g2) {
  for (const auto& [a, b] : t_excluded)
    if ((a == g1 && b == g2) || (a == g2 && b == g1)) return 1;
  const int w1 = m->body_weldid[m->geom_bodyid[g1]], w2 = m->body_weldid[m->geom_bodyid[g2]];
  if (w1 == w2) return 1;
  const int p1 = m->body_weldid[m->body_parentid[w1]], p2 = m->body_weldid[m->body_parentid[w2]];
  const bool filter_parent = !(m->opt.disableflags & mjDSBL_FILTERPARENT) && w1 && w2;
  if (filter_parent && (w1 == p2 || w2 == p1)) return 1;
  const bool meet = (m->geom_contype[g1] & m->geom_conaffinity[g2]) ||
                    (m->geom_contype[g2] & m->geom_conaffinity[g1]);
  return meet ? 0 : 1;
}

// how deep two boxes (MuJoCo geoms) truly interpenetrate: the least overlap of their
// projections over the 15 separating axes (negative: they are apart by at least that much)
double box_box_depth(const mjModel* m, const mjData* d, int g1, int g2) {
  Eigen::Matrix3d A, B;  // columns: the boxes' axes in W
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      A(r, c) = d->geom_xmat[9 * g1 + 3 * r + c];
      B(r, c) = d->geom_xmat[9 * g2 + 3 * r + c];
    }
  const Eigen::Vector3d a(m->geom_size + 3 * g1), b(m->geom_size + 3 * g2);
  const Eigen::Vector3d t = Eigen::Vector3d(d->geom_xpos + 3 * g2) - Eigen::Vector3d(d->geom_xpos + 3 * g1);
  double depth = std::numeric_limits<double>::infinity();
  auto axis = [&](Eigen::Vector3d l) {
    const double n = l.norm();
    if (n < 1e-9) return;  // parallel edges: a face axis covers it
    l /= n;
    const double ra = a.dot((A.transpose() * l).cwiseAbs()), rb = b.dot((B.transpose() * l).cwiseAbs());
    depth = std::min(depth, ra + rb - std::abs(t.dot(l)));
  };
  for (int i = 0; i < 3; ++i) {
    axis(A.col(i));
    axis(B.col(i));
    for (int j = 0; j < 3; ++j) axis(A.col(i).cross(B.col(j)));
  }
  return depth;
}

}  // namespace

ModelPtr compile_mjcf(const std::string& mjcf, const std::map<std::string, std::string>& assets) {
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  auto add = [&](const std::string& name, const std::string& bytes) {
    if (mj_makeEmptyFileVFS(vfs.get(), name.c_str(), static_cast<int>(bytes.size())) != 0) {
      throw std::runtime_error("MuJoCo VFS: cannot add " + name +
                               " (too many or too large assets)");
    }
    const int i = mj_findFileVFS(vfs.get(), name.c_str());
    std::memcpy(vfs->filedata[i], bytes.data(), bytes.size());
  };
  add("scene.xml", mjcf);
  for (const auto& [name, bytes] : assets) add(name, bytes);
  char error[1024] = "";
  mjModel* m = mj_loadXML("scene.xml", vfs.get(), error, sizeof(error));
  mj_deleteVFS(vfs.get());
  if (!m) throw std::runtime_error(std::string("MuJoCo could not compile the scene: ") + error);
  return ModelPtr(m);
}

World::World(SceneSpec spec) : spec_(std::move(spec)) {
  model_ = compile_mjcf(spec_.mjcf, spec_.assets);
  data_ = DataPtr(mj_makeData(model_.get()));
  const mjModel* m = model_.get();
  body_to_parcel_.assign(m->nbody, -1);
  for (const ParcelSpec& p : spec_.parcels) {
    const std::string name = "parcel_" + std::to_string(p.index);
    const int body = mj_name2id(m, mjOBJ_BODY, name.c_str());
    const int geom = mj_name2id(m, mjOBJ_GEOM, name.c_str());
    const int joint = mj_name2id(m, mjOBJ_JOINT, name.c_str());
    if (body < 0 || geom < 0 || joint < 0) throw std::logic_error("scene lacks " + name);
    parcel_bodies_.push_back(body);
    parcel_geoms_.push_back(geom);
    parcel_qpos_.push_back(m->jnt_qposadr[joint]);
    body_to_parcel_[body] = p.index;
  }
  std::vector<std::string> joints = spec_.robot.joints;
  if (!spec_.robot.gripper_joint.empty()) joints.push_back(spec_.robot.gripper_joint);
  for (const auto& j : joints) {
    const int id = mj_name2id(m, mjOBJ_JOINT, j.c_str());
    const int act = mj_name2id(m, mjOBJ_ACTUATOR, j.c_str());
    if (id < 0 || act < 0) throw std::logic_error("scene lacks robot joint/actuator " + j);
    robot_qpos_.push_back(m->jnt_qposadr[id]);
    robot_dofs_.push_back(m->jnt_dofadr[id]);
    robot_actuators_.push_back(act);
  }
  set_robot_home();
}

int World::parcel_of_body(int body) const {
  return body >= 0 && body < static_cast<int>(body_to_parcel_.size()) ? body_to_parcel_[body] : -1;
}

int World::camera_id(const std::string& name) const {
  const int id = mj_name2id(model_.get(), mjOBJ_CAMERA, name.c_str());
  if (id < 0) throw std::invalid_argument("no camera named '" + name + "' in the scene");
  return id;
}

std::vector<int> World::joint_qpos(const std::vector<std::string>& joints) const {
  std::vector<int> out;
  for (const auto& name : joints) {
    const int j = mj_name2id(model_.get(), mjOBJ_JOINT, name.c_str());
    if (j < 0) throw std::runtime_error("joint '" + name + "' is not in the scene");
    out.push_back(model_->jnt_qposadr[j]);
  }
  return out;
}

void World::set_robot_home() {
  mjData* d = data_.get();
  const auto& home = spec_.robot.home;
  for (std::size_t i = 0; i < robot_qpos_.size(); ++i) {
    double q = 0.0;
    if (i < home.size()) {
      q = home[i];
    } else {
      q = spec_.robot.gripper_open;  // the gripper starts open
    }
    d->qpos[robot_qpos_[i]] = q;
    d->qvel[robot_dofs_[i]] = 0.0;
    d->ctrl[robot_actuators_[i]] = q;
  }
  mj_forward(model_.get(), d);
}

Eigen::Isometry3d World::X_WB(int body) const {
  const mjData* d = data_.get();
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    X.translation()[r] = d->xpos[3 * body + r];
    for (int c = 0; c < 3; ++c) X.linear()(r, c) = d->xmat[9 * body + 3 * r + c];
  }
  return X;
}

Eigen::Isometry3d World::X_WP(int index) const { return X_WB(parcel_bodies_[index]); }

Eigen::Isometry3d World::X_WC(int camera) const {
  const mjData* d = data_.get();
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    X.translation()[r] = d->cam_xpos[3 * camera + r];
    for (int c = 0; c < 3; ++c) X.linear()(r, c) = d->cam_xmat[9 * camera + 3 * r + c];
  }
  // MuJoCo camera (x right, y up, -z forward) -> OpenCV (x right, y down, z forward)
  X.linear().col(1) *= -1.0;
  X.linear().col(2) *= -1.0;
  return X;
}

std::vector<double> World::qpos() const {
  return std::vector<double>(data_->qpos, data_->qpos + model_->nq);
}

void World::set_state(const std::vector<double>& qpos) {
  if (static_cast<int>(qpos.size()) != model_->nq) {
    throw std::invalid_argument("state has " + std::to_string(qpos.size()) + " positions, model " +
                                std::to_string(model_->nq));
  }
  mj_resetData(model_.get(), data_.get());
  std::copy(qpos.begin(), qpos.end(), data_->qpos);
  for (std::size_t i = 0; i < robot_qpos_.size(); ++i) {
    data_->ctrl[robot_actuators_[i]] = qpos[robot_qpos_[i]];
  }
  mj_forward(model_.get(), data_.get());
}

int step_without_phantoms(const mjModel* m, mjData* d, std::vector<double>& scratch) {
  mjcb_contactfilter = contact_filter;
  // the state mj_step starts from (the inputs, ctrl and applied forces, it does not change)
  const int nq = m->nq, nv = m->nv, na = m->na;
  scratch.resize(static_cast<std::size_t>(nq + 2 * nv + na + 1));
  double* p = scratch.data();
  std::copy(d->qpos, d->qpos + nq, p);
  std::copy(d->qvel, d->qvel + nv, p + nq);
  std::copy(d->qacc_warmstart, d->qacc_warmstart + nv, p + nq + nv);
  std::copy(d->act, d->act + na, p + nq + 2 * nv);
  p[nq + 2 * nv + na] = d->time;
  t_excluded.clear();
  int dropped = 0;
  for (int attempt = 0;; ++attempt) {
    mj_step(m, d);
    // (the last try is kept whatever it used: the step must advance)
    if (attempt == kMaxRetakes) break;
    // the contacts this step used (computed at its start)
    bool phantom = false;
    for (int i = 0; i < d->ncon; ++i) {
      const mjContact& c = d->contact[i];
      if (c.dist >= -kPhantomDepth || m->geom_type[c.geom1] != mjGEOM_BOX ||
          m->geom_type[c.geom2] != mjGEOM_BOX)
        continue;
      // deeper than the boxes overlap (a jaw may squeeze a parcel deep for real)
      if (-c.dist < box_box_depth(m, d, c.geom1, c.geom2) + 0.5 * kPhantomDepth) continue;
      t_excluded.emplace_back(c.geom1, c.geom2);
      phantom = true;
    }
    if (!phantom) break;
    ++dropped;
    std::copy(p, p + nq, d->qpos);
    std::copy(p + nq, p + nq + nv, d->qvel);
    std::copy(p + nq + nv, p + nq + 2 * nv, d->qacc_warmstart);
    std::copy(p + nq + 2 * nv, p + nq + 2 * nv + na, d->act);
    d->time = p[nq + 2 * nv + na];
  }
  t_excluded.clear();
  return dropped;
}

int World::step() {
  const int dropped = step_without_phantoms(model_.get(), data_.get(), saved_);
  phantoms_ += dropped;
  return dropped;
}

}  // namespace twinpick::sim
