#include "perception/motion_stereo.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <numeric>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "perception/grasp.h"
#include "perception/stereo.h"

namespace twinpick::perception {
namespace {

// weakest object/background contrast that counts as an object (colour distance, 8-bit levels)
constexpr double kMinContrast = 12.0;
// a pair is used when its baseline lies within ~45 degrees of the image's x axis
constexpr double kMinSideways = 0.7;
// directions sampled around the outline for sub-pixel edges
constexpr int kEdgeDirections = 180;

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

double median_of(std::vector<double> v) {
  if (v.empty()) return 0.0;
  auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// The object as segmented in one image: the largest blob that differs from the background
// (the colour of the image border) and does not touch the border.
struct Blob {
  std::vector<cv::Point> contour;  // px, integer outline
  cv::Mat mask;                    // CV_8U, 255 inside
  cv::Point2d centre;              // px, centroid of the blob
  double enclosing_radius = 0.0;   // px
  double inner_radius = 0.0;       // px, distance from the centroid to the nearest outline point
  cv::Mat smoothed;                // CV_32FC3, the image around the blob, lightly smoothed
  cv::Point smoothed_origin;       // px, image position of smoothed(0, 0)
  cv::Vec3f colour;                // median colour inside the blob
  double colour_level = 0.0;       // distance to `colour` halfway between inside and outside
};

std::optional<Blob> find_object(const cv::Mat& bgr, double min_area_px) {
  if (bgr.empty() || bgr.type() != CV_8UC3 || bgr.cols < 16 || bgr.rows < 16) return std::nullopt;
  // background colour: the median of a 4 px border strip, per channel
  std::vector<std::vector<unsigned char>> border(3);
  const int w = bgr.cols, h = bgr.rows, strip = 4;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (x >= strip && x < w - strip && y >= strip && y < h - strip) {
        x = w - strip - 1;
        continue;
      }
      const cv::Vec3b& c = bgr.at<cv::Vec3b>(y, x);
      for (int k = 0; k < 3; ++k) border[k].push_back(c[k]);
    }
  }
  cv::Vec3f bg;
  for (int k = 0; k < 3; ++k) {
    auto mid = border[k].begin() + static_cast<std::ptrdiff_t>(border[k].size() / 2);
    std::nth_element(border[k].begin(), mid, border[k].end());
    bg[k] = *mid;
  }
  cv::Mat f;
  bgr.convertTo(f, CV_32FC3);
  f -= cv::Scalar(bg[0], bg[1], bg[2]);
  cv::Mat sq;
  cv::multiply(f, f, sq);
  std::vector<cv::Mat> ch;
  cv::split(sq, ch);
  Blob blob;
  cv::Mat distance;  // CV_32F, colour distance to the background (8-bit levels)
  cv::sqrt(ch[0] + ch[1] + ch[2], distance);
  cv::GaussianBlur(distance, distance, cv::Size(3, 3), 0.0);

  // binarise (Otsu on the distance image), open away single-pixel noise
  cv::Mat d8, bin;
  distance.convertTo(d8, CV_8U);  // saturates above 255
  const double t = cv::threshold(d8, bin, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  if (t < kMinContrast) return std::nullopt;
  cv::morphologyEx(bin, bin, cv::MORPH_OPEN,
                   cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(5, 5)));
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(bin, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  double best_area = min_area_px;
  int best = -1;
  for (int i = 0; i < static_cast<int>(contours.size()); ++i) {
    const cv::Rect r = cv::boundingRect(contours[i]);
    if (r.x <= 1 || r.y <= 1 || r.x + r.width >= w - 1 || r.y + r.height >= h - 1) continue;
    const double area = cv::contourArea(contours[i]);
    if (area > best_area) {
      best_area = area;
      best = i;
    }
  }
  if (best < 0) return std::nullopt;
  blob.contour = contours[best];
  blob.mask = cv::Mat::zeros(bgr.size(), CV_8U);
  cv::drawContours(blob.mask, contours, best, cv::Scalar(255), cv::FILLED);
  const cv::Moments m = cv::moments(blob.mask, true);
  blob.centre = {m.m10 / m.m00, m.m01 / m.m00};
  cv::Point2f c;
  float r = 0.0f;
  cv::minEnclosingCircle(blob.contour, c, r);
  blob.enclosing_radius = r;
  blob.inner_radius =
      std::max(0.0, cv::pointPolygonTest(blob.contour, cv::Point2f(blob.centre), true));

  // the neighbourhood the edge search reads (rays run to 1.2 enclosing radii + 10 px)
  const int margin = static_cast<int>(std::ceil(0.2 * r)) + 24;
  const cv::Rect near = (cv::boundingRect(blob.contour) + cv::Size(2 * margin, 2 * margin) -
                         cv::Point(margin, margin)) &
                        cv::Rect(0, 0, w, h);
  blob.smoothed_origin = near.tl();
  // an inner core and a ring around the blob
  const cv::Mat mask = blob.mask(near);
  cv::Mat inner, ring, outer;
  cv::erode(mask, inner, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(9, 9)));
  cv::dilate(mask, outer, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(25, 25)));
  cv::dilate(mask, ring, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(13, 13)));
  outer.setTo(0, ring);
  // the object's own colour, and how far from it the inside and the surroundings lie
  bgr(near).convertTo(blob.smoothed, CV_32FC3);
  cv::GaussianBlur(blob.smoothed, blob.smoothed, cv::Size(3, 3), 0.0);
  std::vector<std::vector<double>> in_c(3);
  for (int y = 0; y < near.height; ++y)
    for (int x = 0; x < near.width; ++x)
      if (inner.at<unsigned char>(y, x)) {
        const cv::Vec3f& px = blob.smoothed.at<cv::Vec3f>(y, x);
        for (int k = 0; k < 3; ++k) in_c[k].push_back(px[k]);
      }
  for (int k = 0; k < 3; ++k) blob.colour[k] = static_cast<float>(median_of(in_c[k]));
  std::vector<double> d_in, d_out;
  for (int y = 0; y < near.height; ++y)
    for (int x = 0; x < near.width; ++x) {
      if (inner.at<unsigned char>(y, x))
        d_in.push_back(cv::norm(blob.smoothed.at<cv::Vec3f>(y, x) - blob.colour));
      else if (outer.at<unsigned char>(y, x))
        d_out.push_back(cv::norm(blob.smoothed.at<cv::Vec3f>(y, x) - blob.colour));
    }
  blob.colour_level = 0.5 * (median_of(d_in) + median_of(d_out));
  return blob;
}

