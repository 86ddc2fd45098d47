#include "sim/calibration_job.h"

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core/version.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <sstream>

#include "control/chain.h"
#include "control/ik.h"
#include "control/robot_description.h"
#include "sim/render_job.h"
#include "sim/renderer.h"
#include "sim/scene.h"
#include "sim/settle.h"
#include "sim/stopwatch.h"
#include "sim/world.h"

namespace twinpick::sim {

namespace fs = std::filesystem;
using perception::BoardSpec;

namespace {

using Clock = WallClock;
constexpr double kPi = 3.14159265358979323846;
constexpr int kFormatVersion = 3;       // bump when the session or the report changes
constexpr double kBoardThickness = 0.003;  // m
constexpr int kPxPerSquare = 96;        // board texture resolution


std::string num(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

double angle_deg(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) {
  return Eigen::AngleAxisd(A.transpose() * B).angle() * 180.0 / kPi;
}

// 10 x 7 squares of 50 mm (0.5 x 0.35 m), ChArUco markers of 37 mm from DICT_4X4_50: cells of
// 6 mm, about 4 px each from the fixed cameras 1.2 m above the table at 1280x720. A small cell
// (a fixed camera less than 0.9 m above the table, e.g. the SO-101's at 0.62 m) gets a board of
// 7 x 5 squares of 25 mm (0.175 x 0.125 m, an A5 print): its wrist camera, on an arm that cannot
// lift it 30 cm above the table, must see the whole board from 15-20 cm.
// the board's width over the full-size board's (0.5 m): distances to it scale with this
double board_scale(const BoardSpec& b) { return b.squares_x * b.square / 0.5; }

BoardSpec board_for(const CalibrationJobOptions& options, const Scenario& scenario) {
  BoardSpec b;
  b.kind = options.board;
  b.squares_x = 10;
  b.squares_y = 7;
  b.square = 0.05;
  b.marker = 0.037;
  b.dictionary = "DICT_4X4_50";
  // the small board for a small cell: a fixed camera under 0.9 m above the table, or, with
  // wrist cameras alone, a table under 0.8 m across (the board is seen from the arm's reach)
  bool fixed = false, low = false;
  for (const Camera& c : scenario.cameras) {
    if (c.kind == CameraKind::kWrist) continue;
    fixed = true;
    low = low || c.pose.position[2] - scenario.cell.table.top_z < 0.9;
  }
  if (low || (!fixed && std::min(scenario.cell.table.size[0], scenario.cell.table.size[1]) < 0.8)) {
    b.squares_x = 7;
    b.squares_y = 5;
    b.square = 0.025;
    b.marker = 0.0185;
  }
  return b;
}

// the board prop: a thin mesh on a mocap body G whose top face (z = t) carries the board image,
// image right = +x, image up = +y (v = 0 is the PNG's first row, as for the parcel labels)
struct BoardProp {
  perception::BoardImage image;
  Eigen::Isometry3d X_GB = Eigen::Isometry3d::Identity();  // board frame B in G
};

BoardProp add_board_prop(SceneSpec* spec, const BoardSpec& board) {
  BoardProp prop;
  prop.image = perception::draw_board(board, kPxPerSquare, 0.75);
  cv::Mat bgr;
  cv::cvtColor(prop.image.image, bgr, cv::COLOR_GRAY2BGR);
  std::vector<unsigned char> png;
  cv::imencode(".png", bgr, png);
  spec->assets["calibration_board.png"] = std::string(png.begin(), png.end());
  const double w = prop.image.width_m / 2, h = prop.image.height_m / 2, t = kBoardThickness;
  std::ostringstream a;
  a << "    <texture name=\"calibration_board\" type=\"2d\" file=\"calibration_board.png\"/>\n";
  a << "    <material name=\"calibration_board\" texture=\"calibration_board\" specular=\"0\" "
       "shininess=\"0\" reflectance=\"0\"/>\n";
  a << "    <mesh name=\"calibration_board\" vertex=\"";
  const double corners[4][2] = {{-w, -h}, {w, -h}, {w, h}, {-w, h}};
  for (double z : {t, 0.0})
    for (const auto& c : corners) a << num(c[0]) << " " << num(c[1]) << " " << num(z) << "  ";
  a << "\" texcoord=\"";
  const double uv[4][2] = {{0, 1}, {1, 1}, {1, 0}, {0, 0}};
  for (int layer = 0; layer < 2; ++layer)
    for (const auto& c : uv) a << num(c[0]) << " " << num(c[1]) << "  ";
  a << "\" face=\"0 1 2  0 2 3  4 6 5  4 7 6  0 4 5  0 5 1  1 5 6  1 6 2  2 6 7  2 7 3  3 7 4  "
       "3 4 0\"/>\n";
  std::ostringstream b;
  b << "    <body name=\"calibration_board\" mocap=\"true\" pos=\"0 0 -5\">\n"
    << "      <geom name=\"calibration_board\" type=\"mesh\" mesh=\"calibration_board\" "
       "material=\"calibration_board\" contype=\"0\" conaffinity=\"0\" density=\"0\"/>\n"
    << "    </body>\n";
  const auto body_at = spec->mjcf.rfind("  </worldbody>");
  const auto asset_at = spec->mjcf.find("  </asset>");
  if (body_at == std::string::npos || asset_at == std::string::npos)
    throw std::runtime_error("calibrate: the scene's MJCF has no <asset> or <worldbody> to extend");
  spec->mjcf.insert(body_at, b.str());
  spec->mjcf.insert(spec->mjcf.find("  </asset>"), a.str());
  // B: origin at the squares' top-left corner on the face, x right, y down the image, z into it
  prop.X_GB.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();
  prop.X_GB.translation() =
      Eigen::Vector3d(-w + prop.image.origin_m.x, h - prop.image.origin_m.y, t);
  return prop;
}

// the board's outer square corners and a grid of inner corners, in B
std::vector<Eigen::Vector3d> board_check_points(const BoardSpec& board) {
  std::vector<Eigen::Vector3d> pts;
  const double X = board.squares_x * board.square, Y = board.squares_y * board.square;
  for (double fx : {0.0, 0.25, 0.5, 0.75, 1.0})
    for (double fy : {0.0, 0.25, 0.5, 0.75, 1.0}) pts.emplace_back(fx * X, fy * Y, 0.0);
  return pts;
}

// the pose of the mocap board body; mj_forward updates the scene
void place_board(World* world, int mocap, const BoardProp& prop, const Eigen::Isometry3d& X_WB) {
  const Eigen::Isometry3d X_WG = X_WB * prop.X_GB.inverse();
  mjData* d = world->data();
  const Eigen::Quaterniond q(X_WG.linear());
  for (int i = 0; i < 3; ++i) d->mocap_pos[3 * mocap + i] = X_WG.translation()[i];
  d->mocap_quat[4 * mocap + 0] = q.w();
  d->mocap_quat[4 * mocap + 1] = q.x();
  d->mocap_quat[4 * mocap + 2] = q.y();
  d->mocap_quat[4 * mocap + 3] = q.z();
  mj_forward(world->model(), d);
}

// every check point in the image (margin px) and in front of the camera
bool board_in_view(const perception::CameraModel& model, const Eigen::Isometry3d& X_WC,
                   const Eigen::Isometry3d& X_WB, const std::vector<Eigen::Vector3d>& pts,
                   double margin) {
  for (const auto& p : pts) {
    cv::Point2d uv;
    if (!perception::project(model, X_WC, X_WB * p, &uv)) return false;
    if (uv.x < margin || uv.y < margin || uv.x > model.size.width - 1 - margin ||
        uv.y > model.size.height - 1 - margin)
      return false;
  }
  // seen from the front, not too obliquely: B z (into the board) along the viewing ray
  const Eigen::Vector3d ray = (X_WB.translation() - X_WC.translation()).normalized();
  return ray.dot(X_WB.linear().col(2)) > std::cos(70.0 * kPi / 180.0);
}

// nothing in front of the board: the truth depth at the check points is the board's
bool board_unoccluded(const RenderedView& view, const Eigen::Isometry3d& X_WB,
                      const std::vector<Eigen::Vector3d>& pts) {
  for (const auto& p : pts) {
    const Eigen::Vector3d p_W = X_WB * p;
    cv::Point2d uv;
    if (!perception::project(view.model, view.X_WC, p_W, &uv)) return false;
    const int u = std::clamp(static_cast<int>(std::lround(uv.x)), 0, view.depth.cols - 1);
    const int v = std::clamp(static_cast<int>(std::lround(uv.y)), 0, view.depth.rows - 1);
    const double z = (view.X_WC.inverse() * p_W).z();
    const double seen = view.depth.at<float>(v, u);
    if (seen <= 0 || seen < z - 0.004 - 0.004 * z) return false;
  }
  return true;
}

std::string image_name(const std::string& prefix, int k) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%s_%03d.png", prefix.c_str(), k);
  return buf;
}

Eigen::Isometry3d pose_of(const Pose& p) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = camera_rotation(p);
  X.translation() = Eigen::Vector3d(p.position[0], p.position[1], p.position[2]);
  return X;
}

// ---- report JSON --------------------------------------------------------------------------------

nlohmann::json to_json(const CalibrationJobReport& r) {
  using nlohmann::json;
  json j;
  j["format_version"] = kFormatVersion;
  j["fingerprint"] = hex64(r.fingerprint);
  j["from_cache"] = r.from_cache;
  j["images"] = r.images;
  j["render_s"] = r.render_s;
  j["calibrate_s"] = r.calibrate_s;
  j["total_s"] = r.total_s;
  j["steps"] = json::array();
  for (const auto& s : r.steps)
    j["steps"].push_back({{"step", s.step},
                          {"target", s.target},
                          {"rms_px", s.rms_px},
                          {"views_used", s.views_used},
                          {"rejected", s.rejected}});
  j["cameras"] = json::array();
  for (const auto& c : r.cameras)
    j["cameras"].push_back({{"camera", c.camera},
                            {"wrist", c.wrist},
                            {"fx_rel", c.fx_rel},
                            {"fy_rel", c.fy_rel},
                            {"cx_rel", c.cx_rel},
                            {"cy_rel", c.cy_rel},
                            {"rms_px", c.rms_px},
                            {c.wrist ? "hand_eye_translation_mm" : "extrinsic_translation_mm",
                             c.translation_mm},
                            {c.wrist ? "hand_eye_rotation_deg" : "extrinsic_rotation_deg",
                             c.rotation_deg}});
  j["stereo"] = json::array();
  for (const auto& s : r.stereo)
    j["stereo"].push_back({{"pair", s.pair},
                           {"baseline_error_mm", s.baseline_mm},
                           {"translation_error_mm", s.translation_mm},
                           {"rotation_error_deg", s.rotation_deg},
                           {"rms_px", s.rms_px}});
  j["meets_targets"] = r.meets_targets;
  j["target_failures"] = r.target_failures;
  return j;
}

std::vector<perception::CalibrationStep> steps_from_json(const nlohmann::json& j) {
  std::vector<perception::CalibrationStep> steps;
  for (const auto& s : j.at("steps"))
    steps.push_back({s.at("step").get<std::string>(), s.at("target").get<std::string>(),
                     s.at("rms_px").get<double>(), s.at("views_used").get<int>(),
                     s.at("rejected").get<std::vector<std::string>>()});
  return steps;
}

void write_outputs(const std::string& dir, const perception::RigCalibration& cal,
                   const CalibrationJobReport& report) {
  perception::write_calibration((fs::path(dir) / "calibration.yaml").string(), cal);
  write_file_atomic((fs::path(dir) / "calibration_report.json").string(),
                    to_json(report).dump(2) + "\n");
}

// ---- rendering a session ------------------------------------------------------------------------

struct SessionRender {
  perception::Session session;
  int images = 0;
};

SessionRender render_session(const Scenario& scenario, const CalibrationJobOptions& options,
                             const std::string& folder) {
  Scenario s = scenario;
  s.parcels.count = 0;
  SceneSpec spec = build_scene(s);
  const BoardSpec board = board_for(options, scenario);
  const BoardProp prop = add_board_prop(&spec, board);
  World world(std::move(spec));
  world.set_robot_home();
  mj_forward(world.model(), world.data());
  const int body = mj_name2id(world.model(), mjOBJ_BODY, "calibration_board");
  const int mocap = world.model()->body_mocapid[body];
  Renderer renderer(world, scenario.render);
  const auto& cameras = world.spec().cameras;
  const std::vector<Eigen::Vector3d> check = board_check_points(board);
  const double table_z = scenario.cell.table.top_z;

  SessionRender out;
  out.session.board = board;
  fs::create_directories(folder);
  auto save = [&](const std::string& camera, const std::string& name, const cv::Mat& bgr) {
    fs::create_directories(fs::path(folder) / camera);
    write_image_atomic((fs::path(folder) / camera / name).string(), bgr);
    ++out.images;
  };
  std::uint64_t noise_seed = 0x5eed0000ull;

  // camera groups: a stereo rig (both cameras) or one fixed camera
  std::vector<std::vector<const CameraSpec*>> groups;
  for (const auto& c : cameras) {
    perception::SessionCamera sc;
    sc.name = c.name;
    sc.wrist = c.kind == CameraKind::kWrist;
    sc.parent = c.parent_link;
    out.session.cameras.push_back(sc);
    if (c.kind == CameraKind::kFixed) groups.push_back({&c});
    const std::string n = c.name;
    if (c.kind == CameraKind::kStereo && n.size() > 5 && n.compare(n.size() - 5, 5, "_left") == 0) {
      const std::string rig = n.substr(0, n.size() - 5);
      for (const auto& r : cameras)
        if (r.name == rig + "_right") {
          groups.push_back({&c, &r});
          out.session.stereo.push_back({rig, c.name, r.name});
        }
    }
  }

  // free-hand board poses in front of each group (the arm at home)
  for (std::size_t g = 0; g < groups.size(); ++g) {
    const auto& group = groups[g];
    const CameraSpec& ref = *group[0];
    const perception::CameraModel model = Renderer::camera_model(ref);
    const Eigen::Isometry3d X_WC = world.X_WC(world.camera_id(ref.name));
    std::mt19937_64 rng(1000003ull * (g + 1));
    std::uniform_real_distribution<double> u(0.0, 1.0);
    int accepted = 0;
    for (int tries = 0; accepted < options.board_poses && tries < 60 * options.board_poses; ++tries) {
      // the board centre behind a pixel of the inner image at a depth, tilted and turned
      // (a smaller board, for a small cell, proportionally closer: the same size in the image)
      const double z = (0.6 + 0.45 * u(rng)) * board_scale(board);
      const cv::Point2d px(model.size.width * (0.15 + 0.7 * u(rng)),
                           model.size.height * (0.15 + 0.7 * u(rng)));
      const double fx = model.K(0, 0), fy = model.K(1, 1);
      const Eigen::Vector3d centre_C((px.x - model.K(0, 2)) / fx * z, (px.y - model.K(1, 2)) / fy * z, z);
      const double az = 2 * kPi * u(rng), tilt = (5.0 + 35.0 * u(rng)) * kPi / 180.0;
      Eigen::Isometry3d X_CB = Eigen::Isometry3d::Identity();
      X_CB.linear() = Eigen::AngleAxisd(tilt, Eigen::Vector3d(std::cos(az), std::sin(az), 0)).matrix() *
                      Eigen::AngleAxisd(2 * kPi * u(rng), Eigen::Vector3d::UnitZ()).matrix();
      const Eigen::Vector3d c_B(board.squares_x * board.square / 2, board.squares_y * board.square / 2, 0);
      X_CB.translation() = centre_C - X_CB.linear() * c_B;
      const Eigen::Isometry3d X_WB = X_WC * X_CB;
      bool ok = true;
      for (const auto& p : check) ok = ok && (X_WB * p).z() > table_z + 0.02;
      for (const auto* c : group)
        ok = ok && board_in_view(Renderer::camera_model(*c), world.X_WC(world.camera_id(c->name)),
                                 X_WB, check, 8.0);
      if (!ok) continue;
      place_board(&world, mocap, prop, X_WB);
      std::vector<RenderedView> views;
      for (const auto* c : group) {
        views.push_back(renderer.render(world, *c, true, noise_seed++));
        ok = ok && board_unoccluded(views.back(), X_WB, check);
      }
      if (!ok) continue;
      for (const auto& v : views) save(v.camera, image_name("board", accepted), v.bgr);
      ++accepted;
    }
    if (accepted < options.board_poses)
      throw ScenarioError({scenario.source.where("cameras") + "camera '" + ref.name +
                           "': only " + std::to_string(accepted) + " of " +
                           std::to_string(options.board_poses) +
                           " board poses fit in its view (and its rig's) above the table"});
  }

  // the board lying face up on the table at known poses, seen by every fixed camera
  // the fixed cameras' mean look-at point on the table; without fixed cameras (a wrist camera
  // alone), the middle of the parcels' drop region: where that camera works
  const DropRegion& drop = scenario.parcels.drop.region;
  Eigen::Vector2d look(0.5 * (drop.x.min + drop.x.max), 0.5 * (drop.y.min + drop.y.max));
  {
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    int n = 0;
    for (const auto& c : cameras) {
      if (c.kind == CameraKind::kWrist) continue;
      const Eigen::Isometry3d X = world.X_WC(world.camera_id(c.name));
      const Eigen::Vector3d zc = X.linear().col(2);
      if (zc.z() >= -1e-6) continue;
      const double t = (table_z - X.translation().z()) / zc.z();
      sum += (X.translation() + t * zc).head<2>();
      ++n;
    }
    if (n > 0) look = sum / n;
  }
  auto table_pose = [&](int k) {
    static const double kOffsets[6][3] = {{0.0, 0.0, 0.0},     {-0.06, 0.07, 25.0},
                                          {0.05, -0.07, -30.0}, {0.07, 0.05, 60.0},
                                          {-0.05, -0.05, -55.0}, {0.0, 0.09, 90.0}};
    const auto& o = kOffsets[k % 6];
    Eigen::Isometry3d X_WB = Eigen::Isometry3d::Identity();
    X_WB.linear() = Eigen::AngleAxisd(o[2] * kPi / 180.0, Eigen::Vector3d::UnitZ()).matrix() *
                    Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()).matrix();
    const Eigen::Vector3d c_B(board.squares_x * board.square / 2, board.squares_y * board.square / 2, 0);
    const Eigen::Vector3d centre(look.x() + o[0], look.y() + o[1], table_z + kBoardThickness);
    X_WB.translation() = centre - X_WB.linear() * c_B;
    return X_WB;
  };
  const int first_joint = world.joint_qpos({world.spec().robot.joints.at(0)}).at(0);
  for (int k = 0; k < options.table_poses; ++k) {
    const Eigen::Isometry3d X_WB = table_pose(k);
    place_board(&world, mocap, prop, X_WB);
    const std::string name = image_name("table", k);
    bool any = false;
    for (const auto& c : cameras) {
      if (c.kind == CameraKind::kWrist) continue;
      if (!board_in_view(Renderer::camera_model(c), world.X_WC(world.camera_id(c.name)), X_WB,
                         check, 4.0))
        continue;
      // an arm that stands over the board at home (a small cell) is jogged aside, its first
      // joint turned a quarter turn either way, as an operator would
      for (const double turn : {0.0, kPi / 2, -kPi / 2}) {
        world.set_robot_home();
        world.data()->qpos[first_joint] += turn;
        mj_forward(world.model(), world.data());
        const RenderedView v = renderer.render(world, c, true, noise_seed++);
        if (!board_unoccluded(v, X_WB, check)) continue;
        save(c.name, name, v.bgr);
        any = true;
        break;
      }
    }
    world.set_robot_home();
    mj_forward(world.model(), world.data());
    if (any) out.session.table_boards.push_back({name, X_WB});
  }

