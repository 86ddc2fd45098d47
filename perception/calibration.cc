#include "perception/calibration.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>
#include <sstream>
#include <stdexcept>

namespace twinpick::perception {
namespace {

namespace fs = std::filesystem;

constexpr double kPi = 3.14159265358979323846;
constexpr int kMinCharucoCorners = 6;

// ---- small helpers -----------------------------------------------------------------------------

const std::map<std::string, int>& dictionaries() {
  static const std::map<std::string, int> names = {
      {"DICT_4X4_50", cv::aruco::DICT_4X4_50},       {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
      {"DICT_4X4_250", cv::aruco::DICT_4X4_250},     {"DICT_4X4_1000", cv::aruco::DICT_4X4_1000},
      {"DICT_5X5_50", cv::aruco::DICT_5X5_50},       {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
      {"DICT_5X5_250", cv::aruco::DICT_5X5_250},     {"DICT_5X5_1000", cv::aruco::DICT_5X5_1000},
      {"DICT_6X6_50", cv::aruco::DICT_6X6_50},       {"DICT_6X6_100", cv::aruco::DICT_6X6_100},
      {"DICT_6X6_250", cv::aruco::DICT_6X6_250},     {"DICT_6X6_1000", cv::aruco::DICT_6X6_1000},
      {"DICT_7X7_50", cv::aruco::DICT_7X7_50},       {"DICT_7X7_100", cv::aruco::DICT_7X7_100},
      {"DICT_7X7_250", cv::aruco::DICT_7X7_250},     {"DICT_7X7_1000", cv::aruco::DICT_7X7_1000},
      {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL},
  };
  return names;
}

cv::Ptr<cv::aruco::Dictionary> dictionary_of(const BoardSpec& board) {
  const auto it = dictionaries().find(board.dictionary);
  if (it == dictionaries().end()) {
    std::string names;
    for (const auto& [name, id] : dictionaries()) names += (names.empty() ? "" : ", ") + name;
    throw std::invalid_argument("board.dictionary: unknown ArUco dictionary '" + board.dictionary +
                                "' (one of " + names + ")");
  }
  return cv::aruco::getPredefinedDictionary(it->second);
}

cv::Ptr<cv::aruco::CharucoBoard> charuco_of(const BoardSpec& board) {
  return cv::aruco::CharucoBoard::create(board.squares_x, board.squares_y,
                                         static_cast<float>(board.square),
                                         static_cast<float>(board.marker), dictionary_of(board));
}

Eigen::Isometry3d from_rt(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) X.linear()(r, c) = R.at<double>(r, c);
    X.translation()[r] = tvec.at<double>(r);
  }
  return X;
}

void to_rt(const Eigen::Isometry3d& X, cv::Mat* rvec, cv::Mat* tvec) {
  cv::Mat R(3, 3, CV_64F);
  *tvec = cv::Mat(3, 1, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R.at<double>(r, c) = X.linear()(r, c);
    tvec->at<double>(r) = X.translation()[r];
  }
  cv::Rodrigues(R, *rvec);
}

// the pose X exp([w, v]): w rotates in X's frame, v moves along X's axes
Eigen::Isometry3d perturbed(const Eigen::Isometry3d& X, const Eigen::Matrix<double, 6, 1>& d) {
  Eigen::Isometry3d D = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d w = d.head<3>();
  if (w.norm() > 0) D.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).matrix();
  D.translation() = d.tail<3>();
  return X * D;
}

// the rotation nearest the mean of rotation matrices (chordal L2 mean)
Eigen::Matrix3d mean_rotation(const std::vector<Eigen::Matrix3d>& Rs) {
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (const auto& R : Rs) sum += R;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(sum, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d R = svd.matrixU() * svd.matrixV().transpose();
  if (R.determinant() < 0) {
    Eigen::Matrix3d U = svd.matrixU();
    U.col(2) *= -1;
    R = U * svd.matrixV().transpose();
  }
  return R;
}

// squared reprojection residuals of a view's object points seen from X_CB
void add_residuals(const CameraModel& model, const Eigen::Isometry3d& X_CB,
                   const BoardDetection& det, std::vector<double>* out) {
  cv::Mat rvec, tvec;
  to_rt(X_CB, &rvec, &tvec);
  std::vector<cv::Point2f> projected;
  cv::projectPoints(det.object_points, rvec, tvec, cv::Mat(model.K), model.dist, projected);
  for (std::size_t i = 0; i < projected.size(); ++i) {
    out->push_back(projected[i].x - det.image_points[i].x);
    out->push_back(projected[i].y - det.image_points[i].y);
  }
}

double rms_of(const std::vector<double>& r) {
  if (r.empty()) return 0.0;
  double s = 0;
  for (double v : r) s += v * v;
  return std::sqrt(s / (r.size() / 2.0));  // per point: sqrt(mean(dx^2 + dy^2))
}

// Levenberg-Marquardt on x (n) with a central-difference Jacobian of residuals(x)
template <typename Residuals>
Eigen::VectorXd levenberg_marquardt(Residuals residuals, Eigen::VectorXd x, int iterations) {
  auto eval = [&](const Eigen::VectorXd& p) {
    const std::vector<double> r = residuals(p);
    return Eigen::Map<const Eigen::VectorXd>(r.data(), static_cast<Eigen::Index>(r.size())).eval();
  };
  Eigen::VectorXd r = eval(x);
  double cost = r.squaredNorm();
  double lambda = 1e-3;
  const double h = 1e-6;
  for (int it = 0; it < iterations; ++it) {
    Eigen::MatrixXd J(r.size(), x.size());
    for (Eigen::Index k = 0; k < x.size(); ++k) {
      Eigen::VectorXd xp = x, xm = x;
      xp[k] += h;
      xm[k] -= h;
      J.col(k) = (eval(xp) - eval(xm)) / (2 * h);
    }
    const Eigen::MatrixXd JtJ = J.transpose() * J;
    const Eigen::VectorXd g = J.transpose() * r;
    bool improved = false;
    for (int tries = 0; tries < 10 && !improved; ++tries) {
      Eigen::MatrixXd A = JtJ;
      A.diagonal() += lambda * JtJ.diagonal().cwiseMax(1e-12);
      const Eigen::VectorXd step = A.ldlt().solve(-g);
      const Eigen::VectorXd x_new = x + step;
      const Eigen::VectorXd r_new = eval(x_new);
      const double cost_new = r_new.squaredNorm();
      if (cost_new < cost) {
        const bool converged = step.norm() < 1e-12 || cost - cost_new < 1e-14 * cost;
        x = x_new;
        r = r_new;
        cost = cost_new;
        lambda = std::max(lambda / 10, 1e-9);
        improved = true;
        if (converged) return x;
      } else {
        lambda *= 10;
      }
    }
    if (!improved) break;
  }
  return x;
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

bool is_image_file(const fs::path& p) {
  static const std::set<std::string> kExt = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"};
  return kExt.count(lower(p.extension().string())) > 0;
}

void write_text_atomic(const std::string& path, const std::string& text) {
  const fs::path target(path);
  if (target.has_parent_path()) {
    std::error_code ec;
    fs::create_directories(target.parent_path(), ec);
  }
  std::random_device rd;
  const std::string tmp = path + ".tmp" + std::to_string(rd());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(path + ": cannot open for writing");
    out << text;
    out.flush();
    if (!out) throw std::runtime_error(path + ": write failed");
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw std::runtime_error(path + ": cannot write (" + ec.message() + ")");
  }
}

cv::FileStorage open_for_reading(const std::string& path) {
  if (!fs::exists(path)) throw std::runtime_error(path + ": no such file");
  cv::FileStorage fs_in;
  try {
    fs_in.open(path, cv::FileStorage::READ);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(path + ": not an OpenCV FileStorage YAML file (" + e.msg + ")");
  }
  if (!fs_in.isOpened()) throw std::runtime_error(path + ": cannot open");
  return fs_in;
}

// field readers that say "where: field: what"
std::string read_string(const cv::FileNode& node, const std::string& key, const std::string& where,
                        bool required, const std::string& fallback = "") {
  const cv::FileNode n = node[key];
  if (n.empty() || n.isNone()) {
    if (required) throw std::runtime_error(where + "." + key + ": missing");
    return fallback;
  }
  if (!n.isString()) throw std::runtime_error(where + "." + key + ": must be a string");
  return static_cast<std::string>(n);
}

double read_number(const cv::FileNode& node, const std::string& key, const std::string& where,
                   bool required, double fallback = 0.0) {
  const cv::FileNode n = node[key];
  if (n.empty() || n.isNone()) {
    if (required) throw std::runtime_error(where + "." + key + ": missing");
    return fallback;
  }
  if (!n.isReal() && !n.isInt()) throw std::runtime_error(where + "." + key + ": must be a number");
  return static_cast<double>(n);
}

cv::Mat read_matrix(const cv::FileNode& node, const std::string& key, const std::string& where) {
  const cv::FileNode n = node[key];
  if (n.empty() || n.isNone()) throw std::runtime_error(where + "." + key + ": missing");
  cv::Mat m;
  try {
    n >> m;
  } catch (const cv::Exception& e) {
    throw std::runtime_error(where + "." + key + ": not an !!opencv-matrix (" + e.msg + ")");
  }
  if (m.empty()) throw std::runtime_error(where + "." + key + ": not an !!opencv-matrix");
  m.convertTo(m, CV_64F);
  return m;
}

Eigen::Isometry3d read_pose(const cv::FileNode& node, const std::string& key,
                            const std::string& where) {
  const cv::Mat m = read_matrix(node, key, where);
  if (m.rows != 4 || m.cols != 4)
    throw std::runtime_error(where + "." + key + ": must be a 4x4 matrix, got " +
                             std::to_string(m.rows) + "x" + std::to_string(m.cols));
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) M(r, c) = m.at<double>(r, c);
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 ||
      R.determinant() < 0 || (M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 0)
    throw std::runtime_error(where + "." + key +
                             ": not a rigid transform (rotation not orthonormal or last row not "
                             "0 0 0 1)");
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = R;
  X.translation() = M.topRightCorner<3, 1>();
  return X;
}

std::mt19937_64 rng_for(std::uint64_t seed, const std::string& name) {
  // every camera and pair draws from its own stream: FNV-1a of its name mixed with the seed
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : name) h = (h ^ c) * 1099511628211ull;
  std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                    static_cast<std::uint32_t>(h), static_cast<std::uint32_t>(h >> 32)};
  return std::mt19937_64(seq);
}

