#include "perception/stereo.h"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <vector>

namespace twinpick::perception {
namespace {

Eigen::Matrix3d to_eigen(const cv::Mat& R) {
  Eigen::Matrix3d out;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out(r, c) = R.at<double>(r, c);
  return out;
}

}  // namespace

RectifiedStereo make_rectified_stereo(const CalibratedCamera& left, const CalibratedCamera& right,
                                      const StereoPair& pair) {
  if (left.model.size != right.model.size) {
    throw std::invalid_argument("stereo pair '" + pair.name + "': " + left.name + " and " +
                                right.name + " have different image sizes");
  }
  if (pair.baseline() <= 0.0) {
    throw std::invalid_argument("stereo pair '" + pair.name + "': baseline is zero");
  }
  RectifiedStereo rig;
  rig.left = left.name;
  rig.right = right.name;
  rig.size = left.model.size;
  rig.model_left = left.model;
  rig.model_right = right.model;
  // OpenCV wants X_RL: p_R = R p_L + T
  const Eigen::Isometry3d X_RL = pair.X_LR.inverse();
  cv::Mat R(3, 3, CV_64F), T(3, 1, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R.at<double>(r, c) = X_RL.linear()(r, c);
    T.at<double>(r) = X_RL.translation()(r);
  }
  cv::stereoRectify(cv::Mat(left.model.K), left.model.dist, cv::Mat(right.model.K),
                    right.model.dist, rig.size, R, T, rig.R1, rig.R2, rig.P1, rig.P2, rig.Q,
                    cv::CALIB_ZERO_DISPARITY, 0.0, rig.size);
  cv::initUndistortRectifyMap(cv::Mat(left.model.K), left.model.dist, rig.R1, rig.P1, rig.size,
                              CV_32FC1, rig.map_lx, rig.map_ly);
  cv::initUndistortRectifyMap(cv::Mat(right.model.K), right.model.dist, rig.R2, rig.P2, rig.size,
                              CV_32FC1, rig.map_rx, rig.map_ry);
  cv::convertMaps(rig.map_lx, rig.map_ly, rig.fixed_l1, rig.fixed_l2, CV_16SC2);
  cv::convertMaps(rig.map_rx, rig.map_ry, rig.fixed_r1, rig.fixed_r2, CV_16SC2);
  rig.f = rig.P1.at<double>(0, 0);
  rig.cx = rig.P1.at<double>(0, 2);
  rig.cy = rig.P1.at<double>(1, 2);
  // P2(0,3) = -f * b (the right camera sits at +b along the rectified x axis)
  rig.baseline = -rig.P2.at<double>(0, 3) / rig.f;
  rig.X_WC_left = left.X_WC;
  // R1 rotates left-camera coordinates into the rectified frame: p_R1 = R1 p_L
  Eigen::Isometry3d X_LR1 = Eigen::Isometry3d::Identity();
  X_LR1.linear() = to_eigen(rig.R1).transpose();
  rig.X_WR = left.X_WC * X_LR1;
  return rig;
}

std::vector<double> rectification_key(const CalibratedCamera& left, const CalibratedCamera& right,
                                      const StereoPair& pair) {
  std::vector<double> key;
  for (const CameraModel* m : {&left.model, &right.model}) {
    key.push_back(m->size.width);
    key.push_back(m->size.height);
    for (int i = 0; i < 9; ++i) key.push_back(m->K.val[i]);
    cv::Mat dist;
    m->dist.convertTo(dist, CV_64F);
    for (int i = 0; i < static_cast<int>(dist.total()); ++i) key.push_back(dist.at<double>(i));
  }
  for (const Eigen::Isometry3d* X : {&left.X_WC, &pair.X_LR})
    for (int i = 0; i < 16; ++i) key.push_back(X->matrix().data()[i]);
  return key;
}

std::shared_ptr<const RectifiedStereo> RectifiedStereoCache::get(const CalibratedCamera& left,
                                                                 const CalibratedCamera& right,
                                                                 const StereoPair& pair) const {
  std::vector<double> key = rectification_key(left, right, pair);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (rig_ && key == key_) return rig_;
  }
  auto rig = std::make_shared<const RectifiedStereo>(make_rectified_stereo(left, right, pair));
  std::lock_guard<std::mutex> lock(mutex_);
  key_ = std::move(key);
  rig_ = rig;
  return rig;
}

void rectify_images(const RectifiedStereo& rig, const cv::Mat& left, const cv::Mat& right,
                    cv::Mat* left_rect, cv::Mat* right_rect) {
  const bool fixed = !rig.fixed_l1.empty() && !rig.fixed_r1.empty();
  cv::remap(left, *left_rect, fixed ? rig.fixed_l1 : rig.map_lx, fixed ? rig.fixed_l2 : rig.map_ly,
            cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  cv::remap(right, *right_rect, fixed ? rig.fixed_r1 : rig.map_rx,
            fixed ? rig.fixed_r2 : rig.map_ry, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
}

cv::Point2d rectify_point(const RectifiedStereo& rig, bool left_camera, const cv::Point2d& raw_px) {
  const CameraModel& model = left_camera ? rig.model_left : rig.model_right;
  std::vector<cv::Point2d> in{raw_px}, out;
  cv::undistortPoints(in, out, cv::Mat(model.K), model.dist, left_camera ? rig.R1 : rig.R2,
                      left_camera ? rig.P1 : rig.P2);
  return out[0];
}

Eigen::Vector3d triangulate_rectified(const RectifiedStereo& rig, const cv::Point2d& uv, double d) {
  const double z = rig.f * rig.baseline / d;
  return {(uv.x - rig.cx) * z / rig.f, (uv.y - rig.cy) * z / rig.f, z};
}

Eigen::Vector3d triangulate_W(const RectifiedStereo& rig, const cv::Point2d& uv, double d) {
  return rig.X_WR * triangulate_rectified(rig, uv, d);
}

std::pair<int, int> disparity_range(const RectifiedStereo& rig, double z_min, double z_max,
                                    int margin_px) {
  const double fb = rig.f * rig.baseline;
  const int d_min = std::max(0, static_cast<int>(std::floor(fb / z_max)) - margin_px);
  const int d_max = static_cast<int>(std::ceil(fb / std::max(z_min, 1e-6))) + margin_px;
  return {d_min, d_max};
}

double depth_resolution(const RectifiedStereo& rig, double z, double dd_px) {
  return z * z * dd_px / (rig.f * rig.baseline);
}

double plane_depth(const RectifiedStereo& rig, const cv::Point2d& uv, double table_z) {
  const Eigen::Vector3d ray_R((uv.x - rig.cx) / rig.f, (uv.y - rig.cy) / rig.f, 1.0);
  const Eigen::Vector3d ray_W = rig.X_WR.linear() * ray_R;
  const Eigen::Vector3d o_W = rig.X_WR.translation();
  if (std::abs(ray_W.z()) < 1e-12) return 0.0;
  const double s = (table_z - o_W.z()) / ray_W.z();
  return s > 0.0 ? s : 0.0;  // ray_R has unit z, so s is the depth along the rectified axis
}

}  // namespace twinpick::perception
