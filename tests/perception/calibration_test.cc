// Calibration on synthetic images and poses: boards warped through a known camera, stereo,
// hand-eye and extrinsics from known poses, the calibration file and session folders.
#include "perception/calibration.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "tests/support/temp_dir.h"

namespace twinpick::perception {
namespace {

constexpr double kPi = 3.14159265358979323846;

double angle_deg(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) {
  return Eigen::AngleAxisd(A.transpose() * B).angle() * 180.0 / kPi;
}

CameraModel test_camera() {
  CameraModel m;
  m.size = {1280, 720};
  m.K = cv::Matx33d(900.0, 0, 650.0, 0, 905.0, 355.0, 0, 0, 1);
  m.dist = cv::Mat::zeros(1, 5, CV_64F);
  return m;
}

// the board image seen by a pinhole camera (no distortion) with the board at X_CB, rendered at
// 3x and averaged down (INTER_AREA) so that edges are anti-aliased; background grey
cv::Mat warp_board(const BoardImage& board, const CameraModel& cam, const Eigen::Isometry3d& X_CB) {
  const double s = 3.0;
  const cv::Matx33d A(board.px_per_m, 0, board.origin_m.x * board.px_per_m - 0.5, 0,
                      board.px_per_m, board.origin_m.y * board.px_per_m - 0.5, 0, 0, 1);
  const Eigen::Matrix3d R = X_CB.linear();
  const Eigen::Vector3d t = X_CB.translation();
  const cv::Matx33d Rt(R(0, 0), R(0, 1), t.x(), R(1, 0), R(1, 1), t.y(), R(2, 0), R(2, 1), t.z());
  const cv::Matx33d S(s, 0, (s - 1) / 2, 0, s, (s - 1) / 2, 0, 0, 1);
  const cv::Matx33d H = S * cam.K * Rt * A.inv();
  cv::Mat big, out;
  cv::warpPerspective(board.image, big, cv::Mat(H),
                      cv::Size(static_cast<int>(cam.size.width * s), static_cast<int>(cam.size.height * s)),
                      cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(110));
  cv::resize(big, out, cam.size, 0, 0, cv::INTER_AREA);
  return out;
}

// a board pose in front of the camera: the board centre at depth z, offset in the image,
// tilted by up to `tilt_deg` and turned by any angle about its normal
Eigen::Isometry3d random_board_pose(const BoardSpec& spec, std::mt19937& rng, double tilt_deg,
                                    double z_min, double z_max, double lateral) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double z = z_min + (z_max - z_min) * (0.5 + 0.5 * u(rng));
  const Eigen::Vector3d centre(lateral * u(rng) * z, lateral * 0.55 * u(rng) * z, z);
  const Eigen::Vector3d tilt_axis(u(rng), u(rng), 0.0);
  const double tilt = tilt_deg * kPi / 180.0 * std::abs(u(rng));
  // board facing the camera: B z (into the board) along +C z
  const Eigen::Matrix3d R = Eigen::AngleAxisd(tilt, tilt_axis.normalized()).matrix() *
                            Eigen::AngleAxisd(kPi * u(rng), Eigen::Vector3d::UnitZ()).matrix();
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = R;
  const Eigen::Vector3d c_B(spec.squares_x * spec.square / 2, spec.squares_y * spec.square / 2, 0);
  X.translation() = centre - R * c_B;
  return X;
}

// projected corner detections (no image), with Gaussian pixel noise
BoardDetection project_detection(const BoardSpec& spec, const CameraModel& cam,
                                 const Eigen::Isometry3d& X_CB, double noise_px, std::mt19937& rng) {
  BoardDetection d;
  d.found = true;
  d.object_points = board_corners_B(spec);
  cv::Mat rvec, tvec, R(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R.at<double>(r, c) = X_CB.linear()(r, c);
  cv::Rodrigues(R, rvec);
  tvec = (cv::Mat_<double>(3, 1) << X_CB.translation().x(), X_CB.translation().y(),
          X_CB.translation().z());
  cv::projectPoints(d.object_points, rvec, tvec, cv::Mat(cam.K), cam.dist, d.image_points);
  std::normal_distribution<float> n(0.0f, static_cast<float>(noise_px));
  for (auto& p : d.image_points) p += cv::Point2f(n(rng), n(rng));
  d.ids.resize(d.object_points.size());
  for (std::size_t i = 0; i < d.ids.size(); ++i) d.ids[i] = static_cast<int>(i);
  return d;
}

BoardSpec chessboard() {
  BoardSpec b;
  b.kind = BoardKind::kChessboard;
  b.squares_x = 10;
  b.squares_y = 7;
  b.square = 0.035;
  return b;
}

BoardSpec charuco() { return BoardSpec{}; }

Eigen::Isometry3d pose(const Eigen::Vector3d& axis, double angle, const Eigen::Vector3d& t) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(angle, axis.normalized()).matrix();
  X.translation() = t;
  return X;
}

RigCalibration example_calibration() {
  RigCalibration cal;
  cal.source = "test";
  CalibratedCamera left;
  left.name = "stereo_left";
  left.model = test_camera();
  left.model.dist = (cv::Mat_<double>(1, 5) << -0.11, 0.021, 0, 0, 0);
  left.X_WC = pose({0.2, 0.9, -0.1}, 3.0, {0.52, 0.06, 1.15});
  left.rms_px = 0.08;
  CalibratedCamera right = left;
  right.name = "stereo_right";
  CalibratedCamera wrist = left;
  wrist.name = "wrist";
  wrist.parent = "tool0";
  wrist.X_LC = pose({0, 0, 1}, 0.01, {0.0, -0.075, 0.02});
  StereoPair pair;
  pair.name = "stereo";
  pair.left = "stereo_left";
  pair.right = "stereo_right";
  pair.X_LR = pose({0, 1, 0}, 0.002, {0.12, 0.0, 0.0});
  right.X_WC = left.X_WC * pair.X_LR;
  cal.cameras = {left, right, wrist};
  cal.stereo = {pair};
  return cal;
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

TEST_CASE("draw_board: corners detected where the board frame says, both kinds", "[calibration]") {
  for (const BoardSpec& spec : {chessboard(), charuco()}) {
    INFO((spec.kind == BoardKind::kChessboard ? "chessboard" : "charuco"));
    const BoardImage img = draw_board(spec, 40, 0.75);
    CHECK(img.image.cols == spec.squares_x * 40 + 60);
    CHECK(img.image.rows == spec.squares_y * 40 + 60);
    CHECK(img.width_m == Approx(img.image.cols * spec.square / 40));
    CHECK(img.origin_m.x == Approx(0.75 * spec.square));
    // square (0, 0) is black, its neighbour white
    const int s0 = static_cast<int>(img.origin_m.x * img.px_per_m);
    CHECK(img.image.at<unsigned char>(s0 + 3, s0 + 3) == kBoardBlack);
    CHECK(img.image.at<unsigned char>(s0 + 3, s0 + 40 + 3) == kBoardWhite);
    // a printed board seen sharply: a little optical blur (symmetric, so corners stay put)
    cv::Mat padded;
    cv::copyMakeBorder(img.image, padded, 20, 20, 20, 20, cv::BORDER_CONSTANT, cv::Scalar(kBoardWhite));
    cv::GaussianBlur(padded, padded, cv::Size(0, 0), 1.0);
    const BoardDetection det = detect_board(padded, spec);
    REQUIRE(det.found);
    CHECK(det.ids.size() == static_cast<std::size_t>((spec.squares_x - 1) * (spec.squares_y - 1)));
    double worst = 0;
    for (std::size_t i = 0; i < det.ids.size(); ++i) {
      const cv::Point3f p = det.object_points[i];
      const cv::Point2d expected((p.x + img.origin_m.x) * img.px_per_m - 0.5 + 20,
                                 (p.y + img.origin_m.y) * img.px_per_m - 0.5 + 20);
      worst = std::max(worst, cv::norm(cv::Point2d(det.image_points[i]) - expected));
    }
    CHECK(worst < 0.15);
    // upside down: the ids still name the same board corners
    cv::Mat flipped;
    cv::rotate(padded, flipped, cv::ROTATE_180);
    const BoardDetection det180 = detect_board(flipped, spec);
    REQUIRE(det180.found);
    const cv::Point2f p0 = det180.image_points[0];
    const cv::Point2d expected0(padded.cols - 1 - ((det180.object_points[0].x + img.origin_m.x) *
                                                      img.px_per_m - 0.5 + 20),
                                padded.rows - 1 - ((det180.object_points[0].y + img.origin_m.y) *
                                                      img.px_per_m - 0.5 + 20));
    CHECK(cv::norm(cv::Point2d(p0) - expected0) < 0.15);
  }
}

TEST_CASE("validate rejects ambiguous or impossible boards", "[calibration]") {
  BoardSpec b = chessboard();
  b.squares_y = 8;  // 10 + 8 even: symmetric under 180 degrees
  CHECK_THROWS_WITH(validate(b), Catch::Contains("squares_x + squares_y odd"));
  BoardSpec c = charuco();
  c.marker = c.square;
  CHECK_THROWS_WITH(validate(c), Catch::Contains("board.marker"));
  c = charuco();
  c.dictionary = "DICT_9X9_7";
  CHECK_THROWS_WITH(validate(c), Catch::Contains("unknown ArUco dictionary"));
  c = charuco();
  c.dictionary = "DICT_4X4_50";
  c.squares_x = 12;
  c.squares_y = 11;
  CHECK_THROWS_WITH(validate(c), Catch::Contains("has 50 markers"));
  CHECK(detect_board(cv::Mat(), charuco()).failure == "empty image");
  CHECK_FALSE(detect_board(cv::Mat(200, 300, CV_8UC3, cv::Scalar(128, 128, 128)), chessboard()).found);
}

namespace {
// 18 warped views of the board at tilts up to 40 deg; K recovered within the 0.3 %
void check_intrinsics(const BoardSpec& spec) {
  const CameraModel cam = test_camera();
  const BoardImage img = draw_board(spec, 80);
  std::mt19937 rng(7);
  std::vector<BoardView> views;
  std::vector<Eigen::Isometry3d> truth;
  for (int k = 0; k < 18; ++k) {
    const Eigen::Isometry3d X_CB = random_board_pose(spec, rng, 40.0, 0.45, 0.8, 0.35);
    views.push_back({"view_" + std::to_string(k), detect_board(warp_board(img, cam, X_CB), spec)});
    truth.push_back(X_CB);
  }
  views.push_back({"blank", detect_board(cv::Mat(720, 1280, CV_8UC1, cv::Scalar(110)), spec)});
  const IntrinsicResult r = calibrate_intrinsics("test", views, cam.size, DistortionModel::kRadial2);
  // a chessboard partly outside the image is not found; a ChArUco board still is
  CHECK(r.used.size() >= (spec.kind == BoardKind::kChessboard ? 12u : 17u));
  REQUIRE_FALSE(r.rejected.empty());
  CHECK(r.rejected.back().find("blank: ") == 0);
  CHECK(r.rms_px < 0.15);
  CHECK(std::abs(r.model.K(0, 0) / cam.K(0, 0) - 1) < 0.003);
  CHECK(std::abs(r.model.K(1, 1) / cam.K(1, 1) - 1) < 0.003);
  CHECK(std::abs(r.model.K(0, 2) / cam.K(0, 2) - 1) < 0.003);
  CHECK(std::abs(r.model.K(1, 2) / cam.K(1, 2) - 1) < 0.003);
  CHECK(std::abs(r.model.dist.at<double>(0, 0)) < 0.01);
  // board poses agree with the truth: the orientation of every view was resolved
  for (std::size_t k = 0; k < r.used.size(); ++k) {
    const int index = std::stoi(r.used[k].substr(5));
    CHECK((r.X_CB[k].translation() - truth[index].translation()).norm() < 0.003);
    CHECK(angle_deg(r.X_CB[k].linear(), truth[index].linear()) < 0.3);
  }
}

}  // namespace

TEST_CASE("intrinsics from warped chessboard images recover K", "[calibration][slow]") {
  check_intrinsics(chessboard());
}

TEST_CASE("intrinsics from warped ChArUco images recover K", "[calibration]") {
  check_intrinsics(charuco());
}

TEST_CASE("intrinsics: too few views is an error naming the camera", "[calibration]") {
  std::vector<BoardView> views(5);
  for (int k = 0; k < 5; ++k) views[k] = {"img" + std::to_string(k), BoardDetection{}};
  CHECK_THROWS_WITH(calibrate_intrinsics("top", views, {640, 480}, DistortionModel::kRadial2),
                    Catch::Contains("camera 'top'") && Catch::Contains("found in 0 of 5"));
}

TEST_CASE("stereo calibration recovers X_LR and rectifies", "[calibration]") {
  const BoardSpec spec = chessboard();
  CalibratedCamera left, right;
  left.name = "l";
  right.name = "r";
  left.model = right.model = test_camera();
  const Eigen::Isometry3d X_LR = pose({0.1, 1, 0.05}, 0.03, {0.12, 0.004, -0.002});
  std::mt19937 rng(3);
  std::vector<BoardView> lv, rv;
  for (int k = 0; k < 12; ++k) {
    const Eigen::Isometry3d X_LB = random_board_pose(spec, rng, 35.0, 0.6, 1.0, 0.2);
    lv.push_back({"v" + std::to_string(k), project_detection(spec, left.model, X_LB, 0.05, rng)});
    rv.push_back({"v" + std::to_string(k),
                  project_detection(spec, right.model, X_LR.inverse() * X_LB, 0.05, rng)});
  }
  const StereoResult r = calibrate_stereo("rig", left, right, lv, rv);
  CHECK(r.used.size() == 12);
  CHECK(std::abs(r.pair.baseline() - X_LR.translation().norm()) < 0.0003);
  CHECK((r.pair.X_LR.translation() - X_LR.translation()).norm() < 0.0005);
  CHECK(angle_deg(r.pair.X_LR.linear(), X_LR.linear()) < 0.02);
  CHECK(r.pair.rms_px < 0.1);
  CHECK(r.P2.at<double>(0, 3) / r.P2.at<double>(0, 0) == Approx(-r.pair.baseline()).epsilon(1e-6));
  // too few shared views
  CHECK_THROWS_WITH(calibrate_stereo("rig", left, right, {lv[0]}, {rv[0]}),
                    Catch::Contains("stereo pair 'rig'"));
}

TEST_CASE("hand-eye (eye-in-hand) recovers the camera on the flange", "[calibration]") {
  const BoardSpec spec = charuco();
  const CameraModel cam = test_camera();
  const Eigen::Isometry3d X_FC = pose({0.05, 0.02, 1}, 0.04, {0.003, -0.075, 0.02});
  const Eigen::Isometry3d X_WB = pose({1, 0, 0}, kPi, {0.35, 0.1, 0.01});
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<Eigen::Isometry3d> flanges;
  std::vector<BoardView> views;
  const Eigen::Vector3d centre = X_WB * Eigen::Vector3d(0.175, 0.1225, 0);
  for (int k = 0; k < 12; ++k) {
    // camera above the board looking at it, tilted and rolled
    const double tilt = 0.6 * std::abs(u(rng)), az = kPi * u(rng), d = 0.4 + 0.1 * u(rng);
    const Eigen::Vector3d p = centre + d * Eigen::Vector3d(std::sin(tilt) * std::cos(az),
                                                           std::sin(tilt) * std::sin(az), std::cos(tilt));
    const Eigen::Vector3d z = (centre - p).normalized();
    const Eigen::Vector3d x = z.unitOrthogonal();
    Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
    X_WC.linear().col(0) = x;
    X_WC.linear().col(1) = z.cross(x);
    X_WC.linear().col(2) = z;
    X_WC.linear() = X_WC.linear() * Eigen::AngleAxisd(kPi * u(rng), Eigen::Vector3d::UnitZ()).matrix();
    X_WC.translation() = p;
    flanges.push_back(X_WC * X_FC.inverse());
    views.push_back({"arm" + std::to_string(k),
                     project_detection(spec, cam, X_WC.inverse() * X_WB, 0.05, rng)});
  }
  for (auto method : {HandEyeMethod::kTsai, HandEyeMethod::kPark, HandEyeMethod::kDaniilidis}) {
    const HandEyeResult closed = calibrate_hand_eye("wrist", cam, flanges, views, method, false);
    CHECK((closed.X_FC.translation() - X_FC.translation()).norm() < 0.002);
    const HandEyeResult r = calibrate_hand_eye("wrist", cam, flanges, views, method, true);
    CHECK(r.used.size() == 12);
    CHECK((r.X_FC.translation() - X_FC.translation()).norm() < 0.0005);
    CHECK(angle_deg(r.X_FC.linear(), X_FC.linear()) < 0.05);
    CHECK((r.X_WB.translation() - X_WB.translation()).norm() < 0.0005);
    CHECK(r.rms_px < 0.1);
    CHECK(r.rms_px <= r.closed_form_rms_px);
  }
  // every motion about one axis: degenerate
  std::vector<Eigen::Isometry3d> spin;
  for (int k = 0; k < 6; ++k) spin.push_back(pose({0, 0, 1}, 0.3 * k, {0.4, 0, 0.5}));
  std::vector<BoardView> spin_views;
  for (int k = 0; k < 6; ++k)
    spin_views.push_back({"s", project_detection(spec, cam, pose({1, 0, 0}, 0, {0, 0, 0.5}), 0, rng)});
  CHECK_THROWS_WITH(calibrate_hand_eye("wrist", cam, spin, spin_views),
                    Catch::Contains("two different axes"));
}

TEST_CASE("fixed-camera extrinsics from boards at known table poses", "[calibration]") {
  const BoardSpec spec = charuco();
  const CameraModel cam = test_camera();
  const Eigen::Isometry3d X_WC = pose({1, 0.02, 0}, kPi - 0.05, {0.52, 0.0, 1.25});
  std::mt19937 rng(5);
  std::vector<Eigen::Isometry3d> boards;
  std::vector<BoardView> views;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Isometry3d X_WB =
        pose({1, 0, 0}, kPi, {0.3 + 0.05 * k, -0.1 + 0.04 * k, 0.003}) *
        pose({0, 0, 1}, 0.3 * k, {0, 0, 0});
    boards.push_back(X_WB);
    views.push_back({"t" + std::to_string(k),
                     project_detection(spec, cam, X_WC.inverse() * X_WB, 0.05, rng)});
  }
  const ExtrinsicResult r = calibrate_extrinsics("top", cam, boards, views);
  CHECK(r.used.size() == 3);
  // a plane seen from 1.25 m: rotation and lateral position trade off, so X_WC itself is known to
  // about 0.1 deg / 2 mm here, while points on the table land where they should
  CHECK((r.X_WC.translation() - X_WC.translation()).norm() < 0.003);
  CHECK(angle_deg(r.X_WC.linear(), X_WC.linear()) < 0.15);
  for (const Eigen::Vector3d& p_W : {Eigen::Vector3d(0.3, -0.1, 0.0), Eigen::Vector3d(0.5, 0.1, 0.0)}) {
    const Eigen::Vector3d a = r.X_WC.inverse() * p_W, b = X_WC.inverse() * p_W;
    CHECK((a.head<2>() / a.z() - b.head<2>() / b.z()).norm() * cam.K(0, 0) < 0.1);
  }
  std::vector<BoardView> none(1);
  CHECK_THROWS_WITH(calibrate_extrinsics("top", cam, {boards[0]}, none),
                    Catch::Contains("camera 'top' (extrinsics)"));
}

TEST_CASE("calibration YAML round trip is exact", "[calibration]") {
  testing::TempDir dir("calibration_yaml");
  const std::string path = (dir.path() / "calibration.yaml").string();
  const RigCalibration cal = example_calibration();
  write_calibration(path, cal);
  CHECK(read_text(path).find("%YAML:1.0") == 0);
  const RigCalibration back = read_calibration(path);
  REQUIRE(back.cameras.size() == 3);
  REQUIRE(back.stereo.size() == 1);
  CHECK(back.source == "test");
  for (std::size_t i = 0; i < 3; ++i) {
    const auto& a = cal.cameras[i];
    const auto& b = back.cameras[i];
    CHECK(a.name == b.name);
    CHECK(a.parent == b.parent);
    CHECK(a.model.size == b.model.size);
    CHECK(cv::norm(cv::Mat(a.model.K), cv::Mat(b.model.K)) == 0.0);
    CHECK(cv::norm(a.model.dist, b.model.dist) == 0.0);
    CHECK((a.X_WC.matrix() - b.X_WC.matrix()).cwiseAbs().maxCoeff() == 0.0);
    CHECK((a.X_LC.matrix() - b.X_LC.matrix()).cwiseAbs().maxCoeff() == 0.0);
    CHECK(a.rms_px == b.rms_px);
  }
  CHECK((back.stereo[0].X_LR.matrix() - cal.stereo[0].X_LR.matrix()).cwiseAbs().maxCoeff() == 0.0);
  CHECK(back.pair("stereo")->right == "stereo_right");
  // no temp file left behind
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) files += e.is_regular_file();
  CHECK(files == 1);
}

