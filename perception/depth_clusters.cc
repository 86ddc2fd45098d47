#include "perception/depth_clusters.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <sstream>
#include <stdexcept>

#include "perception/edge_image.h"
#include "perception/grasp.h"
#include "perception/tape.h"

namespace twinpick::perception {

// the rectified pair at the working scale: remap tables from the raw images shrunk by `scale`
// into the rectified images shrunk by `scale`, and that geometry's pinhole
struct DepthClustersPipeline::Rig {
  RectifiedStereo full;
  int scale = 1;
  cv::Size size;                  // working image size
  cv::Mat map_l1, map_l2, map_r1, map_r2;  // fixed-point remap tables (cv::convertMaps)
  double f = 0.0, cx = 0.0, cy = 0.0;      // px at the working scale
};

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
// a face tried as a disc: its rectangle in the cloud has at least this short side / long side
// (the cloud's outline of a labelled disc is rough)
constexpr double kRoundAspect = 0.7;

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

std::string fmt(double v, int precision = 3) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(precision);
  s << v;
  return s.str();
}

// shrinks a full-resolution remap table to `scale` (destination pixel centres at the block
// centres) and converts its values to source coordinates of the raw image shrunk by `scale`
cv::Mat shrink_map(const cv::Mat& map, int scale, const cv::Size& size) {
  if (scale == 1) return map.clone();
  cv::Mat small;
  cv::resize(map, small, size, 0, 0, cv::INTER_AREA);
  small = (small + 0.5) / scale - 0.5;
  return small;
}

bool valid_point(const cv::Vec3f& p) { return !std::isnan(p[0]); }

// an organized cloud shrunk by `f`: each block of f x f pixels becomes the mean of its points,
// or no point when fewer than half of them have one (a block across a depth step averages the
// two surfaces into a point between them, which the face stage's step test cuts like the step)
cv::Mat pool_cloud(const cv::Mat& points, int f) {
  cv::Mat out(points.rows / f, points.cols / f, CV_32FC3);
  const int need = (f * f + 1) / 2;
  for (int y = 0; y < out.rows; ++y) {
    for (int x = 0; x < out.cols; ++x) {
      cv::Vec3f sum(0, 0, 0);
      int n = 0;
      for (int v = 0; v < f; ++v) {
        const cv::Vec3f* row = points.ptr<cv::Vec3f>(y * f + v) + x * f;
        for (int u = 0; u < f; ++u) {
          if (std::isnan(row[u][0])) continue;
          sum += row[u];
          ++n;
        }
      }
      out.at<cv::Vec3f>(y, x) =
          n >= need ? sum / static_cast<float>(n) : cv::Vec3f(kNaN, kNaN, kNaN);
    }
  }
  return out;
}

Eigen::Vector3d to_eigen(const cv::Vec3f& p) { return {p[0], p[1], p[2]}; }

// least-squares plane through points: centroid and unit normal (smallest eigenvector)
struct PlaneFit {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d axis_major = Eigen::Vector3d::UnitX();
  double rms = 0.0;
  double minor_sd = 0.0;  // m, spread of the points along the in-plane minor axis
};

PlaneFit fit_plane(const std::vector<Eigen::Vector3d>& pts) {
  PlaneFit fit;
  if (pts.size() < 3) return fit;
  for (const auto& p : pts) fit.centroid += p;
  fit.centroid /= static_cast<double>(pts.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : pts) {
    const Eigen::Vector3d q = p - fit.centroid;
    cov += q * q.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  fit.normal = es.eigenvectors().col(0);
  fit.axis_major = es.eigenvectors().col(2);
  fit.rms = std::sqrt(std::max(0.0, es.eigenvalues()(0)) / static_cast<double>(pts.size()));
  fit.minor_sd = std::sqrt(std::max(0.0, es.eigenvalues()(1)) / static_cast<double>(pts.size()));
  return fit;
}

// one face: its pixels' points and its plane
struct Face {
  std::vector<int> pixels;  // row-major indices into the working image
  PlaneFit plane;
  bool alive = true;
  bool merged = false;  // pieces joined across a gap (its fill closes gaps that wide)
};

// a rectangle fitted to a face's points in its own plane
struct FaceRect {
  bool ok = false;
  std::array<Eigen::Vector3d, 4> corners_W;
  double long_side = 0.0, short_side = 0.0;  // m
  double fill = 0.0;                         // face area / rectangle area
};

// union-find over face ids
int find_root(std::vector<int>* parent, int i) {
  while ((*parent)[i] != i) {
    (*parent)[i] = (*parent)[(*parent)[i]];
    i = (*parent)[i];
  }
  return i;
}

// `close`: gaps up to 2 * close cells inside the face count as face (a strip without points)
FaceRect fit_rect(const std::vector<Eigen::Vector3d>& pts, const PlaneFit& plane, double spacing,
                  int close) {
  FaceRect out;
  if (pts.size() < 10 || spacing <= 0.0) return out;
  const Eigen::Vector3d n = plane.normal;
  Eigen::Vector3d e1 = plane.axis_major - n * n.dot(plane.axis_major);
  if (e1.norm() < 1e-9) return out;
  e1.normalize();
  const Eigen::Vector3d e2 = n.cross(e1);
  // in-plane coordinates in units of the point spacing (a raster of about one point per cell)
  std::vector<cv::Point2f> uv;
  uv.reserve(pts.size());
  for (const auto& p : pts) {
    const Eigen::Vector3d q = p - plane.centroid;
    uv.emplace_back(static_cast<float>(q.dot(e1) / spacing), static_cast<float>(q.dot(e2) / spacing));
  }
  const cv::RotatedRect rr = cv::minAreaRect(uv);
  // robust extents along the rectangle's axes (a few stray points must not stretch it)
  const double a = rr.angle * CV_PI / 180.0;
  const Eigen::Vector2d ax(std::cos(a), std::sin(a)), ay(-std::sin(a), std::cos(a));
  std::vector<double> sx, sy;
  sx.reserve(uv.size());
  sy.reserve(uv.size());
  for (const auto& q : uv) {
    const Eigen::Vector2d v(q.x, q.y);
    sx.push_back(v.dot(ax));
    sy.push_back(v.dot(ay));
  }
  const auto quantile = [](std::vector<double>* v, double q) {
    const size_t k = std::min(v->size() - 1, static_cast<size_t>(q * (v->size() - 1) + 0.5));
    std::nth_element(v->begin(), v->begin() + static_cast<long>(k), v->end());
    return (*v)[k];
  };
  const double q = 0.003;
  // a point stands for a cell of one spacing: the face reaches half a cell past its outermost
  // point centres
  const double x0 = quantile(&sx, q) - 0.5, x1 = quantile(&sx, 1 - q) + 0.5;
  const double y0 = quantile(&sy, q) - 0.5, y1 = quantile(&sy, 1 - q) + 0.5;
  if (x1 - x0 <= 1 || y1 - y0 <= 1) return out;
  // fill: rasterized face area (closed, to fill sampling holes) over the rectangle's area
  const int w = static_cast<int>(std::ceil(x1 - x0)) + 2, h = static_cast<int>(std::ceil(y1 - y0)) + 2;
  if (w > 4000 || h > 4000) return out;
  cv::Mat raster = cv::Mat::zeros(h, w, CV_8U);
  // (sx, sy were reordered by nth_element: project again)
  for (const auto& p2 : uv) {
    const Eigen::Vector2d v(p2.x, p2.y);
    const int cx = static_cast<int>(v.dot(ax) - x0 + 0.5), cy = static_cast<int>(v.dot(ay) - y0 + 0.5);
    if (cx >= 0 && cy >= 0 && cx < w && cy < h) raster.at<uchar>(cy, cx) = 255;
  }
  cv::morphologyEx(raster, raster, cv::MORPH_CLOSE,
                   cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * close + 1, 2 * close + 1)));
  out.fill = cv::countNonZero(raster) / ((x1 - x0) * (y1 - y0));
  const double corners[4][2] = {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d c = corners[i][0] * ax + corners[i][1] * ay;
    out.corners_W[i] = plane.centroid + spacing * (c.x() * e1 + c.y() * e2);
  }
  const double lx = (x1 - x0) * spacing, ly = (y1 - y0) * spacing;
  out.long_side = std::max(lx, ly);
  out.short_side = std::min(lx, ly);
  out.ok = true;
  return out;
}

}  // namespace

