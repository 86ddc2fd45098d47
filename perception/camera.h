// Camera models and frames: the image side of the seam between simulation (or hardware) and the
// perception stack. OpenCV conventions throughout: pixel (0,0) is the centre of the top-left
// pixel, camera frame C has x right, y down, z forward.
#pragma once

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/core/persistence.hpp>
#include <string>
#include <vector>

namespace twinpick::perception {

// Intrinsics in OpenCV's convention: K = [fx 0 cx; 0 fy cy; 0 0 1], dist = (k1 k2 p1 p2 k3).
struct CameraModel {
  cv::Size size;
  cv::Matx33d K = cv::Matx33d::eye();
  cv::Mat dist = cv::Mat::zeros(1, 5, CV_64F);  // 1x5, CV_64F
};

// One captured image set. depth: CV_32F metres along the optical axis (0 = no return), may be
// empty on cameras without depth.
struct Frame {
  std::string camera;
  double t = 0.0;  // s (simulated or wall, as the source's clock says)
  cv::Mat bgr;     // CV_8UC3
  cv::Mat depth;   // CV_32F, metres
  CameraModel model;
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual Frame capture() = 0;
};

// A named, posed camera as written to and read from cameras.yaml.
struct CameraInfo {
  std::string name;
  CameraModel model;
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
  std::string parent;  // link the camera rides on ("" for fixed cameras); X_WC is at capture time
};

// Projects p_WQ into the image (distortion included). Returns false if Q is behind the camera.
bool project(const CameraModel& model, const Eigen::Isometry3d& X_WC, const Eigen::Vector3d& p_WQ,
             cv::Point2d* uv);

// The inverse of project: the ray (in C, z = 1) that pixel `uv` was seen along, the lens's
// distortion removed. Without distortion the pinhole's ray, computed directly (to the last bit
// ((u - cx) / fx, (v - cy) / fy, 1)).
Eigen::Vector3d pixel_ray(const CameraModel& model, const cv::Point2d& uv);

// A pose as a 4x4 CV_64F matrix (for FileStorage).
cv::Mat pose_matrix(const Eigen::Isometry3d& X);

// Writes one camera's common fields (name, parent, image size, K, dist, X_WC) into an open
// FileStorage mapping; cameras.yaml and the calibration file share them.
void write_camera_fields(cv::FileStorage& fs, const std::string& name, const std::string& parent,
                         const CameraModel& model, const Eigen::Isometry3d& X_WC);

// Writes cameras as OpenCV FileStorage YAML (K, dist, image size, X_WC per camera), atomically.
// Throws std::runtime_error naming the path if it cannot be written.
void write_cameras_yaml(const std::string& path, const std::vector<CameraInfo>& cameras);

// Reads a file written by write_cameras_yaml (or by hand in the same layout).
// Throws std::runtime_error naming the file and the camera/field that is missing or malformed.
std::vector<CameraInfo> read_cameras_yaml(const std::string& path);

}  // namespace twinpick::perception
