#include "sim/ground_truth.h"

#include <cmath>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "perception/grasp.h"

namespace twinpick::sim {

namespace {

constexpr double kRestNormalZ = 0.3;  // sin(17.5 deg): steeper contacts count as "resting on"

void top_face(ParcelTruth* t) {
  const Eigen::Matrix3d R = t->X_WP.linear();
  const Eigen::Vector3d c = t->X_WP.translation();
  const Eigen::Vector3d h = t->size / 2;
  const char* names[3] = {"x", "y", "z"};
  if (t->shape == ParcelShape::kBox) {
    int best = 2;
    double best_dot = -2, sign = 1;
    for (int a = 0; a < 3; ++a) {
      const double dz = R(2, a);
      if (std::abs(dz) > best_dot) {
        best_dot = std::abs(dz);
        best = a;
        sign = dz >= 0 ? 1.0 : -1.0;
      }
    }
    const Eigen::Vector3d n = sign * R.col(best);
    // in-face axes u, v with u x v = n
    const int ia = (best + 1) % 3, ib = (best + 2) % 3;
    Eigen::Vector3d u = R.col(ia) * h[ia], v = R.col(ib) * h[ib];
    if (u.cross(v).dot(n) < 0) std::swap(u, v);
    const Eigen::Vector3d center = c + n * h[best];
    t->top_axis = std::string(sign > 0 ? "+" : "-") + names[best];
    t->top_center_W = center;
    t->top_normal_W = n;
    t->top_corners_W = {center + u + v, center - u + v, center - u - v, center + u - v};
    return;
  }
  // cylinder: a cap faces up, or it lies on its side
  const double dz = R(2, 2);
  const double r = h.x();
  if (std::abs(dz) >= std::sqrt(0.5)) {
    const double sign = dz >= 0 ? 1.0 : -1.0;
    const Eigen::Vector3d n = sign * R.col(2);
    Eigen::Vector3d u = R.col(0) * r, v = R.col(1) * r;
    if (u.cross(v).dot(n) < 0) std::swap(u, v);
    const Eigen::Vector3d center = c + n * h.z();
    t->top_axis = sign > 0 ? "+z" : "-z";
    t->top_center_W = center;
    t->top_normal_W = n;
    t->top_corners_W = {center + u + v, center - u + v, center - u - v, center + u - v};
  } else {
    const Eigen::Vector3d axis = R.col(2);
    Eigen::Vector3d side = Eigen::Vector3d::UnitZ().cross(axis);
    side = side.norm() > 1e-9 ? side.normalized() : R.col(0);
    const Eigen::Vector3d n = axis.cross(side).normalized();
    const Eigen::Vector3d up = n.z() >= 0 ? n : -n;
    const Eigen::Vector3d center = c + up * r;
    Eigen::Vector3d u = axis * h.z(), v = side * r;
    if (u.cross(v).dot(up) < 0) std::swap(u, v);
    t->top_axis = "side";
    t->top_center_W = center;
    t->top_normal_W = up;
    t->top_corners_W = {center + u + v, center - u + v, center - u - v, center + u - v};
  }
}

// sampled outline points of a parcel in W (box: its 12 edges; cylinder: both rims)
std::vector<Eigen::Vector3d> outline_points(const ParcelTruth& t) {
  std::vector<Eigen::Vector3d> pts;
  const Eigen::Vector3d h = t.size / 2;
  const int n = 8;
  if (t.shape == ParcelShape::kBox) {
    for (int axis = 0; axis < 3; ++axis) {
      const int a = (axis + 1) % 3, b = (axis + 2) % 3;
      for (int sa = -1; sa <= 1; sa += 2)
        for (int sb = -1; sb <= 1; sb += 2)
          for (int i = 0; i <= n; ++i) {
            Eigen::Vector3d p;
            p[axis] = -h[axis] + 2 * h[axis] * i / n;
            p[a] = sa * h[a];
            p[b] = sb * h[b];
            pts.push_back(t.X_WP * p);
          }
    }
  } else {
    for (int s = -1; s <= 1; s += 2)
      for (int i = 0; i < 48; ++i) {
        const double phi = 2 * M_PI * i / 48;
        pts.push_back(t.X_WP *
                      Eigen::Vector3d(h.x() * std::cos(phi), h.x() * std::sin(phi), s * h.z()));
      }
  }
  return pts;
}

nlohmann::json vec_json(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace

std::vector<Eigen::Vector3d> top_outline_W(const ParcelTruth& t) {
  if (t.round_top()) return perception::inscribed_circle(t.top_corners_W, 32);
  return {t.top_corners_W.begin(), t.top_corners_W.end()};
}

GroundTruth compute_ground_truth(const World& world, const Scenario& scenario) {
  GroundTruth truth;
  truth.scenario = scenario.name;
  truth.seed = scenario.seed;
  const mjModel* m = world.model();
  const mjData* d = world.data();
  const Table& table = scenario.cell.table;
  for (const ParcelSpec& spec : world.spec().parcels) {
    ParcelTruth t;
    t.index = spec.index;
    t.id = spec.id;
    t.shape = spec.shape;
    t.size = spec.size;
    t.mass = spec.mass;
    t.has_label = spec.has_label;
    t.payload = spec.payload;
    t.bin_id = spec.bin_id;
    t.label_readable = spec.has_label && !spec.label_damaged;
    t.X_WP = world.X_WP(spec.index);
    top_face(&t);
    t.label_up = spec.has_label && t.top_axis == "+z";
    t.label_center_W =
        t.X_WP * Eigen::Vector3d(spec.label_offset.x(), spec.label_offset.y(), spec.size.z() / 2);
    const Eigen::Vector3d c = t.X_WP.translation();
    t.on_table = c.z() > table.top_z && std::abs(c.x() - table.center[0]) <= table.size[0] / 2 &&
                 std::abs(c.y() - table.center[1]) <= table.size[1] / 2;
    truth.parcels.push_back(t);
  }
  // contacts: stacking and penetration
  for (int i = 0; i < d->ncon; ++i) {
    const mjContact& con = d->contact[i];
    const int p1 = world.parcel_of_body(m->geom_bodyid[con.geom1]);
    const int p2 = world.parcel_of_body(m->geom_bodyid[con.geom2]);
    if (p1 < 0 && p2 < 0) continue;
    truth.max_penetration = std::max(truth.max_penetration, -con.dist);
    if (p1 < 0 || p2 < 0 || p1 == p2) continue;
    const double nz = con.frame[2];  // normal from geom1 to geom2
    int upper = -1, lower = -1;
    if (nz > kRestNormalZ) {
      upper = p2;
      lower = p1;
    } else if (nz < -kRestNormalZ) {
      upper = p1;
      lower = p2;
    }
    if (upper < 0) continue;
    auto& list = truth.parcels[upper].resting_on;
    const std::string& below = truth.parcels[lower].id;
    if (std::find(list.begin(), list.end(), below) == list.end()) list.push_back(below);
    truth.parcels[lower].fully_exposed = false;
  }
  for (auto& t : truth.parcels) std::sort(t.resting_on.begin(), t.resting_on.end());
  return truth;
}

void add_visibility(GroundTruth* truth, const RenderedView& view) {
  if (view.seg.empty()) return;
  std::vector<int> counts(truth->parcels.size() + 1, 0);
  for (int y = 0; y < view.seg.rows; ++y) {
    const int* row = view.seg.ptr<int>(y);
    for (int x = 0; x < view.seg.cols; ++x) {
      const int v = row[x];
      if (v > 0 && v <= static_cast<int>(truth->parcels.size())) ++counts[v];
    }
  }
  const Eigen::Isometry3d X_CW = view.X_WC.inverse();
  for (auto& t : truth->parcels) {
    const std::vector<Eigen::Vector3d> pts_W = outline_points(t);
    std::vector<cv::Point3d> pts_C;
    bool behind = false;
    for (const auto& p : pts_W) {
      const Eigen::Vector3d q = X_CW * p;
      if (q.z() <= 1e-3) behind = true;
      pts_C.emplace_back(q.x(), q.y(), q.z());
    }
    double area = 0.0;
    if (!behind) {
      std::vector<cv::Point2d> uv;
      cv::projectPoints(pts_C, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(view.model.K),
                        view.model.dist, uv);
      std::vector<cv::Point2f> uvf(uv.begin(), uv.end());
      std::vector<cv::Point2f> hull;
      cv::convexHull(uvf, hull);
      area = cv::contourArea(hull);
    }
    const int pixels = counts[t.index + 1];
    t.visible_pixels[view.camera] = pixels;
    t.visible_fraction[view.camera] = area > 0 ? std::min(1.0, pixels / area) : 0.0;
  }
}

std::string to_json(const GroundTruth& truth) {
  using nlohmann::json;
  json parcels = json::array();
  int on_table = 0, exposed = 0, stacked = 0;
  for (const auto& t : truth.parcels) {
    json corners = json::array();
    for (const auto& c : t.top_corners_W) corners.push_back(vec_json(c));
    const Eigen::Quaterniond q(t.X_WP.linear());
    json p = {
        {"id", t.id},
        {"index", t.index},
        {"shape", t.shape == ParcelShape::kBox ? "box" : "cylinder"},
        {"size", vec_json(t.size)},
        {"mass", t.mass},
        {"X_WP",
         {{"position", vec_json(t.X_WP.translation())},
          {"quat_wxyz", {q.w(), q.x(), q.y(), q.z()}}}},
        {"top_face",
         {{"axis", t.top_axis},
          {"center_W", vec_json(t.top_center_W)},
          {"normal_W", vec_json(t.top_normal_W)},
          {"corners_W", corners}}},
        {"on_table", t.on_table},
        {"fully_exposed", t.fully_exposed},
        {"resting_on", t.resting_on},
        {"visible_fraction", t.visible_fraction},
        {"visible_pixels", t.visible_pixels},
    };
    if (t.has_label) {
      p["label"] = {{"payload", t.payload},
                    {"bin", t.bin_id},
                    {"readable", t.label_readable},
                    {"up", t.label_up},
                    {"center_W", vec_json(t.label_center_W)}};
    } else {
      p["label"] = nullptr;
    }
    parcels.push_back(p);
    on_table += t.on_table;
    exposed += t.fully_exposed;
    stacked += !t.resting_on.empty();
  }
  json out = {
      {"scenario", truth.scenario},
      {"seed", truth.seed},
      {"frames", "W: robot base, z up; P: parcel centre, axes along its edges; units m, kg"},
      {"settle", {{"converged", truth.settled}, {"sim_time", truth.settle_time}}},
      {"summary",
       {{"parcels", truth.parcels.size()},
        {"on_table", on_table},
        {"fully_exposed", exposed},
        {"resting_on_another", stacked},
        {"max_penetration_m", truth.max_penetration}}},
      {"parcels", parcels},
  };
  return out.dump(2) + "\n";
}

}  // namespace twinpick::sim