TablePlane fit_table_plane(const cv::Mat& points_W, double table_z,
                           const DepthClustersParams& params) {
  TablePlane out;
  // a sparse sample keeps RANSAC cheap; the refinement uses every inlier of the sample
  std::vector<Eigen::Vector3d> pts;
  const int step = std::max(1, static_cast<int>(std::sqrt(points_W.total() / 20000.0)));
  for (int y = 0; y < points_W.rows; y += step) {
    const cv::Vec3f* row = points_W.ptr<cv::Vec3f>(y);
    for (int x = 0; x < points_W.cols; x += step)
      if (valid_point(row[x])) pts.push_back(to_eigen(row[x]));
  }
  if (pts.size() < 100) return out;
  Eigen::Vector2d xy_mean = Eigen::Vector2d::Zero();
  Eigen::Vector2d xy_min = pts.front().head<2>(), xy_max = xy_min;
  for (const auto& p : pts) {
    xy_mean += p.head<2>();
    xy_min = xy_min.cwiseMin(p.head<2>());
    xy_max = xy_max.cwiseMax(p.head<2>());
  }
  xy_mean /= static_cast<double>(pts.size());
  std::mt19937 rng(12345u);
  const double tilt_cos = std::cos(params.plane_max_tilt_deg * CV_PI / 180.0);
  int best = 0;
  Eigen::Vector3d best_n = Eigen::Vector3d::UnitZ();
  double best_d = 0.0;
  // RANSAC over `set`: the near-horizontal plane in the table's band with the most inliers
  const auto ransac = [&](const std::vector<Eigen::Vector3d>& set) {
    best = 0;
    std::uniform_int_distribution<size_t> pick(0, set.size() - 1);
    for (int it = 0; it < params.plane_iterations; ++it) {
      const Eigen::Vector3d& a = set[pick(rng)];
      const Eigen::Vector3d& b = set[pick(rng)];
      const Eigen::Vector3d& c = set[pick(rng)];
      Eigen::Vector3d n = (b - a).cross(c - a);
      if (n.norm() < 1e-9) continue;
      n.normalize();
      if (n.z() < 0) n = -n;
      // only near-horizontal planes can be the table
      if (n.z() < tilt_cos) continue;
      const double d = -n.dot(a);
      // the table is where the cell says it is, within the offset a calibration may be off by
      // everywhere under the cloud, not only at its middle: a plane through parcel tops, tilted
      // down to the table at one side, is not the table
      bool in_band = true;
      for (const Eigen::Vector2d& xy : {xy_mean, xy_min, xy_max, Eigen::Vector2d(xy_min.x(), xy_max.y()),
                                        Eigen::Vector2d(xy_max.x(), xy_min.y())}) {
        const double z = -(d + n.head<2>().dot(xy)) / n.z();
        in_band = in_band && std::abs(z - table_z) <= params.plane_max_offset;
      }
      if (!in_band) continue;
      int count = 0;
      for (const auto& p : set)
        if (std::abs(n.dot(p) + d) < params.plane_threshold) ++count;
      if (count > best) {
        best = count;
        best_n = n;
        best_d = d;
      }
    }
  };
  const double min_support = std::max(50.0, params.plane_min_fraction * static_cast<double>(pts.size()));
  ransac(pts);
  if (best < min_support) return out;
  // nothing real lies under the table: where many points lie well below the plane found, that
  // plane is the tops of a layer of parcels (a plain table gives few points, a layer of labelled
  // discs many), and the table is searched among the points under it
  constexpr double kUnderShare = 0.25;  // of the plane's inliers
  for (int round = 0; round < 3; ++round) {
    std::vector<Eigen::Vector3d> under;
    for (const auto& p : pts)
      if (best_n.dot(p) + best_d < -2 * params.plane_threshold) under.push_back(p);
    if (static_cast<double>(under.size()) < min_support) break;
    const int above = best;
    const Eigen::Vector3d above_n = best_n;
    const double above_d = best_d;
    ransac(under);
    if (best >= min_support) continue;
    // no plane among them: a few stray points (mismatches) leave the plane as it was; a good
    // share of its support under it is a table too plain to give a plane of its own
    if (static_cast<double>(under.size()) >= kUnderShare * above) return out;
    best = above;
    best_n = above_n;
    best_d = above_d;
    break;
  }
  std::vector<Eigen::Vector3d> inliers;
  for (const auto& p : pts)
    if (std::abs(best_n.dot(p) + best_d) < params.plane_threshold) inliers.push_back(p);
  const PlaneFit fit = fit_plane(inliers);
  out.n_W = fit.normal.z() < 0 ? -fit.normal : fit.normal;
  out.d = -out.n_W.dot(fit.centroid);
  out.rms = fit.rms;
  out.inliers = static_cast<int>(inliers.size());
  out.found = true;
  return out;
}

