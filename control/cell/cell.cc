#include "control/cell/cell.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <deque>
#include <future>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>
#include <type_traits>

#include <opencv2/imgproc.hpp>

#include "control/cartesian_path.h"
#include "control/cell/bin_fill.h"
#include "control/control_loop.h"
#include "control/ik.h"
#include "control/ur_ik.h"
#include "perception/camera.h"

namespace twinpick::cell {

namespace {

using Eigen::Isometry3d;
using Eigen::Vector3d;
using Eigen::VectorXd;

// m outside a face's outline that a label's centre may lie and still be on it (the outline's
// own error)
constexpr double kLabelOnOutline = 0.01;
// label paper seen on a target but not read (unread_label_on_face), in labels' areas: more than
// kMaxUnreadLabel is not one label's (a white surface); from kMinUnreadLabel of one to under
// kWholeUnreadLabel, the pick waits (CellConfig::defer_unread_labels); more is a label seen whole
// that does not read (damaged, or too steep), which no wait mends
constexpr double kMaxUnreadLabel = 1.5;
constexpr double kMinUnreadLabel = 0.1;
constexpr double kWholeUnreadLabel = 0.85;
// m, the label's edge where the label reader does not know it (QrParams::label_size 0)
constexpr double kDefaultLabelSize = 0.05;

// a label on a tilted face's upper side (labels_on_upper_side): its normal within this of the
// side's (rad); its centre this far behind the face's plane at least and at most (m: half a
// label's quiet zone; beyond a parcel's long side), and within this of the side's plane (m: the
// face's outline may stop short of the edge, a face the cloud cut in two)
constexpr double kUpperSideTilt = 25.0 * M_PI / 180.0;
constexpr double kUpperSideMinDepth = 0.005;
constexpr double kUpperSideMaxDepth = 0.25;
constexpr double kUpperSideEdge = 0.03;
// the second label view sees the face and its upper side each about 45 deg off square: from
// this fraction of label_distance (cos 45 deg) their labels' modules are as wide as a label's
// seen square from label_distance. Turning the camera 45 deg about the edge can swing the
// wrist farther than the first view's radian: the joints may move this far from the first
// view's (rad)
constexpr double kSecondViewDistance = 0.7;
constexpr double kSecondViewTurn = 1.6;

// m a dropped parcel's outline (whatever its yaw) keeps from a bin's walls
constexpr double kDropWallGap = 0.007;

// m a dropped parcel's footprint keeps free around it in its bin (perception's size error and
// where on the face the cup holds it), and how many of the fill's places the arm tries
constexpr double kDropMargin = 0.01;
constexpr std::size_t kDropPlaces = 4;

// m from the tool's edge to a parcel's side where the tool comes down to push it over
constexpr double kToppleGap = 0.015;
// m below a pushed parcel's top edge that the tool point pushes at, the second time (and at
// most, the first)
constexpr double kTopplePushBelowTop = 0.01;
// pushes over at one place: at three quarters of the parcel's height, then (one that slid, or
// stood) 1 cm below its top edge
constexpr int kMaxTopples = 2;
// far out, where the arm cannot reach the pre-grasp approach_distance out along the normal or
// rise straight up from the face: a pre-grasp this far out (m), and a lift straight up by
// kLiftFirst, then up and in toward the base by kLiftInward, 2 x or 3 x that
constexpr double kShortApproach = 0.06;
constexpr double kLiftFirst = 0.03;
constexpr double kLiftInward = 0.05;
constexpr int kLiftInwardSteps = 3;
// m: the least a cup may move off a face's centre toward the base, where the arm cannot reach
// the centre (less gains no reach)
constexpr double kMinOffCentre = 0.01;
// m: the most a cup moves off a face's centre where the motions to the centre would fold the
// arm onto itself (the parcel's weight about the cup's rim peels the seal off)
constexpr double kMaxOffCentreNear = 0.03;
// m: a face left on the table is the one seen in the look before when its centre lies this near
constexpr double kSeenAgain = 0.02;

double wall_ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

std::string percent(double fraction) { return std::to_string(static_cast<int>(std::lround(100.0 * fraction))); }

std::string mm(double m) {
  std::ostringstream s;
  s.precision(0);
  // (whole millimetres: -0.4 mm reads as 0, not -0)
  s << std::fixed << (std::abs(m) < 0.0005 ? 0.0 : m * 1e3);
  return s.str();
}

// the tool's capsule in the scene checks
constexpr const char* kToolCapsule = "the tool";

std::string where(const Vector3d& p) {
  return "(" + mm(p.x()) + ", " + mm(p.y()) + ", " + mm(p.z()) + ") mm";
}

// p (W xy) lies within the table's outline grown by `margin` m (shrunk where negative)
bool within_table(const Eigen::Vector2d& p, const CellConfig& c, double margin = 0.0) {
  const Eigen::Vector2d off = (p - c.table_center).cwiseAbs();
  return off.x() <= c.table_size.x() / 2 + margin && off.y() <= c.table_size.y() / 2 + margin;
}

// the face centre is over the table and above its top
bool over_table(const perception::ParcelDetection& d, const CellConfig& c) {
  const Vector3d& p = d.grasp.p_WO;
  return within_table(p.head<2>(), c) && p.z() > c.table_z + 0.005 && p.z() < c.table_z + c.max_face_height;
}

// the tool pointing straight down at p_W, its x axis along x_W (horizontal)
Isometry3d tool_down(const Vector3d& p_W, const Vector3d& x_W) {
  Isometry3d X = Isometry3d::Identity();
  X.linear().col(0) = x_W;
  X.linear().col(2) = -Vector3d::UnitZ();
  X.linear().col(1) = X.linear().col(2).cross(x_W);
  X.translation() = p_W;
  return X;
}

// the face is large enough for the tool (sizes the pipeline did not measure pass)
bool fits_tool(const perception::ParcelDetection& d, const CellConfig& c) {
  const double short_side = std::min(d.size.x(), d.size.y());
  return short_side <= 0 || short_side >= c.min_face;
}

// Where the ray through pixel `px` of `frame` (its lens distortion removed) meets the plane
// through p0_W with normal n_W, and how far along the ray (m); none behind the camera or along
// the plane.
std::optional<std::pair<Vector3d, double>> on_plane(const Vector3d& p0_W, const Vector3d& n_W,
                                                    const perception::Frame& frame, const cv::Point2f& px) {
  const Vector3d ray_W = frame.X_WC.linear() * perception::pixel_ray(frame.model, cv::Point2d(px.x, px.y));
  const double den = ray_W.dot(n_W);
  if (std::abs(den) < 1e-9) return std::nullopt;
  const double s = (p0_W - frame.X_WC.translation()).dot(n_W) / den;
  if (s <= 0) return std::nullopt;
  return std::make_pair(Vector3d(frame.X_WC.translation() + s * ray_W), s * ray_W.norm());
}

// the same on a face's plane
std::optional<Vector3d> on_face_plane(const perception::ParcelDetection& face, const perception::Frame& frame,
                                      const cv::Point2f& px) {
  const auto hit = on_plane(face.grasp.p_WO, face.grasp.normal_W.normalized(), frame, px);
  if (!hit) return std::nullopt;
  return hit->first;
}

// a point in the face polygon (corners counter-clockwise from above), with a margin (m)
bool in_face(const perception::ParcelDetection& d, const Vector3d& p_W, double margin) {
  const Isometry3d X_PW = d.X_WP.inverse();
  const Vector3d p = X_PW * p_W;
  if (std::abs(p.z()) > 0.02) return false;
  for (int i = 0; i < 4; ++i) {
    const Vector3d a = X_PW * d.corners_W[i], b = X_PW * d.corners_W[(i + 1) % 4];
    const Eigen::Vector2d e = (b - a).head<2>(), r = (p - a).head<2>();
    const double cross = e.x() * r.y() - e.y() * r.x();
    // inside is to the left of every edge; allow `margin` outside
    if (cross / std::max(e.norm(), 1e-9) < -margin) return false;
  }
  return true;
}

// p lies on one of the `others` seen (within kLabelOnOutline of its outline), not `face` itself
// nor one `except` names
bool on_another_face(const perception::ParcelDetection& face, const Vector3d& p,
                     const std::vector<perception::ParcelDetection>& others,
                     const std::function<bool(const perception::ParcelDetection&)>& except = {}) {
  for (const auto& o : others) {
    if ((o.grasp.p_WO - face.grasp.p_WO).norm() < 1e-6) continue;  // the face itself
    if (except && except(o)) continue;
    if (in_face(o, p, kLabelOnOutline)) return true;
  }
  return false;
}

// two convex polygons in the plane (vertices in order) overlap: no separating axis among their
// edge normals
bool convex_overlap(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b) {
  for (const auto* poly : {&a, &b}) {
    for (std::size_t i = 0; i < poly->size(); ++i) {
      const Eigen::Vector2d e = (*poly)[(i + 1) % poly->size()] - (*poly)[i];
      const Eigen::Vector2d n(-e.y(), e.x());
      double a0 = 1e300, a1 = -1e300, b0 = 1e300, b1 = -1e300;
      for (const auto& p : a) a0 = std::min(a0, n.dot(p)), a1 = std::max(a1, n.dot(p));
      for (const auto& p : b) b0 = std::min(b0, n.dot(p)), b1 = std::max(b1, n.dot(p));
      if (a1 < b0 || b1 < a0) return false;
    }
  }
  return true;
}

}  // namespace

double unread_label_on_face(const perception::ParcelDetection& face,
                            const std::vector<perception::UnreadLabel>& unread, const perception::Frame& frame,
                            double max_area) {
  double largest = 0.0;
  const Isometry3d X_PW = face.X_WP.inverse();
  for (const perception::UnreadLabel& u : unread) {
    if (u.camera != frame.camera || u.outline_px.size() < 3) continue;
    const auto c = on_face_plane(face, frame, u.center_px);
    if (!c || !in_face(face, *c, 0.0)) continue;
    // its area on the face's plane
    std::vector<cv::Point2f> on_plane;
    for (const cv::Point2f& v : u.outline_px) {
      const auto q = on_face_plane(face, frame, v);
      if (!q) break;
      const Vector3d q_P = X_PW * *q;
      on_plane.emplace_back(static_cast<float>(q_P.x()), static_cast<float>(q_P.y()));
    }
    if (on_plane.size() != u.outline_px.size()) continue;
    const double area = cv::contourArea(on_plane);
    if (area <= max_area) largest = std::max(largest, area);
  }
  return largest;
}

std::vector<LabelOnFace> labels_on_face(const perception::ParcelDetection& face,
                                        const std::vector<perception::LabelReading>& labels,
                                        const perception::Frame& frame, double label_margin,
                                        const std::vector<perception::ParcelDetection>& others) {
  std::vector<LabelOnFace> out;
  const Vector3d n = face.grasp.normal_W.normalized();
  const double max_tilt_cos = std::cos(25.0 * M_PI / 180.0);
  for (const auto& l : labels) {
    Vector3d p;
    if (l.X_WL) {
      p = l.X_WL->translation();
      // a small label's pose can be the wrong one of its two mirror solutions (the planar
      // ambiguity: 33 deg off a flat face, seen by the wrist camera at 25 cm): either counts
      const auto lies_flat = [&](const std::optional<Eigen::Isometry3d>& X_WL) {
        return X_WL && std::abs(X_WL->linear().col(2).dot(n)) >= max_tilt_cos;
      };
      if (!lies_flat(l.X_WL) && !lies_flat(l.X_WL_mirror)) continue;
    } else {
      // back-project the centre onto the face plane
      const auto on_plane = on_face_plane(face, frame, l.center_px);
      if (!on_plane) continue;
      // a symbol the reader could not place fits no square of the label's size: a part of it
      // is hidden, and a lower neighbour's label that the target itself half covers projects
      // onto the target's plane inside its outline (the default cell, seed 45, pick 1). It
      // counts only where the whole symbol lies on the face: every corner's ray meets the
      // face's plane within label_margin of its outline
      const bool whole = std::all_of(l.corners_px.begin(), l.corners_px.end(), [&](const cv::Point2f& c) {
        const auto q = on_face_plane(face, frame, c);
        return q && in_face(face, *q, label_margin);
      });
      if (!whole) continue;
      p = *on_plane;
    }
    if (!in_face(face, p, label_margin)) continue;
    // past the outline's own 1 cm: not on another face seen
    if (!in_face(face, p, kLabelOnOutline)) {
      if (on_another_face(face, p, others)) continue;
    }
    // (on its plane)
    out.push_back({l.payload, p - n * (p - face.grasp.p_WO).dot(n), in_face(face, p, kLabelOnOutline)});
  }
  std::stable_sort(out.begin(), out.end(), [&](const LabelOnFace& a, const LabelOnFace& b) {
    return (a.p_W - face.grasp.p_WO).norm() < (b.p_W - face.grasp.p_WO).norm();
  });
  return out;
}

UpperSide upper_side(const perception::ParcelDetection& face) {
  UpperSide s;
  const Eigen::Matrix3d R = face.X_WP.linear();
  for (const double sign : {1.0, -1.0}) {
    for (int k = 0; k < 2; ++k) {
      const Vector3d a = sign * R.col(k);
      if (a.z() > s.axis.z()) {
        s.axis = a;
        s.half = 0.5 * face.size(k);
        s.half_along = 0.5 * face.size(1 - k);
      }
    }
  }
  s.edge_W = face.X_WP.translation() + s.axis * s.half;
  return s;
}

namespace {

// a face seen is the upper side itself: on the side's plane through the edge
bool is_side(const UpperSide& side, const perception::ParcelDetection& o) {
  const Vector3d n_o = o.X_WP.linear().col(2);
  return std::abs(n_o.dot(side.axis)) >= std::cos(kUpperSideTilt) &&
         std::abs((side.edge_W - o.X_WP.translation()).dot(n_o)) <= kUpperSideEdge;
}

}  // namespace

std::vector<LabelOnFace> labels_on_upper_side(const perception::ParcelDetection& face,
                                              const std::vector<perception::LabelReading>& labels,
                                              const std::vector<perception::ParcelDetection>& others) {
  std::vector<LabelOnFace> out;
  if (face.round) return out;
  const UpperSide side = upper_side(face);
  const Vector3d n = face.X_WP.linear().col(2), b = n.cross(side.axis);
  const double min_cos = std::cos(kUpperSideTilt);
  for (const auto& l : labels) {
    if (!l.X_WL) continue;
    const auto on_side_plane = [&](const std::optional<Eigen::Isometry3d>& X_WL) {
      return X_WL && std::abs(X_WL->linear().col(2).dot(side.axis)) >= min_cos;
    };
    if (!on_side_plane(l.X_WL) && !on_side_plane(l.X_WL_mirror)) continue;
    const Vector3d p = l.X_WL->translation();
    const Vector3d r = p - face.X_WP.translation();
    // behind the face's plane (the side runs from the shared edge into the parcel), on the
    // side's plane through that edge, and beside the face's width along it
    const double depth = -r.dot(n), across = r.dot(side.axis) - side.half, along = r.dot(b);
    if (depth < kUpperSideMinDepth || depth > kUpperSideMaxDepth) continue;
    if (across < -kUpperSideEdge || across > kUpperSideEdge) continue;
    if (std::abs(along) > side.half_along + kLabelOnOutline) continue;
    // (the side itself, seen as a face of its own, is not another face)
    if (on_another_face(face, p, others, [&](const perception::ParcelDetection& o) { return is_side(side, o); }))
      continue;
    out.push_back({l.payload, p, false});
  }
  std::stable_sort(out.begin(), out.end(), [&](const LabelOnFace& x, const LabelOnFace& y) {
    return (x.p_W - side.edge_W).norm() < (y.p_W - side.edge_W).norm();
  });
  return out;
}

double unread_label_on_upper_side(const perception::ParcelDetection& face,
                                  const std::vector<perception::UnreadLabel>& unread, const perception::Frame& frame,
                                  double max_area, const std::vector<perception::ParcelDetection>& others) {
  double largest = 0.0;
  const UpperSide side = upper_side(face);
  // (a camera behind the side's plane sees its inside, if anything)
  if (face.round || side.axis.z() <= 0.0 || (frame.X_WC.translation() - side.edge_W).dot(side.axis) <= 0.0)
    return largest;
  const Vector3d n = face.X_WP.linear().col(2), b = n.cross(side.axis);
  for (const perception::UnreadLabel& u : unread) {
    if (u.camera != frame.camera || u.outline_px.size() < 3) continue;
    const auto hit = on_plane(side.edge_W, side.axis, frame, u.center_px);
    if (!hit) continue;
    const Vector3d r = hit->first - face.X_WP.translation();
    const double depth = -r.dot(n), along = r.dot(b);
    if (depth < kUpperSideMinDepth || depth > kUpperSideMaxDepth || std::abs(along) > side.half_along + kLabelOnOutline)
      continue;
    // paper on another face between the camera and the side is not the side's (the side, seen
    // as a face of its own, is the side; paper on the face itself meets the side's plane in
    // front of the face's)
    const auto in_front = [&](const perception::ParcelDetection& o) {
      if (is_side(side, o)) return false;
      const auto h = on_plane(o.grasp.p_WO, o.grasp.normal_W.normalized(), frame, u.center_px);
      return h && h->second < hit->second - kUpperSideMinDepth && in_face(o, h->first, 0.0);
    };
    if (std::any_of(others.begin(), others.end(), in_front)) continue;
    // its area on the side's plane
    std::vector<cv::Point2f> on_side;
    for (const cv::Point2f& v : u.outline_px) {
      const auto q = on_plane(side.edge_W, side.axis, frame, v);
      if (!q) break;
      const Vector3d d = q->first - side.edge_W;
      on_side.emplace_back(static_cast<float>(d.dot(n)), static_cast<float>(d.dot(b)));
    }
    if (on_side.size() != u.outline_px.size()) continue;
    const double area = cv::contourArea(on_side);
    if (area <= max_area) largest = std::max(largest, area);
  }
  return largest;
}

std::vector<int> pick_order(const perception::PerceptionResult& result, const CellConfig& config) {
  std::vector<int> order;
  for (int i = 0; i < static_cast<int>(result.parcels.size()); ++i) {
    if (over_table(result.parcels[i], config) && fits_tool(result.parcels[i], config)) order.push_back(i);
  }
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    const auto& da = result.parcels[a];
    const auto& db = result.parcels[b];
    if (da.fully_exposed != db.fully_exposed) return da.fully_exposed;
    // faces in the same 2 cm band count as one height: then the larger face
    const int za = static_cast<int>(std::floor(da.grasp.p_WO.z() / 0.02));
    const int zb = static_cast<int>(std::floor(db.grasp.p_WO.z() / 0.02));
    if (za != zb) return za > zb;
    return da.size.x() * da.size.y() > db.size.x() * db.size.y();
  });
  return order;
}

