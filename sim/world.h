// The MuJoCo world of one episode: the compiled scene (mjModel) and its state (mjData).
// One World per episode (MuJoCo 2.2.2 keeps equality activation in the model), so sweeps
// run episodes in parallel, each with its own World.
#pragma once

#include <mujoco/mujoco.h>

#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <vector>

#include "sim/scene.h"

namespace twinpick::sim {

struct ModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct DataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using ModelPtr = std::unique_ptr<mjModel, ModelDeleter>;
using DataPtr = std::unique_ptr<mjData, DataDeleter>;

// Compiles MJCF text with in-memory assets. Throws std::runtime_error with MuJoCo's message.
ModelPtr compile_mjcf(const std::string& mjcf, const std::map<std::string, std::string>& assets);

class World {
 public:
  // Compiles the scene, puts the robot at home and the parcels at their release poses.
  explicit World(SceneSpec spec);

  const mjModel* model() const { return model_.get(); }
  mjModel* model() { return model_.get(); }
  const mjData* data() const { return data_.get(); }
  mjData* data() { return data_.get(); }
  const SceneSpec& spec() const { return spec_; }

  int parcel_body(int index) const { return parcel_bodies_[index]; }
  int parcel_geom(int index) const { return parcel_geoms_[index]; }
  int parcel_qpos(int index) const { return parcel_qpos_[index]; }
  // parcel index of a body, or -1
  int parcel_of_body(int body) const;
  int camera_id(const std::string& name) const;  // throws if absent

  // Robot joints (arm, then gripper if any): qpos addresses and dof addresses.
  const std::vector<int>& robot_qpos() const { return robot_qpos_; }
  const std::vector<int>& robot_dofs() const { return robot_dofs_; }

  // qpos addresses of named joints, in the given order. Throws std::runtime_error naming a joint
  // the scene lacks.
  std::vector<int> joint_qpos(const std::vector<std::string>& joints) const;

  // Puts the arm at its home configuration with zero velocity, targets = home.
  void set_robot_home();
  // Pose of a parcel body in W.
  Eigen::Isometry3d X_WP(int index) const;
  // Pose of a body / camera in W (OpenCV camera frame for cameras).
  Eigen::Isometry3d X_WB(int body) const;
  Eigen::Isometry3d X_WC(int camera) const;

  // State for caching: qpos (nq) of the whole world.
  std::vector<double> qpos() const;
  // qvel = 0, then mj_forward (which normalizes quaternions in qpos: set_state(qpos()) may move
  // the last bits, so a state to restore exactly is one kept from before set_state)
  void set_state(const std::vector<double>& qpos);

 private:
  SceneSpec spec_;
  ModelPtr model_;
  DataPtr data_;
  std::vector<int> parcel_bodies_, parcel_geoms_, parcel_qpos_;
  std::vector<int> body_to_parcel_;
  std::vector<int> robot_qpos_, robot_dofs_, robot_actuators_;
};

}  // namespace twinpick::sim
