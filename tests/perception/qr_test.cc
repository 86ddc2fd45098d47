// QrPipeline on drawn images: cv::QRCodeEncoder labels warped into a pinhole view at known
// poses; payload, corners, module size and pose against the drawing; what must not be read.
#include "perception/qr.h"

#include <catch2/catch.hpp>
#include <cstdint>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>

namespace twinpick::perception {
namespace {

constexpr double kPi = 3.14159265358979323846;

// the printed label: symbol + 2-module quiet zone, `px` pixels per module
cv::Mat label_image(const std::string& payload, int px, int* modules) {
  cv::QRCodeEncoder::Params p;
  p.correction_level = cv::QRCodeEncoder::CORRECT_LEVEL_M;
  cv::Mat code;
  cv::QRCodeEncoder::create(p)->encode(payload, code);
  const cv::Rect box = cv::boundingRect(cv::Mat(code < 128));
  *modules = box.width;
  cv::Mat symbol = code(box).clone(), label, big;
  cv::copyMakeBorder(symbol, label, 2, 2, 2, 2, cv::BORDER_CONSTANT, cv::Scalar(255));
  cv::resize(label, big, label.size() * px, 0, 0, cv::INTER_NEAREST);
  return big;
}

struct View {
  Frame frame;
  std::array<cv::Point2d, 4> symbol_px;  // TL, TR, BR, BL
  Eigen::Isometry3d X_WL;                // symbol centre, x right, z toward the camera
};

// A label of edge `size` (quiet zone included) at X_WL, seen by a camera 0.4 m above it.
View draw(const std::string& payload, double size, const Eigen::Isometry3d& X_WL, int px_per_module = 12) {
  View v;
  v.X_WL = X_WL;
  Frame& f = v.frame;
  f.camera = "wrist";
  f.model.size = {1280, 720};
  const double fpx = 360.0 / std::tan(30.0 * kPi / 180.0);
  f.model.K = cv::Matx33d(fpx, 0, 639.5, 0, fpx, 359.5, 0, 0, 1);
  f.X_WC.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();  // looking down, x along W x
  f.X_WC.translation() = Eigen::Vector3d(0.6, 0.0, 0.4);
  f.bgr = cv::Mat(f.model.size, CV_8UC3, cv::Scalar(80, 120, 160));  // cardboard
  int n = 0;
  const cv::Mat label = label_image(payload, px_per_module, &n);
  // label image corners (outer edge) -> W -> image
  const double h = size / 2;
  const Eigen::Vector3d c_L[4] = {{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
  std::vector<cv::Point2f> src = {{-0.5f, -0.5f},
                                  {label.cols - 0.5f, -0.5f},
                                  {label.cols - 0.5f, label.rows - 0.5f},
                                  {-0.5f, label.rows - 0.5f}};
  std::vector<cv::Point2f> dst;
  for (const auto& c : c_L) {
    cv::Point2d uv;
    REQUIRE(project(f.model, f.X_WC, X_WL * c, &uv));
    dst.emplace_back(static_cast<float>(uv.x), static_cast<float>(uv.y));
  }
  const cv::Mat H = cv::getPerspectiveTransform(src, dst);
  cv::Mat warped, mask;
  cv::warpPerspective(label, warped, H, f.model.size, cv::INTER_AREA, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::warpPerspective(cv::Mat(label.size(), CV_8UC1, cv::Scalar(255)), mask, H, f.model.size,
                      cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::Mat paper;
  cv::cvtColor(warped, paper, cv::COLOR_GRAY2BGR);
  paper.copyTo(f.bgr, mask > 128);
  const double s = size * n / (n + 4.0) / 2;
  const Eigen::Vector3d q_L[4] = {{-s, s, 0}, {s, s, 0}, {s, -s, 0}, {-s, -s, 0}};
  for (int i = 0; i < 4; ++i) REQUIRE(project(f.model, f.X_WC, X_WL * q_L[i], &v.symbol_px[i]));
  return v;
}

// m, the edge of a label of 25 modules (quiet zone included) that draw()'s camera, 0.34 m
// above it at label_pose's height, sees at `px_per_module`
double label_edge(double px_per_module) {
  const double px_per_m = 360.0 / std::tan(30.0 * kPi / 180.0) / (0.4 - 0.06);
  return px_per_module / px_per_m * 25.0;
}

// draw()'s cardboard made grainy: N(0, 12) grey levels per channel, from `seed`
void add_grain(cv::Mat& img, std::uint64_t seed) {
  cv::Mat grain(img.size(), CV_8UC3);
  cv::theRNG().state = seed;
  cv::randn(grain, cv::Scalar(0, 0, 0), cv::Scalar(12, 12, 12));
  cv::Mat card1;
  cv::cvtColor(img == cv::Scalar(80, 120, 160), card1, cv::COLOR_BGR2GRAY);
  cv::add(img, grain, img, card1 == 255);
}

// a shadow, its edge jagged as a shadow map's (teeth 6 px long, 3 px either side of the line
// through `cut` square to the unit vector `lit`): what lies behind the line, away from `lit`,
// darkened to `factor`
void shade(cv::Mat& img, const cv::Point2d& cut, const cv::Point2d& lit, double factor) {
  const cv::Point2d along(-lit.y, lit.x);
  cv::Mat mask(img.size(), CV_8UC1, cv::Scalar(0));
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const cv::Point2d q = cv::Point2d(x, y) - cut;
      const double tooth = (static_cast<int>(std::floor(q.dot(along) / 6.0)) % 2 ? 3.0 : -3.0);
      if (q.dot(lit) < tooth) mask.at<uchar>(y, x) = 255;
    }
  cv::Mat dark = img * factor;
  dark.copyTo(img, mask);
}

Eigen::Isometry3d label_pose(double yaw, double tilt, double z = 0.06) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()))
                   .matrix();
  X.translation() = Eigen::Vector3d(0.62, -0.03, z);
  return X;
}

TEST_CASE("qr: payload, corners, module size and pose of a warped label", "[qr]") {
  const std::string payload = "BIN:3;ID:P0042";
  QrParams params;
  params.label_size = 0.05;
  for (const double yaw : {0.0, 0.7, 2.0, -2.6}) {
    for (const double tilt : {0.0, 0.35}) {
      const View v = draw(payload, 0.05, label_pose(yaw, tilt));
      const auto labels = read_labels(v.frame, params);
      INFO("yaw " << yaw << " tilt " << tilt);
      REQUIRE(labels.size() == 1);
      const LabelReading& l = labels[0];
      CHECK(l.payload == payload);
      CHECK(l.camera == "wrist");
      for (int i = 0; i < 4; ++i) {
        CHECK(std::hypot(l.corners_px[i].x - v.symbol_px[i].x, l.corners_px[i].y - v.symbol_px[i].y) < 2.0);
      }
      const double side = std::hypot(v.symbol_px[1].x - v.symbol_px[0].x, v.symbol_px[1].y - v.symbol_px[0].y);
      CHECK(l.module_px == Approx(side / 21.0).epsilon(0.15));
      REQUIRE(l.X_WL.has_value());
      // the symbol spans ~80 px: a corner error of 1 px moves the depth by ~4 mm and tilts the
      // normal by several degrees (IPPE from four corners)
      const Eigen::Vector3d e = l.X_WL->translation() - v.X_WL.translation();
      CHECK(e.head<2>().norm() < 1.5e-3);
      CHECK(e.norm() < 6e-3);
      const double angle = Eigen::AngleAxisd(l.X_WL->linear().transpose() * v.X_WL.linear()).angle();
      CHECK(angle < 10.0 * kPi / 180.0);
    }
  }
}

TEST_CASE("qr: a small label seen from afar has two poses, the true one among them", "[qr]") {
  // 5 px per module: four corners a pixel off fit the label tilted either way about the line
  // of sight (IPPE's two solutions), so the reading carries both
  const std::string payload = "BIN:3;ID:P0042";
  QrParams params;
  params.label_size = 0.05;
  const Eigen::Isometry3d X_WL = label_pose(0.4, 0.2);
  const View v = draw(payload, 0.05, X_WL, 5);
  const auto labels = read_labels(v.frame, params);
  REQUIRE(labels.size() == 1);
  const LabelReading& l = labels[0];
  REQUIRE(l.X_WL.has_value());
  REQUIRE(l.X_WL_mirror.has_value());
  CHECK((l.X_WL_mirror->translation() - l.X_WL->translation()).norm() < 0.01);
  const auto off = [&](const Eigen::Isometry3d& X) {
    return std::acos(std::clamp(X.linear().col(2).dot(X_WL.linear().col(2)), -1.0, 1.0));
  };
  CHECK(std::min(off(*l.X_WL), off(*l.X_WL_mirror)) < 8.0 * kPi / 180.0);
  // the two differ: they are the two sides of the ambiguity, not one pose twice
  CHECK(std::acos(std::clamp(l.X_WL->linear().col(2).dot(l.X_WL_mirror->linear().col(2)), -1.0, 1.0)) >
        2.0 * kPi / 180.0);
}

TEST_CASE("qr: labels from 4 to 16 px per module are read", "[qr]") {
  QrParams params;
  // the camera sees 1.35 px per mm at the label: label size sets the module size
  for (const double module_px : {4.0, 5.0, 6.0, 8.0, 12.0, 16.0}) {
    const double size = label_edge(module_px);
    params.label_size = size;
    const View v = draw("BIN:1;ID:P0007", size, label_pose(0.4, 0.1), 4);
    const auto labels = read_labels(v.frame, params);
    INFO(module_px << " px per module");
    REQUIRE(labels.size() == 1);
    CHECK(labels[0].payload == "BIN:1;ID:P0007");
    CHECK(labels[0].module_px == Approx(module_px).epsilon(0.2));
  }
}

TEST_CASE("qr: a label that nearly fills a small, textured face is read", "[qr]") {
  // a 2 cm label on a 3 cm face (the SO-101 cell's): the cardboard's grain lights the edge map
  // all over the face and the box's side, one blob that is no label; its paper still stands out
  const double size = label_edge(4.0);
  QrParams params;
  params.label_size = size;
  const View v = draw("BIN:2;ID:P0011", size, label_pose(0.4, 0.0), 4);
  cv::Mat img(v.frame.bgr.size(), CV_8UC3, cv::Scalar(150, 150, 150));  // the table
  cv::Point2d c(0, 0);
  for (const auto& p : v.symbol_px) c += p / 4.0;
  std::vector<cv::Point> face;
  for (const auto& p : v.symbol_px) {
    const cv::Point2d q = c + 1.45 * (p - c);
    face.emplace_back(cvRound(q.x), cvRound(q.y));
  }
  cv::Mat grain(img.size(), CV_8UC3);
  cv::theRNG().state = 12345;
  cv::randn(grain, cv::Scalar(70, 110, 150), cv::Scalar(30, 30, 30));
  cv::Mat face_mask(img.size(), CV_8UC1, cv::Scalar(0));
  cv::fillConvexPoly(face_mask, face, cv::Scalar(255));
  grain.copyTo(img, face_mask);
  // and the box's side and shadow beside it, as grainy: one long blob with the face in the
  // edge map, too elongated to be a label
  const cv::Rect side(cvRound(c.x) + 40, cvRound(c.y) - 30, 260, 60);
  grain(side).copyTo(img(side));
  img(side) -= cv::Scalar(40, 50, 60);
  // the label's paper and modules (grey pixels of the drawn view) on top
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const cv::Vec3b b = v.frame.bgr.at<cv::Vec3b>(y, x);
      if (b[0] == b[1] && b[1] == b[2] && b != cv::Vec3b(80, 120, 160)) img.at<cv::Vec3b>(y, x) = b;
    }
  Frame f = v.frame;
  f.bgr = img;
  const auto labels = read_labels(f, params);
  REQUIRE(labels.size() == 1);
  CHECK(labels[0].payload == "BIN:2;ID:P0011");
}

TEST_CASE("qr: a label in the arm's shadow, its edge across the paper, is read", "[qr]") {
  // the wrist camera's view of a 5 cm label, 5 px per module, on grainy cardboard; the arm's
  // shadow darkens the label and the face around it, its jagged edge (a shadow map's) cutting
  // off one corner of the paper: the contrast blobs merge label, shadow edge and grain
  const double size = label_edge(5.0);
  QrParams params;
  params.label_size = size;
  const View v = draw("BIN:2;ID:P0010", size, label_pose(0.3, 0.15), 4);
  cv::Mat img = v.frame.bgr.clone();
  add_grain(img, 777);
  // the shadow: everything but a corner beyond a sawtooth line across the paper's corner next
  // to the symbol's top-right corner
  cv::Point2d c(0, 0);
  for (const auto& p : v.symbol_px) c += p / 4.0;
  const cv::Point2d diag = v.symbol_px[1] - c;
  shade(img, v.symbol_px[1] + 0.12 * diag, diag / std::hypot(diag.x, diag.y), 0.45);
  Frame f = v.frame;
  f.bgr = img;
  const auto labels = read_labels(f, params);
  REQUIRE(labels.size() == 1);
  CHECK(labels[0].payload == "BIN:2;ID:P0010");
  // the contrast blobs alone find no candidate for it
  params.finder_patterns = false;
  CHECK(read_labels(f, params).empty());
}

TEST_CASE("qr: a label mostly in a shadow, lit along one side, is read by a look round its lit paper", "[qr]") {
  // the wrist camera's view of a label, 5 px per module, on grainy cardboard, a neighbour's
  // shadow over all of it but a strip along its right side (the default cell, seed 37): the
  // lit strip is the only paper white enough for a candidate, and not square; the paper in
  // shade is as grey as the cardboard in light. The label paper seen but not read gets one
  // more look, at a window twice its longest side
  const double size = label_edge(5.0);
  QrParams params;
  params.label_size = size;
  // (the symbol's finder patterns, two of them in the shade, would locate it here; in the
  // cell's clutter they pair with other squares)
  params.finder_patterns = false;
  const View v = draw("BIN:2;ID:P0012", size, label_pose(0.4, 0.1), 5);
  cv::Mat img = v.frame.bgr.clone();
  add_grain(img, 4242);
  // the shadow: left of a sawtooth line parallel to the symbol's left side, `lit` of the
  // symbol's width from its right side
  const double lit = GENERATE(0.2, 0.3);
  const cv::Point2d tl = v.symbol_px[0], tr = v.symbol_px[1];
  shade(img, tr + lit * (tl - tr), (tr - tl) / std::hypot(tr.x - tl.x, tr.y - tl.y), 0.5);
  Frame f = v.frame;
  f.bgr = img;
  INFO("lit " << lit);
  const auto labels = read_labels(f, params);
  REQUIRE(labels.size() == 1);
  CHECK(labels[0].payload == "BIN:2;ID:P0012");
  // on its own symbol, each corner within 3/4 of a module (the shadow's teeth cut into the
  // paper that the corners are placed from)
  for (int i = 0; i < 4; ++i) CHECK(cv::norm(cv::Point2d(labels[0].corners_px[i]) - v.symbol_px[i]) < 3.75);
  // without the look it is lit paper not read
  params.unread_looks = 0;
  const auto without = read_labels(f, params);
  CHECK(without.empty());
  cv::Mat grey;
  cv::cvtColor(img, grey, cv::COLOR_BGR2GRAY);
  CHECK(find_unread_labels(grey, without).size() == 1);
  CHECK(find_unread_labels(grey, labels).empty());
}

TEST_CASE("qr: crisp labels that a slant and a turn skew are read face-on", "[qr]") {
  // a 5 cm label at ~5 px per module, its paper dim grey under specks of grain, turned and
  // tilted as a parcel's top lies: the decoder's own detector misses such symbols, crisp as
  // they are (6 of the 12 views below without the rectified try), and reads them squared up
  const double size = label_edge(5.2);
  QrParams params;
  params.label_size = size;
  int read = 0, read_unrectified = 0, views = 0;
  for (const double yaw : {2.6, 2.8, 3.0, -2.9}) {
    for (const double tilt : {0.25, 0.35, 0.45}) {
      const View v = draw("BIN:1;ID:P0015", size, label_pose(yaw, tilt), 4);
      cv::Mat img = v.frame.bgr.clone();
      // the paper 165 grey and the ink 17, as a label lies in the light's half shade, with
      // dark specks on the paper
      cv::Mat grey;
      cv::cvtColor(img, grey, cv::COLOR_BGR2GRAY);
      cv::Mat paper = grey == 255, ink = grey == 0;
      img.setTo(cv::Scalar(165, 165, 165), paper);
      img.setTo(cv::Scalar(17, 17, 17), ink);
      cv::RNG rng(static_cast<std::uint64_t>(views) + 99);
      for (int k = 0; k < 400; ++k) {
        const cv::Point q(rng.uniform(0, img.cols), rng.uniform(0, img.rows));
        if (paper.at<uchar>(q)) img.at<cv::Vec3b>(q) = cv::Vec3b(60, 60, 60);
      }
      Frame f = v.frame;
      f.bgr = img;
      ++views;
      QrParams off = params;
      off.rectify = false;
      const auto labels = read_labels(f, params);
      const auto unrectified = read_labels(f, off);
      INFO("yaw " << yaw << " tilt " << tilt << ": " << labels.size() << " / " << unrectified.size());
      for (const auto& l : labels) CHECK(l.payload == "BIN:1;ID:P0015");
      read += labels.size() == 1;
      read_unrectified += unrectified.size() == 1;
    }
  }
  CHECK(read == views);
  CHECK(read_unrectified <= views / 2);
}

TEST_CASE("qr: a label turned in its plane and seen steeply, a rhombus twice as long as wide, is read", "[qr]") {
  // the default cell, seed 1, pick 8: a label whose outline's bounding rectangle was 97 x 193
  // px (its four sides 114-122 px) was no candidate, for a rectangle that long is no label
  // seen up to 55 deg off. Here: turned 45 deg on its face, the face tilted 60 deg
  const double size = label_edge(9.0);
  QrParams params;
  params.label_size = size;
  int read = 0, views = 0;
  for (const double yaw : {0.3, 1.2, -0.8}) {
    Eigen::Isometry3d X = label_pose(yaw, 0.0);
    X.linear() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(1.05, Eigen::Vector3d::UnitX()) *
                  Eigen::AngleAxisd(kPi / 4, Eigen::Vector3d::UnitZ()))
                     .matrix();
    const View v = draw("BIN:1;ID:P0004", size, X, 6);
    // (the symbol's outline: a rhombus whose bounding rectangle is more than 1.8 times as long
    // as it is wide)
    std::vector<cv::Point2f> outline;
    for (const auto& q : v.symbol_px) outline.emplace_back(cv::Point2f(q));
    const cv::RotatedRect box = cv::minAreaRect(outline);
    INFO("yaw " << yaw << ": bounding rectangle " << box.size.width << " x " << box.size.height);
    CHECK(std::max(box.size.width, box.size.height) > 1.8 * std::min(box.size.width, box.size.height));
    const auto labels = read_labels(v.frame, params);
    for (const auto& l : labels) CHECK(l.payload == "BIN:1;ID:P0004");
    read += labels.size() == 1;
    ++views;
  }
  CHECK(read == views);
}