std::vector<ParcelDetection> detect_faces(const cv::Mat& points_W, const cv::Mat& grey,
                                          const TablePlane& table, const Eigen::Vector3d& p_W_viewer,
                                          const DepthClustersParams& params) {
  std::vector<ParcelDetection> out;
  if (points_W.empty() || points_W.type() != CV_32FC3) return out;
  const int rows = points_W.rows, cols = points_W.cols;
  const int n_px = rows * cols;
  const cv::Vec3f* pts = points_W.ptr<cv::Vec3f>(0);
  CV_Assert(points_W.isContinuous());

  // heights above the table; no point counts as table height (it borders every face)
  cv::Mat height(rows, cols, CV_32F);
  float* h = height.ptr<float>(0);
  for (int i = 0; i < n_px; ++i)
    h[i] = valid_point(pts[i]) ? static_cast<float>(table.height(to_eigen(pts[i]))) : 0.0f;
  cv::Mat hi, lo, step;
  const cv::Mat k3 = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3));
  cv::dilate(height, hi, k3);
  cv::erode(height, lo, k3);
  step = hi - lo;
  // a tilted face has a height range too: subtract the local slope (from a smoothed height),
  // which a step edge does not explain
  cv::Mat smooth, gx, gy;
  cv::blur(height, smooth, cv::Size(5, 5));
  cv::Sobel(smooth, gx, CV_32F, 1, 0, 3, 1.0 / 8.0);
  cv::Sobel(smooth, gy, CV_32F, 0, 1, 3, 1.0 / 8.0);
  step -= 2.0 * (cv::abs(gx) + cv::abs(gy));
  // normals from the smoothed cloud (masked box filter, so missing points do not pull it);
  // a crease (top face to side face) is where the normal turns
  cv::Mat normals(rows, cols, CV_32FC3, cv::Scalar(0, 0, 0));
  {
    cv::Mat filled(rows, cols, CV_32FC3), mask(rows, cols, CV_32F);
    for (int i = 0; i < n_px; ++i) {
      const bool v = valid_point(pts[i]);
      filled.at<cv::Vec3f>(i) = v ? pts[i] : cv::Vec3f(0, 0, 0);
      mask.at<float>(i) = v ? 1.0f : 0.0f;
    }
    cv::blur(filled, filled, cv::Size(5, 5));
    cv::blur(mask, mask, cv::Size(5, 5));
    const int r = 2;
    for (int y = r; y < rows - r; ++y) {
      for (int x = r; x < cols - r; ++x) {
        const int i = y * cols + x;
        const int js[4] = {i - r, i + r, i - r * cols, i + r * cols};
        bool ok = valid_point(pts[i]);
        for (int j : js) ok = ok && mask.at<float>(j) > 0.5f;
        if (!ok) continue;
        const auto P = [&](int j) {
          const cv::Vec3f v = filled.at<cv::Vec3f>(j) / mask.at<float>(j);
          return Eigen::Vector3f(v[0], v[1], v[2]);
        };
        Eigen::Vector3f n = (P(js[1]) - P(js[0])).cross(P(js[3]) - P(js[2]));
        if (n.norm() < 1e-12f) continue;
        n.normalize();
        if (n.dot(table.n_W.cast<float>()) < 0) n = -n;
        normals.at<cv::Vec3f>(i) = cv::Vec3f(n.x(), n.y(), n.z());
      }
    }
  }
  const float crease_cos = static_cast<float>(std::cos(params.crease_deg * CV_PI / 180.0));
  const auto crease = [&](int x, int y) {
    const int i = y * cols + x;
    const cv::Vec3f n0 = normals.at<cv::Vec3f>(i);
    if (n0.dot(n0) < 0.5f) return false;
    const int r = 2;
    const int js[4] = {x >= r ? i - r : -1, x + r < cols ? i + r : -1, y >= r ? i - r * cols : -1,
                       y + r < rows ? i + r * cols : -1};
    for (int j : js) {
      if (j < 0) continue;
      const cv::Vec3f n1 = normals.at<cv::Vec3f>(j);
      if (n1.dot(n1) > 0.5f && n0.dot(n1) < crease_cos) return true;
    }
    return false;
  };
  cv::Mat colour_edges;
  if (!grey.empty() && grey.size() == points_W.size() && params.colour_edge > 0) {
    cv::Canny(grey, colour_edges, params.colour_edge / 2, params.colour_edge, 3, true);
  }
  const auto parcel = [&](int i) { return valid_point(pts[i]) && h[i] > params.min_height; };

  // cores: parcel points off every height step and colour edge
  cv::Mat core = cv::Mat::zeros(rows, cols, CV_8U);
  const float* st = step.ptr<float>(0);
  for (int i = 0; i < n_px; ++i) {
    const bool edge = !colour_edges.empty() && colour_edges.data[i];
    if (parcel(i) && st[i] < params.edge_step && !edge && !crease(i % cols, i / cols))
      core.data[i] = 1;
  }
  cv::Mat labels;
  const int n_labels = cv::connectedComponents(core, labels, 4, CV_32S);
  int* lab = labels.ptr<int>(0);

  std::vector<Face> faces(static_cast<size_t>(n_labels));
  for (int i = 0; i < n_px; ++i)
    if (lab[i] > 0) faces[static_cast<size_t>(lab[i])].pixels.push_back(i);
  const auto points_of = [&](const std::vector<int>& pix) {
    std::vector<Eigen::Vector3d> v;
    v.reserve(pix.size());
    for (int i : pix) v.push_back(to_eigen(pts[i]));
    return v;
  };
  constexpr int kMinPixels = 12;
  constexpr int kClose = 3;      // raster cells closed when measuring a face's fill
  constexpr int kGrowRings = 4;  // px the faces grow back over the edge bands
  for (int l = 1; l < n_labels; ++l) {
    Face& f = faces[static_cast<size_t>(l)];
    if (static_cast<int>(f.pixels.size()) < kMinPixels) {
      for (int i : f.pixels) lab[i] = 0;
      f.alive = false;
      continue;
    }
    f.plane = fit_plane(points_of(f.pixels));
  }

  // grow faces back over the edge bands: an unassigned parcel pixel joins the neighbouring face
  // whose plane it lies on (nearest plane wins), a few rings deep
  for (int ring = 0; ring < kGrowRings; ++ring) {
    std::vector<std::pair<int, int>> joins;
    for (int y = 0; y < rows; ++y) {
      for (int x = 0; x < cols; ++x) {
        const int i = y * cols + x;
        if (lab[i] != 0 || !parcel(i)) continue;
        const Eigen::Vector3d p = to_eigen(pts[i]);
        int best = 0;
        double best_dist = params.grow_tolerance;
        const int nb[4] = {x > 0 ? i - 1 : -1, x + 1 < cols ? i + 1 : -1, y > 0 ? i - cols : -1,
                           y + 1 < rows ? i + cols : -1};
        for (int j : nb) {
          if (j < 0 || lab[j] <= 0) continue;
          const PlaneFit& pl = faces[static_cast<size_t>(lab[j])].plane;
          const double dist = std::abs(pl.normal.dot(p - pl.centroid));
          if (dist < best_dist) {
            best_dist = dist;
            best = lab[j];
          }
        }
        if (best > 0) joins.emplace_back(i, best);
      }
    }
    if (joins.empty()) break;
    for (const auto& [i, l] : joins) {
      lab[i] = l;
      faces[static_cast<size_t>(l)].pixels.push_back(i);
    }
  }

  // point spacing on the faces (m): mean distance between horizontal neighbours of one face
  double spacing_sum = 0.0;
  long spacing_n = 0;
  for (int y = 0; y < rows; y += 2) {
    for (int x = 0; x + 1 < cols; ++x) {
      const int i = y * cols + x;
      if (lab[i] > 0 && lab[i + 1] == lab[i]) {
        const double dd = (to_eigen(pts[i]) - to_eigen(pts[i + 1])).norm();
        if (dd < 0.02) {
          spacing_sum += dd;
          ++spacing_n;
        }
      }
    }
  }
  if (spacing_n == 0) return out;
  const double spacing = spacing_sum / static_cast<double>(spacing_n);

  // merge pieces that one colour edge (tape, label, shadow) cut apart: neighbours on one plane
  // whose union is one rectangle, across a gap of up to merge_gap without points or on their
  // plane (a strip of tape is textureless: no points across its width)
  const int merge_gap_px = std::max(1, static_cast<int>(std::ceil(params.merge_gap / spacing)));
  std::map<std::pair<int, int>, int> contact;  // (a < b) -> shared boundary length, px
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      const int i = y * cols + x;
      if (lab[i] <= 0) continue;
      const PlaneFit& pl = faces[static_cast<size_t>(lab[i])].plane;
      // the next face right and down, across the gap: pixels without points or on this face's
      // plane (a point off it, the table or a side face, is something else between them)
      for (int dir = 0; dir < 2; ++dir) {
        for (int k = 1; k <= merge_gap_px + 1; ++k) {
          const int xx = dir == 0 ? x + k : x, yy = dir == 0 ? y : y + k;
          if (xx >= cols || yy >= rows) break;
          const int j = yy * cols + xx;
          if (lab[j] == 0 && valid_point(pts[j]) &&
              (!parcel(j) ||
               std::abs(pl.normal.dot(to_eigen(pts[j]) - pl.centroid)) > params.grow_tolerance))
            break;
          if (lab[j] == 0) continue;
          if (lab[j] > 0 && lab[j] != lab[i])
            ++contact[{std::min(lab[i], lab[j]), std::max(lab[i], lab[j])}];
          break;
        }
      }
    }
  }
  std::vector<std::pair<int, std::pair<int, int>>> pairs;
  for (const auto& [ab, len] : contact) pairs.push_back({len, ab});
  std::sort(pairs.begin(), pairs.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  std::vector<int> parent(static_cast<size_t>(n_labels));
  std::iota(parent.begin(), parent.end(), 0);
  const double coplanar_cos = std::cos(8.0 * CV_PI / 180.0);
  constexpr double kWellDetermined = 0.01;  // m, minor_sd of a piece about 35 mm across
  for (const auto& [len, ab] : pairs) {
    if (len < 3) continue;
    const int a = find_root(&parent, ab.first), b = find_root(&parent, ab.second);
    if (a == b) continue;
    Face& fa = faces[static_cast<size_t>(a)];
    Face& fb = faces[static_cast<size_t>(b)];
    const Face& big = fa.pixels.size() >= fb.pixels.size() ? fa : fb;
    const Face& small = &big == &fa ? fb : fa;
    // one plane: both normals agree where both are well determined (a thin strip's plane is
    // poorly determined across it), and the smaller piece's points lie on the larger's plane
    if (small.plane.minor_sd >= kWellDetermined &&
        std::abs(fa.plane.normal.dot(fb.plane.normal)) < coplanar_cos)
      continue;
    double sq = 0.0;
    for (int i : small.pixels) {
      const double dist = big.plane.normal.dot(to_eigen(pts[i]) - big.plane.centroid);
      sq += dist * dist;
    }
    if (std::sqrt(sq / static_cast<double>(small.pixels.size())) > params.grow_tolerance) continue;
    std::vector<int> pix = fa.pixels;
    pix.insert(pix.end(), fb.pixels.begin(), fb.pixels.end());
    const std::vector<Eigen::Vector3d> up = points_of(pix);
    const PlaneFit pu = fit_plane(up);
    const FaceRect r = fit_rect(up, pu, spacing, merge_gap_px / 2 + 1);
    if (!r.ok || r.fill < params.merge_fill || r.long_side > params.max_side) continue;
    parent[static_cast<size_t>(b)] = a;
    fa.pixels = std::move(pix);
    fa.plane = pu;
    fa.merged = true;
    fb.alive = false;
  }

  // the fraction of a face's outer outline where the first point off its plane, a few pixels
  // out, lies above it: something rests on the face or stands in front of it, and the face may
  // go on under it. In the default cell's piles most faces seen in part are covered by a parcel
  // leaning or lying on them, on any side (the side toward the viewer alone missed those), and
  // a parcel lying on a face inside the rectangle of the part seen leaves that rectangle no
  // more than the part seen. Holes in the face (a label or a strip of tape that the face did not
  // take in, a parcel lying inside its outline) are no outline: the face goes round them. The
  // image's own border is hidden outline: what it cuts is seen in part. (Not where the image
  // ends a few pixels past the face, beyond pixels without points: on seeds 1-20 of the default
  // scene that drops one whole face at the table's far edge and no false one.)
  const int probe_px = std::max(2, static_cast<int>(std::ceil(0.02 / spacing)));
  constexpr double kHideStep = 0.015;  // m above the face's plane
  const auto hidden_outline = [&](int l, const PlaneFit& pl) {
    const auto in_face = [&](int j) { return lab[j] > 0 && find_root(&parent, lab[j]) == l; };
    const std::vector<int>& pix = faces[static_cast<size_t>(l)].pixels;
    // the face's mask over its bounding box, a pixel of margin round it, holes filled: the
    // outside is what a flood from the margin reaches
    int x0 = cols, y0 = rows, x1 = -1, y1 = -1;
    for (int i : pix) {
      x0 = std::min(x0, i % cols), x1 = std::max(x1, i % cols);
      y0 = std::min(y0, i / cols), y1 = std::max(y1, i / cols);
    }
    cv::Mat outside = cv::Mat::zeros(y1 - y0 + 3, x1 - x0 + 3, CV_8U);
    for (int i : pix) outside.at<uchar>(i / cols - y0 + 1, i % cols - x0 + 1) = 1;
    cv::floodFill(outside, cv::Point(0, 0), cv::Scalar(2), nullptr, cv::Scalar(0), cv::Scalar(0), 4);
    const auto is_outside = [&](int xx, int yy) {
      const int u = xx - x0 + 1, v = yy - y0 + 1;
      return u < 0 || v < 0 || u >= outside.cols || v >= outside.rows || outside.at<uchar>(v, u) == 2;
    };
    const auto inside = [&](int xx, int yy) { return xx >= 0 && yy >= 0 && xx < cols && yy < rows; };
    const int dx[4] = {1, -1, 0, 0}, dy[4] = {0, 0, 1, -1};
    int outline = 0, hidden = 0;
    for (int i : pix) {
      const int x = i % cols, y = i / cols;
      for (int k = 0; k < 4; ++k) {
        if (!inside(x + dx[k], y + dy[k])) {
          // the image ends here: the face may go on past it
          ++outline;
          ++hidden;
          continue;
        }
        if (!is_outside(x + dx[k], y + dy[k])) continue;
        ++outline;
        for (int step = 1; step <= probe_px; ++step) {
          const int xx = x + step * dx[k], yy = y + step * dy[k];
          if (!inside(xx, yy)) break;
          const int j = yy * cols + xx;
          if (in_face(j) || !valid_point(pts[j])) continue;
          const double above = pl.normal.dot(to_eigen(pts[j]) - pl.centroid);
          if (above < -params.grow_tolerance) break;  // lower: its own edge
          // another face on its plane: a neighbour at its height; but a face turned from it
          // that meets it there (the low end of a parcel leaning on it) goes on up over it
          if (above < params.grow_tolerance && lab[j] > 0) {
            const PlaneFit& other = faces[static_cast<size_t>(find_root(&parent, lab[j]))].plane;
            if (std::abs(other.normal.dot(pl.normal)) >= coplanar_cos) break;
          }
          if (above > kHideStep) {
            ++hidden;
            break;
          }
        }
      }
    }
    return outline ? hidden / static_cast<double>(outline) : 0.0;
  };

  // one rectangle per surviving face
  const double tilt_cos = std::cos(params.max_face_tilt_deg * CV_PI / 180.0);
  const double min_area_px = 0.7 * (params.min_side / spacing) * (params.min_side / spacing);
  for (int l = 1; l < n_labels; ++l) {
    const Face& f = faces[static_cast<size_t>(l)];
    if (!f.alive || find_root(&parent, l) != l) continue;
    if (static_cast<double>(f.pixels.size()) < min_area_px) continue;
    const std::vector<Eigen::Vector3d> fp = points_of(f.pixels);
    PlaneFit pl = fit_plane(fp);
    if (pl.normal.dot(p_W_viewer - pl.centroid) < 0) pl.normal = -pl.normal;
    if (std::abs(pl.normal.dot(table.n_W)) < tilt_cos) continue;
    if (pl.rms > params.max_plane_rms) continue;
    const FaceRect r = fit_rect(fp, pl, spacing, f.merged ? merge_gap_px / 2 + 1 : kClose);
    if (!r.ok || r.fill < params.min_fill || r.short_side < params.min_side ||
        r.long_side > params.max_side)
      continue;
    // too small for a face of the cell's parcels: a label or a sliver of a face
    if (r.long_side < params.min_long_side) continue;
    // partly hidden: its rectangle is the part seen, not the face
    if (hidden_outline(l, pl) > params.max_hidden_outline) continue;
    ParcelDetection det;
    try {
      det = detection_from_corners(r.corners_W, p_W_viewer);
    } catch (const std::invalid_argument&) {
      continue;
    }
    det.size.z() = table.height(det.X_WP.translation());
    det.score = std::clamp(r.fill, 0.0, 1.0);
    out.push_back(det);
  }

  // two faces meeting at a corner at right angles (within kSideTurnDeg) are the top and a side
  // of one tilted parcel: keep the flatter one. Two parcels' faces can meet at a corner at any
  // other angle (a parcel tilted against a flat neighbour): on seeds 1-40 of the default scene
  // every top and side of one parcel met at 82-90 degrees, and every other pair at 39-70
  constexpr double kSideTurnDeg = 15.0;
  const double side_dot = std::sin(kSideTurnDeg * CV_PI / 180.0);
  std::vector<bool> keep(out.size(), true);
  for (size_t a = 0; a < out.size(); ++a) {
    for (size_t b = 0; b < out.size(); ++b) {
      if (a == b || !keep[a] || !keep[b]) continue;
      const Eigen::Vector3d na = out[a].X_WP.linear().col(2), nb = out[b].X_WP.linear().col(2);
      // a piece inside a face on its plane (a label the merge missed): keep the face
      const Eigen::Vector3d c = out[a].X_WP.inverse() * out[b].X_WP.translation();
      if (std::abs(c.z()) < params.grow_tolerance && std::abs(c.x()) < out[a].size.x() / 2 &&
          std::abs(c.y()) < out[a].size.y() / 2 &&
          out[b].size.x() * out[b].size.y() < out[a].size.x() * out[a].size.y()) {
        keep[b] = false;
        continue;
      }
      if (std::abs(na.dot(nb)) > side_dot) continue;
      bool shared = false;
      for (const auto& ca : out[a].corners_W)
        for (const auto& cb : out[b].corners_W) shared = shared || (ca - cb).norm() < 0.02;
      if (shared) keep[na.dot(table.n_W) < nb.dot(table.n_W) ? a : b] = false;
    }
  }
  for (size_t k = out.size(); k-- > 0;)
    if (!keep[k]) out.erase(out.begin() + static_cast<long>(k));

  // a face is not fully exposed when another face rises above it inside its outline
  for (auto& a : out) {
    const Eigen::Isometry3d X_PW = a.X_WP.inverse();
    for (const auto& b : out) {
      if (&a == &b) continue;
      const Eigen::Vector3d c = X_PW * b.X_WP.translation();
      if (c.z() > 0.015 && std::abs(c.x()) < a.size.x() / 2 && std::abs(c.y()) < a.size.y() / 2)
        a.fully_exposed = false;
    }
  }
  return out;
}

