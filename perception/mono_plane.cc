#include "perception/mono_plane.h"

#include <algorithm>
#include <Eigen/Eigenvalues>
#include <chrono>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "perception/grasp.h"

namespace twinpick::perception {

namespace {

using Clock = std::chrono::steady_clock;
constexpr double kPi = 3.14159265358979323846;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// Otsu's threshold of a 256-bin histogram: the level t maximizing the between-class variance of
// [0, t] and (t, 255].
int otsu_threshold(const std::array<double, 256>& hist) {
  double total = 0.0, sum = 0.0;
  for (int i = 0; i < 256; ++i) {
    total += hist[i];
    sum += i * hist[i];
  }
  if (total <= 0.0) return 0;
  double w0 = 0.0, sum0 = 0.0, best = -1.0;
  int best_t = 0;
  for (int t = 0; t < 256; ++t) {
    w0 += hist[t];
    sum0 += t * hist[t];
    const double w1 = total - w0;
    if (w0 <= 0.0 || w1 <= 0.0) continue;
    const double m0 = sum0 / w0, m1 = (sum - sum0) / w1;
    const double between = w0 * w1 * (m0 - m1) * (m0 - m1);
    if (between > best) {
      best = between;
      best_t = t;
    }
  }
  return best_t;
}

std::array<double, 256> histogram(const cv::Mat& img8, const cv::Mat& mask) {
  std::array<double, 256> h{};
  for (int y = 0; y < img8.rows; ++y) {
    const std::uint8_t* p = img8.ptr<std::uint8_t>(y);
    const std::uint8_t* m = mask.ptr<std::uint8_t>(y);
    for (int x = 0; x < img8.cols; ++x)
      if (m[x]) h[p[x]] += 1.0;
  }
  return h;
}

int median_of(const std::array<double, 256>& h) {
  double total = 0.0;
  for (double v : h) total += v;
  double acc = 0.0;
  for (int i = 0; i < 256; ++i) {
    acc += h[i];
    if (acc >= 0.5 * total) return i;
  }
  return 255;
}

// The camera and the plane z = z_W: image points to plane points and back.
struct PlaneView {
  const CameraModel* model = nullptr;
  Eigen::Isometry3d X_WC;
  double z_W = 0.0;

  Eigen::Vector3d center_W() const { return X_WC.translation(); }
  // pixels -> points on the plane (W); false for rays that miss it
  bool to_plane(const std::vector<cv::Point2f>& px, std::vector<Eigen::Vector2d>* xy) const {
    xy->clear();
    if (px.empty()) return true;
    std::vector<cv::Point2f> n;
    cv::undistortPoints(px, n, cv::Mat(model->K), model->dist);
    const Eigen::Matrix3d R = X_WC.linear();
    const Eigen::Vector3d c = X_WC.translation();
    xy->reserve(n.size());
    for (const auto& q : n) {
      const Eigen::Vector3d d = R * Eigen::Vector3d(q.x, q.y, 1.0);
      if (std::abs(d.z()) < 1e-12) return false;
      const double t = (z_W - c.z()) / d.z();
      if (t <= 0.0) return false;
      xy->push_back((c + t * d).head<2>());
    }
    return true;
  }
  bool to_image(const Eigen::Vector2d& p, cv::Point2d* uv) const {
    return project(*model, X_WC, Eigen::Vector3d(p.x(), p.y(), z_W), uv);
  }
};

// Bilinear sample of a CV_32FC3 image (x, y inside, px).
cv::Vec3f sample3(const cv::Mat& img, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= img.cols || y0 + 1 >= img.rows) return {0.f, 0.f, 0.f};
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const cv::Vec3f* r0 = img.ptr<cv::Vec3f>(y0);
  const cv::Vec3f* r1 = img.ptr<cv::Vec3f>(y0 + 1);
  return (r0[x0] * (1 - fx) + r0[x0 + 1] * fx) * (1 - fy) + (r1[x0] * (1 - fx) + r1[x0 + 1] * fx) * fy;
}

// A rectangle in the plane: centre, long-ish axis angle, offsets of its four sides along the
// axes (u_lo < 0 < u_hi, v_lo < 0 < v_hi), m.
struct PlaneRect {
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  double theta = 0.0;
  double lo[2] = {0.0, 0.0}, hi[2] = {0.0, 0.0};  // [axis]: axis 0 = u, 1 = v