TEST_CASE("qr: symbol corners a module off are refined onto the symbol", "[qr]") {
  // a 21-module symbol of ~6 px per module; corners found from a label's paper that a shadow
  // cuts into are off by about a module (the default cell's label view, seed 1, pick 13)
  const View v = draw("BIN:1;ID:P0003", 0.08, label_pose(0.3, 0.1));
  cv::Mat gray;
  cv::cvtColor(v.frame.bgr, gray, cv::COLOR_BGR2GRAY);
  std::array<cv::Point2f, 4> truth;
  for (int i = 0; i < 4; ++i) truth[i] = cv::Point2f(static_cast<float>(v.symbol_px[i].x), static_cast<float>(v.symbol_px[i].y));
  const double module = std::hypot(truth[1].x - truth[0].x, truth[1].y - truth[0].y) / 21.0;
  auto worst_error = [&](const std::array<cv::Point2f, 4>& c) {
    double e = 0.0;
    for (int i = 0; i < 4; ++i) e = std::max(e, static_cast<double>(std::hypot(c[i].x - truth[i].x, c[i].y - truth[i].y)));
    return e / module;
  };
  // the drawn corners stay where they are
  std::array<cv::Point2f, 4> c = truth;
  CHECK(refine_symbol_corners(gray, c, 21) > 0.95);
  CHECK(worst_error(c) < 0.2);
  // corners a module off (the quad shifted, turned and grown: no finder pins BR, so the
  // perturbation keeps the quad's perspective) come back onto the symbol, to within the
  // plateau where every probe agrees (module centres: about half a module either way)
  cv::Point2f centre(0.f, 0.f);
  for (const auto& p : truth) centre += 0.25f * p;
  const double turn = 1.0 * kPi / 180.0, grow = 1.02;
  const cv::Point2f shift(static_cast<float>(0.6 * module), static_cast<float>(-0.5 * module));
  for (int i = 0; i < 4; ++i) {
    const cv::Point2f d = truth[i] - centre;
    c[i] = centre + shift + static_cast<float>(grow) * cv::Point2f(static_cast<float>(std::cos(turn) * d.x - std::sin(turn) * d.y),
                                                                 static_cast<float>(std::sin(turn) * d.x + std::cos(turn) * d.y));
  }
  INFO("start " << worst_error(c) << " modules off");
  const double score = refine_symbol_corners(gray, c, 21);
  INFO("refined: score " << score << ", " << worst_error(c) << " modules off");
  CHECK(score > 0.95);
  CHECK(worst_error(c) < 0.6);
  // nothing to find on a blank image, or in no image
  std::array<cv::Point2f, 4> blank_c = truth;
  CHECK(refine_symbol_corners(cv::Mat(gray.size(), CV_8UC1, cv::Scalar(128)), blank_c, 21) == 0.0);
  CHECK(refine_symbol_corners(cv::Mat(), blank_c, 21) == 0.0);
}