TEST_CASE("read_calibration names the file and the field at fault", "[calibration]") {
  testing::TempDir dir("calibration_bad");
  CHECK_THROWS_WITH(read_calibration((dir.path() / "none.yaml").string()),
                    Catch::Contains("none.yaml: no such file"));
  const std::string garbage = testing::write_file(dir, "garbage.yaml", "cameras: [ {name: \n");
  CHECK_THROWS_WITH(read_calibration(garbage), Catch::Contains("garbage.yaml"));
  const std::string good = (dir.path() / "good.yaml").string();
  write_calibration(good, example_calibration());
  const std::string text = read_text(good);
  // the file with the first `from` after `anchor` replaced by `to`
  auto variant = [&](const std::string& name, const std::string& anchor, const std::string& from,
                     const std::string& to) {
    std::string t = text;
    const auto at = t.find(from, t.find(anchor));
    if (t.find(anchor) == std::string::npos || at == std::string::npos) FAIL(anchor + " / " + from);
    t.replace(at, from.size(), to);
    return testing::write_file(dir, name, t);
  };
  CHECK_THROWS_WITH(read_calibration(variant("noname.yaml", "", "name: stereo_left", "nom: x")),
                    Catch::Contains("noname.yaml: cameras[0].name: missing"));
  CHECK_THROWS_WITH(read_calibration(variant("k.yaml", "K:", "cols: 3", "cols: 2")),
                    Catch::Contains("k.yaml: cameras[0].K"));
  CHECK_THROWS_WITH(read_calibration(variant("w.yaml", "", "image_width: 1280", "image_width: -3")),
                    Catch::Contains("w.yaml: cameras[0].image_width"));
  CHECK_THROWS_WITH(read_calibration(variant("pair.yaml", "", "right: stereo_right", "right: nobody")),
                    Catch::Contains("pair.yaml: stereo[0].right: no camera 'nobody'"));
  CHECK_THROWS_WITH(read_calibration(variant("dist.yaml", "dist:", "cols: 5", "cols: 3")),
                    Catch::Contains("dist.yaml: cameras[0].dist"));
  // a 4x4 that is not rigid
  std::string t = text;
  const auto at = t.find("X_WC");
  const auto data = t.find("data: [ ", at) + 8;
  t.replace(data, t.find(',', data) - data, "2.5");  // the first entry of R_WC
  CHECK_THROWS_WITH(read_calibration(testing::write_file(dir, "rigid.yaml", t)),
                    Catch::Contains("rigid.yaml: cameras[0].X_WC: not a rigid transform"));
}