Eigen::Vector3d random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  for (;;) {
    const Eigen::Vector3d v(n(rng), n(rng), n(rng));
    if (v.norm() > 1e-6) return v.normalized();
  }
}

Eigen::Isometry3d perturb_pose(const Eigen::Isometry3d& X, double rotation_deg,
                               double translation_m, std::mt19937_64& rng) {
  Eigen::Isometry3d out = X;
  if (rotation_deg != 0.0) {
    out.linear() = X.linear() * Eigen::AngleAxisd(rotation_deg * kPi / 180.0, random_unit(rng)).matrix();
  }
  if (translation_m != 0.0) out.translation() += translation_m * random_unit(rng);
  return out;
}

}  // namespace

// ---- boards -----------------------------------------------------------------------------------

void validate(const BoardSpec& board) {
  if (board.squares_x < 3 || board.squares_y < 3)
    throw std::invalid_argument("board: squares_x and squares_y must be >= 3");
  if (!(board.square > 0)) throw std::invalid_argument("board.square: must be > 0 m");
  if (board.kind == BoardKind::kChessboard) {
    if ((board.squares_x + board.squares_y) % 2 == 0)
      throw std::invalid_argument(
          "board: a chessboard needs squares_x + squares_y odd (else its orientation is "
          "ambiguous), got " +
          std::to_string(board.squares_x) + " x " + std::to_string(board.squares_y));
    return;
  }
  if (!(board.marker > 0) || board.marker >= board.square)
    throw std::invalid_argument("board.marker: must be > 0 and < board.square");
  const auto dict = dictionary_of(board);
  const int markers = board.squares_x * board.squares_y / 2;
  if (dict->bytesList.rows < markers)
    throw std::invalid_argument("board.dictionary: " + board.dictionary + " has " +
                                std::to_string(dict->bytesList.rows) + " markers, the board needs " +
                                std::to_string(markers));
}

std::vector<cv::Point3f> board_corners_B(const BoardSpec& board) {
  std::vector<cv::Point3f> out;
  for (int j = 0; j < board.squares_y - 1; ++j)
    for (int i = 0; i < board.squares_x - 1; ++i)
      out.emplace_back(static_cast<float>((i + 1) * board.square),
                       static_cast<float>((j + 1) * board.square), 0.0f);
  return out;
}