  Eigen::Vector2d axis(int a) const {
    return a == 0 ? Eigen::Vector2d(std::cos(theta), std::sin(theta))
                  : Eigen::Vector2d(-std::sin(theta), std::cos(theta));
  }
  Eigen::Vector2d point(double u, double v) const { return c + u * axis(0) + v * axis(1); }
  std::array<Eigen::Vector2d, 4> corners() const {
    return {point(lo[0], lo[1]), point(hi[0], lo[1]), point(hi[0], hi[1]), point(lo[0], hi[1])};
  }
};

// Side s: 0 = u_lo, 1 = u_hi, 2 = v_lo, 3 = v_hi. Its axis, sign of its outward normal.
int side_axis(int s) { return s / 2; }
double side_sign(int s) { return (s % 2) ? 1.0 : -1.0; }

// Fits the rectangle's orientation and side offsets to points grouped by side (plane, m): the
// sides share one orientation (total least squares over all groups), offsets are medians.
bool fit_rect(const std::array<std::vector<Eigen::Vector2d>, 4>& groups, PlaneRect* rect) {
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  int used = 0;
  for (int s = 0; s < 4; ++s) {
    const auto& g = groups[s];
    if (g.size() < 3) continue;
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& p : g) mean += p;
    mean /= static_cast<double>(g.size());
    for (const auto& p : g) {
      Eigen::Vector2d d = p - mean;
      // u sides run along the v axis: turn them onto the u axis
      if (side_axis(s) == 0) d = Eigen::Vector2d(d.y(), -d.x());
      scatter += d * d.transpose();
    }
    ++used;
  }
  if (used < 3) return false;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(scatter);
  Eigen::Vector2d e_u = eig.eigenvectors().col(1);
  // keep the orientation close to the previous one
  if (e_u.dot(rect->axis(0)) < 0.0) e_u = -e_u;
  rect->theta = std::atan2(e_u.y(), e_u.x());
  for (int s = 0; s < 4; ++s) {
    const auto& g = groups[s];
    if (g.empty()) continue;
    std::vector<double> off;
    off.reserve(g.size());
    for (const auto& p : g) off.push_back((p - rect->c).dot(rect->axis(side_axis(s))));
    std::nth_element(off.begin(), off.begin() + off.size() / 2, off.end());
    (side_sign(s) > 0 ? rect->hi : rect->lo)[side_axis(s)] = off[off.size() / 2];
  }
  // re-centre
  const Eigen::Vector2d c = rect->point(0.5 * (rect->lo[0] + rect->hi[0]), 0.5 * (rect->lo[1] + rect->hi[1]));
  for (int a = 0; a < 2; ++a) {
    const double mid = 0.5 * (rect->lo[a] + rect->hi[a]);
    rect->lo[a] -= mid;
    rect->hi[a] -= mid;
  }
  rect->c = c;
  return true;
}

// Points of each side of `rect` among silhouette points: within `band` of the side, away from
// the corners.
std::array<std::vector<Eigen::Vector2d>, 4> group_by_side(const std::vector<Eigen::Vector2d>& pts,
                                                          const PlaneRect& rect, double band) {
  std::array<std::vector<Eigen::Vector2d>, 4> groups;
  for (const auto& p : pts) {
    const double uv[2] = {(p - rect.c).dot(rect.axis(0)), (p - rect.c).dot(rect.axis(1))};
    for (int s = 0; s < 4; ++s) {
      const int a = side_axis(s), b = 1 - a;
      const double off = side_sign(s) > 0 ? rect.hi[a] : rect.lo[a];
      const double span = 0.5 * (rect.hi[b] - rect.lo[b]);
      if (std::abs(uv[a] - off) < band && std::abs(uv[b]) < 0.75 * span) groups[s].push_back(p);
    }
  }
  return groups;
}

// Edge evidence along one side at offset `off`: for samples along the side, the strongest colour
// gradient across it within [-inward, +outward] px of the predicted line. Returns the median
// strength; `peaks` gets the plane points of the peaks that were found.
struct EdgeScan {
  double strength = 0.0;   // median peak gradient, grey levels per px (summed over channels)
  double support = 0.0;    // fraction of samples with a clear peak
  double spread_px = 1e9;  // median absolute deviation of the peaks from their median, px
  std::vector<Eigen::Vector2d> peaks;
};