std::string to_string(const CellEvent& e) {
  std::ostringstream s;
  s.precision(2);
  s << std::fixed << "[" << e.t << " s] " << e.kind;
  if (e.pick >= 0) s << " #" << e.pick;
  if (!e.detail.empty()) s << ": " << e.detail;
  return s.str();
}

Isometry3d grasp_tool_pose(const perception::ParcelDetection& d, bool jaw, const Vector3d& x_hint_W) {
  Vector3d n = d.grasp.normal_W.normalized();
  if (n.z() < 0) n = -n;  // toward the camera, i.e. up
  const Vector3d z = -n;  // approach, into the face
  Vector3d x;
  if (jaw) {
    // the jaw closes along y = E -> F; x along the long side
    Vector3d y = d.grasp.p_WF - d.grasp.p_WE;
    y -= y.dot(z) * z;
    if (y.norm() < 1e-6) y = z.unitOrthogonal();
    y.normalize();
    x = y.cross(z);
    if (x.dot(x_hint_W) < 0) x = -x;
  } else {
    x = x_hint_W - x_hint_W.dot(z) * z;
    if (x.norm() < 1e-6) x = z.unitOrthogonal();
    x.normalize();
  }
  Isometry3d X = Isometry3d::Identity();
  X.linear().col(0) = x;
  X.linear().col(2) = z;
  X.linear().col(1) = z.cross(x);
  X.translation() = d.grasp.p_WO;
  return X;
}

struct Cell::Impl {
  // a place on the table the cell gave up on, or failed at
  struct Place {
    Vector3d p_W;
    int failures = 0;       // grasps that did not hold here
    bool skip = false;
    bool retryable = false;  // skipped for failed grasps (not unreachable): may get another round
    std::string reason;
    // the label read here by a grasp that then did not hold: the parcel is still there, and
    // the next attempt need not read it again (another view may not see it)
    std::optional<std::string> label;
    // rounds this place was given back while hemmed in by its neighbours (a jaw's fingers
    // would land on them): it only gets a round when another parcel was sorted, or twice
    int blocked_rounds = 0;
    int topples = 0;  // pushes over of a face too narrow for the cup here
    bool scene_blocked = false;  // skipped: its motions would sweep the arm through another parcel
    // skipped once because its label view saw label paper on it but read none (a neighbour
    // across its label): it waits until nothing else is left, then goes as it reads
    bool label_deferred = false;
    bool waiting_for_label = false;  // skipped so now
  };
  // a planned pick (before it moves)
  struct PickPlan {
    Isometry3d X_WE_grasp;
    VectorXd q_pre, q_contact;
    control::JointTrajectory to_pre, approach, touch;
    // from the label view back to the pre-grasp first, where the approach cannot start at the
    // view: a jaw's fingers must come straight down around the parcel, and a suction view
    // turned about the normal is off the approach's line (empty otherwise)
    control::JointTrajectory label_to_pre;
    bool label_view = false;  // to_pre ends where the label camera looks at the face
    VectorXd q_label;         // there (where label_view)
    // m the cup lands off the face's centre: > 0 toward the base (out of reach there), < 0 away
    // from it (the motions to the centre would fold the arm onto itself)
    double off_centre = 0.0;
    double jaw_width = 0.0;   // m the jaw closes across (the face's short or long side)
    bool blocked = false;     // not planned because the jaw's fingers would land on a neighbour,
                              // or a motion would sweep the arm through one
    bool scene_hit = false;   // a motion of this plan would sweep the arm through another parcel
    std::string via;          // where the move to the pick goes by a via point: which, and why
    double z_transfer = 0.0;  // m, W: the tool point's height from the lift to the release
  };

  Impl(CellConfig c, const control::RobotDescription& robot, const std::string& tip,
       const perception::Pipeline& p, const perception::QrPipeline& q,
       const perception::RigCalibration& cal, control::ArmDriver& a, control::Clock& clk,
       CameraRig& r)
      : config(std::move(c)),
        robot(robot),
        chain(robot, tip),
        kin(chain),
        pipeline(p),
        qr(q),
        calibration(cal),
        arm(a),
        clock(clk),
        rig(r) {
    const int n = chain.dof();
    if (config.q_home.size() != n) {
      throw std::invalid_argument("cell: q_home has " + std::to_string(config.q_home.size()) +
                                  " joints; the arm " + chain.source() + " to " + tip + " has " +
                                  std::to_string(n));
    }
    if (std::none_of(config.bins.begin(), config.bins.end(), [](const BinPlace& b) { return !b.reject; })) {
      throw std::invalid_argument("cell: bins: no bin to sort into (every bin is a reject bin)");
    }
    if (!config.label_camera.empty() && !calibration.camera(config.label_camera)) {
      throw std::invalid_argument("cell: label_camera '" + config.label_camera +
                                  "' is not in the calibration");
    }
    for (const std::string& cam : pipeline.cameras()) {
      if (!calibration.camera(cam)) {
        throw std::invalid_argument("cell: the pipeline " + pipeline.name() + " reads camera '" + cam +
                                    "', which is not in the calibration");
      }
    }
    try {
      ur = std::make_unique<control::UrIk>(chain);
    } catch (const std::exception&) {
      ur.reset();  // not UR-class: numeric IK
    }
    planner = std::make_unique<control::CartesianPlanner>(chain, ur.get());
    limits = control::limits_from_chain(chain, config.velocity_scale, config.acceleration_scale);
    limits.profile = config.time_profile;
    // (the approach and the touch smooth, whatever the profile of the other motions: the
    // guarded touch takes the servos' effort at its start as its baseline, and a step in
    // acceleration reads as a 20 N push, or leaves them ringing after the approach's stop)
    smooth_limits = limits;
    smooth_limits.profile = control::TimeProfile::kCycloidal;
    X_BW = config.X_WB.inverse();
    cart.X_TE = config.X_TE;
    cart.max_speed = config.tool_speed;
    cart.max_acceleration = config.tool_acceleration;
    if (!config.full_pose_ik) {
      cart.ik.mode = control::IkMode::kPositionAxis;
      cart.ik.axis_T = config.X_TE.linear().col(2);
    }
    jaw = arm.tool_kind() == control::ToolKind::kJaw;
    if (!config.self_capsules.empty()) {
      self_check = std::make_unique<control::CollisionChecker>(chain, config.self_capsules, std::vector<control::Box>{});
      self_options.adjacent = config.self_adjacent;
      if (config.scene_clearance >= 0) {
        // and the tool, from the flange T to the tool point E, as wide as its footprint
        std::vector<control::LinkCapsule> capsules = config.self_capsules;
        capsules.push_back({kToolCapsule, n - 1, chain.X_LT().translation(), chain.X_LT() * config.X_TE.translation(),
                            config.tool_radius});
        scene_check = std::make_unique<control::CollisionChecker>(chain, std::move(capsules), std::vector<control::Box>{});
        scene_options.self_collision = false;
        scene_options.margin = config.scene_clearance;
      }
    }
    if (config.scan_frames > 0) plan_scan();
  }

  // the scan's stops (postures), from the pipeline's first camera on the arm
  void plan_scan() {
    const perception::CalibratedCamera* cam = nullptr;
    for (const std::string& name : pipeline.cameras()) {
      const perception::CalibratedCamera* c = calibration.camera(name);
      if (c && !c->parent.empty()) {
        cam = c;
        break;
      }
    }
    if (!cam) {
      throw std::invalid_argument("cell: scan_frames is " + std::to_string(config.scan_frames) + ", but the pipeline " +
                                  pipeline.name() + " reads no camera on the arm (set its camera to a wrist camera)");
    }
    scan_camera = cam->name;
    const Vector3d line = config.scan_to - config.scan_from;
    Vector3d along(line.x(), line.y(), 0.0);
    if (config.scan_frames > 1 && along.norm() < 1e-3) {
      throw std::invalid_argument("cell: scan_from and scan_to must lie apart horizontally (the frames' baselines)");
    }
    if (along.norm() < 1e-3) along = Vector3d::UnitX();
    along.normalize();
    // E straight down; its turn about W z puts the camera's image x along the line (a camera
    // on the tip link, or on the link that carries it rigidly: its axes are fixed in E; else
    // E's x goes along the line)
    Isometry3d X_WE = Isometry3d::Identity();
    X_WE.linear().col(0) = Vector3d::UnitX();
    X_WE.linear().col(2) = -Vector3d::UnitZ();
    X_WE.linear().col(1) = X_WE.linear().col(2).cross(X_WE.linear().col(0));
    Vector3d x_cam_E = Vector3d::UnitX();
    if (cam->parent == chain.tip_link() || cam->parent == chain.joints().back().child_link) {
      const Isometry3d X_TC = cam->parent == chain.tip_link() ? cam->X_LC : chain.X_LT().inverse() * cam->X_LC;
      x_cam_E = config.X_TE.linear().transpose() * X_TC.linear().col(0);
    }
    const Vector3d w0 = X_WE.linear() * x_cam_E;
    if (std::hypot(w0.x(), w0.y()) < 0.2) {
      throw std::invalid_argument("cell: scan: the camera " + cam->name +
                                  "'s image x runs along the tool's axis: with the tool pointing down it is "
                                  "not horizontal, and the frames' baselines cannot lie along the image rows");
    }
    // the image x along the line or against it (the pairs' order does not matter): the first
    // of the two turns the arm reaches at every stop
    const double turn = std::atan2(along.y(), along.x()) - std::atan2(w0.y(), w0.x());
    std::string first_error;
    for (const double t : {turn, turn + M_PI}) {
      Isometry3d X = X_WE;
      X.linear() = Eigen::AngleAxisd(t, Vector3d::UnitZ()).toRotationMatrix() * X_WE.linear();
      const std::string error = scan_postures(X, line);
      if (error.empty()) return;
      if (first_error.empty()) first_error = error;
    }
    throw std::invalid_argument(first_error);
  }

  // scan_q for the tool turned as X_WE at every stop; "" or what stops it
  std::string scan_postures(Isometry3d X_WE, const Vector3d& line) {
    scan_q.clear();
    VectorXd seed = config.q_home;
    for (int k = 0; k < config.scan_frames; ++k) {
      const double s = config.scan_frames > 1 ? static_cast<double>(k) / (config.scan_frames - 1) : 0.0;
      X_WE.translation() = config.scan_from + s * line;
      VectorXd q;
      std::string why;
      if (!solve(X_WE, seed, q, why)) {
        scan_q.clear();
        return "cell: scan: stop " + std::to_string(k + 1) + " at " + where(X_WE.translation()) +
               " (tool pointing down) is out of the arm's reach: " + why + "; move scan_from / scan_to";
      }
      const std::string meets = self_collision(q);
      if (!meets.empty()) {
        scan_q.clear();
        return "cell: scan: stop " + std::to_string(k + 1) + " at " + where(X_WE.translation()) +
               " runs the arm into itself (" + meets + "); move scan_from / scan_to";
      }
      scan_q.push_back(q);
      seed = q;
    }
    return "";
  }

  // "" or, for a posture or a motion that runs the arm into itself, which links meet
  static std::string meeting(const control::Collision& c) {
    return c.colliding ? c.link + " meets " + c.obstacle : "";
  }
  std::string self_collision(const control::JointTrajectory& motion) {
    if (!self_check || motion.duration() <= 0) return "";
    return meeting(self_check->check_trajectory(motion, 0.02, self_options));
  }
  std::string self_collision(const VectorXd& q) {
    return self_check ? meeting(self_check->check(q, self_options)) : "";
  }

  // the parcels seen but `target` (and its duplicates) as obstacles: each face's outline seen
  // from above, from the table up to the face's highest corner (a tilted face's parcel stands
  // under it, or on the pile that does: extruded down its normal, a face leaning away from the
  // base would reach far out over the table toward it)
  void set_scene(const perception::ParcelDetection& target, const std::vector<perception::ParcelDetection>& seen) {
    std::vector<control::Box> boxes;
    for (const auto& o : seen) {
      if ((o.grasp.p_WO - target.grasp.p_WO).norm() < config.same_place) continue;
      const Vector3d u3 = o.corners_W[1] - o.corners_W[0];
      Eigen::Vector2d u(u3.x(), u3.y());
      if (u.norm() < 1e-6) continue;
      u.normalize();
      const Eigen::Vector2d v(-u.y(), u.x());
      double u0 = 1e9, u1 = -1e9, v0 = 1e9, v1 = -1e9, top = config.table_z;
      for (const Vector3d& c : o.corners_W) {
        const double a = u.dot(c.head<2>()), b = v.dot(c.head<2>());
        u0 = std::min(u0, a), u1 = std::max(u1, a), v0 = std::min(v0, b), v1 = std::max(v1, b);
        top = std::max(top, c.z());
      }
      control::Box box;
      box.name = "the parcel at " + where(o.grasp.p_WO);
      Isometry3d X_WO = Isometry3d::Identity();
      X_WO.linear().col(0) << u, 0;
      X_WO.linear().col(1) << v, 0;
      X_WO.linear().col(2) = Vector3d::UnitZ();
      const Eigen::Vector2d mid = u * (u0 + u1) / 2 + v * (v0 + v1) / 2;
      X_WO.translation() = Vector3d(mid.x(), mid.y(), (config.table_z + top) / 2);
      box.X_BO = X_BW * X_WO;
      box.half_size = Vector3d((u1 - u0) / 2, (v1 - v0) / 2, std::max(0.0025, (top - config.table_z) / 2));
      boxes.push_back(std::move(box));
    }
    scene_check->set_obstacles(std::move(boxes));
  }
  // where a motion sweeps a link through a parcel of the scene set (set_scene), which; `at_pick`:
  // a motion at the target itself (the approach, the touch, the lift), which may pass its
  // neighbours closer than scene_clearance, and whose tool goes where the target's face is (a
  // neighbour's box, a face extruded down its normal, may reach over it)
  control::Collision scene_hit(const control::JointTrajectory& motion, bool at_pick = false) {
    if (!scene_check || scene_waived || motion.duration() <= 0) return {};
    control::CollisionOptions options = scene_options;
    if (at_pick) {
      options.margin = 0.0;
      options.ignore_links = {kToolCapsule};
    }
    // a box the arm is in already (or nearer than the clearance) where the motion starts is no
    // obstacle to it: a face seen wrongly (a stack's top extruded to the table where it stands
    // on a smaller parcel), or one the arm touched; the motion can only leave it
    const VectorXd q0 = motion.start();
    for (std::size_t k = 0; k < scene_check->obstacles().size(); ++k) {
      const control::Collision at_start = scene_check->check(q0, options);
      if (!at_start.colliding) break;
      options.ignore.push_back(at_start.obstacle);
    }
    return scene_check->check_trajectory(motion, 0.02, options);
  }