BoardImage draw_board(const BoardSpec& board, int px_per_square, double margin_squares) {
  validate(board);
  if (px_per_square < 8) throw std::invalid_argument("draw_board: px_per_square must be >= 8");
  const int margin = static_cast<int>(std::lround(margin_squares * px_per_square));
  const int w = board.squares_x * px_per_square + 2 * margin;
  const int h = board.squares_y * px_per_square + 2 * margin;
  BoardImage out;
  out.image = cv::Mat(h, w, CV_8UC1, cv::Scalar(kBoardWhite));
  out.px_per_m = px_per_square / board.square;
  out.width_m = w / out.px_per_m;
  out.height_m = h / out.px_per_m;
  out.origin_m = cv::Point2d(margin / out.px_per_m, margin / out.px_per_m);

  // squares: black where (i + j) is even for a chessboard; ChArUco: black where no marker is
  std::vector<std::vector<bool>> has_marker(board.squares_y,
                                            std::vector<bool>(board.squares_x, false));
  cv::Ptr<cv::aruco::CharucoBoard> charuco;
  if (board.kind == BoardKind::kCharuco) {
    charuco = charuco_of(board);
    for (const auto& corners : charuco->objPoints) {
      const cv::Point3f c = (corners[0] + corners[2]) * 0.5f;
      has_marker[static_cast<int>(c.y / board.square)][static_cast<int>(c.x / board.square)] = true;
    }
  }
  for (int j = 0; j < board.squares_y; ++j)
    for (int i = 0; i < board.squares_x; ++i) {
      const bool black = board.kind == BoardKind::kChessboard ? (i + j) % 2 == 0 : !has_marker[j][i];
      if (!black) continue;
      out.image(cv::Rect(margin + i * px_per_square, margin + j * px_per_square, px_per_square,
                         px_per_square))
          .setTo(kBoardBlack);
    }
  if (!charuco) return out;

  // markers: each bit cell filled where pixel centres fall inside it
  const auto dict = dictionary_of(board);
  const int cells = dict->markerSize + 2;
  for (std::size_t m = 0; m < charuco->objPoints.size(); ++m) {
    const auto& c = charuco->objPoints[m];
    // this module assumes OpenCV's layout: marker image rows along +y of B (checked here)
    if (!(c[1].x > c[0].x && c[3].y > c[0].y))
      throw std::logic_error("draw_board: this OpenCV's ChArUco marker layout is not supported");
    cv::Mat bits;
    cv::aruco::drawMarker(dict, charuco->ids[m], cells, bits, 1);
    const double x0 = c[0].x * out.px_per_m + margin, y0 = c[0].y * out.px_per_m + margin;
    const double cell = board.marker * out.px_per_m / cells;
    for (int r = 0; r < cells; ++r)
      for (int k = 0; k < cells; ++k) {
        const int u0 = static_cast<int>(std::ceil(x0 + k * cell - 0.5));
        const int u1 = static_cast<int>(std::ceil(x0 + (k + 1) * cell - 0.5));
        const int v0 = static_cast<int>(std::ceil(y0 + r * cell - 0.5));
        const int v1 = static_cast<int>(std::ceil(y0 + (r + 1) * cell - 0.5));
        out.image(cv::Rect(u0, v0, u1 - u0, v1 - v0))
            .setTo(bits.at<unsigned char>(r, k) ? kBoardWhite : kBoardBlack);
      }
  }
  return out;
}

BoardDetection detect_board(const cv::Mat& image, const BoardSpec& board) {
  BoardDetection det;
  if (image.empty()) {
    det.failure = "empty image";
    return det;
  }
  cv::Mat gray;
  if (image.channels() == 3)
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  else if (image.channels() == 4)
    cv::cvtColor(image, gray, cv::COLOR_BGRA2GRAY);
  else
    gray = image;
  if (gray.depth() != CV_8U) gray.convertTo(gray, CV_8U);
  const std::vector<cv::Point3f> all_B = board_corners_B(board);

  if (board.kind == BoardKind::kChessboard) {
    const int nx = board.squares_x - 1, ny = board.squares_y - 1;
    std::vector<cv::Point2f> corners;
    bool found = cv::findChessboardCornersSB(
        gray, cv::Size(nx, ny), corners,
        cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_ACCURACY);
    if (!found) {
      found = cv::findChessboardCorners(gray, cv::Size(nx, ny), corners,
                                        cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
      if (found)
        cv::cornerSubPix(gray, corners, cv::Size(5, 5), cv::Size(-1, -1),
                         cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-4));
    }
    if (!found || static_cast<int>(corners.size()) != nx * ny) {
      det.failure = "no chessboard of " + std::to_string(nx) + "x" + std::to_string(ny) +
                    " inner corners found";
      return det;
    }
    // handedness: B's x cross y points into the image plane's +z for a board seen from the front
    const cv::Point2f a = corners[1] - corners[0], b = corners[nx] - corners[0];
    if (a.x * b.y - a.y * b.x < 0) {
      for (int j = 0; j < ny; ++j)
        std::reverse(corners.begin() + j * nx, corners.begin() + (j + 1) * nx);
    }
    // 180 degrees: square (0, 0) is black, its neighbour (1, 0) white
    const cv::Mat H = cv::findHomography(
        [&] {
          std::vector<cv::Point2f> p;
          for (const auto& q : all_B) p.emplace_back(q.x, q.y);
          return p;
        }(),
        corners, 0);
    auto mean_at = [&](double x, double y) {
      std::vector<cv::Point2f> src{cv::Point2f(static_cast<float>(x), static_cast<float>(y))}, dst;
      cv::perspectiveTransform(src, dst, H);
      const int r = std::max(1, static_cast<int>(0.15 * cv::norm(a)));
      const cv::Rect box(cvRound(dst[0].x) - r, cvRound(dst[0].y) - r, 2 * r + 1, 2 * r + 1);
      const cv::Rect clipped = box & cv::Rect(0, 0, gray.cols, gray.rows);
      if (clipped.area() == 0) return -1.0;
      return cv::mean(gray(clipped))[0];
    };
    const double s = board.square;
    const double first = mean_at(0.5 * s, 0.5 * s), second = mean_at(1.5 * s, 0.5 * s);
    const double last = mean_at((board.squares_x - 0.5) * s, (board.squares_y - 0.5) * s);
    if (first < 0 && last < 0) {
      det.failure = "chessboard orientation unknown (outer squares outside the image)";
      return det;
    }
    // the far corner square (sx-1, sy-1) is white when (0, 0) is black
    const bool flipped = first >= 0 ? first > second : last < second;
    if (flipped) std::reverse(corners.begin(), corners.end());
    det.found = true;
    det.image_points = corners;
    det.object_points = all_B;
    det.ids.resize(corners.size());
    std::iota(det.ids.begin(), det.ids.end(), 0);
    return det;
  }

  const auto charuco = charuco_of(board);
  std::vector<std::vector<cv::Point2f>> marker_corners;
  std::vector<int> marker_ids;
  cv::aruco::detectMarkers(gray, charuco->dictionary, marker_corners, marker_ids);
  if (marker_ids.empty()) {
    det.failure = "no ArUco marker of " + board.dictionary + " found";
    return det;
  }
  std::vector<cv::Point2f> corners;
  std::vector<int> ids;
  cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, gray, charuco, corners, ids);
  if (static_cast<int>(ids.size()) < kMinCharucoCorners) {
    det.failure = std::to_string(ids.size()) + " ChArUco corners (need " +
                  std::to_string(kMinCharucoCorners) + ")";
    return det;
  }
  if (cv::aruco::testCharucoCornersCollinear(charuco, ids)) {
    det.failure = "ChArUco corners collinear";
    return det;
  }
  // refine again with a window that stays inside the white gap between a corner and the markers
  // (4.6's own refinement leaves the corners about half a pixel off)
  double side = 0;
  for (const auto& m : marker_corners)
    side += 0.25 * (cv::norm(m[1] - m[0]) + cv::norm(m[2] - m[1]) + cv::norm(m[3] - m[2]) +
                    cv::norm(m[0] - m[3]));
  side /= static_cast<double>(marker_corners.size());
  const double gap_px = side * (board.square - board.marker) / (2.0 * board.marker);
  const int half = std::clamp(static_cast<int>(std::floor(0.85 * gap_px)), 2, 12);
  cv::cornerSubPix(gray, corners, cv::Size(half, half), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-5));
  std::vector<std::size_t> order(ids.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) { return ids[x] < ids[y]; });
  for (std::size_t k : order) {
    det.ids.push_back(ids[k]);
    det.image_points.push_back(corners[k]);
    det.object_points.push_back(all_B[ids[k]]);
  }
  det.found = true;
  return det;
}

