#include "perception/stereo_quad.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <optional>
#include <opencv2/imgproc.hpp>

#include "perception/grasp.h"
#include "perception/line_fit.h"
#include "perception/regions.h"
#include "perception/stereo.h"
#include "perception/tape.h"

namespace twinpick::perception {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

constexpr double kPi = 3.14159265358979323846;
// px: a cell whose offset lies further than this (or 3 median residuals) from the first fitted
// offset field is left out of the second fit
constexpr double kCellOutlierPx = 0.5;
// px: a face whose corners lie at most this far off the offset field fitted to its pixels takes
// its corners' depths from the field
constexpr double kMaxRefitPx = 2.0;
// m above the table: the highest face the guided match looks for
constexpr double kMaxStackHeight = 0.6;

// Harris corners: local maxima (5x5) of the response above quality * max. They only vouch for
// a quadrilateral's vertices (within corner_radius_px), so they are found at half resolution.
std::vector<cv::Point2f> harris_corners(const cv::Mat& gray, const StereoQuadParams& p) {
  cv::Mat half, response;
  cv::pyrDown(gray, half);
  cv::cornerHarris(half, response, std::max(2, p.harris_block / 2 + 1), 3, p.harris_k);
  double max_r = 0.0;
  cv::minMaxLoc(response, nullptr, &max_r);
  std::vector<cv::Point2f> corners;
  if (max_r <= 0.0) return corners;
  cv::Mat dilated;
  cv::dilate(response, dilated, cv::Mat::ones(3, 3, CV_8U));
  const float threshold = static_cast<float>(p.harris_quality * max_r);
  for (int y = 0; y < response.rows; ++y) {
    const float* r = response.ptr<float>(y);
    const float* d = dilated.ptr<float>(y);
    for (int x = 0; x < response.cols; ++x) {
      if (r[x] > threshold && r[x] >= d[x])
        corners.emplace_back(2.0f * x + 0.5f, 2.0f * y + 0.5f);
    }
  }
  return corners;
}

// bilinear sample of a single-channel image of T (0 outside)
template <class T>
float sample(const cv::Mat& img, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= img.cols || y0 + 1 >= img.rows) return 0.0f;
  const double fx = x - x0, fy = y - y0;
  const T* r0 = img.ptr<T>(y0);
  const T* r1 = img.ptr<T>(y0 + 1);
  return static_cast<float>((1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x0 + 1]) +
                            fy * ((1 - fx) * r1[x0] + fx * r1[x0 + 1]));
}

// clockwise in the image (y down), starting at the top-most vertex
std::array<cv::Point2d, 4> order_quad(const std::vector<cv::Point>& poly) {
  cv::Point2d c(0, 0);
  for (const auto& p : poly) c += cv::Point2d(p.x, p.y) * 0.25;
  std::array<cv::Point2d, 4> q;
  for (int i = 0; i < 4; ++i) q[i] = cv::Point2d(poly[i].x, poly[i].y);
  std::sort(q.begin(), q.end(), [&](const cv::Point2d& a, const cv::Point2d& b) {
    return std::atan2(a.y - c.y, a.x - c.x) < std::atan2(b.y - c.y, b.x - c.x);
  });
  int top = 0;
  for (int i = 1; i < 4; ++i)
    if (q[i].y < q[top].y) top = i;
  std::rotate(q.begin(), q.begin() + top, q.end());
  return q;
}

// intersection of two lines given as (vx, vy, x0, y0); false if nearly parallel
bool intersect(const cv::Vec4f& l1, const cv::Vec4f& l2, cv::Point2d* out) {
  const double det = l1[0] * (-l2[1]) - l1[1] * (-l2[0]);
  if (std::abs(det) < 1e-6) return false;
  const double rx = l2[2] - l1[2], ry = l2[3] - l1[3];
  const double s = (rx * (-l2[1]) - ry * (-l2[0])) / det;
  *out = cv::Point2d(l1[2] + s * l1[0], l1[3] + s * l1[1]);
  return true;
}

double distance_to_segment(const cv::Point2d& p, const cv::Point2d& a, const cv::Point2d& b,
                           double* u) {
  const cv::Point2d d = b - a;
  const double len2 = d.dot(d);
  *u = len2 > 0 ? std::clamp((p - a).dot(d) / len2, 0.0, 1.0) : 0.0;
  const cv::Point2d q = a + d * *u;
  return std::hypot(p.x - q.x, p.y - q.y);
}

// the polygon's sides re-fitted to the region's chain-code contour (approxPolyDP's chords may
// lie several pixels off the boundary), vertices from adjacent sides' intersections
bool fit_sides(const std::vector<cv::Point>& contour, std::array<cv::Point2d, 4>* quad) {
  std::array<std::vector<cv::Point2f>, 4> side_pts;
  for (const auto& pt : contour) {
    const cv::Point2d p(pt.x, pt.y);
    int best = -1;
    double best_d = 4.0, best_u = 0.0;
    for (int s = 0; s < 4; ++s) {
      double u = 0.0;
      const double d = distance_to_segment(p, (*quad)[s], (*quad)[(s + 1) % 4], &u);
      if (d < best_d) {
        best_d = d;
        best = s;
        best_u = u;
      }
    }
    if (best >= 0 && best_u > 0.1 && best_u < 0.9) side_pts[best].emplace_back(pt);
  }
  std::array<cv::Vec4f, 4> lines;
  for (int s = 0; s < 4; ++s) {
    if (side_pts[s].size() < 5) return false;
    lines[s] = fit_line_huber(side_pts[s]);
  }
  std::array<cv::Point2d, 4> out;
  for (int i = 0; i < 4; ++i) {
    if (!intersect(lines[(i + 3) % 4], lines[i], &out[i])) return false;
    if (std::hypot(out[i].x - (*quad)[i].x, out[i].y - (*quad)[i].y) > 15.0) return false;
  }
  *quad = out;
  return true;
}