namespace {


constexpr double kEdgeStep = 0.0005;  // m between the offsets searched across an edge
constexpr double kEdgeSide = 0.0015;  // m either side of an edge where its two surfaces are seen
// m of the band, from kEdgeSide inside an edge, where the face's texture is measured (a QR
// code's modules: 1.7 mm on the default labels)
constexpr double kTextureBand = 0.005;

// The offset of an edge in a profile of edge strengths over offsets (index `zero` = where the
// cloud put it): the local maximum of at least half the strongest, and of min_contrast, nearest
// to `zero` (zero < 0: the strongest), to a sub-sample by a parabola. Returns false when there
// is none.
bool nearest_edge(const std::vector<double>& profile, int zero, double min_contrast, double* at) {
  const int n = static_cast<int>(profile.size());
  double peak = 0.0;
  for (double v : profile) peak = std::max(peak, v);
  if (peak < min_contrast) return false;
  int best = -1;
  for (int j = 1; j + 1 < n; ++j) {
    const double v = profile[static_cast<size_t>(j)];
    if (v < min_contrast || v < 0.5 * peak || v < profile[static_cast<size_t>(j - 1)] ||
        v < profile[static_cast<size_t>(j + 1)])
      continue;
    if (best < 0 || (zero >= 0 ? std::abs(j - zero) < std::abs(best - zero) : v > profile[static_cast<size_t>(best)]))
      best = j;
  }
  if (best < 0) return false;
  const double l = profile[static_cast<size_t>(best - 1)], m = profile[static_cast<size_t>(best)],
               r = profile[static_cast<size_t>(best + 1)];
  const double den = l - 2 * m + r;
  *at = best + (den < 0 ? std::clamp(0.5 * (l - r) / den, -0.5, 0.5) : 0.0);
  return true;
}

// least-squares circle (x - a)^2 + (y - b)^2 = r^2 through 2-D points (algebraic fit); false
// when they do not determine one
bool fit_circle(const std::vector<Eigen::Vector2d>& p, Eigen::Vector2d* centre, double* radius) {
  if (p.size() < 3) return false;
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const auto& q : p) {
    const Eigen::Vector3d row(q.x(), q.y(), 1.0);
    A += row * row.transpose();
    b += row * -(q.squaredNorm());
  }
  const Eigen::Vector3d s = A.ldlt().solve(b);
  if (!s.allFinite()) return false;
  *centre = Eigen::Vector2d(-s[0] / 2, -s[1] / 2);
  const double r2 = centre->squaredNorm() - s[2];
  if (!(r2 > 0)) return false;
  *radius = std::sqrt(r2);
  return true;
}

}  // namespace