TEST_CASE("calibration error injection: exact sizes, seeded directions", "[calibration]") {
  const RigCalibration cal = example_calibration();
  CalibrationError e;
  CHECK_FALSE(e.any());
  const RigCalibration same = inject_calibration_error(cal, e, 1);
  CHECK(same.cameras[0].model.K(0, 0) == cal.cameras[0].model.K(0, 0));
  e.focal_scale = 0.01;
  e.principal_point_px = 3.0;
  e.extrinsic_rotation_deg = 0.5;
  e.extrinsic_translation_m = 0.004;
  e.hand_eye_rotation_deg = 0.3;
  e.hand_eye_translation_m = 0.002;
  e.stereo_baseline_m = 0.001;
  CHECK(e.any());
  const RigCalibration a = inject_calibration_error(cal, e, 42);
  const RigCalibration b = inject_calibration_error(cal, e, 42);
  const RigCalibration c = inject_calibration_error(cal, e, 43);
  CHECK(a.source == "test + injected error");
  for (std::size_t i = 0; i < cal.cameras.size(); ++i) {
    const auto& o = cal.cameras[i];
    const auto& p = a.cameras[i];
    CHECK(std::abs(p.model.K(0, 0) / o.model.K(0, 0) - 1) == Approx(0.01));
    CHECK(p.model.K(0, 0) / o.model.K(0, 0) == Approx(p.model.K(1, 1) / o.model.K(1, 1)));
    CHECK(std::hypot(p.model.K(0, 2) - o.model.K(0, 2), p.model.K(1, 2) - o.model.K(1, 2)) ==
          Approx(3.0));
    CHECK(cv::norm(cv::Mat(p.model.K), cv::Mat(b.cameras[i].model.K)) == 0.0);
    CHECK(cv::norm(cv::Mat(p.model.K), cv::Mat(c.cameras[i].model.K)) > 0.0);
  }
  // fixed camera: X_WC moved, X_LC untouched; wrist camera: the other way round
  CHECK(angle_deg(a.cameras[0].X_WC.linear(), cal.cameras[0].X_WC.linear()) == Approx(0.5));
  CHECK((a.cameras[0].X_WC.translation() - cal.cameras[0].X_WC.translation()).norm() ==
        Approx(0.004));
  CHECK(angle_deg(a.cameras[2].X_LC.linear(), cal.cameras[2].X_LC.linear()) == Approx(0.3));
  CHECK((a.cameras[2].X_LC.translation() - cal.cameras[2].X_LC.translation()).norm() ==
        Approx(0.002));
  CHECK((a.cameras[2].X_WC.matrix() - cal.cameras[2].X_WC.matrix()).norm() == 0.0);
  CHECK(std::abs(a.stereo[0].baseline() - cal.stereo[0].baseline()) == Approx(0.001));
  // the rig stays consistent
  CHECK((a.cameras[1].X_WC.matrix() - (a.cameras[0].X_WC * a.stereo[0].X_LR).matrix()).norm() <
        1e-12);
}