cv::Vec3f sample3(const cv::Mat& img, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= img.cols || y0 + 1 >= img.rows) return {-1e4f, -1e4f, -1e4f};
  const float ax = static_cast<float>(x - x0), ay = static_cast<float>(y - y0);
  const cv::Vec3f top = (1 - ax) * img.at<cv::Vec3f>(y0, x0) + ax * img.at<cv::Vec3f>(y0, x0 + 1);
  const cv::Vec3f bottom =
      (1 - ax) * img.at<cv::Vec3f>(y0 + 1, x0) + ax * img.at<cv::Vec3f>(y0 + 1, x0 + 1);
  return (1 - ay) * top + ay * bottom;
}

// Sub-pixel outline points (px). Along rays from the centre, the colour distance to the
// object's own colour is low inside and high outside (table, shadow or anything else: the level
// is set per ray from what lies just outside, so a shadow beside the edge does not move it).
// `avoid` (image plane) is the direction in which the object's side wall may show; rays within
// 45 degrees of +-avoid are skipped.
std::vector<cv::Point2d> subpixel_edges(const Blob& blob, const cv::Point2d& avoid) {
  std::vector<cv::Point2d> out;
  const double step = 0.25;
  const double r_out = 1.2 * blob.enclosing_radius + 10.0;
  const double r_in = 0.5 * blob.inner_radius;
  const int n = static_cast<int>((r_out - r_in) / step) + 1;
  const double avoid_norm = std::hypot(avoid.x, avoid.y);
  const int win_near = static_cast<int>(3.0 / step), win_far = static_cast<int>(8.0 / step);
  std::vector<double> s(n);
  for (int k = 0; k < kEdgeDirections; ++k) {
    const double a = 2.0 * M_PI * k / kEdgeDirections;
    const cv::Point2d u(std::cos(a), std::sin(a));
    if (avoid_norm > 0.0 && std::abs(u.dot(avoid) / avoid_norm) > std::cos(M_PI / 4)) continue;
    // profile: i = 0 at r_in, growing outward
    bool outside_image = false;
    for (int i = 0; i < n; ++i) {
      const double r = r_in + i * step;
      const cv::Vec3f c = sample3(blob.smoothed, blob.centre.x + u.x * r - blob.smoothed_origin.x,
                                  blob.centre.y + u.y * r - blob.smoothed_origin.y);
      if (c[0] < -1e3f) {
        outside_image = true;
        break;
      }
      s[i] = cv::norm(c - blob.colour);
    }
    if (outside_image) continue;
    // coarse edge: walking inward from outside, the first sample close to the object's colour
    int e = -1;
    for (int i = n - 1; i >= 0; --i) {
      if (s[i] < blob.colour_level) {
        e = i;
        break;
      }
    }
    if (e < win_far || e + win_far >= n || e == n - 1) continue;
    std::vector<double> in_v(s.begin() + (e - win_far), s.begin() + (e - win_near));
    std::vector<double> out_v(s.begin() + (e + win_near), s.begin() + (e + win_far));
    const double lo = median_of(in_v), hi = median_of(out_v);
    if (hi - lo < kMinContrast) continue;
    const double level = 0.5 * (lo + hi);
    // fine edge: the crossing of the local level nearest the coarse edge, walking outward
    for (int i = e - win_near; i + 1 <= e + win_near; ++i) {
      if (s[i] < level && s[i + 1] >= level) {
        const double t = (level - s[i]) / std::max(1e-9, s[i + 1] - s[i]);
        const double re = r_in + (i + t) * step;
        out.emplace_back(blob.centre.x + u.x * re, blob.centre.y + u.y * re);
        break;
      }
    }
  }
  return out;
}