EdgeScan scan_side(const PlaneView& view, const cv::Mat& gx, const cv::Mat& gy, cv::Point origin,
                   const PlaneRect& rect, int s, double off, double inward_px, double outward_px,
                   double m_per_px) {
  EdgeScan scan;
  const int a = side_axis(s), b = 1 - a;
  const double sign = side_sign(s);
  const double lo = rect.lo[b], hi = rect.hi[b];
  constexpr int kSamples = 24;
  std::vector<double> strengths;
  std::vector<cv::Point2f> peak_px;
  for (int i = 0; i < kSamples; ++i) {
    const double t = lo + (hi - lo) * (0.15 + 0.7 * (i + 0.5) / kSamples);
    double coord[2];
    coord[a] = off;
    coord[b] = t;
    const Eigen::Vector2d p = rect.point(coord[0], coord[1]);
    const Eigen::Vector2d q = p + 0.002 * sign * rect.axis(a);
    cv::Point2d uv, uv_out;
    if (!view.to_image(p, &uv) || !view.to_image(q, &uv_out)) continue;
    cv::Point2d n = uv_out - uv;
    const double len = std::hypot(n.x, n.y);
    if (len < 1e-9) continue;
    n *= 1.0 / len;
    // profile across the edge, 0.5 px steps
    constexpr double kStep = 0.5;
    const int k0 = -static_cast<int>(std::ceil(inward_px / kStep));
    const int k1 = static_cast<int>(std::ceil(outward_px / kStep));
    double best = -1.0;
    int best_k = 0;
    std::vector<double> prof(static_cast<std::size_t>(k1 - k0 + 1));
    for (int k = k0; k <= k1; ++k) {
      const double x = uv.x + k * kStep * n.x - origin.x, y = uv.y + k * kStep * n.y - origin.y;
      const cv::Vec3f dx = sample3(gx, x, y), dy = sample3(gy, x, y);
      double g = 0.0;
      for (int c = 0; c < 3; ++c) g += std::abs(dx[c] * n.x + dy[c] * n.y);
      prof[static_cast<std::size_t>(k - k0)] = g;
      if (g > best) {
        best = g;
        best_k = k;
      }
    }
    strengths.push_back(best);
    // a peak strictly inside the window: sub-sample parabola
    if (best_k == k0 || best_k == k1) continue;
    const double gm = prof[static_cast<std::size_t>(best_k - k0 - 1)];
    const double gp = prof[static_cast<std::size_t>(best_k - k0 + 1)];
    const double den = gm - 2.0 * best + gp;
    const double frac = den < 0.0 ? 0.5 * (gm - gp) / den : 0.0;
    const double d = (best_k + frac) * kStep;
    peak_px.emplace_back(static_cast<float>(uv.x + d * n.x), static_cast<float>(uv.y + d * n.y));
  }
  if (strengths.empty()) return scan;
  std::nth_element(strengths.begin(), strengths.begin() + strengths.size() / 2, strengths.end());
  scan.strength = strengths[strengths.size() / 2];
  scan.support = static_cast<double>(peak_px.size()) / kSamples;
  view.to_plane(peak_px, &scan.peaks);
  // how straight the peaks line up (a real edge) or scatter (texture)
  std::vector<double> at;
  for (const auto& q : scan.peaks) at.push_back((q - rect.c).dot(rect.axis(a)));
  if (at.size() >= 3) {
    std::nth_element(at.begin(), at.begin() + at.size() / 2, at.end());
    const double med = at[at.size() / 2];
    for (auto& o : at) o = std::abs(o - med);
    std::nth_element(at.begin(), at.begin() + at.size() / 2, at.end());
    scan.spread_px = at[at.size() / 2] / m_per_px;
  }
  return scan;
}