  // wrist cameras: the board on the table, the arm moved by IK, flange poses from FK of q
  const Eigen::Isometry3d X_WB_arm = table_pose(0);
  place_board(&world, mocap, prop, X_WB_arm);
  const Eigen::Vector3d board_c =
      X_WB_arm * Eigen::Vector3d(board.squares_x * board.square / 2, board.squares_y * board.square / 2, 0);
  const control::RobotDescription robot =
      control::load_robot_description(world.spec().robot.urdf_path);
  for (const auto& c : cameras) {
    if (c.kind != CameraKind::kWrist) continue;
    const control::Chain chain(robot, c.parent_link);
    control::IkData ik_data(chain);
    control::ChainData kin(chain);
    // the mount as the scenario states it (the hand-eye calibration measures the real one)
    Eigen::Isometry3d X_LC_nominal = Eigen::Isometry3d::Identity();
    for (const auto& sc : scenario.cameras)
      if (sc.name == c.name) X_LC_nominal = pose_of(sc.pose);
    const int root = mj_name2id(world.model(), mjOBJ_BODY, chain.root_link().c_str());
    const Eigen::Isometry3d X_WBase =
        root >= 0 ? world.X_WB(root)
                  : world.X_WB(mj_name2id(world.model(), mjOBJ_BODY, "robot_base"));
    const std::vector<int> qadr = world.joint_qpos(chain.joint_names());
    Eigen::VectorXd q_home(chain.dof());
    for (int i = 0; i < chain.dof(); ++i) q_home[i] = world.data()->qpos[qadr[i]];
    const perception::CameraModel model = Renderer::camera_model(c);
    // the direction from the robot to the board: image up points away from the robot
    Eigen::Vector3d away = board_c - X_WBase.translation();
    away.z() = 0;
    away = away.norm() > 1e-6 ? away.normalized() : Eigen::Vector3d::UnitX();
    std::mt19937_64 rng(7777);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    int accepted = 0;
    // the arm's own parts in the camera's view (a jaw, a cup): what the truth pass sees closer
    // than 12 cm at home, grown by 8 px; no board point may fall on them. A ChArUco board may
    // be seen in part (its corners are identified by their markers): 15 of its 25 check points
    // are enough, a chessboard needs all.
    cv::Mat self_mask;
    {
      const RenderedView home = renderer.render(world, c, true, 0);
      cv::Mat near = (home.depth > 0) & (home.depth < 0.12f);
      cv::dilate(near, self_mask, cv::Mat::ones(17, 17, CV_8U));
    }
    // round 0 asks for the whole board, aimed at the image centre, no mask (the views a 6-DOF
    // arm gets); round 1 (an arm that fell short) for what is said above
    bool relaxed = false;
    std::size_t needed = check.size();
    auto visible = [&](const Eigen::Isometry3d& X_WC, double margin) {
      std::vector<Eigen::Vector3d> seen;
      for (const auto& p : check) {
        const std::vector<Eigen::Vector3d> one{p};
        if (!board_in_view(model, X_WC, X_WB_arm, one, margin)) continue;
        cv::Point2d uv;
        perception::project(model, X_WC, X_WB_arm * p, &uv);
        if (!relaxed || !self_mask.at<uint8_t>(cvRound(uv.y), cvRound(uv.x))) seen.push_back(p);
      }
      return seen;
    };
    auto in_view = [&](const Eigen::Isometry3d& X_WC, double margin) {
      return visible(X_WC, margin).size() >= needed;
    };
    // puts the arm at q, renders, keeps the view when the whole board is in it, unoccluded
    auto take = [&](const Eigen::VectorXd& q) {
      for (int i = 0; i < chain.dof(); ++i) world.data()->qpos[qadr[i]] = q[i];
      mj_forward(world.model(), world.data());
      const RenderedView v = renderer.render(world, c, true, noise_seed++);
      const std::vector<Eigen::Vector3d> seen = visible(v.X_WC, 4.0);
      if (seen.size() < needed || !board_unoccluded(v, X_WB_arm, seen))
        return;
      const std::string name = image_name("arm", accepted);
      save(c.name, name, v.bgr);
      // what a real rig records: its encoders' q through the URDF's FK
      out.session.arm_poses.push_back({c.name, name, control::tip_pose(chain, q, kin)});
      ++accepted;
    };
    // 1. camera poses around the board (tilted up to 35 deg, turned, 0.42-0.62 m away,
    //    proportionally closer for a smaller board) reached by IK; a 5-DOF arm cannot also
    //    choose the camera's roll, so there the link's position and the optical axis are asked for
    for (int round = 0; round < 2; ++round) {
    relaxed = round == 1;
    needed = relaxed && board.kind == perception::BoardKind::kCharuco ? 15 : check.size();
    for (int tries = 0; accepted < options.arm_poses && tries < 40 * options.arm_poses; ++tries) {
      const double tilt = (35.0 * std::sqrt(u(rng))) * kPi / 180.0, az = 2 * kPi * u(rng);
      const double dist = (0.42 + 0.2 * u(rng)) * board_scale(board);
      const Eigen::Vector3d target =
          board_c + Eigen::Vector3d(0.04 * (u(rng) - 0.5), 0.04 * (u(rng) - 0.5), 0.0);
      const Eigen::Vector3d p = target + dist * Eigen::Vector3d(std::sin(tilt) * std::cos(az),
                                                                std::sin(tilt) * std::sin(az),
                                                                std::cos(tilt));
      const Eigen::Vector3d zc = (target - p).normalized();
      Eigen::Vector3d yc = -away;  // image down toward the robot
      yc = (yc - yc.dot(zc) * zc).normalized();
      Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
      X_WC.linear().col(0) = yc.cross(zc);
      X_WC.linear().col(1) = yc;
      X_WC.linear().col(2) = zc;
      X_WC.linear() = X_WC.linear() *
                      Eigen::AngleAxisd((u(rng) - 0.5) * 90.0 * kPi / 180.0, Eigen::Vector3d::UnitZ())
                          .matrix();
      if (relaxed) {
        // the board's centre at a pixel of the inner image, not only at the image centre
        const Eigen::Vector3d ray((model.size.width * (0.25 + 0.5 * u(rng)) - model.K(0, 2)) / model.K(0, 0),
                                  (model.size.height * (0.25 + 0.5 * u(rng)) - model.K(1, 2)) / model.K(1, 1), 1.0);
        X_WC.linear() = X_WC.linear() * Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), ray)
                                            .toRotationMatrix()
                                            .transpose();
      }
      X_WC.translation() = p;
      if (!in_view(X_WC, 8.0)) continue;
      const Eigen::Isometry3d X_BaseL = X_WBase.inverse() * X_WC * X_LC_nominal.inverse();
      control::IkOptions ik;
      ik.seed = static_cast<std::uint64_t>(tries + 1);
      if (chain.dof() < 6) {
        ik.mode = control::IkMode::kPositionAxis;
        ik.axis_T = X_LC_nominal.linear().col(2);
      }
      Eigen::VectorXd q;
      if (!control::solve_ik(chain, X_BaseL, q_home, ik, ik_data, q).ok()) continue;
      take(q);
    }
    }
    // 2. what an arm with a short reach or few joints cannot be asked for by pose: joint
    //    configurations drawn around home, kept when the nominal mount puts the whole board in
    //    view (from 0.3-1.2 board widths), looking down at it no more than 40 deg off its normal
    const Eigen::VectorXd lo = chain.lower().array().max(q_home.array() - kPi).matrix();
    const Eigen::VectorXd hi = chain.upper().array().min(q_home.array() + kPi).matrix();
    for (int tries = 0; accepted < options.arm_poses && tries < 4000 * options.arm_poses; ++tries) {
      Eigen::VectorXd q(chain.dof());
      for (int i = 0; i < chain.dof(); ++i) q[i] = lo[i] + (hi[i] - lo[i]) * u(rng);
      const Eigen::Isometry3d X_WC = X_WBase * control::tip_pose(chain, q, kin) * X_LC_nominal;
      const Eigen::Vector3d d = board_c - X_WC.translation();
      const double w = board.squares_x * board.square;
      if (d.norm() < std::max(0.3 * w, 0.13) || d.norm() > 1.2 * w || X_WC.translation().z() < board_c.z() + 0.3 * w) continue;
      if (X_WC.linear().col(2).dot(-Eigen::Vector3d::UnitZ()) < std::cos(40.0 * kPi / 180.0)) continue;
      if (!in_view(X_WC, 12.0)) continue;
      take(q);
    }
    world.set_robot_home();
    mj_forward(world.model(), world.data());
    if (accepted < options.arm_poses)
      throw ScenarioError({scenario.source.where("cameras") + "wrist camera '" + c.name +
                           "': the arm reached only " + std::to_string(accepted) + " of " +
                           std::to_string(options.arm_poses) +
                           " poses that show it the board on the table"});
  }
  perception::write_session(folder, out.session);
  return out;
}

}  // namespace

