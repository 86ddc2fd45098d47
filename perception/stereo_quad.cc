#include "perception/stereo_quad.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "perception/grasp.h"
#include "perception/regions.h"
#include "perception/stereo.h"

namespace twinpick::perception {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

constexpr double kPi = 3.14159265358979323846;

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

// bilinear sample of a CV_32F image
float sample(const cv::Mat& img, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= img.cols || y0 + 1 >= img.rows) return 0.0f;
  const double fx = x - x0, fy = y - y0;
  const float* r0 = img.ptr<float>(y0);
  const float* r1 = img.ptr<float>(y0 + 1);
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
    cv::fitLine(side_pts[s], lines[s], cv::DIST_HUBER, 0, 0.01, 0.01);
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
        v[k + kHalf] = sample(grad, p.x + n.x * k * 0.5, p.y + n.y * k * 0.5);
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
    cv::fitLine(pts, lines[s], cv::DIST_HUBER, 0, 0.01, 0.01);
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

bool inside(const std::array<cv::Point2d, 4>& quad, const cv::Point2d& p) {
  std::vector<cv::Point2f> poly;
  for (const auto& c : quad) poly.emplace_back(static_cast<float>(c.x), static_cast<float>(c.y));
  return cv::pointPolygonTest(poly, cv::Point2f(static_cast<float>(p.x), static_cast<float>(p.y)),
                              false) > 0;
}

cv::Point2d centroid(const std::array<cv::Point2d, 4>& q) {
  return (q[0] + q[1] + q[2] + q[3]) * 0.25;
}

}  // namespace