  double now() { return clock.now() - t0; }

  void event(const std::string& kind, double t_start, int pick, const std::string& detail) {
    log(CellEvent{t_start, now() - t_start, kind, pick, detail});
  }

  // an event, in time order among those logged (a step logged once it is done starts before
  // the label reads and plans made during it)
  void log(const CellEvent& e) {
    auto at = std::upper_bound(result.events.begin(), result.events.end(), e.t,
                               [](double t, const CellEvent& x) { return t < x.t; });
    result.events.insert(at, e);
    if (observer) observer->on_event(e);
  }

  // the pose of a camera as the stack knows it: calibrated extrinsics, or FK x hand-eye
  Isometry3d camera_pose(const perception::CalibratedCamera& cam, const VectorXd& q) {
    if (cam.parent.empty()) return cam.X_WC;
    auto it = camera_chains.find(cam.parent);
    if (it == camera_chains.end()) {
      it = camera_chains.emplace(cam.parent, std::make_unique<control::Chain>(robot, cam.parent)).first;
    }
    const control::Chain& c = *it->second;
    control::ChainData data(c);
    return config.X_WB * control::tip_pose(c, q.head(c.dof()), data) * cam.X_LC;
  }

  // a frame of `camera`, a fixed camera's with the arm at q. A camera on a link waits for the
  // arm to stand still first (hold_still; what still moved, if anything, goes to *moving where
  // that is empty) and is placed where the joints were between the readings before and after
  // the capture: a live camera delivers a frame taken after the call (CellConfig::still_velocity)
  perception::Frame frame(const std::string& camera, const VectorXd& q, std::string* moving = nullptr) {
    const perception::CalibratedCamera* cam = calibration.camera(camera);
    VectorXd q_before = q;
    if (!cam->parent.empty()) {
      const std::string m = hold_still();
      if (moving && moving->empty()) *moving = m;
      q_before = arm.read().q;
    }
    perception::Frame f;
    f.camera = camera;
    f.t = now();
    f.bgr = rig.capture(camera);
    f.model = cam->model;
    f.X_WC = camera_pose(*cam, cam->parent.empty() ? q : VectorXd(0.5 * (q_before + arm.read().q)));
    return f;
  }

  // Holds the last goal played (goal_q, goal_tool) until no joint moves faster than
  // config.still_velocity, for at most config.still_timeout (CellConfig). Returns "" when the
  // arm is still (at once, or after the wait), else what still moved, for the event
  std::string hold_still() {
    if (config.still_velocity <= 0.0) return {};
    const auto fastest = [](const control::JointState& js, Eigen::Index* joint = nullptr) {
      Eigen::Index j = 0;
      const double v = js.qd.size() > 0 ? js.qd.cwiseAbs().maxCoeff(&j) : 0.0;
      if (joint) *joint = j;
      return v;
    };
    if (fastest(arm.read()) <= config.still_velocity) return {};
    const double t_start = now();
    const VectorXd q_goal = goal_q.size() > 0 ? goal_q : arm.read().q;
    hold_at(q_goal, goal_tool, config.still_timeout, [&](const control::JointState& js, const control::ToolState&) {
      return fastest(js) <= config.still_velocity;
    });
    Eigen::Index j = 0;
    const double v = fastest(arm.read(), &j);
    if (faulted || v <= config.still_velocity) return {};
    std::ostringstream s;
    s.precision(2);
    s << std::fixed << "taken with the arm moving: " << chain.joint_names()[static_cast<std::size_t>(j)] << " at "
      << v << " rad/s after " << now() - t_start << " s still (episode.still_velocity, still_timeout)";
    return s.str();
  }

  // a perception's cost: its wall time counted (less `motion_wall_ms` spent moving the arm), its
  // latency charged on the clock (the arm still)
  void charge_perception(double t_start, std::chrono::steady_clock::time_point w0, double motion_wall_ms = 0.0) {
    result.perception_wall_ms += wall_ms_since(w0) - motion_wall_ms;
    ++result.perception_calls;
    clock.sleep_until(t0 + t_start + config.perception_latency);
  }

  // the arm still; capture the pipeline's cameras and run it, charging its latency on the clock.
  // When it finds nothing the cell can pick and a fallback is set, the fallback runs on the
  // same frames (plus any camera only it reads); its result replaces the pipeline's if it has
  // something to pick, or if the pipeline saw nothing at all (what the cameras saw is kept).
  perception::PerceptionResult perceive(int pick, perception::PerceptionInput& input) {
    const double t_start = now();
    const auto w0 = std::chrono::steady_clock::now();
    input = {};
    input.calibration = &calibration;
    input.table_z = config.table_z;
    double motion_wall_ms = 0.0;
    std::string moving;  // a frame from a camera on the arm taken with the arm moving (hold_still)
    if (!scan_q.empty() && !scan(input, motion_wall_ms, moving)) return {};
    const double t_captured = now();  // (after a scan's motion: the latency counts from here)
    const VectorXd q = arm.read().q;
    for (const std::string& cam : pipeline.cameras())
      if (cam != scan_camera) input.frames.push_back(frame(cam, q, &moving));
    perception::PerceptionResult r = pipeline.run(input);
    if (scan_q.empty()) drop_arm_detections(r, q);
    std::string detail = pipeline.name() + ": " + std::to_string(r.parcels.size()) + " parcels";
    for (const auto& f : r.flags) detail += "; " + f;
    if (fallback && pick_order(r, config).empty()) {
      for (const std::string& cam : fallback->cameras())
        if (!input.frame(cam)) input.frames.push_back(frame(cam, q, &moving));
      perception::PerceptionResult second = fallback->run(input);
      if (scan_q.empty()) drop_arm_detections(second, q);
      detail += "; fallback " + fallback->name() + ": " + std::to_string(second.parcels.size()) + " parcels";
      for (const auto& f : second.flags) detail += "; " + f;
      if (!pick_order(second, config).empty() || r.parcels.empty()) {
        r = std::move(second);
      } else {
        detail += "; kept " + pipeline.name() + "'s";
      }
    }
    if (!moving.empty()) detail += "; " + moving;
    charge_perception(t_captured, w0, motion_wall_ms);
    event("perceive", t_start, pick, detail);
    return r;
  }

  // the scan's frames, stop by stop from the end nearer the arm (the wall time of its motion
  // added to motion_wall_ms); false if the driver faulted
  bool scan(perception::PerceptionInput& input, double& motion_wall_ms, std::string& note) {
    const VectorXd q0 = arm.read().q;
    const bool reverse = (q0 - scan_q.back()).norm() < (q0 - scan_q.front()).norm();
    for (std::size_t i = 0; i < scan_q.size(); ++i) {
      const VectorXd& stop = scan_q[reverse ? scan_q.size() - 1 - i : i];
      const auto w0 = std::chrono::steady_clock::now();
      play(control::plan_joint_move(arm.read().q, stop, limits), control::ToolCommand::hold(false),
           config.scan_settle);
      motion_wall_ms += wall_ms_since(w0);
      if (faulted) return false;
      std::string moving;
      input.frames.push_back(frame(scan_camera, arm.read().q, &moving));
      if (!moving.empty() && note.empty()) note = "scan stop " + std::to_string(i + 1) + ": " + moving;
    }
    return true;
  }

  // does the arm stand between a fixed camera of the pipelines and the table? (joint origins,
  // midpoints of the links between them, and the tool point, projected with the calibration)
  bool arm_in_view(const VectorXd& q) {
    control::forward_kinematics(chain, q, kin);
    std::vector<Vector3d> pts;
    for (std::size_t i = 0; i < kin.p_BL.size(); ++i) {
      pts.push_back(config.X_WB * kin.p_BL[i]);
      if (i + 1 < kin.p_BL.size()) pts.push_back(config.X_WB * (0.5 * (kin.p_BL[i] + kin.p_BL[i + 1])));
    }
    pts.push_back(config.X_WB * (kin.X_BT * config.X_TE).translation());
    std::vector<std::string> cams = pipeline.cameras();
    if (fallback)
      for (const auto& c : fallback->cameras()) cams.push_back(c);
    for (const std::string& name : cams) {
      const perception::CalibratedCamera* cam = calibration.camera(name);
      if (!cam || !cam->parent.empty()) continue;
      for (const Vector3d& p : pts) {
        if (!within_table(p.head<2>(), config, 0.05) || p.z() < config.table_z) continue;
        cv::Point2d uv;
        if (perception::project(cam->model, cam->X_WC, p, &uv) && uv.x >= 0 && uv.y >= 0 &&
            uv.x < cam->model.size.width && uv.y < cam->model.size.height)
          return true;
      }
    }
    return false;
  }

  // drops detections on the arm itself (a robot self-filter): within self_filter of a segment
  // between its joint origins or to the tool point, at the configuration q the frames were taken
  void drop_arm_detections(perception::PerceptionResult& r, const VectorXd& q) {
    control::forward_kinematics(chain, q, kin);
    std::vector<Vector3d> pts;
    for (const auto& p : kin.p_BL) pts.push_back(config.X_WB * p);
    pts.push_back(config.X_WB * (kin.X_BT * config.X_TE).translation());
    auto near_arm = [&](const Vector3d& p) {
      for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
        const Vector3d ab = pts[i + 1] - pts[i];
        const double s = std::clamp((p - pts[i]).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
        if ((pts[i] + s * ab - p).norm() < config.self_filter) return true;
      }
      return false;
    };
    const auto end = std::remove_if(r.parcels.begin(), r.parcels.end(), [&](const perception::ParcelDetection& d) {
      return near_arm(d.grasp.p_WO);
    });
    const int removed = static_cast<int>(r.parcels.end() - end);
    r.parcels.erase(end, r.parcels.end());
    if (removed > 0) r.flags.push_back("self_filter: " + std::to_string(removed) + " detection(s) on the arm dropped");
  }

  Place* place_at(const Vector3d& p) {
    for (Place& pl : places)
      if ((pl.p_W - p).norm() < config.same_place) return &pl;
    return nullptr;
  }
  // the nearest place within label_follow of p whose failed grasp read a label, where nothing
  // of `seen` lies any more and p is the detection nearest it: a touch that did not seal can
  // push or tip its parcel (out of same_place), and then the parcel nearest its old place,
  // reading no label of its own, is that one (another one farther away, however near p, is not)
  Place* label_left_behind(const Vector3d& p, const std::vector<perception::ParcelDetection>& seen) {
    Place* best = nullptr;
    for (Place& pl : places) {
      if (!pl.label) continue;
      const double d = (pl.p_W - p).norm();
      if (d < config.same_place || d > config.label_follow) continue;
      if (best && d >= (best->p_W - p).norm()) continue;
      const bool nearer = std::any_of(seen.begin(), seen.end(), [&](const perception::ParcelDetection& s) {
        return (s.grasp.p_WO - pl.p_W).norm() < d - 1e-9;  // (d >= same_place: also one still there)
      });
      if (!nearer) best = &pl;
    }
    return best;
  }
  Place& place_for(const Vector3d& p) {
    if (Place* pl = place_at(p)) return *pl;
    places.push_back({p, 0, false, false, "", std::nullopt, 0, 0});
    return places.back();
  }
  // one more failure at the place of p: every max_attempts_per_parcel of them it is skipped,
  // for another round later (another_round), its reason `what` and the count
  Place& fail_at(const Vector3d& p, const std::string& what) {
    Place& pl = place_for(p);
    ++pl.failures;
    if (pl.failures % config.max_attempts_per_parcel == 0) {
      pl.skip = true;
      pl.retryable = true;
      pl.reason = what + " " + std::to_string(pl.failures) + " times";
    }
    return pl;
  }
  // the places skipped for failed grasps get another round (the table has changed, or nothing
  // else is left), within 2 x max_attempts_per_parcel failures in all; true if any did
  // `sorted`: a parcel was just sorted (the table changed); otherwise nothing else is left
  bool another_round(bool sorted) {
    bool any = false;
    for (Place& p : places) {
      if (!p.skip || !p.retryable || p.failures >= 2 * config.max_attempts_per_parcel) continue;
      // hemmed in: a round after each sort, else two in all
      if (!sorted && p.blocked_rounds >= 2) continue;
      // waiting for its label to show: only once nothing else is left
      if (sorted && p.waiting_for_label) continue;
      if (sorted && p.blocked_rounds > 0) p.blocked_rounds = 1;
      p.skip = false;
      p.waiting_for_label = false;
      any = true;
    }
    return any;
  }

  // the guarded touch's line: slow, and a gentle ramp (the arm's own inertia must not look like
  // a push to the effort monitor)
  control::CartesianOptions touch_options() const {
    control::CartesianOptions slow = cart;
    slow.max_speed = config.touch_speed;
    slow.max_acceleration = config.touch_speed / 0.15;
    return slow;
  }

  // A face whose label view read two labels inside its outline is two parcels seen as one (side
  // by side, at one height): a cup at its centre would land between them and lift both, or
  // neither. From the standoff over the centre, the cup moves over the label the cell sorts by
  // (`label`, on the face's plane: a label lies whole on its parcel, so its centre is on that
  // parcel's face, the cup's width inside it) and the touch is planned again from there.
  // False (the plan as it was) if either line fails or would fold the arm.
  bool onto_label(PickPlan& plan, const LabelOnFace& label, const control::ToolCommand& open) {
    Isometry3d X_WE = plan.X_WE_grasp;
    X_WE.translation() = label.p_W;
    Isometry3d X_WE_standoff = X_WE, X_WE_contact = X_WE;
    X_WE_standoff.translation() -= X_WE.linear().col(2) * config.standoff;
    X_WE_contact.translation() += X_WE.linear().col(2) * config.press_depth;
    const control::CartesianResult over = planner->line(arm.read().q, X_BW * X_WE_standoff, smooth_limits, cart);
    if (!over.ok()) return false;
    const control::CartesianResult touch =
        planner->line(over.trajectory.end(), X_BW * X_WE_contact, smooth_limits, touch_options());
    if (!touch.ok() || !self_collision(over.trajectory).empty() || !self_collision(touch.trajectory).empty())
      return false;
    play(over.trajectory, open, config.settle_time);
    plan.X_WE_grasp = X_WE;
    plan.touch = touch.trajectory;
    plan.q_contact = touch.trajectory.end();
    return true;
  }

  // A push over: the tool, off and pointing down, comes down beside a face too narrow for the
  // cup and pushes the parcel across the face's short side at three quarters of its height (a
  // second push: 1 cm below its top edge),
  // until its centre of mass has passed the edge it turns about (half again, and 1 cm more),
  // so that it falls onto its side, a wider face.
  struct TopplePlan {
    control::JointTrajectory to_above, down, near, push;  // near: the last 2 cm down, slowly
    Vector3d u_W = Vector3d::Zero();  // the push's direction (horizontal)
    double distance = 0.0;            // m the tool moves along u_W
    double z_above = 0.0;             // m, W: the tool point's height above the parcel
  };