// The object of a raw left frame in that pair's rectified left image: outline, mask, centre and
// radii (enough for both parallax estimators; the edge statistics are not carried over).
std::optional<Blob> rectify_blob(const RectifiedStereo& rig, const Blob& raw, cv::Size size) {
  std::vector<cv::Point2d> in(raw.contour.begin(), raw.contour.end()), out;
  cv::undistortPoints(in, out, cv::Mat(rig.model_left.K), rig.model_left.dist, rig.R1, rig.P1);
  Blob b;
  for (const auto& q : out) b.contour.emplace_back(cvRound(q.x), cvRound(q.y));
  const cv::Rect box = cv::boundingRect(b.contour);
  if ((box & cv::Rect(0, 0, size.width, size.height)) != box) return std::nullopt;
  b.mask = cv::Mat::zeros(size, CV_8U);
  cv::drawContours(b.mask, std::vector<std::vector<cv::Point>>{b.contour}, 0, cv::Scalar(255),
                   cv::FILLED);
  const cv::Moments m = cv::moments(b.mask(box), true);
  if (m.m00 <= 0.0) return std::nullopt;
  b.centre = {box.x + m.m10 / m.m00, box.y + m.m01 / m.m00};
  cv::Point2f c;
  float r = 0.0f;
  cv::minEnclosingCircle(b.contour, c, r);
  b.enclosing_radius = r;
  b.inner_radius = std::max(0.0, cv::pointPolygonTest(b.contour, cv::Point2f(b.centre), true));
  return b;
}

// Algebraic (Kasa) circle fit; returns the radius, 0 with fewer than 3 points.
double fit_circle_radius(const std::vector<cv::Point2d>& p) {
  if (p.size() < 3) return 0.0;
  Eigen::MatrixXd A(p.size(), 3);
  Eigen::VectorXd b(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    A(i, 0) = p[i].x;
    A(i, 1) = p[i].y;
    A(i, 2) = 1.0;
    b(i) = p[i].x * p[i].x + p[i].y * p[i].y;
  }
  const Eigen::Vector3d s = A.colPivHouseholderQr().solve(b);
  const double cx = s(0) / 2, cy = s(1) / 2;
  const double r2 = s(2) + cx * cx + cy * cy;
  return r2 > 0.0 ? std::sqrt(r2) : 0.0;
}

std::vector<cv::Point2d> undistort_normalized(const CameraModel& model,
                                              const std::vector<cv::Point2d>& px) {
  std::vector<cv::Point2d> out;
  if (px.empty()) return out;
  cv::undistortPoints(px, out, cv::Mat(model.K), model.dist);
  return out;
}

cv::Mat grey_of(const cv::Mat& bgr) {
  cv::Mat g;
  cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
  return g;
}

// Disparities (px) that cover depths [z_near, z_far] for the product f*b.
std::pair<double, double> disparity_bounds(double fb, double z_near, double z_far) {
  return {fb / z_far, fb / z_near};
}

// Paper: dense disparity (BM or SGBM) on a crop around the object, median over its mask.
// Returns {disparity, valid fraction}, disparity 0 when nothing matched.
std::pair<double, double> dense_median_parallax(const MotionStereoParams& p, const cv::Mat& left,
                                                const cv::Mat& right, const Blob& blob, double d_lo,
                                                double d_hi) {
  const int bs = std::max(5, p.block_size | 1);
  const int d_min = std::max(0, static_cast<int>(std::floor(d_lo)) - 2);
  const int span = static_cast<int>(std::ceil(d_hi)) + 2 - d_min;
  const int num_disp = std::max(16, (span + 15) / 16 * 16);
  const cv::Rect box = cv::boundingRect(blob.contour);
  const int margin = bs + 16;
  const int x0 = std::max(0, box.x - d_min - num_disp - margin);
  const int x1 = std::min(left.cols, box.x + box.width + margin);
  const int y0 = std::max(0, box.y - margin), y1 = std::min(left.rows, box.y + box.height + margin);
  const cv::Rect roi(x0, y0, x1 - x0, y1 - y0);
  if (roi.width <= num_disp + bs || roi.height <= bs) return {0.0, 0.0};
  const cv::Mat gl = grey_of(left(roi)), gr = grey_of(right(roi));
  cv::Mat disp;
  if (p.matcher == DisparityMatcher::kBlockMatching) {
    auto bm = cv::StereoBM::create(num_disp, bs);
    bm->setMinDisparity(d_min);
    bm->setUniquenessRatio(10);
    bm->setTextureThreshold(10);
    bm->compute(gl, gr, disp);
  } else {
    auto sgbm = cv::StereoSGBM::create(d_min, num_disp, bs, 8 * bs * bs, 32 * bs * bs, 1, 0, 10,
                                       100, 2, cv::StereoSGBM::MODE_SGBM);
    sgbm->compute(gl, gr, disp);
  }
  std::vector<float> values;
  int inside = 0;
  const cv::Mat mask = blob.mask(roi);
  for (int y = 0; y < roi.height; ++y) {
    for (int x = 0; x < roi.width; ++x) {
      if (!mask.at<unsigned char>(y, x)) continue;
      ++inside;
      const short v = disp.at<short>(y, x);
      if (v >= d_min * 16) values.push_back(v / 16.0f);
    }
  }
  if (values.empty() || inside == 0) return {0.0, 0.0};
  auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return {*mid, static_cast<double>(values.size()) / inside};
}

