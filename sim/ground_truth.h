// Ground truth of a settled scene: exact parcel poses, sizes, labels, top faces, visibility and
// stacking. Kept apart from the stack: only evaluation and report code reads it.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <map>
#include <string>
#include <vector>

#include "sim/renderer.h"
#include "sim/world.h"

namespace twinpick::sim {

struct ParcelTruth {
  int index = 0;
  std::string id;
  ParcelShape shape = ParcelShape::kBox;
  Eigen::Vector3d size;  // full extents in P, m
  double mass = 0.0;     // kg
  bool has_label = false;
  std::string payload;
  int bin_id = -1;
  bool label_readable = false;  // a label exists and is not damaged
  bool label_up = false;        // the labelled +z face is the top face
  Eigen::Vector3d label_center_W = Eigen::Vector3d::Zero();
  Eigen::Isometry3d X_WP = Eigen::Isometry3d::Identity();
  // top face: the face whose outward normal is closest to +z in W. axis: "+z", "-x", ...
  // Corners counter-clockwise seen from above. A cylinder lying on its side reports the
  // rectangle of its footprint at its top height.
  std::string top_axis;
  std::array<Eigen::Vector3d, 4> top_corners_W;
  Eigen::Vector3d top_center_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d top_normal_W = Eigen::Vector3d::UnitZ();
  bool on_table = false;                // centre above the table top, within its outline
  std::vector<std::string> resting_on;  // parcels this one lies on (contact normal > 17 deg up)
  bool fully_exposed = true;            // nothing rests on it
  std::map<std::string, double> visible_fraction;  // per camera: visible px / silhouette area
  std::map<std::string, int> visible_pixels;       // per camera
  // the top face is a disc (a cylinder with a cap up): top_corners_W is the square round it
  bool round_top() const { return shape == ParcelShape::kCylinder && top_axis != "side"; }
};

// The top face's outline in W: its 4 corners, or the rim of a round top (32 points).
std::vector<Eigen::Vector3d> top_outline_W(const ParcelTruth& t);

struct GroundTruth {
  std::string scenario;
  std::uint64_t seed = 0;
  std::vector<ParcelTruth> parcels;
  double max_penetration = 0.0;  // m, deepest contact among parcels, table and bins
  bool settled = false;
  double settle_time = 0.0;  // s simulated
};

// Reads the truth from the world's current (settled) state.
GroundTruth compute_ground_truth(const World& world, const Scenario& scenario);

// Adds one camera's visibility from its segmentation (view must be a truth render).
void add_visibility(GroundTruth* truth, const RenderedView& view);

// ground_truth.json text (stable key order and number format: deterministic bytes).
std::string to_json(const GroundTruth& truth);

}  // namespace twinpick::sim