  // plans a push over of `d` (a face narrower than min_face) from q_now: toward the robot where
  // the parcel would fall onto the table and onto no other face seen, or else away from it;
  // false with why where neither way has room, the face is tilted, the parcel is not taller
  // than the face is wide (it would land on a face no wider), or the arm cannot make the moves
  bool plan_topple(const perception::ParcelDetection& d, const std::vector<perception::ParcelDetection>& seen,
                   const VectorXd& q_now, bool high, TopplePlan& plan, std::string& why) {
    const Vector3d n = d.grasp.normal_W.normalized();
    if (std::abs(n.z()) < std::cos(25.0 * M_PI / 180)) {
      why = "its face is tilted " + std::to_string(static_cast<int>(std::lround(std::acos(std::abs(n.z())) * 180 / M_PI))) +
            " deg";
      return false;
    }
    const double length = d.size.x(), width = d.size.y();
    const double height = height_of(d, config.table_z);
    if (!(width > 0 && length > 0) || height <= width + 0.005 || std::min(height, length) < config.min_face) {
      why = "on its side it would show no face the cup fits (" + mm(length) + " x " + mm(height) + " mm)";
      return false;
    }
    Vector3d x = d.X_WP.linear().col(0), y = d.X_WP.linear().col(1);
    x.z() = 0;
    y.z() = 0;
    if (x.norm() < 1e-6 || y.norm() < 1e-6) {
      why = "its face has no direction in the table's plane";
      return false;
    }
    x.normalize();
    y.normalize();
    const Vector3d c = d.X_WP.translation();
    const double r = config.tool_radius;
    const double gap = kToppleGap;
    // the second push as high as its side allows (1 cm below its top edge, for the height's
    // error): the higher the push, the less of it the table's friction must hold for the parcel
    // to turn rather than slide (at three quarters of its height, default seed 13's 83 mm parcel
    // slid). Not the first: pushed that high, seed 9's 62 mm parcel did not come to rest on a
    // wider side
    const double h_push = high ? std::max(0.015, height - kTopplePushBelowTop)
                               : std::clamp(0.75 * height, 0.015, height - kTopplePushBelowTop);
    // the parcel turns about its far bottom edge: the pushed point has moved this far when its
    // centre of mass is over that edge
    const double tip = std::atan2(width, height);
    const double travel = width * (1 - std::cos(tip)) + h_push * std::sin(tip);
    plan.distance = gap + 1.5 * travel + 0.01;
    // the outlines (W xy) that must be free: where it lands, where the tool comes down and the
    // strip it pushes through; every face seen but the parcel's own, grown by 1 cm
    auto rect = [&](const Vector3d& centre, const Vector3d& along, double half_along, const Vector3d& across,
                    double half_across) {
      std::vector<Eigen::Vector2d> v;
      for (const auto& [a, b] : {std::pair(-1, -1), std::pair(1, -1), std::pair(1, 1), std::pair(-1, 1)})
        v.push_back((centre + a * half_along * along + b * half_across * across).head<2>());
      return v;
    };
    auto on_table = [&](const std::vector<Eigen::Vector2d>& poly) {
      return std::all_of(poly.begin(), poly.end(),
                         [&](const Eigen::Vector2d& p) { return within_table(p, config, -0.01); });
    };
    auto hits = [&](const std::vector<Eigen::Vector2d>& poly) -> const perception::ParcelDetection* {
      for (const auto& o : seen) {
        if (&o == &d || (o.grasp.p_WO - d.grasp.p_WO).norm() < 1e-6) continue;
        std::vector<Eigen::Vector2d> face;
        const Vector3d oc = o.X_WP.translation();
        for (const Vector3d& k : o.corners_W) {
          Vector3d g = k - oc;
          g.z() = 0;
          face.push_back((k + 0.01 * g.normalized()).head<2>());
        }
        if (convex_overlap(poly, face)) return &o;
      }
      return nullptr;
    };
    // toward the base first
    Vector3d u = y;
    const Vector3d to_base = config.X_WB.translation() - c;
    if (u.dot(to_base) < 0) u = -u;
    std::string last = "no room";
    for (int side = 0; side < 2; ++side, u = -u) {
      const std::vector<Eigen::Vector2d> lands =
          rect(c + u * (width / 2 + height / 2 + 0.005), u, height / 2 + 0.005, x, length / 2 + 0.01);
      const Vector3d start = c - u * (width / 2 + r + gap);
      const std::vector<Eigen::Vector2d> strip =
          rect(start + u * (plan.distance / 2), u, plan.distance / 2 + r + 0.01, x, r + 0.01);
      const char* way = side == 0 ? "toward the robot" : "away from the robot";
      if (!on_table(lands)) {
        last = std::string("pushed ") + way + " it would fall off the table";
        continue;
      }
      if (const auto* o = hits(lands)) {
        last = std::string("pushed ") + way + " it would fall onto the parcel at " + where(o->grasp.p_WO);
        continue;
      }
      if (const auto* o = hits(strip)) {
        last = std::string("the tool, to push it ") + way + ", would come down on the parcel at " + where(o->grasp.p_WO);
        continue;
      }
      // the tool pointing down, its yaw the one whose posture above lies nearest home
      const Vector3d hint0 = from_base(start);
      plan.z_above = d.grasp.p_WO.z() + 0.05;
      double best = std::numeric_limits<double>::infinity();
      Isometry3d X_best;
      VectorXd q_above;
      for (int k = 0; k < 4; ++k) {
        const Isometry3d X = tool_down(Vector3d(start.x(), start.y(), plan.z_above),
                                       Eigen::AngleAxisd(M_PI / 2 * k, Vector3d::UnitZ()) * hint0);
        VectorXd q;
        if (!solve(X, config.q_home, q, last) || !self_collision(q).empty()) continue;
        const double cost = (q - config.q_home).cwiseAbs().maxCoeff();
        if (cost < best) {
          best = cost;
          X_best = X;
          q_above = q;
        }
      }
      if (!std::isfinite(best)) {
        last = std::string("no posture above it to push it ") + way + ": " + last;
        continue;
      }
      Isometry3d X_near = X_best, X_down = X_best, X_end = X_best;
      X_down.translation().z() = config.table_z + h_push;
      X_near.translation().z() = std::min(plan.z_above, X_down.translation().z() + 0.02);
      X_end.translation() = X_down.translation() + u * plan.distance;
      const control::CartesianResult down = planner->line(q_above, X_BW * X_near, smooth_limits, cart);
      const control::CartesianResult near =
          down.ok() ? planner->line(down.trajectory.end(), X_BW * X_down, smooth_limits, touch_options()) : down;
      if (!near.ok()) {
        last = "down beside it: " + near.message;
        continue;
      }
      const control::CartesianResult push = planner->line(near.trajectory.end(), X_BW * X_end, smooth_limits, touch_options());
      if (!push.ok()) {
        last = "the push: " + push.message;
        continue;
      }
      // (smooth: the descent takes the servos' effort at its start as its baseline)
      plan.to_above = control::plan_joint_move(q_now, q_above, smooth_limits);
      if (const std::string hit = self_collision(plan.to_above) + self_collision(down.trajectory) +
                                  self_collision(near.trajectory) + self_collision(push.trajectory);
          !hit.empty()) {
        last = "the arm would meet itself (" + hit + ")";
        continue;
      }
      plan.down = down.trajectory;
      plan.near = near.trajectory;
      plan.push = push.trajectory;
      plan.u_W = u;
      why.clear();
      return true;
    }
    why = last;
    return false;
  }

  // pushes over the first narrow face on the table (nearest the robot first) that it can, once
  // per place: true once it has moved (the table must be perceived again); each face it cannot
  // push over gets a skip event with the reason
  bool topple_one(const perception::PerceptionResult& seen, int pick) {
    if (!config.topple_narrow || jaw || config.min_face <= 0 || topples >= config.max_picks) return false;
    const control::ToolCommand off = control::ToolCommand::hold(false);
    std::vector<const perception::ParcelDetection*> narrow;
    for (const auto& d : seen.parcels) {
      const double short_side = std::min(d.size.x(), d.size.y());
      if (!over_table(d, config) || short_side <= 0 || short_side >= config.min_face) continue;
      if (const Place* pl = place_at(d.grasp.p_WO); pl && pl->topples >= kMaxTopples) continue;
      narrow.push_back(&d);
    }
    const Vector3d b = config.X_WB.translation();
    std::stable_sort(narrow.begin(), narrow.end(), [&](const perception::ParcelDetection* l, const perception::ParcelDetection* r) {
      return (l->grasp.p_WO - b).head<2>().norm() < (r->grasp.p_WO - b).head<2>().norm();
    });
    for (const perception::ParcelDetection* d : narrow) {
      const std::string what = "parcel at " + where(d->grasp.p_WO) + ": its face is " +
                               mm(std::min(d->size.x(), d->size.y())) + " mm wide, too narrow for the cup";
      Place& here = place_for(d->grasp.p_WO);
      const int pushed = here.topples++;
      const bool high = pushed > 0;
      TopplePlan tp;
      std::string why;
      if (!plan_topple(*d, seen.parcels, arm.read().q, high, tp, why)) {
        here.topples = kMaxTopples;  // (no way now: not tried again)
        event("skip", now(), pick, what + ", and it cannot be pushed over: " + why);
        continue;
      }
      ++topples;
      const double t_start = now();
      play(tp.to_above, off, 0.0);
      if (faulted) return true;
      play(tp.down, off, config.settle_time);
      if (faulted) return true;
      // the last of the way down beside it, stopped by anything it meets there (the servos
      // feel the push)
      const control::JointState start = arm.read();
      bool blocked = false;
      play(tp.near, off, 0.0, [&](const control::JointState& js, const control::ToolState&) {
        blocked = std::abs(push_since(start, js)) > config.touch_force;
        return blocked;
      });
      if (!blocked && !faulted) play(tp.push, off, 0.0);
      if (faulted) return true;
      // back up above it
      const VectorXd q = arm.read().q;
      const double z = (config.X_WB * control::tip_pose(chain, q, kin) * config.X_TE).translation().z();
      const control::CartesianResult up =
          planner->move_by(q, X_BW.linear() * Vector3d(0, 0, std::max(0.0, tp.z_above - z)), limits, cart);
      play(up.ok() ? up.trajectory : control::plan_joint_move(q, config.q_home, limits), off, 0.0);
      // a parcel that slid instead of turning over has had this many pushes where it went (a
      // second one there, higher, and then no more)
      if (!blocked) {
        Place& went = place_for(d->grasp.p_WO + tp.u_W * (tp.distance - kToppleGap));
        went.topples = std::max(went.topples, pushed + 1);
      }
      const bool toward = tp.u_W.dot(b - d->grasp.p_WO) > 0;
      event("topple", t_start, pick,
            what + (blocked ? ": the tool met something on its way down beside it; left as it was"
                            : ": pushed over " + std::string(toward ? "toward" : "away from") + " the robot (" +
                                  mm(tp.distance) + " mm)") +
                (high ? "; its second push, 1 cm below its top edge" : ""));
      return true;
    }
    return false;
  }

  // the horizontal unit vector from the robot base toward p_W (W x where p_W is over the base)
  Vector3d from_base(const Vector3d& p_W) const {
    Vector3d r = p_W - config.X_WB.translation();
    r.z() = 0;
    return r.norm() > 1e-6 ? r.normalized() : Vector3d::UnitX();
  }

  // the label camera's pose in E, where it rides with the tool (on the tip link, or on the link
  // that carries it rigidly: the last joint's); none otherwise
  std::optional<Isometry3d> label_camera_in_E() const {
    const perception::CalibratedCamera* cam =
        config.label_camera.empty() ? nullptr : calibration.camera(config.label_camera);
    if (!cam || (cam->parent != chain.tip_link() && cam->parent != chain.joints().back().child_link))
      return std::nullopt;
    const Isometry3d X_TC = cam->parent == chain.tip_link() ? cam->X_LC : chain.X_LT().inverse() * cam->X_LC;
    return config.X_TE.inverse() * X_TC;
  }

  // the second label view of a tilted face (CellConfig::second_view_tilt), from the first's
  // joints: the camera turned from the face's normal halfway toward its upper side's, aimed at
  // the edge they share, kSecondViewDistance of the first view's distance from it; false where
  // the arm cannot reach it within kSecondViewTurn of every joint's first-view angle, or meets
  // itself there
  bool second_label_view(const perception::ParcelDetection& d, const VectorXd& q_first, VectorXd& q_view) {
    const std::optional<Isometry3d> X_EC = label_camera_in_E();
    const UpperSide side = upper_side(d);
    if (!X_EC || d.round || side.axis.z() <= 0.0) return false;
    const Vector3d n = d.grasp.normal_W.normalized();
    const Isometry3d X_WC1 = config.X_WB * control::tip_pose(chain, q_first, kin) * config.X_TE * *X_EC;
    Isometry3d X_WC = Isometry3d::Identity();
    X_WC.linear() = Eigen::Quaterniond::FromTwoVectors(n, (n + side.axis).normalized()).toRotationMatrix() *
                    X_WC1.linear();
    X_WC.translation() = side.edge_W - X_WC.linear().col(2) * kSecondViewDistance * config.label_distance;
    std::string ignored;
    return solve(X_WC * X_EC->inverse(), q_first, q_view, ignored) &&
           (q_view - q_first).cwiseAbs().maxCoeff() < kSecondViewTurn && self_collision(q_view).empty();
  }

  // IK for the tool pose X_WE, nearest `seed`; false with the reason
  bool solve(const Isometry3d& X_WE, const VectorXd& seed, VectorXd& q, std::string& why) {
    const Isometry3d X_BT = X_BW * X_WE * config.X_TE.inverse();
    control::IkResult r;
    if (ur && config.full_pose_ik) {
      r = ur->solve(X_BT, seed, q);
    } else {
      control::IkData data(chain);
      r = control::solve_ik(chain, X_BT, seed, cart.ik, data, q);
    }
    if (!r.ok()) why = control::to_string(r.status) + " (" + mm(r.position_error) + " mm off)";
    return r.ok();
  }

  // plans pre-grasp, approach and lift for a detection from q_now
  bool plan_pick(const perception::ParcelDetection& d, const std::vector<perception::ParcelDetection>& seen,
                 const VectorXd& q_now, PickPlan& plan, std::string& why) {
    plan.blocked = false;
    if (jaw && config.jaw_max_width > 0 && d.grasp.jaw_width > config.jaw_max_width) {
      why = "too wide for the jaw (" + mm(d.grasp.jaw_width) + " mm > " + mm(config.jaw_max_width) + " mm)";
      return false;
    }
    // the tool's x hint: the base-to-parcel direction, so the wrist stays in its usual posture;
    // for suction, the yaw (free) is the one whose IK lies nearest home
    const Vector3d hint0 = from_base(d.grasp.p_WO);
    // a jaw closes across the short side (either way round), or across the long side when it
    // opens that wide; a placement whose fingers would land on a neighbour is not taken
    const double short_side = d.grasp.jaw_width > 0 ? d.grasp.jaw_width : d.size.y();
    const double long_side = d.size.x() > 0 ? d.size.x() : short_side;
    // suction, where no yaw reaches the face's centre: the cup off it toward the base, halfway
    // and all the way to where its rim (tool_radius) meets the outline; and, where no motion
    // to the centre can be planned (near the base, the approach would fold the arm onto
    // itself), the same away from the base but no farther than kMaxOffCentreNear, then as far
    // toward it
    std::vector<Vector3d> toward, away;
    if (!jaw && !d.round && d.size.x() > 0 && d.size.y() > 0) {
      const Eigen::Matrix3d R_WP = d.X_WP.linear();
      Vector3d t = -from_base(d.grasp.p_WO);
      t -= R_WP.col(2) * t.dot(R_WP.col(2));
      if (t.norm() > 1e-6) {
        t.normalize();
        double reach = std::numeric_limits<double>::infinity();
        for (int i = 0; i < 2; ++i) {
          const double c = std::abs(t.dot(R_WP.col(i)));
          if (c > 1e-6) reach = std::min(reach, (0.5 * d.size(i) - config.tool_radius) / c);
        }
        if (reach >= kMinOffCentre) {
          toward = {0.5 * reach * t, reach * t};
          // (no farther than kMaxOffCentreNear: the parcel's weight about the cup's rim; held
          // 71 mm off its centre, a parcel of seed 1 fell off the cup during its transfer)
          const double first = std::min(0.5 * reach, kMaxOffCentreNear), last = std::min(reach, kMaxOffCentreNear);
          away = {-first * t};
          if (last > first + 1e-3) away.push_back(-last * t);
        }
      }
    }
    plan.off_centre = 0.0;
    // the candidates at one shift of the cup: k = 0..3: suction, the four yaws a quarter turn
    // apart; a jaw, the two sides (k even / odd) closing across the short side (k < 2) or
    // across the long side
    std::string last_why = "no IK", blocked_by;
    struct GraspCandidate {
      double cost;
      Isometry3d X_WE;
      VectorXd q_pre;
      double width, off_centre;
    };
    const auto candidates_at = [&](const Vector3d& shift, double off_centre) {
      std::vector<GraspCandidate> candidates;
      for (int k = 0; k < 4; ++k) {
        const double a = jaw ? M_PI * (k % 2) : M_PI / 2 * k;
        const Vector3d hint = Eigen::AngleAxisd(a, Vector3d::UnitZ()) * hint0;
        Isometry3d X_WE = grasp_tool_pose(d, jaw, hint);
        X_WE.translation() += shift;
        double width = 0.0;
        if (jaw) {
          width = short_side;
          if (k >= 2) {
            // across the long side: y along it
            width = long_side;
            if (config.jaw_max_width > 0 && width > config.jaw_max_width) continue;
            if (!config.jaw_gap_table.empty() && width + 2 * config.jaw_open_margin >= config.jaw_gap_table.back().second)
              continue;
            X_WE.linear() = X_WE.linear() * Eigen::AngleAxisd(M_PI / 2, Vector3d::UnitZ()).toRotationMatrix();
          }
          X_WE.translation() += jaw_offset(d, X_WE, width);
          const std::string on = jaw_fingers_hit(X_WE, width, d, seen);
          if (!on.empty()) {
            blocked_by = on;
            continue;
          }
        }
        // the pre-grasp out along the normal, nearer the face where the arm cannot reach that far
        Isometry3d X_WE_pre = X_WE;
        VectorXd q_pre;
        bool reached = false;
        bool near = false;
        for (const double approach : {config.approach_distance, kShortApproach}) {
          if (approach > config.approach_distance) break;
          X_WE_pre.translation() = X_WE.translation() - X_WE.linear().col(2) * approach;
          near = approach < config.approach_distance;
          if ((reached = solve(X_WE_pre, config.q_home, q_pre, last_why))) break;
        }
        if (!reached) continue;
        if (const std::string hit = self_collision(q_pre); !hit.empty()) {
          last_why = "the arm would meet itself (" + hit + ")";
          continue;
        }
        // (any yaw whose pre-grasp lies the whole approach distance out first)
        const double cost = (q_pre - config.q_home).cwiseAbs().maxCoeff() + (near ? 100.0 : 0.0);
        candidates.push_back({cost, X_WE, q_pre, width, off_centre});
      }
      // the cheapest first
      std::stable_sort(candidates.begin(), candidates.end(),
                       [](const GraspCandidate& a, const GraspCandidate& b) { return a.cost < b.cost; });
      return candidates;
    };
    // the centre, else the shifts toward the base, the first with a reachable pre-grasp
    std::vector<GraspCandidate> candidates = candidates_at(Vector3d::Zero(), 0.0);
    const bool at_centre = !candidates.empty();
    for (std::size_t si = 0; si < toward.size() && candidates.empty(); ++si)
      candidates = candidates_at(toward[si], toward[si].norm());
    if (candidates.empty() && !blocked_by.empty()) {
      why = "the jaw's fingers would land on the parcel at " + blocked_by;
      plan.blocked = true;
      return false;
    }
    if (candidates.empty()) {
      const Vector3d& nn = d.grasp.normal_W;
      why = "pre-grasp unreachable (face normal " + mm(nn.x()) + ", " + mm(nn.y()) + ", " + mm(nn.z()) +
            " x 1e-3): " + last_why;
      return false;
    }
    // the cheapest candidate whose motions clear the other parcels (the others are tried only
    // where one would sweep the arm through a parcel); where none does, the pick waits for its
    // neighbours
    if (scene_check) set_scene(d, seen);
    const auto try_candidates = [&](const std::vector<GraspCandidate>& cs, std::string& first_why,
                                    bool& any_scene_hit) {
      for (const GraspCandidate& c : cs) {
        plan.X_WE_grasp = c.X_WE;
        plan.q_pre = c.q_pre;
        plan.jaw_width = c.width;
        plan.off_centre = c.off_centre;
        plan.scene_hit = false;
        plan.via.clear();
        if (finish_plan(d, seen, q_now, plan, why)) return true;
        if (first_why.empty()) first_why = why;
        if (!plan.scene_hit) break;
        any_scene_hit = true;
      }
      return false;
    };
    std::string first_why;
    bool any_scene_hit = false;  // (the cheapest failed there: the pick waits, whatever the others did)
    if (try_candidates(candidates, first_why, any_scene_hit)) return true;
    // the motions to the centre fold the arm onto itself (or fail otherwise, not on another
    // parcel): the cup off the centre away from the base, then as far toward it (held-out
    // seeds 56 and 58: faces 23-26 cm from the base's axis)
    if (!any_scene_hit && at_centre) {
      std::vector<std::pair<Vector3d, double>> more;
      for (const Vector3d& v : away) more.emplace_back(v, -v.norm());
      if (!away.empty()) more.emplace_back(-away[0], away[0].norm());
      for (const auto& [shift, off] : more) {
        const std::vector<GraspCandidate> cs = candidates_at(shift, off);
        std::string shifted_why;
        bool shifted_hit = false;
        if (!cs.empty() && try_candidates(cs, shifted_why, shifted_hit)) return true;
      }
    }
    why = first_why;
    plan.scene_hit = any_scene_hit;
    plan.blocked = any_scene_hit;
    return false;
  }