// The square patch of `from` (half-side `half` px around `centre`) searched along the same rows
// of `in`: at x - d when `in` is the pair's right image (sign +1), at x + d when it is the left
// one (sign -1), d in [d_lo, d_hi]; sub-pixel peak by a parabola through the neighbours.
// Returns {d, correlation}, d 0 when the peak is too weak, at the search's edge or out of range.
std::pair<double, double> match_patch(const cv::Mat& from, const cv::Mat& in, const cv::Point2d& centre,
                                      int half, int sign, double d_lo, double d_hi,
                                      double min_score) {
  if (half < 4) return {0.0, 0.0};
  const int tx = static_cast<int>(std::lround(centre.x)) - half;
  const int ty = static_cast<int>(std::lround(centre.y)) - half;
  const cv::Rect trect(tx, ty, 2 * half + 1, 2 * half + 1);
  if ((trect & cv::Rect(0, 0, from.cols, from.rows)) != trect) return {0.0, 0.0};
  const int row_slack = 2;  // rectification leaves rows aligned; a little slack for pose error
  const int sx0 = std::max(0, sign > 0 ? tx - static_cast<int>(std::ceil(d_hi)) - 1
                                       : tx + static_cast<int>(std::floor(d_lo)) - 1);
  const int sx1 = std::min(in.cols, sign > 0 ? tx + trect.width - static_cast<int>(std::floor(d_lo)) + 1
                                             : tx + trect.width + static_cast<int>(std::ceil(d_hi)) + 1);
  const int sy0 = std::max(0, ty - row_slack);
  const int sy1 = std::min(in.rows, ty + trect.height + row_slack);
  if (sx1 - sx0 < trect.width + 2 || sy1 - sy0 < trect.height) return {0.0, 0.0};
  cv::Mat gl, gr, score;
  grey_of(from(trect)).convertTo(gl, CV_32F);
  grey_of(in(cv::Rect(sx0, sy0, sx1 - sx0, sy1 - sy0))).convertTo(gr, CV_32F);
  cv::matchTemplate(gr, gl, score, cv::TM_CCOEFF_NORMED);
  double best = 0.0;
  cv::Point at;
  cv::minMaxLoc(score, nullptr, &best, nullptr, &at);
  if (best < min_score) return {0.0, best};
  double dx = 0.0;
  if (at.x > 0 && at.x + 1 < score.cols) {
    const double a = score.at<float>(at.y, at.x - 1), b = score.at<float>(at.y, at.x),
                 c = score.at<float>(at.y, at.x + 1);
    const double den = a - 2 * b + c;
    if (den < 0.0) dx = std::clamp(0.5 * (a - c) / den, -0.5, 0.5);
  } else {
    return {0.0, best};  // peak at the edge of the search: the true one may lie outside
  }
  const double d = sign * (tx - (sx0 + at.x + dx));
  if (d < d_lo - 1.0 || d > d_hi + 1.0) return {0.0, best};
  return {d, best};
}

// Improved: the object's top face (a square inside its outline) as one template, searched along
// the epipolar line of the right image.
std::pair<double, double> patch_parallax(const MotionStereoParams& p, const cv::Mat& left,
                                         const cv::Mat& right, const Blob& blob, double d_lo,
                                         double d_hi) {
  const int half = static_cast<int>(std::floor(0.6 * blob.inner_radius));
  return match_patch(left, right, blob.centre, half, +1, d_lo, d_hi, p.min_match_score);
}

// Two frames of the sequence as a rectified stereo pair (`left` must lie at -x of `right` in
// its own frame); baseline 0 when they cannot be one.
RectifiedStereo pair_rig(const Frame& l, const Frame& r, int li, int ri) {
  CalibratedCamera left, right;
  left.name = "frame_" + std::to_string(li);
  right.name = "frame_" + std::to_string(ri);
  left.model = l.model;
  right.model = r.model;
  left.X_WC = l.X_WC;
  right.X_WC = r.X_WC;
  StereoPair sp;
  sp.name = "motion";
  sp.left = left.name;
  sp.right = right.name;
  sp.X_LR = left.X_WC.inverse() * right.X_WC;
  return make_rectified_stereo(left, right, sp);
}

