#include "perception/camera.h"

#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <stdexcept>

namespace twinpick::perception {

bool project(const CameraModel& model, const Eigen::Isometry3d& X_WC, const Eigen::Vector3d& p_WQ,
             cv::Point2d* uv) {
  const Eigen::Vector3d p_CQ = X_WC.inverse() * p_WQ;
  if (p_CQ.z() <= 0.0) return false;
  std::vector<cv::Point3d> object{{p_CQ.x(), p_CQ.y(), p_CQ.z()}};
  std::vector<cv::Point2d> image;
  cv::projectPoints(object, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(model.K), model.dist,
                    image);
  *uv = image[0];
  return true;
}

Eigen::Vector3d pixel_ray(const CameraModel& model, const cv::Point2d& uv) {
  const cv::Matx33d& K = model.K;
  const cv::Mat& dist = model.dist;
  if (dist.empty() || dist.channels() != 1 || cv::countNonZero(dist) == 0)
    return Eigen::Vector3d((uv.x - K(0, 2)) / K(0, 0), (uv.y - K(1, 2)) / K(1, 1), 1.0);
  std::vector<cv::Point2d> undistorted;
  cv::undistortPoints(std::vector<cv::Point2d>{uv}, undistorted, cv::Mat(K), dist);
  return Eigen::Vector3d(undistorted[0].x, undistorted[0].y, 1.0);
}

cv::Mat pose_matrix(const Eigen::Isometry3d& X) {
  cv::Mat m(4, 4, CV_64F);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m.at<double>(r, c) = X.matrix()(r, c);
  return m;
}

void write_camera_fields(cv::FileStorage& fs, const std::string& name, const std::string& parent,
                         const CameraModel& model, const Eigen::Isometry3d& X_WC) {
  fs << "name" << name;
  fs << "parent" << parent;
  fs << "image_width" << model.size.width;
  fs << "image_height" << model.size.height;
  fs << "K" << cv::Mat(model.K);
  fs << "dist" << model.dist;
  fs << "X_WC" << pose_matrix(X_WC);
}

void write_cameras_yaml(const std::string& path, const std::vector<CameraInfo>& cameras) {
  const std::string tmp = path + ".tmp";
  {
    cv::FileStorage fs(tmp, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
    if (!fs.isOpened()) throw std::runtime_error(path + ": cannot open for writing");
    fs << "cameras"
       << "[";
    for (const auto& cam : cameras) {
      fs << "{";
      write_camera_fields(fs, cam.name, cam.parent, cam.model, cam.X_WC);
      fs << "}";
    }
    fs << "]";
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw std::runtime_error(path + ": cannot write (" + ec.message() + ")");
}

std::vector<CameraInfo> read_cameras_yaml(const std::string& path) {
  if (!std::filesystem::exists(path)) throw std::runtime_error(path + ": no such file");
  cv::FileStorage fs;
  try {
    fs.open(path, cv::FileStorage::READ);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(path + ": not an OpenCV FileStorage file (" + e.msg + ")");
  }
  if (!fs.isOpened()) throw std::runtime_error(path + ": cannot open");
  const cv::FileNode list = fs["cameras"];
  if (!list.isSeq()) throw std::runtime_error(path + ": 'cameras' must be a list");
  std::vector<CameraInfo> out;
  int index = 0;
  for (const auto& node : list) {
    const std::string where = path + ": cameras[" + std::to_string(index++) + "]";
    CameraInfo cam;
    node["name"] >> cam.name;
    if (cam.name.empty()) throw std::runtime_error(where + ".name: missing");
    node["parent"] >> cam.parent;
    int w = 0, h = 0;
    node["image_width"] >> w;
    node["image_height"] >> h;
    if (w <= 0 || h <= 0) throw std::runtime_error(where + ": image_width/image_height missing");
    cam.model.size = {w, h};
    cv::Mat K, dist, X;
    node["K"] >> K;
    node["dist"] >> dist;
    node["X_WC"] >> X;
    if (K.rows != 3 || K.cols != 3) throw std::runtime_error(where + ".K: must be a 3x3 matrix");
    if (dist.total() < 4) throw std::runtime_error(where + ".dist: must have 4, 5 or more terms");
    if (X.rows != 4 || X.cols != 4) throw std::runtime_error(where + ".X_WC: must be a 4x4 matrix");
    K.convertTo(K, CV_64F);
    dist.convertTo(cam.model.dist, CV_64F);
    cam.model.dist = cam.model.dist.reshape(1, 1);
    X.convertTo(X, CV_64F);
    cam.model.K = cv::Matx33d(K);
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) cam.X_WC.matrix()(r, c) = X.at<double>(r, c);
    out.push_back(std::move(cam));
  }
  return out;
}

}  // namespace twinpick::perception