  // the rest of plan_pick for the grasp in `plan` (X_WE_grasp, q_pre, jaw_width, off_centre):
  // the label view, the move to the pick, the approach, the touch and the lift; false with
  // `why`, and plan.scene_hit where a motion would sweep the arm through another parcel
  bool finish_plan(const perception::ParcelDetection& d, const std::vector<perception::ParcelDetection>& seen,
                   const VectorXd& q_now, PickPlan& plan, std::string& why) {
    // the label view: the wrist camera looking straight at O from label_distance, the tool in
    // the grasp's orientation; the approach then runs from there. A jaw returns to the
    // pre-grasp by a joint move, so its view may also keep the tool in the grasp's orientation
    // with the camera's axis (at its mount's angle) through O, turned about the face normal
    // through O by a half or a quarter turn (a camera mounted well beside the tool reaches
    // round then). A suction cup's view, where the first is out of reach, turns so too, then
    // comes as near as approach_distance, and returns to the pre-grasp the same way
    VectorXd q_start = plan.q_pre;
    plan.label_view = false;
    bool view_off_line = false;  // the view lies off the approach: back to the pre-grasp from it
    const std::optional<Isometry3d> X_EC_label = d.label ? std::nullopt : label_camera_in_E();
    if (X_EC_label) {
      const Isometry3d& X_EC = *X_EC_label;
      std::vector<Isometry3d> views;  // X_WE
      {
        Isometry3d X_WC = Isometry3d::Identity();
        X_WC.linear() = plan.X_WE_grasp.linear() * X_EC.linear();
        X_WC.translation() = d.grasp.p_WO - X_WC.linear().col(2) * config.label_distance;
        views.push_back(X_WC * X_EC.inverse());
      }
      // (a suction cup turns about its axis as freely, where that first view is out of reach;
      // then also from approach_distance)
      std::vector<double> distances{config.label_distance};
      if (!jaw && config.approach_distance < config.label_distance) distances.push_back(config.approach_distance);
      for (const double distance : distances) {
        for (const double turn : {0.0, M_PI, M_PI / 2, -M_PI / 2}) {
          if (!jaw && turn == 0.0 && distance == config.label_distance) continue;  // the first view
          const Eigen::Matrix3d R = Eigen::AngleAxisd(turn, d.grasp.normal_W).toRotationMatrix();
          Isometry3d X_WE = Isometry3d::Identity();
          X_WE.linear() = R * plan.X_WE_grasp.linear();
          const Eigen::Matrix3d R_WC = X_WE.linear() * X_EC.linear();
          X_WE.translation() = d.grasp.p_WO - R_WC.col(2) * distance - X_WE.linear() * X_EC.translation();
          views.push_back(X_WE);
        }
        if (jaw) break;
      }
      for (std::size_t k = 0; k < views.size() && !plan.label_view; ++k) {
        VectorXd q_label;
        std::string ignored;
        if (solve(views[k], plan.q_pre, q_label, ignored) &&
            (k > 0 || (q_label - plan.q_pre).cwiseAbs().maxCoeff() < 1.0) && self_collision(q_label).empty()) {
          q_start = q_label;
          plan.label_view = true;
          plan.q_label = q_label;
          view_off_line = jaw || k > 0;
        }
      }
    }
    plan.to_pre = control::plan_joint_move(q_now, q_start, limits);
    // approach: straight along z_E to a standoff short of the face, then a slow guarded move
    // to press_depth past it that ends as soon as the tool reports a hold (a jaw: straight to
    // the grasp, no touch)
    Isometry3d X_WE_standoff = plan.X_WE_grasp;
    if (!jaw) X_WE_standoff.translation() -= plan.X_WE_grasp.linear().col(2) * config.standoff;
    plan.label_to_pre = control::JointTrajectory();
    if (view_off_line) {
      plan.label_to_pre = control::plan_joint_move(q_start, plan.q_pre, limits);
      q_start = plan.q_pre;
    }
    // a move to the pick that sweeps a link through another parcel goes by a via point: over
    // the pre-grasp at the transfer height, or home (each leg a joint move)
    plan.z_transfer = transfer_height(d, seen);
    if (const control::Collision hit = scene_hit(plan.to_pre); hit.colliding) {
      std::vector<std::pair<VectorXd, const char*>> vias;
      Isometry3d X_WE_over = plan.X_WE_grasp;
      X_WE_over.translation() = (config.X_WB * planner->tool_pose(plan.q_pre, cart)).translation();
      X_WE_over.translation().z() = std::max(X_WE_over.translation().z(), plan.z_transfer);
      VectorXd q_over;
      std::string ignored;
      if (solve(X_WE_over, plan.q_pre, q_over, ignored)) vias.emplace_back(q_over, "by a via point over the pick");
      if (config.q_home.size() == q_now.size()) vias.emplace_back(config.q_home, "by way of home");
      bool clear = false;
      for (const auto& [q_via, via_name] : vias) {
        control::JointTrajectory by = control::plan_joint_move(q_now, q_via, limits);
        const control::JointTrajectory on = control::plan_joint_move(q_via, plan.to_pre.end(), limits);
        if (scene_hit(by).colliding || scene_hit(on).colliding || !self_collision(by).empty() ||
            !self_collision(on).empty())
          continue;
        by.append(on);
        plan.to_pre = std::move(by);
        plan.via = std::string(via_name) + " (a joint move would sweep the arm through " + hit.obstacle + ")";
        clear = true;
        break;
      }
      if (!clear) {
        why = "the move to the pick would sweep the arm through " + hit.obstacle + " (" + hit.link +
              "), by any via point";
        plan.scene_hit = true;
        return false;
      }
    }
    const control::CartesianResult down = planner->line(q_start, X_BW * X_WE_standoff, smooth_limits, cart);
    if (!down.ok()) {
      why = "approach: " + down.message;
      return false;
    }
    plan.approach = down.trajectory;
    // the lift to the transfer height (over the piles in the bins, or, where the arm cannot
    // reach that high from the pick, over their rims)
    const auto lift_to_transfer = [&](const VectorXd& q) {
      control::CartesianResult up = lift_from(q, why, plan.z_transfer);
      if (up.ok()) return up;
      const double z_rims = transfer_height(d, seen, false);
      if (z_rims < plan.z_transfer - 1e-6) {
        std::string why_rims;
        control::CartesianResult low = lift_from(q, why_rims, z_rims);
        if (low.ok()) {
          plan.z_transfer = z_rims;
          why.clear();
          return low;
        }
      }
      return up;
    };
    if (jaw) {
      plan.touch = control::JointTrajectory();
      plan.q_contact = down.trajectory.end();
      return lift_to_transfer(plan.q_contact).ok();
    }
    Isometry3d X_WE_contact = plan.X_WE_grasp;
    X_WE_contact.translation() += plan.X_WE_grasp.linear().col(2) * config.press_depth;
    const control::CartesianResult touch =
        planner->line(down.trajectory.end(), X_BW * X_WE_contact, smooth_limits, touch_options());
    if (!touch.ok()) {
      why = "touch: " + touch.message;
      return false;
    }
    plan.touch = touch.trajectory;
    plan.q_contact = touch.trajectory.end();
    // the lift is planned again from where the arm stops; this checks that one exists
    const control::CartesianResult up = lift_to_transfer(plan.q_contact);
    if (!up.ok()) return false;
    using Motion = std::pair<const char*, const control::JointTrajectory*>;
    for (const auto& [what, motion] : {Motion("the move to the pick", &plan.to_pre),
                                       Motion("the approach", &plan.label_to_pre),
                                       Motion("the approach", &plan.approach),
                                       Motion("the touch", &plan.touch), Motion("the lift", &up.trajectory)}) {
      if (const std::string hit = self_collision(*motion); !hit.empty()) {
        why = std::string(what) + " would run the arm into itself (" + hit + ")";
        return false;
      }
    }
    for (const auto& [what, motion] : {Motion("the approach", &plan.label_to_pre), Motion("the approach", &plan.approach),
                                       Motion("the touch", &plan.touch), Motion("the lift", &up.trajectory)}) {
      if (const control::Collision hit = scene_hit(*motion, true); hit.colliding) {
        why = std::string(what) + " would sweep the arm through " + hit.obstacle + " (" + hit.link + ")";
        plan.scene_hit = true;
        return false;
      }
    }
    return true;
  }

  // the jaw command that opens it to the detection's width plus the margins (fully open when
  // the table does not say, or the width is beyond it)
  control::ToolCommand jaw_open_for(double width) const {
    const auto& table = config.jaw_gap_table;
    const double gap = width + 2 * config.jaw_open_margin;
    if (table.size() < 2 || width <= 0 || gap >= table.back().second) return control::ToolCommand::hold(false);
    control::ToolCommand c = control::ToolCommand::hold(false);
    c.jaw = control::ToolCommand::Jaw::kPosition;
    c.jaw_position = table.front().first;
    for (std::size_t i = 1; i < table.size(); ++i) {
      const auto& [q0, g0] = table[i - 1];
      const auto& [q1, g1] = table[i];
      if (gap > g1) continue;
      c.jaw_position = g1 > g0 ? q0 + (q1 - q0) * (gap - g0) / (g1 - g0) : q1;
      break;
    }
    return c;
  }

  // a jaw grasp's tool point from the face centre O (in W): down the parcel's side, halfway
  // or as far as the fingertips may go above the table, and across so that the fixed pad
  // stands jaw_side_gap off the face's side (the moving jaw pushes the parcel against it)
  Vector3d jaw_offset(const perception::ParcelDetection& d, const Isometry3d& X_WE, double width) const {
    const Vector3d z = X_WE.linear().col(2), y = X_WE.linear().col(1);
    const double height = std::max(0.0, d.grasp.p_WO.z() - config.table_z);
    const double depth = std::min(height / 2, height - config.jaw_reach - config.jaw_tip_clearance);
    return z * depth + y * (config.jaw_fixed_pad - width / 2 - config.jaw_side_gap);
  }

  // where the jaw's two fingers come down around a grasp at X_WE opened for `width`: the fixed
  // one behind -jaw_fixed_pad, the moving one past the open gap, each jaw_finger_width wide
  // along x and jaw_finger_thickness thick, with 3 mm to spare. Returns the position of the first
  // other detection whose face they would land on (its top above the fingertips), or "".
  std::string jaw_fingers_hit(const Isometry3d& X_WE, double width, const perception::ParcelDetection& self,
                              const std::vector<perception::ParcelDetection>& seen) const {
    const double margin = 0.003;
    const double gap = std::min(width + 2 * config.jaw_open_margin,
                                config.jaw_gap_table.empty() ? width + 2 * config.jaw_open_margin
                                                             : config.jaw_gap_table.back().second);
    const double tip_z = (X_WE * Vector3d(0, 0, config.jaw_reach)).z();
    const double y_fixed = -config.jaw_fixed_pad, y_moving = -config.jaw_fixed_pad + gap;
    const std::array<std::pair<double, double>, 2> fingers = {
        std::make_pair(y_fixed - config.jaw_finger_thickness - margin, y_fixed),
        std::make_pair(y_moving, y_moving + config.jaw_finger_thickness + margin)};
    const double half_x = config.jaw_finger_width / 2 + margin;
    for (const auto& o : seen) {
      if ((o.grasp.p_WO - self.grasp.p_WO).norm() < config.same_place) continue;
      if (o.grasp.p_WO.z() < tip_z) continue;  // the fingers pass above it
      std::vector<Eigen::Vector2d> poly;
      for (const auto& c : o.corners_W) poly.push_back(c.head<2>());
      if (poly.size() < 3) continue;
      for (const auto& [y0, y1] : fingers) {
        std::vector<Eigen::Vector2d> box;
        for (const auto& [sx, sy] : {std::make_pair(-half_x, y0), std::make_pair(half_x, y0),
                                     std::make_pair(half_x, y1), std::make_pair(-half_x, y1)})
          box.push_back((X_WE * Vector3d(sx, sy, 0)).head<2>());
        if (convex_overlap(box, poly)) return where(o.grasp.p_WO);
      }
    }
    return "";
  }

  // the push (N) along the tool's approach axis from a change in the servos' effort (one-axis
  // least squares: see control::axial_push for why not a 3-D force fit)
  double push_force(const VectorXd& q, const VectorXd& d_tau) {
    return control::axial_push(chain, q, config.X_TE, config.X_TE.linear().col(2), d_tau, kin);
  }
  // that push at `now` since `start` (the guarded moves' baseline); 0 where the driver reports
  // no effort
  double push_since(const control::JointState& start, const control::JointState& now) {
    if (start.effort.size() != now.effort.size() || now.effort.size() == 0) return 0.0;
    return push_force(now.q, now.effort - start.effort);
  }

  // m: the parcel's height, as it lies in a bin (its face up): measured, or the face's height
  // over the table
  static double height_of(const perception::ParcelDetection& d, double table_z) {
    return d.size.z() > 0 ? d.size.z() : std::max(0.02, d.grasp.p_WO.z() - table_z);
  }