// The frames of the sequence, checked: empty with the flag when they cannot be used.
std::vector<const Frame*> sequence(const MotionStereoParams& p, const PerceptionInput& input,
                                   std::vector<std::string>& flags) {
  std::vector<const Frame*> frames = input.frames_of(p.camera);
  const int n = static_cast<int>(frames.size());
  if (n == 0) {
    flags.push_back("no_frame: " + p.camera);
    return {};
  }
  const bool motion = p.mode == MotionStereoMode::kMotionStereo;
  const int needed = motion ? std::max(3, p.min_frames) : 1;
  if (n < needed) {
    flags.push_back("too_few_frames: " + std::to_string(n) + " < " + std::to_string(needed));
    return {};
  }
  for (const Frame* f : frames) {
    if (f->bgr.empty() || f->bgr.size() != f->model.size ||
        f->model.size != frames[0]->model.size) {
      flags.push_back("image_size_mismatch");
      return {};
    }
  }
  return frames;
}

}  // namespace

MotionStereoParams MotionStereoParams::paper() { return MotionStereoParams{}; }

MotionStereoParams MotionStereoParams::improved() {
  MotionStereoParams p;
  p.pairs = PairSelection::kAllPairs;
  p.parallax = ParallaxEstimator::kObjectPatch;
  p.size = SizeEstimator::kSubpixelEdges;
  return p;
}

double monocular_range(double size_px, double size_m, double f_px) {
  if (size_px <= 0.0) return 0.0;
  return f_px * size_m / size_px;
}

MotionStereoPipeline::MotionStereoPipeline(MotionStereoParams params)
    : params_(std::move(params)) {}