// white labels (and their QR modules) on a face close edges inside it, and a label near the
// face's border merges with it: paint each label with the colour around it first
void paint_labels(cv::Mat* bgr) {
  std::vector<cv::Mat> ch;
  cv::split(*bgr, ch);
  cv::Mat lo = cv::min(cv::min(ch[0], ch[1]), ch[2]);
  cv::Mat hi = cv::max(cv::max(ch[0], ch[1]), ch[2]);
  cv::Mat white = (lo > 175) & ((hi - lo) < 45);
  const cv::Rect white_box = cv::boundingRect(white);
  if (white_box.empty()) return;
  // the closing (radius 4 + 4) and the rings below (box + 8) stay within 16 px of the white
  // pixels: work in that window only, the rest of the image has no blobs
  const cv::Rect image_rect(0, 0, bgr->cols, bgr->rows);
  const cv::Rect window = (white_box + cv::Point(-16, -16) + cv::Size(32, 32)) & image_rect;
  cv::Mat blobs;
  cv::morphologyEx(white(window), blobs, cv::MORPH_CLOSE,
                   cv::getStructuringElement(cv::MORPH_ELLIPSE, {9, 9}));
  cv::Mat labels, stats, centroids;  // in window coordinates
  const int n = cv::connectedComponentsWithStats(blobs, labels, stats, centroids, 8, CV_32S);
  const double max_area = 0.02 * bgr->total();
  for (int i = 1; i < n; ++i) {
    const int area = stats.at<int>(i, cv::CC_STAT_AREA);
    if (area < 150 || area > max_area) continue;
    const cv::Rect box(window.x + stats.at<int>(i, cv::CC_STAT_LEFT),
                       window.y + stats.at<int>(i, cv::CC_STAT_TOP),
                       stats.at<int>(i, cv::CC_STAT_WIDTH), stats.at<int>(i, cv::CC_STAT_HEIGHT));
    const cv::Rect roi = (box + cv::Point(-8, -8) + cv::Size(16, 16)) & image_rect;
    cv::Mat blob = labels(roi - window.tl()) == i;
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(blob.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
    if (contours.empty()) continue;
    const cv::RotatedRect rect = cv::minAreaRect(contours[0]);
    if (area < 0.7 * rect.size.area()) continue;  // not a square label
    cv::Mat inner, outer;
    cv::dilate(blob, inner, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
    cv::dilate(inner, outer, cv::getStructuringElement(cv::MORPH_ELLIPSE, {9, 9}));
    const cv::Mat ring = outer & ~inner;
    cv::Mat patch = (*bgr)(roi);
    std::array<std::vector<unsigned char>, 3> values;
    for (int y = 0; y < roi.height; ++y)
      for (int x = 0; x < roi.width; ++x)
        if (ring.at<unsigned char>(y, x))
          for (int k = 0; k < 3; ++k) values[k].push_back(patch.at<cv::Vec3b>(y, x)[k]);
    if (values[0].empty()) continue;
    cv::Vec3b colour;
    for (int k = 0; k < 3; ++k) {
      std::nth_element(values[k].begin(), values[k].begin() + values[k].size() / 2, values[k].end());
      colour[k] = values[k][values[k].size() / 2];
    }
    patch.setTo(colour, inner);
  }
}

// gradient magnitude, the largest over the colour channels of |(Sobel x, Sobel y)| (3x3,
// border reflected as cv::Sobel does), computed in tiles when the sub-pixel refinement first
// reads them: only pixels along the sides of a few quads are needed. The integer Sobel sums and
// their squares are exact in float, so each value equals cv::magnitude of cv::Sobel's CV_32F
// images of the whole channel.
class GradientTiles {
 public:
  explicit GradientTiles(const std::vector<cv::Mat>& channels)
      : channels_(channels),
        grad_(channels.front().size(), CV_32F),
        tiles_x_((grad_.cols + kTile - 1) / kTile),
        tiles_y_((grad_.rows + kTile - 1) / kTile),
        done_(static_cast<std::size_t>(tiles_x_) * tiles_y_, 0) {}

  // makes the pixels of `rect` (clipped to the image) valid in image()
  void require(const cv::Rect& rect) {
    const cv::Rect r = rect & cv::Rect(0, 0, grad_.cols, grad_.rows);
    if (r.empty()) return;
    for (int ty = r.y / kTile; ty <= (r.br().y - 1) / kTile; ++ty) {
      for (int tx = r.x / kTile; tx <= (r.br().x - 1) / kTile; ++tx) {
        unsigned char& done = done_[static_cast<std::size_t>(ty) * tiles_x_ + tx];
        if (done) continue;
        compute(cv::Rect(tx * kTile, ty * kTile, kTile, kTile) &
                cv::Rect(0, 0, grad_.cols, grad_.rows));
        done = 1;
      }
    }
  }
  const cv::Mat& image() const { return grad_; }  // CV_32F, valid where required

 private:
  static constexpr int kTile = 16;  // px

  // cv::BORDER_REFLECT_101
  static int reflect(int i, int n) {
    if (n == 1) return 0;
    return i < 0 ? -i : (i >= n ? 2 * n - 2 - i : i);
  }

  // the largest squared gradient over the channels (sqrt is monotonic: its root is the largest
  // magnitude), columns [x0, x1) of row y, into sq
  void squares(int y, int x0, int x1, int* sq) const {
    const int w = grad_.cols, h = grad_.rows;
    const int ya = reflect(y - 1, h), yb = reflect(y + 1, h);
    std::fill(sq, sq + (x1 - x0), 0);
    for (const cv::Mat& ch : channels_) {
      const unsigned char* r0 = ch.ptr<unsigned char>(ya);
      const unsigned char* r1 = ch.ptr<unsigned char>(y);
      const unsigned char* r2 = ch.ptr<unsigned char>(yb);
      const auto one = [&](int x, int xa, int xb) {
        const int gx = (r0[xb] + 2 * r1[xb] + r2[xb]) - (r0[xa] + 2 * r1[xa] + r2[xa]);
        const int gy = (r2[xa] + 2 * r2[x] + r2[xb]) - (r0[xa] + 2 * r0[x] + r0[xb]);
        return gx * gx + gy * gy;
      };
      // the image's first and last columns reflect; the rest reads both neighbours directly
      const int inner0 = std::max(x0, 1), inner1 = std::min(x1, w - 1);
      for (int x = x0; x < std::min(x1, inner0); ++x)
        sq[x - x0] = std::max(sq[x - x0], one(x, reflect(x - 1, w), reflect(x + 1, w)));
      for (int x = inner0; x < inner1; ++x) sq[x - x0] = std::max(sq[x - x0], one(x, x - 1, x + 1));
      for (int x = std::max(inner1, x0); x < x1; ++x)
        sq[x - x0] = std::max(sq[x - x0], one(x, reflect(x - 1, w), reflect(x + 1, w)));
    }
  }

  void compute(const cv::Rect& tile) {
    int sq[kTile];
    for (int y = tile.y; y < tile.br().y; ++y) {
      squares(y, tile.x, tile.br().x, sq);
      float* out = grad_.ptr<float>(y);
      for (int x = tile.x; x < tile.br().x; ++x)
        out[x] = std::sqrt(static_cast<float>(sq[x - tile.x]));
    }
  }

  const std::vector<cv::Mat>& channels_;
  cv::Mat grad_;
  int tiles_x_, tiles_y_;
  std::vector<unsigned char> done_;  // tiles_y_ x tiles_x_
};

// sub-pixel vertices: along each side, the gradient-magnitude maximum across the side (parabola
// through the peak), a robust line through those points, adjacent lines intersected
bool refine_quad(GradientTiles* tiles, std::array<cv::Point2d, 4>* quad) {
  const cv::Mat& grad = tiles->image();
  std::array<cv::Vec4f, 4> lines;
  for (int s = 0; s < 4; ++s) {
    const cv::Point2d a = (*quad)[s], b = (*quad)[(s + 1) % 4];
    const cv::Point2d d = b - a;
    const double len = std::hypot(d.x, d.y);
    if (len < 8.0) return false;
    const cv::Point2d t = d / len, n(-t.y, t.x);
    std::vector<cv::Point2f> pts;
    const int samples = std::max(6, static_cast<int>(len / 2.0));
    for (int i = 0; i <= samples; ++i) {
      const double u = 0.12 + 0.76 * i / samples;  // keep clear of the corners
      const cv::Point2d p = a + d * u;
      constexpr int kHalf = 10;  // search +-5 px across the side in half-pixel steps
      {
        // the samples' pixels, and the pixel right of and below each
        const cv::Point2d e = n * (kHalf * 0.5);
        const int x0 = static_cast<int>(std::floor(std::min(p.x - e.x, p.x + e.x)));
        const int y0 = static_cast<int>(std::floor(std::min(p.y - e.y, p.y + e.y)));
        const int x1 = static_cast<int>(std::floor(std::max(p.x - e.x, p.x + e.x))) + 2;
        const int y1 = static_cast<int>(std::floor(std::max(p.y - e.y, p.y + e.y))) + 2;
        tiles->require(cv::Rect(x0 - 1, y0 - 1, x1 - x0 + 2, y1 - y0 + 2));
      }
      float v[2 * kHalf + 1];
      float v_max = 0.0f;
      for (int k = -kHalf; k <= kHalf; ++k) {
        v[k + kHalf] = sample<float>(grad, p.x + n.x * k * 0.5, p.y + n.y * k * 0.5);
        v_max = std::max(v_max, v[k + kHalf]);
      }
      // the side's edge is the nearest strong local maximum (a neighbouring face or a shadow
      // may give a stronger edge a few pixels away)
      int best_k = kHalf + 1;
      for (int k = -kHalf + 1; k < kHalf; ++k) {
        const float c = v[k + kHalf];
        if (c >= 0.12f * v_max && c > v[k + kHalf - 1] && c >= v[k + kHalf + 1] &&
            std::abs(k) < std::abs(best_k))
          best_k = k;
      }
      if (best_k > kHalf || v_max <= 0.0f) continue;
      const double l = v[best_k + kHalf - 1], c = v[best_k + kHalf], r = v[best_k + kHalf + 1];
      const double den = l - 2 * c + r;
      const double off = den < 0 ? 0.5 * (l - r) / den : 0.0;
      const double k = (best_k + off) * 0.5;
      pts.emplace_back(static_cast<float>(p.x + n.x * k), static_cast<float>(p.y + n.y * k));
    }
    if (pts.size() < 5 || pts.size() * 2 < static_cast<std::size_t>(samples)) {
      return false;
    }
    lines[s] = fit_line_huber(pts);
  }
  std::array<cv::Point2d, 4> out;
  for (int i = 0; i < 4; ++i) {
    // vertex i is where side i-1 and side i meet
    if (!intersect(lines[(i + 3) % 4], lines[i], &out[i])) return false;
    if (std::hypot(out[i].x - (*quad)[i].x, out[i].y - (*quad)[i].y) > 6.0) {
      return false;
    }
  }
  *quad = out;
  return true;
}

// p strictly inside the convex quad (corners in order, either turning sense)
bool inside(const std::array<cv::Point2d, 4>& quad, const cv::Point2d& p) {
  int sign = 0;
  for (int k = 0; k < 4; ++k) {
    const double c = (quad[(k + 1) % 4] - quad[k]).cross(p - quad[k]);
    if (c == 0.0) return false;
    const int s = c > 0 ? 1 : -1;
    if (sign != 0 && s != sign) return false;
    sign = s;
  }
  return true;
}

cv::Point2d centroid(const std::array<cv::Point2d, 4>& q) {
  return (q[0] + q[1] + q[2] + q[3]) * 0.25;
}

// One rectified view as the quad search and the guided match read it: the smoothed colour
// channels (labels painted), their luminance, and the gradient tiles over the channels.
struct QuadView {
  cv::Mat smooth;                 // CV_8UC3 or CV_8UC1
  std::vector<cv::Mat> channels;  // of smooth
  cv::Mat luminance;              // CV_8UC1
  cv::Mat texture;                // CV_8UC1 luminance of the image as given (labels unpainted,
                                  // lightly smoothed): what the guided match and the plane
                                  // checks sample (empty when neither runs)
  std::unique_ptr<GradientTiles> grad;
};

void prepare_view(const cv::Mat& image, const StereoQuadParams& p, bool texture, QuadView* v) {
  CV_Assert(image.type() == CV_8UC1 || image.type() == CV_8UC3);
  // brown cardboard and a grey table have nearly the same grey level: the operators run on every
  // colour channel, and their answers are combined (edges OR-ed, responses and gradients max-ed)
  // (blurred into a new image: in place, GaussianBlur would copy its input first)
  if (p.paint_labels && image.channels() == 3) {
    cv::Mat painted = image.clone();
    paint_labels(&painted);
    cv::GaussianBlur(painted, v->smooth, cv::Size(0, 0), p.blur_sigma);
  } else {
    cv::GaussianBlur(image, v->smooth, cv::Size(0, 0), p.blur_sigma);
  }
  cv::split(v->smooth, v->channels);
  if (v->smooth.channels() == 3) {
    cv::cvtColor(v->smooth, v->luminance, cv::COLOR_BGR2GRAY);
  } else {
    v->luminance = v->smooth;
  }
  if (texture) {
    cv::Mat grey;
    if (image.channels() == 3) {
      cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
    } else {
      grey = image;
    }
    cv::GaussianBlur(grey, v->texture, cv::Size(0, 0), 1.0);
  }
  v->grad = std::make_unique<GradientTiles>(v->channels);
}

std::vector<ImageQuad> find_quads(QuadView* view, const StereoQuadParams& p) {
  const std::vector<cv::Mat>& channels = view->channels;
  const cv::Mat& smooth = view->smooth;
  const cv::Mat& gray = channels[0];
  cv::Mat edges;
  for (const cv::Mat& ch : channels) {
    cv::Mat e;
    cv::Canny(ch, e, p.canny_low, p.canny_high, 3, true);
    edges = edges.empty() ? e : (edges | e);
  }
  GradientTiles& grad = *view->grad;
  // Harris on the luminance and on the blue channel (where cardboard and the grey table differ)
  std::vector<cv::Point2f> corners;
  {
    corners = harris_corners(view->luminance, p);
    if (smooth.channels() == 3) {
      const auto blue = harris_corners(channels[0], p);
      corners.insert(corners.end(), blue.begin(), blue.end());
    }
  }
  // close one-pixel gaps; the regions the edges enclose are the candidate faces
  cv::dilate(edges, edges, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
  // (4-neighbour regions, labelled as runs of pixels: most of the image is free space)
  const RunRegions regions(edges == 0);

  const double max_area = p.max_area_fraction * gray.total();
  std::vector<ImageQuad> quads;
  // a region (its mask over roi) as a face: adds its quad to quads when it is one
  const auto try_region = [&](const cv::Mat& mask, const cv::Rect& roi, int area) {
    // 8-neighbour border following of the region: its chain-code contour
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE, roi.tl());
    if (contours.empty()) return false;
    const auto& contour = *std::max_element(
        contours.begin(), contours.end(),
        [](const auto& a, const auto& b) { return a.size() < b.size(); });
    std::vector<cv::Point> hull, poly;
    cv::convexHull(contour, hull);
    cv::approxPolyDP(hull, poly, 0.03 * cv::arcLength(hull, true), true);
    if (!cv::isContourConvex(poly)) return false;
    // the candidate quadrilaterals, each with its fill (region area inside it / its area)
    struct Candidate {
      std::vector<cv::Point> corners;
      double area, fill;
    };
    std::vector<Candidate> candidates;
    if (poly.size() == 4) {
      const double quad_area = cv::contourArea(poly);
      candidates.push_back({poly, quad_area, cv::contourArea(contour) / std::max(1.0, quad_area)});
    } else if (p.corner_subsets && (poly.size() == 5 || poly.size() == 6)) {
      // a face joined through a gap in its edges to a sliver of what lies beside it: the region
      // is a face plus a little more. Every 4 of the outline's corners, the largest first, whose
      // quad the region fills and which holds most of the region.
      const int n = static_cast<int>(poly.size());
      const cv::Mat region = mask != 0;
      cv::Mat quad_mask(region.size(), CV_8U);
      for (int skip_a = 0; skip_a < n; ++skip_a) {
        for (int skip_b = skip_a + 1; skip_b < n; ++skip_b) {
          if (n == 5 && skip_b != skip_a + 1) continue;  // one vertex dropped (skip_a)
          std::vector<cv::Point> quad;
          for (int k = 0; k < n; ++k)
            if (k != skip_a && (n == 5 || k != skip_b)) quad.push_back(poly[k]);
          const double quad_area = cv::contourArea(quad);
          if (quad_area < p.min_area_px) continue;
          quad_mask.setTo(0);
          std::vector<cv::Point> local;
          for (const auto& v : quad) local.push_back(v - roi.tl());
          cv::fillConvexPoly(quad_mask, local, 255);
          const double in = cv::countNonZero(quad_mask & region);
          if (in < 0.6 * area) continue;
          candidates.push_back({quad, quad_area, in / quad_area});
        }
      }
      std::sort(candidates.begin(), candidates.end(),
                [](const Candidate& x, const Candidate& y) { return x.area > y.area; });
    }
    for (const Candidate& candidate : candidates) {
      if (candidate.fill < p.fill_ratio) continue;
      ImageQuad q;
      q.corners = order_quad(candidate.corners);
      if (!fit_sides(contour, &q.corners)) continue;
      q.area = candidate.area;
      q.fill = candidate.fill;
      for (const auto& v : q.corners) {
        for (const auto& c : corners) {
          if (std::hypot(c.x - v.x, c.y - v.y) <= p.corner_radius_px) {
            ++q.corner_support;
            break;
          }
        }
      }
      if (q.corner_support < p.min_corner_vertices) continue;
      // the region lies inside the dilated edges; its vertices are inset by ~1.5 px. Refine onto
      // the gradient maxima, or (paper mode) push each vertex out by the dilation.
      if (p.subpixel) {
        if (!refine_quad(&grad, &q.corners)) continue;
      } else {
        const cv::Point2d c = centroid(q.corners);
        for (auto& v : q.corners) {
          const cv::Point2d d = v - c;
          v += d * (1.5 / std::max(1.0, std::hypot(d.x, d.y)));
        }
      }
      quads.push_back(q);
      return true;
    }
    return false;
  };
  const cv::Mat disc = p.neck_px > 0 ? cv::getStructuringElement(cv::MORPH_ELLIPSE,
                                                                  {2 * p.neck_px + 1, 2 * p.neck_px + 1})
                                     : cv::Mat();  // (the neck split's opening)
  for (int i = 1; i < regions.count(); ++i) {
    const int area = regions.area(i);
    if (area < p.min_area_px || area > max_area) continue;
    const cv::Rect& box = regions.box(i);
    // touching the image border: not a closed face
    if (box.x <= 1 || box.y <= 1 || box.br().x >= gray.cols - 1 || box.br().y >= gray.rows - 1)
      continue;
    const cv::Rect roi = box + cv::Point(-1, -1) + cv::Size(2, 2);
    const cv::Mat mask = regions.mask(i, roi);
    if (try_region(mask, roi, area) || p.neck_px <= 0) continue;
    // a face joined to what lies beside it through a gap in its edges, a neck narrower than
    // 2 * neck_px: each piece an opening of the region leaves, grown back inside the region
    cv::Mat core, pieces;
    cv::erode(mask, core, disc);
    const int n_pieces = cv::connectedComponents(core, pieces, 8, CV_32S);
    if (n_pieces < 3) continue;  // one piece (or none): no neck
    for (int k = 1; k < n_pieces; ++k) {
      cv::Mat piece;
      cv::dilate(pieces == k, piece, disc);
      piece &= mask;
      const int piece_area = cv::countNonZero(piece);
      if (piece_area >= p.min_area_px) try_region(piece, roi, piece_area);
    }
  }
  // a quad inside another (a label on a face, the face between tape edges) is not a face
  std::vector<ImageQuad> out;
  for (std::size_t i = 0; i < quads.size(); ++i) {
    bool nested = false;
    for (std::size_t j = 0; j < quads.size() && !nested; ++j) {
      nested = j != i && quads[j].area > quads[i].area && inside(quads[j].corners, centroid(quads[i].corners));
    }
    if (!nested) out.push_back(quads[i]);
  }
  return out;
}

// Disparity of a plane in a rectified pair. The plane n_W . X = n_W . p_W is n_R . X_R = c in the
// rectified left frame (n_R = R^T n_W, c = n_W . (p_W - t), X_WR = (R, t)). A point of it seen at
// left rectified pixel (u, v) has disparity d = b g(u, v) / c, with g = n_R . (u - cx, v - cy, f);
// seen at right pixel (u_r, v), where u = u_r + d, it has d = b g(u_r, v) / (c - b n_R.x). The
// "denominator" is c or c - b n_R.x; planes of one normal differ in it only.
struct PlaneDisparity {
  const RectifiedStereo& rig;
  Eigen::Vector3d n_R;
  explicit PlaneDisparity(const RectifiedStereo& r, const Eigen::Vector3d& n_W = Eigen::Vector3d::UnitZ())
      : rig(r), n_R(r.X_WR.linear().transpose() * n_W) {}
  double g(const cv::Point2d& uv) const {
    return n_R.dot(Eigen::Vector3d(uv.x - rig.cx, uv.y - rig.cy, rig.f));
  }
  // the denominator of the plane through p_W, for a pixel of the left (or the right) view
  double denominator(const Eigen::Vector3d& p_W, bool left) const {
    return (rig.X_WR.linear() * n_R).dot(p_W - rig.X_WR.translation()) - (left ? 0.0 : rig.baseline * n_R.x());
  }
  double disparity(double denominator, const cv::Point2d& uv) const {
    return rig.baseline * g(uv) / denominator;
  }
  // the denominator that gives disparity d at pixel uv
  double denominator_for(double d, const cv::Point2d& uv) const {
    return rig.baseline * g(uv) / d;
  }
};

// zero-mean normalized cross-correlation of two sample vectors (-1 where either is flat)
double zncc(const std::vector<float>& a, const std::vector<float>& b) {
  const std::size_t n = a.size();
  if (n < 2) return -1.0;
  double ma = 0, mb = 0;
  for (std::size_t i = 0; i < n; ++i) {
    ma += a[i];
    mb += b[i];
  }
  ma /= n;
  mb /= n;
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double da = a[i] - ma, db = b[i] - mb;
    sab += da * db;
    saa += da * da;
    sbb += db * db;
  }
  if (saa <= 1e-6 || sbb <= 1e-6) return -1.0;
  return sab / std::sqrt(saa * sbb);
}

// The quad `q`, closed in one rectified view, located in the other where its region may not close
// (a neighbour that touches it there, a shadow that joins it): the face's pixels are compared
// (ZNCC) with the other view's along the epipolar rows, shifted by the disparity of a horizontal
// plane swept from h_min to h_max (or the nearest depth d_max allows); the best plane's shifted
// quad is then refined onto the other view's gradient maxima. Returns false where no plane
// correlates well or the sides do not refine.
bool locate_in_other(const ImageQuad& q, bool from_left, const QuadView& self, QuadView* other,
                     const PlaneDisparity& plane, double h_min, double h_max, double d_max,
                     double min_zncc, std::array<cv::Point2d, 4>* out) {
  const cv::Point2d c = centroid(q.corners);
  const double d_lo = plane.disparity(plane.denominator(Eigen::Vector3d(0, 0, h_min), from_left), c);
  if (!(d_lo > 0.0) || d_max <= d_lo) return false;
  // samples: a grid over the quad shrunk toward its centre (clear of the edges), at most ~500
  std::array<cv::Point2d, 4> inner;
  for (int k = 0; k < 4; ++k) inner[k] = c + (q.corners[k] - c) * 0.8;
  const double step = std::max(2.0, std::sqrt(std::max(1.0, q.area) * 0.64 / 500.0));
  double x0 = inner[0].x, x1 = x0, y0 = inner[0].y, y1 = y0;
  for (const auto& v : inner) {
    x0 = std::min(x0, v.x);
    x1 = std::max(x1, v.x);
    y0 = std::min(y0, v.y);
    y1 = std::max(y1, v.y);
  }
  std::vector<cv::Point2d> pts;
  std::vector<float> a;
  for (double y = y0; y <= y1; y += step)
    for (double x = x0; x <= x1; x += step)
      if (inside(inner, cv::Point2d(x, y))) {
        pts.emplace_back(x, y);
        a.push_back(sample<unsigned char>(self.texture, x, y));
      }
  if (pts.size() < 30) return false;
  const double sign = from_left ? -1.0 : 1.0;  // the other view's x = x + sign d
  std::vector<float> sa, sb;
  // ZNCC at the plane whose disparity at the centre is d, over every stride-th sample
  const auto score_at = [&](double d, std::size_t stride) {
    const double den = plane.denominator_for(d, c);
    sa.clear();
    sb.clear();
    for (std::size_t i = 0; i < pts.size(); i += stride) {
      sa.push_back(a[i]);
      sb.push_back(sample<unsigned char>(other->texture, pts[i].x + sign * plane.disparity(den, pts[i]), pts[i].y));
    }
    return zncc(sa, sb);
  };
  // the plane swept in one-pixel steps of the centre's disparity over a quarter of the samples,
  // then in half-pixel steps around the best with all of them; a peak at either end of the sweep
  // is no match (the face lies outside it: on the table, or at the view's near limit)
  const double d_hi =
      std::min(d_max, plane.disparity(plane.denominator(Eigen::Vector3d(0, 0, h_max), from_left), c));
  int coarse_best = -1, coarse_n = 0;
  double coarse_score = -2.0;
  for (double d = d_lo; d <= d_hi; d += 1.0, ++coarse_n) {
    const double z = score_at(d, 4);
    if (z > coarse_score) {
      coarse_score = z;
      coarse_best = coarse_n;
    }
  }
  if (coarse_best <= 0 || coarse_best + 1 >= coarse_n) return false;
  const double d_coarse = d_lo + coarse_best;
  std::array<double, 7> scores;  // d_coarse - 1.5 .. + 1.5
  for (int k = 0; k < 7; ++k) scores[k] = score_at(d_coarse + 0.5 * (k - 3), 1);
  const int i = static_cast<int>(std::max_element(scores.begin(), scores.end()) - scores.begin());
  if (scores[i] < min_zncc) return false;
  double d_best = d_coarse + 0.5 * (i - 3);
  if (i > 0 && i < 6) {  // parabola through the peak and its neighbours
    const double l = scores[i - 1], m = scores[i], r = scores[i + 1];
    const double den = l - 2 * m + r;
    if (den < 0) d_best += 0.25 * (l - r) / den;
  }
  const double den = plane.denominator_for(d_best, c);
  std::array<cv::Point2d, 4> moved;
  for (int k = 0; k < 4; ++k)
    moved[k] = cv::Point2d(q.corners[k].x + sign * plane.disparity(den, q.corners[k]), q.corners[k].y);
  if (!refine_quad(other->grad.get(), &moved)) return false;
  *out = moved;
  return true;
}

// How well a face's plane explains the pair. Its corners are projected into the rectified left
// view. Over the quad (15 % in from its sides), samples of the left view are compared with the
// right view at the disparities the plane gives: `zncc` over all of them; and, cell by cell (4 x 4
// cells in the quad's own coordinates), the disparity offset from the plane that matches best,
// an affine offset field fitted to those, and `offset_px` its largest value at the corners. A quad
// whose corners span two faces (a top and a side folded along an edge, a face and what covers it)
// has a plane its pixels do not lie on: a low `zncc`, or a tilted offset field.
struct PlaneFit {
  double zncc = -1.0;
  double offset_px = 1e9;
  std::array<cv::Point2d, 4> corners_px;  // the corners in the rectified left view
  std::array<double, 4> corner_disparity{};  // px, the plane's plus the fitted field's there
};

PlaneFit plane_fit(const RectifiedStereo& rig, const QuadView& left, const QuadView& right,
                   const std::array<Eigen::Vector3d, 4>& corners_W, const Eigen::Vector3d& n_W,
                   const Eigen::Vector3d& p_W) {
  PlaneFit fit;
  const Eigen::Matrix3d R = rig.X_WR.linear();
  const Eigen::Vector3d t = rig.X_WR.translation();
  const PlaneDisparity plane(rig, n_W);
  const double den = plane.denominator(p_W, true);
  if (std::abs(den) < 1e-9) return fit;
  std::array<cv::Point2d, 4> q;
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector3d x = R.transpose() * (corners_W[k] - t);
    if (x.z() <= 0) return fit;
    q[k] = cv::Point2d(rig.f * x.x() / x.z() + rig.cx, rig.f * x.y() / x.z() + rig.cy);
  }
  fit.corners_px = q;
  for (int k = 0; k < 4; ++k) fit.corner_disparity[k] = plane.disparity(den, q[k]);
  constexpr int kCells = 4, kPerSide = 6;  // cells per side, samples per cell side
  constexpr double kInset = 0.15;
  std::vector<cv::Point2d> pts;
  std::vector<float> a, b;
  pts.reserve(kCells * kCells * kPerSide * kPerSide);
  for (int ci = 0; ci < kCells; ++ci)
    for (int cj = 0; cj < kCells; ++cj)
      for (int si = 0; si < kPerSide; ++si)
        for (int sj = 0; sj < kPerSide; ++sj) {
          const double u = kInset + (1 - 2 * kInset) * (ci + (si + 0.5) / kPerSide) / kCells;
          const double v = kInset + (1 - 2 * kInset) * (cj + (sj + 0.5) / kPerSide) / kCells;
          pts.push_back((1 - u) * (1 - v) * q[0] + u * (1 - v) * q[1] + u * v * q[2] + (1 - u) * v * q[3]);
        }
  a.resize(pts.size());
  b.resize(pts.size());
  std::vector<double> d(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    a[i] = sample<unsigned char>(left.texture, pts[i].x, pts[i].y);
    d[i] = plane.disparity(den, pts[i]);
    b[i] = sample<unsigned char>(right.texture, pts[i].x - d[i], pts[i].y);
  }
  fit.zncc = zncc(a, b);
  // each cell's best offset from the plane, -3 .. 3 px in half pixels, parabola-refined
  constexpr int kSteps = 13;
  constexpr int kPerCell = kPerSide * kPerSide;
  std::vector<Eigen::Vector3d> rows;  // (1, x - cx, y - cy)
  std::vector<double> offsets;
  const cv::Point2d m = centroid(q);
  std::vector<float> ca(kPerCell), cb(kPerCell);
  for (int cell = 0; cell < kCells * kCells; ++cell) {
    const std::size_t first = static_cast<std::size_t>(cell) * kPerCell;
    std::array<double, kSteps> z;
    for (int k = 0; k < kSteps; ++k) {
      const double off = 0.5 * (k - kSteps / 2);
      for (int i = 0; i < kPerCell; ++i) {
        const cv::Point2d& p = pts[first + i];
        ca[i] = a[first + i];
        cb[i] = sample<unsigned char>(right.texture, p.x - d[first + i] - off, p.y);
      }
      z[k] = zncc(ca, cb);
    }
    const int k = static_cast<int>(std::max_element(z.begin(), z.end()) - z.begin());
    if (k == 0 || k == kSteps - 1 || z[k] < 0.5) continue;  // no clear match in this cell
    const double den = z[k - 1] - 2 * z[k] + z[k + 1];
    const double off = 0.5 * (k - kSteps / 2) + (den < 0 ? 0.25 * (z[k - 1] - z[k + 1]) / den : 0.0);
    cv::Point2d centre(0, 0);
    for (int i = 0; i < kPerCell; ++i) centre += pts[first + i] * (1.0 / kPerCell);
    rows.emplace_back(1.0, centre.x - m.x, centre.y - m.y);
    offsets.push_back(off);
  }
  if (rows.size() < 6) {  // too few textured cells to fit a field: the ZNCC alone decides
    fit.offset_px = 0.0;
    return fit;
  }
  // least squares, then once more without the cells that a wrong peak put off the field (a
  // label's modules repeat; a fold moves many cells together, along the field)
  const auto solve = [&](const std::vector<bool>& use) {
    const auto n = static_cast<Eigen::Index>(std::count(use.begin(), use.end(), true));
    Eigen::MatrixXd A(n, 3);
    Eigen::VectorXd y(n);
    Eigen::Index r = 0;
    for (std::size_t i = 0; i < rows.size(); ++i) {
      if (!use[i]) continue;
      A.row(r) = rows[i].transpose();
      y(r++) = offsets[i];
    }
    return Eigen::Vector3d(A.colPivHouseholderQr().solve(y));
  };
  std::vector<bool> use(rows.size(), true);
  Eigen::Vector3d g = solve(use);
  std::vector<double> residual(rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) residual[i] = std::abs(rows[i].dot(g) - offsets[i]);
  std::vector<double> sorted = residual;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double cut = std::max(kCellOutlierPx, 3.0 * sorted[sorted.size() / 2]);
  for (std::size_t i = 0; i < rows.size(); ++i) use[i] = residual[i] <= cut;
  if (std::count(use.begin(), use.end(), true) >= 6) g = solve(use);
  fit.offset_px = 0.0;
  for (int k = 0; k < 4; ++k) {
    const double offset = g(0) + g(1) * (q[k].x - m.x) + g(2) * (q[k].y - m.y);
    fit.corner_disparity[k] += offset;
    fit.offset_px = std::max(fit.offset_px, std::abs(offset));
  }
  return fit;
}

