#include "sim/scene.h"

#include <tinyxml2.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "control/robot_description.h"
#include "sim/labels.h"
#include "sim/rng.h"
#include "sim/suction.h"
#include "sim/urdf_import.h"

namespace twinpick::sim {

namespace {

// random draws of a release point before a parcel that cannot keep parcels.drop.min_gap fails
constexpr int kDrawsForGap = 2000;

constexpr double kPi = 3.14159265358979323846;

// collision bits (MuJoCo: two geoms collide if contype & conaffinity match either way). Every
// geom has contype = conaffinity = 1 unless listed: the table top box (boxes only), the table
// plane (cylinders only) and cylinders (everything but the table top box).
constexpr int kTableBits = 4;       // with conaffinity 1: meets contype-1 geoms
constexpr int kCylinderBits = 2;    // cylinders: contype 2, conaffinity 3
constexpr int kTablePlaneBits = 8;  // with conaffinity 2: meets cylinders only
// the suction pad (contype 16, conaffinity 1 | 4) meets boxes, the table top and the cores of
// cylinders (contype 0, conaffinity 16) but not cylinders themselves: MuJoCo 2.2.2 gives a
// box-cylinder pair one general-convex contact, which pushed a light disc away sideways as the
// pad came down on it, and never sealed. A core is a box inside the cylinder (its half side 0.7
// of the radius at most, its ends just under the caps), invisible, that meets nothing else; it is
// as tall as the disc, so a pad pressed into it cannot pass through it (a thin box under the
// cap held a released disc up against the pad).
constexpr int kPadBits = 16;
constexpr int kPadAffinity = 1 | kTableBits;
constexpr double kCapDepth = 0.0005;  // m, a core's ends under the cylinder's caps

// half the side of the suction pad, a square of the round cup's area
double pad_half_side(double cup_diameter) { return cup_diameter / 2 * 0.886; }

// ---- number formatting (shortest round trip: deterministic and exact) -----------------------

std::string num(double v) {
  if (v == 0.0) return "0";
  char buf[32];
  auto res = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, res.ptr);
}

std::string vec(const Eigen::Vector3d& v) {
  return num(v.x()) + " " + num(v.y()) + " " + num(v.z());
}
std::string vec(const Vec3& v) { return num(v[0]) + " " + num(v[1]) + " " + num(v[2]); }

std::string quat(const Eigen::Matrix3d& R) {
  Eigen::Quaterniond q(R);
  q.normalize();
  if (q.w() < 0) q.coeffs() *= -1.0;
  return num(q.w()) + " " + num(q.x()) + " " + num(q.y()) + " " + num(q.z());
}

std::string rgba(const Eigen::Vector3d& c, double a = 1.0) {
  return num(c.x()) + " " + num(c.y()) + " " + num(c.z()) + " " + num(a);
}

std::string png_bytes(const cv::Mat& image) {
  std::vector<unsigned char> buf;
  cv::imencode(".png", image, buf);
  return std::string(buf.begin(), buf.end());
}

// ---- per-arm facts that a URDF does not carry -----------------------------------------------

struct ArmInfo {
  std::string flange_link;    // where a suction tool mounts and the default wrist camera rides
  std::vector<double> home;   // rad, arm joints in URDF order
  std::string gripper_joint;  // "" if the arm has no jaw
  double gripper_open = 0.0;
  double gripper_closed = 0.0;
  double stiffness_error = 0.02;  // rad at which a joint's servo reaches its effort limit
  double damping_ratio = 1.0;
  std::vector<double> armature;         // kg m^2, reflected rotor inertia per arm joint
  std::vector<std::string> grip_links;  // links whose collision geoms are jaw pads
  // the jaw seen from its tool point E (RobotSpec says how), E itself in the flange link
  double jaw_fixed_pad = 0.0, jaw_reach = 0.0, jaw_max_width = 0.0;  // m
  Eigen::Isometry3d X_FE_jaw = Eigen::Isometry3d::Identity();
  std::vector<std::pair<double, double>> jaw_gap_table;  // (q rad, pad gap m)
};

// the SO-101 jaw's pad gap over its opening, from the URDF's geometry (the moving pad on a
// 68.6 mm arm about the servo horn): gap(q) = 0.001 + 0.055 sin q + 0.041 (1 - cos q) m
std::vector<std::pair<double, double>> so101_jaw_gaps() {
  std::vector<std::pair<double, double>> t;
  for (int i = 0; i <= 12; ++i) {
    const double q = 0.1 * i;
    t.emplace_back(q, 0.001 + 0.055 * std::sin(q) + 0.041 * (1.0 - std::cos(q)));
  }
  return t;
}

// one place, by name (models/<name>/<name>.urdf holds the kinematics)
const std::map<std::string, ArmInfo>& arm_registry() {
  static const std::map<std::string, ArmInfo> registry = {
      {"ur5e",
       {"tool0",
        // ready pose: behind the drop region, the wrist camera looking at the table centre
        {kPi, -2.2, 1.6, -1.44, -kPi / 2, 0.0},
        "",
        0.0,
        0.0,
        0.01,
        1.0,
        {0.8, 0.8, 0.5, 0.1, 0.1, 0.1},
        {},
        0.0,
        0.0,
        0.0,
        Eigen::Isometry3d::Identity(),
        {}}},
      // servo armature 0.028 kg m^2 (STS3215, 1/345 gearing; models/README.md)
      {"so101",
       {"tool0",
        {0.0, -1.2, 1.0, 1.2, 0.0},
        "gripper",
        1.2,
        0.0,
        0.08,
        1.0,
        {0.028, 0.028, 0.028, 0.028, 0.028},
        {"gripper", "jaw"},
        // tool0 (the URDF's grasp centre, x closing toward the fixed pad) turned so that y
        // closes toward the moving jaw: the fixed pad face 20 mm from it, the fingertips 23 mm
        // past it; the jaw opens to 78 mm at 1.2 rad, 55 mm is left for a parcel
        0.020,
        0.023,
        0.055,
        Eigen::Isometry3d(Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ())),
        so101_jaw_gaps()}},
  };
  return registry;
}

// ---- colours --------------------------------------------------------------------------------