// Mean colour difference (summed over channels) between two lines parallel to side s, at
// offsets `off_a` and `off_b`, sampled along the side's central part of the smoothed image.
double band_difference(const PlaneView& view, const cv::Mat& smooth, cv::Point origin,
                       const PlaneRect& rect, int s, double off_a, double off_b) {
  const int a = side_axis(s), b = 1 - a;
  const double lo = rect.lo[b], hi = rect.hi[b];
  constexpr int kSamples = 16;
  double sum = 0.0;
  int n = 0;
  for (int i = 0; i < kSamples; ++i) {
    const double t = lo + (hi - lo) * (0.15 + 0.7 * (i + 0.5) / kSamples);
    double ca[2], cb[2];
    ca[a] = off_a;
    cb[a] = off_b;
    ca[b] = cb[b] = t;
    cv::Point2d ua, ub;
    if (!view.to_image(rect.point(ca[0], ca[1]), &ua) || !view.to_image(rect.point(cb[0], cb[1]), &ub)) continue;
    const int xa = cvRound(ua.x) - origin.x, ya = cvRound(ua.y) - origin.y;
    const int xb = cvRound(ub.x) - origin.x, yb = cvRound(ub.y) - origin.y;
    const cv::Rect in(0, 0, smooth.cols, smooth.rows);
    if (!in.contains({xa, ya}) || !in.contains({xb, yb})) continue;
    const cv::Vec3b pa = smooth.at<cv::Vec3b>(ya, xa), pb = smooth.at<cv::Vec3b>(yb, xb);
    for (int c = 0; c < 3; ++c) sum += std::abs(static_cast<double>(pa[c]) - pb[c]);
    ++n;
  }
  return n ? sum / n : 0.0;
}

// A parcel from one blob, or nothing.
struct BlobResult {
  bool ok = false;
  std::array<Eigen::Vector3d, 4> corners_W;
  double score = 0.0;
};

}  // namespace

MonoPlanePipeline::MonoPlanePipeline(MonoPlaneParams params) : params_(std::move(params)) {
  const auto& p = params_;
  if (p.camera.empty()) throw std::invalid_argument("mono_plane: camera must be named");
  if (p.adaptive_block < 3 || p.adaptive_block % 2 == 0)
    throw std::invalid_argument("mono_plane: adaptive_block must be odd and >= 3");
  if (p.gaussian_sigma < 0.0 || p.open_px < 0 || p.close_px < 0 || p.top_height < 0.0 ||
      p.min_side <= 0.0 || p.max_side <= p.min_side || p.edge_search_px <= 0.0 ||
      p.roi_x_max <= p.roi_x_min || p.roi_y_max <= p.roi_y_min)
    throw std::invalid_argument("mono_plane: parameter out of range");
}