std::uint64_t calibration_fingerprint(const Scenario& scenario, const CalibrationJobOptions& options) {
  // what the renders depend on: everything but the parcels, the name and (unless lights are
  // randomized from it) the seed; nor the perception settings, which no calibration step
  // reads (the error a scenario injects goes on after the cache), so that a sweep over a
  // pipeline's parameters calibrates once
  Scenario s = scenario;
  s.name = "calibration";
  s.description.clear();
  s.parcels = Parcels{};
  s.parcels.count = 0;
  s.perception = Perception{};
  s.episode = Episode{};
  s.expect = Expect{};
  if (s.lighting.randomize.intensity == 0.0 && s.lighting.randomize.position == 0.0) s.seed = 0;
  std::ostringstream key;
  key << to_yaml(s) << "\nformat " << kFormatVersion << "\nmujoco " << mj_version() << "\nopencv "
      << CV_VERSION << "\nboard " << static_cast<int>(options.board) << " " << options.board_poses
      << " " << options.table_poses << " " << options.arm_poses << "\ncalibrate "
      << static_cast<int>(options.calibrate.hand_eye_method) << " " << options.calibrate.refine_hand_eye
      << " " << options.calibrate.min_intrinsic_views << " " << options.calibrate.min_stereo_views
      << " " << options.calibrate.min_hand_eye_views;
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : key.str()) h = (h ^ c) * 1099511628211ull;
  return h;
}

