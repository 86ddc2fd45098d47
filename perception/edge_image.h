// A face's edges and surfaces as one camera sees them: the pipelines that find a face in 3-D
// refine it on the camera's raw image (depth_clusters' sides and discs, and the tape test both
// face pipelines run, perception/tape.h).
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <opencv2/core.hpp>
#include <vector>

#include "perception/camera.h"

namespace twinpick::perception {

// W points projected into a camera's raw image (its distortion included), and that image
// smoothed (Gaussian, sigma 1 px) and differentiated (Sobel) over the region round a face only.
// Every value is bilinear at a sub-pixel point, NaN off the loaded region.
class EdgeImage {
 public:
  // `model` must outlive this object.
  EdgeImage(const CameraModel& model, const Eigen::Isometry3d& X_WC);

  // false when a point lies behind the camera
  bool project(const std::vector<Eigen::Vector3d>& pts_W, std::vector<cv::Point2d>* img) const;

  // the region round `reach_W` (its points' bounding box in the image, a few px of margin) of
  // `image` (CV_8UC1, or CV_8UC3 BGR: then two channels, grey and colour R - B); false when the
  // region is off the image or too small. `colour_gradients` false: the colour channel has values
  // only (across() and gradient() then read the grey channel alone).
  bool load(const cv::Mat& image, const std::vector<Eigen::Vector3d>& reach_W, bool colour_gradients = true);

  size_t channels() const { return smooth_.size(); }
  float value(size_t channel, const cv::Point2d& uv) const { return at(smooth_[channel], uv); }

  // gradient magnitude in one channel: the surface's texture
  float gradient(size_t channel, const cv::Point2d& uv) const;

  // gradient magnitude along the image direction from `in` to `out` at `uv`, the strongest over
  // the channels
  float across(const cv::Point2d& uv, const cv::Point2d& in, const cv::Point2d& out) const;

  // the face's own level in one channel: a quartile over sample points of it, the lower one
  // (`upper` false) where its label and tape lie above the face (grey: they are lighter), the
  // upper one where they lie below (colour: they are neutral), for they may cover most of a
  // small face's middle; NaN with fewer than 20 samples
  float face_level(size_t channel, const std::vector<Eigen::Vector3d>& samples_W, bool upper) const;

 private:
  float at(const cv::Mat& m, const cv::Point2d& uv) const;

  const CameraModel& model_;
  Eigen::Isometry3d X_CW_;
  cv::Mat K_;
  cv::Rect box_;
  std::vector<cv::Mat> smooth_, gx_, gy_;
};

// Points over a face's inner part, clear of its edges: 11 x 11 from 8 % to 92 % along each side
// of its rectangle (corners in W, in order round it). Where EdgeImage::face_level measures it.
std::vector<Eigen::Vector3d> inner_grid(const std::array<Eigen::Vector3d, 4>& corners_W);

}  // namespace twinpick::perception