TEST_CASE("qr: a label that a neighbour covers at a corner, or in shade beside lit cardboard, is located by its finders", "[qr]") {
  // the default cell's label views (seed 2, picks 3 and 7): a decode the symbol's structure
  // could not confirm where the corner locator and the label's paper put it
  const double size = label_edge(5.0);
  QrParams params;
  params.label_size = size;
  QrParams off = params;
  off.finder_locate = false;
  // the worst corner's distance from the drawn symbol's, px
  const auto corner_error = [](const LabelReading& l, const View& v) {
    double e = 0.0;
    for (int i = 0; i < 4; ++i)
      e = std::max(e, std::hypot(l.corners_px[i].x - v.symbol_px[i].x, l.corners_px[i].y - v.symbol_px[i].y));
    return e;
  };
  int read = 0, read_off = 0;
  // the view with its image replaced: read once with finder_locate, once without
  const auto read_view = [&](const View& v, const cv::Mat& img, const std::string& payload) {
    Frame f = v.frame;
    f.bgr = img;
    const auto labels = read_labels(f, params);
    REQUIRE(labels.size() == 1);
    CHECK(labels[0].payload == payload);
    CHECK(corner_error(labels[0], v) < 3.0);
    ++read;
    read_off += static_cast<int>(read_labels(f, off).size());
  };
  SECTION("a neighbour's corner over the paper and the symbol's corner finder") {
    for (const double yaw : {0.3, 1.9, -2.2}) {
      const View v = draw("BIN:2;ID:P0009", size, label_pose(yaw, 0.1), 4);
      cv::Mat img = v.frame.bgr.clone();
      // a box nearer the camera, its edge across the paper's corner at the symbol's TL: it
      // hides the corner triangle 4.4 modules along each side, the finder's outer ring there
      const cv::Point2d tl = v.symbol_px[0], tr = v.symbol_px[1], bl = v.symbol_px[3];
      const cv::Point2d u = (tr - tl) / 21.0, w = (bl - tl) / 21.0;  // a module along each side
      const cv::Point2d tip = tl + 2.2 * (u + w), along = 30.0 * (u - w), away = -30.0 * (u + w);
      const std::vector<cv::Point> box = {cv::Point(tip + along), cv::Point(tip + along + away),
                                          cv::Point(tip - along + away), cv::Point(tip - along)};
      cv::fillConvexPoly(img, box, cv::Scalar(30, 55, 85), cv::LINE_AA);
      INFO("yaw " << yaw);
      read_view(v, img, "BIN:2;ID:P0009");
    }
    CHECK(read_off < read);
  }
  SECTION("the label in shade, lit cardboard along one side") {
    for (const double yaw : {0.4, 1.2, -0.6}) {
      const View v = draw("BIN:1;ID:P0013", size, label_pose(yaw, 0.1), 4);
      cv::Mat img = v.frame.bgr.clone();
      cv::Mat grey;
      cv::cvtColor(img, grey, cv::COLOR_BGR2GRAY);
      // paper 105, ink 20, the face around at 66; past a line along the paper's right edge
      // the cardboard is lit, brighter than the shaded paper (and a sliver of the paper with it)
      img.setTo(cv::Scalar(35, 60, 90));
      img.setTo(cv::Scalar(105, 105, 105), grey == 255);
      img.setTo(cv::Scalar(20, 20, 20), grey == 0);
      const cv::Point2d a = v.symbol_px[1] + 0.35 * (v.symbol_px[1] - v.symbol_px[0]) / 21.0 * 2.0;
      const cv::Point2d b = v.symbol_px[2] + 0.35 * (v.symbol_px[2] - v.symbol_px[3]) / 21.0 * 2.0;
      const cv::Point2d out = (v.symbol_px[1] - v.symbol_px[0]) * (12.0 / 21.0);
      std::vector<cv::Point> lit = {cv::Point(a - (b - a)), cv::Point(b + (b - a)), cv::Point(b + (b - a) + out),
                                    cv::Point(a - (b - a) + out)};
      cv::Mat lit_mask(img.size(), CV_8UC1, cv::Scalar(0));
      cv::fillConvexPoly(lit_mask, lit, cv::Scalar(255));
      cv::Mat bright = img * 2.4;
      bright.copyTo(img, lit_mask);
      INFO("yaw " << yaw);
      read_view(v, img, "BIN:1;ID:P0013");
    }
    CHECK(read_off < read);
  }
}