// ---- calibration steps ----------------------------------------------------------------------------

const char* to_string(DistortionModel model) {
  switch (model) {
    case DistortionModel::kNone: return "none";
    case DistortionModel::kRadial2: return "radial2";
    case DistortionModel::kRadial3: return "radial3";
    case DistortionModel::kFull5: return "full5";
    case DistortionModel::kRational8: return "rational8";
  }
  return "?";
}

DistortionModel distortion_model_from_string(const std::string& name) {
  for (auto m : {DistortionModel::kNone, DistortionModel::kRadial2, DistortionModel::kRadial3,
                 DistortionModel::kFull5, DistortionModel::kRational8})
    if (name == to_string(m)) return m;
  throw std::invalid_argument("unknown distortion model '" + name +
                              "' (none, radial2, radial3, full5, rational8)");
}

IntrinsicResult calibrate_intrinsics(const std::string& camera, const std::vector<BoardView>& views,
                                     cv::Size image_size, DistortionModel distortion,
                                     int min_views) {
  IntrinsicResult res;
  std::vector<const BoardView*> usable;
  for (const auto& v : views) {
    if (!v.detection.found)
      res.rejected.push_back(v.image + ": " + v.detection.failure);
    else if (v.detection.image_points.size() < 6)
      res.rejected.push_back(v.image + ": fewer than 6 corners");
    else
      usable.push_back(&v);
  }
  if (static_cast<int>(usable.size()) < std::max(min_views, 3))
    throw std::runtime_error("camera '" + camera + "': the board was found in " +
                             std::to_string(usable.size()) + " of " + std::to_string(views.size()) +
                             " images (need >= " + std::to_string(std::max(min_views, 3)) +
                             "): record more images with the whole board in view at varied tilts");
  int flags = 0;
  switch (distortion) {
    case DistortionModel::kNone:
      flags = cv::CALIB_ZERO_TANGENT_DIST | cv::CALIB_FIX_K1 | cv::CALIB_FIX_K2 | cv::CALIB_FIX_K3;
      break;
    case DistortionModel::kRadial2: flags = cv::CALIB_ZERO_TANGENT_DIST | cv::CALIB_FIX_K3; break;
    case DistortionModel::kRadial3: flags = cv::CALIB_ZERO_TANGENT_DIST; break;
    case DistortionModel::kFull5: flags = 0; break;
    case DistortionModel::kRational8: flags = cv::CALIB_RATIONAL_MODEL; break;
  }
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-12);
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<std::vector<cv::Point3f>> object;
    std::vector<std::vector<cv::Point2f>> image;
    for (const auto* v : usable) {
      object.push_back(v->detection.object_points);
      image.push_back(v->detection.image_points);
    }
    cv::Mat K = cv::Mat::eye(3, 3, CV_64F), dist = cv::Mat::zeros(
        1, distortion == DistortionModel::kRational8 ? 8 : 5, CV_64F);
    std::vector<cv::Mat> rvecs, tvecs;
    cv::Mat std_in, std_ex, per_view;
    res.rms_px = cv::calibrateCamera(object, image, image_size, K, dist, rvecs, tvecs, std_in,
                                     std_ex, per_view, flags, criteria);
    res.model.size = image_size;
    res.model.K = cv::Matx33d(K);
    res.model.dist = dist.reshape(1, 1).clone();
    std::vector<double> errors(per_view.begin<double>(), per_view.end<double>());
    std::vector<double> sorted = errors;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double limit = std::max(3.0 * sorted[sorted.size() / 2], 0.5);
    std::vector<const BoardView*> kept;
    std::vector<std::string> outliers;
    for (std::size_t k = 0; k < usable.size(); ++k) {
      if (errors[k] > limit)
        outliers.push_back(usable[k]->image + ": reprojection RMS " + std::to_string(errors[k]) +
                           " px > " + std::to_string(limit) + " px");
      else
        kept.push_back(usable[k]);
    }
    // outliers are dropped once, unless too few views would remain
    if (pass == 0 && !outliers.empty() && static_cast<int>(kept.size()) >= std::max(min_views, 3)) {
      res.rejected.insert(res.rejected.end(), outliers.begin(), outliers.end());
      usable = kept;
      continue;
    }
    res.view_rms_px = errors;
    for (std::size_t k = 0; k < usable.size(); ++k) {
      res.used.push_back(usable[k]->image);
      res.X_CB.push_back(from_rt(rvecs[k], tvecs[k]));
    }
    break;
  }
  return res;
}

StereoResult calibrate_stereo(const std::string& name, const CalibratedCamera& left,
                              const CalibratedCamera& right, const std::vector<BoardView>& left_views,
                              const std::vector<BoardView>& right_views, int min_views) {
  if (left.model.size != right.model.size)
    throw std::runtime_error("stereo pair '" + name + "': image sizes of " + left.name + " and " +
                             right.name + " differ");
  std::vector<std::vector<cv::Point3f>> object;
  std::vector<std::vector<cv::Point2f>> image_l, image_r;
  StereoResult res;
  for (std::size_t k = 0; k < std::min(left_views.size(), right_views.size()); ++k) {
    const auto& a = left_views[k].detection;
    const auto& b = right_views[k].detection;
    if (!a.found || !b.found) continue;
    std::vector<cv::Point3f> o;
    std::vector<cv::Point2f> pl, pr;
    std::size_t j = 0;
    for (std::size_t i = 0; i < a.ids.size(); ++i) {
      while (j < b.ids.size() && b.ids[j] < a.ids[i]) ++j;
      if (j < b.ids.size() && b.ids[j] == a.ids[i]) {
        o.push_back(a.object_points[i]);
        pl.push_back(a.image_points[i]);
        pr.push_back(b.image_points[j]);
      }
    }
    if (o.size() < 6) continue;
    object.push_back(o);
    image_l.push_back(pl);
    image_r.push_back(pr);
    res.used.push_back(left_views[k].image);
  }
  if (static_cast<int>(object.size()) < std::max(min_views, 1))
    throw std::runtime_error("stereo pair '" + name + "': " + std::to_string(object.size()) +
                             " image pairs show the board to both " + left.name + " and " +
                             right.name + " (need >= " + std::to_string(min_views) +
                             "): record the board where both cameras see it");
  cv::Mat K1(left.model.K), D1 = left.model.dist.clone(), K2(right.model.K),
      D2 = right.model.dist.clone();
  cv::Mat R, T, E, F;
  res.pair.rms_px = cv::stereoCalibrate(
      object, image_l, image_r, K1, D1, K2, D2, left.model.size, R, T, E, F, cv::CALIB_FIX_INTRINSIC,
      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-12));
  res.pair.name = name;
  res.pair.left = left.name;
  res.pair.right = right.name;
  res.pair.X_LR = from_rt([&] {
                            cv::Mat rv;
                            cv::Rodrigues(R, rv);
                            return rv;
                          }(),
                          T)
                      .inverse();
  cv::stereoRectify(K1, D1, K2, D2, left.model.size, R, T, res.R1, res.R2, res.P1, res.P2, res.Q,
                    cv::CALIB_ZERO_DISPARITY, 0);
  res.rectified_f = res.P1.at<double>(0, 0);
  return res;
}

