#include "sim/evaluate.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "perception/grasp.h"

namespace twinpick::sim {
namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

// mean corner distance over the cyclic orders of the detection's corners (both directions)
double corner_error(const std::array<Eigen::Vector3d, 4>& a, const std::array<Eigen::Vector3d, 4>& b) {
  double best = 1e9;
  for (int dir = 0; dir < 2; ++dir) {
    for (int s = 0; s < 4; ++s) {
      double sum = 0.0;
      for (int k = 0; k < 4; ++k) {
        const int j = dir == 0 ? (s + k) % 4 : (s - k + 8) % 4;
        sum += (a[k] - b[j]).norm();
      }
      best = std::min(best, sum / 4.0);
    }
  }
  return best;
}

// a round top's rim: the mean distance of the detection's outline points from the true rim
// (in the rim's plane, and off it)
double rim_error(const perception::ParcelDetection& det, const ParcelTruth& t) {
  const Eigen::Vector3d c = t.top_center_W, n = t.top_normal_W;
  const double r = 0.5 * (t.top_corners_W[1] - t.top_corners_W[0]).norm();
  const std::vector<Eigen::Vector3d> pts = perception::face_outline(det);
  double sum = 0.0;
  for (const auto& p : pts) {
    const Eigen::Vector3d q = p - c;
    const double off = n.dot(q);
    sum += std::hypot((q - off * n).norm() - r, off);
  }
  return pts.empty() ? 0.0 : sum / static_cast<double>(pts.size());
}

// the detection's face has the truth's top-face size (long and short sides within `tolerance`
// of the face's, at least 10 mm); true when either is unknown or tolerance is 0
bool same_size(const perception::ParcelDetection& det, const ParcelTruth& t, double tolerance) {
  if (!(tolerance > 0) || !(det.size.x() > 0) || !(det.size.y() > 0)) return true;
  const double e1 = (t.top_corners_W[1] - t.top_corners_W[0]).norm();
  const double e2 = (t.top_corners_W[2] - t.top_corners_W[1]).norm();
  const double lng = std::max(e1, e2), shrt = std::min(e1, e2);
  if (!(lng > 0)) return true;
  return std::abs(det.size.x() - lng) <= std::max(0.01, tolerance * lng) &&
         std::abs(det.size.y() - shrt) <= std::max(0.01, tolerance * shrt);
}

}  // namespace

const RenderedView* find_view(const std::vector<RenderedView>& views, const std::string& camera) {
  for (const auto& v : views)
    if (v.camera == camera) return &v;
  return nullptr;
}

Stats summarize(std::vector<double> values) {
  Stats s;
  s.n = static_cast<int>(values.size());
  if (values.empty()) return s;
  std::sort(values.begin(), values.end());
  const std::size_t n = values.size();
  s.median = n % 2 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
  s.p95 = values[std::min(n - 1, static_cast<std::size_t>(std::ceil(0.95 * n)) - 1)];
  s.max = values.back();
  double sum = 0.0;
  for (double v : values) sum += v;
  s.mean = sum / n;
  return s;
}

double top_face_visible(const ParcelTruth& parcel, const RenderedView& view) {
  if (view.seg.empty()) return 0.0;
  std::vector<cv::Point> poly;
  for (const auto& c : top_outline_W(parcel)) {
    cv::Point2d uv;
    if (!perception::project(view.model, view.X_WC, c, &uv)) return 0.0;
    poly.emplace_back(cvRound(uv.x * 4), cvRound(uv.y * 4));
  }
  cv::Mat mask(view.seg.size(), CV_8U, cv::Scalar(0));
  cv::fillConvexPoly(mask, poly, cv::Scalar(255), cv::LINE_8, 2);
  // erode one pixel: the outline itself belongs half to the neighbours
  cv::erode(mask, mask, cv::Mat());
  const int area = cv::countNonZero(mask);
  if (area == 0) return 0.0;
  const cv::Mat mine = (view.seg == parcel.index + 1) & mask;
  return static_cast<double>(cv::countNonZero(mine)) / area;
}

