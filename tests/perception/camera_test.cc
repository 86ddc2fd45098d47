// Camera models and cameras.yaml: exact round trip, clear errors.
#include "perception/camera.h"

#include <catch2/catch.hpp>
#include <fstream>
#include <opencv2/calib3d.hpp>

#include "tests/support/temp_dir.h"

namespace twinpick::perception {
namespace {

CameraInfo example() {
  CameraInfo c;
  c.name = "stereo_left";
  c.parent = "";
  c.model.size = {1280, 720};
  c.model.K = cv::Matx33d(869.1, 0, 639.5, 0, 869.1, 359.5, 0, 0, 1);
  c.model.dist = (cv::Mat_<double>(1, 5) << -0.12, 0.03, 0, 0, 0);
  c.X_WC.linear() = Eigen::AngleAxisd(3.0, Eigen::Vector3d(0.1, 0.9, -0.3).normalized()).matrix();
  c.X_WC.translation() = Eigen::Vector3d(0.52, 0.06, 1.15);
  return c;
}

TEST_CASE("cameras.yaml round trip is exact", "[camera]") {
  testing::TempDir dir("cameras_yaml");
  const std::string path = (dir.path() / "cameras.yaml").string();
  CameraInfo wrist = example();
  wrist.name = "wrist";
  wrist.parent = "tool0";
  write_cameras_yaml(path, {example(), wrist});
  const auto back = read_cameras_yaml(path);
  REQUIRE(back.size() == 2);
  CHECK(back[0].name == "stereo_left");
  CHECK(back[1].parent == "tool0");
  CHECK(back[0].model.size == cv::Size(1280, 720));
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) CHECK(back[0].model.K(r, c) == example().model.K(r, c));
  CHECK(cv::norm(back[0].model.dist, example().model.dist) == 0.0);
  CHECK((back[0].X_WC.matrix() - example().X_WC.matrix()).cwiseAbs().maxCoeff() < 1e-15);
}

TEST_CASE("cameras.yaml errors name the file and the field", "[camera]") {
  testing::TempDir dir("cameras_bad");
  CHECK_THROWS_WITH(read_cameras_yaml((dir.path() / "none.yaml").string()),
                    Catch::EndsWith("none.yaml: no such file"));
  const std::string path = (dir.path() / "bad.yaml").string();
  std::ofstream(path)
      << "%YAML:1.0\n---\ncameras:\n  - { name: top, image_width: 640, image_height: 480 }\n";
  CHECK_THROWS_WITH(read_cameras_yaml(path),
                    Catch::EndsWith("bad.yaml: cameras[0].K: must be a 3x3 matrix"));
}

TEST_CASE("project() is OpenCV's projection with the model's distortion", "[camera]") {
  const CameraInfo c = example();
  const Eigen::Vector3d p_CQ(0.21, -0.13, 0.9);
  cv::Point2d uv;
  REQUIRE(project(c.model, c.X_WC, c.X_WC * p_CQ, &uv));
  std::vector<cv::Point2d> expected;
  cv::projectPoints(std::vector<cv::Point3d>{{p_CQ.x(), p_CQ.y(), p_CQ.z()}}, cv::Vec3d(0, 0, 0),
                    cv::Vec3d(0, 0, 0), cv::Mat(c.model.K), c.model.dist, expected);
  CHECK(uv.x == Approx(expected[0].x).epsilon(1e-12));
  CHECK(uv.y == Approx(expected[0].y).epsilon(1e-12));
  CHECK_FALSE(project(c.model, c.X_WC, c.X_WC * Eigen::Vector3d(0, 0, -1), &uv));
}

TEST_CASE("pixel_ray() undoes project(), the lens's distortion removed", "[camera]") {
  CameraInfo c = example();
  c.X_WC = Eigen::Isometry3d::Identity();
  // toward the image's corner, where the lens (k1 -0.12) moves the point most
  for (const Eigen::Vector3d& p_CQ : {Eigen::Vector3d(0.21, -0.13, 0.9), Eigen::Vector3d(0.55, 0.3, 0.8)}) {
    cv::Point2d uv;
    REQUIRE(project(c.model, c.X_WC, p_CQ, &uv));
    const Eigen::Vector3d ray = pixel_ray(c.model, uv);
    CHECK(ray.z() == 1.0);
    CHECK((ray - p_CQ / p_CQ.z()).norm() < 1e-6);
  }
  // no distortion: the pinhole's ray, exactly
  c.model.dist = cv::Mat::zeros(1, 5, CV_64F);
  const Eigen::Vector3d ray = pixel_ray(c.model, cv::Point2d(100.25, 600.5));
  CHECK(ray.x() == (100.25 - 639.5) / 869.1);
  CHECK(ray.y() == (600.5 - 359.5) / 869.1);
}

}  // namespace
}  // namespace twinpick::perception