std::vector<ImageQuad> find_quads(const cv::Mat& image, const StereoQuadParams& p) {
  CV_Assert(image.type() == CV_8UC1 || image.type() == CV_8UC3);
  // brown cardboard and a grey table have nearly the same grey level: the operators run on every
  // colour channel, and their answers are combined (edges OR-ed, responses and gradients max-ed)
  // (blurred into a new image: in place, GaussianBlur would copy its input first)
  cv::Mat smooth;
  if (p.paint_labels && image.channels() == 3) {
    cv::Mat painted = image.clone();
    paint_labels(&painted);
    cv::GaussianBlur(painted, smooth, cv::Size(0, 0), p.blur_sigma);
  } else {
    cv::GaussianBlur(image, smooth, cv::Size(0, 0), p.blur_sigma);
  }
  std::vector<cv::Mat> channels;
  cv::split(smooth, channels);
  const cv::Mat& gray = channels[0];
  cv::Mat edges;
  for (const cv::Mat& ch : channels) {
    cv::Mat e;
    cv::Canny(ch, e, p.canny_low, p.canny_high, 3, true);
    edges = edges.empty() ? e : (edges | e);
  }
  GradientTiles grad(channels);
  // Harris on the luminance and on the blue channel (where cardboard and the grey table differ)
  std::vector<cv::Point2f> corners;
  {
    cv::Mat luminance;
    if (smooth.channels() == 3) {
      cv::cvtColor(smooth, luminance, cv::COLOR_BGR2GRAY);
    } else {
      luminance = smooth;
    }
    corners = harris_corners(luminance, p);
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
  for (int i = 1; i < regions.count(); ++i) {
    const int area = regions.area(i);
    if (area < p.min_area_px || area > max_area) continue;
    const cv::Rect& box = regions.box(i);
    // touching the image border: not a closed face
    if (box.x <= 1 || box.y <= 1 || box.br().x >= gray.cols - 1 || box.br().y >= gray.rows - 1)
      continue;
    const cv::Rect roi = box + cv::Point(-1, -1) + cv::Size(2, 2);
    cv::Mat mask = regions.mask(i, roi);
    // 8-neighbour border following of the region: its chain-code contour
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE, roi.tl());
    if (contours.empty()) continue;
    const auto& contour = *std::max_element(
        contours.begin(), contours.end(),
        [](const auto& a, const auto& b) { return a.size() < b.size(); });
    std::vector<cv::Point> hull, poly;
    cv::convexHull(contour, hull);
    cv::approxPolyDP(hull, poly, 0.03 * cv::arcLength(hull, true), true);
    if (poly.size() != 4 || !cv::isContourConvex(poly)) continue;
    const double quad_area = cv::contourArea(poly);
    const double fill = cv::contourArea(contour) / std::max(1.0, quad_area);
    if (fill < p.fill_ratio) continue;
    ImageQuad q;
    q.corners = order_quad(poly);
    if (!fit_sides(contour, &q.corners)) continue;
    q.area = quad_area;
    q.fill = fill;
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
  const std::vector<ImageQuad> ql = find_quads(rl, params_);
  const std::vector<ImageQuad> qr = find_quads(rr, params_);
  result.timings_ms["quads"] = ms_since(t0);

  // match along epipolar lines: every vertex on (nearly) the same row, disparity in range
  t0 = Clock::now();
  const double z_far = plane_depth(rig, cv::Point2d(rig.cx, rig.cy), input.table_z);
  const auto [d_min, d_max] =
      disparity_range(rig, 0.25, z_far > 0.0 ? z_far + 0.05 : 10.0, 4);
  std::vector<bool> used(qr.size(), false);
  const Eigen::Vector3d p_W_camera = left_cam->X_WC.translation();
  const double cos_tilt = std::cos(params_.max_tilt_deg * kPi / 180.0);
  for (const ImageQuad& a : ql) {
    int best = -1;
    double best_err = params_.max_row_error_px;
    for (std::size_t j = 0; j < qr.size(); ++j) {
      if (used[j]) continue;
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
    std::array<Eigen::Vector3d, 4> corners_W;
    for (int k = 0; k < 4; ++k) {
      // the row is the mean of the two views' rows (rectified: they agree up to noise)
      const cv::Point2d uv(a.corners[k].x, 0.5 * (a.corners[k].y + b.corners[k].y));
      corners_W[k] = triangulate_W(rig, uv, a.corners[k].x - b.corners[k].x);
    }
    // 3-D plausibility: side lengths, planarity, and a top face rather than a side
    bool plausible = true;
    for (int k = 0; k < 4 && plausible; ++k) {
      const double side = (corners_W[(k + 1) % 4] - corners_W[k]).norm();
      plausible = side >= params_.min_side && side <= params_.max_side;
    }
    if (!plausible) continue;
    ParcelDetection det;
    try {
      det = detection_from_corners(corners_W, p_W_camera);
    } catch (const std::invalid_argument&) {
      continue;
    }
    const Eigen::Vector3d n = det.X_WP.linear().col(2);
    double nonplanar = 0.0;
    for (const auto& c : corners_W) nonplanar = std::max(nonplanar, std::abs(n.dot(c - det.X_WP.translation())));
    if (nonplanar > params_.max_nonplanarity || n.z() < cos_tilt) continue;
    // a quad on the table plane is a shadow or a gap between parcels, not a parcel's top
    if (det.X_WP.translation().z() - input.table_z < params_.min_height) continue;
    used[best] = true;
    det.camera = pair->left;
    det.fully_exposed = true;  // a closed quadrilateral is a face nothing lies on
    det.score = std::clamp(0.5 * a.fill + 0.5 * b.fill - 0.05 * best_err, 0.0, 1.0);
    det.size.z() = std::max(0.0, det.X_WP.translation().z() - input.table_z);
    for (const auto& c : det.corners_W) {
      cv::Point2d uv;
      if (project(left_cam->model, left_cam->X_WC, c, &uv)) det.outline_px.emplace_back(uv);
    }
    det.range = (left_cam->X_WC.inverse() * det.X_WP.translation()).z();
    result.parcels.push_back(std::move(det));
  }
  result.timings_ms["match"] = ms_since(t0);
  if (result.parcels.empty()) result.flags.push_back("empty_scene: no closed quadrilateral matched in both views");
  result.timings_ms["total"] = ms_since(t_start);
  return result;
}

}  // namespace twinpick::perception