  // how far a picked parcel may hang below the tool point: its face's height above the table
  // (what lies under the face), and more for a face tilted by t (a box resting on the table
  // below a face tilted by t reaches at most height / cos t along the face's normal, which
  // points down once the tool turns the face level for the transfer)
  static double hang_of(const perception::ParcelDetection& d, double table_z) {
    const double h = height_of(d, table_z);
    const Vector3d n = d.grasp.normal_W.normalized();
    return h / std::max(0.5, std::abs(n.z()));
  }

  // what the cell has dropped into each bin (no camera sees the bins): the parcels' volume and
  // the tallest, for the height its pile may reach
  struct Pile {
    double volume = 0.0;   // m^3, of the parcels' boxes
    double tallest = 0.0;  // m
  };
  std::map<int, Pile> piles;

  void add_to_pile(const BinPlace& b, const perception::ParcelDetection& d) {
    const double h = hang_of(d, config.table_z);
    Pile& p = piles[b.id];
    p.volume += std::max(0.0, d.size.x()) * std::max(0.0, d.size.y()) * h;
    p.tallest = std::max(p.tallest, h);
  }

  // W z of a bin's rim, or (with_piles) of the pile in it where that may reach higher: the
  // tallest parcel, or the parcels' volume spread over the floor at config.pile_fill
  double rim_z(const BinPlace& b, bool with_piles = true) const {
    double top = b.size.z();
    const auto it = piles.find(b.id);
    if (with_piles && it != piles.end() && config.pile_fill > 0) {
      const double floor = std::max(1e-4, (b.size.x() - 2 * b.wall) * (b.size.y() - 2 * b.wall));
      top = std::max({top, it->second.tallest, it->second.volume / (config.pile_fill * floor)});
    }
    return b.p_W.z() + top;
  }

  // where the cell put what it dropped into each bin (made on a bin's first drop)
  std::map<int, BinFill> fills;

  BinFill& fill_of(const BinPlace& b) {
    auto it = fills.find(b.id);
    if (it == fills.end()) {
      const Eigen::Vector2d inner = (b.size.head<2>() - Eigen::Vector2d::Constant(2 * b.wall)).cwiseMax(1e-3);
      it = fills.emplace(b.id, BinFill(b.p_W, inner, kDropWallGap, config.X_WB.translation().head<2>())).first;
    }
    return it->second;
  }

  // a drop over a bin: the posture at the release, the seed its IK started from (the lift
  // posture turned about the base toward the bin), and where the parcel goes in the bin's fill
  struct Drop {
    VectorXd q, seed;
    BinFill::Place place;
  };

  // "" or, where the fill has no place for the parcel below the bin's rim, what says so (the
  // heights are the faces' over the table, so a parcel picked off another stands less high)
  std::string full_note(const BinPlace& bin, const Drop& drop, const perception::ParcelDetection& target) const {
    const double above = drop.place.base + height_of(target, config.table_z) - bin.size.z();
    if (above <= 0) return "";
    return "; bin " + std::to_string(bin.id) + " is full: the parcel may stand up to " + mm(above) +
           " mm above its rim (each parcel taken as tall as its face stood over the table, which a "
           "parcel picked off another is not; empty it, or give the cell a larger bin)";
  }

  // the drop for the parcel the tool holds, at the transfer height: over the place the bin's
  // fill has for it (its long side along a side of the bin: the tool turns about its axis to
  // lie it so), the lowest the arm reaches; where it reaches none of those (or the face's size
  // is unknown), over the bin's middle with the tool's yaw as at the lift (turned with the
  // base, then about its axis in 45 degree steps until the arm reaches it). false (with why)
  // where the arm reaches no drop over the bin.
  bool plan_drop(const BinPlace& bin, const PickPlan& plan, const perception::ParcelDetection& target,
                 const VectorXd& q_lift, Drop& drop, std::string& why) {
    const Isometry3d X_WE_lift = config.X_WB * control::tip_pose(chain, q_lift, kin) * config.X_TE;
    // the turn about the base from the lift to over p_W (W xy)
    const Vector3d b = config.X_WB.translation();
    const double from = std::atan2(X_WE_lift.translation().y() - b.y(), X_WE_lift.translation().x() - b.x());
    auto turn_to = [&](const Eigen::Vector2d& p_W) {
      return std::remainder(std::atan2(p_W.y() - b.y(), p_W.x() - b.x()) - from, 2 * M_PI);
    };
    // the tool pointing down at p_W (xy, at height z) with its x axis at W yaw psi, and the
    // seed for it
    auto tool_at = [&](const Eigen::Vector2d& p_W, double psi, double z, VectorXd& seed) {
      seed = q_lift;
      seed[0] += turn_to(p_W);
      Isometry3d X = Isometry3d::Identity();
      X.linear() = (Eigen::AngleAxisd(psi, Vector3d::UnitZ()) * Eigen::AngleAxisd(M_PI, Vector3d::UnitX()))
                       .toRotationMatrix();
      X.translation() = Vector3d(p_W.x(), p_W.y(), z);
      return X;
    };
    // the tool's yaw kept from the lift (the parcel hangs under it), turned with the base
    const Vector3d x = X_WE_lift.linear().col(0);
    const double psi_lift = std::hypot(x.x(), x.y()) > 1e-6 ? std::atan2(x.y(), x.x()) : 0.0;
    auto kept_yaw = [&](const Eigen::Vector2d& p_W) { return psi_lift + turn_to(p_W); };
    // the face under the tool once it is level: its long side at theta in E's xy, its centre
    // at c_E; with the tool pointing down at yaw psi, the long side lies at W yaw psi - theta
    // and the centre at the tool point + Rz(psi) (c_E.x, -c_E.y)
    const Isometry3d X_EP = plan.X_WE_grasp.inverse() * target.X_WP;
    const double theta = std::atan2(X_EP.linear()(1, 0), X_EP.linear()(0, 0));
    const Eigen::Vector2d c_E = X_EP.translation().head<2>();
    auto centre_offset = [&](double psi) {
      return Eigen::Rotation2Dd(psi) * Eigen::Vector2d(c_E.x(), -c_E.y());
    };
    BinFill& fill = fill_of(bin);
    const double length = target.size.x(), width = target.size.y();
    // the release at the transfer height (over every bin's rim and pile); where the arm cannot
    // reach that high over this bin (another bin's pile raised it: held-out seed 55), over
    // this bin's own rim and pile
    const double z_own = std::max(config.table_z + config.clearance,
                                  rim_z(bin) + hang_of(target, config.table_z) + config.drop_height);
    std::vector<double> heights{plan.z_transfer};
    if (z_own < plan.z_transfer - 1e-3) heights.push_back(z_own);
    const std::vector<BinFill::Place> places =
        length > 0 && width > 0
            ? fill.places(length + 2 * kDropMargin, width + 2 * kDropMargin, kept_yaw(bin.p_W.head<2>()) - theta)
            : std::vector<BinFill::Place>{};
    for (const double z : heights) {
      for (std::size_t i = 0; i < places.size() && i < kDropPlaces; ++i) {
        const BinFill::Place& pl = places[i];
        // of the two tool yaws that lie the parcel so, the nearer the kept one first
        const double psi_kept = kept_yaw(pl.p_W);
        const double psi0 = pl.yaw + theta;
        const double psi = psi0 + M_PI * std::round((psi_kept - psi0) / M_PI);
        for (double p : {psi, psi + (std::remainder(psi_kept - psi, 2 * M_PI) > 0 ? M_PI : -M_PI)}) {
          const Isometry3d X = tool_at(pl.p_W - centre_offset(p), p, z, drop.seed);
          if (solve(X, drop.seed, drop.q, why)) {
            drop.place = pl;
            return true;
          }
        }
      }
      // over the middle, the yaw kept
      const Eigen::Vector2d mid = bin.p_W.head<2>();
      for (int r = 0; r < 8; ++r) {
        const double psi = kept_yaw(mid) + M_PI / 4 * r;
        const Isometry3d X = tool_at(mid, psi, z, drop.seed);
        if (solve(X, drop.seed, drop.q, why)) {
          drop.place.p_W = mid + centre_offset(psi);
          drop.place.yaw = psi - theta;
          // it lands on whatever is there
          drop.place.base = fill.rest_height(drop.place.p_W, drop.place.yaw, length, width);
          return true;
        }
      }
    }
    return false;
  }

  // the height (W z of the tool point) a transfer of `target` keeps: the clearance, and above
  // every bin rim (or pile) and every face seen higher than the target's own by the parcel's hang
  // (with_piles false: above the rims alone, for a pick from which the arm cannot lift as high)
  double transfer_height(const perception::ParcelDetection& target,
                         const std::vector<perception::ParcelDetection>& seen, bool with_piles = true) const {
    const double hang = hang_of(target, config.table_z);
    double z = config.table_z + config.clearance;
    for (const BinPlace& b : config.bins)
      z = std::max(z, rim_z(b, with_piles) + hang + config.drop_height);
    for (const auto& o : seen) {
      const double top = o.grasp.p_WO.z();
      if (top > target.grasp.p_WO.z() + config.transfer_margin && top <= config.table_z + config.max_face_height)
        z = std::max(z, top + hang + config.transfer_margin);
    }
    return z;
  }

  // straight up from q to the transfer height (at least z_min)
  control::CartesianResult lift_from(const VectorXd& q, std::string& why, double z_min = -1e9) {
    const Isometry3d X_WE = config.X_WB * control::tip_pose(chain, q, kin) * config.X_TE;
    const double z = X_WE.translation().z();
    const double z_clear = std::max({config.table_z + config.clearance, z + config.approach_distance, z_min});
    const Vector3d up_W(0, 0, z_clear - z);
    control::CartesianResult up = planner->move_by(q, X_BW.linear() * up_W, limits, cart);
    // far out the arm cannot rise straight up that high: straight up off the face a little,
    // then up and in toward the base, the least inward that is reachable
    const double first = std::min(kLiftFirst, up_W.z());
    control::CartesianResult off;
    if (!up.ok() && up_W.z() > first) off = planner->move_by(q, X_BW.linear() * Vector3d(0, 0, first), limits, cart);
    for (int k = 1; !up.ok() && off.ok() && k <= kLiftInwardSteps; ++k) {
      const Vector3d rest = up_W - Vector3d(0, 0, first) - from_base(X_WE.translation()) * (kLiftInward * k);
      control::CartesianResult in = planner->move_by(off.trajectory.end(), X_BW.linear() * rest, limits, cart);
      if (!in.ok()) continue;
      control::JointTrajectory both = off.trajectory;
      both.append(in.trajectory);
      in.trajectory = std::move(both);
      up = std::move(in);
    }
    if (!up.ok()) why = "lift: " + up.message;
    return up;
  }

  static control::JointPath spline_through(const std::vector<VectorXd>& via) {
    Eigen::MatrixXd knots(via.front().size(), static_cast<Eigen::Index>(via.size()));
    Eigen::VectorXd arc(static_cast<Eigen::Index>(via.size()));
    for (std::size_t i = 0; i < via.size(); ++i) {
      const auto c = static_cast<Eigen::Index>(i);
      knots.col(c) = via[i];
      arc[c] = i == 0 ? 0.0 : arc[c - 1] + std::max(1e-3, (via[i] - via[i - 1]).norm());
    }
    return control::JointPath(knots, arc);
  }

  // a parcel hanging `hang` below the tool point (reaching `radius` about it) along the path
  // comes down over a bin to less than half the drop height above its rim
  bool clips_a_rim(const control::JointPath& path, double hang, double radius) {
    constexpr int kSamples = 60;
    const double gap = 0.5 * config.drop_height;
    VectorXd q(chain.dof()), dq(chain.dof()), ddq(chain.dof());
    for (int k = 0; k <= kSamples; ++k) {
      path.evaluate(path.length() * k / kSamples, q, dq, ddq);
      const Vector3d p = (config.X_WB * control::tip_pose(chain, q, kin) * config.X_TE).translation();
      for (const BinPlace& b : config.bins) {
        const Vector3d d = (p - b.p_W).cwiseAbs();
        if (d.x() < b.size.x() / 2 + radius && d.y() < b.size.y() / 2 + radius &&
            p.z() - hang < rim_z(b) + gap)
          return true;
      }
    }
    return false;
  }

  // knots between the postures of a transfer, so that the tool stays level between them (a
  // spline through two postures at one height dips between them where the elbow unfolds, on
  // the UR5e enough to drag a hanging parcel through a bin wall): a posture solved
  // every kLevelStep of the tool's way, at the higher of the two heights, on the arc about the
  // base (radius and bearing in proportion: a straight line may pass over the base, where the
  // parcel meets the arm's own shoulder)
  std::vector<VectorXd> level_knots(const std::vector<VectorXd>& via) {
    constexpr double kLevelStep = 0.08;  // m
    const Vector3d base = config.X_WB.translation();
    std::vector<VectorXd> out{via.front()};
    for (std::size_t i = 0; i + 1 < via.size(); ++i) {
      const Isometry3d A = config.X_WB * control::tip_pose(chain, via[i], kin) * config.X_TE;
      const Isometry3d B = config.X_WB * control::tip_pose(chain, via[i + 1], kin) * config.X_TE;
      const Eigen::Vector2d a = A.translation().head<2>() - base.head<2>();
      const Eigen::Vector2d b = B.translation().head<2>() - base.head<2>();
      const double ra = a.norm(), rb = b.norm();
      const double ta = std::atan2(a.y(), a.x());
      const double turn = std::remainder(std::atan2(b.y(), b.x()) - ta, 2 * M_PI);
      const double way = std::abs(rb - ra) + std::abs(turn) * std::max(ra, rb);
      const int n = static_cast<int>(std::ceil(way / kLevelStep));
      const Eigen::Quaterniond qa(A.linear()), qb(B.linear());
      for (int k = 1; k < n; ++k) {
        const double s = static_cast<double>(k) / n;
        const double r = ra + s * (rb - ra), t = ta + s * turn;
        Isometry3d X = Isometry3d::Identity();
        X.linear() = qa.slerp(s, qb).toRotationMatrix();
        X.translation() = Vector3d(base.x() + r * std::cos(t), base.y() + r * std::sin(t),
                                   std::max(A.translation().z(), B.translation().z()));
        VectorXd q;
        std::string ignored;
        // (seeded by the straight joint-space blend, which keeps the arm's branch)
        const VectorXd blend = via[i] + s * (via[i + 1] - via[i]);
        if (!solve(X, blend, q, ignored) || (q - blend).cwiseAbs().maxCoeff() > 0.5) continue;
        out.push_back(q);
      }
      out.push_back(via[i + 1]);
    }
    return out;
  }

  // plays a trajectory on the arm with a fixed tool command; `stop` ends it early (checked
  // every tick); `hold` s of holding the end after it
  control::LoopResult play(const control::JointTrajectory& traj, const control::ToolCommand& tool,
                           double hold, const std::function<bool(const control::JointState&, const control::ToolState&)>& stop = {},
                           const std::function<void(const control::ToolState&)>& watch = {}) {
    if (!arm.status().ok() || arm.status().state != control::DriverState::kEnabled) {
      // a fault or e-stop since the last motion: nothing more is commanded
      fault(arm.status().message.empty() ? std::string("driver ") + control::to_string(arm.status().state)
                                         : arm.status().message);
      control::LoopResult r;
      r.end = control::LoopEnd::kFault;
      r.status = arm.status();
      return r;
    }
    goal_q = traj.end();
    goal_tool = tool;
    control::ControlLoop loop(arm, clock, config.control_period);
    const double t_begin = clock.now();
    const double period = config.control_period;
    VectorXd q, qd, qdd;
    auto controller = [&](double t, const control::JointState& js, const control::ToolState& ts) {
      if (watch) watch(ts);
      if (stop && stop(js, ts)) loop.request_stop();
      traj.sample(t - t_begin + period, q, qd, qdd);
      control::ArmCommand c;
      c.q = q;
      c.qd = qd;
      c.tool = tool;
      return c;
    };
    control::LoopResult r = loop.run(controller, traj.duration() + hold);
    if (!r.status.ok()) fault(r.status.message);
    return r;
  }

  // holds q with a tool command for up to `duration`, or until stop
  control::LoopResult hold_at(const VectorXd& q, const control::ToolCommand& tool, double duration,
                              const std::function<bool(const control::JointState&, const control::ToolState&)>& stop = {}) {
    control::JointTrajectory still;
    still.append(control::JointPath::line(q, q), control::TimeScaling(0.0, 1.0, 1.0));
    return play(still, tool, duration, stop);
  }