TEST_CASE("qr: a label a neighbour covers too far to read is reported as unread paper, a read one is not", "[qr]") {
  // a label of 5 px per module at 0.34 m, and a box nearer the camera across it: from 40 % of
  // the symbol (its right side and two finders) to 85 % covered. No decode; the paper left is
  // one unread blob at the label's uncovered part
  const double size = label_edge(5.0);
  QrParams params;
  params.label_size = size;
  const View v = draw("BIN:3;ID:P0004", size, label_pose(0.5, 0.1), 5);
  {
    // uncovered: read, and no unread paper beside it
    const auto labels = read_labels(v.frame, params);
    REQUIRE(labels.size() == 1);
    cv::Mat grey;
    cv::cvtColor(v.frame.bgr, grey, cv::COLOR_BGR2GRAY);
    CHECK(find_unread_labels(grey, labels).empty());
    const QrPipeline qr(params);
    PerceptionInput in;
    RigCalibration cal;
    in.calibration = &cal;
    in.frames.push_back(v.frame);
    const PerceptionResult r = qr.run(in);
    CHECK(r.labels.size() == 1);
    CHECK(r.unread_labels.empty());
  }
  const double covered = GENERATE(0.4, 0.6, 0.85);
  cv::Mat img = v.frame.bgr.clone();
  // the box's edge across the symbol, parallel to its left side, `covered` of it from the right
  const cv::Point2d tl = v.symbol_px[0], tr = v.symbol_px[1], br = v.symbol_px[2], bl = v.symbol_px[3];
  const cv::Point2d edge_t = tr + covered * (tl - tr), edge_b = br + covered * (bl - br);
  const cv::Point2d right = 0.5 * (tr - tl), down = 0.5 * (bl - tl);
  const std::vector<cv::Point> box = {cv::Point(edge_t - down), cv::Point(edge_t - down + 3.0 * right),
                                      cv::Point(edge_b + down + 3.0 * right), cv::Point(edge_b + down)};
  cv::fillConvexPoly(img, box, cv::Scalar(40, 70, 100), cv::LINE_AA);
  Frame f = v.frame;
  f.bgr = img;
  INFO("covered " << covered);
  const auto labels = read_labels(f, params);
  CHECK(labels.empty());
  cv::Mat grey;
  cv::cvtColor(img, grey, cv::COLOR_BGR2GRAY);
  const auto unread = find_unread_labels(grey, labels);
  REQUIRE(unread.size() == 1);
  // on the uncovered part of the label: left of the box's edge, inside the label
  const cv::Point2d mid_edge = 0.5 * (edge_t + edge_b);
  const cv::Point2d c(unread[0].center_px.x, unread[0].center_px.y);
  CHECK((c - mid_edge).dot(tr - tl) < 0.0);
  std::vector<cv::Point2f> paper;
  for (const auto& q : v.symbol_px) paper.emplace_back(cv::Point2f(q));
  CHECK(cv::pointPolygonTest(paper, unread[0].center_px, false) >= 0);
  // about the paper left in view (the quiet zone included), and no more than the label
  const double symbol_area = cv::contourArea(paper);
  CHECK(unread[0].area_px > 0.5 * (1.0 - covered) * symbol_area);
  CHECK(unread[0].area_px < 1.6 * symbol_area);
}

