// What the perception pipelines produce: parcels located in W with their grasp poses, and the
// labels they read. Plain data; every pipeline returns the same types so that the evaluator and
// the cell never care which pipeline ran.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <map>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

namespace twinpick::perception {

// Grasp candidates on a parcel's exposed top face (first paper, section 6): O the face centroid
// (suction point), E and F the midpoints of the two long sides (jaw contacts), approach along the
// face normal. X_WG: origin at O, z axis = approach direction (-normal, pointing into the face),
// x axis along the long side (the jaw closes along y, from E toward F).
struct GraspPose {
  Eigen::Isometry3d X_WG = Eigen::Isometry3d::Identity();
  Eigen::Vector3d p_WO = Eigen::Vector3d::Zero();       // m, suction point
  Eigen::Vector3d p_WE = Eigen::Vector3d::Zero();       // m, jaw contact on the first long side
  Eigen::Vector3d p_WF = Eigen::Vector3d::Zero();       // m, jaw contact on the second long side
  Eigen::Vector3d normal_W = Eigen::Vector3d::UnitZ();  // unit face normal, toward the camera
  double jaw_width = 0.0;                               // m, |E - F|
};

// One parcel as a pipeline sees it.
struct ParcelDetection {
  // the top face's frame: origin at its centre, z along its normal (toward the camera), x along
  // its long side. yaw = atan2(x_W.y, x_W.x) folded into (-pi/2, pi/2].
  Eigen::Isometry3d X_WP = Eigen::Isometry3d::Identity();
  std::array<Eigen::Vector3d, 4> corners_W;  // m, the face's corners, counter-clockwise from above
  Eigen::Vector3d size = Eigen::Vector3d::Zero();  // m: long side, short side, height (0 = unknown)
  double yaw = 0.0;                                // rad, see X_WP
  GraspPose grasp;
  std::optional<std::string> label;  // payload of the label read on this parcel, if any
  double score = 1.0;                // 0..1, the pipeline's confidence
  bool fully_exposed = true;         // the pipeline believes nothing lies on this face
  std::string camera;                // the image the detection was made in (for overlays)
  std::vector<cv::Point2f> outline_px;  // the face's outline in that image, px
  double range = 0.0;  // m, depth of the face centre along that camera's optical axis
  // the face is a disc (a cylinder's cap): corners_W is the square around it, x along a
  // diameter of no meaning (yaw says nothing), size x = y = the diameter
  bool round = false;
};

// A QR label read on an image.
struct LabelReading {
  std::string payload;
  std::string camera;
  std::array<cv::Point2f, 4> corners_px{};  // px, in the order the decoder reports them
  cv::Point2f center_px;
  double module_px = 0.0;  // px per module (edge length / modules per side)
  // the label's pose in W when the pipeline could place it (table plane, depth or stereo):
  // origin at the label centre, z along its normal toward the camera
  std::optional<Eigen::Isometry3d> X_WL;
  // a planar square seen small has two poses its corners fit (IPPE's two solutions, mirror
  // images about the line of sight): the other one, where it fits the corners as well
  std::optional<Eigen::Isometry3d> X_WL_mirror;
};

// Label paper a reader saw on an image but could not read: a neighbour or a shadow across the
// label, a slant too steep. The bright paper with the symbol's ink in it, as one blob.
struct UnreadLabel {
  std::string camera;
  std::vector<cv::Point2f> outline_px;  // the blob's convex hull, px
  cv::Point2f center_px;                // its centroid
  double area_px = 0.0;                 // px^2, of the hull
};

// A pipeline's answer for one set of frames. A result is never silently empty: when it has no
// parcels or cannot be trusted, `flags` says why ("empty_scene", "underexposed", "overexposed",
// "calibration_mismatch: ...", "no_frame: stereo_left", ...).
struct PerceptionResult {
  std::string pipeline;
  std::vector<ParcelDetection> parcels;
  std::vector<LabelReading> labels;
  std::vector<UnreadLabel> unread_labels;  // (QR pipeline) label paper seen but not read
  std::vector<std::string> flags;
  std::map<std::string, double> timings_ms;  // per stage, and "total"
  bool ok() const { return flags.empty(); }
};

}  // namespace twinpick::perception