void compare_with_truth(const Scenario& scenario, const perception::RigCalibration& calibration,
                        const CalibrationTargets& targets, CalibrationJobReport* report) {
  Scenario s = scenario;
  s.parcels.count = 0;
  World world(build_scene(s));
  world.set_robot_home();
  mj_forward(world.model(), world.data());
  report->cameras.clear();
  report->stereo.clear();
  report->target_failures.clear();
  auto fail = [&](const std::string& what, double value, double limit) {
    if (!(std::abs(value) <= limit)) {
      std::ostringstream m;
      m << what << " " << value << " > " << limit;
      report->target_failures.push_back(m.str());
    }
  };
  for (const auto& spec : world.spec().cameras) {
    const auto* cam = calibration.camera(spec.name);
    if (!cam) {
      report->target_failures.push_back(spec.name + ": not calibrated");
      continue;
    }
    const perception::CameraModel truth = Renderer::camera_model(spec);
    CameraCalibrationError e;
    e.camera = spec.name;
    e.wrist = spec.kind == CameraKind::kWrist;
    e.fx_rel = cam->model.K(0, 0) / truth.K(0, 0) - 1;
    e.fy_rel = cam->model.K(1, 1) / truth.K(1, 1) - 1;
    e.cx_rel = cam->model.K(0, 2) / truth.K(0, 2) - 1;
    e.cy_rel = cam->model.K(1, 2) / truth.K(1, 2) - 1;
    e.rms_px = cam->rms_px;
    const Eigen::Isometry3d X_WC = world.X_WC(world.camera_id(spec.name));
    if (e.wrist) {
      const int link = mj_name2id(world.model(), mjOBJ_BODY, spec.parent_link.c_str());
      const Eigen::Isometry3d X_LC = world.X_WB(link).inverse() * X_WC;
      e.translation_mm = (cam->X_LC.translation() - X_LC.translation()).norm() * 1000;
      e.rotation_deg = angle_deg(cam->X_LC.linear(), X_LC.linear());
      fail(spec.name + ": hand-eye translation mm", e.translation_mm, targets.hand_eye_mm);
      fail(spec.name + ": hand-eye rotation deg", e.rotation_deg, targets.hand_eye_deg);
    } else {
      e.translation_mm = (cam->X_WC.translation() - X_WC.translation()).norm() * 1000;
      e.rotation_deg = angle_deg(cam->X_WC.linear(), X_WC.linear());
    }
    fail(spec.name + ": fx relative error", e.fx_rel, targets.intrinsic_rel);
    fail(spec.name + ": fy relative error", e.fy_rel, targets.intrinsic_rel);
    fail(spec.name + ": cx relative error", e.cx_rel, targets.intrinsic_rel);
    fail(spec.name + ": cy relative error", e.cy_rel, targets.intrinsic_rel);
    fail(spec.name + ": reprojection RMS px", e.rms_px, targets.rms_px);
    report->cameras.push_back(e);
  }
  for (const auto& pair : calibration.stereo) {
    const Eigen::Isometry3d X_LR = world.X_WC(world.camera_id(pair.left)).inverse() *
                                   world.X_WC(world.camera_id(pair.right));
    StereoCalibrationError e;
    e.pair = pair.name;
    e.baseline_mm = (pair.baseline() - X_LR.translation().norm()) * 1000;
    e.translation_mm = (pair.X_LR.translation() - X_LR.translation()).norm() * 1000;
    e.rotation_deg = angle_deg(pair.X_LR.linear(), X_LR.linear());
    e.rms_px = pair.rms_px;
    fail(pair.name + ": baseline error mm", e.baseline_mm, targets.baseline_mm);
    fail(pair.name + ": stereo reprojection RMS px", e.rms_px, targets.rms_px);
    report->stereo.push_back(e);
  }
  report->meets_targets = report->target_failures.empty();
}