TEST_CASE("qr: bright paper without ink, and a dark image, show no unread label", "[qr]") {
  cv::Mat grey(720, 1280, CV_8UC1, cv::Scalar(110));
  // a white sheet with no ink on it (a label-less paper, a highlight), and faint grey speckle
  cv::rectangle(grey, cv::Rect(300, 200, 120, 120), cv::Scalar(240), cv::FILLED);
  cv::rectangle(grey, cv::Rect(700, 200, 120, 120), cv::Scalar(180), cv::FILLED);
  CHECK(find_unread_labels(grey, {}).empty());
  // a small blob with ink is still below the area asked for
  cv::Mat small(720, 1280, CV_8UC1, cv::Scalar(110));
  cv::rectangle(small, cv::Rect(300, 200, 15, 15), cv::Scalar(240), cv::FILLED);
  cv::rectangle(small, cv::Rect(305, 205, 4, 4), cv::Scalar(20), cv::FILLED);
  CHECK(find_unread_labels(small, {}).empty());
  CHECK(find_unread_labels(cv::Mat(), {}).empty());
  CHECK(find_unread_labels(cv::Mat(10, 10, CV_32FC1, cv::Scalar(1.0f)), {}).empty());
}

TEST_CASE("qr: a fixed camera's frame shows label paper dimmer than the reader's, and never cardboard", "[qr]") {
  // a label facing away from the light: its paper at grey 184, under the reader's 190
  View v = draw("BIN:2;ID:P0002", label_edge(3.0), label_pose(0.3, 0.0));
  Frame dim = v.frame;
  dim.camera = "stereo_left";
  // (a new image: the frame's copy shares its pixels)
  const cv::Mat dimmed = v.frame.bgr * 0.72;
  dim.bgr = dimmed;
  cv::Mat grey;
  cv::cvtColor(dim.bgr, grey, cv::COLOR_BGR2GRAY);
  CHECK(find_unread_labels(grey, {}).empty());
  const auto seen = find_unread_labels(dim);
  REQUIRE(seen.size() == 1);
  CHECK(seen[0].camera == "stereo_left");
  std::vector<cv::Point2f> paper;
  for (const auto& q : v.symbol_px) paper.emplace_back(cv::Point2f(q));
  CHECK(cv::pointPolygonTest(paper, seen[0].center_px, false) >= 0);
  CHECK(seen[0].area_px > cv::contourArea(paper));
  CHECK(seen[0].area_px < 1.6 * cv::contourArea(paper));
  // the same label printed on light cardboard (grey 206, but brown): paper to the reader's
  // grey threshold, not to the frame's
  Frame card = v.frame;
  card.bgr = v.frame.bgr.clone();
  const cv::Mat white = v.frame.bgr == cv::Scalar(255, 255, 255);
  cv::Mat white1;
  cv::cvtColor(white, white1, cv::COLOR_BGR2GRAY);
  card.bgr.setTo(cv::Scalar(150, 200, 240), white1 == 255);
  cv::cvtColor(card.bgr, grey, cv::COLOR_BGR2GRAY);
  CHECK(find_unread_labels(grey, {}).size() == 1);
  CHECK(find_unread_labels(card).empty());
  // patches of a bluish grey table as bright as that paper (grey 144 and 178, saturation 20)
  // between the cardboard, each with a dark shadow in it, show none; nor does an empty frame
  Frame table = v.frame;
  table.bgr = cv::Mat(table.model.size, CV_8UC3, cv::Scalar(80, 120, 160));
  for (const auto& [x, grey] : {std::make_pair(300, cv::Scalar(150, 145, 138)), std::make_pair(900, cv::Scalar(184, 178, 170))}) {
    cv::rectangle(table.bgr, cv::Rect(x, 200, 60, 60), grey, cv::FILLED);
    cv::rectangle(table.bgr, cv::Rect(x + 10, 210, 20, 20), cv::Scalar(40, 40, 40), cv::FILLED);
  }
  // (a grey frame, which has no colour to tell them by, shows both as paper)
  Frame grey_table = table;
  cv::cvtColor(table.bgr, grey_table.bgr, cv::COLOR_BGR2GRAY);
  CHECK(find_unread_labels(grey_table).size() == 2);
  CHECK(find_unread_labels(table).empty());
  table.bgr = cv::Mat();
  CHECK(find_unread_labels(table).empty());
}

