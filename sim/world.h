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

// One mj_step, guarded against MuJoCo's phantom box-box contacts: its box-box collider can
// report, besides the true contact of two boxes that touch, a second one as deep as a box is
// wide (mujoco issue 3476, still open in 3.x; seen here as 17 cm between two parcels that
// touched at a corner); the solver fires both boxes apart (7-11 m/s for the two alone, up to
// 14 m/s in a pile) and a pile of parcels explodes off the table. A step that used a box-box
// contact deeper than kPhantomDepth, and deeper than the two boxes overlap (separating axes),
// is taken again from the same state with that pair's contacts left out (its true contact is
// lost while the phantom lasts, a few 2 ms steps). Returns how many times the step was taken
// again (0 for none; at most 3, after which the step is kept as it is). Sets MuJoCo's global contact filter (which keeps MuJoCo's own weld, parent and
// contype/conaffinity rules); `scratch` holds the saved state. Thread-safe: the pairs left out
// are per thread.
inline constexpr double kPhantomDepth = 0.02;  // m: real contacts here are < 2 mm deep
int step_without_phantoms(const mjModel* m, mjData* d, std::vector<double>& scratch);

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

  // One step_without_phantoms (above); returns how many times it was taken again.
  int step();
  int phantom_contacts() const { return phantoms_; }  // dropped since construction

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
  int phantoms_ = 0;
  std::vector<double> saved_;  // step(): the state before it
};

}  // namespace twinpick::sim