PerceptionScore score_perception(const perception::PerceptionResult& result,
                                 const GroundTruth& truth, const std::vector<RenderedView>& views,
                                 const EvalOptions& options) {
  PerceptionScore score;
  score.pipeline = result.pipeline;
  score.flags = result.flags;
  score.detections = static_cast<int>(result.parcels.size());
  for (const auto& t : truth.parcels) {
    ParcelScore ps;
    ps.index = t.index;
    ps.id = t.id;
    ps.top_visible = options.cameras.empty() ? 0.0 : 1.0;
    for (const auto& cam : options.cameras) {
      const RenderedView* v = find_view(views, cam);
      ps.top_visible = std::min(ps.top_visible, v ? top_face_visible(t, *v) : 0.0);
    }
    ps.expected = options.score_parcels && t.on_table && ps.top_visible >= options.top_visible_min &&
                  (!options.exposed_only || t.fully_exposed);
    score.parcels.push_back(ps);
  }
  // greedy matching, nearest pairs first
  struct Pair {
    double d;
    int det, truth;
  };
  std::vector<Pair> pairs;
  std::vector<bool> near_but_wrong_size(result.parcels.size(), false);
  for (std::size_t i = 0; i < result.parcels.size(); ++i) {
    for (std::size_t j = 0; j < truth.parcels.size(); ++j) {
      const double d = (result.parcels[i].X_WP.translation() - truth.parcels[j].top_center_W).norm();
      if (d > options.match_radius) continue;
      if (!same_size(result.parcels[i], truth.parcels[j], options.size_tolerance)) {
        near_but_wrong_size[i] = true;
        continue;
      }
      pairs.push_back({d, static_cast<int>(i), static_cast<int>(j)});
    }
  }
  std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) { return a.d < b.d; });
  std::vector<bool> det_used(result.parcels.size(), false);
  for (const auto& pr : pairs) {
    ParcelScore& ps = score.parcels[pr.truth];
    if (det_used[pr.det] || ps.detection >= 0) continue;
    det_used[pr.det] = true;
    ps.detection = pr.det;
    const auto& det = result.parcels[pr.det];
    const auto& t = truth.parcels[pr.truth];
    ps.center_error = pr.d;
    ps.round = t.round_top();
    ps.corner_error = ps.round ? rim_error(det, t) : corner_error(det.corners_W, t.top_corners_W);
    // truth long side: the longer of the top face's two edges (a disc has none)
    const Eigen::Vector3d e1 = t.top_corners_W[1] - t.top_corners_W[0];
    const Eigen::Vector3d e2 = t.top_corners_W[2] - t.top_corners_W[1];
    const Eigen::Vector3d lng = e1.norm() >= e2.norm() ? e1 : e2;
    ps.yaw_error = ps.round ? 0.0 : perception::yaw_difference(det.yaw, std::atan2(lng.y(), lng.x()));
    const Eigen::Vector3d n = det.X_WP.linear().col(2);
    ps.normal_error = std::acos(std::clamp(std::abs(n.dot(t.top_normal_W)), 0.0, 1.0));
    if (const RenderedView* v = find_view(views, det.camera); v && det.range > 0.0) {
      const double z = (v->X_WC.inverse() * t.top_center_W).z();
      ps.depth_error = std::abs(det.range - z) / z;
    }
    ps.label = det.label;
    ps.label_correct = det.label && t.label_readable && *det.label == t.payload;
  }
  std::vector<double> center, corner, yaw, normal, depth;
  for (const auto& ps : score.parcels) {
    if (ps.expected) ++score.expected;
    if (ps.detection < 0) {
      if (ps.expected) ++score.missed;
      continue;
    }
    ++score.true_positives;
    center.push_back(ps.center_error * 1e3);
    corner.push_back(ps.corner_error * 1e3);
    if (!ps.round) yaw.push_back(ps.yaw_error * kRadToDeg);
    normal.push_back(ps.normal_error * kRadToDeg);
    depth.push_back(ps.depth_error * 100.0);
  }
  for (std::size_t i = 0; i < det_used.size(); ++i) {
    if (det_used[i]) continue;
    score.false_positive_detections.push_back(static_cast<int>(i));
    if (near_but_wrong_size[i]) ++score.wrong_size;
  }
  score.false_positives = static_cast<int>(score.false_positive_detections.size());
  score.precision = score.detections ? static_cast<double>(score.true_positives) / score.detections : 1.0;
  const int found_expected = score.expected - score.missed;
  score.recall = score.expected ? static_cast<double>(found_expected) / score.expected : 1.0;
  score.center_mm = summarize(center);
  score.corner_mm = summarize(corner);
  score.yaw_deg = summarize(yaw);
  score.normal_deg = summarize(normal);
  score.depth_pct = summarize(depth);

  // labels: every reading must name a payload that exists at that place; readable labels facing
  // a camera the pipeline used are the denominator
  for (const auto& t : truth.parcels) {
    if (!t.label_readable || !t.label_up) continue;
    bool seen = false;
    for (const auto& v : views) {
      if (!options.cameras.empty() &&
          std::find(options.cameras.begin(), options.cameras.end(), v.camera) == options.cameras.end())
        continue;
      cv::Point2d uv;
      if (v.seg.empty() || !perception::project(v.model, v.X_WC, t.label_center_W, &uv)) continue;
      const int x = cvRound(uv.x), y = cvRound(uv.y);
      if (x >= 0 && y >= 0 && x < v.seg.cols && y < v.seg.rows && v.seg.at<int>(y, x) == t.index + 1)
        seen = true;
    }
    if (seen) ++score.labels_expected;
  }
  for (const auto& reading : result.labels) {
    if (std::find(options.bin_labels.begin(), options.bin_labels.end(), reading.payload) !=
        options.bin_labels.end())
      continue;
    const ParcelTruth* owner = nullptr;
    if (reading.X_WL) {
      double best = 0.05;
      for (const auto& t : truth.parcels) {
        const double d = (reading.X_WL->translation() - t.label_center_W).norm();
        if (t.has_label && d < best) {
          best = d;
          owner = &t;
        }
      }
    }
    bool correct = false;
    if (owner) {
      correct = owner->label_readable && owner->payload == reading.payload;
    } else {
      // no pose: the payload must at least exist among the parcels or bins
      for (const auto& t : truth.parcels) correct = correct || (t.label_readable && t.payload == reading.payload);
    }
    if (correct && owner) ++score.labels_read;
    if (!correct) ++score.labels_wrong;
  }
  score.label_rate = score.labels_expected ? std::min(1.0, static_cast<double>(score.labels_read) / score.labels_expected) : 1.0;
  return score;
}

