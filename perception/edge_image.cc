#include "perception/edge_image.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace twinpick::perception {

namespace {
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
}  // namespace

EdgeImage::EdgeImage(const CameraModel& model, const Eigen::Isometry3d& X_WC)
    : model_(model), X_CW_(X_WC.inverse()), K_(model.K) {}

bool EdgeImage::project(const std::vector<Eigen::Vector3d>& pts_W, std::vector<cv::Point2d>* img) const {
  std::vector<cv::Point3d> obj;
  obj.reserve(pts_W.size());
  for (const auto& p : pts_W) {
    const Eigen::Vector3d q = X_CW_ * p;
    if (q.z() <= 1e-6) return false;
    obj.emplace_back(q.x(), q.y(), q.z());
  }
  cv::projectPoints(obj, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K_, model_.dist, *img);
  return true;
}

bool EdgeImage::load(const cv::Mat& image, const std::vector<Eigen::Vector3d>& reach_W, bool colour_gradients) {
  std::vector<cv::Point2d> img;
  if (!project(reach_W, &img)) return false;
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
  for (const auto& p : img) {
    x0 = std::min(x0, p.x), y0 = std::min(y0, p.y), x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
  }
  if (!(x1 - x0 < 4 * image.cols && y1 - y0 < 4 * image.rows)) return false;
  box_ = cv::Rect(cv::Point(static_cast<int>(x0) - 4, static_cast<int>(y0) - 4),
                  cv::Point(static_cast<int>(x1) + 6, static_cast<int>(y1) + 6)) &
         cv::Rect(0, 0, image.cols, image.rows);
  if (box_.width < 16 || box_.height < 16) return false;
  std::vector<cv::Mat> channels;
  if (image.channels() == 3) {
    cv::Mat grey, bgr[3], chroma;
    cv::cvtColor(image(box_), grey, cv::COLOR_BGR2GRAY);
    cv::split(image(box_), bgr);
    cv::subtract(bgr[2], bgr[0], chroma);  // saturates at 0
    channels = {grey, chroma};
  } else {
    channels = {image(box_)};
  }
  smooth_.assign(channels.size(), cv::Mat());
  const size_t gradients = colour_gradients ? channels.size() : 1;
  gx_.assign(gradients, cv::Mat());
  gy_.assign(gradients, cv::Mat());
  for (size_t k = 0; k < channels.size(); ++k) {
    channels[k].convertTo(smooth_[k], CV_32F);
    cv::GaussianBlur(smooth_[k], smooth_[k], cv::Size(5, 5), 1.0);
    if (k >= gradients) continue;
    cv::Sobel(smooth_[k], gx_[k], CV_32F, 1, 0, 3, 1.0 / 8.0);
    cv::Sobel(smooth_[k], gy_[k], CV_32F, 0, 1, 3, 1.0 / 8.0);
  }
  return true;
}

float EdgeImage::gradient(size_t channel, const cv::Point2d& uv) const {
  const double vx = at(gx_[channel], uv), vy = at(gy_[channel], uv);
  return static_cast<float>(std::sqrt(vx * vx + vy * vy));  // (std::hypot is several times slower)
}

float EdgeImage::across(const cv::Point2d& uv, const cv::Point2d& in, const cv::Point2d& out) const {
  const cv::Point2d d = out - in;
  const double dl = std::hypot(d.x, d.y);
  if (dl <= 0) return kNaN;
  float best = kNaN;
  for (size_t k = 0; k < gx_.size(); ++k) {
    const float vx = at(gx_[k], uv), vy = at(gy_[k], uv);
    if (std::isnan(vx) || std::isnan(vy)) return kNaN;
    const float g = std::abs(static_cast<float>((vx * d.x + vy * d.y) / dl));
    best = std::isnan(best) ? g : std::max(best, g);
  }
  return best;
}

float EdgeImage::face_level(size_t channel, const std::vector<Eigen::Vector3d>& samples_W, bool upper) const {
  std::vector<cv::Point2d> img;
  if (!project(samples_W, &img)) return kNaN;
  std::vector<float> g;
  for (const auto& uv : img) {
    const float v = value(channel, uv);
    if (!std::isnan(v)) g.push_back(v);
  }
  if (g.size() < 20) return kNaN;
  const size_t q = upper ? g.size() - 1 - g.size() / 4 : g.size() / 4;
  std::nth_element(g.begin(), g.begin() + static_cast<long>(q), g.end());
  return g[q];
}

float EdgeImage::at(const cv::Mat& m, const cv::Point2d& uv) const {
  const double x = uv.x - box_.x, y = uv.y - box_.y;
  const int ix = static_cast<int>(std::floor(x)), iy = static_cast<int>(std::floor(y));
  if (ix < 0 || iy < 0 || ix + 1 >= m.cols || iy + 1 >= m.rows) return kNaN;
  const float fx = static_cast<float>(x - ix), fy = static_cast<float>(y - iy);
  const float* r0 = m.ptr<float>(iy);
  const float* r1 = m.ptr<float>(iy + 1);
  return (1 - fy) * ((1 - fx) * r0[ix] + fx * r0[ix + 1]) + fy * ((1 - fx) * r1[ix] + fx * r1[ix + 1]);
}

std::vector<Eigen::Vector3d> inner_grid(const std::array<Eigen::Vector3d, 4>& c) {
  std::vector<Eigen::Vector3d> grid;
  grid.reserve(121);
  for (int i = 0; i < 11; ++i)
    for (int j = 0; j < 11; ++j) {
      const double u = 0.08 + 0.84 * i / 10.0, v = 0.08 + 0.84 * j / 10.0;
      grid.push_back(c[0] + u * (c[1] - c[0]) + v * (c[3] - c[0]));
    }
  return grid;
}

}  // namespace twinpick::perception