bool board_pose(const CameraModel& model, const BoardDetection& detection, Eigen::Isometry3d* X_CB,
                double* rms_px) {
  if (!detection.found || detection.object_points.size() < 4) return false;
  cv::Mat rvec, tvec;
  if (!cv::solvePnP(detection.object_points, detection.image_points, cv::Mat(model.K), model.dist,
                    rvec, tvec, false, cv::SOLVEPNP_IPPE))
    return false;
  cv::solvePnPRefineLM(detection.object_points, detection.image_points, cv::Mat(model.K),
                       model.dist, rvec, tvec);
  *X_CB = from_rt(rvec, tvec);
  if (rms_px) {
    std::vector<double> r;
    add_residuals(model, *X_CB, detection, &r);
    *rms_px = rms_of(r);
  }
  return true;
}

HandEyeResult calibrate_hand_eye(const std::string& camera, const CameraModel& model,
                                 const std::vector<Eigen::Isometry3d>& X_WF,
                                 const std::vector<BoardView>& views, HandEyeMethod method,
                                 bool refine, int min_views) {
  if (X_WF.size() != views.size())
    throw std::invalid_argument("calibrate_hand_eye: one flange pose per view");
  HandEyeResult res;
  std::vector<Eigen::Isometry3d> flange, cam_board;
  std::vector<const BoardDetection*> dets;
  for (std::size_t k = 0; k < views.size(); ++k) {
    Eigen::Isometry3d X_CB;
    if (!board_pose(model, views[k].detection, &X_CB)) continue;
    flange.push_back(X_WF[k]);
    cam_board.push_back(X_CB);
    dets.push_back(&views[k].detection);
    res.used.push_back(views[k].image);
  }
  const int need = std::max(min_views, 3);
  if (static_cast<int>(flange.size()) < need)
    throw std::runtime_error("camera '" + camera + "' (hand-eye): the board was found in " +
                             std::to_string(flange.size()) + " of " + std::to_string(views.size()) +
                             " arm poses (need >= " + std::to_string(need) +
                             "): move the arm so the camera sees the whole board from more poses");
  // the motions must turn about at least two different axes
  double spread = 0.0;
  std::vector<Eigen::Vector3d> axes;
  for (std::size_t i = 0; i < flange.size(); ++i)
    for (std::size_t j = i + 1; j < flange.size(); ++j) {
      const Eigen::AngleAxisd aa(flange[i].linear().transpose() * flange[j].linear());
      if (aa.angle() > 2.0 * kPi / 180.0) axes.push_back(aa.axis());
    }
  for (std::size_t i = 0; i < axes.size(); ++i)
    for (std::size_t j = i + 1; j < axes.size(); ++j)
      spread = std::max(spread, axes[i].cross(axes[j]).norm());
  if (spread < std::sin(10.0 * kPi / 180.0))
    throw std::runtime_error("camera '" + camera +
                             "' (hand-eye): the arm poses do not rotate about two different axes "
                             "(tilt the camera about more than one axis between poses)");

  std::vector<cv::Mat> R_g2b, t_g2b, R_t2c, t_t2c;
  for (std::size_t k = 0; k < flange.size(); ++k) {
    // fresh matrices per entry: cv::Mat shares its data, so a reused one would overwrite them
    cv::Mat rv_f, tv_f, R_f, rv_c, tv_c, R_c;
    to_rt(flange[k], &rv_f, &tv_f);
    cv::Rodrigues(rv_f, R_f);
    R_g2b.push_back(R_f);
    t_g2b.push_back(tv_f);
    to_rt(cam_board[k], &rv_c, &tv_c);
    cv::Rodrigues(rv_c, R_c);
    R_t2c.push_back(R_c);
    t_t2c.push_back(tv_c);
  }
  cv::Mat R_c2g, t_c2g;
  cv::calibrateHandEye(R_g2b, t_g2b, R_t2c, t_t2c, R_c2g, t_c2g,
                       static_cast<cv::HandEyeCalibrationMethod>(static_cast<int>(method)));
  {
    cv::Mat rv;
    cv::Rodrigues(R_c2g, rv);
    res.X_FC = from_rt(rv, t_c2g);
  }
  // the static board: mean of its pose through each view
  auto board_in_W = [&](const Eigen::Isometry3d& X_FC) {
    std::vector<Eigen::Matrix3d> Rs;
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    for (std::size_t k = 0; k < flange.size(); ++k) {
      const Eigen::Isometry3d X = flange[k] * X_FC * cam_board[k];
      Rs.push_back(X.linear());
      p += X.translation();
    }
    Eigen::Isometry3d X_WB = Eigen::Isometry3d::Identity();
    X_WB.linear() = mean_rotation(Rs);
    X_WB.translation() = p / static_cast<double>(flange.size());
    return X_WB;
  };
  res.X_WB = board_in_W(res.X_FC);
  auto residuals_of = [&](const Eigen::Isometry3d& X_FC, const Eigen::Isometry3d& X_WB) {
    std::vector<double> r;
    for (std::size_t k = 0; k < flange.size(); ++k)
      add_residuals(model, (flange[k] * X_FC).inverse() * X_WB, *dets[k], &r);
    return r;
  };
  res.closed_form_rms_px = rms_of(residuals_of(res.X_FC, res.X_WB));
  res.rms_px = res.closed_form_rms_px;
  if (!refine) return res;
  const Eigen::Isometry3d X_FC0 = res.X_FC, X_WB0 = res.X_WB;
  auto params_to_poses = [&](const Eigen::VectorXd& x, Eigen::Isometry3d* X_FC,
                             Eigen::Isometry3d* X_WB) {
    *X_FC = perturbed(X_FC0, x.head<6>());
    *X_WB = perturbed(X_WB0, x.tail<6>());
  };
  const Eigen::VectorXd x = levenberg_marquardt(
      [&](const Eigen::VectorXd& p) {
        Eigen::Isometry3d a, b;
        params_to_poses(p, &a, &b);
        return residuals_of(a, b);
      },
      Eigen::VectorXd::Zero(12), 50);
  Eigen::Isometry3d X_FC, X_WB;
  params_to_poses(x, &X_FC, &X_WB);
  const double rms = rms_of(residuals_of(X_FC, X_WB));
  if (rms <= res.closed_form_rms_px) {
    res.X_FC = X_FC;
    res.X_WB = X_WB;
    res.rms_px = rms;
  }
  return res;
}