void PlaceLog::observe(double t, const std::string& during, int pick, const std::vector<std::string>& places) {
  for (std::size_t i = 0; i < places.size() && i < places_.size(); ++i) {
    if (static_cast<int>(i) == carrying_ || places[i] == places_[i]) continue;
    moves_[static_cast<int>(i)].push_back({t, during, pick, places_[i], places[i]});
    places_[i] = places[i];
  }
}

void PlaceLog::start_carrying(int parcel, int pick) {
  carrying_ = parcel;
  carrying_pick_ = pick;
}

void PlaceLog::end_carrying(double t, const std::string& during, const std::vector<std::string>& places) {
  if (carrying_ >= 0 && static_cast<std::size_t>(carrying_) < places_.size() &&
      static_cast<std::size_t>(carrying_) < places.size()) {
    const std::string& now = places[static_cast<std::size_t>(carrying_)];
    if (now.rfind("bin", 0) != 0) moves_[carrying_].push_back({t, during, carrying_pick_, "tool", now});
    places_[static_cast<std::size_t>(carrying_)] = now;
  }
  carrying_ = -1;
  carrying_pick_ = -1;
}

const std::vector<PlaceLog::Move>& PlaceLog::moves(int parcel) const {
  static const std::vector<Move> kNone;
  auto it = moves_.find(parcel);
  return it == moves_.end() ? kNone : it->second;
}

}  // namespace twinpick::sim