CalibrationJobReport run_calibration_job(const Scenario& scenario,
                                         const CalibrationJobOptions& options) {
  const auto t_start = Clock::now();
  if (scenario.cameras.empty())
    throw ScenarioError({scenario.source.where("cameras") + "no camera to calibrate"});
  CalibrationJobReport report;
  report.fingerprint = calibration_fingerprint(scenario, options);
  std::error_code ec;
  fs::create_directories(options.out_dir, ec);
  if (ec || !fs::is_directory(options.out_dir))
    throw std::runtime_error(options.out_dir + ": cannot create the output directory (" +
                             ec.message() + ")");
  report.calibration_file = (fs::path(options.out_dir) / "calibration.yaml").string();
  const std::string cache_root = settle_cache_dir();
  if (options.use_cache && !cache_root.empty())
    report.cache_dir = (fs::path(cache_root) / "calibration" / hex64(report.fingerprint)).string();

  // from the cache: the calibration and its steps; the comparison is recomputed (cheap)
  if (!report.cache_dir.empty()) {
    const fs::path cached_cal = fs::path(report.cache_dir) / "calibration.yaml";
    const fs::path cached_report = fs::path(report.cache_dir) / "calibration_report.json";
    if (fs::exists(cached_cal) && fs::exists(cached_report)) {
      try {
        const perception::RigCalibration cal = perception::read_calibration(cached_cal.string());
        std::ifstream in(cached_report);
        const nlohmann::json j = nlohmann::json::parse(in);
        report.steps = steps_from_json(j);
        report.from_cache = true;
        compare_with_truth(scenario, cal, CalibrationTargets{}, &report);
        report.total_s = seconds_since(t_start);
        write_outputs(options.out_dir, cal, report);
        return report;
      } catch (const std::exception&) {
        report.from_cache = false;  // an unreadable entry is recomputed
        report.steps.clear();
      }
    }
  }

  auto t0 = Clock::now();
  report.session_dir = (fs::path(options.out_dir) / "session").string();
  fs::remove_all(report.session_dir, ec);
  const SessionRender rendered = render_session(scenario, options, report.session_dir);
  report.images = rendered.images;
  report.render_s = seconds_since(t0);

  t0 = Clock::now();
  perception::SessionResult result = perception::calibrate_session(report.session_dir, options.calibrate);
  result.calibration.source = "simulated board session (" + scenario.name + ", " +
                              std::to_string(report.images) + " images)";
  report.calibrate_s = seconds_since(t0);
  report.steps = result.steps;
  compare_with_truth(scenario, result.calibration, CalibrationTargets{}, &report);
  report.total_s = seconds_since(t_start);
  write_outputs(options.out_dir, result.calibration, report);
  if (!report.cache_dir.empty()) {
    try {
      fs::create_directories(report.cache_dir);
      write_outputs(report.cache_dir, result.calibration, report);
    } catch (const std::exception&) {
      // a cache that cannot be written is no error: the next run recomputes
    }
  }
  return report;
}

}  // namespace twinpick::sim