ExtrinsicResult calibrate_extrinsics(const std::string& camera, const CameraModel& model,
                                     const std::vector<Eigen::Isometry3d>& X_WB,
                                     const std::vector<BoardView>& views) {
  if (X_WB.size() != views.size())
    throw std::invalid_argument("calibrate_extrinsics: one board pose per view");
  ExtrinsicResult res;
  std::vector<cv::Point3d> object_W;
  std::vector<cv::Point2d> image;
  for (std::size_t k = 0; k < views.size(); ++k) {
    const auto& d = views[k].detection;
    if (!d.found) continue;
    for (std::size_t i = 0; i < d.object_points.size(); ++i) {
      const Eigen::Vector3d p = X_WB[k] * Eigen::Vector3d(d.object_points[i].x, d.object_points[i].y,
                                                          d.object_points[i].z);
      object_W.emplace_back(p.x(), p.y(), p.z());
      image.emplace_back(d.image_points[i].x, d.image_points[i].y);
    }
    res.used.push_back(views[k].image);
  }
  if (res.used.empty())
    throw std::runtime_error("camera '" + camera + "' (extrinsics): the board lying on the table "
                             "was found in none of " + std::to_string(views.size()) +
                             " images: place it where the camera sees all of it");
  cv::Mat rvec, tvec;
  // a first guess from the first view alone (IPPE is exact for one plane), then all views
  {
    Eigen::Isometry3d X_CB;
    std::size_t first = 0;
    while (!views[first].detection.found) ++first;
    board_pose(model, views[first].detection, &X_CB);
    to_rt(X_CB * X_WB[first].inverse(), &rvec, &tvec);
  }
  cv::solvePnP(object_W, image, cv::Mat(model.K), model.dist, rvec, tvec, true,
               cv::SOLVEPNP_ITERATIVE);
  cv::solvePnPRefineLM(object_W, image, cv::Mat(model.K), model.dist, rvec, tvec);
  const Eigen::Isometry3d X_CW = from_rt(rvec, tvec);
  res.X_WC = X_CW.inverse();
  std::vector<cv::Point2d> projected;
  cv::projectPoints(object_W, rvec, tvec, cv::Mat(model.K), model.dist, projected);
  double s = 0;
  for (std::size_t i = 0; i < projected.size(); ++i) {
    const cv::Point2d e = projected[i] - image[i];
    s += e.dot(e);
  }
  res.rms_px = std::sqrt(s / static_cast<double>(projected.size()));
  return res;
}

// ---- calibration file -----------------------------------------------------------------------------

void write_calibration(const std::string& path, const RigCalibration& calibration) {
  cv::FileStorage out(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                                   cv::FileStorage::FORMAT_YAML);
  out << "source" << calibration.source;
  out << "cameras"
      << "[";
  for (const auto& cam : calibration.cameras) {
    out << "{";
    write_camera_fields(out, cam.name, cam.parent, cam.model, cam.X_WC);
    out << "X_LC" << pose_matrix(cam.X_LC);
    out << "rms_px" << cam.rms_px;
    out << "}";
  }
  out << "]";
  out << "stereo"
      << "[";
  for (const auto& pair : calibration.stereo) {
    out << "{";
    out << "name" << pair.name;
    out << "left" << pair.left;
    out << "right" << pair.right;
    out << "X_LR" << pose_matrix(pair.X_LR);
    out << "rms_px" << pair.rms_px;
    out << "}";
  }
  out << "]";
  write_text_atomic(path, out.releaseAndGetString());
}

RigCalibration read_calibration(const std::string& path) {
  cv::FileStorage in = open_for_reading(path);
  RigCalibration cal;
  const cv::FileNode root = in.root();
  cal.source = read_string(root, "source", path, false, path);
  const cv::FileNode cams = in["cameras"];
  if (!cams.isSeq()) throw std::runtime_error(path + ": cameras: missing or not a list");
  int index = 0;
  for (const auto& node : cams) {
    const std::string where = path + ": cameras[" + std::to_string(index++) + "]";
    CalibratedCamera cam;
    cam.name = read_string(node, "name", where, true);
    if (cam.name.empty()) throw std::runtime_error(where + ".name: empty");
    cam.parent = read_string(node, "parent", where, false);
    const int w = static_cast<int>(read_number(node, "image_width", where, true));
    const int h = static_cast<int>(read_number(node, "image_height", where, true));
    if (w <= 0 || h <= 0) throw std::runtime_error(where + ".image_width/image_height: must be > 0");
    cam.model.size = {w, h};
    const cv::Mat K = read_matrix(node, "K", where);
    if (K.rows != 3 || K.cols != 3) throw std::runtime_error(where + ".K: must be 3x3");
    cam.model.K = cv::Matx33d(K);
    if (!(cam.model.K(0, 0) > 0) || !(cam.model.K(1, 1) > 0))
      throw std::runtime_error(where + ".K: focal lengths must be > 0");
    cv::Mat dist = read_matrix(node, "dist", where);
    dist = dist.reshape(1, 1);
    static const std::set<int> kSizes = {4, 5, 8, 12, 14};
    if (!kSizes.count(dist.cols))
      throw std::runtime_error(where + ".dist: must have 4, 5, 8, 12 or 14 coefficients, got " +
                               std::to_string(dist.cols));
    cam.model.dist = dist.clone();
    cam.X_WC = read_pose(node, "X_WC", where);
    cam.X_LC = node["X_LC"].empty() ? Eigen::Isometry3d::Identity() : read_pose(node, "X_LC", where);
    cam.rms_px = read_number(node, "rms_px", where, false);
    cal.cameras.push_back(cam);
  }
  const cv::FileNode pairs = in["stereo"];
  if (!pairs.empty() && !pairs.isNone()) {
    if (!pairs.isSeq()) throw std::runtime_error(path + ": stereo: not a list");
    index = 0;
    for (const auto& node : pairs) {
      const std::string where = path + ": stereo[" + std::to_string(index++) + "]";
      StereoPair pair;
      pair.name = read_string(node, "name", where, true);
      pair.left = read_string(node, "left", where, true);
      pair.right = read_string(node, "right", where, true);
      if (!cal.camera(pair.left))
        throw std::runtime_error(where + ".left: no camera '" + pair.left + "' in cameras");
      if (!cal.camera(pair.right))
        throw std::runtime_error(where + ".right: no camera '" + pair.right + "' in cameras");
      pair.X_LR = read_pose(node, "X_LR", where);
      pair.rms_px = read_number(node, "rms_px", where, false);
      cal.stereo.push_back(pair);
    }
  }
  return cal;
}

// ---- error injection ---------------------------------------------------------------------------

bool CalibrationError::any() const {
  return focal_scale != 0 || principal_point_px != 0 || extrinsic_rotation_deg != 0 ||
         extrinsic_translation_m != 0 || hand_eye_rotation_deg != 0 ||
         hand_eye_translation_m != 0 || stereo_baseline_m != 0;
}