Eigen::Vector3d parcel_color(Palette palette, Rng& rng) {
  // cardboard: kraft browns from light to dark; mixed adds white/grey mailers and coloured boxes
  const double t = rng.uniform();
  Eigen::Vector3d kraft(0.60 + 0.20 * t, 0.43 + 0.17 * t, 0.25 + 0.13 * t);
  kraft *= rng.uniform(0.85, 1.08);
  if (palette == Palette::kCardboard) return kraft.cwiseMin(1.0);
  const double pick = rng.uniform();
  if (pick < 0.55) return kraft.cwiseMin(1.0);
  if (pick < 0.80) {
    const double g = rng.uniform(0.78, 0.95);
    return Eigen::Vector3d(g, g, g * 0.98);
  }
  static const Eigen::Vector3d kColoured[] = {
      {0.75, 0.20, 0.18}, {0.20, 0.40, 0.70}, {0.85, 0.70, 0.20}, {0.25, 0.55, 0.30}};
  return kColoured[rng.index(4)] * rng.uniform(0.85, 1.05);
}

// a grey speckle texture around 1.0; the material colour tints it
cv::Mat speckle_texture(Rng& rng) {
  cv::Mat img(64, 64, CV_8UC3);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const double v = 232.0 + 18.0 * rng.normal() * 0.5 + (rng.uniform() < 0.03 ? -40.0 : 0.0);
      const auto g = static_cast<unsigned char>(std::clamp(v, 0.0, 255.0));
      img.at<cv::Vec3b>(y, x) = cv::Vec3b(g, g, g);
    }
  return img;
}

// ---- XML helpers ----------------------------------------------------------------------------

tinyxml2::XMLElement* find_body(tinyxml2::XMLElement* root, const std::string& name) {
  for (auto* e = root->FirstChildElement(); e; e = e->NextSiblingElement()) {
    if (std::string(e->Name()) == "body") {
      const char* n = e->Attribute("name");
      if (n && name == n) return e;
      if (auto* found = find_body(e, name)) return found;
    }
  }
  return nullptr;
}

void for_each_element(tinyxml2::XMLElement* root, const char* tag,
                      const std::function<void(tinyxml2::XMLElement*)>& f) {
  for (auto* e = root->FirstChildElement(); e; e = e->NextSiblingElement()) {
    if (std::string(e->Name()) == tag) f(e);
    for_each_element(e, tag, f);
  }
}

std::string print(const tinyxml2::XMLElement* e) {
  tinyxml2::XMLPrinter printer;
  e->Accept(&printer);
  return printer.CStr();
}

}  // namespace

// ---- rotations ------------------------------------------------------------------------------