TEST_CASE("qr: labels side by side are each reported once, at their own symbol", "[qr]") {
  // two parcels' labels a few cm apart in the wrist camera's view: a candidate region holding
  // both can decode one and place the other (the default cell, seed 9, pick 7: the
  // neighbour's payload placed on the target's symbol, and the parcel sorted to its bin)
  const double size = label_edge(5.0);
  QrParams params;
  params.label_size = size;
  int views = 0;
  for (const double gap : {0.3, 0.5, 0.8}) {
    for (const double yaw : {0.0, 0.5, 2.2}) {
      const Eigen::Isometry3d X_a = label_pose(yaw, 0.05);
      Eigen::Isometry3d X_b = X_a;
      X_b.translation() += X_a.linear().col(0) * size * (1.0 + gap) + X_a.linear().col(1) * size * 0.3;
      const View a = draw("BIN:2;ID:P0006", size, X_a, 4), b = draw("BIN:1;ID:P0007", size, X_b, 4);
      Frame f = a.frame;
      cv::Mat mask;
      cv::inRange(b.frame.bgr, cv::Scalar(80, 120, 160), cv::Scalar(80, 120, 160), mask);
      b.frame.bgr.copyTo(f.bgr, mask == 0);
      const auto labels = read_labels(f, params);
      INFO("gap " << gap << " label widths, yaw " << yaw);
      for (const auto& l : labels) {
        const View& own = l.payload == "BIN:2;ID:P0006" ? a : b;
        cv::Point2d c(0, 0);
        for (const auto& q : own.symbol_px) c += q / 4.0;
        INFO(l.payload << " at " << l.center_px << ", its symbol at " << c);
        CHECK(std::hypot(l.center_px.x - c.x, l.center_px.y - c.y) < 3.0);
      }
      CHECK(std::count_if(labels.begin(), labels.end(), [](const LabelReading& l) { return l.payload == "BIN:2;ID:P0006"; }) <= 1);
      CHECK(std::count_if(labels.begin(), labels.end(), [](const LabelReading& l) { return l.payload == "BIN:1;ID:P0007"; }) <= 1);
      views += labels.size() == 2;
    }
  }
  CHECK(views >= 7);
}

