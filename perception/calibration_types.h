// A rig's calibration as the stack uses it: what `twinpick calibrate` measures and writes as
// OpenCV FileStorage YAML (perception/calibration.h reads and writes it).
#pragma once

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "perception/camera.h"

namespace twinpick::perception {

// A calibrated camera. Fixed cameras: X_WC is the extrinsic. Cameras on a robot link (parent
// non-empty): X_LC is the hand-eye result, the camera's pose in that link; X_WC is unused.
struct CalibratedCamera {
  std::string name;
  std::string parent;  // robot link, "" for fixed cameras
  CameraModel model;
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d X_LC = Eigen::Isometry3d::Identity();
  double rms_px = 0.0;  // reprojection RMS of the intrinsic calibration, px
};

// A calibrated stereo pair: X_LR is the right camera's pose in the left camera's frame
// (OpenCV's stereoCalibrate R, T give p_R = R p_L + T, i.e. X_RL; X_LR is its inverse).
struct StereoPair {
  std::string name;  // the rig, e.g. "stereo"
  std::string left, right;
  Eigen::Isometry3d X_LR = Eigen::Isometry3d::Identity();
  double rms_px = 0.0;
  double baseline() const { return X_LR.translation().norm(); }
};

struct RigCalibration {
  std::vector<CalibratedCamera> cameras;
  std::vector<StereoPair> stereo;
  std::string source;  // where it came from (file path, "simulated board session", ...)

  const CalibratedCamera* camera(const std::string& name) const;
  const StereoPair* pair(const std::string& name) const;  // by rig name
};

}  // namespace twinpick::perception