int refine_sides(const cv::Mat& image_in, const CameraModel& model, const Eigen::Isometry3d& X_WC,
                 const DepthClustersParams& params, std::array<Eigen::Vector3d, 4>* corners_W) {
  if (params.edge_search <= 0.0 || image_in.empty() || image_in.depth() != CV_8U ||
      (image_in.channels() != 1 && image_in.channels() != 3))
    return 0;
  std::array<Eigen::Vector3d, 4>& c = *corners_W;
  const Eigen::Vector3d o = (c[0] + c[1] + c[2] + c[3]) / 4.0;
  Eigen::Vector3d n = (c[1] - c[0]).cross(c[2] - c[0]) + (c[2] - c[0]).cross(c[3] - c[0]);
  if (n.norm() < 1e-12) return 0;
  n.normalize();
  const double inward = params.edge_search_inward, outward_max = params.edge_search;
  const int n_off = static_cast<int>(std::lround((inward + outward_max) / kEdgeStep)) + 1;
  EdgeImage image(model, X_WC);
  {
    std::vector<Eigen::Vector3d> ends;
    const double reach = std::max(inward, outward_max) + 2 * kEdgeSide;
    for (int i = 0; i < 4; ++i) ends.push_back(c[i] + (c[i] - o).normalized() * (1.5 * reach));
    if (!image.load(image_in, ends)) return 0;
  }
  const std::vector<Eigen::Vector3d> grid = inner_grid(c);
  const float face_grey = image.face_level(0, grid, false);
  if (std::isnan(face_grey)) return 0;
  // (on a colour image: the face's colour, R - B, the upper quartile: its label and tape are
  // neutral)
  const float face_colour = image.channels() > 1 ? image.face_level(1, grid, true) : kNaN;

  std::array<double, 4> shift{0, 0, 0, 0};
  std::array<Eigen::Vector3d, 4> out_dir;
  int moved = 0;
  for (int s = 0; s < 4; ++s) {
    const Eigen::Vector3d a = c[s], b = c[(s + 1) % 4];
    const double len = (b - a).norm();
    Eigen::Vector3d w = n.cross(b - a).normalized();
    if (w.dot(0.5 * (a + b) - o) < 0) w = -w;
    out_dir[s] = w;
    if (len < 0.02) continue;
    // samples along the side's middle (its ends meet the neighbouring sides' edges); at each,
    // the offsets across it (from a band of kEdgeSide + kTextureBand further in, where the
    // texture inside the innermost offsets is measured), and a point kEdgeSide inside and
    // outside each offset
    const int band0 = static_cast<int>(std::lround(kEdgeSide / kEdgeStep));
    const int band1 = band0 + static_cast<int>(std::lround(kTextureBand / kEdgeStep));
    const int n_line = band1 + n_off;
    const int per_k = n_line + 2 * n_off;
    const int n_along = std::max(8, static_cast<int>(0.7 * len / 0.002));
    std::vector<Eigen::Vector3d> pts;
    pts.reserve(static_cast<size_t>(n_along * per_k));
    for (int k = 0; k < n_along; ++k) {
      const Eigen::Vector3d p = a + (b - a) * (0.15 + 0.7 * (k + 0.5) / n_along);
      for (int i = 0; i < n_line; ++i) pts.push_back(p + w * (-inward + (i - band1) * kEdgeStep));
      for (int j = 0; j < n_off; ++j) {
        const Eigen::Vector3d q = p + w * (-inward + j * kEdgeStep);
        pts.push_back(q - w * kEdgeSide);
        pts.push_back(q + w * kEdgeSide);
      }
    }
    std::vector<cv::Point2d> img;
    if (!image.project(pts, &img)) continue;
    // at each offset, across-side gradient magnitude (grey or colour) where the surface just
    // inside looks like the face: its grey and colour, and no more texture than cardboard (a
    // neighbour's face of the face's grey but not its colour, a label's or a strip of tape's
    // edge inside the face, or the far edge of a strip of another surface the face was grown
    // onto, has something else on its inner side; a QR code's modules blur to the face's grey).
    // The texture: the grey's variation beyond its net change over kTextureBand from kEdgeSide
    // inside (one edge there, a label's near the side, is no texture)
    std::vector<std::vector<float>> across(static_cast<size_t>(n_off));
    // along `line`, the running sum of the grey's steps, and the running count of steps off the
    // loaded image (a band with one has no measured texture)
    std::vector<float> line(static_cast<size_t>(n_line)), steps(static_cast<size_t>(n_line), 0.0f);
    std::vector<int> gaps(static_cast<size_t>(n_line), 0);
    for (int k = 0; k < n_along; ++k) {
      const cv::Point2d* row = &img[static_cast<size_t>(k * per_k)];
      for (int i = 0; i < n_line; ++i) {
        const size_t u = static_cast<size_t>(i);
        line[u] = image.value(0, row[i]);
        if (i == 0) continue;
        const float d = std::abs(line[u] - line[u - 1]);
        steps[u] = steps[u - 1] + (std::isnan(d) ? 0.0f : d);
        gaps[u] = gaps[u - 1] + (std::isnan(d) ? 1 : 0);
      }
      const cv::Point2d* in_out = row + n_line;
      for (int j = 0; j < n_off; ++j) {
        const size_t at = static_cast<size_t>(band1 + j);  // the offset's index in `line`
        const float g = image.across(row[at], in_out[2 * j], in_out[2 * j + 1]);
        const float in = image.value(0, in_out[2 * j]);
        if (std::isnan(g) || std::isnan(in)) continue;
        const size_t b0 = at - static_cast<size_t>(band0), b1 = at - static_cast<size_t>(band1);
        const float variation = gaps[b0] != gaps[b1] ? 0.0f
                                                     : steps[b0] - steps[b1] - std::abs(line[b0] - line[b1]);
        // (the colour, read only where the grey already looks like the face's)
        const bool face_inside =
            std::abs(in - face_grey) <= params.edge_face_grey &&
            !(variation > params.edge_face_texture) &&
            (std::isnan(face_colour) ||
             std::abs(image.value(1, in_out[2 * j]) - face_colour) <= params.edge_face_colour);
        across[static_cast<size_t>(j)].push_back(face_inside ? g : 0.0f);
      }
    }
    std::vector<double> profile(static_cast<size_t>(n_off), 0.0);
    for (int j = 0; j < n_off; ++j) {
      auto& v = across[static_cast<size_t>(j)];
      if (v.size() * 2 < static_cast<size_t>(n_along)) continue;
      const size_t q = std::min(v.size() - 1, static_cast<size_t>((1.0 - params.edge_quantile) * (v.size() - 1)));
      std::nth_element(v.begin(), v.begin() + static_cast<long>(q), v.end());
      profile[static_cast<size_t>(j)] = v[q];
    }
    double at = 0.0;
    if (!nearest_edge(profile, static_cast<int>(std::lround(inward / kEdgeStep)), params.edge_min_contrast, &at))
      continue;
    shift[static_cast<size_t>(s)] = -inward + at * kEdgeStep;
    ++moved;
  }
  // corner i lies on sides i-1 and i
  std::array<Eigen::Vector3d, 4> moved_c;
  for (int i = 0; i < 4; ++i)
    moved_c[i] = c[i] + out_dir[(i + 3) % 4] * shift[(i + 3) % 4] + out_dir[i] * shift[i];
  c = moved_c;
  return moved;
}