  void fault(const std::string& message) {
    if (faulted) return;
    faulted = true;
    result.stop_reason = "driver_fault";
    result.message = message;
    event("fault", now(), -1, message);
  }

  // A label view's frame being decoded while the arm goes on (the bin is needed only for the
  // transfer): the frame is taken with the arm still, the decode runs on its own thread, and
  // its latency is charged from the capture, so it costs the cycle only what the grasp and the
  // lift do not cover
  struct PendingLabel {
    std::unique_ptr<perception::PerceptionInput> input;
    std::future<perception::PerceptionResult> result;
    double t_captured = 0.0;
    double wall_ms = 0.0;      // the decode's own wall time (set by its thread)
    bool second_view = false;  // a tilted face's second view (CellConfig::second_view_tilt)
    std::string moving;        // the frame was taken with the arm moving (hold_still)
    double still_s = 0.0;      // s the arm held still for it (motion, in the cycle's split)
  };

  std::unique_ptr<PendingLabel> start_label_read() {
    auto pending = std::make_unique<PendingLabel>();
    const double t_asked = now();
    pending->input = std::make_unique<perception::PerceptionInput>();
    pending->input->calibration = &calibration;
    pending->input->table_z = config.table_z;
    pending->input->frames.push_back(frame(config.label_camera, arm.read().q, &pending->moving));
    // (the frame's time: after the arm's wait for stillness, if any)
    pending->t_captured = pending->input->frames.back().t;
    pending->still_s = pending->t_captured - t_asked;
    PendingLabel* p = pending.get();
    pending->result = std::async(std::launch::async, [this, p] {
      const auto w0 = std::chrono::steady_clock::now();
      perception::PerceptionResult r = qr.run(*p->input);
      p->wall_ms = wall_ms_since(w0);
      return r;
    });
    return pending;
  }

  // the pending label's result, waiting (on the clock) for what of its latency is left; its
  // read_label event is placed at the capture (overlapping what the arm did meanwhile, if it
  // went on)
  // (the labels on the face, nearest its centre first: labels_on_face; from a second view,
  // where none is on the face, those on its upper side: labels_on_upper_side; and, where none
  // is read, the area of the label paper seen on the face but not read: unread_label_on_face)
  std::vector<LabelOnFace> finish_label_read(PendingLabel& pending, const perception::ParcelDetection& d,
                                             const std::vector<perception::ParcelDetection>& others, int pick,
                                             double* waited, double* unread_m2) {
    perception::PerceptionResult r = pending.result.get();
    result.perception_wall_ms += pending.wall_ms;
    ++result.perception_calls;
    const double t_wait = now();
    const bool went_on = t_wait > pending.t_captured + 1e-9;  // the arm moved meanwhile
    clock.sleep_until(t0 + pending.t_captured + config.perception_latency);
    *waited = now() - t_wait;
    const perception::Frame& f = pending.input->frames.front();
    std::vector<LabelOnFace> on_face = labels_on_face(d, r.labels, f, config.label_margin, others);
    const bool on_side = on_face.empty() && pending.second_view;
    if (on_side) on_face = labels_on_upper_side(d, r.labels, others);
    *unread_m2 = on_face.empty() ? unread_label_on_face(d, r.unread_labels, f, kMaxUnreadLabel * label_area()) : 0.0;
    if (observer) observer->on_label(f, r, pick);
    // (its charged latency, whether the arm waited for it or went on meanwhile)
    log(CellEvent{pending.t_captured, config.perception_latency, "read_label", pick,
                  (pending.second_view ? std::string("second view: ") : std::string()) +
                      (!on_face.empty() ? on_face.front().payload + (on_side ? " (on the parcel's upper side)" : "")
                                        : "no label read on the target (" + std::to_string(r.labels.size()) +
                                              " seen" +
                                              (*unread_m2 > 0 ? "; label paper on it, not read: " +
                                                                    percent(*unread_m2 / label_area()) + " % of a label"
                                                              : std::string()) +
                                              ")") +
                      (pending.moving.empty() ? "" : "; " + pending.moving) +
                      (went_on ? "; decoded while the arm went on" : "")});
    return on_face;
  }

  // the label paper on a tilted face's upper side that the scene's frames show, in labels'
  // areas: the most any frame of a camera other than the label camera shows
  // (unread_label_on_upper_side over find_unread_labels with nothing read)
  double paper_on_upper_side(const perception::ParcelDetection& d, const perception::PerceptionInput& input,
                             const perception::PerceptionResult& seen) const {
    double most = 0.0;
    for (const perception::Frame& f : input.frames) {
      if (f.camera == config.label_camera) continue;
      most = std::max(most, unread_label_on_upper_side(d, perception::find_unread_labels(f), f,
                                                       kMaxUnreadLabel * label_area(), seen.parcels));
    }
    return most / label_area();
  }

  // m^2 of one label as printed
  double label_area() const {
    const double side = qr.params().label_size > 0 ? qr.params().label_size : kDefaultLabelSize;
    return side * side;
  }

  const BinPlace* bin_for(const std::optional<std::string>& label) {
    std::vector<int> sort_bins;
    int reject = -1;
    for (const BinPlace& b : config.bins) {
      if (b.reject) {
        if (reject < 0) reject = b.id;
      } else {
        sort_bins.push_back(b.id);
      }
    }
    const int id = perception::choose_bin(label, sort_bins, reject);
    for (const BinPlace& b : config.bins)
      if (b.id == id) return &b;
    return nullptr;
  }