// Two faces' corners (each in order around its face, in the same sense) whose facing sides are
// parallel (within ~11 deg), as long as each other (within 1 cm), and a gap of 1 cm to
// `max_gap` m apart, equal at both ends (within 1 cm), the normals within 20 deg (a narrow
// piece's normal is poor: the joined face's planarity is checked by the caller): the face they
// make with the gap, a's far side then b's far side. Otherwise nothing.
std::optional<std::array<Eigen::Vector3d, 4>> join_across_gap(const std::array<Eigen::Vector3d, 4>& a,
                                                               const std::array<Eigen::Vector3d, 4>& b,
                                                               const Eigen::Vector3d& na,
                                                               const Eigen::Vector3d& nb, double max_gap) {
  constexpr double kTol = 0.01;
  if (na.dot(nb) < std::cos(20.0 * kPi / 180.0)) return std::nullopt;
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) {
      // a's side a0 -> a1 faces b's side b0 -> b1, which runs the other way (b1 across from a0)
      const Eigen::Vector3d& a0 = a[i];
      const Eigen::Vector3d& a1 = a[(i + 1) % 4];
      const Eigen::Vector3d& b0 = b[j];
      const Eigen::Vector3d& b1 = b[(j + 1) % 4];
      const Eigen::Vector3d side = a1 - a0;
      if (std::abs(side.norm() - (b0 - b1).norm()) > kTol) continue;
      const Eigen::Vector3d g0 = b1 - a0, g1 = b0 - a1;
      const double w0 = g0.norm(), w1 = g1.norm();
      if (w0 < kTol || w1 < kTol || w0 > max_gap || w1 > max_gap || std::abs(w0 - w1) > kTol) continue;
      const Eigen::Vector3d t = side.normalized();
      if (std::abs(t.dot(g0 / w0)) > 0.2 || std::abs(t.dot(g1 / w1)) > 0.2) continue;  // not across
      // b lies beyond the gap, away from a's far side
      if ((a[(i + 2) % 4] - a0).dot(g0) > 0) continue;
      return std::array<Eigen::Vector3d, 4>{a[(i + 2) % 4], a[(i + 3) % 4], b[(j + 2) % 4], b[(j + 3) % 4]};
    }
  }
  return std::nullopt;
}

}  // namespace

