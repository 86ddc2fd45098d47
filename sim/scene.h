// Scene generation: a resolved Scenario becomes an MJCF cell (table, bins, robot with tool and
// cameras, parcels with QR labels) plus the metadata needed to run and score it. Deterministic:
// the same scenario gives the same bytes.
#pragma once

#include <Eigen/Geometry>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "sim/scenario.h"

namespace twinpick::sim {

// m, the walls (and floor) of the scene's open bins
constexpr double kBinWall = 0.008;

enum class ParcelShape { kBox, kCylinder };

// A parcel as generated (before settling). Frame P: at the centre, axes along the box edges
// (cylinder: z along the axis). The label lies on the +z face.
struct ParcelSpec {
  int index = 0;   // 0-based, the order of bodies "parcel_<index>"
  std::string id;  // "P0001"
  ParcelShape shape = ParcelShape::kBox;
  Eigen::Vector3d size;  // full extents x, y, z (cylinder: diameter, diameter, height), m
  double mass = 0.0;     // kg
  bool has_label = false;
  std::string payload;  // label text ("" without label)
  int bin_id = -1;      // destination bin named by the label
  bool label_damaged = false;
  double label_size = 0.0;                                 // edge of the square label, m
  Eigen::Vector2d label_offset = Eigen::Vector2d::Zero();  // label centre on the +z face (P x, y)
  Eigen::Vector3d color;                                   // rgb 0..1
  Eigen::Isometry3d X_WP_drop = Eigen::Isometry3d::Identity();  // release pose
};

// A camera as placed in the model. Stereo rigs appear as two of these.
struct CameraSpec {
  std::string name;  // MuJoCo camera name, e.g. "stereo_left"
  CameraKind kind = CameraKind::kFixed;
  std::string parent_link;  // wrist cameras: the robot link it rides on
  int width = 0;
  int height = 0;
  double fovy_deg = 0.0;
  double noise_sigma = 0.0;
  double k1 = 0.0;
  double k2 = 0.0;
  // render canvas (larger than the image when distortion needs pixels from outside the view)
  int render_width = 0;
  int render_height = 0;
  double render_fovy_deg = 0.0;
};

struct RobotSpec {
  std::string model;  // "ur5e"
  std::string urdf_path;
  std::vector<std::string> joints;  // actuated arm joints, in order (gripper excluded)
  std::vector<double> home;         // rad, same order
  std::string flange_link;          // link the tool is mounted on
  std::string gripper_joint;        // jaw tool: the gripper joint ("" for suction)
  double gripper_open = 0.0;        // rad
  double gripper_closed = 0.0;      // rad
  // jaw tools, in the tool point's frame E (the "tcp" site: z the approach, y the closing
  // direction, from the fixed jaw toward the moving one)
  double jaw_fixed_pad = 0.0;  // m from E to the fixed jaw's pad face, along -y
  double jaw_reach = 0.0;      // m the fingertips reach past E along z
  double jaw_max_width = 0.0;  // m, the widest object the open jaw takes with a margin
  std::vector<std::pair<double, double>> jaw_gap_table;  // (q rad, pad gap m), gap increasing
  ToolKind tool = ToolKind::kSuction;
  double suction_force = 0.0;      // N, vacuum * cup area
  double suction_vacuum_pa = 0.0;  // Pa below ambient
};

struct SceneSpec {
  std::string mjcf;                           // the scene, MJCF text
  std::map<std::string, std::string> assets;  // VFS files (PNG textures) by name
  std::vector<ParcelSpec> parcels;
  std::vector<CameraSpec> cameras;
  RobotSpec robot;
  int offscreen_width = 0;
  int offscreen_height = 0;
};

// Builds the scene for a resolved scenario. Errors that only show here (an unknown robot model,
// a camera parent link the robot lacks, a bin that overlaps the table) throw ScenarioError with
// "file:line: path: what".
SceneSpec build_scene(const Scenario& scenario);

// R_WC of an OpenCV camera frame from a scenario pose (look_at/up or rpy).
Eigen::Matrix3d camera_rotation(const Pose& pose);
// R from rpy: Rz(y) Ry(p) Rx(r)
Eigen::Matrix3d rpy_rotation(const Vec3& rpy);

}  // namespace twinpick::sim