RigCalibration inject_calibration_error(const RigCalibration& calibration,
                                        const CalibrationError& error, std::uint64_t seed) {
  RigCalibration out = calibration;
  if (!error.any()) return out;
  for (auto& cam : out.cameras) {
    std::mt19937_64 rng = rng_for(seed, "camera:" + cam.name);
    const double sign = std::bernoulli_distribution(0.5)(rng) ? 1.0 : -1.0;
    const double angle = std::uniform_real_distribution<double>(0.0, 2 * kPi)(rng);
    cam.model.K(0, 0) *= 1.0 + sign * error.focal_scale;
    cam.model.K(1, 1) *= 1.0 + sign * error.focal_scale;
    cam.model.K(0, 2) += error.principal_point_px * std::cos(angle);
    cam.model.K(1, 2) += error.principal_point_px * std::sin(angle);
    if (cam.parent.empty())
      cam.X_WC = perturb_pose(cam.X_WC, error.extrinsic_rotation_deg, error.extrinsic_translation_m, rng);
    else
      cam.X_LC = perturb_pose(cam.X_LC, error.hand_eye_rotation_deg, error.hand_eye_translation_m, rng);
  }
  for (auto& pair : out.stereo) {
    std::mt19937_64 rng = rng_for(seed, "stereo:" + pair.name);
    const double sign = std::bernoulli_distribution(0.5)(rng) ? 1.0 : -1.0;
    const Eigen::Vector3d t = pair.X_LR.translation();
    if (error.stereo_baseline_m != 0 && t.norm() > 0)
      pair.X_LR.translation() = t.normalized() * std::max(0.0, t.norm() + sign * error.stereo_baseline_m);
    const CalibratedCamera* left = nullptr;
    for (const auto& c : out.cameras)
      if (c.name == pair.left) left = &c;
    for (auto& c : out.cameras)
      if (c.name == pair.right && left) c.X_WC = left->X_WC * pair.X_LR;
  }
  out.source = calibration.source + " + injected error";
  return out;
}

// ---- sessions ----------------------------------------------------------------------------------

void write_session(const std::string& folder, const Session& session) {
  validate(session.board);
  cv::FileStorage out(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                                   cv::FileStorage::FORMAT_YAML);
  out << "board"
      << "{";
  out << "kind" << (session.board.kind == BoardKind::kChessboard ? "chessboard" : "charuco");
  out << "squares_x" << session.board.squares_x << "squares_y" << session.board.squares_y;
  out << "square" << session.board.square;
  if (session.board.kind == BoardKind::kCharuco) {
    out << "marker" << session.board.marker << "dictionary" << session.board.dictionary;
  }
  out << "}";
  out << "cameras"
      << "[";
  for (const auto& c : session.cameras) {
    out << "{"
        << "name" << c.name << "kind" << (c.wrist ? "wrist" : "fixed");
    if (c.wrist) out << "parent" << c.parent;
    out << "distortion" << to_string(c.distortion) << "}";
  }
  out << "]";
  out << "stereo"
      << "[";
  for (const auto& s : session.stereo)
    out << "{"
        << "name" << s.name << "left" << s.left << "right" << s.right << "}";
  out << "]";
  out << "table_boards"
      << "[";
  for (const auto& t : session.table_boards)
    out << "{"
        << "image" << t.image << "X_WB" << pose_matrix(t.X_WB) << "}";
  out << "]";
  out << "arm_poses"
      << "[";
  for (const auto& a : session.arm_poses)
    out << "{"
        << "camera" << a.camera << "image" << a.image << "X_BaseFlange" << pose_matrix(a.X_BaseFlange)
        << "}";
  out << "]";
  std::error_code ec;
  fs::create_directories(folder, ec);
  write_text_atomic((fs::path(folder) / "session.yaml").string(), out.releaseAndGetString());
}