std::vector<ImageQuad> find_quads(const cv::Mat& image, const StereoQuadParams& params) {
  QuadView view;
  prepare_view(image, params, false, &view);
  return find_quads(&view, params);
}

std::vector<std::string> StereoQuadPipeline::cameras() const {
  return {params_.rig + "_left", params_.rig + "_right"};
}

PerceptionResult StereoQuadPipeline::run(const PerceptionInput& input) const {
  const auto t_start = Clock::now();
  PerceptionResult result;
  result.pipeline = name();
  if (!input.calibration) throw std::invalid_argument("stereo_quad: no calibration given");
  const StereoPair* pair = input.calibration->pair(params_.rig);
  if (!pair) {
    result.flags.push_back("calibration_mismatch: no stereo pair '" + params_.rig + "'");
    return result;
  }
  const CalibratedCamera* left_cam = input.calibration->camera(pair->left);
  const CalibratedCamera* right_cam = input.calibration->camera(pair->right);
  const Frame* left = input.frame(pair->left);
  const Frame* right = input.frame(pair->right);
  if (!left_cam || !right_cam) {
    result.flags.push_back("calibration_mismatch: stereo pair '" + params_.rig +
                           "' names cameras the calibration lacks");
    return result;
  }
  if (!left || !right || left->bgr.empty() || right->bgr.empty()) {
    result.flags.push_back(std::string("no_frame: ") + (left && !left->bgr.empty() ? pair->right : pair->left));
    return result;
  }
  if (left->bgr.size() != left_cam->model.size || right->bgr.size() != right_cam->model.size) {
    result.flags.push_back("calibration_mismatch: image size differs from the calibration");
    return result;
  }
  auto t0 = Clock::now();
  const auto rig_ptr = rectifications_.get(*left_cam, *right_cam, *pair);  // keeps it alive
  const RectifiedStereo& rig = *rig_ptr;
  cv::Mat gl, rl, rr;
  cv::cvtColor(left->bgr, gl, cv::COLOR_BGR2GRAY);
  const double mean = cv::mean(gl)[0];
  if (mean < 12.0) result.flags.push_back("underexposed: mean grey level " + std::to_string(static_cast<int>(mean)));
  if (mean > 243.0) result.flags.push_back("overexposed: mean grey level " + std::to_string(static_cast<int>(mean)));
  if (!result.flags.empty()) return result;
  rectify_images(rig, left->bgr, right->bgr, &rl, &rr);
  result.timings_ms["rectify"] = ms_since(t0);

  t0 = Clock::now();
  // the faces' pixels are read (against their planes, for their corners' depths) unless every
  // use of them is off
  const bool pixel_checks =
      params_.min_plane_zncc > -1.0 || params_.max_plane_offset_px >= 0.0 || params_.depth_from_pixels;
  QuadView vl, vr;
  prepare_view(rl, params_, params_.guided_match || pixel_checks, &vl);
  prepare_view(rr, params_, params_.guided_match || pixel_checks, &vr);
  const std::vector<ImageQuad> ql = find_quads(&vl, params_);
  const std::vector<ImageQuad> qr = find_quads(&vr, params_);
  result.timings_ms["quads"] = ms_since(t0);

  // match along epipolar lines: every vertex on (nearly) the same row, disparity in range
  t0 = Clock::now();
  const double z_far = plane_depth(rig, cv::Point2d(rig.cx, rig.cy), input.table_z);
  const auto [d_min, d_max] =
      disparity_range(rig, 0.25, z_far > 0.0 ? z_far + 0.05 : 10.0, 4);
  const Eigen::Vector3d p_W_camera = left_cam->X_WC.translation();
  const double cos_tilt = std::cos(params_.max_tilt_deg * kPi / 180.0);
  // the faces kept so far: their quads in both views (a guided match inside one is its label)
  // and their corners in W, in the quads' order
  using Corners = std::array<Eigen::Vector3d, 4>;
  struct Kept {
    std::array<cv::Point2d, 4> left, right;
    Corners W;
  };
  std::vector<Kept> kept;
  // the detection of a face with these corners in W, if it is a plausible top face
  const auto plausible = [&](const Corners& corners_W, double score) -> std::optional<ParcelDetection> {
    // 3-D plausibility: side lengths, planarity, and a top face rather than a side
    for (int k = 0; k < 4; ++k) {
      const double side = (corners_W[(k + 1) % 4] - corners_W[k]).norm();
      if (side < params_.min_side || side > params_.max_side) return std::nullopt;
    }
    ParcelDetection det;
    try {
      det = detection_from_corners(corners_W, p_W_camera);
    } catch (const std::invalid_argument&) {
      return std::nullopt;
    }
    const Eigen::Vector3d n = det.X_WP.linear().col(2);
    double nonplanar = 0.0;
    for (const auto& c : corners_W) nonplanar = std::max(nonplanar, std::abs(n.dot(c - det.X_WP.translation())));
    if (nonplanar > params_.max_nonplanarity || n.z() < cos_tilt) return std::nullopt;
    // a quad on the table plane is a shadow or a gap between parcels, not a parcel's top
    if (det.X_WP.translation().z() - input.table_z < params_.min_height) return std::nullopt;
    det.camera = pair->left;
    det.fully_exposed = true;  // a closed quadrilateral is a face nothing lies on
    det.score = std::clamp(score, 0.0, 1.0);
    det.size.z() = std::max(0.0, det.X_WP.translation().z() - input.table_z);
    for (const auto& c : det.corners_W) {
      cv::Point2d uv;
      if (project(left_cam->model, left_cam->X_WC, c, &uv)) det.outline_px.emplace_back(uv);
    }
    det.range = (left_cam->X_WC.inverse() * det.X_WP.translation()).z();
    return det;
  };
  // the same, and its pixels checked against its plane: a face whose corners lie within
  // kMaxRefitPx of its pixels' offset field first takes their depths from the field (the
  // corners kept are written to *corners_W)
  const auto checked = [&](Corners* corners_W, double score) -> std::optional<ParcelDetection> {
    auto det = plausible(*corners_W, score);
    if (!det || !pixel_checks) return det;
    PlaneFit fit = plane_fit(rig, vl, vr, *corners_W, det->X_WP.linear().col(2), det->X_WP.translation());
    // (a face refitted is checked as refitted: the plane of its corners' own depths may lie up
    // to kMaxRefitPx off its pixels, which then correlate less along it)
    const bool refit = params_.depth_from_pixels && fit.offset_px <= kMaxRefitPx;
    if (!refit && params_.min_plane_zncc > -1.0 && fit.zncc < params_.min_plane_zncc) return std::nullopt;
    if (refit) {
      for (int k = 0; k < 4; ++k) {
        if (fit.corner_disparity[k] <= 0) return std::nullopt;
        (*corners_W)[k] = triangulate_W(rig, fit.corners_px[k], fit.corner_disparity[k]);
      }
      det = plausible(*corners_W, score);
      if (!det) return std::nullopt;
      fit = plane_fit(rig, vl, vr, *corners_W, det->X_WP.linear().col(2), det->X_WP.translation());
      if (params_.min_plane_zncc > -1.0 && fit.zncc < params_.min_plane_zncc) return std::nullopt;
    }
    if (params_.max_plane_offset_px >= 0.0 && fit.offset_px > params_.max_plane_offset_px) return std::nullopt;
    return det;
  };
  // triangulates a matched pair of quads; true if it is a plausible top face (then kept)
  const auto accept = [&](const std::array<cv::Point2d, 4>& l, const std::array<cv::Point2d, 4>& r,
                          double score) {
    Corners corners_W;
    for (int k = 0; k < 4; ++k) {
      const double d = l[k].x - r[k].x;
      if (d < d_min || d > d_max) return false;
      // the row is the mean of the two views' rows (rectified: they agree up to noise)
      const cv::Point2d uv(l[k].x, 0.5 * (l[k].y + r[k].y));
      corners_W[k] = triangulate_W(rig, uv, d);
    }
    auto det = checked(&corners_W, score);
    if (!det) return false;
    result.parcels.push_back(std::move(*det));
    kept.push_back({l, r, corners_W});
    return true;
  };
  // the paper's matching: a quad closed in both views, vertices on the same rows
  std::vector<bool> used_l(ql.size(), false), used_r(qr.size(), false);
  for (std::size_t i = 0; i < ql.size(); ++i) {
    const ImageQuad& a = ql[i];
    int best = -1;
    double best_err = params_.max_row_error_px;
    for (std::size_t j = 0; j < qr.size(); ++j) {
      if (used_r[j]) continue;
      double err = 0.0;
      bool ok = true;
      for (int k = 0; k < 4 && ok; ++k) {
        const double d = a.corners[k].x - qr[j].corners[k].x;
        ok = d >= d_min && d <= d_max;
        err = std::max(err, std::abs(a.corners[k].y - qr[j].corners[k].y));
      }
      if (ok && err <= best_err) {
        best_err = err;
        best = static_cast<int>(j);
      }
    }
    if (best < 0) continue;
    const ImageQuad& b = qr[best];
    if (accept(a.corners, b.corners, 0.5 * a.fill + 0.5 * b.fill - 0.05 * best_err)) {
      used_l[i] = true;
      used_r[best] = true;
    }
  }
  // beyond the paper: a quad closed in one view only, found in the other by correlation
  if (params_.guided_match) {
    const PlaneDisparity plane(rig);
    const double h_min = input.table_z + params_.min_height;
    // p inside a kept face's quad in the left (or the right) view
    const auto covered = [&kept](bool left, const cv::Point2d& p) {
      for (const Kept& k : kept)
        if (inside(left ? k.left : k.right, p)) return true;
      return false;
    };
    for (int side = 0; side < 2; ++side) {
      const bool from_left = side == 0;
      const auto& quads = from_left ? ql : qr;
      const auto& used = from_left ? used_l : used_r;
      for (std::size_t i = 0; i < quads.size(); ++i) {
        if (used[i] || covered(from_left, centroid(quads[i].corners))) continue;
        std::array<cv::Point2d, 4> other;
        if (!locate_in_other(quads[i], from_left, from_left ? vl : vr, from_left ? &vr : &vl, plane,
                             h_min, h_min + kMaxStackHeight, d_max, params_.min_zncc, &other))
          continue;
        if (covered(!from_left, centroid(other))) continue;
        const double score = 0.5 * quads[i].fill;
        if (from_left) {
          accept(quads[i].corners, other, score);
        } else {
          accept(other, quads[i].corners, score);
        }
      }
    }
  }
  // beyond the paper: packing tape across a face closes quads on both sides of it (its glossy
  // strip, seen differently by the two views, is no face): two faces in one plane whose facing
  // sides are as long as each other, parallel, and a tape's width apart at both ends are one
  if (params_.join_across_tape) {
    bool joined = true;
    while (joined) {
      joined = false;
      for (std::size_t i = 0; i < kept.size() && !joined; ++i) {
        for (std::size_t j = i + 1; j < kept.size() && !joined; ++j) {
          const auto across = join_across_gap(kept[i].W, kept[j].W, result.parcels[i].X_WP.linear().col(2),
                                              result.parcels[j].X_WP.linear().col(2), params_.max_tape_width);
          if (!across) continue;
          // (both parts were checked against their pixels; the glossy strip between them would
          // fail that check, so the joined face is not checked again)
          auto det = plausible(*across, std::max(result.parcels[i].score, result.parcels[j].score));
          if (!det) continue;
          result.parcels[i] = std::move(*det);
          kept[i].W = *across;  // (its quads are no longer needed)
          result.parcels.erase(result.parcels.begin() + static_cast<std::ptrdiff_t>(j));
          kept.erase(kept.begin() + static_cast<std::ptrdiff_t>(j));
          joined = true;
        }
      }
    }
  }
  result.timings_ms["match"] = ms_since(t0);
  // beyond the paper: a face that ends at its tape (the sliver beyond closes no quad) goes on
  // across the tape to its end, where the left image shows one (perception/tape.h)
  t0 = Clock::now();
  if (params_.tape.extend) {
    for (std::size_t i = 0; i < kept.size(); ++i) {
      Corners c = kept[i].W;
      if (!extend_across_tape(left->bgr, left_cam->model, left_cam->X_WC, params_.tape, &c)) continue;
      auto det = plausible(c, result.parcels[i].score);
      if (!det) continue;
      result.parcels[i] = std::move(*det);
      kept[i].W = c;
    }
  }
  result.timings_ms["tape"] = ms_since(t0);
  if (result.parcels.empty()) result.flags.push_back("empty_scene: no closed quadrilateral matched in both views");
  result.timings_ms["total"] = ms_since(t_start);
  return result;
}

}  // namespace twinpick::perception