namespace {

MotionStereoMeasurement measure_frames(const MotionStereoParams& p, const PerceptionInput& input) {
  MotionStereoMeasurement out;
  const std::vector<const Frame*> frames = sequence(p, input, out.flags);
  if (frames.empty()) return out;
  const int n = static_cast<int>(frames.size());
  const bool motion = p.mode == MotionStereoMode::kMotionStereo;

  // the object in every raw frame
  std::vector<std::optional<Blob>> blobs(n);
  for (int i = 0; i < n; ++i) {
    blobs[i] = find_object(frames[i]->bgr, p.min_area_px);
    if (!blobs[i]) out.frames_without_object.push_back(i);
  }
  const int found = n - static_cast<int>(out.frames_without_object.size());
  if (found < (motion ? 2 : 1)) {
    out.flags.push_back("object_not_found");
    return out;
  }

  // the reference frame: the first (paper) or the one looking most nearly straight at the object
  int ref = -1;
  if (p.size == SizeEstimator::kEnclosingCircle) {
    for (int i = 0; i < n && ref < 0; ++i)
      if (blobs[i]) ref = i;
  } else {
    double best = 1e9;
    for (int i = 0; i < n; ++i) {
      if (!blobs[i]) continue;
      const auto c = undistort_normalized(frames[i]->model, {blobs[i]->centre});
      const double off = std::hypot(c[0].x, c[0].y);
      if (off < best) {
        best = off;
        ref = i;
      }
    }
  }
  out.reference = ref;
  const Frame& fr = *frames[ref];
  const Blob& br = *blobs[ref];
  const double fx = fr.model.K(0, 0);
  for (const auto& q : br.contour) out.outline_px.emplace_back(q);

  // the object's size in the reference image: px, and normalised (undistorted) diameter
  double size_norm = 0.0;
  if (p.size == SizeEstimator::kEnclosingCircle) {
    out.size_px = 2.0 * br.enclosing_radius;
    size_norm = out.size_px / fx;
  } else {
    const auto c = undistort_normalized(fr.model, {br.centre});
    // the side wall shows along the direction from the image centre (nadir) to the object
    const cv::Point2d avoid = std::hypot(c[0].x, c[0].y) > 0.02 ? c[0] : cv::Point2d(0, 0);
    const auto edges = undistort_normalized(fr.model, subpixel_edges(br, avoid));
    size_norm = 2.0 * fit_circle_radius(edges);
    out.size_px = size_norm * fx;
  }
  if (size_norm <= 0.0) {
    out.flags.push_back("object_not_found");
    return out;
  }
  // the ray through the object's centre in the reference camera (unit depth)
  const auto c_ref = undistort_normalized(fr.model, {br.centre});
  const Eigen::Vector3d ray_C(c_ref[0].x, c_ref[0].y, 1.0);

  if (!motion) {
    if (p.known_size <= 0.0) {
      out.flags.push_back("unknown_size");
      return out;
    }
    out.range = monocular_range(out.size_px, p.known_size, fx);
    out.diameter = p.known_size;
    out.p_W = fr.X_WC * (ray_C * out.range);
    out.ok = true;
    return out;
  }

  // pairs of frames, each rectified from the relative pose
  std::vector<std::pair<int, int>> pairs;
  for (int i = 0; i < n; ++i) {
    if (p.pairs == PairSelection::kConsecutive) {
      if (i + 1 < n) pairs.emplace_back(i, i + 1);
    } else {
      for (int j = i + 1; j < n; ++j) pairs.emplace_back(i, j);
    }
  }
  int moved = 0, sideways = 0;
  for (auto [i, j] : pairs) {
    const Eigen::Vector3d t = (frames[i]->X_WC.inverse() * frames[j]->X_WC).translation();
    if (t.norm() < p.min_baseline) continue;
    ++moved;
    // rectified rows are the epipolar lines only for a move mostly along the image's x axis
    if (std::abs(t.x()) < kMinSideways * t.norm()) continue;
    ++sideways;
    if (!blobs[i] || !blobs[j]) continue;
    // the right camera must sit at +x of the left one
    int li = i, ri = j;
    if (t.x() < 0.0) std::swap(li, ri);
    const RectifiedStereo rig = pair_rig(*frames[li], *frames[ri], li, ri);
    if (rig.baseline <= 0.0) continue;
    cv::Mat l_rect, r_rect;
    rectify_images(rig, frames[li]->bgr, frames[ri]->bgr, &l_rect, &r_rect);
    const auto blob = rectify_blob(rig, *blobs[li], l_rect.size());
    if (!blob) continue;
    // search depths: min_range .. the table plane (or max_range)
    double z_far = p.max_range;
    const double z_table = plane_depth(rig, blob->centre, input.table_z);
    if (z_table > 0.0) z_far = std::min(z_far, z_table + 0.005);
    const double z_near = std::min(p.min_range, 0.9 * z_far);
    const double fb = rig.f * rig.baseline;
    const auto [d_lo, d_hi] = disparity_bounds(fb, z_near, z_far);
    PairParallax pp;
    pp.first = li;
    pp.second = ri;
    pp.baseline = rig.baseline;
    pp.f = rig.f;
    const auto [d, score] = p.parallax == ParallaxEstimator::kDenseMedian
                                ? dense_median_parallax(p, l_rect, r_rect, *blob, d_lo, d_hi)
                                : patch_parallax(p, l_rect, r_rect, *blob, d_lo, d_hi);
    pp.disparity = d;
    pp.score = score;
    if (d > 0.0) pp.p_W = triangulate_W(rig, blob->centre, d);
    out.pairs.push_back(pp);
  }
  if (moved == 0) {
    out.flags.push_back("no_motion");
    return out;
  }
  if (sideways == 0) {
    out.flags.push_back("no_sideways_motion");
    return out;
  }
  std::vector<const PairParallax*> valid;
  for (const auto& pp : out.pairs)
    if (pp.disparity > 0.0) valid.push_back(&pp);
  if (valid.empty()) {
    out.flags.push_back("no_disparity");
    return out;
  }

  if (p.pairs == PairSelection::kConsecutive) {
    // paper eq. 9: z = f*b/d_m with the parallaxes (and baselines) averaged over the pairs
    double fb = 0.0, d = 0.0;
    for (const auto* pp : valid) {
      fb += pp->f * pp->baseline;
      d += pp->disparity;
    }
    fb /= valid.size();
    out.d_m = d / valid.size();
    out.range = fb / out.d_m;
    out.p_W = fr.X_WC * (ray_C * out.range);
  } else {
    // least squares over all pairs: d_n = f b_n / z, i.e. 1/z = sum(d fb) / sum(fb^2); the
    // centre in W is the per-pair triangulation weighted alike (weight (f b)^2)
    double s_dfb = 0.0, s_fb2 = 0.0, s_fb = 0.0;
    Eigen::Vector3d p_W = Eigen::Vector3d::Zero();
    for (const auto* pp : valid) {
      const double fb = pp->f * pp->baseline;
      s_dfb += pp->disparity * fb;
      s_fb2 += fb * fb;
      s_fb += fb;
      p_W += fb * fb * pp->p_W;
    }
    p_W /= s_fb2;
    out.p_W = p_W;
    out.range = (fr.X_WC.inverse() * p_W).z();
    out.d_m = (s_fb / valid.size()) * s_dfb / s_fb2;
  }
  if (!(out.range > 0.0)) {
    out.flags.push_back("no_disparity");
    return out;
  }
  out.diameter = size_norm * out.range;
  out.ok = true;
  return out;
}

// The centre (px) of a face's outline and the distance from it to the outline's nearest side.
std::pair<cv::Point2d, double> outline_centre(const std::vector<cv::Point2f>& outline) {
  cv::Point2d c(0, 0);
  for (const auto& q : outline) c += cv::Point2d(q);
  c *= 1.0 / std::max<std::size_t>(1, outline.size());
  const double inner = outline.size() >= 3 ? cv::pointPolygonTest(outline, cv::Point2f(c), true) : 0.0;
  return {c, std::max(0.0, inner)};
}

// kParcels: every face of the work area found in the reference frame, ranged against every
// other frame, fitted again at its height.
PerceptionResult range_parcels(const MotionStereoParams& p, const PerceptionInput& input) {
  PerceptionResult result;
  const std::vector<const Frame*> frames = sequence(p, input, result.flags);
  if (frames.empty()) return result;
  const int n = static_cast<int>(frames.size());
  const int ref = n / 2;
  const Frame& fr = *frames[ref];
  PerceptionInput one;
  static const RigCalibration kNone;  // (mono_plane reads only the frame's model and pose)
  one.calibration = input.calibration ? input.calibration : &kNone;
  one.table_z = input.table_z;
  one.frames = {fr};

  // the faces, as silhouette rectangles at the nominal height
  MonoPlaneParams seg = p.faces;
  seg.camera = p.camera;
  seg.refine_top_face = false;
  const PerceptionResult found = MonoPlanePipeline(seg).run(one);
  for (const auto& f : found.flags) result.flags.push_back(f);
  if (found.parcels.empty()) return result;

  // the reference frame paired with every other one that moved sideways
  struct View {
    RectifiedStereo rig;
    cv::Mat left, right;  // rectified
    bool ref_left = true;
  };
  std::vector<View> views;
  int moved = 0;
  for (int j = 0; j < n; ++j) {
    if (j == ref) continue;
    const Eigen::Vector3d t = (fr.X_WC.inverse() * frames[j]->X_WC).translation();
    if (t.norm() < p.min_baseline) continue;
    ++moved;
    if (std::abs(t.x()) < kMinSideways * t.norm()) continue;
    View v;
    v.ref_left = t.x() > 0.0;
    const int li = v.ref_left ? ref : j, ri = v.ref_left ? j : ref;
    v.rig = pair_rig(*frames[li], *frames[ri], li, ri);
    if (v.rig.baseline <= 0.0) continue;
    rectify_images(v.rig, frames[li]->bgr, frames[ri]->bgr, &v.left, &v.right);
    views.push_back(std::move(v));
  }
  if (moved == 0) {
    result.flags.push_back("no_motion");
    return result;
  }
  if (views.empty()) {
    result.flags.push_back("no_sideways_motion");
    return result;
  }

  const Eigen::Vector3d p_WCam = fr.X_WC.translation();
  int unranged = 0;
  for (const ParcelDetection& face : found.parcels) {
    const auto [c_raw, inner] = outline_centre(face.outline_px);
    // the table under the face's centre bounds the search (its depth in each rectified frame)
    const auto ray = undistort_normalized(fr.model, {c_raw});
    const Eigen::Vector3d dir_W = fr.X_WC.linear() * Eigen::Vector3d(ray[0].x, ray[0].y, 1.0);
    if (dir_W.z() >= -1e-6) continue;
    const Eigen::Vector3d p_table = p_WCam + dir_W * ((input.table_z - p_WCam.z()) / dir_W.z());
    const int half = static_cast<int>(std::floor(0.7 * inner));
    double s_dfb = 0.0, s_fb2 = 0.0, s_score = 0.0;
    int matched = 0;
    Eigen::Vector3d p_W = Eigen::Vector3d::Zero();
    for (const View& v : views) {
      const cv::Point2d c = rectify_point(v.rig, v.ref_left, c_raw);
      const double z_table = (v.rig.X_WR.inverse() * p_table).z();
      const double z_far = std::min(p.max_range, z_table + 0.005);
      if (z_far <= 0.0) continue;
      const double z_near = std::min(p.min_range, 0.9 * z_far);
      const double fb = v.rig.f * v.rig.baseline;
      const auto [d_lo, d_hi] = disparity_bounds(fb, z_near, z_far);
      const auto [d, score] = v.ref_left
                                  ? match_patch(v.left, v.right, c, half, +1, d_lo, d_hi, p.min_match_score)
                                  : match_patch(v.right, v.left, c, half, -1, d_lo, d_hi, p.min_match_score);
      if (d <= 0.0) continue;
      const cv::Point2d uv_left = v.ref_left ? c : cv::Point2d(c.x + d, c.y);
      s_dfb += d * fb;
      s_fb2 += fb * fb;
      p_W += fb * fb * triangulate_W(v.rig, uv_left, d);
      s_score += std::min(1.0, score);
      ++matched;
    }
    if (matched == 0) {
      ++unranged;
      continue;
    }
    p_W /= s_fb2;
    const double height = p_W.z() - input.table_z;
    if (!(height > 0.0)) {
      ++unranged;
      continue;
    }
    // the face again, its top edges fitted at that height; else the silhouette at that height
    MonoPlaneParams fit = p.faces;
    fit.camera = p.camera;
    fit.top_height = height;
    const PerceptionResult refit = MonoPlanePipeline(fit).run(one);
    const ParcelDetection* best = nullptr;
    double best_px = std::max(4.0, inner);
    for (const ParcelDetection& d : refit.parcels) {
      const double off = cv::norm(outline_centre(d.outline_px).first - c_raw);
      if (off < best_px) {
        best_px = off;
        best = &d;
      }
    }
    ParcelDetection det;
    if (best) {
      det = *best;
    } else {
      std::vector<cv::Point2d> px(face.outline_px.begin(), face.outline_px.end());
      const auto rays = undistort_normalized(fr.model, px);
      if (rays.size() != 4) {
        ++unranged;
        continue;
      }
      std::array<Eigen::Vector3d, 4> corners;
      for (int i = 0; i < 4; ++i) {
        const Eigen::Vector3d r_W = fr.X_WC.linear() * Eigen::Vector3d(rays[i].x, rays[i].y, 1.0);
        corners[i] = p_WCam + r_W * ((input.table_z + height - p_WCam.z()) / r_W.z());
      }
      try {
        det = detection_from_corners(corners, p_WCam);
      } catch (const std::invalid_argument&) {
        ++unranged;
        continue;
      }
      det.outline_px = face.outline_px;
    }
    det.size.z() = height;
    det.camera = fr.camera;
    det.range = (fr.X_WC.inverse() * det.X_WP.translation()).z();
    det.score = s_score / matched;
    result.parcels.push_back(std::move(det));
  }
  if (unranged > 0)
    result.flags.push_back("not_ranged: " + std::to_string(unranged) +
                           " face(s) of the reference frame matched in no other frame (out of their "
                           "view, or no texture to match): scan where every frame sees the work area");
  return result;
}

}  // namespace