namespace {

// One pass of refine_disc from the circle (o, radius) in the plane of axes ea, eb: the rim's
// points on the rays, and the circle fitted to them (trimmed of outliers). False when too few
// rays found the rim.
struct DiscFit {
  Eigen::Vector3d o;
  double r = 0.0, rms = 0.0;
  int points = 0;
};
bool disc_pass(const EdgeImage& image, size_t face_channel, bool by_colour, const Eigen::Vector3d& o,
               const Eigen::Vector3d& ea, const Eigen::Vector3d& eb, double radius,
               const DepthClustersParams& params, DiscFit* fit) {
  constexpr int kRays = 48;
  constexpr double kRoundRays = 0.75;  // share of the rays that must find the rim
  const double inward = std::min(params.edge_search_inward, 0.5 * radius), outward_max = params.edge_search;
  const int n_off = static_cast<int>(std::lround((inward + outward_max) / kEdgeStep)) + 1;
  // the face's level from rings about its rim (a label covers much of a small disc's middle;
  // the cloud's outline may lie inside the rim or outside it)
  std::vector<Eigen::Vector3d> ring;
  for (int k = 0; k < 72; ++k) {
    const double a = 2.0 * CV_PI * k / 72;
    for (double f : {0.8, 1.0, 1.2})
      ring.push_back(o + f * radius * (std::cos(a) * ea + std::sin(a) * eb));
  }
  const float face_level = image.face_level(face_channel, ring, by_colour);
  if (std::isnan(face_level)) return false;
  std::vector<Eigen::Vector2d> rim;  // in the axes ea, eb, m from o
  for (int k = 0; k < kRays; ++k) {
    const double a = 2.0 * CV_PI * k / kRays;
    const Eigen::Vector2d dir(std::cos(a), std::sin(a));
    const Eigen::Vector3d w = dir.x() * ea + dir.y() * eb;
    std::vector<Eigen::Vector3d> pts;
    pts.reserve(static_cast<size_t>(3 * n_off));
    for (int j = 0; j < n_off; ++j) {
      const Eigen::Vector3d q = o + w * (radius - inward + j * kEdgeStep);
      pts.push_back(q);
      pts.push_back(q - w * kEdgeSide);
      pts.push_back(q + w * kEdgeSide);
    }
    std::vector<cv::Point2d> img;
    if (!image.project(pts, &img)) continue;
    std::vector<double> profile(static_cast<size_t>(n_off), 0.0);
    for (int j = 0; j < n_off; ++j) {
      const float g = image.across(img[3 * j], img[3 * j + 1], img[3 * j + 2]);
      const float in = image.value(face_channel, img[3 * j + 1]);
      if (!std::isnan(g) && !std::isnan(in) && std::abs(in - face_level) <= params.edge_face_grey)
        profile[static_cast<size_t>(j)] = g;
    }
    double at = 0.0;
    // the rim is the strongest edge with the face inside (a label's edge is weaker, and its
    // corners may come near the rim)
    if (!nearest_edge(profile, -1, params.edge_min_contrast, &at)) continue;
    rim.push_back(dir * (radius - inward + at * kEdgeStep));
  }
  if (static_cast<double>(rim.size()) < kRoundRays * kRays) return false;
  // fit, then again without the points more than 2.5 median residuals (at least 1 mm) off
  Eigen::Vector2d centre;
  double r = 0.0;
  if (!fit_circle(rim, &centre, &r)) return false;
  std::vector<double> res;
  for (const auto& p : rim) res.push_back(std::abs((p - centre).norm() - r));
  std::vector<double> sorted = res;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
  const double cut = std::max(0.001, 2.5 * sorted[sorted.size() / 2]);
  std::vector<Eigen::Vector2d> kept;
  for (size_t i = 0; i < rim.size(); ++i)
    if (res[i] <= cut) kept.push_back(rim[i]);
  if (static_cast<double>(kept.size()) < kRoundRays * kRays || !fit_circle(kept, &centre, &r)) return false;
  double sq = 0.0;
  for (const auto& p : kept) sq += std::pow((p - centre).norm() - r, 2);
  fit->o = o + centre.x() * ea + centre.y() * eb;
  fit->r = r;
  fit->rms = std::sqrt(sq / static_cast<double>(kept.size()));
  fit->points = static_cast<int>(kept.size());
  return true;
}

}  // namespace

int refine_disc(const cv::Mat& image_in, const CameraModel& model, const Eigen::Isometry3d& X_WC,
                const DepthClustersParams& params, std::array<Eigen::Vector3d, 4>* corners_W) {
  constexpr double kRoundRms = 0.001;  // m, rim points off the circle fitted to them (a square
                                       // face's sides lie a to a * sqrt(2) from its centre)
  constexpr double kRetryRms = 0.003;  // m: a first pass further off is tried no more
  if (params.edge_search <= 0.0 || image_in.empty() || image_in.depth() != CV_8U ||
      (image_in.channels() != 1 && image_in.channels() != 3))
    return 0;
  std::array<Eigen::Vector3d, 4>& c = *corners_W;
  const Eigen::Vector3d o = (c[0] + c[1] + c[2] + c[3]) / 4.0;
  // the square's axes (half sides) and the disc's radius
  const Eigen::Vector3d ha = 0.5 * (c[1] + c[2]) - o, hb = 0.5 * (c[2] + c[3]) - o;
  const double radius = 0.5 * (ha.norm() + hb.norm());
  if (radius < 0.005) return 0;
  const Eigen::Vector3d ea = ha.normalized(), eb = hb.normalized();
  // edges in grey and, on a colour image, in colour (R - B): cardboard and a grey table can
  // have one grey level; the face is told by its colour there (a label and the table are
  // neutral, the parcel's shaded side darker), else by its grey
  const bool by_colour = image_in.channels() == 3;
  const size_t face_channel = by_colour ? 1 : 0;
  EdgeImage image(model, X_WC);
  {
    const double reach = radius + 2 * params.edge_search + 2 * kEdgeSide;
    std::vector<Eigen::Vector3d> ends;
    for (int k = 0; k < 4; ++k) ends.push_back(o + reach * ((k & 1 ? ea : -ea) + (k & 2 ? eb : -eb)));
    if (!image.load(image_in, ends)) return 0;
  }
  // twice: the second pass from the first's circle (the face's level from rings about the rim
  // itself), and the one that fits better stands (a second pass has drifted onto a label's
  // edge from a first that had the rim to 0.2 mm). A first pass more than kRetryRms off a
  // circle is a box's face (its sides lay 4.4-10 mm off one on seeds 1 and 2 of the default
  // scene); the discs of the cylinder scenes were at most 2.1 mm off before their second pass
  DiscFit fit, again;
  if (!disc_pass(image, face_channel, by_colour, o, ea, eb, radius, params, &fit)) return 0;
  if (fit.rms <= kRetryRms && disc_pass(image, face_channel, by_colour, fit.o, ea, eb, fit.r, params, &again) &&
      again.rms < fit.rms)
    fit = again;
  if (fit.rms > kRoundRms || (fit.o - o).norm() > params.edge_search ||
      std::abs(fit.r - radius) > params.edge_search)
    return 0;
  c = {fit.o - fit.r * (ea + eb), fit.o + fit.r * (ea - eb), fit.o + fit.r * (ea + eb), fit.o - fit.r * (ea - eb)};
  return fit.points;
}

DepthClustersPipeline::DepthClustersPipeline(DepthClustersParams params)
    : params_(std::move(params)) {
  if (params_.downscale != 1 && params_.downscale != 2 && params_.downscale != 4)
    throw std::invalid_argument("depth_clusters: downscale must be 1, 2 or 4");
  if (params_.sgbm_block < 1 || params_.sgbm_block % 2 == 0)
    throw std::invalid_argument("depth_clusters: sgbm_block must be odd and positive");
}

std::vector<std::string> DepthClustersPipeline::cameras() const {
  return {params_.rig + "_left", params_.rig + "_right"};
}