PerceptionResult MonoPlanePipeline::run(const PerceptionInput& input) const {
  if (!input.calibration) throw std::invalid_argument("mono_plane: no calibration given");
  const auto t_start = Clock::now();
  const MonoPlaneParams& p = params_;
  PerceptionResult result;
  result.pipeline = name();
  const Frame* frame = input.frame(p.camera);
  if (!frame || frame->bgr.empty() || frame->bgr.type() != CV_8UC3) {
    result.flags.push_back("no_frame: " + p.camera);
    return result;
  }
  const cv::Mat& bgr = frame->bgr;
  const double z_top = input.table_z + p.top_height;
  PlaneView top{&frame->model, frame->X_WC, z_top};
  const PlaneView area{&frame->model, frame->X_WC, input.table_z + p.roi_height};
  const Eigen::Vector3d c_W = frame->X_WC.translation();
  if (c_W.z() <= z_top + 1e-3) {
    result.flags.push_back("camera_below_plane: " + p.camera);
    return result;
  }

  // work area in the image
  auto t0 = Clock::now();
  cv::Mat roi(bgr.size(), CV_8UC1, cv::Scalar(0));
  {
    std::vector<cv::Point> poly;
    const Eigen::Vector2d xy[4] = {{p.roi_x_min, p.roi_y_min},
                                   {p.roi_x_max, p.roi_y_min},
                                   {p.roi_x_max, p.roi_y_max},
                                   {p.roi_x_min, p.roi_y_max}};
    // edges subdivided so that distortion bends them as the image does
    for (int i = 0; i < 4; ++i) {
      for (int k = 0; k < 8; ++k) {
        const Eigen::Vector2d q = xy[i] + (xy[(i + 1) % 4] - xy[i]) * (k / 8.0);
        cv::Point2d uv;
        if (area.to_image(q, &uv)) poly.emplace_back(cvRound(uv.x), cvRound(uv.y));
      }
    }
    if (poly.size() < 3) {
      roi.setTo(255);
    } else {
      std::vector<cv::Point> hull;
      cv::convexHull(poly, hull);
      cv::fillConvexPoly(roi, hull, cv::Scalar(255));
    }
  }
  const cv::Rect roi_box = cv::boundingRect(roi) & cv::Rect(0, 0, bgr.cols, bgr.rows);
  if (roi_box.area() == 0) {
    result.flags.push_back("work_area_not_in_view: " + p.camera);
    return result;
  }

  // exposure on the raw image
  cv::Mat gray_raw;
  cv::cvtColor(bgr(roi_box), gray_raw, cv::COLOR_BGR2GRAY);
  const cv::Mat roi_c = roi(roi_box);
  {
    const auto h = histogram(gray_raw, roi_c);
    double n = 0.0, sum = 0.0, sat = 0.0;
    for (int i = 0; i < 256; ++i) {
      n += h[i];
      sum += i * h[i];
      if (i >= 250) sat += h[i];
    }
    const double mean = n > 0 ? sum / n : 0.0;
    if (mean < p.underexposed_mean) result.flags.push_back("underexposed");
    if (mean > p.overexposed_mean || (n > 0 && sat / n > p.saturated_fraction))
      result.flags.push_back("overexposed");
    if (!result.flags.empty()) {
      result.timings_ms["total"] = ms_since(t_start);
      return result;
    }
  }

  // gaussian filter (paper, eq. 1)
  cv::Mat smooth;
  if (p.gaussian_sigma > 0.0) {
    const int k = 2 * static_cast<int>(std::ceil(3.0 * p.gaussian_sigma)) + 1;
    cv::GaussianBlur(bgr(roi_box), smooth, cv::Size(k, k), p.gaussian_sigma);
  } else {
    smooth = bgr(roi_box).clone();
  }
  result.timings_ms["filter"] = ms_since(t0);

  // foreground channel and binarization
  t0 = Clock::now();
  cv::Mat channel;
  bool invert = false;  // kGray: parcels darker than the table
  if (p.channel == ForegroundChannel::kGray) {
    cv::cvtColor(smooth, channel, cv::COLOR_BGR2GRAY);
  } else {
    std::vector<cv::Mat> planes;
    cv::split(smooth, planes);
    float t[3];
    for (int c = 0; c < 3; ++c) t[c] = static_cast<float>(median_of(histogram(planes[c], roi_c)));
    const float lt = (t[0] + t[1] + t[2]) / 3.0f;
    const float shadow = static_cast<float>(p.shadow_weight);
    channel.create(smooth.size(), CV_8UC1);
    for (int y = 0; y < smooth.rows; ++y) {
      const cv::Vec3b* s = smooth.ptr<cv::Vec3b>(y);
      std::uint8_t* o = channel.ptr<std::uint8_t>(y);
      for (int x = 0; x < smooth.cols; ++x) {
        const float b = s[x][0], g = s[x][1], r = s[x][2];
        const float l = (b + g + r) / 3.0f;
        const float db = (b - l) - (t[0] - lt), dg = (g - l) - (t[1] - lt), dr = (r - l) - (t[2] - lt);
        const float chroma = std::sqrt(db * db + dg * dg + dr * dr);
        const float dl = l - lt;
        const float v = std::max(chroma, dl > 0.0f ? dl : -dl * shadow);
        o[x] = static_cast<std::uint8_t>(std::min(255.0f, v + 0.5f));
      }
    }
  }
  cv::Mat mask;
  const auto hist = histogram(channel, roi_c);
  int thr = otsu_threshold(hist);
  if (p.channel == ForegroundChannel::kGray) {
    // the table is the majority of the work area: the parcels are the other class
    double below = 0.0, total = 0.0;
    for (int i = 0; i < 256; ++i) {
      total += hist[i];
      if (i <= thr) below += hist[i];
    }
    invert = below < 0.5 * total;
    // the classes must differ by min_contrast from the table's level (the median)
    const int table_level = median_of(hist);
    thr = invert ? std::min(thr, table_level - static_cast<int>(p.min_contrast))
                 : std::max(thr, table_level + static_cast<int>(p.min_contrast));
  } else {
    thr = std::max(thr, static_cast<int>(p.min_contrast));
  }
  if (p.binarization == Binarization::kOtsu) {
    cv::threshold(channel, mask, thr, 255, invert ? cv::THRESH_BINARY_INV : cv::THRESH_BINARY);
  } else {
    cv::adaptiveThreshold(channel, mask, 255, cv::ADAPTIVE_THRESH_MEAN_C,
                          invert ? cv::THRESH_BINARY_INV : cv::THRESH_BINARY, p.adaptive_block,
                          invert ? p.adaptive_offset : -p.adaptive_offset);
    // and never below the global contrast floor
    cv::Mat floor_mask;
    if (p.channel == ForegroundChannel::kGray) {
      cv::threshold(channel, floor_mask, median_of(hist) - p.min_contrast, 255,
                    invert ? cv::THRESH_BINARY_INV : cv::THRESH_BINARY);
    } else {
      cv::threshold(channel, floor_mask, p.min_contrast, 255, cv::THRESH_BINARY);
    }
    mask &= floor_mask;
  }
  mask &= roi_c;
  result.timings_ms["binarize"] = ms_since(t0);

  // morphology: open removes speckle, close fills label, tape and texture gaps
  t0 = Clock::now();
  if (p.open_px > 1)
    cv::morphologyEx(mask, mask, cv::MORPH_OPEN,
                     cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(p.open_px, p.open_px)));
  if (p.close_px > 1)
    cv::morphologyEx(mask, mask, cv::MORPH_CLOSE,
                     cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(p.close_px, p.close_px)));
  // laplace edges: the blob's own boundary pixels (negative response inside the boundary)
  cv::Mat lap;
  // (zero outside the crop: a blob at its edge gets a closed boundary)
  cv::Laplacian(mask, lap, CV_16S, 1, 1.0, 0.0, cv::BORDER_CONSTANT);
  cv::Mat edges = lap < 0;
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(edges, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  result.timings_ms["morphology_contours"] = ms_since(t0);

  // image scale on the top plane (px per m), for size gates
  t0 = Clock::now();
  const double f_px = 0.5 * (frame->model.K(0, 0) + frame->model.K(1, 1));
  const double px_per_m = f_px / (c_W.z() - z_top);
  const double m_per_px = 1.0 / px_per_m;
  const double min_area_px = std::pow(p.min_side * px_per_m, 2) * 0.5;
  const Eigen::Vector2d nadir = c_W.head<2>();
  const double k_table_to_top = (c_W.z() - z_top) / (c_W.z() - input.table_z);

  // gradient images of the smoothed colour image (grey levels per px), computed once
  cv::Mat gx, gy;
  if (p.refine_top_face) {
    cv::Mat f32;
    // the raw image: two close edges of opposite sign (a narrow dark side face) would push the
    // peaks of a smoothed gradient apart
    bgr(roi_box).convertTo(f32, CV_32FC3);
    cv::Sobel(f32, gx, CV_32F, 1, 0, 3, 1.0 / 8.0);
    cv::Sobel(f32, gy, CV_32F, 0, 1, 3, 1.0 / 8.0);
  }

  // one blob (contour in roi_box pixels) -> top face
  const auto fit_blob = [&](const std::vector<cv::Point>& contour) -> BlobResult {
    BlobResult out;
    std::vector<cv::Point2f> px;
    px.reserve(contour.size());
    for (const auto& q : contour) px.emplace_back(static_cast<float>(q.x + roi_box.x),
                                                  static_cast<float>(q.y + roi_box.y));
    if (!p.refine_top_face) {
      // paper: the minimum-area rectangle in the image, its corners back-projected
      const cv::RotatedRect r = cv::minAreaRect(px);
      cv::Point2f pts[4];
      r.points(pts);
      std::vector<Eigen::Vector2d> xy;
      if (!top.to_plane(std::vector<cv::Point2f>(pts, pts + 4), &xy) || xy.size() != 4) return out;
      for (int i = 0; i < 4; ++i) out.corners_W[i] = Eigen::Vector3d(xy[i].x(), xy[i].y(), z_top);
      out.score = std::min(1.0, cv::contourArea(contour) / std::max(1.0, static_cast<double>(r.size.area())));
      out.ok = true;
      return out;
    }
    std::vector<Eigen::Vector2d> xy;
    if (!top.to_plane(px, &xy) || xy.size() < 8) return out;
    // minimum-area rectangle on the top plane (mm, float precision)
    std::vector<cv::Point2f> mm;
    mm.reserve(xy.size());
    for (const auto& q : xy) mm.emplace_back(static_cast<float>(q.x() * 1e3), static_cast<float>(q.y() * 1e3));
    const cv::RotatedRect r0 = cv::minAreaRect(mm);
    PlaneRect rect;
    rect.c = Eigen::Vector2d(r0.center.x, r0.center.y) * 1e-3;
    rect.theta = r0.angle * kPi / 180.0;
    rect.lo[0] = -0.5e-3 * r0.size.width;
    rect.hi[0] = 0.5e-3 * r0.size.width;
    rect.lo[1] = -0.5e-3 * r0.size.height;
    rect.hi[1] = 0.5e-3 * r0.size.height;
    // silhouette sides: one orientation, four offsets
    for (int it = 0; it < 2; ++it) {
      if (!fit_rect(group_by_side(xy, rect, 2.0 * m_per_px), &rect)) return out;
    }
    // sides facing the nadir show the box's side face: the silhouette's side there is the
    // bottom edge; the top edge lies further from the nadir (homothety of ratio k)
    PlaneRect face = rect;
    std::array<std::vector<Eigen::Vector2d>, 4> groups;
    double score = 0.0;
    for (int s = 0; s < 4; ++s) {
      const int a = side_axis(s);
      const double sign = side_sign(s);
      const double n_a = (nadir - rect.c).dot(rect.axis(a));
      const double off = sign > 0 ? rect.hi[a] : rect.lo[a];
      const bool near = sign * (n_a - off) > 0.0;  // nadir beyond this side
      const double off_b = near ? n_a + (off - n_a) / k_table_to_top : off;
      const double width_px = std::abs(off_b - off) * px_per_m;
      EdgeScan chosen;
      double chosen_off = off;
      const double r = p.edge_search_px;
      if (near && width_px > 0.5 && width_px < 2.0 * r) {
        // too narrow to resolve two edges: a side face shows as a band whose colour differs
        // from the face just inside it
        const double mid = 0.5 * (off + off_b);
        const double inner = off_b - sign * 3.0 * m_per_px;
        const bool side_face = band_difference(top, smooth, roi_box.tl(), rect, s, mid, inner) > 20.0;
        if (side_face) {
          // the two edges are too close to snap to either (their gradients interfere): the top
          // edge is the homothety of the silhouette's edge (contour pixels lie half a pixel
          // inside the boundary)
          const double outer = off + sign * 0.5 * m_per_px;
          chosen_off = n_a + (outer - n_a) / k_table_to_top;
          chosen.support = 1.0;
          for (int i = 0; i < 12; ++i) {
            const int b = 1 - a;
            const double t = face.lo[b] + (face.hi[b] - face.lo[b]) * (0.2 + 0.6 * i / 11.0);
            double coord[2];
            coord[a] = chosen_off;
            coord[b] = t;
            chosen.peaks.push_back(face.point(coord[0], coord[1]));
          }
        } else {
          chosen = scan_side(top, gx, gy, roi_box.tl(), rect, s, off, 1.0, 1.0, m_per_px);
        }
      } else if (near && width_px >= 2.0 * r) {
        // top edge at B (inside the silhouette) if it shows; else the side face was not
        // segmented and the silhouette's side is the top edge
        const EdgeScan at_b = scan_side(top, gx, gy, roi_box.tl(), rect, s, off_b, r, 0.5 * width_px, m_per_px);
        const EdgeScan at_a = scan_side(top, gx, gy, roi_box.tl(), rect, s, off, 0.5 * width_px, r, m_per_px);
        if (at_b.strength >= 0.5 * at_a.strength && at_b.support >= 0.6 && at_b.spread_px < 0.75) {
          chosen = at_b;
          chosen_off = off_b;
        } else {
          chosen = at_a;
        }
      } else {
        chosen = scan_side(top, gx, gy, roi_box.tl(), rect, s, off, r, r, m_per_px);
      }
      (sign > 0 ? face.hi : face.lo)[a] = chosen_off;
      groups[s] = chosen.peaks;
      score += 0.25 * chosen.support;
    }
    // final fit to the edge peaks (sides without peaks keep their predicted offsets)
    PlaneRect fitted = face;
    if (!fit_rect(groups, &fitted)) fitted = face;
    // reject peaks far from their side and refit once
    std::array<std::vector<Eigen::Vector2d>, 4> inliers;
    for (int s = 0; s < 4; ++s) {
      const int a = side_axis(s);
      const double off = side_sign(s) > 0 ? fitted.hi[a] : fitted.lo[a];
      for (const auto& q : groups[s])
        if (std::abs((q - fitted.c).dot(fitted.axis(a)) - off) < 1.5 * m_per_px) inliers[s].push_back(q);
    }
    if (!fit_rect(inliers, &fitted)) fitted = face;
    const auto c2 = fitted.corners();
    for (int i = 0; i < 4; ++i) out.corners_W[i] = Eigen::Vector3d(c2[i].x(), c2[i].y(), z_top);
    out.score = score;
    out.ok = true;
    return out;
  };

  // a blob cut by the work area's edge (or the image's) is a parcel only partly seen: its face
  // cannot be measured, and splitting it would pass a piece of it (its label, say) for a parcel
  cv::Mat inside;
  cv::erode(roi_c, inside, cv::Mat(), cv::Point(-1, -1), 2, cv::BORDER_CONSTANT, cv::Scalar(0));
  int clipped = 0;
  // blobs: accept rectangular ones, split the others once
  std::vector<std::vector<cv::Point>> blobs;
  for (auto& c : contours) {
    const double area = cv::contourArea(c);
    if (area < min_area_px) continue;
    if (std::any_of(c.begin(), c.end(), [&](const cv::Point& q) { return inside.at<std::uint8_t>(q) == 0; })) {
      ++clipped;
      continue;
    }
    const cv::RotatedRect r = cv::minAreaRect(c);
    const double rectangularity = area / std::max(1.0, static_cast<double>(r.size.area()));
    const double long_side = std::max(r.size.width, r.size.height) * m_per_px;
    const bool suspicious = rectangularity < p.min_rectangularity || long_side > p.max_side;
    if (!suspicious || !p.split_touching) {
      blobs.push_back(std::move(c));
      continue;
    }
    // distance transform peaks as markers, watershed on the colour image inside the blob
    const cv::Rect box = cv::boundingRect(c) & cv::Rect(0, 0, mask.cols, mask.rows);
    cv::Mat blob(box.size(), CV_8UC1, cv::Scalar(0));
    cv::drawContours(blob, std::vector<std::vector<cv::Point>>{c}, 0, cv::Scalar(255), cv::FILLED,
                     cv::LINE_8, cv::noArray(), 0, -box.tl());
    cv::Mat dist;
    cv::distanceTransform(blob, dist, cv::DIST_L2, 3);
    double dmax = 0.0;
    cv::minMaxLoc(dist, nullptr, &dmax);
    cv::Mat seeds = dist > 0.6 * dmax;
    cv::Mat markers;
    const int n = cv::connectedComponents(seeds, markers, 8, CV_32S);
    if (n <= 2) {  // one seed: not two parcels
      blobs.push_back(std::move(c));
      continue;
    }
    markers.setTo(n, blob == 0);  // background marker
    cv::Mat crop = smooth(box).clone();
    cv::watershed(crop, markers);
    for (int label = 1; label < n; ++label) {
      cv::Mat part = markers == label;
      std::vector<std::vector<cv::Point>> pc;
      cv::findContours(part, pc, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE, box.tl());
      for (auto& q : pc)
        if (cv::contourArea(q) >= min_area_px) blobs.push_back(std::move(q));
    }
  }

  for (const auto& c : blobs) {
    const double area = cv::contourArea(c);
    const cv::RotatedRect r = cv::minAreaRect(c);
    if (area / std::max(1.0, static_cast<double>(r.size.area())) < p.min_rectangularity) continue;
    const BlobResult b = fit_blob(c);
    if (!b.ok) continue;
    ParcelDetection det;
    try {
      det = detection_from_corners(b.corners_W, c_W);
    } catch (const std::invalid_argument&) {
      continue;
    }
    if (det.size.y() < p.min_side || det.size.x() > p.max_side) continue;
    det.size.z() = p.top_height;
    det.score = std::clamp(b.score, 0.0, 1.0);
    det.camera = p.camera;
    for (const auto& q : det.corners_W) {
      cv::Point2d uv;
      if (project(frame->model, frame->X_WC, q, &uv))
        det.outline_px.emplace_back(static_cast<float>(uv.x), static_cast<float>(uv.y));
    }
    det.range = (frame->X_WC.inverse() * det.X_WP.translation()).z();
    result.parcels.push_back(std::move(det));
  }
  result.timings_ms["fit"] = ms_since(t0);
  if (clipped > 0)
    result.flags.push_back("clipped_by_work_area: " + std::to_string(clipped) +
                           " blob(s) cut by the edge of the work area (roi_*) or of the image: widen the work area");
  if (result.parcels.empty() && clipped == 0) result.flags.push_back("empty_scene");
  result.timings_ms["total"] = ms_since(t_start);
  return result;
}

}  // namespace twinpick::perception