MotionStereoMeasurement MotionStereoPipeline::measure(const PerceptionInput& input) const {
  try {
    return measure_frames(params_, input);
  } catch (const cv::Exception& e) {
    // OpenCV rejects what it cannot use (degenerate poses, odd image types): a flagged result
    MotionStereoMeasurement out;
    out.flags.push_back(std::string("opencv_error: ") + e.what());
    return out;
  }
}

PerceptionResult MotionStereoPipeline::run(const PerceptionInput& input) const {
  const auto t0 = std::chrono::steady_clock::now();
  PerceptionResult result;
  if (params_.target == MotionStereoTarget::kParcels) {
    try {
      if (params_.mode == MotionStereoMode::kMotionStereo) {
        result = range_parcels(params_, input);
      } else {
        result.flags.push_back("parcels_need_motion_stereo: target parcels ranges each face by motion stereo "
                               "(set mode: motion_stereo)");
      }
    } catch (const cv::Exception& e) {
      result = {};
      result.flags.push_back(std::string("opencv_error: ") + e.what());
    }
    result.pipeline = name();
    result.timings_ms["total"] = ms_since(t0);
    return result;
  }
  result.pipeline = name();
  const MotionStereoMeasurement m = measure(input);
  result.flags = m.flags;
  if (m.ok) {
    const std::vector<const Frame*> frames = input.frames_of(params_.camera);
    const Frame& fr = *frames[m.reference];
    const Eigen::Vector3d p_WCam = fr.X_WC.translation();
    // the top face: a square of side `diameter` around the centre, normal toward the camera
    const Eigen::Vector3d normal = -fr.X_WC.linear().col(2);
    Eigen::Vector3d x = Eigen::Vector3d::UnitX() - normal * normal.x();
    if (x.norm() < 1e-6) x = Eigen::Vector3d::UnitY() - normal * normal.y();
    x.normalize();
    const Eigen::Vector3d y = normal.cross(x);
    const double h = m.diameter / 2;
    std::array<Eigen::Vector3d, 4> corners = {m.p_W + h * (x + y), m.p_W + h * (-x + y),
                                              m.p_W + h * (-x - y), m.p_W + h * (x - y)};
    ParcelDetection det;
    try {
      det = detection_from_corners(corners, p_WCam);
    } catch (const std::invalid_argument&) {
      result.flags.push_back("object_too_small");
      return result;
    }
    const double height = m.p_W.z() - input.table_z;
    det.size = Eigen::Vector3d(m.diameter, m.diameter, height > 0.0 ? height : 0.0);
    det.camera = fr.camera;
    det.outline_px = m.outline_px;
    det.range = m.range;
    det.score = 1.0;
    if (!m.pairs.empty()) {
      double s = 0.0;
      int k = 0;
      for (const auto& pp : m.pairs)
        if (pp.disparity > 0.0) {
          s += std::min(1.0, pp.score);
          ++k;
        }
      det.score = k > 0 ? s / k : 0.0;
    }
    result.parcels.push_back(det);
  }
  result.timings_ms["total"] = ms_since(t0);
  return result;
}

}  // namespace twinpick::perception