std::shared_ptr<const DepthClustersPipeline::Rig> DepthClustersPipeline::rig_for(
    const CalibratedCamera& left, const CalibratedCamera& right, const StereoPair& pair) const {
  std::vector<double> key = rectification_key(left, right, pair);
  {
    std::lock_guard<std::mutex> lock(cache_mutex_);
    if (cache_rig_ && key == cache_key_) return cache_rig_;
  }
  auto rig = std::make_shared<Rig>();
  rig->full = make_rectified_stereo(left, right, pair);
  const int s = params_.downscale;
  rig->scale = s;
  rig->size = cv::Size(rig->full.size.width / s, rig->full.size.height / s);
  rig->f = rig->full.f / s;
  rig->cx = (rig->full.cx + 0.5) / s - 0.5;
  rig->cy = (rig->full.cy + 0.5) / s - 0.5;
  cv::convertMaps(shrink_map(rig->full.map_lx, s, rig->size), shrink_map(rig->full.map_ly, s, rig->size),
                  rig->map_l1, rig->map_l2, CV_16SC2);
  cv::convertMaps(shrink_map(rig->full.map_rx, s, rig->size), shrink_map(rig->full.map_ry, s, rig->size),
                  rig->map_r1, rig->map_r2, CV_16SC2);
  std::lock_guard<std::mutex> lock(cache_mutex_);
  cache_key_ = std::move(key);
  cache_rig_ = rig;
  return rig;
}

