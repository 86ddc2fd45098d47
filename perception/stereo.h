// Rectified stereo from a calibrated pair: rectification maps, rectified-image triangulation
// (z = f*b/d), the disparity range a depth range needs and the rig's depth resolution.
#pragma once

#include <Eigen/Geometry>
#include <memory>
#include <mutex>
#include <vector>
#include <opencv2/core.hpp>
#include <utility>

#include "perception/calibration_types.h"

namespace twinpick::perception {

// Model of a rectified pair (const after construction). Rectified frame R1: the left camera
// rotated by stereoRectify's R1, pinhole K = [f 0 cx; 0 f cy], right camera at +baseline along x.
struct RectifiedStereo {
  std::string left, right;
  cv::Size size;                // rectified image size (= the cameras' image size)
  cv::Mat R1, R2, P1, P2, Q;    // as cv::stereoRectify returns them (CV_64F)
  cv::Mat map_lx, map_ly;       // CV_32F remap tables, left
  cv::Mat map_rx, map_ry;       // CV_32F remap tables, right
  // the same tables in remap's fixed-point form (cv::convertMaps: CV_16SC2 pixel, CV_16UC1
  // sub-pixel index), which cv::remap would otherwise derive from the float ones on every call;
  // empty where a rig was put together by hand
  cv::Mat fixed_l1, fixed_l2, fixed_r1, fixed_r2;
  CameraModel model_left, model_right;  // the raw cameras' intrinsics
  double f = 0.0;               // px, rectified focal length
  double cx = 0.0, cy = 0.0;    // px, rectified principal point (same in both images)
  double baseline = 0.0;        // m
  Eigen::Isometry3d X_WR = Eigen::Isometry3d::Identity();  // rectified left frame in W
  Eigen::Isometry3d X_WC_left = Eigen::Isometry3d::Identity();  // left camera in W
};

// Builds the rectification for `pair`, whose cameras are `left` and `right` (fixed cameras with
// extrinsics). Throws std::invalid_argument if the cameras' sizes differ or the baseline is 0.
RectifiedStereo make_rectified_stereo(const CalibratedCamera& left, const CalibratedCamera& right,
                                      const StereoPair& pair);

// What a rectification depends on (both cameras' intrinsics, the left camera's pose, the pair's
// X_LR), flattened: equal keys give equal rectifications.
std::vector<double> rectification_key(const CalibratedCamera& left, const CalibratedCamera& right,
                                      const StereoPair& pair);

// The last rectification built, reused while the calibration stays the same (building one costs
// two remap tables, ~10 ms at 1280x720). Thread-safe; for `mutable` members of const pipelines.
class RectifiedStereoCache {
 public:
  std::shared_ptr<const RectifiedStereo> get(const CalibratedCamera& left,
                                             const CalibratedCamera& right,
                                             const StereoPair& pair) const;

 private:
  mutable std::mutex mutex_;
  mutable std::vector<double> key_;
  mutable std::shared_ptr<const RectifiedStereo> rig_;
};

// Remaps raw images (any type) into the rectified geometry (bilinear), with the fixed-point tables
// where the rig has them (the same pixels as the float tables give).
void rectify_images(const RectifiedStereo& rig, const cv::Mat& left, const cv::Mat& right,
                    cv::Mat* left_rect, cv::Mat* right_rect);

// A raw pixel of the left (or right) camera in rectified pixel coordinates (undistorted).
cv::Point2d rectify_point(const RectifiedStereo& rig, bool left_camera, const cv::Point2d& raw_px);

// The point seen at rectified left pixel `uv` with disparity d = u_left - u_right (px, > 0),
// in the rectified left frame (m): x = (u-cx) b/d, y = (v-cy) b/d, z = f b/d.
Eigen::Vector3d triangulate_rectified(const RectifiedStereo& rig, const cv::Point2d& uv, double d);
// Same, in W.
Eigen::Vector3d triangulate_W(const RectifiedStereo& rig, const cv::Point2d& uv, double d);

// Disparities [d_min, d_max] (px, integers, d_min >= 0) that cover depths [z_min, z_max] (m)
// along the rectified optical axis, with `margin_px` either side.
std::pair<int, int> disparity_range(const RectifiedStereo& rig, double z_min, double z_max,
                                    int margin_px = 2);

// Depth resolution at depth z (m) for a disparity step dd (px): dz = z^2 dd / (f b).
double depth_resolution(const RectifiedStereo& rig, double z, double dd_px = 0.1);

// Depth along the rectified optical axis of the table plane (z = table_z in W) at rectified pixel
// uv, or 0 if the ray misses it. Used to bound disparity searches.
double plane_depth(const RectifiedStereo& rig, const cv::Point2d& uv, double table_z);

}  // namespace twinpick::perception
