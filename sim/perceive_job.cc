#include "sim/perceive_job.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "control/chain.h"
#include "control/ik.h"
#include "control/robot_description.h"
#include "perception/calibration.h"
#include "perception/grasp.h"
#include "perception/pipelines.h"
#include "perception/stereo.h"
#include "sim/ground_truth.h"
#include "sim/render_job.h"
#include "sim/renderer.h"
#include "sim/scene.h"
#include "sim/stopwatch.h"
#include "sim/world.h"

namespace twinpick::sim {

namespace fs = std::filesystem;

namespace {

using Clock = WallClock;

Eigen::Isometry3d robot_base(const Scenario& s) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = rpy_rotation(s.robot.base.rpy);
  X.translation() = Eigen::Vector3d(s.robot.base.position[0], s.robot.base.position[1],
                                    s.robot.base.position[2]);
  return X;
}

// the arm's joint positions as its encoders report them (the chain's joint order)
Eigen::VectorXd arm_q(const World& world, const control::Chain& chain) {
  const std::vector<int> adr = world.joint_qpos(chain.joint_names());
  Eigen::VectorXd q(chain.dof());
  for (int i = 0; i < chain.dof(); ++i) q[i] = world.data()->qpos[adr[i]];
  return q;
}

void set_arm_q(World& world, const control::Chain& chain, const Eigen::VectorXd& q) {
  const std::vector<int> adr = world.joint_qpos(chain.joint_names());
  for (int i = 0; i < chain.dof(); ++i) world.data()->qpos[adr[i]] = q[i];
  mj_forward(world.model(), world.data());
}

nlohmann::json vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

nlohmann::json stats_json(const Stats& s) {
  return {{"n", s.n}, {"median", s.median}, {"p95", s.p95}, {"max", s.max}, {"mean", s.mean}};
}

std::vector<cv::Point> outline(const RenderedView& v, const std::vector<Eigen::Vector3d>& c) {
  std::vector<cv::Point> poly;
  for (const auto& p : c) {
    cv::Point2d uv;
    if (perception::project(v.model, v.X_WC, p, &uv)) poly.emplace_back(cvRound(uv.x), cvRound(uv.y));
  }
  return poly;
}

// detections drawn on a camera's image where they truly are (projected with the true camera):
// green matched (the true outline in thin yellow), red false positive, magenta an expected
// parcel that was missed; labels in text
cv::Mat overlay(const RenderedView& v, const PerceiveJobReport& r, const GroundTruth& truth) {
  cv::Mat img = v.bgr.clone();
  std::vector<bool> fp(r.result.parcels.size(), false);
  for (int i : r.score.false_positive_detections) fp[i] = true;
  for (const auto& ps : r.score.parcels) {
    const std::vector<Eigen::Vector3d> rim = top_outline_W(truth.parcels[ps.index]);
    const auto poly = outline(v, rim);
    if (poly.size() != rim.size()) continue;
    if (ps.expected && ps.detection < 0) cv::polylines(img, poly, true, cv::Scalar(255, 0, 255), 2, cv::LINE_AA);
    if (ps.detection >= 0) cv::polylines(img, poly, true, cv::Scalar(0, 230, 255), 1, cv::LINE_AA);
    // the truth id of every expected face, at its first corner (perception.json's "parcels")
    if (ps.expected)
      cv::putText(img, ps.id, poly[0] + cv::Point(2, 12), cv::FONT_HERSHEY_SIMPLEX, 0.35,
                  ps.detection >= 0 ? cv::Scalar(0, 230, 255) : cv::Scalar(255, 0, 255), 1, cv::LINE_AA);
  }
  for (std::size_t i = 0; i < r.result.parcels.size(); ++i) {
    const auto& d = r.result.parcels[i];
    const std::vector<Eigen::Vector3d> rim = perception::face_outline(d);
    const auto poly = outline(v, rim);
    if (poly.size() != rim.size()) continue;
    const cv::Scalar colour = fp[i] ? cv::Scalar(0, 0, 255) : cv::Scalar(0, 220, 0);
    cv::polylines(img, poly, true, colour, 2, cv::LINE_AA);
    cv::Point2d o;
    if (perception::project(v.model, v.X_WC, d.grasp.p_WO, &o)) {
      cv::circle(img, cv::Point(cvRound(o.x), cvRound(o.y)), 4, colour, -1, cv::LINE_AA);
      // the detection's index in perception.json's "detections"
      cv::putText(img, "#" + std::to_string(i), cv::Point(cvRound(o.x) + 6, cvRound(o.y) + 4),
                  cv::FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv::LINE_AA);
    }
    if (d.label) cv::putText(img, *d.label, poly[0], cv::FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv::LINE_AA);
  }
  for (const auto& l : r.result.labels) {
    if (l.camera != v.camera) continue;
    std::vector<cv::Point> poly;
    for (const auto& c : l.corners_px) poly.emplace_back(cvRound(c.x), cvRound(c.y));
    cv::polylines(img, poly, true, cv::Scalar(255, 160, 0), 2, cv::LINE_AA);
    cv::putText(img, l.payload, poly[0] + cv::Point(0, -4), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(255, 160, 0), 1, cv::LINE_AA);
  }
  const std::string legend = r.pipeline + ": green found (yellow: truth), red false, magenta missed; #N detection, PNNNN expected parcel";
  cv::putText(img, legend, {10, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(255, 255, 255), 2, cv::LINE_AA);
  return img;
}

}  // namespace

StackCalibration stack_calibration(const Scenario& scenario, const std::string& out_dir, bool use_cache,
                                   bool path_from_cwd) {
  const Perception& pc = scenario.perception;
  StackCalibration sc;
  if (!pc.calibration.empty()) {
    fs::path path(pc.calibration);
    // a path from the scenario file is relative to that file; one from the command line to the cwd
    if (path.is_relative() && !path_from_cwd && !scenario.source.file.empty() &&
        scenario.source.file[0] != '<') {
      path = fs::path(scenario.source.file).parent_path() / path;
    }
    sc.calibration = perception::read_calibration(path.string());
    sc.source = path.string();
  } else {
    CalibrationJobOptions co;
    co.out_dir = (fs::path(out_dir) / "calibration").string();
    co.use_cache = use_cache;
    const CalibrationJobReport cr = run_calibration_job(scenario, co);
    sc.calibration = perception::read_calibration(cr.calibration_file);
    sc.source = std::string("simulated calibration session") + (cr.from_cache ? " (cached)" : "");
    sc.session_file = true;
  }
  if (pc.calibration_error.any()) {
    sc.calibration = perception::inject_calibration_error(sc.calibration, pc.calibration_error, scenario.seed);
    sc.error_injected = true;
  }
  return sc;
}

PerceiveJobReport run_perceive_job(const Scenario& scenario_in, const PerceiveJobOptions& options) {
  const auto t_start = Clock::now();
  Scenario scenario = scenario_in;
  if (!options.pipeline.empty()) {
    if (!perception::has_pipeline(options.pipeline)) {
      std::string known;
      for (const auto& p : perception::pipelines()) known += (known.empty() ? "" : ", ") + p.name;
      throw ScenarioError({"--pipeline: unknown pipeline '" + options.pipeline + "' (known: " + known + ")"});
    }
    scenario.perception.pipeline = options.pipeline;
  }
  if (!options.calibration.empty()) scenario.perception.calibration = options.calibration;
  const Perception& pc = scenario.perception;

  PerceiveJobReport report;
  report.pipeline = pc.pipeline;
  std::error_code ec;
  fs::create_directories(options.out_dir, ec);
  if (ec || !fs::is_directory(options.out_dir)) {
    throw std::runtime_error(options.out_dir + ": cannot create the output directory (" + ec.message() + ")");
  }
  auto out = [&](const std::string& rel) { return (fs::path(options.out_dir) / rel).string(); };
  write_file_atomic(out("scenario.resolved.yaml"), to_yaml(scenario));
  report.files.push_back("scenario.resolved.yaml");

  // the calibration the stack uses: a file, or a board session rendered in the simulator
  const StackCalibration sc = stack_calibration(scenario, options.out_dir, options.use_cache,
                                                !options.calibration.empty());
  const perception::RigCalibration& calibration = sc.calibration;
  report.calibration_source = sc.source;
  report.calibration_error_injected = sc.error_injected;
  if (sc.session_file) report.files.push_back("calibration/calibration.yaml");
  perception::write_calibration(out("calibration.used.yaml"), calibration);
  report.files.push_back("calibration.used.yaml");

  // the scene as the cameras see it
  World world(build_scene(scenario));
  Settle settings = scenario.parcels.settle;
  settings.cache = settings.cache && options.use_cache;
  report.settle = settle(world, settings, settle_cache_dir());
  Renderer renderer(world, scenario.render);
  GroundTruth truth = compute_ground_truth(world, scenario);
  truth.settled = report.settle.converged;
  truth.settle_time = report.settle.sim_time;
  std::vector<RenderedView> views;
  for (std::size_t ci = 0; ci < world.spec().cameras.size(); ++ci) {
    views.push_back(renderer.render(world, world.spec().cameras[ci], true, scenario.seed * 7919ull + ci));
    add_visibility(&truth, views.back());
  }

  const auto pipeline = perception::make_pipeline(pc.pipeline, pc.settings);
  const control::RobotDescription robot = control::load_robot_description(world.spec().robot.urdf_path);
  const Eigen::Isometry3d X_WBase = robot_base(scenario);
  // X_WC of a camera as the stack knows it: calibrated extrinsics, or FK of the joint readings
  // times the calibrated hand-eye transform
  auto stack_pose = [&](const perception::CalibratedCamera& cam) {
    if (cam.parent.empty()) return cam.X_WC;
    const control::Chain chain(robot, cam.parent);
    control::ChainData data(chain);
    return X_WBase * control::tip_pose(chain, arm_q(world, chain), data) * cam.X_LC;
  };
  perception::PerceptionInput input;
  input.calibration = &calibration;
  input.table_z = scenario.cell.table.top_z;
  const bool motion = pc.pipeline == "motion_stereo";
  const std::string motion_camera = pc.settings.motion_stereo.camera;
  for (std::size_t i = 0; i < views.size(); ++i) {
    const perception::CalibratedCamera* cam = calibration.camera(views[i].camera);
    if (!cam || (motion && views[i].camera == motion_camera)) continue;
    perception::Frame f;
    f.camera = views[i].camera;
    f.bgr = views[i].bgr;
    f.model = cam->model;
    f.X_WC = stack_pose(*cam);
    input.frames.push_back(std::move(f));
  }
  if (motion) {
    // the wrist camera moves along its own x axis from home: IK to each camera pose, render
    const perception::CalibratedCamera* cam = calibration.camera(motion_camera);
    if (cam && !cam->parent.empty()) {
      const control::Chain chain(robot, cam->parent);
      control::ChainData data(chain);
      control::IkData ik(chain);
      const Eigen::VectorXd q_home = arm_q(world, chain);
      const Eigen::Isometry3d X_WC0 = X_WBase * control::tip_pose(chain, q_home, data) * cam->X_LC;
      const CameraSpec* spec = nullptr;
      for (const auto& c : world.spec().cameras)
        if (c.name == motion_camera) spec = &c;
      Eigen::VectorXd q = q_home;
      for (int k = 0; k < pc.motion.frames && spec; ++k) {
        Eigen::Isometry3d X_WC = X_WC0;
        X_WC.translation() += X_WC0.linear().col(0) * (pc.motion.length * k / (pc.motion.frames - 1));
        const Eigen::Isometry3d X_BaseL = X_WBase.inverse() * X_WC * cam->X_LC.inverse();
        Eigen::VectorXd q_next;
        const auto res = control::solve_ik(chain, X_BaseL, q, {}, ik, q_next);
        if (!res.ok()) break;
        q = q_next;
        set_arm_q(world, chain, q);
        const RenderedView v = renderer.render(world, *spec, false, scenario.seed * 7919ull + 1000 + k);
        perception::Frame f;
        f.camera = motion_camera;
        f.t = k;
        f.bgr = v.bgr;
        f.model = cam->model;
        f.X_WC = X_WBase * control::tip_pose(chain, q, data) * cam->X_LC;
        input.frames.push_back(std::move(f));
      }
      set_arm_q(world, chain, q_home);
    }
  }

  std::vector<double> ms;
  for (int r = 0; r < std::max(1, options.repeats); ++r) {
    const auto t0 = Clock::now();
    report.result = pipeline->run(input);
    ms.push_back(1e3 * seconds_since(t0));
  }
  std::sort(ms.begin(), ms.end());
  report.perceive_ms = ms[ms.size() / 2];

  EvalOptions eo;
  eo.cameras = pipeline->cameras();
  if (motion) eo.cameras = {motion_camera};
  eo.exposed_only = pc.pipeline == "stereo_quad";
  eo.score_parcels = pc.pipeline != "qr";
  for (const auto& bin : scenario.cell.bins) eo.bin_labels.push_back(bin.label);
  report.score = score_perception(report.result, truth, views, eo);

  // the rig's depth resolution at the median detection range
  std::vector<double> ranges;
  for (const auto& d : report.result.parcels)
    if (d.range > 0) ranges.push_back(d.range);
  std::sort(ranges.begin(), ranges.end());
  report.median_range_m = ranges.empty() ? 0.0 : ranges[ranges.size() / 2];
  const std::string rig_name = pc.pipeline == "stereo_quad" ? pc.settings.stereo_quad.rig
                               : pc.pipeline == "depth_clusters" ? pc.settings.depth_clusters.rig : "";
  if (const auto* pair = rig_name.empty() ? nullptr : calibration.pair(rig_name)) {
    const auto* l = calibration.camera(pair->left);
    const auto* r = calibration.camera(pair->right);
    if (l && r) {
      const auto rig = perception::make_rectified_stereo(*l, *r, *pair);
      const double z = report.median_range_m > 0 ? report.median_range_m
                                                 : perception::plane_depth(rig, {rig.cx, rig.cy}, input.table_z);
      report.depth_resolution_mm = 1e3 * perception::depth_resolution(rig, z, 0.1);
      if (report.median_range_m == 0) report.median_range_m = z;
    }
  }

  if (options.overlays) {
    std::vector<std::string> cams = eo.cameras;
    for (const auto& l : report.result.labels)
      if (std::find(cams.begin(), cams.end(), l.camera) == cams.end()) cams.push_back(l.camera);
    for (const auto& c : cams) {
      const RenderedView* v = find_view(views, c);
      if (!v) continue;
      write_image_atomic(out(c + "_overlay.png"), overlay(*v, report, truth));
      report.files.push_back(c + "_overlay.png");
    }
  }
  write_file_atomic(out("ground_truth.json"), to_json(truth));
  report.files.push_back("ground_truth.json");
  report.total_s = seconds_since(t_start);
  report.files.push_back("perception.json");
  write_file_atomic(out("perception.json"), to_json(report));
  return report;
}

std::string to_json(const PerceiveJobReport& r) {
  using nlohmann::json;
  json dets = json::array();
  for (const auto& d : r.result.parcels) {
    json corners = json::array();
    for (const auto& c : d.corners_W) corners.push_back(vec(c));
    dets.push_back({{"camera", d.camera},
                    {"center", vec(d.X_WP.translation())},
                    {"normal", vec(d.X_WP.linear().col(2))},
                    {"yaw", d.yaw},
                    {"size", vec(d.size)},
                    {"corners", corners},
                    {"grasp", {{"O", vec(d.grasp.p_WO)}, {"E", vec(d.grasp.p_WE)}, {"F", vec(d.grasp.p_WF)},
                               {"approach", vec(d.grasp.X_WG.linear().col(2))}, {"jaw_width", d.grasp.jaw_width}}},
                    {"label", d.label ? json(*d.label) : json(nullptr)},
                    {"score", d.score},
                    {"round", d.round},
                    {"range", d.range}});
  }
  json labels = json::array();
  for (const auto& l : r.result.labels) {
    labels.push_back({{"payload", l.payload}, {"camera", l.camera}, {"module_px", l.module_px},
                      {"center_px", {l.center_px.x, l.center_px.y}},
                      {"position", l.X_WL ? vec(l.X_WL->translation()) : json(nullptr)}});
  }
  json parcels = json::array();
  for (const auto& p : r.score.parcels) {
    json j = {{"id", p.id}, {"expected", p.expected}, {"top_visible", p.top_visible},
              {"detection", p.detection}};
    if (p.detection >= 0) {
      j["center_error_mm"] = p.center_error * 1e3;
      j["corner_error_mm"] = p.corner_error * 1e3;
      j["yaw_error_deg"] = p.round ? nlohmann::json(nullptr) : nlohmann::json(p.yaw_error * 180.0 / M_PI);
      j["normal_error_deg"] = p.normal_error * 180.0 / M_PI;
      j["depth_error_pct"] = p.depth_error * 100.0;
    }
    parcels.push_back(j);
  }
  const auto& s = r.score;
  json out = {
      {"pipeline", r.pipeline},
      {"calibration", r.calibration_source},
      {"calibration_error_injected", r.calibration_error_injected},
      {"flags", r.result.flags},
      {"timings_ms", r.result.timings_ms},
      {"perceive_ms", r.perceive_ms},
      {"depth_resolution", {{"range_m", r.median_range_m}, {"dz_mm_at_0.1px", r.depth_resolution_mm}}},
      {"score",
       {{"detections", s.detections}, {"expected", s.expected}, {"true_positives", s.true_positives},
        {"false_positives", s.false_positives}, {"wrong_size", s.wrong_size}, {"missed", s.missed},
        {"precision", s.precision},
        {"recall", s.recall}, {"center_mm", stats_json(s.center_mm)}, {"corner_mm", stats_json(s.corner_mm)},
        {"yaw_deg", stats_json(s.yaw_deg)}, {"normal_deg", stats_json(s.normal_deg)},
        {"depth_pct", stats_json(s.depth_pct)}, {"labels_expected", s.labels_expected},
        {"labels_read", s.labels_read}, {"labels_wrong", s.labels_wrong}, {"label_rate", s.label_rate}}},
      {"parcels", parcels},
      {"detections", dets},
      {"labels", labels},
      {"settle", {{"converged", r.settle.converged}, {"sim_time", r.settle.sim_time}, {"from_cache", r.settle.from_cache}}},
      {"total_s", r.total_s}};
  return out.dump(2) + "\n";
}

}  // namespace twinpick::sim