PerceptionResult DepthClustersPipeline::run(const PerceptionInput& input) const {
  const auto t_start = std::chrono::steady_clock::now();
  PerceptionResult result;
  result.pipeline = name();
  if (!input.calibration) throw std::invalid_argument("depth_clusters: no calibration given");
  const auto finish = [&]() {
    result.timings_ms["total"] = ms_since(t_start);
    return result;
  };

  // the pair, its cameras and their frames
  const StereoPair* pair = input.calibration->pair(params_.rig);
  if (!pair) {
    result.flags.push_back("calibration_mismatch: no stereo pair '" + params_.rig + "'");
    return finish();
  }
  const CalibratedCamera* cam_l = input.calibration->camera(pair->left);
  const CalibratedCamera* cam_r = input.calibration->camera(pair->right);
  if (!cam_l || !cam_r) {
    result.flags.push_back("calibration_mismatch: stereo pair '" + params_.rig +
                           "' names uncalibrated cameras");
    return finish();
  }
  const Frame* f_l = input.frame(pair->left);
  const Frame* f_r = input.frame(pair->right);
  if (!f_l || f_l->bgr.empty()) result.flags.push_back("no_frame: " + pair->left);
  if (!f_r || f_r->bgr.empty()) result.flags.push_back("no_frame: " + pair->right);
  if (!result.flags.empty()) return finish();
  for (const auto& [f, cam] : {std::pair{f_l, cam_l}, std::pair{f_r, cam_r}}) {
    if (f->bgr.size() != cam->model.size) {
      result.flags.push_back("calibration_mismatch: " + f->camera + " image is " +
                             std::to_string(f->bgr.cols) + "x" + std::to_string(f->bgr.rows) +
                             ", calibrated " + std::to_string(cam->model.size.width) + "x" +
                             std::to_string(cam->model.size.height));
    }
  }
  if (!result.flags.empty()) return finish();
  std::shared_ptr<const Rig> rig;
  try {
    rig = rig_for(*cam_l, *cam_r, *pair);
  } catch (const std::exception& e) {
    result.flags.push_back(std::string("calibration_mismatch: ") + e.what());
    return finish();
  }

  // grey, exposure, shrink, rectify
  auto t = std::chrono::steady_clock::now();
  cv::Mat grey_l, grey_r;
  const auto to_grey = [](const cv::Mat& in, cv::Mat* out) {
    if (in.channels() == 3) cv::cvtColor(in, *out, cv::COLOR_BGR2GRAY);
    else if (in.channels() == 4) cv::cvtColor(in, *out, cv::COLOR_BGRA2GRAY);
    else *out = in;
    if (out->depth() != CV_8U) out->convertTo(*out, CV_8U);
  };
  to_grey(f_l->bgr, &grey_l);
  to_grey(f_r->bgr, &grey_r);
  const double mean = cv::mean(grey_l)[0];
  const double saturated = cv::countNonZero(grey_l >= 250) / static_cast<double>(grey_l.total());
  if (mean < params_.min_mean_grey) {
    result.flags.push_back("underexposed: mean grey " + fmt(mean, 1));
    return finish();
  }
  if (saturated > params_.max_saturated) {
    result.flags.push_back("overexposed: " + fmt(100 * saturated, 0) + "% saturated");
    return finish();
  }
  const cv::Mat grey_full = grey_l;  // the sides are refined at full resolution
  if (rig->scale > 1) {
    cv::resize(grey_l, grey_l, rig->size, 0, 0, cv::INTER_AREA);
    cv::resize(grey_r, grey_r, rig->size, 0, 0, cv::INTER_AREA);
  }
  cv::Mat rect_l, rect_r;
  cv::remap(grey_l, rect_l, rig->map_l1, rig->map_l2, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  cv::remap(grey_r, rect_r, rig->map_r1, rig->map_r2, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  result.timings_ms["rectify"] = ms_since(t);

  // disparity range: from the table (farthest) to max_height above it (nearest), over the image
  t = std::chrono::steady_clock::now();
  const RectifiedStereo& full = rig->full;
  double z_far = 0.0, z_near = std::numeric_limits<double>::infinity();
  const cv::Point2d probes[5] = {{0, 0},
                                 {full.size.width - 1.0, 0},
                                 {0, full.size.height - 1.0},
                                 {full.size.width - 1.0, full.size.height - 1.0},
                                 {full.cx, full.cy}};
  for (const auto& uv : probes) {
    const double zf = plane_depth(full, uv, input.table_z);
    const double zn = plane_depth(full, uv, input.table_z + params_.max_height);
    if (zf > 0) z_far = std::max(z_far, zf);
    if (zn > 0) z_near = std::min(z_near, zn);
  }
  if (z_far <= 0.0 || !std::isfinite(z_near) || z_near >= z_far) {
    result.flags.push_back("calibration_mismatch: the stereo pair does not see the table plane z=" +
                           fmt(input.table_z));
    return finish();
  }
  // the table is bounded by the image corners; beyond it (floor) nothing needs matching
  const auto [d_min_full, d_max_full] = disparity_range(full, z_near, z_far, 4 * rig->scale);
  const int s = rig->scale;
  const int d_min = d_min_full / s;
  const int num = std::max(16, ((d_max_full / s - d_min + 1) + 15) / 16 * 16);
  if (d_min + num >= rig->size.width / 2) {
    result.flags.push_back("calibration_mismatch: disparity range " + std::to_string(d_min) + ".." +
                           std::to_string(d_min + num) + " px exceeds the image");
    return finish();
  }
  const int blk = params_.sgbm_block;
  auto sgbm = cv::StereoSGBM::create(d_min, num, blk, params_.sgbm_p1 * blk * blk,
                                     params_.sgbm_p2 * blk * blk, params_.sgbm_disp12_max_diff, 31,
                                     params_.sgbm_uniqueness, params_.sgbm_speckle_window,
                                     params_.sgbm_speckle_range, cv::StereoSGBM::MODE_SGBM_3WAY);
  cv::Mat disp;
  sgbm->compute(rect_l, rect_r, disp);
  if (params_.median >= 3) cv::medianBlur(disp, disp, std::min(params_.median, 5));
  result.timings_ms["disparity"] = ms_since(t);

  // textureless pixels (a plain table) match anywhere: no point there. The threshold scales
  // with the local grey (min_texture at a mean of kTextureGrey, never below a quarter of it): a
  // face's texture dims with its light, and a fixed threshold takes a dimly lit face for a plain
  // one (dim_light: only the labels kept points, and were taken for faces)
  cv::Mat textured;
  if (params_.min_texture > 0) {
    constexpr float kTextureGrey = 100.0f;
    cv::Mat g, mu, mu2, thr;
    rect_l.convertTo(g, CV_32F);
    const cv::Size win(2 * params_.texture_radius + 1, 2 * params_.texture_radius + 1);
    cv::boxFilter(g, mu, CV_32F, win);
    cv::boxFilter(g.mul(g), mu2, CV_32F, win);
    cv::max(mu, kTextureGrey / 4, thr);
    thr *= params_.min_texture / kTextureGrey;
    textured = (mu2 - mu.mul(mu)) >= thr.mul(thr);
  }
  result.timings_ms["disparity"] = ms_since(t);

  // organized cloud in W
  t = std::chrono::steady_clock::now();
  cv::Mat points(rig->size, CV_32FC3);
  const Eigen::Matrix3d R = full.X_WR.linear();
  const Eigen::Vector3d o = full.X_WR.translation();
  const double fb = rig->f * full.baseline;
  // a disparity at the bottom of the search range is a textureless match, not a measurement
  const int invalid_below = (d_min + 1) * 16;
  int valid = 0, outside = 0;  // points kept; matched points dropped outside the work area
  const double parcel_z = input.table_z + params_.min_height;  // W z a parcel's points stand over
  for (int y = 0; y < disp.rows; ++y) {
    const short* drow = disp.ptr<short>(y);
    cv::Vec3f* prow = points.ptr<cv::Vec3f>(y);
    for (int x = 0; x < disp.cols; ++x) {
      if (drow[x] < invalid_below || drow[x] <= 0 || (!textured.empty() && !textured.at<uchar>(y, x))) {
        prow[x] = cv::Vec3f(kNaN, kNaN, kNaN);
        continue;
      }
      const double d = drow[x] / 16.0;
      const double z = fb / d;
      const Eigen::Vector3d p = R * Eigen::Vector3d((x - rig->cx) * z / rig->f, (y - rig->cy) * z / rig->f, z) + o;
      // (outside the work area: the floor and its mismatches; but a parcel over the table's
      // edge stands above the table)
      const double beyond = std::max({params_.roi_x_min - p.x(), p.x() - params_.roi_x_max,
                                      params_.roi_y_min - p.y(), p.y() - params_.roi_y_max});
      if (beyond > 0 && (beyond > params_.roi_margin || p.z() < parcel_z)) {
        prow[x] = cv::Vec3f(kNaN, kNaN, kNaN);
        ++outside;
        continue;
      }
      prow[x] = cv::Vec3f(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
      ++valid;
    }
  }
  result.timings_ms["cloud"] = ms_since(t);
  // matching failed where there was texture to match (a plain scene gives few points by itself)
  const double textured_px = textured.empty() ? static_cast<double>(points.total())
                                              : std::max(1, cv::countNonZero(textured));
  const double valid_fraction = (valid + outside) / textured_px;
  if (textured_px > 0.01 * points.total() && valid_fraction < params_.min_valid_fraction) {
    result.flags.push_back("no_disparity: " + fmt(100 * valid_fraction, 0) +
                           "% of the textured pixels matched");
    return finish();
  }

  // table plane
  t = std::chrono::steady_clock::now();
  TablePlane table = fit_table_plane(points, input.table_z, params_);
  result.timings_ms["plane"] = ms_since(t);
  // points well below the table: the cloud is scaled or shifted (wrong calibration)
  int below = 0;
  for (int i = 0; i < static_cast<int>(points.total()); ++i) {
    const cv::Vec3f& p = points.at<cv::Vec3f>(i);
    if (valid_point(p) && p[2] < input.table_z - params_.plane_max_offset) ++below;
  }
  if (below > params_.max_below_fraction * valid) {
    result.flags.push_back("calibration_mismatch: " + fmt(100.0 * below / valid, 0) +
                           "% of the stereo points lie below the table (z=" + fmt(input.table_z) + ")");
    return finish();
  }
  if (!table.found) {
    // a horizontal plane holding much of the cloud below table_z is the table misplaced (one
    // above it may be a layer of parcels of one height: on a sparse table their tops hold more
    // of the cloud than the plain table does, so it is no evidence of a wrong calibration)
    DepthClustersParams wide = params_;
    wide.plane_max_offset = params_.max_height + 0.5;
    wide.plane_min_fraction = 0.4;
    const TablePlane elsewhere = fit_table_plane(points, input.table_z, wide);
    // (its height under the left camera)
    const Eigen::Vector3d c = full.X_WC_left.translation();
    const double z_found = elsewhere.z_at(c.x(), c.y());
    if (elsewhere.found && z_found < input.table_z - params_.plane_max_offset) {
      result.flags.push_back("calibration_mismatch: table plane measured at z=" + fmt(z_found) +
                             " m (expected z=" + fmt(input.table_z) + ")");
      return finish();
    }
    // a plain table gives few points (no texture): then the cell's nominal table is the plane
    table.n_W = Eigen::Vector3d::UnitZ();
    table.d = -input.table_z;
    table.found = true;
  }
  const Eigen::Vector3d nadir = full.X_WC_left.translation();
  const double plane_z = table.z_at(nadir.x(), nadir.y());
  const double tilt = std::acos(std::clamp(table.n_W.z(), -1.0, 1.0)) * 180.0 / CV_PI;
  if (std::abs(plane_z - input.table_z) > params_.plane_max_offset) {
    result.flags.push_back("calibration_mismatch: table plane measured at z=" + fmt(plane_z) +
                           " m, tilt " + fmt(tilt, 1) + " deg (expected z=" + fmt(input.table_z) + ")");
    return finish();
  }

  // faces (on the cloud pooled by faces_downscale: the disparity keeps its resolution)
  t = std::chrono::steady_clock::now();
  if (params_.faces_downscale > 1) {
    cv::Mat pooled_grey;
    const cv::Mat pooled = pool_cloud(points, params_.faces_downscale);
    cv::resize(rect_l, pooled_grey, pooled.size(), 0, 0, cv::INTER_AREA);
    result.parcels = detect_faces(pooled, pooled_grey, table, nadir, params_);
  } else {
    result.parcels = detect_faces(points, rect_l, table, nadir, params_);
  }
  result.timings_ms["faces"] = ms_since(t);
  t = std::chrono::steady_clock::now();
  // a face about as wide as long is a disc where the image shows one circle for its rim; the
  // others' sides move onto their edges, and across packing tape at an end. A side may move
  // onto an edge inside the face (a strip of tape, a parcel lying on it): what that leaves is
  // held to the sizes the face stage accepts (a label or a sliver is no face; a disc was
  // checked by its own fit)
  std::vector<ParcelDetection> kept;
  kept.reserve(result.parcels.size());
  double tape_ms = 0.0;  // of the sides stage
  for (ParcelDetection& det : result.parcels) {
    std::array<Eigen::Vector3d, 4> corners = det.corners_W;
    bool round = false;
    if (params_.round_faces && det.size.y() >= kRoundAspect * det.size.x())
      round = refine_disc(f_l->bgr, cam_l->model, cam_l->X_WC, params_, &corners) > 0;
    bool moved = round;
    if (!round) {
      // (in colour too: cardboard and a grey table can have one grey level)
      const cv::Mat& sides_image = f_l->bgr.type() == CV_8UC3 ? f_l->bgr : grey_full;
      moved = refine_sides(sides_image, cam_l->model, cam_l->X_WC, params_, &corners) > 0;
      const auto t_tape = std::chrono::steady_clock::now();
      moved = extend_across_tape(f_l->bgr, cam_l->model, cam_l->X_WC, params_.tape, &corners) || moved;
      tape_ms += ms_since(t_tape);
    }
    if (moved) {
      try {
        ParcelDetection refined = detection_from_corners(corners, nadir);
        refined.size.z() = table.height(refined.X_WP.translation());
        refined.score = det.score;
        refined.fully_exposed = det.fully_exposed;
        refined.round = round;
        det = refined;
      } catch (const std::invalid_argument&) {
      }
    }
    const double short_side = std::min(det.size.x(), det.size.y());
    const double long_side = std::max(det.size.x(), det.size.y());
    if (!det.round &&
        (short_side < params_.min_side || long_side < params_.min_long_side || long_side > params_.max_side))
      continue;
    kept.push_back(std::move(det));
  }
  result.parcels = std::move(kept);
  result.timings_ms["sides"] = ms_since(t);
  result.timings_ms["tape"] = tape_ms;
  const Eigen::Isometry3d X_CW = cam_l->X_WC.inverse();
  for (auto& det : result.parcels) {
    det.camera = pair->left;
    det.range = (X_CW * det.X_WP.translation()).z();
    for (const auto& c : face_outline(det)) {
      cv::Point2d uv;
      if (project(cam_l->model, cam_l->X_WC, c, &uv))
        det.outline_px.emplace_back(static_cast<float>(uv.x), static_cast<float>(uv.y));
    }
  }
  if (result.parcels.empty()) result.flags.push_back("empty_scene");
  return finish();
}

}  // namespace twinpick::perception