  CellResult run() {
    result = {};
    places.clear();
    faulted = false;
    t0 = clock.now();
    if (arm.status().state == control::DriverState::kClosed) arm.open();
    if (arm.status().state == control::DriverState::kOpen) arm.enable();
    if (!arm.status().ok()) {
      fault(arm.status().message);
      return finish();
    }
    control::ToolCommand off = control::ToolCommand::hold(false);
    // home first
    {
      const double t_start = now();
      const VectorXd q = arm.read().q;
      if ((q - config.q_home).cwiseAbs().maxCoeff() > 1e-3) {
        play(control::plan_joint_move(q, config.q_home, limits), off, 0.05);
        event("home", t_start, -1, "to the home pose");
      }
    }
    int distrusted = 0;  // flagged perceptions in a row
    // the faces on the table the tool could not take when the cell last meant to stop for them
    // (W, m): a stop for faces left needs them seen again, in a new frame, near where they were
    // (a face in one frame only may be the cameras' noise)
    std::optional<std::vector<Vector3d>> left_to_confirm;
    // a perception taken ahead (during a release) and its input
    std::optional<std::pair<perception::PerceptionInput, perception::PerceptionResult>> ahead;
    int pick = 0;
    while (!faulted) {
      const int attempts =
          static_cast<int>(std::count_if(result.picks.begin(), result.picks.end(),
                                         [](const PickRecord& p) {
                                           // (a parcel lifted whose bin could not be reached was grasped)
                                           return p.outcome != "unreachable" || p.t_grasped >= 0;
                                         }));
      if (attempts >= config.max_picks) {
        result.stop_reason = "attempt_budget";
        result.message = std::to_string(attempts) + " grasp attempts made (max_picks)";
        break;
      }
      if (now() > config.time_budget) {
        result.stop_reason = "time_budget";
        result.message = "time budget of " + std::to_string(config.time_budget) + " s spent";
        break;
      }
      const double cycle_start = now();
      perception::PerceptionInput input;
      perception::PerceptionResult seen;
      const bool taken_ahead = ahead.has_value();
      if (ahead) {
        // taken while the last parcel was released over its bin
        input = std::move(ahead->first);
        seen = std::move(ahead->second);
        ahead.reset();
      } else {
        // out of the cameras' way first
        const VectorXd q = arm.read().q;
        // (home itself may be in view: then the self-filter has to do)
        if ((q - config.q_home).cwiseAbs().maxCoeff() > 1e-2 && arm_in_view(q)) {
          const double t_start = now();
          play(control::plan_joint_move(q, config.q_home, limits), off, 0.0);
          event("home", t_start, pick, "out of the cameras' view");
          if (faulted) break;
        }
        seen = perceive(pick, input);
      }
      const double perception_s = now() - cycle_start;
      if (faulted) break;

      const std::vector<int> order = pick_order(seen, config);
      if (order.empty()) {
        if (observer) observer->on_perception(input, seen, -1);
        // a result that cannot be trusted is not an empty table: look once more
        const bool flagged = std::any_of(seen.flags.begin(), seen.flags.end(),
                                         [](const std::string& f) {
                                           return f.rfind("empty_scene", 0) != 0 && f.rfind("self_filter", 0) != 0;
                                         });
        if (flagged && ++distrusted <= 1) continue;
        // the table is clear when the cameras see so from home: a look taken ahead, over a bin,
        // is not enough (the arm's shadow or its self-filter may hide the table)
        if (taken_ahead) continue;
        // parcels on their side, too narrow for the cup, are pushed over first
        if (!flagged && topple_one(seen, pick)) {
          left_to_confirm.reset();  // (a push moves what it meets: the looks before confirm nothing)
          if (faulted) break;
          continue;
        }
        // faces on the table that the tool cannot take (too narrow, pushed over already): the
        // table is not clear, once a second look sees them too
        std::vector<Vector3d> left;
        for (const auto& d : seen.parcels)
          if (over_table(d, config)) left.push_back(d.X_WP.translation());
        if (!flagged && !left.empty() && !left_to_confirm) {
          left_to_confirm = left;
          continue;
        }
        const auto seen_before = [&](const Vector3d& p) {
          return !left_to_confirm || std::any_of(left_to_confirm->begin(), left_to_confirm->end(),
                                                 [&](const Vector3d& q) { return (p - q).norm() < kSeenAgain; });
        };
        const long narrow = std::count_if(left.begin(), left.end(), seen_before);
        // none seen in both looks: a face of one of them, for the message
        std::string unconfirmed;
        if (left_to_confirm && narrow == 0)
          unconfirmed = !left.empty() ? where(left.front()) : where(left_to_confirm->front());
        result.stop_reason = flagged ? "perception_failed" : narrow > 0 ? "nothing_pickable" : "table_clear";
        result.message = flagged ? "perception: " + seen.flags.front()
                         : narrow > 0 ? "the cameras see " + std::to_string(narrow) +
                                            " face(s) on the table too narrow for the tool" +
                                            (jaw ? " (a jaw does not push parcels over)"
                                             : config.topple_narrow
                                                 ? " (each pushed over twice already, or with no way to push it)"
                                                 : " (pushing them over is off: topple_narrow)")
                         : seen.parcels.empty() ? "the cameras see no parcel"
                                                : "the cameras see no pickable parcel on the table";
        if (!flagged && narrow == 0 && !unconfirmed.empty())
          result.message += " (a face at " + unconfirmed + " was in one of two looks only)";
        break;
      }
      distrusted = 0;
      left_to_confirm.reset();
      // the first pickable candidate
      const double plan_start = now();
      const auto w0 = std::chrono::steady_clock::now();
      const VectorXd q_now = arm.read().q;
      PickPlan plan;
      int chosen = -1;
      for (int i : order) {
        const auto& d = seen.parcels[i];
        Place* pl = place_at(d.grasp.p_WO);
        if (pl && pl->skip) continue;
        std::string why;
        if (plan_pick(d, seen.parcels, q_now, plan, why)) {
          chosen = i;
          break;
        }
        Place& skipped = place_for(d.grasp.p_WO);
        skipped.skip = true;
        // hemmed in by its neighbours: once they are gone it may be taken
        skipped.retryable = plan.blocked;
        if (plan.blocked) ++skipped.blocked_rounds;
        skipped.scene_blocked = plan.scene_hit;
        skipped.reason = why;
        PickRecord rec;
        rec.pick = pick;
        rec.p_W_target = d.grasp.p_WO;
        rec.detection = d;
        rec.outcome = "unreachable";
        rec.reason = why;
        rec.t_start = rec.t_end = now();
        result.picks.push_back(rec);
        event("skip", now(), pick, "parcel at " + where(d.grasp.p_WO) + ": " + why);
        ++pick;
      }
      result.planning_wall_ms += wall_ms_since(w0);
      clock.sleep_until(t0 + plan_start + config.planning_latency);
      if (observer) observer->on_perception(input, seen, chosen);
      if (chosen < 0) {
        // before giving up: the places skipped for failed grasps get their second round
        if (another_round(false)) continue;
        // every place left that the arm could reach is one whose motions would sweep it
        // through another parcel seen: the next pick goes as it would without the scene check
        // (it may push that parcel), rather than none
        if (!scene_waived) {
          bool any = false;
          for (Place& pl : places) {
            if (!pl.skip || !pl.scene_blocked) continue;
            pl.skip = false;
            any = true;
          }
          if (any) {
            scene_waived = true;
            continue;
          }
        }
        if (topple_one(seen, pick)) {
          if (faulted) break;
          continue;
        }
        result.stop_reason = "nothing_pickable";
        result.message = "every parcel the cameras see was skipped";
        break;
      }
      const perception::ParcelDetection& target = seen.parcels[chosen];
      event("plan", plan_start, pick,
            "parcel at " + where(target.grasp.p_WO) +
                (plan.off_centre > 0 ? "; the cup " + mm(plan.off_centre) +
                                           " mm off the face's centre, toward the base (out of reach there)"
                 : plan.off_centre < 0 ? "; the cup " + mm(-plan.off_centre) +
                                             " mm off the face's centre, away from the base (the motions to the "
                                             "centre would fold the arm onto itself)"
                                       : "") +
                (scene_waived ? "; not checked against the other parcels (every pick left would sweep the arm "
                                "through one): the arm may push them"
                              : ""));
      scene_waived = false;

      PickRecord rec;
      rec.pick = pick;
      rec.p_W_target = target.grasp.p_WO;
      rec.detection = target;
      rec.t_start = cycle_start;
      rec.perception_s = perception_s;
      rec.planning_s = config.planning_latency;
      const Place* known = place_at(target.grasp.p_WO);
      rec.attempt = known ? known->failures + 1 : 1;
      double t_motion = 0.0;
      // runs a motion step, counts its time, logs it; detail is text or a function giving it
      // once the step is done
      auto timed = [&](const std::string& kind, const std::function<void()>& what, const auto& detail) {
        const double t_start = now();
        what();
        t_motion += now() - t_start;
        if (faulted && now() - t_start < 1e-9) return;  // refused at once: nothing happened
        if constexpr (std::is_invocable_v<decltype(detail)>) {
          event(kind, t_start, pick, detail());
        } else {
          event(kind, t_start, pick, detail);
        }
      };

      // a jaw opens only as wide as this parcel needs
      const control::ToolCommand open = jaw ? jaw_open_for(plan.jaw_width) : off;
      timed("approach", [&] { play(plan.to_pre, open, 0.0); },
            std::string(plan.label_view ? "to the label view" : "to the pre-grasp") + (plan.via.empty() ? "" : ", " + plan.via));
      if (faulted) break;
      rec.label = target.label;
      // the label view's frame, taken now and decoded on its own thread
      std::unique_ptr<PendingLabel> pending;
      if (!rec.label && !config.label_camera.empty()) {
        pending = start_label_read();
        t_motion += pending->still_s;
      }
      // the label once it is needed: what the frame showed or, not read this time (another
      // view, another light), what a failed grasp here read before; and the bin it names
      const BinPlace* bin = nullptr;
      bool settled = false;
      std::vector<LabelOnFace> target_labels;  // what the label view read on the target
      double unread_m2 = 0.0;  // the label paper its views saw on the target but did not read
      const auto settle_label = [&] {
        if (settled) return;
        settled = true;
        if (pending) {
          double waited = 0.0;
          double unread = 0.0;
          target_labels = finish_label_read(*pending, target, seen.parcels, pick, &waited, &unread);
          unread_m2 = std::max(unread_m2, unread);
          if (!target_labels.empty()) rec.label = target_labels.front().payload;
          rec.perception_s += waited;
          pending.reset();
        }
        const Place* here = rec.label ? nullptr : place_at(target.grasp.p_WO);
        if (here && here->label) {
          rec.label = here->label;
          event("read_label", now(), pick, "remembered from the last attempt here: " + *rec.label);
        } else if (!rec.label) {
          if (Place* left = label_left_behind(target.grasp.p_WO, seen.parcels)) {
            // (used once: the parcel now has its own place and memory)
            rec.label = left->label;
            left->label.reset();
            event("read_label", now(), pick,
                  "remembered from a failed grasp " + mm((left->p_W - target.grasp.p_WO).norm()) +
                      " mm away, whose parcel has left that place: " + *rec.label);
          }
        }
        bin = bin_for(rec.label);
        if (bin) rec.bin = bin->id;
      };
      // a face tilted far over, whose view read no label on it: a second view from above its
      // upper edge, then back to the first to approach as planned (the arm waits for the first
      // decode here; the second is decoded while it goes on)
      if (pending && plan.label_view && config.second_view_tilt < M_PI / 2 - 1e-9 &&
          std::acos(std::clamp(target.grasp.normal_W.normalized().z(), -1.0, 1.0)) >= config.second_view_tilt) {
        VectorXd q_second;
        // (the wait only where a second view is reachable and the scene's frames show label
        // paper on the upper side)
        const bool reachable = second_label_view(target, plan.q_label, q_second);
        const double side_paper =
            reachable && config.second_view_paper > 0 ? paper_on_upper_side(target, input, seen) : 0.0;
        const bool second_view = reachable && (config.second_view_paper <= 0 || side_paper >= config.second_view_paper);
        if (second_view) settle_label();
        if (second_view && !rec.label) {
          timed("approach", [&] { play(control::plan_joint_move(plan.q_label, q_second, limits), open, 0.0); },
                "to a second label view, over the face's upper edge" +
                    (config.second_view_paper > 0
                         ? " (the scene's frames show label paper there: " + percent(side_paper) + " % of a label)"
                         : std::string()));
          if (faulted) break;
          pending = start_label_read();
          t_motion += pending->still_s;
          pending->second_view = true;
          settled = false;
          timed("approach", [&] { play(control::plan_joint_move(q_second, plan.q_label, limits), open, 0.0); },
                "back to the first label view");
          if (faulted) {
            settle_label();
            break;
          }
        }
      }
      // label paper seen on the target but no label read: a neighbour lies across its label, or
      // a shadow's edge. Once per place, the pick waits until nothing else is left (the
      // neighbour may go first, the light change)
      const auto label_hidden = [&] {
        const Place* here = place_at(target.grasp.p_WO);
        return config.defer_unread_labels && settled && !rec.label && unread_m2 >= kMinUnreadLabel * label_area() &&
               unread_m2 < kWholeUnreadLabel * label_area() && !(here && here->label_deferred);
      };
      const auto defer_pick = [&] {
        Place& waiting = place_for(target.grasp.p_WO);
        waiting.skip = true;
        waiting.retryable = true;
        waiting.label_deferred = true;
        waiting.waiting_for_label = true;
        waiting.reason = "label paper on it (" + percent(unread_m2 / label_area()) + " % of a label), no label read";
        rec.outcome = "deferred";
        rec.reason = waiting.reason;
        rec.motion_s = t_motion;
        rec.t_end = now();
        result.picks.push_back(rec);
        event("skip", now(), pick, waiting.reason + ": it waits until nothing else is left");
        ++pick;
      };
      // with a reject bin for what reads nothing, the arm goes on to the grasp while the frame
      // is decoded (the bin is needed only for the transfer); without one it waits for the
      // label: an unread parcel is then left where it lies
      if (!bin_for(std::nullopt)) settle_label();
      if (settled && !bin && label_hidden()) {
        defer_pick();
        continue;
      }
      if (settled && !bin) {
        // unreadable and no reject bin: leave it
        Place& skipped = place_for(target.grasp.p_WO);
        skipped.skip = true;
        skipped.retryable = false;
        skipped.reason = "label unreadable and no reject bin";
        rec.outcome = "unreachable";
        rec.reason = skipped.reason;
        rec.t_end = now();
        result.picks.push_back(rec);
        event("skip", now(), pick, skipped.reason);
        ++pick;
        continue;
      }
      if (!plan.label_to_pre.empty()) {
        timed("approach", [&] { play(plan.label_to_pre, open, 0.0); }, "to the pre-grasp");
        if (faulted) {
          settle_label();
          break;
        }
      }
      const control::ToolCommand on = control::ToolCommand::hold(true);
      bool hidden = false;  // the label view saw label paper on the target, read none
      timed("grasp", [&] {
        // the approach ends at rest; let the servos settle so their effort is a clean baseline
        play(plan.approach, open, config.settle_time);
        if (faulted) return;
        // (the label view's frame, decoded by now: settling it ends `pending`)
        const bool viewed = pending != nullptr;
        // a hidden label keeps the parcel waiting, untouched
        if (config.defer_unread_labels && viewed) {
          settle_label();
          if (label_hidden()) {
            hidden = true;
            return;
          }
        }
        // two labels on the target: two parcels seen as one; the cup goes onto the one it sorts
        if (!jaw && config.split_merged_faces && viewed) {
          settle_label();
          const long inside = std::count_if(target_labels.begin(), target_labels.end(),
                                            [](const LabelOnFace& l) { return l.inside; });
          if (rec.label && inside >= 2 && target_labels.front().inside) {
            const double t_split = now();
            const bool moved = onto_label(plan, target_labels.front(), open);
            if (faulted) return;
            event("plan", t_split, pick,
                  std::to_string(inside) + " labels on the target (parcels seen as one face): " +
                      (moved ? "onto " + *rec.label + "'s, " + mm((target_labels.front().p_W - target.grasp.p_WO).norm()) +
                                   " mm from its centre"
                             : "no way onto " + *rec.label + "'s; at its centre"));
          }
        }
        const control::JointState start = arm.read();
        touch_force = 0.0;
        if (jaw) {
          // close where the approach stopped, until the jaw stops on the parcel
          const VectorXd q_here = start.q;
          // a jaw springs back off the parcel when it first meets it: the grip counts once it
          // has held for jaw_grip_confirm without a break
          double held_since = -1.0;
          hold_at(q_here, on, config.seal_timeout + config.jaw_grip_confirm,
                  [&](const control::JointState& js, const control::ToolState& s) {
                    if (!s.holding()) {
                      held_since = -1.0;
                      return false;
                    }
                    if (held_since < 0) held_since = js.t;
                    return js.t - held_since >= config.jaw_grip_confirm - 1e-9;
                  });
          if (faulted) return;
          hold_at(q_here, on, config.settle_time);
          return;
        }
        // guarded: tool on, slowly onto the face until the tool reports a hold or the servos
        // feel the push (their effort, mapped to a force at the tool point)
        play(plan.touch, on, config.seal_timeout, [&](const control::JointState& js, const control::ToolState& s) {
          if (s.holding()) return true;
          touch_force = push_since(start, js);
          return std::abs(touch_force) > config.touch_force;
        });
        if (faulted) return;
        // stop pushing: hold where the arm is, not where it was told to be (and, if the cup
        // has not sealed yet, give the vacuum the time to pull the face onto the pad)
        const VectorXd q_here = arm.read().q;
        if (!arm.tool_state().holding()) {
          hold_at(q_here, on, config.seal_timeout,
                  [](const control::JointState&, const control::ToolState& s) { return s.holding(); });
          if (faulted) return;
        }
        hold_at(q_here, on, config.settle_time);
      }, [&] {
        std::ostringstream d;
        d.precision(1);
        if (hidden)
          d << "not taken: its label is not read";
        else if (jaw)
          d << "jaw closed" << (arm.tool_state().holding() ? " on the parcel" : " on nothing");
        else
          d << std::fixed << "tool on, guarded touch ended at " << touch_force << " N of push";
        return d.str();
      });
      if (faulted) {
        settle_label();
        break;
      }
      if (hidden) {
        timed("approach", [&] { play(control::plan_joint_move(arm.read().q, plan.q_pre, limits), open, 0.0); },
              "back to the pre-grasp");
        if (faulted) break;
        defer_pick();
        continue;
      }
      const bool held = arm.tool_state().holding();
      if (held) {
        rec.t_grasped = now();
        if (observer) observer->on_grasped(rec);
      }
      {
        std::string why;
        // from where the arm stopped (the guarded move ends anywhere along its line); should no
        // straight line exist from there, a joint move back to the pre-grasp does
        const VectorXd q_stop = arm.read().q;
        const control::CartesianResult up = lift_from(q_stop, why, plan.z_transfer);
        timed("lift", [&] {
          play(up.ok() ? up.trajectory : control::plan_joint_move(q_stop, plan.q_pre, limits), held ? on : off, 0.0);
        }, held ? "holding" : "nothing held");
      }
      settle_label();
      if (faulted) break;
      if (!held || !arm.tool_state().holding()) {
        Place& failed = fail_at(target.grasp.p_WO, "grasp failed");
        // a parcel lost while lifting may have fallen anywhere: its label stays with it only
        // if it never left
        if (!held && rec.label) failed.label = rec.label;
        if (held) failed.label.reset();
        rec.outcome = "grasp_failed";
        rec.reason = held ? "lost the parcel while lifting" : "the tool reported no hold";
        play(control::plan_joint_move(arm.read().q, plan.q_pre, limits), off, 0.0);
        rec.motion_s = t_motion;
        rec.t_end = now();
        result.picks.push_back(rec);
        event("retry", now(), pick, rec.reason + (failed.skip ? "; skipping this place" : "; will perceive again"));
        ++pick;
        continue;
      }
      // transfer: to the bin's place for it
      const VectorXd q_lift = arm.read().q;
      const Isometry3d X_WE_lift = config.X_WB * control::tip_pose(chain, arm.read().q, kin) * config.X_TE;
      const double half_diag = 0.5 * std::hypot(target.size.x(), target.size.y());
      Drop drop;
      std::string why;
      if (!plan_drop(*bin, plan, target, q_lift, drop, why)) {
        rec.outcome = "unreachable";
        rec.reason = "bin " + std::to_string(bin->id) + " unreachable: " + why;
        // released where it is, it falls back onto the table: a failure at its place, as a
        // failed grasp's is (held-out seed 55 picked one up and released it over the table 174
        // times, to the time budget); where it lands elsewhere (off a pile), it may then be
        // reachable as it lies there
        fail_at(target.grasp.p_WO, "bin " + std::to_string(bin->id) + " out of reach").label.reset();
      }
      const VectorXd& q_drop = drop.q;
      const VectorXd& seed = drop.seed;
      bool lost = false;
      if (rec.outcome.empty()) {
        // through the lift posture turned toward the bin (only the base moves there, so the
        // tool keeps its height), without stopping: one spline through the postures
        VectorXd q_turn = q_lift;
        q_turn[0] = seed[0];
        std::vector<VectorXd> via{q_lift, q_turn, q_drop};
        // inside a ring of bins: in to transfer_radius, round, and out to the bin, so that the
        // parcel does not pass over the bins (and what is sorted in them) on the way
        const Vector3d b = config.X_WB.translation();
        const Eigen::Vector2d lift_xy = X_WE_lift.translation().head<2>() - b.head<2>();
        if (config.transfer_radius > 0 && lift_xy.norm() > config.transfer_radius) {
          Isometry3d X_in = X_WE_lift, X_round = X_WE_lift;
          X_in.translation().head<2>() = b.head<2>() + lift_xy * (config.transfer_radius / lift_xy.norm());
          const Eigen::AngleAxisd turn_z(seed[0] - q_lift[0], Vector3d::UnitZ());
          X_round.linear() = turn_z.toRotationMatrix() * X_WE_lift.linear();
          X_round.translation() = b + turn_z * (X_in.translation() - b);
          VectorXd q_in, q_round;
          std::string ignored;
          if (solve(X_in, q_lift, q_in, ignored) && solve(X_round, q_turn, q_round, ignored))
            via = {q_lift, q_in, q_round, q_drop};
        }
        // (with knots that keep it level if the spline through the postures sags so low that
        // the hanging parcel would clip a bin's rim)
        control::JointPath path = spline_through(via);
        if (clips_a_rim(path, hang_of(target, config.table_z), half_diag)) path = spline_through(level_knots(via));
        control::JointTrajectory transfer;
        transfer.append(path, control::fastest_scaling(path, limits));
        timed("transfer", [&] {
          play(transfer, on, 0.0, {}, [&](const control::ToolState& s) { lost = lost || !s.holding(); });
        }, "to bin " + std::to_string(bin->id) + full_note(*bin, drop, target));
        if (faulted) break;
      }
      timed("release", [&] {
        // valve off; while the parcel drops, the cameras (the arm is out of their way over a
        // bin) already look at the table for the next pick
        const double t_release = now();
        const VectorXd q = arm.read().q;
        hold_at(q, off, config.control_period);
        if (faulted) return;
        if (rec.outcome.empty() && scan_q.empty() && !arm_in_view(q)) {
          ahead.emplace();
          ahead->second = perceive(pick + 1, ahead->first);
        }
        hold_at(q, off, std::max(config.control_period, config.release_time - (now() - t_release)));
      },
            rec.outcome.empty() ? "over bin " + std::to_string(bin->id) : "where it is");
      if (faulted) break;
      rec.t_released = now();
      if (rec.outcome.empty()) {
        rec.outcome = lost ? "dropped" : "sorted";
        if (lost) rec.reason = "the tool lost its hold during the transfer";
        if (!lost) {
          add_to_pile(*bin, target);
          fill_of(*bin).add(drop.place, target.size.x(), target.size.y(), height_of(target, config.table_z));
        }
      }
      // a label gone to a bin is no longer on the table for another parcel to inherit
      if (rec.label)
        for (Place& pl : places)
          if (pl.label == rec.label) pl.label.reset();
      rec.motion_s = t_motion;
      rec.t_end = now();
      result.picks.push_back(rec);
      if (observer) observer->on_released(result.picks.back());
      // the table changed: a parcel that would not come free may now
      if (rec.outcome == "sorted") another_round(true);
      ++pick;
    }
    return finish();
  }

  CellResult finish() {
    if (!faulted && arm.status().state == control::DriverState::kEnabled) {
      const double t_start = now();
      const VectorXd q = arm.read().q;
      if ((q - config.q_home).cwiseAbs().maxCoeff() > 1e-3) {
        play(control::plan_joint_move(q, config.q_home, limits), control::ToolCommand::hold(false), 0.05);
        event("home", t_start, -1, "back to the home pose");
      }
    }
    result.duration = now();
    return result;
  }

  CellConfig config;
  const control::RobotDescription& robot;
  control::Chain chain;
  control::ChainData kin;
  const perception::Pipeline& pipeline;
  const perception::Pipeline* fallback = nullptr;
  const perception::QrPipeline& qr;
  const perception::RigCalibration& calibration;
  control::ArmDriver& arm;
  control::Clock& clock;
  CameraRig& rig;
  std::unique_ptr<control::UrIk> ur;
  std::unique_ptr<control::CartesianPlanner> planner;
  std::unique_ptr<control::CollisionChecker> self_check;  // the arm against itself
  // the arm against the parcels seen (set for each pick: set_scene)
  std::unique_ptr<control::CollisionChecker> scene_check;
  control::CollisionOptions scene_options;
  // the scene check is off for the next pick: every pick left would sweep the arm through a
  // parcel seen
  bool scene_waived = false;
  control::CollisionOptions self_options;
  std::map<std::string, std::unique_ptr<control::Chain>> camera_chains;
  std::vector<VectorXd> scan_q;  // the scan's stops (empty: no scan)
  std::string scan_camera;
  // what the arm was last told: the end of the last trajectory played, and its tool command
  // (hold_still holds them)
  VectorXd goal_q;
  control::ToolCommand goal_tool = control::ToolCommand::hold(false);
  control::MotionLimits limits;
  control::MotionLimits smooth_limits;  // limits, always cycloidal: the approach and the touch
  control::CartesianOptions cart;
  Isometry3d X_BW = Isometry3d::Identity();
  bool jaw = false;
  CellObserver* observer = nullptr;
  double t0 = 0.0;
  bool faulted = false;
  double touch_force = 0.0;  // N, the last guarded move's push when it ended
  int topples = 0;           // pushes over made in the episode
  std::deque<Place> places;  // references stay valid as places are added
  CellResult result;
};

Cell::Cell(CellConfig config, const control::RobotDescription& robot, const std::string& tip_link,
           const perception::Pipeline& pipeline, const perception::QrPipeline& labels,
           const perception::RigCalibration& calibration, control::ArmDriver& arm,
           control::Clock& clock, CameraRig& cameras)
    : impl_(std::make_unique<Impl>(std::move(config), robot, tip_link, pipeline, labels, calibration,
                                   arm, clock, cameras)) {}

Cell::~Cell() = default;

void Cell::set_observer(CellObserver* observer) { impl_->observer = observer; }

void Cell::set_fallback(const perception::Pipeline* fallback) {
  if (fallback) {
    for (const std::string& cam : fallback->cameras()) {
      if (!impl_->calibration.camera(cam)) {
        throw std::invalid_argument("cell: the fallback pipeline " + fallback->name() + " reads camera '" +
                                    cam + "', which is not in the calibration");
      }
    }
  }
  impl_->fallback = fallback;
}

CellResult Cell::run() {
  return impl_->run();
}

}  // namespace twinpick::cell