TEST_CASE("calibrate_session: a synthetic session folder end to end", "[calibration]") {
  testing::TempDir dir("calibration_session");
  const std::string folder = (dir.path() / "session").string();
  Session s;
  s.board = charuco();
  s.cameras = {{"cam", false, "", DistortionModel::kRadial2}};
  const CameraModel cam = test_camera();
  const BoardImage img = draw_board(s.board, 80);
  std::mt19937 rng(21);
  std::filesystem::create_directories(dir.path() / "session" / "cam");
  for (int k = 0; k < 10; ++k) {
    const Eigen::Isometry3d X_CB = random_board_pose(s.board, rng, 35.0, 0.5, 0.8, 0.3);
    cv::imwrite(folder + "/cam/board_" + std::to_string(k) + ".png", warp_board(img, cam, X_CB));
  }
  const Eigen::Isometry3d X_WC = pose({1, 0, 0}, kPi, {0.3, 0.1, 0.7});
  SessionTableBoard table;
  table.image = "table_0.png";
  // lying face up: B z (into the board) points down
  table.X_WB = pose({0, 0, 1}, 0.2, {0.15, 0.2, 0.0}) * pose({1, 0, 0}, kPi, {0, 0, 0});
  cv::imwrite(folder + "/cam/table_0.png", warp_board(img, cam, X_WC.inverse() * table.X_WB));
  s.table_boards = {table};
  write_session(folder, s);
  const Session back = read_session(folder);
  CHECK(back.cameras.size() == 1);
  CHECK(back.table_boards[0].image == "table_0.png");
  CHECK((back.table_boards[0].X_WB.matrix() - table.X_WB.matrix()).norm() == 0.0);

  const SessionResult r = calibrate_session(folder);
  REQUIRE(r.calibration.cameras.size() == 1);
  const auto& c = r.calibration.cameras[0];
  CHECK(std::abs(c.model.K(0, 0) / cam.K(0, 0) - 1) < 0.003);
  CHECK((c.X_WC.translation() - X_WC.translation()).norm() < 0.003);
  REQUIRE(r.steps.size() == 2);
  CHECK(r.steps[0].step == "intrinsics");
  CHECK(r.steps[0].views_used == 11);
  CHECK(r.steps[1].step == "extrinsics");
  CHECK(r.steps[1].views_used == 1);

  // errors: missing folder, unreadable image, too few views
  CHECK_THROWS_WITH(calibrate_session(folder + "_nope"),
                    Catch::Contains("_nope: no such session folder"));
  testing::write_file(dir, "session/cam/broken.png", "not a png");
  CHECK_THROWS_WITH(calibrate_session(folder),
                    Catch::Contains("broken.png: cannot read the image"));
  std::filesystem::remove(dir.path() / "session" / "cam" / "broken.png");
  CalibrateOptions strict;
  strict.min_intrinsic_views = 20;
  CHECK_THROWS_WITH(calibrate_session(folder, strict),
                    Catch::Contains("camera 'cam'") && Catch::Contains("need >= 20"));
  testing::write_file(dir, "session/session.yaml", "%YAML:1.0\n---\nboard: {kind: circles}\n");
  CHECK_THROWS_WITH(read_session(folder), Catch::Contains("session.yaml: board.kind"));
}

}  // namespace twinpick::perception