Session read_session(const std::string& folder) {
  if (!fs::is_directory(folder))
    throw std::runtime_error(folder + ": no such session folder (record one: session.yaml and "
                             "one image folder per camera, see perception/calibration.h)");
  const std::string path = (fs::path(folder) / "session.yaml").string();
  if (!fs::exists(path))
    throw std::runtime_error(path + ": missing (a session folder needs session.yaml with the "
                             "board, the cameras and the arm poses, see perception/calibration.h)");
  cv::FileStorage in = open_for_reading(path);
  Session s;
  const cv::FileNode board = in["board"];
  if (!board.isMap()) throw std::runtime_error(path + ": board: missing or not a map");
  const std::string where_b = path + ": board";
  const std::string kind = read_string(board, "kind", where_b, true);
  if (kind == "chessboard")
    s.board.kind = BoardKind::kChessboard;
  else if (kind == "charuco")
    s.board.kind = BoardKind::kCharuco;
  else
    throw std::runtime_error(where_b + ".kind: '" + kind + "' (chessboard or charuco)");
  s.board.squares_x = static_cast<int>(read_number(board, "squares_x", where_b, true));
  s.board.squares_y = static_cast<int>(read_number(board, "squares_y", where_b, true));
  s.board.square = read_number(board, "square", where_b, true);
  if (s.board.kind == BoardKind::kCharuco) {
    s.board.marker = read_number(board, "marker", where_b, true);
    s.board.dictionary = read_string(board, "dictionary", where_b, false, s.board.dictionary);
  }
  try {
    validate(s.board);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
  const cv::FileNode cams = in["cameras"];
  if (!cams.isSeq() || cams.size() == 0)
    throw std::runtime_error(path + ": cameras: missing or empty");
  int index = 0;
  std::set<std::string> names;
  for (const auto& node : cams) {
    const std::string where = path + ": cameras[" + std::to_string(index++) + "]";
    SessionCamera c;
    c.name = read_string(node, "name", where, true);
    if (!names.insert(c.name).second) throw std::runtime_error(where + ".name: duplicate '" + c.name + "'");
    const std::string k = read_string(node, "kind", where, false, "fixed");
    if (k != "fixed" && k != "wrist")
      throw std::runtime_error(where + ".kind: '" + k + "' (fixed or wrist)");
    c.wrist = k == "wrist";
    c.parent = read_string(node, "parent", where, c.wrist);
    try {
      c.distortion = distortion_model_from_string(read_string(node, "distortion", where, false, "radial2"));
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(where + ".distortion: " + e.what());
    }
    s.cameras.push_back(c);
  }
  auto camera_kind = [&](const std::string& name) -> const SessionCamera* {
    for (const auto& c : s.cameras)
      if (c.name == name) return &c;
    return nullptr;
  };
  index = 0;
  for (const auto& node : in["stereo"]) {
    const std::string where = path + ": stereo[" + std::to_string(index++) + "]";
    SessionStereo p;
    p.name = read_string(node, "name", where, true);
    p.left = read_string(node, "left", where, true);
    p.right = read_string(node, "right", where, true);
    for (const auto* side : {&p.left, &p.right}) {
      const auto* c = camera_kind(*side);
      if (!c) throw std::runtime_error(where + ": no camera '" + *side + "' in cameras");
      if (c->wrist) throw std::runtime_error(where + ": camera '" + *side + "' is a wrist camera");
    }
    s.stereo.push_back(p);
  }
  index = 0;
  for (const auto& node : in["table_boards"]) {
    const std::string where = path + ": table_boards[" + std::to_string(index++) + "]";
    SessionTableBoard t;
    t.image = read_string(node, "image", where, true);
    t.X_WB = read_pose(node, "X_WB", where);
    s.table_boards.push_back(t);
  }
  index = 0;
  for (const auto& node : in["arm_poses"]) {
    const std::string where = path + ": arm_poses[" + std::to_string(index++) + "]";
    SessionArmPose a;
    a.camera = read_string(node, "camera", where, true);
    const auto* c = camera_kind(a.camera);
    if (!c || !c->wrist)
      throw std::runtime_error(where + ".camera: '" + a.camera + "' is not a wrist camera of cameras");
    a.image = read_string(node, "image", where, true);
    a.X_BaseFlange = read_pose(node, "X_BaseFlange", where);
    s.arm_poses.push_back(a);
  }
  return s;
}

SessionResult calibrate_session(const std::string& folder, const CalibrateOptions& options) {
  const Session session = read_session(folder);
  SessionResult out;
  out.calibration.source = "calibrated from session " + folder;
  // detections of every image, per camera, by file name
  std::map<std::string, std::map<std::string, BoardView>> views;
  std::map<std::string, cv::Size> sizes;
  for (const auto& cam : session.cameras) {
    const fs::path dir = fs::path(folder) / cam.name;
    if (!fs::is_directory(dir))
      throw std::runtime_error(dir.string() + ": no image folder for camera '" + cam.name +
                               "' (put its board images there)");
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_regular_file() && is_image_file(e.path())) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    if (files.empty())
      throw std::runtime_error(dir.string() + ": no images (png, jpg, bmp, tif) for camera '" +
                               cam.name + "'");
    for (const auto& f : files) {
      const cv::Mat image = cv::imread(f.string(), cv::IMREAD_COLOR);
      if (image.empty())
        throw std::runtime_error(f.string() + ": cannot read the image (corrupt or not an image "
                                 "format OpenCV decodes): re-record or remove it");
      const cv::Size size(image.cols, image.rows);
      if (!sizes.count(cam.name)) sizes[cam.name] = size;
      if (sizes[cam.name] != size)
        throw std::runtime_error(f.string() + ": image size " + std::to_string(size.width) + "x" +
                                 std::to_string(size.height) + " differs from the camera's other "
                                 "images (one camera, one resolution)");
      views[cam.name][f.filename().string()] = BoardView{f.filename().string(),
                                                         detect_board(image, session.board)};
    }
  }
  auto view_list = [&](const std::string& camera) {
    std::vector<BoardView> list;
    for (const auto& [name, v] : views[camera]) list.push_back(v);
    return list;
  };

  // intrinsics
  for (const auto& cam : session.cameras) {
    const IntrinsicResult r = calibrate_intrinsics(cam.name, view_list(cam.name), sizes[cam.name],
                                                   cam.distortion, options.min_intrinsic_views);
    CalibratedCamera c;
    c.name = cam.name;
    c.parent = cam.wrist ? cam.parent : "";
    c.model = r.model;
    c.rms_px = r.rms_px;
    out.calibration.cameras.push_back(c);
    out.steps.push_back({"intrinsics", cam.name, r.rms_px, static_cast<int>(r.used.size()), r.rejected});
  }
  auto calibrated = [&](const std::string& name) -> CalibratedCamera& {
    for (auto& c : out.calibration.cameras)
      if (c.name == name) return c;
    throw std::logic_error("no camera " + name);
  };

  // fixed cameras' extrinsics from the boards lying on the table
  for (const auto& cam : session.cameras) {
    if (cam.wrist) continue;
    std::vector<Eigen::Isometry3d> poses;
    std::vector<BoardView> list;
    std::vector<std::string> rejected;
    for (const auto& t : session.table_boards) {
      const auto it = views[cam.name].find(t.image);
      if (it == views[cam.name].end()) continue;
      if (!it->second.detection.found) {
        rejected.push_back(t.image + ": " + it->second.detection.failure);
        continue;
      }
      poses.push_back(t.X_WB);
      list.push_back(it->second);
    }
    CalibrationStep step{"extrinsics", cam.name, 0.0, 0, rejected};
    if (list.empty()) {
      step.rejected.push_back("no table board view: X_WC left at identity");
    } else {
      const ExtrinsicResult r = calibrate_extrinsics(cam.name, calibrated(cam.name).model, poses, list);
      calibrated(cam.name).X_WC = r.X_WC;
      step.rms_px = r.rms_px;
      step.views_used = static_cast<int>(r.used.size());
    }
    out.steps.push_back(step);
  }

  // stereo pairs: images of the same name in both folders
  for (const auto& p : session.stereo) {
    std::vector<BoardView> left, right;
    for (const auto& [name, v] : views[p.left]) {
      const auto it = views[p.right].find(name);
      if (it == views[p.right].end()) continue;
      left.push_back(v);
      right.push_back(it->second);
    }
    const StereoResult r = calibrate_stereo(p.name, calibrated(p.left), calibrated(p.right), left,
                                            right, options.min_stereo_views);
    out.calibration.stereo.push_back(r.pair);
    std::vector<std::string> rejected;
    for (const auto& v : left)
      if (std::find(r.used.begin(), r.used.end(), v.image) == r.used.end())
        rejected.push_back(v.image + ": board not seen by both cameras");
    out.steps.push_back({"stereo", p.name, r.pair.rms_px, static_cast<int>(r.used.size()), rejected});
    calibrated(p.right).X_WC = calibrated(p.left).X_WC * r.pair.X_LR;
  }

  // wrist cameras: hand-eye from the flange poses
  for (const auto& cam : session.cameras) {
    if (!cam.wrist) continue;
    std::vector<Eigen::Isometry3d> poses;
    std::vector<BoardView> list;
    for (const auto& a : session.arm_poses) {
      if (a.camera != cam.name) continue;
      const auto it = views[cam.name].find(a.image);
      if (it == views[cam.name].end())
        throw std::runtime_error((fs::path(folder) / cam.name / a.image).string() +
                                 ": named in session.yaml arm_poses but missing");
      poses.push_back(a.X_BaseFlange);
      list.push_back(it->second);
    }
    const HandEyeResult r =
        calibrate_hand_eye(cam.name, calibrated(cam.name).model, poses, list,
                           options.hand_eye_method, options.refine_hand_eye, options.min_hand_eye_views);
    calibrated(cam.name).X_LC = r.X_FC;
    std::vector<std::string> rejected;
    for (const auto& v : list)
      if (std::find(r.used.begin(), r.used.end(), v.image) == r.used.end())
        rejected.push_back(v.image + ": " + (v.detection.found ? "no board pose" : v.detection.failure));
    out.steps.push_back({"hand_eye", cam.name, r.rms_px, static_cast<int>(r.used.size()), rejected});
  }
  return out;
}

}  // namespace twinpick::perception
