// Grasp-pose synthesis from a parcel's top face (first paper, section 6), shared by every
// pipeline: four corners in W become a ParcelDetection with its suction and jaw grasps.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <vector>

#include "perception/detection.h"

namespace twinpick::perception {

// Orders the face's corners A, B, C, D so that AB and CD are the long sides and the outline runs
// counter-clockwise seen from `p_W_viewer` (so n = (B-A)x(C-A) points toward the viewer), then
// fills X_WP, corners_W, size (x long, y short), yaw and the grasp: O = centroid, E = mid(A,B),
// F = mid(C,D), approach along -n, x along AB. Corners may come in any cyclic order.
// Throws std::invalid_argument for a degenerate face (two corners closer than 1 mm).
ParcelDetection detection_from_corners(const std::array<Eigen::Vector3d, 4>& corners_W,
                                       const Eigen::Vector3d& p_W_viewer);

// `n` points round the circle inscribed in a square face (corners in cyclic order), starting
// at the middle of the side from corner 0 to corner 1 and running the corners' way round. For
// a round face's rim, drawn or tested as the disc it is.
std::vector<Eigen::Vector3d> inscribed_circle(const std::array<Eigen::Vector3d, 4>& corners_W, int n);

// The face's outline in W: the 4 corners, or the rim of a round face (32 points).
std::vector<Eigen::Vector3d> face_outline(const ParcelDetection& det);

// Yaw of a direction in the xy plane of W folded into (-pi/2, pi/2] (a face's long side has no
// front or back).
double fold_yaw(double yaw);

// Smallest difference between two folded yaws, rad, in [0, pi/2].
double yaw_difference(double a, double b);

}  // namespace twinpick::perception