Eigen::Matrix3d rpy_rotation(const Vec3& rpy) {
  return (Eigen::AngleAxisd(rpy[2], Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(rpy[1], Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy[0], Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Matrix3d camera_rotation(const Pose& pose) {
  if (!pose.look_at) return rpy_rotation(pose.rpy);
  const Eigen::Vector3d p(pose.position[0], pose.position[1], pose.position[2]);
  const Eigen::Vector3d t((*pose.look_at)[0], (*pose.look_at)[1], (*pose.look_at)[2]);
  const Eigen::Vector3d up(pose.up[0], pose.up[1], pose.up[2]);
  const Eigen::Vector3d z = (t - p).normalized();
  // image up is -y: y = -(up projected orthogonal to z)
  const Eigen::Vector3d y = -(up - up.dot(z) * z).normalized();
  const Eigen::Vector3d x = y.cross(z);
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = y;
  R.col(2) = z;
  return R;
}

// ---- the builder ----------------------------------------------------------------------------

namespace {

class Builder {
 public:
  explicit Builder(const Scenario& s) : s_(s), rng_(s.seed) {}

  SceneSpec build() {
    resolve_robot();
    make_parcels();
    make_cameras();
    std::ostringstream x;
    x << "<mujoco model=\"twinpick_" << s_.name << "\">\n";
    x << "  <compiler angle=\"radian\" autolimits=\"true\" fusestatic=\"false\" "
         "inertiafromgeom=\"auto\"/>\n";
    // elliptic cones with a high impratio keep held parcels from creeping in the grip
    x << "  <option timestep=\"0.002\" integrator=\"implicit\" cone=\"elliptic\" "
         "impratio=\"10\" noslip_iterations=\"5\" jacobian=\"sparse\"/>\n";
    const int n = static_cast<int>(spec_.parcels.size());
    x << "  <size nconmax=\"" << 100 + 12 * n << "\" njmax=\"" << 300 + 30 * n << "\"/>\n";
    x << "  <visual>\n";
    x << "    <global offwidth=\"" << spec_.offscreen_width << "\" offheight=\""
      << spec_.offscreen_height << "\"/>\n";
    x << "    <quality shadowsize=\"" << s_.render.shadow_size << "\" offsamples=\""
      << s_.render.antialias << "\"/>\n";
    // depth range pinned (znear/zfar are relative to statistic.extent = 1): 1 cm .. 10 m
    x << "    <map znear=\"0.01\" zfar=\"10\"/>\n";
    x << "    <headlight ambient=\"" << num(s_.lighting.ambient) << " " << num(s_.lighting.ambient)
      << " " << num(s_.lighting.ambient) << "\" diffuse=\"0 0 0\" specular=\"0 0 0\"/>\n";
    x << "  </visual>\n";
    x << "  <statistic extent=\"1\" center=\"" << num(s_.cell.table.center[0]) << " "
      << num(s_.cell.table.center[1]) << " " << num(s_.cell.table.top_z) << "\"/>\n";
    // the world first: it adds the assets (textures, materials) it uses
    std::ostringstream wb;
    plan_atlas();
    skin_pool();
    world_static(wb);
    robot_body(wb);
    parcel_bodies(wb);
    finish_atlas();
    x << "  <asset>\n" << asset_xml_.str() << "  </asset>\n";
    x << "  <worldbody>\n" << wb.str() << "  </worldbody>\n";
    x << "  <actuator>\n" << actuators_.str() << "  </actuator>\n";
    if (spec_.robot.tool == ToolKind::kSuction && n > 0) {
      // one weld per parcel, off; sim::SuctionTool turns it on when the cup seals on that parcel
      x << "  <equality>\n";
      for (int i = 0; i < n; ++i) {
        x << "    <weld name=\"" << suction_weld_name(i) << "\" body1=\"suction_cup\" body2=\"parcel_" << i
          << "\" active=\"false\" solref=\"0.004 1\" solimp=\"0.95 0.99 0.001\"/>\n";
      }
      x << "  </equality>\n";
    }
    x << "</mujoco>\n";
    spec_.mjcf = x.str();
    return std::move(spec_);
  }

 private:
  [[noreturn]] void fail(const std::string& path, const std::string& what) const {
    throw ScenarioError({s_.source.where(path) + what});
  }

  // ---- robot ----
  void resolve_robot() {
    const auto& registry = arm_registry();
    const auto it = registry.find(s_.robot.model);
    if (it == registry.end()) {
      std::string known;
      for (const auto& [name, info] : registry) known += (known.empty() ? "" : ", ") + name;
      fail("robot.model", "unknown robot model '" + s_.robot.model + "' (known: " + known + ")");
    }
    arm_ = it->second;
    RobotSpec& r = spec_.robot;
    r.model = s_.robot.model;
    r.urdf_path = std::string(TWINPICK_MODELS_DIR) + "/" + r.model + "/" + r.model + ".urdf";
    try {
      description_ = control::load_robot_description(r.urdf_path);
    } catch (const control::UrdfError& e) {
      fail("robot.model", e.what());
    }
    for (const auto& j : description_.joints) {
      if (!j.movable() || j.name == arm_.gripper_joint) continue;
      r.joints.push_back(j.name);
    }
    r.home = s_.robot.home.empty() ? arm_.home : s_.robot.home;
    if (r.home.size() != r.joints.size()) {
      fail("robot.home", "needs " + std::to_string(r.joints.size()) + " joint positions for " +
                             r.model + ", got " + std::to_string(r.home.size()));
    }
    for (std::size_t i = 0; i < r.joints.size(); ++i) {
      const auto* j = description_.joint(r.joints[i]);
      if (r.home[i] < j->limits.lower || r.home[i] > j->limits.upper) {
        fail("robot.home", "joint " + j->name + " = " + num(r.home[i]) +
                               " is outside its limits [" + num(j->limits.lower) + ", " +
                               num(j->limits.upper) + "]");
      }
    }
    r.flange_link = arm_.flange_link;
    r.tool = s_.robot.tool;
    if (r.tool == ToolKind::kJaw) {
      if (arm_.gripper_joint.empty()) {
        fail("robot.tool", "jaw needs an arm with a gripper joint (so101); " + r.model +
                               " carries a suction tool");
      }
      r.gripper_joint = arm_.gripper_joint;
      r.gripper_open = arm_.gripper_open;
      r.gripper_closed = arm_.gripper_closed;
      r.jaw_fixed_pad = arm_.jaw_fixed_pad;
      r.jaw_reach = arm_.jaw_reach;
      r.jaw_max_width = arm_.jaw_max_width;
      r.jaw_gap_table = arm_.jaw_gap_table;
    }
    const double radius = s_.robot.suction.cup_diameter / 2;
    r.suction_vacuum_pa = s_.robot.suction.vacuum_kpa * 1000.0;
    r.suction_force = r.suction_vacuum_pa * kPi * radius * radius;
  }

  // ---- parcels ----
  void make_parcels() {
    const Parcels& p = s_.parcels;
    Rng rng = rng_.fork(1);
    std::vector<int> bins;
    for (const auto& b : s_.cell.bins)
      if (!b.reject) bins.push_back(b.id);
    const double shape_sum = p.shapes.box + p.shapes.cylinder;
    struct Placed {
      Eigen::Vector3d c;
      double r;     // bounding sphere
      double r_xy;  // outline's circle in the table plane
    };
    std::vector<Placed> placed;
    for (int i = 0; i < p.count; ++i) {
      ParcelSpec ps;
      ps.index = i;
      char id[16];
      std::snprintf(id, sizeof(id), "P%04d", i + 1);
      ps.id = id;
      ps.shape =
          rng.uniform() * shape_sum < p.shapes.box ? ParcelShape::kBox : ParcelShape::kCylinder;
      ps.size = Eigen::Vector3d(rng.uniform(p.size.x.min, p.size.x.max),
                                rng.uniform(p.size.y.min, p.size.y.max),
                                rng.uniform(p.size.z.min, p.size.z.max));
      if (ps.shape == ParcelShape::kCylinder) ps.size.y() = ps.size.x();
      const double volume = ps.shape == ParcelShape::kBox
                                ? ps.size.prod()
                                : kPi * ps.size.x() * ps.size.x() / 4 * ps.size.z();
      const double u_mass = rng.uniform();
      ps.mass = p.mass ? p.mass->min + u_mass * (p.mass->max - p.mass->min)
                       : volume * (p.density.min + u_mass * (p.density.max - p.density.min));
      ps.bin_id = bins.empty() ? -1 : bins[rng.index(static_cast<int>(bins.size()))];
      const bool damaged = rng.uniform() < p.labels.unreadable_fraction;
      ps.has_label = p.labels.mode == LabelMode::kQr;
      if (ps.has_label) {
        ps.payload = expand_payload(p.labels.payload, ps.bin_id, ps.id);
        ps.label_damaged = damaged;
        const double fit = ps.shape == ParcelShape::kBox ? 0.9 * std::min(ps.size.x(), ps.size.y())
                                                         : 0.68 * ps.size.x();
        ps.label_size = std::min(p.labels.size, fit);
      }
      ps.color = parcel_color(p.appearance.palette, rng);
      // release pose: random yaw, tilt about a random horizontal axis, position in the region
      const double yaw = rng.uniform(-kPi, kPi);
      const double tilt = rng.uniform(0.0, p.drop.tilt_max_deg * kPi / 180.0);
      const double tilt_dir = rng.uniform(-kPi, kPi);
      const Eigen::Matrix3d R =
          (Eigen::AngleAxisd(tilt, Eigen::Vector3d(std::cos(tilt_dir), std::sin(tilt_dir), 0)) *
           Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()))
              .toRotationMatrix();
      const double radius = 0.5 * ps.size.norm();
      auto draw = [&] {
        return Eigen::Vector3d(rng.uniform(p.drop.region.x.min, p.drop.region.x.max),
                               rng.uniform(p.drop.region.y.min, p.drop.region.y.max), 0.0);
      };
      Eigen::Vector3d c = draw();
      // spread out: drawn again until the outlines (circles about the xy diagonal) keep min_gap
      const double r_xy = 0.5 * Eigen::Vector2d(ps.size.x(), ps.size.y()).norm();
      auto crowded = [&](const Eigen::Vector3d& at) {
        for (const auto& q : placed)
          if ((at - q.c).head<2>().norm() < r_xy + q.r_xy + p.drop.min_gap) return true;
        return false;
      };
      for (int tries = 0; p.drop.min_gap > 0 && tries < kDrawsForGap && crowded(c); ++tries) c = draw();
      // a gap asked for and not kept would release this parcel onto the others
      if (p.drop.min_gap > 0 && crowded(c)) {
        char what[200];
        std::snprintf(what, sizeof(what),
                      "parcel %d of %d finds no place %.0f mm from the others in the region in %d draws "
                      "(seed %llu): enlarge parcels.drop.region, or lower parcels.count or min_gap",
                      i + 1, p.count, 1000 * p.drop.min_gap, kDrawsForGap + 1,
                      static_cast<unsigned long long>(s_.seed));
        fail("parcels.drop.min_gap", what);
      }
      const double half_height = 0.5 * (R.cwiseAbs() * ps.size).z();
      c.z() = s_.cell.table.top_z + rng.uniform(p.drop.height.min, p.drop.height.max) + half_height;
      // lift until the bounding sphere clears every parcel released before (no initial overlap)
      for (bool moved = true; moved;) {
        moved = false;
        for (const auto& q : placed) {
          const double reach = radius + q.r + 1e-3;
          const double dxy = (c - q.c).head<2>().norm();
          if (dxy >= reach) continue;
          const double need = q.c.z() + std::sqrt(reach * reach - dxy * dxy);
          if (c.z() < need && std::abs(c.z() - q.c.z()) < reach) {
            c.z() = need;
            moved = true;
          }
        }
      }
      placed.push_back({c, radius, r_xy});
      ps.X_WP_drop = Eigen::Isometry3d::Identity();
      ps.X_WP_drop.linear() = R;
      ps.X_WP_drop.translation() = c;
      spec_.parcels.push_back(ps);
    }
  }

  static std::string expand_payload(const std::string& tmpl, int bin, const std::string& id) {
    std::string out;
    for (std::size_t i = 0; i < tmpl.size(); ++i) {
      if (tmpl.compare(i, 5, "{bin}") == 0) {
        out += std::to_string(bin);
        i += 4;
      } else if (tmpl.compare(i, 4, "{id}") == 0) {
        out += id;
        i += 3;
      } else {
        out += tmpl[i];
      }
    }
    return out;
  }

  // ---- cameras ----
  void make_cameras() {
    int max_w = 640, max_h = 480;
    for (std::size_t ci = 0; ci < s_.cameras.size(); ++ci) {
      const Camera& c = s_.cameras[ci];
      const std::string path = "cameras[" + std::to_string(ci) + "]";
      CameraSpec base;
      base.kind = c.kind;
      base.width = c.width;
      base.height = c.height;
      base.fovy_deg = c.fovy;
      base.noise_sigma = c.noise_sigma;
      base.k1 = c.distortion.k1;
      base.k2 = c.distortion.k2;
      distortion_canvas(&base);
      max_w = std::max(max_w, base.render_width);
      max_h = std::max(max_h, base.render_height);
      Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
      X.linear() = camera_rotation(c.pose);
      X.translation() = Eigen::Vector3d(c.pose.position[0], c.pose.position[1], c.pose.position[2]);
      if (c.kind == CameraKind::kWrist) {
        base.parent_link = c.parent.empty() ? arm_.flange_link : c.parent;
        if (!description_.has_link(base.parent_link)) {
          std::string links;
          for (const auto& l : description_.links) links += (links.empty() ? "" : ", ") + l.name;
          fail(path + ".parent", "link '" + base.parent_link + "' is not in " +
                                     spec_.robot.urdf_path + " (links: " + links + ")");
        }
      }
      if (c.kind == CameraKind::kStereo) {
        CameraSpec left = base, right = base;
        left.name = c.name + "_left";
        right.name = c.name + "_right";
        Eigen::Isometry3d X_right = X;
        X_right.translation() += X.linear().col(0) * c.baseline;
        spec_.cameras.push_back(left);
        camera_poses_.push_back(X);
        spec_.cameras.push_back(right);
        camera_poses_.push_back(X_right);
      } else {
        base.name = c.name;
        spec_.cameras.push_back(base);
        camera_poses_.push_back(X);
      }
    }
    spec_.offscreen_width = max_w;
    spec_.offscreen_height = max_h;
  }

  // the pinhole canvas the distorted image is resampled from (same focal length, more pixels)
  static void distortion_canvas(CameraSpec* c) {
    c->render_width = c->width;
    c->render_height = c->height;
    c->render_fovy_deg = c->fovy_deg;
    if (c->k1 == 0.0 && c->k2 == 0.0) return;
    const double f = (c->height / 2.0) / std::tan(c->fovy_deg * kPi / 360.0);
    const double cx = (c->width - 1) / 2.0, cy = (c->height - 1) / 2.0;
    // undistorted extent of the distorted image's border: invert r_d = r (1 + k1 r^2 + k2 r^4)
    double need_x = cx, need_y = cy;
    const int steps = 64;
    for (int i = 0; i <= steps; ++i) {
      const double t = static_cast<double>(i) / steps;
      const double border[4][2] = {{t * (c->width - 1), 0},
                                   {t * (c->width - 1), c->height - 1.0},
                                   {0, t * (c->height - 1)},
                                   {c->width - 1.0, t * (c->height - 1)}};
      for (const auto& b : border) {
        const double xd = (b[0] - cx) / f, yd = (b[1] - cy) / f;
        double x = xd, y = yd;
        for (int it = 0; it < 50; ++it) {
          const double r2 = x * x + y * y;
          const double s = 1 + c->k1 * r2 + c->k2 * r2 * r2;
          x = xd / s;
          y = yd / s;
        }
        need_x = std::max(need_x, std::abs(x) * f);
        need_y = std::max(need_y, std::abs(y) * f);
      }
    }
    const int mx = std::max(0, static_cast<int>(std::ceil(need_x - cx)) + 3);
    const int my = std::max(0, static_cast<int>(std::ceil(need_y - cy)) + 3);
    c->render_width = c->width + 2 * mx;
    c->render_height = c->height + 2 * my;
    c->render_fovy_deg = 2.0 * std::atan((c->render_height / 2.0) / f) * 180.0 / kPi;
  }

  // MuJoCo cameras look along -z with y up: R_W_mj = R_WC * diag(1, -1, -1)
  static std::string camera_xml(const CameraSpec& c, const Eigen::Isometry3d& X_PC,
                                const std::string& indent) {
    Eigen::Matrix3d R = X_PC.linear();
    R.col(1) *= -1.0;
    R.col(2) *= -1.0;
    return indent + "<camera name=\"" + c.name + "\" pos=\"" +
           vec(Eigen::Vector3d(X_PC.translation())) + "\" quat=\"" + quat(R) + "\" fovy=\"" +
           num(c.render_fovy_deg) + "\"/>\n";
  }

  // ---- static world ----
  void world_static(std::ostringstream& x) {
    const Table& t = s_.cell.table;
    const double floor_z = t.top_z - t.height;
    asset_xml_ << "    <texture name=\"floor_tex\" type=\"2d\" builtin=\"checker\" rgb1=\"0.32 "
                  "0.33 0.35\" "
                  "rgb2=\"0.28 0.29 0.31\" width=\"256\" height=\"256\"/>\n";
    asset_xml_ << "    <material name=\"floor_mat\" texture=\"floor_tex\" texrepeat=\"8 8\" "
                  "reflectance=\"0\"/>\n";
    asset_xml_ << "    <material name=\"table_mat\" rgba=\"0.55 0.57 0.60 1\" specular=\"0.1\" "
                  "shininess=\"0.1\"/>\n";
    asset_xml_ << "    <material name=\"frame_mat\" rgba=\"0.25 0.26 0.28 1\"/>\n";
    asset_xml_ << "    <material name=\"bin_mat\" rgba=\"0.18 0.35 0.62 1\" specular=\"0.2\"/>\n";
    asset_xml_
        << "    <material name=\"reject_bin_mat\" rgba=\"0.75 0.22 0.18 1\" specular=\"0.2\"/>\n";
    asset_xml_ << "    <material name=\"tape_mat\" rgba=\"0.72 0.58 0.36 0.85\" specular=\"0.5\" "
                  "shininess=\"0.6\"/>\n";
    x << "    <geom name=\"floor\" type=\"plane\" pos=\"0 0 " << num(floor_z)
      << "\" size=\"4 4 0.1\" material=\"floor_mat\"/>\n";
    const double slab = 0.04;
    x << "    <body name=\"table\" pos=\"" << num(t.center[0]) << " " << num(t.center[1]) << " "
      << num(t.top_z) << "\">\n";
    x << "      <geom name=\"table_top\" type=\"box\" size=\"" << num(t.size[0] / 2) << " "
      << num(t.size[1] / 2) << " " << num(slab / 2) << "\" pos=\"0 0 " << num(-slab / 2)
      << "\" material=\"table_mat\" friction=\"0.5 0.005 0.0001\" contype=\"" << kTableBits
      << "\" conaffinity=\"1\"/>\n";
    // MuJoCo 2.2.2 collides cylinders with boxes through one general-convex contact point, on
    // which a disc rocks, sinks millimetres into the table and rolls off. Cylinders therefore
    // meet the table top as a plane (a native cylinder-plane multi-point contact): collision
    // bits keep boxes on the box top and cylinders on the plane, inside the table's outline.
    x << "      <geom name=\"table_plane\" type=\"plane\" size=\"" << num(t.size[0] / 2) << " "
      << num(t.size[1] / 2) << " 0.01\" rgba=\"0 0 0 0\" contype=\"" << kTablePlaneBits
      << "\" conaffinity=\"" << kCylinderBits << "\" friction=\"0.5 0.005 0.0001\"/>\n";
    const double leg = std::max(0.0, t.height - slab);
    if (leg > 0) {
      for (int i = 0; i < 4; ++i) {
        const double lx = (i % 2 ? 1 : -1) * (t.size[0] / 2 - 0.05);
        const double ly = (i / 2 ? 1 : -1) * (t.size[1] / 2 - 0.05);
        x << "      <geom name=\"table_leg" << i << "\" type=\"box\" size=\"0.025 0.025 "
          << num(leg / 2) << "\" pos=\"" << num(lx) << " " << num(ly) << " " << num(-slab - leg / 2)
          << "\" material=\"frame_mat\"/>\n";
      }
    }
    x << "    </body>\n";
    // robot pedestal from the floor to the base
    const Eigen::Vector3d base(s_.robot.base.position[0], s_.robot.base.position[1],
                               s_.robot.base.position[2]);
    if (base.z() - floor_z > 0.01) {
      const double h = base.z() - floor_z;
      x << "    <geom name=\"pedestal\" type=\"cylinder\" size=\"0.09 " << num(h / 2) << "\" pos=\""
        << num(base.x()) << " " << num(base.y()) << " " << num(floor_z + h / 2 - 0.001)
        << "\" material=\"frame_mat\"/>\n";
    }
    // bins
    for (std::size_t bi = 0; bi < s_.cell.bins.size(); ++bi) {
      const Bin& b = s_.cell.bins[bi];
      const std::string name = "bin_" + std::to_string(b.id);
      const std::string mat = b.reject ? "reject_bin_mat" : "bin_mat";
      const double w = kBinWall;
      const double hx = b.size[0] / 2, hy = b.size[1] / 2, hz = b.size[2] / 2;
      x << "    <body name=\"" << name << "\" pos=\"" << vec(b.position) << "\">\n";
      x << "      <geom name=\"" << name << "_floor\" type=\"box\" size=\"" << num(hx) << " "
        << num(hy) << " " << num(w / 2) << "\" pos=\"0 0 " << num(-w / 2) << "\" material=\"" << mat
        << "\"/>\n";
      const double wall_pos[4][3] = {
          {hx - w / 2, 0, hz}, {-hx + w / 2, 0, hz}, {0, hy - w / 2, hz}, {0, -hy + w / 2, hz}};
      const double wall_size[4][3] = {
          {w / 2, hy, hz}, {w / 2, hy, hz}, {hx, w / 2, hz}, {hx, w / 2, hz}};
      for (int k = 0; k < 4; ++k) {
        x << "      <geom name=\"" << name << "_wall" << k << "\" type=\"box\" size=\""
          << num(wall_size[k][0]) << " " << num(wall_size[k][1]) << " " << num(wall_size[k][2])
          << "\" pos=\"" << num(wall_pos[k][0]) << " " << num(wall_pos[k][1]) << " "
          << num(wall_pos[k][2]) << "\" material=\"" << mat << "\"/>\n";
      }
      // stand from the floor to the bin
      const double stand = b.position[2] - w - floor_z;
      if (stand > 0.01) {
        x << "      <geom name=\"" << name << "_stand\" type=\"box\" size=\"" << num(hx * 0.8)
          << " " << num(hy * 0.8) << " " << num(stand / 2) << "\" pos=\"0 0 " << num(-w - stand / 2)
          << "\" material=\"frame_mat\"/>\n";
      }
      // the bin's own QR label on its floor, readable from above
      const double label = std::min(0.10, 0.6 * std::min(b.size[0], b.size[1]));
      const std::string mesh = add_label(name + "_label", bin_text(b), false, 0, label);
      x << "      <geom name=\"" << name << "_label\" type=\"mesh\" mesh=\"" << mesh
        << "\" contype=\"0\" conaffinity=\"0\" density=\"0\" material=\"label_mat\"/>\n";
      x << "    </body>\n";
    }
    // lights
    Rng rng = rng_.fork(2);
    for (std::size_t li = 0; li < s_.lighting.lights.size(); ++li) {
      const Light& l = s_.lighting.lights[li];
      const LightRandomization& r = s_.lighting.randomize;
      Eigen::Vector3d pos(l.position[0], l.position[1], l.position[2]);
      for (int k = 0; k < 3; ++k) pos[k] += rng.uniform(-r.position, r.position);
      const double intensity =
          std::clamp(l.intensity * (1.0 + rng.uniform(-r.intensity, r.intensity)), 0.0, 1.0);
      const Eigen::Vector3d target(l.target[0], l.target[1], l.target[2]);
      const Eigen::Vector3d dir = (target - pos).normalized();
      const bool shadow = l.cast_shadow && s_.render.shadows;
      x << "    <light name=\"light_" << li << "\" pos=\"" << vec(pos) << "\" dir=\"" << vec(dir)
        << "\" directional=\"" << (l.directional ? "true" : "false") << "\" castshadow=\""
        << (shadow ? "true" : "false") << "\" diffuse=\"" << num(intensity) << " " << num(intensity)
        << " " << num(intensity) << "\" specular=\"0.15 0.15 0.15\" cutoff=\"70\" "
        << "attenuation=\"1 0 0\"/>\n";
    }
    // fixed and stereo cameras live in the world
    for (std::size_t i = 0; i < spec_.cameras.size(); ++i) {
      if (spec_.cameras[i].kind == CameraKind::kWrist) continue;
      x << camera_xml(spec_.cameras[i], camera_poses_[i], "    ");
    }
  }

  // ---- labels: one texture atlas for all of them ----
  // MuJoCo 2.2.2's mjrContext holds at most 100 textures (textureType[100]; more corrupts it),
  // so labels are cells of one 2-D atlas, each drawn on a thin box mesh whose top face's texture
  // coordinates pick its cell; parcel skins come from a small shared pool.
  void plan_atlas() {
    int max_modules = 21;
    int count = 0;
    for (const Bin& b : s_.cell.bins) {
      max_modules = std::max(max_modules, qr_modules(bin_text(b)));
      ++count;
    }
    for (const ParcelSpec& p : spec_.parcels) {
      if (!p.has_label) continue;
      max_modules = std::max(max_modules, qr_modules(p.payload));
      ++count;
    }
    atlas_cell_ = (max_modules + 4) * kTexelsPerModule + 2 * kAtlasGutter;
    atlas_cols_ = std::max(1, static_cast<int>(std::ceil(std::sqrt(static_cast<double>(count)))));
    atlas_rows_ = std::max(1, (count + atlas_cols_ - 1) / atlas_cols_);
    atlas_ = cv::Mat(atlas_rows_ * atlas_cell_, atlas_cols_ * atlas_cell_, CV_8UC3,
                     cv::Scalar(235, 238, 240));
  }

  static std::string bin_text(const Bin& b) {
    return b.label.empty() ? "BIN:" + std::to_string(b.id) : b.label;
  }

  // paints the label into the next atlas cell and defines its mesh (edge `size` m, on z = 0..t)
  std::string add_label(const std::string& name, const std::string& payload, bool damaged,
                        std::uint64_t seed, double size) {
    const int modules = qr_modules(payload) + 4;
    const int px = modules * kTexelsPerModule;
    const cv::Mat label = make_qr_label(payload, px, damaged, seed);
    const int k = atlas_used_++;
    const int x0 = (k % atlas_cols_) * atlas_cell_ + (atlas_cell_ - px) / 2;
    const int y0 = (k / atlas_cols_) * atlas_cell_ + (atlas_cell_ - px) / 2;
    label.copyTo(atlas_(cv::Rect(x0, y0, px, px)));
    // texture coordinates: u along image columns, v along rows from the top (MuJoCo's 2-D
    // textures keep the PNG's first row at v = 0); image right = +x, image up = +y on the face
    const double W = atlas_.cols, H = atlas_.rows;
    const double u0 = x0 / W, u1 = (x0 + px) / W;
    const double v_top = y0 / H, v_bottom = (y0 + px) / H;
    const double h = size / 2, t = 0.0008;
    std::ostringstream m;
    m << "    <mesh name=\"" << name << "\" vertex=\"";
    const double corners[4][2] = {{-h, -h}, {h, -h}, {h, h}, {-h, h}};
    for (double z : {t, 0.0})
      for (const auto& c : corners) m << num(c[0]) << " " << num(c[1]) << " " << num(z) << "  ";
    m << "\" texcoord=\"";
    const double uv[4][2] = {{u0, v_bottom}, {u1, v_bottom}, {u1, v_top}, {u0, v_top}};
    for (int layer = 0; layer < 2; ++layer)
      for (const auto& c : uv) m << num(c[0]) << " " << num(c[1]) << "  ";
    // top (0 1 2 3) facing +z, bottom facing -z, four sides
    m << "\" face=\"0 1 2  0 2 3  4 6 5  4 7 6  0 4 5  0 5 1  1 5 6  1 6 2  2 6 7  2 7 3  3 7 4  "
         "3 4 0\"/>\n";
    asset_xml_ << m.str();
    return name;
  }

  void finish_atlas() {
    if (atlas_used_ == 0) return;
    spec_.assets["labels.png"] = png_bytes(atlas_);
    asset_xml_ << "    <texture name=\"labels\" type=\"2d\" file=\"labels.png\"/>\n";
    asset_xml_ << "    <material name=\"label_mat\" texture=\"labels\" specular=\"0.15\" "
                  "shininess=\"0.2\"/>\n";
  }

  void skin_pool() {
    if (!s_.parcels.appearance.texture || spec_.parcels.empty()) return;
    Rng rng = rng_.fork(3);
    for (int k = 0; k < kSkins; ++k) {
      const std::string name = "skin_" + std::to_string(k);
      spec_.assets[name + ".png"] = png_bytes(speckle_texture(rng));
      asset_xml_ << "    <texture name=\"" << name << "\" type=\"cube\" file=\"" << name
                 << ".png\"/>\n";
    }
  }

  // ---- robot ----
  void robot_body(std::ostringstream& x) {
    const RobotSpec& r = spec_.robot;
    std::string mjcf;
    try {
      mjcf = urdf_to_mjcf(r.urdf_path);
    } catch (const std::exception& e) {
      fail("robot.model", e.what());
    }
    tinyxml2::XMLDocument doc;
    if (doc.Parse(mjcf.c_str()) != tinyxml2::XML_SUCCESS) {
      fail("robot.model", "MuJoCo's MJCF of " + r.urdf_path + " does not parse");
    }
    auto* root = doc.FirstChildElement("mujoco");
    auto* world = root ? root->FirstChildElement("worldbody") : nullptr;
    if (!world) fail("robot.model", r.urdf_path + ": imported model has no worldbody");
    // the arm's assets (materials) travel with it
    if (auto* asset = root->FirstChildElement("asset")) {
      for (auto* e = asset->FirstChildElement(); e; e = e->NextSiblingElement()) {
        asset_xml_ << "    " << print(e);
      }
    }
    // armature (reflected rotor inertia): a URDF has no field for it
    // MuJoCo saves the imported ranges with 6 digits (2 pi -> 6.28319, wider than the URDF):
    // put the URDF's exact limits back, so the model's ranges are the one source of truth
    for_each_element(world, "joint", [&](tinyxml2::XMLElement* j) {
      const char* name = j->Attribute("name");
      if (!name) return;
      if (const auto* jd = description_.joint(name);
          jd && j->Attribute("range") && std::isfinite(jd->limits.lower)) {
        j->SetAttribute("range", (num(jd->limits.lower) + " " + num(jd->limits.upper)).c_str());
      }
      for (std::size_t i = 0; i < r.joints.size(); ++i)
        if (r.joints[i] == name && i < arm_.armature.size())
          j->SetAttribute("armature", num(arm_.armature[i]).c_str());
      if (name == r.gripper_joint) j->SetAttribute("armature", "0.028");
    });
    // collision geoms duplicate the visuals: keep them in group 3, which renders hide
    for_each_element(world, "geom", [&](tinyxml2::XMLElement* g) {
      const char* contype = g->Attribute("contype");
      if (!contype || std::string(contype) != "0") g->SetAttribute("group", "3");
    });
    // jaw pads: rubber, with rolling and torsional friction (the moving pad is a cylinder, a
    // line contact that alone would let a gripped parcel turn about it and walk out)
    if (r.tool == ToolKind::kJaw) {
      for (const std::string& link : arm_.grip_links) {
        if (auto* body = find_body(world, link)) {
          for (auto* g = body->FirstChildElement("geom"); g; g = g->NextSiblingElement("geom")) {
            const char* contype = g->Attribute("contype");
            if (contype && std::string(contype) == "0") continue;
            g->SetAttribute("condim", "6");
            g->SetAttribute("friction", "1.2 0.02 0.01");
            g->SetAttribute("solref", "0.004 1");
          }
        }
      }
    }
    // the tool and the wrist cameras ride on their links
    auto* flange = find_body(world, r.flange_link);
    if (!flange) fail("robot.model", r.urdf_path + ": no link '" + r.flange_link + "'");
    if (r.tool == ToolKind::kSuction) add_suction(&doc, flange);
    if (r.tool == ToolKind::kJaw) {
      // the jaw's tool point, as the cell's grasps place it
      tinyxml2::XMLDocument tcp;
      const Eigen::Isometry3d& X = arm_.X_FE_jaw;
      tcp.Parse(("<site name=\"tcp\" pos=\"" + vec(Eigen::Vector3d(X.translation())) + "\" quat=\"" +
                 quat(X.linear()) + "\" size=\"0.004\" rgba=\"1 0 0 0\"/>").c_str());
      flange->InsertEndChild(tcp.FirstChildElement()->DeepClone(&doc));
    }
    for (std::size_t i = 0; i < spec_.cameras.size(); ++i) {
      const CameraSpec& c = spec_.cameras[i];
      if (c.kind != CameraKind::kWrist) continue;
      auto* link = find_body(world, c.parent_link);
      tinyxml2::XMLDocument cam_doc;
      cam_doc.Parse(camera_xml(c, camera_poses_[i], "").c_str());
      link->InsertEndChild(cam_doc.FirstChildElement()->DeepClone(&doc));
    }
    const Eigen::Vector3d base(s_.robot.base.position[0], s_.robot.base.position[1],
                               s_.robot.base.position[2]);
    x << "    <body name=\"robot_base\" pos=\"" << vec(base) << "\" quat=\""
      << quat(rpy_rotation(s_.robot.base.rpy)) << "\">\n";
    for (auto* e = world->FirstChildElement(); e; e = e->NextSiblingElement()) {
      x << print(e);
    }
    x << "    </body>\n";
    // actuators: a PD position servo per joint, effort-limited as the URDF says
    auto actuator = [&](const std::string& joint, double stiffness_error, double armature) {
      const auto* j = description_.joint(joint);
      const double effort = j->limits.effort > 0 ? j->limits.effort : 10.0;
      const double kp = effort / stiffness_error;
      const double kv = 2.0 * arm_.damping_ratio * std::sqrt(kp * std::max(armature, 1e-4));
      actuators_ << "    <general name=\"" << joint << "\" joint=\"" << joint
                 << "\" gaintype=\"fixed\" biastype=\"affine\" gainprm=\"" << num(kp)
                 << "\" biasprm=\"0 " << num(-kp) << " " << num(-kv) << "\" ctrlrange=\""
                 << num(j->limits.lower) << " " << num(j->limits.upper) << "\" forcerange=\""
                 << num(-effort) << " " << num(effort) << "\"/>\n";
    };
    for (std::size_t i = 0; i < r.joints.size(); ++i) {
      actuator(r.joints[i], arm_.stiffness_error,
               i < arm_.armature.size() ? arm_.armature[i] : 0.01);
    }
    if (r.tool == ToolKind::kJaw) actuator(r.gripper_joint, 0.3, 0.01);
    if (r.tool == ToolKind::kSuction) {
      actuators_ << "    <adhesion name=\"suction\" body=\"suction_cup\" gain=\""
                 << num(r.suction_force) << "\" ctrlrange=\"0 1\"/>\n";
    }
  }

  void add_suction(tinyxml2::XMLDocument* doc, tinyxml2::XMLElement* flange) {
    const double d = s_.robot.suction.cup_diameter;
    const double body_len = 0.08;  // tool body from flange to cup
    std::ostringstream t;
    t << "<body name=\"suction_cup\" pos=\"0 0 0\">";
    t << "<geom name=\"suction_body\" type=\"cylinder\" size=\"0.022 " << num(body_len / 2)
      << "\" pos=\"0 0 " << num(body_len / 2) << "\" rgba=\"0.15 0.15 0.16 1\" mass=\"0.25\" "
      << "contype=\"0\" conaffinity=\"0\"/>";
    t << "<geom name=\"suction_bellows\" type=\"cylinder\" size=\"" << num(d / 2)
      << " 0.008\" pos=\"0 0 " << num(body_len + 0.008)
      << "\" rgba=\"0.12 0.12 0.12 1\" mass=\"0.02\" contype=\"0\" "
      << "conaffinity=\"0\"/>";
    // the contact pad: a thin square (box-box contacts give a stable multi-point patch)
    const double pad = pad_half_side(d);
    t << "<geom name=\"suction_pad\" type=\"box\" size=\"" << num(pad) << " " << num(pad)
      << " 0.002\" pos=\"0 0 " << num(body_len + 0.018)
      << "\" rgba=\"0.1 0.1 0.1 1\" mass=\"0.01\" contype=\"" << kPadBits << "\" conaffinity=\""
      << kPadAffinity << "\" friction=\"1.5 0.02 0.001\" condim=\"6\" margin=\"0.002\" gap=\"0.002\"/>";
    t << "<site name=\"tcp\" pos=\"0 0 " << num(body_len + 0.020)
      << "\" size=\"0.004\" rgba=\"1 0 0 0\"/>";
    t << "</body>";
    tinyxml2::XMLDocument tool;
    tool.Parse(t.str().c_str());
    flange->InsertEndChild(tool.FirstChildElement()->DeepClone(doc));
  }

  // ---- parcels ----
  void parcel_bodies(std::ostringstream& x) {
    Rng tex_rng = rng_.fork(4);
    for (ParcelSpec& p : spec_.parcels) {
      const std::string name = "parcel_" + std::to_string(p.index);
      if (s_.parcels.appearance.texture) {
        asset_xml_ << "    <material name=\"" << name << "_mat\" texture=\"skin_"
                   << tex_rng.index(kSkins) << "\" rgba=\"" << rgba(p.color)
                   << "\" specular=\"0.05\" shininess=\"0.05\"/>\n";
      } else {
        asset_xml_ << "    <material name=\"" << name << "_mat\" rgba=\"" << rgba(p.color)
                   << "\" specular=\"0.05\" shininess=\"0.05\"/>\n";
      }
      const Eigen::Vector3d h = p.size / 2;
      x << "    <body name=\"" << name << "\" pos=\""
        << vec(Eigen::Vector3d(p.X_WP_drop.translation())) << "\" quat=\""
        << quat(p.X_WP_drop.linear()) << "\">\n";
      x << "      <freejoint name=\"" << name << "\"/>\n";
      if (p.shape == ParcelShape::kBox) {
        x << "      <geom name=\"" << name << "\" type=\"box\" size=\"" << vec(h) << "\" mass=\""
          << num(p.mass) << "\" material=\"" << name
          << "_mat\" friction=\"0.6 0.005 0.0001\" solref=\"0.004 1\"/>\n";
      } else {
        x << "      <geom name=\"" << name << "\" type=\"cylinder\" size=\"" << num(h.x()) << " "
          << num(h.z()) << "\" mass=\"" << num(p.mass) << "\" material=\"" << name
          << "_mat\" friction=\"0.6 0.005 0.0001\" solref=\"0.004 1\" contype=\"" << kCylinderBits
          << "\" conaffinity=\"" << (1 | kCylinderBits) << "\"/>\n";
        // the core the suction pad meets (see kPadBits), within the pad's face: a pad set down
        // square on it meets it face to face, not edge to edge
        const double core = std::min(0.7 * h.x(), 0.8 * pad_half_side(s_.robot.suction.cup_diameter));
        x << "      <geom name=\"" << name << "_core\" type=\"box\" size=\"" << num(core) << " "
          << num(core) << " " << num(h.z() - kCapDepth) << "\" rgba=\"0 0 0 0\" density=\"0\" "
          << "contype=\"0\" conaffinity=\"" << kPadBits << "\" friction=\"0.6 0.005 0.0001\" solref=\"0.004 1\"/>\n";
      }
      double top = h.z();
      // packing tape across the short side, clear of the label
      const bool tape = s_.parcels.appearance.tape && p.shape == ParcelShape::kBox &&
                        (!p.has_label || p.size.x() >= 2.2 * p.label_size + 0.05);
      double label_x = 0.0;
      if (tape) {
        const double tape_w = 0.048;
        const double tape_x = p.has_label ? -p.size.x() / 4 : 0.0;
        x << "      <geom name=\"" << name << "_tape\" type=\"box\" size=\"" << num(tape_w / 2)
          << " " << num(h.y() + 0.0003) << " 0.0003\" pos=\"" << num(tape_x) << " 0 "
          << num(top + 0.0003)
          << "\" contype=\"0\" conaffinity=\"0\" density=\"0\" material=\"tape_mat\"/>\n";
        if (p.has_label) label_x = p.size.x() / 4;
      }
      if (p.has_label) {
        p.label_offset = Eigen::Vector2d(label_x, 0.0);
        const std::string mesh =
            add_label(name + "_label", p.payload, p.label_damaged,
                      s_.seed * 1000003ull + static_cast<std::uint64_t>(p.index), p.label_size);
        x << "      <geom name=\"" << name << "_label\" type=\"mesh\" mesh=\"" << mesh
          << "\" pos=\"" << num(label_x) << " 0 " << num(top)
          << "\" contype=\"0\" conaffinity=\"0\" "
          << "density=\"0\" material=\"label_mat\"/>\n";
      }
      x << "    </body>\n";
    }
  }

  const Scenario& s_;
  Rng rng_;
  SceneSpec spec_;
  ArmInfo arm_;
  control::RobotDescription description_;
  std::vector<Eigen::Isometry3d> camera_poses_;  // per spec_.cameras: X_WC, or X_LC for wrist
  std::ostringstream asset_xml_;
  static constexpr int kTexelsPerModule = 6;
  static constexpr int kAtlasGutter = 4;
  static constexpr int kSkins = 8;
  cv::Mat atlas_;
  int atlas_cell_ = 0, atlas_cols_ = 1, atlas_rows_ = 1, atlas_used_ = 0;
  std::ostringstream actuators_;
};

}  // namespace

SceneSpec build_scene(const Scenario& scenario) { return Builder(scenario).build(); }

}  // namespace twinpick::sim