TEST_CASE("qr: payloads outside the regex and damaged symbols are not reported", "[qr]") {
  QrParams params;
  params.payload_regex = "BIN:[0-9]+;ID:P[0-9]{4}";
  const View ok = draw("BIN:2;ID:P0001", 0.05, label_pose(0.3, 0.0));
  CHECK(read_labels(ok.frame, params).size() == 1);
  const View other = draw("hello world", 0.05, label_pose(0.3, 0.0));
  CHECK(read_labels(other.frame, params).empty());
  // two finder patterns scratched out
  View damaged = draw("BIN:2;ID:P0001", 0.05, label_pose(0.0, 0.0));
  const auto& s = damaged.symbol_px;
  const double m = (s[1].x - s[0].x) / 21.0;
  cv::rectangle(damaged.frame.bgr, cv::Rect2d(s[1].x - 7 * m, s[1].y, 7 * m, 7 * m), cv::Scalar(240, 240, 240), cv::FILLED);
  cv::rectangle(damaged.frame.bgr, cv::Rect2d(s[3].x, s[3].y - 7 * m, 7 * m, 7 * m), cv::Scalar(240, 240, 240), cv::FILLED);
  CHECK(read_labels(damaged.frame, params).empty());
}

TEST_CASE("qr: empty, dark and noisy images give flags, never throw", "[qr]") {
  RigCalibration cal;
  QrPipeline pipeline(QrParams{});
  View v = draw("BIN:2;ID:P0001", 0.05, label_pose(0.3, 0.0));
  PerceptionInput in;
  in.calibration = &cal;
  // empty cardboard
  v.frame.bgr.setTo(cv::Scalar(80, 120, 160));
  in.frames = {v.frame};
  PerceptionResult r = pipeline.run(in);
  CHECK(r.labels.empty());
  CHECK(r.flags == std::vector<std::string>{"no_labels"});
  // black
  in.frames[0].bgr.setTo(cv::Scalar(0, 0, 0));
  CHECK(pipeline.run(in).flags == std::vector<std::string>{"no_labels"});
  // pure noise
  cv::theRNG().state = 99;
  cv::randu(in.frames[0].bgr, cv::Scalar(0, 0, 0), cv::Scalar(255, 255, 255));
  CHECK(pipeline.run(in).labels.empty());
  // missing camera, missing calibration
  in.frames.clear();
  CHECK(pipeline.run(in).flags == std::vector<std::string>{"no_frame: wrist", "no_labels"});
  in.calibration = nullptr;
  CHECK_THROWS_AS(pipeline.run(in), std::invalid_argument);
  QrParams bad;
  bad.payload_regex = "([";
  CHECK_THROWS_AS(QrPipeline(bad), std::invalid_argument);
}

TEST_CASE("qr: destination bin from a payload", "[qr]") {
  CHECK(destination_bin("BIN:3;ID:P0001") == 3);
  CHECK(destination_bin("ID:P0001;BIN:12") == 12);
  CHECK(destination_bin("BIN:0") == 0);
  CHECK_FALSE(destination_bin("BIN:;ID:P1").has_value());
  CHECK_FALSE(destination_bin("BIN:-1").has_value());
  CHECK_FALSE(destination_bin("BIN:3x").has_value());
  CHECK_FALSE(destination_bin("XBIN:3").has_value());
  CHECK_FALSE(destination_bin("").has_value());
  const std::vector<int> bins = {1, 2, 3};
  CHECK(choose_bin(std::string("BIN:2;ID:P0001"), bins, 4) == 2);
  CHECK(choose_bin(std::string("BIN:9;ID:P0001"), bins, 4) == 4);
  CHECK(choose_bin(std::nullopt, bins, 4) == 4);
}

}  // namespace
}  // namespace twinpick::perception
