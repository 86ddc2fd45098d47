#include "sim/episode.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <optional>
#include <sstream>

#include "control/collision.h"
#include "control/cell/cell.h"
#include "control/robot_description.h"
#include "perception/grasp.h"
#include "perception/pipelines.h"
#include "perception/qr.h"
#include "sim/evaluate.h"
#include "sim/ground_truth.h"
#include "sim/perceive_job.h"
#include "sim/render_job.h"
#include "sim/renderer.h"
#include "sim/report_html.h"
#include "sim/settle.h"
#include "sim/sim_arm.h"
#include "sim/stopwatch.h"
#include "sim/suction.h"
#include "sim/world.h"

namespace twinpick::sim {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string fmt(double x, int digits = 3) {
  std::ostringstream s;
  s.precision(digits);
  s << std::fixed << x;
  return s.str();
}

std::string xml_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '&': o += "&amp;"; break;
      case '"': o += "&quot;"; break;
      case '\'': o += "&apos;"; break;
      default: o += c;
    }
  }
  return o;
}

int body_id(const World& w, const std::string& name) {
  const int id = mj_name2id(w.model(), mjOBJ_BODY, name.c_str());
  if (id < 0) throw std::runtime_error("scene: no body '" + name + "'");
  return id;
}

Eigen::Isometry3d site_pose(const World& w, const std::string& name) {
  const int id = mj_name2id(w.model(), mjOBJ_SITE, name.c_str());
  if (id < 0) throw std::runtime_error("scene: no site '" + name + "'");
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  const double* p = w.data()->site_xpos + 3 * id;
  const double* R = w.data()->site_xmat + 9 * id;
  X.translation() = Eigen::Vector3d(p[0], p[1], p[2]);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) X.linear()(r, c) = R[3 * r + c];
  return X;
}

// the cameras of the scene, rendered on demand (what a real rig's grab would be)
class SimRig : public cell::CameraRig {
 public:
  SimRig(World& world, Renderer& renderer, std::uint64_t seed) : world_(world), renderer_(renderer), seed_(seed) {}
  cv::Mat capture(const std::string& camera) override {
    for (const CameraSpec& c : world_.spec().cameras) {
      if (c.name != camera) continue;
      mj_forward(world_.model(), world_.data());
      return renderer_.render(world_, c, false, seed_ * 7919ull + 100003ull * ++count_).bgr;
    }
    throw std::runtime_error("camera '" + camera + "' is not in the scene");
  }

 private:
  World& world_;
  Renderer& renderer_;
  std::uint64_t seed_;
  std::uint64_t count_ = 0;
};

// where a parcel is: "bin <id>", "table", "floor"
std::string place_of(const ParcelTruth& p, const Scenario& s, int* bin_id) {
  const Eigen::Vector3d c = p.X_WP.translation();
  *bin_id = -1;
  for (const Bin& b : s.cell.bins) {
    if (std::abs(c.x() - b.position[0]) <= b.size[0] / 2 && std::abs(c.y() - b.position[1]) <= b.size[1] / 2 &&
        c.z() < b.position[2] + b.size[2] + 0.25 && c.z() > b.position[2] - 0.05) {
      *bin_id = b.id;
      return "bin " + std::to_string(b.id);
    }
  }
  if (p.on_table) return "table";
  return "floor";
}

// the parcel whose top face the tool point touches (truth; evaluation only)
int parcel_under(const GroundTruth& truth, const Eigen::Vector3d& p_W) {
  int best = -1;
  double best_d = 0.03;
  for (const ParcelTruth& p : truth.parcels) {
    const Eigen::Vector3d n = p.top_normal_W;
    const double h = (p_W - p.top_center_W).dot(n);
    const Eigen::Vector3d q = p_W - h * n;
    // inside the face's outline (a disc's rim, not the square round it)?
    const std::vector<Eigen::Vector3d> outline = top_outline_W(p);
    bool inside = true;
    for (std::size_t i = 0; i < outline.size() && inside; ++i) {
      const Eigen::Vector3d a = outline[i], b = outline[(i + 1) % outline.size()];
      inside = (b - a).cross(q - a).dot(n) >= -0.005 * (b - a).norm();
    }
    if (!inside) continue;
    if (std::abs(h) < best_d) {
      best_d = std::abs(h);
      best = p.index;
    }
  }
  return best;
}

int nearest_parcel(const GroundTruth& truth, const Eigen::Vector3d& p_W, double* dist) {
  int best = -1;
  *dist = 1e9;
  for (const ParcelTruth& p : truth.parcels) {
    const double d = (p.top_center_W - p_W).norm();
    if (d < *dist) {
      *dist = d;
      best = p.index;
    }
  }
  return best;
}

void draw_detections(cv::Mat& img, const perception::Frame& f, const perception::PerceptionResult& r,
                     int chosen) {
  for (int i = 0; i < static_cast<int>(r.parcels.size()); ++i) {
    const auto& d = r.parcels[i];
    std::vector<cv::Point> poly;
    const std::vector<Eigen::Vector3d> rim = perception::face_outline(d);
    for (const auto& c : rim) {
      cv::Point2d uv;
      if (perception::project(f.model, f.X_WC, c, &uv)) poly.emplace_back(cvRound(uv.x), cvRound(uv.y));
    }
    if (poly.size() != rim.size()) continue;
    const cv::Scalar colour = i == chosen ? cv::Scalar(0, 220, 255) : cv::Scalar(0, 200, 0);
    cv::polylines(img, poly, true, colour, i == chosen ? 3 : 2, cv::LINE_AA);
    cv::Point2d o;
    if (perception::project(f.model, f.X_WC, d.grasp.p_WO, &o))
      cv::circle(img, cv::Point(cvRound(o.x), cvRound(o.y)), 5, colour, -1, cv::LINE_AA);
  }
}

void caption(cv::Mat& img, const std::string& text) {
  cv::putText(img, text, {12, 28}, cv::FONT_HERSHEY_SIMPLEX, 0.75, cv::Scalar(0, 0, 0), 4, cv::LINE_AA);
  cv::putText(img, text, {12, 28}, cv::FONT_HERSHEY_SIMPLEX, 0.75, cv::Scalar(255, 255, 255), 2, cv::LINE_AA);
}

// watches the cell on behalf of the evaluator (the only reader of ground truth)
class Evaluator : public cell::CellObserver {
 public:
  struct Keyframe {
    std::string file, caption;
    double t = 0.0;
  };
  struct Chosen {
    int parcel = -1;
    double centre_error = 0.0;  // m
  };

  Evaluator(World& world, const Scenario& scenario, const std::string& out_dir, const EpisodeOptions& options)
      : world_(world), scenario_(scenario), out_dir_(out_dir), options_(options), places_(places()) {}

  // where every parcel lies now
  std::vector<std::string> places() const {
    std::vector<std::string> out;
    for (const ParcelTruth& t : compute_ground_truth(world_, scenario_).parcels) {
      int bin = -1;
      out.push_back(place_of(t, scenario_, &bin));
    }
    return out;
  }

  void on_event(const cell::CellEvent& e) override {
    if (options_.log) {
      options_.log(cell::to_string(e));
    }
    const std::vector<std::string> now = places();
    // a grasp that held and then failed (its retry) carries nothing any more
    if (e.kind == "retry" && e.pick == places_.carrying_pick()) places_.end_carrying(e.t, e.kind, now);
    places_.observe(e.t + e.duration, e.kind, e.pick, now);
  }
  const std::vector<PlaceLog::Move>& moves(int parcel) const { return places_.moves(parcel); }

  void on_perception(const perception::PerceptionInput& input, const perception::PerceptionResult& r,
                     int chosen) override {
    const GroundTruth truth = compute_ground_truth(world_, scenario_);
    if (chosen >= 0) {
      const auto& d = r.parcels[chosen];
      double dist = 0;
      const int p = nearest_parcel(truth, d.grasp.p_WO, &dist);
      chosen_[key(d.grasp.p_WO)] = {p, dist};
    }
    ++calls_;
    if (!scenario_.episode.keyframes || input.frames.empty()) return;
    if (calls_ != 1 && calls_ % 5 != 0 && chosen >= 0) return;
    // (of a motion sequence, its middle frame)
    const auto sequence = input.frames_of(input.frames.front().camera);
    const perception::Frame& f = *sequence[sequence.size() / 2];
    cv::Mat img = f.bgr.clone();
    draw_detections(img, f, r, chosen);
    const std::string text = "t " + fmt(f.t, 1) + " s, " + f.camera + ": " + std::to_string(r.parcels.size()) +
                             " parcels seen" + (chosen >= 0 ? ", yellow = next pick" : ", nothing to pick");
    caption(img, text);
    save(img, f.camera, text, f.t);
  }

  void on_label(const perception::Frame& f, const perception::PerceptionResult& r, int pick) override {
    ++labels_;
    // the first label view of the episode (one is enough to show what the wrist camera sees),
    // and the first few that read no label at all (what went wrong there)
    if (!scenario_.episode.keyframes) return;
    if (labels_ != 1 && !(r.labels.empty() && unread_views_++ < kUnreadViews)) return;
    cv::Mat img = f.bgr.clone();
    for (const auto& l : r.labels) {
      std::vector<cv::Point> poly;
      for (const auto& c : l.corners_px) poly.emplace_back(cvRound(c.x), cvRound(c.y));
      cv::polylines(img, poly, true, cv::Scalar(255, 160, 0), 3, cv::LINE_AA);
      cv::putText(img, l.payload, poly[0] + cv::Point(0, -8), cv::FONT_HERSHEY_SIMPLEX, 0.7,
                  cv::Scalar(255, 160, 0), 2, cv::LINE_AA);
    }
    // label paper seen but not read, in magenta
    for (const auto& u : r.unread_labels) {
      std::vector<cv::Point> poly;
      for (const auto& c : u.outline_px) poly.emplace_back(cvRound(c.x), cvRound(c.y));
      cv::polylines(img, poly, true, cv::Scalar(255, 0, 255), 2, cv::LINE_AA);
    }
    const std::string text = "t " + fmt(f.t, 1) + " s, pick " + std::to_string(pick) + ", " + f.camera + ": " +
                             std::to_string(r.labels.size()) + " labels read" +
                             (r.unread_labels.empty() ? std::string()
                                                      : ", " + std::to_string(r.unread_labels.size()) +
                                                            " unread (magenta)");
    caption(img, text);
    save(img, f.camera + "_label", text, f.t);
  }

  void save(const cv::Mat& img, const std::string& what, const std::string& text, double t) {
    char name[64];
    std::snprintf(name, sizeof(name), "keyframes/%03d_%s.png", static_cast<int>(keyframes_.size()), what.c_str());
    cv::Mat small;
    const double s = std::min(1.0, 960.0 / img.cols);
    cv::resize(img, small, cv::Size(), s, s, cv::INTER_AREA);
    write_image_atomic((fs::path(out_dir_) / name).string(), small);
    keyframes_.push_back({name, text, t});
  }

  void set_progress(int total, SimClock* clock) {
    total_ = total;
    clock_ = clock;
  }
  void on_released(const cell::PickRecord& rec) override {
    places_.end_carrying(rec.t_released, "release", places());
    ++released_;
    if (options_.progress) options_.progress(released_, total_, clock_ ? clock_->now() : 0.0);
  }

  void on_grasped(const cell::PickRecord& rec) override {
    const GroundTruth truth = compute_ground_truth(world_, scenario_);
    // the parcel a cup sealed on (not always the one whose top face lies under the tool
    // point: a leaning parcel is picked by the face it shows, which may not be the one that
    // faces most up; held-out seed 55, pick 7, read as a wrong label); a jaw's, by the face
    // under the tool point
    const int sealed = sealed_parcel(world_);
    const int p = sealed >= 0 ? sealed : parcel_under(truth, site_pose(world_, "tcp").translation());
    held_[rec.pick] = p;
    places_.start_carrying(p, rec.pick);
    if (p >= 0) label_up_when_picked_[p] = truth.parcels[static_cast<std::size_t>(p)].label_up;
  }
  // whether the parcel's label faced up when it was last picked (none: never picked)
  std::optional<bool> label_up_when_picked(int parcel) const {
    auto it = label_up_when_picked_.find(parcel);
    return it == label_up_when_picked_.end() ? std::nullopt : std::optional<bool>(it->second);
  }

  static std::string key(const Eigen::Vector3d& p) {
    return fmt(p.x(), 6) + "," + fmt(p.y(), 6) + "," + fmt(p.z(), 6);
  }
  const Chosen* chosen(const Eigen::Vector3d& p) const {
    auto it = chosen_.find(key(p));
    return it == chosen_.end() ? nullptr : &it->second;
  }
  int held(int pick) const {
    auto it = held_.find(pick);
    return it == held_.end() ? -1 : it->second;
  }
  const std::vector<Keyframe>& keyframes() const { return keyframes_; }

 private:
  World& world_;
  const Scenario& scenario_;
  std::string out_dir_;
  const EpisodeOptions& options_;
  std::map<std::string, Chosen> chosen_;
  std::map<int, int> held_;
  std::map<int, bool> label_up_when_picked_;
  PlaceLog places_;
  std::vector<Keyframe> keyframes_;
  int calls_ = 0;
  int labels_ = 0;
  static constexpr int kUnreadViews = 4;
  int unread_views_ = 0;
  int released_ = 0, total_ = 0;
  SimClock* clock_ = nullptr;
};

json num_or_null(double v) { return v < 0 ? json(nullptr) : json(v); }

}  // namespace

int expected_bin(const ParcelTruth& p, const Scenario& s, bool read_correctly) {
  int reject = -1;
  for (const Bin& b : s.cell.bins)
    if (b.reject && reject < 0) reject = b.id;
  if (p.label_readable && (p.label_up || read_correctly)) return p.bin_id;
  return reject >= 0 ? reject : p.bin_id;
}

perception::QrParams label_reader(const Scenario& scenario, const std::string& camera) {
  perception::QrParams qp = scenario.perception.settings.qr;
  qp.cameras = {camera};
  // the labels' printed size is the cell's (the scene prints them at parcels.labels.size), so the
  // label reader places them in W at the right distance
  qp.label_size = scenario.parcels.labels.size;
  return qp;
}

cell::CellConfig cell_config(const Scenario& scenario, const World& world) {
  const RobotSpec& rs = world.spec().robot;
  const control::RobotDescription robot = control::load_robot_description(rs.urdf_path);
  const Episode& ep = scenario.episode;
  cell::CellConfig cc;
  for (const Bin& b : scenario.cell.bins) {
    cc.bins.push_back({b.id, Eigen::Vector3d(b.position[0], b.position[1], b.position[2]),
                       Eigen::Vector3d(b.size[0], b.size[1], b.size[2]), b.reject, kBinWall});
  }
  const Table& table = scenario.cell.table;
  cc.table_z = table.top_z;
  cc.table_center = Eigen::Vector2d(table.center[0], table.center[1]);
  cc.table_size = Eigen::Vector2d(table.size[0], table.size[1]);
  const control::Chain chain(robot, rs.flange_link);
  cc.X_WB = world.X_WB(body_id(world, chain.root_link()));
  cc.q_home = Eigen::Map<const Eigen::VectorXd>(rs.home.data(), static_cast<Eigen::Index>(rs.home.size()));
  // the tool point in the flange: the tool's drawing (the "tcp" site of its model)
  cc.X_TE = world.X_WB(body_id(world, rs.flange_link)).inverse() * site_pose(world, "tcp");
  // a jaw must close across the parcel: its yaw is not free, even on a 5-DOF arm (which reaches
  // any top-down pose: the pan, the three pitch joints and the roll)
  cc.full_pose_ik = chain.dof() >= 6 || scenario.robot.tool == ToolKind::kJaw;
  if (scenario.robot.tool == ToolKind::kJaw) {
    cc.jaw_max_width = rs.jaw_max_width;
    cc.jaw_fixed_pad = rs.jaw_fixed_pad;
    cc.jaw_reach = rs.jaw_reach;
    cc.jaw_gap_table = rs.jaw_gap_table;
  }
  // the arm's own capsules, for the cell's self-collision checks (a model without a capsule
  // table is not checked)
  if (control::has_arm_capsules(scenario.robot.model)) {
    cc.self_capsules = control::arm_capsules(chain, scenario.robot.model);
    cc.self_adjacent = control::arm_self_adjacent(scenario.robot.model);
  }
  // the cup must fit on the face, with 5 mm to spare
  cc.min_face = scenario.robot.tool == ToolKind::kSuction ? scenario.robot.suction.cup_diameter + 0.005 : 0.0;
  // (the cup's rim and its pad's corners, for pushes)
  if (scenario.robot.tool == ToolKind::kSuction) cc.tool_radius = scenario.robot.suction.cup_diameter / 2 + 0.005;
  cc.velocity_scale = ep.velocity_scale;
  cc.acceleration_scale = ep.acceleration_scale;
  cc.time_profile = ep.time_profile;
  cc.tool_speed = ep.tool_speed;
  cc.tool_acceleration = ep.tool_acceleration;
  cc.approach_distance = ep.approach_distance;
  cc.clearance = ep.clearance;
  cc.transfer_radius = ep.transfer_radius;
  cc.pile_fill = ep.pile_fill;
  cc.transfer_margin = ep.transfer_margin;
  cc.label_distance = ep.label_distance;
  cc.label_margin = ep.label_margin;
  cc.second_view_tilt = ep.second_view_tilt_deg * M_PI / 180.0;
  cc.second_view_paper = ep.second_view_paper;
  cc.scene_clearance = ep.scene_clearance;
  cc.label_follow = ep.label_follow;
  cc.split_merged_faces = ep.split_merged_faces;
  cc.defer_unread_labels = ep.defer_unread_labels;
  cc.topple_narrow = ep.topple_narrow;
  cc.drop_height = ep.drop_height;
  cc.seal_timeout = ep.seal_timeout;
  cc.release_time = ep.release_time;
  cc.still_velocity = ep.still_velocity;
  cc.still_timeout = ep.still_timeout;
  cc.max_attempts_per_parcel = ep.max_attempts_per_parcel;
  cc.max_picks = ep.max_picks > 0 ? ep.max_picks : 2 * scenario.parcels.count + 5;
  cc.time_budget = ep.time_budget;
  cc.perception_latency = ep.perception_latency;
  cc.planning_latency = ep.planning_latency;
  cc.scan_frames = ep.scan.frames;
  cc.scan_from = Eigen::Vector3d(ep.scan.from[0], ep.scan.from[1], ep.scan.from[2]);
  cc.scan_to = Eigen::Vector3d(ep.scan.to[0], ep.scan.to[1], ep.scan.to[2]);
  cc.scan_settle = ep.scan.settle;
  return cc;
}

EpisodeResult run_episode(const Scenario& scenario_in, const EpisodeOptions& options) {
  const auto t_wall = WallClock::now();
  Scenario scenario = scenario_in;
  if (options.video) scenario.episode.video = *options.video;
  const Episode& ep = scenario.episode;
  EpisodeResult out;
  std::error_code ec;
  fs::create_directories(fs::path(options.out_dir) / "keyframes", ec);
  if (ec || !fs::is_directory(options.out_dir)) {
    throw std::runtime_error(options.out_dir + ": cannot create the output directory (" + ec.message() + ")");
  }
  auto path = [&](const std::string& rel) { return (fs::path(options.out_dir) / rel).string(); };
  write_file_atomic(path("scenario.resolved.yaml"), to_yaml(scenario));
  out.files.push_back("scenario.resolved.yaml");

  // the stack's calibration and perception
  const StackCalibration sc = stack_calibration(scenario, options.out_dir, options.use_cache, false);
  perception::write_calibration(path("calibration.used.yaml"), sc.calibration);
  out.files.push_back("calibration.used.yaml");
  const auto pipeline = perception::make_pipeline(scenario.perception.pipeline, scenario.perception.settings);
  std::string label_camera;
  for (const Camera& c : scenario.cameras)
    if (c.kind == CameraKind::kWrist && label_camera.empty()) label_camera = c.name;
  const perception::QrPipeline qr(label_reader(scenario, label_camera));

  // the world
  World world(build_scene(scenario));
  Settle settings = scenario.parcels.settle;
  settings.cache = settings.cache && options.use_cache;
  const SettleReport settle_report = settle(world, settings, settle_cache_dir());
  Renderer renderer(world, scenario.render);
  const GroundTruth truth0 = compute_ground_truth(world, scenario);

  // the cell as installed
  const RobotSpec& rs = world.spec().robot;
  const control::RobotDescription robot = control::load_robot_description(rs.urdf_path);
  cell::CellConfig cc = cell_config(scenario, world);
  const Table& table = scenario.cell.table;
  cc.label_camera = sc.calibration.camera(label_camera) ? label_camera : "";

  SimClock clock(world);
  SimArm arm(world, clock);
  SimRig rig(world, renderer, scenario.seed);
  Evaluator eval(world, scenario, options.out_dir, options);
  cell::Cell cell(cc, robot, rs.flange_link, *pipeline, qr, sc.calibration, arm, clock, rig);
  std::unique_ptr<perception::Pipeline> fallback;
  if (!scenario.perception.fallback.empty()) {
    fallback = perception::make_pipeline(scenario.perception.fallback, scenario.perception.settings);
    cell.set_fallback(fallback.get());
  }
  eval.set_progress(scenario.parcels.count, &clock);
  cell.set_observer(&eval);

  // video of a fixed camera, rendered every 1/fps simulated seconds
  std::optional<cv::VideoWriter> video;
  int video_hook = -1;
  if (ep.video) {
    // a scenario camera, or ("") a free camera showing the whole cell
    const CameraSpec* vc = nullptr;
    for (const CameraSpec& c : world.spec().cameras)
      if (c.name == ep.video_camera) vc = &c;
    const int w = vc ? std::min(960, vc->width) : 960;
    const int h = vc ? vc->height * w / vc->width : 540;
    video.emplace(path("overview.mp4"), cv::VideoWriter::fourcc('m', 'p', '4', 'v'), ep.video_fps, cv::Size(w, h));
    if (!video->isOpened()) throw std::runtime_error(path("overview.mp4") + ": cannot open the video writer (mp4v)");
    // framed for the default cell's 1.2 m table, closer in proportion for a smaller one
    const double zoom = std::max(table.size[0], table.size[1]) / 1.2;
    const Eigen::Vector3d lookat(table.center[0] - 0.3 * zoom, table.center[1], table.top_z + 0.15 * zoom);
    double next = 0.0;
    video_hook = clock.add_hook([&, vc, w, h, lookat, zoom, next]() mutable {
      if (world.data()->time + 1e-9 < next) return;
      next += 1.0 / ep.video_fps;
      cv::Mat img = vc ? renderer.render(world, *vc, false, 0).bgr
                       : renderer.render_overview(world, lookat, 2.2 * zoom, 145.0, -28.0, w, h);
      if (img.cols != w) cv::resize(img, img, cv::Size(w, h), 0, 0, cv::INTER_AREA);
      caption(img, "t " + fmt(world.data()->time, 1) + " s");
      video->write(img);
    });
  }

  const double sim_t0 = world.data()->time;
  const cell::CellResult cr = cell.run();
  if (video_hook >= 0) clock.remove_hook(video_hook);
  if (video) {
    video->release();
    out.files.push_back("overview.mp4");
  }
  const double sim_time = world.data()->time - sim_t0;
  mj_forward(world.model(), world.data());
  const GroundTruth truth1 = compute_ground_truth(world, scenario);

  // ---- evaluation ------------------------------------------------------------------------
  const int n = static_cast<int>(truth1.parcels.size());
  struct ParcelOutcome {
    std::string outcome, place, reason, label;
    int true_bin = -1, chosen_bin = -1, attempts = 0;
    bool first_try = false;
    double centre_error_mm = -1, cycle = -1, perception = 0, planning = 0, motion = 0, t_picked = -1,
           t_released = -1;
  };
  std::vector<ParcelOutcome> po(n);
  // attribute each attempt to a true parcel: the one the tool held, else the one nearest the
  // chosen grasp point when it was perceived
  std::vector<int> attributed(cr.picks.size(), -1);
  for (std::size_t k = 0; k < cr.picks.size(); ++k) {
    const cell::PickRecord& r = cr.picks[k];
    int p = eval.held(r.pick);
    const auto* ch = eval.chosen(r.detection.grasp.p_WO);
    if (p < 0 && ch) p = ch->parcel;
    if (p < 0) {
      double d = 0;
      p = nearest_parcel(truth0, r.p_W_target, &d);
      if (d > 0.1) p = -1;
    }
    attributed[k] = p;
  }
  // cycles: between consecutive releases
  std::vector<double> cycles, cyc_perc, cyc_plan, cyc_motion;
  double last_release = 0.0;
  auto sum_events = [&](double a, double b, std::initializer_list<const char*> kinds) {
    double s = 0;
    for (const auto& e : cr.events) {
      if (e.t < a - 1e-9 || e.t >= b - 1e-9) continue;
      for (const char* k : kinds)
        if (e.kind == k) s += e.duration;
    }
    return s;
  };
  int labels_read = 0, labels_wrong = 0, picks_attempted = 0, picks_succeeded = 0;
  std::vector<double> centre_mm;
  for (std::size_t k = 0; k < cr.picks.size(); ++k) {
    const cell::PickRecord& r = cr.picks[k];
    const int p = attributed[k];
    // (a pick not planned, or one that waited for its label untouched, is no grasp tried)
    const bool tried = r.outcome != "unreachable" && r.outcome != "deferred";
    if (tried || r.t_grasped >= 0) ++picks_attempted;
    if (r.t_grasped >= 0) ++picks_succeeded;
    if (p >= 0) {
      ParcelOutcome& o = po[p];
      if (tried) {
        ++o.attempts;
        if (o.attempts == 1) o.first_try = r.t_grasped >= 0 && eval.held(r.pick) == p;
      }
      if (r.label) {
        o.label = *r.label;
        ++labels_read;
        const auto bin = perception::destination_bin(*r.label);
        if (!bin || *bin != truth1.parcels[p].bin_id || r.label->find(truth1.parcels[p].id) == std::string::npos)
          ++labels_wrong;
      }
      if (r.bin >= 0) o.chosen_bin = r.bin;
      const auto* ch = eval.chosen(r.detection.grasp.p_WO);
      if (ch && ch->parcel == p && r.outcome != "unreachable") {
        o.centre_error_mm = 1e3 * ch->centre_error;
      }
      if (r.t_grasped >= 0) o.t_picked = r.t_grasped;
      if (!r.reason.empty()) o.reason = r.outcome + ": " + r.reason;
    }
    if (r.t_released >= 0 && r.outcome == "sorted") {
      const double c = r.t_released - last_release;
      const double perc = sum_events(last_release, r.t_released, {"perceive", "read_label"});
      const double plan = sum_events(last_release, r.t_released, {"plan"});
      cycles.push_back(c);
      cyc_perc.push_back(perc);
      cyc_plan.push_back(plan);
      cyc_motion.push_back(c - perc - plan);
      if (p >= 0) {
        po[p].cycle = c;
        po[p].perception = perc;
        po[p].planning = plan;
        po[p].motion = c - perc - plan;
        po[p].t_released = r.t_released;
      }
      last_release = r.t_released;
    }
  }
  EpisodeSummary& s = out.summary;
  int first_try = 0, attempted_parcels = 0;
  for (int i = 0; i < n; ++i) {
    const ParcelTruth& t = truth1.parcels[i];
    ParcelOutcome& o = po[i];
    ParcelTruth as_picked = t;
    if (const auto up = eval.label_up_when_picked(i)) as_picked.label_up = *up;
    o.true_bin = expected_bin(as_picked, scenario, !o.label.empty() && o.label == t.payload);
    int bin = -1;
    o.place = place_of(t, scenario, &bin);
    // off the table before the cell began (the scene's settle bounced it off): not the task's
    int bin0 = -1;
    const std::string start = place_of(truth0.parcels[i], scenario, &bin0);
    if (start != "table" && o.attempts == 0) {
      o.outcome = "off_table";
      o.reason = "on the " + start + " when the episode began (the scene's settle left it there): not part of the task";
      ++s.off_table;
      continue;
    }
    if (bin >= 0) {
      o.outcome = bin == o.true_bin ? "sorted" : "mis_sorted";
    } else if (o.place == "table") {
      o.outcome = "left";
      if (o.reason.empty()) o.reason = o.attempts ? "attempted, still on the table" : "not picked (" + cr.stop_reason + ")";
    } else {
      o.outcome = "dropped";
      if (o.reason.empty()) o.reason = "on the " + o.place;
    }
    // what moved it last, when the tool did not carry it (a knock, a bounce out of a bin)
    if (o.outcome != "sorted" && !eval.moves(i).empty()) {
      const auto& m = eval.moves(i).back();
      o.reason += std::string(o.reason.empty() ? "" : "; ") + "moved from the " + m.from + " to the " + m.to +
                  (m.pick >= 0 ? " during pick " + std::to_string(m.pick) + "'s " + m.during : " during " + m.during) +
                  " (by " + fmt(m.t, 1) + " s)";
    }
    if (o.outcome == "sorted") {
      ++s.sorted;
      o.reason.clear();
    }
    if (o.outcome == "mis_sorted") ++s.mis_sorted;
    if (o.outcome == "dropped") ++s.dropped;
    if (o.outcome == "left") {
      ++s.left;
      out.left_reasons.push_back(t.id + ": " + o.reason);
    }
    if (o.attempts > 0) {
      ++attempted_parcels;
      if (o.first_try) ++first_try;
    }
    if (o.centre_error_mm >= 0) centre_mm.push_back(o.centre_error_mm);
  }
  s.parcels_total = n - s.off_table;
  s.sorted_fraction = s.parcels_total ? static_cast<double>(s.sorted) / s.parcels_total : 1.0;
  s.picks_attempted = picks_attempted;
  s.picks_succeeded = picks_succeeded;
  s.first_try_success_rate = attempted_parcels ? static_cast<double>(first_try) / attempted_parcels : 0.0;
  s.pick_success_rate = picks_attempted ? static_cast<double>(picks_succeeded) / picks_attempted : 0.0;
  const Stats cycle = summarize(cycles);
  s.cycle_mean_s = cycle.mean;
  s.cycle_p95_s = cycle.p95;
  s.cycle_perception_mean_s = summarize(cyc_perc).mean;
  s.cycle_planning_mean_s = summarize(cyc_plan).mean;
  s.cycle_motion_mean_s = summarize(cyc_motion).mean;
  s.picks_per_hour = s.cycle_mean_s > 0 ? 3600.0 / s.cycle_mean_s : 0.0;
  s.sim_time_s = sim_time;
  s.perception_calls = cr.perception_calls;
  s.perception_wall_ms_mean = cr.perception_calls ? cr.perception_wall_ms / cr.perception_calls : 0.0;
  const int plans = static_cast<int>(std::count_if(cr.events.begin(), cr.events.end(),
                                                   [](const cell::CellEvent& e) { return e.kind == "plan"; }));
  s.planning_wall_ms_mean = plans ? cr.planning_wall_ms / plans : 0.0;
  // the evaluator's statistics, as perception.json gives them (-1: none measured)
  const Stats centre = summarize(centre_mm);
  s.centre_error_median_mm = centre.n ? centre.median : -1.0;
  s.centre_error_p95_mm = centre.n ? centre.p95 : -1.0;
  s.labels_read = labels_read;
  s.labels_wrong = labels_wrong;
  out.stop_reason = cr.stop_reason;
  out.message = cr.message;

  // final keyframe: the table at the end
  if (ep.keyframes) {
    for (const CameraSpec& c : world.spec().cameras) {
      if (c.kind != CameraKind::kFixed) continue;
      cv::Mat img = renderer.render(world, c, false, 0).bgr.clone();
      const std::string text = "end, t " + fmt(sim_time, 1) + " s: " + std::to_string(s.sorted) + "/" +
                               std::to_string(n) + " sorted, " + std::to_string(s.left) + " left";
      caption(img, text);
      eval.save(img, c.name + "_end", text, sim_time);
      break;
    }
  }
  s.wall_time_s = seconds_since(t_wall);
  s.real_time_factor = s.wall_time_s > 0 ? sim_time / s.wall_time_s : 0.0;

  // ---- expectations ------------------------------------------------------------------------
  const Expect& ex = scenario.expect;
  auto check = [&](const char* name, bool set, const std::string& limit, const std::string& value, bool ok) {
    if (set) out.expect.push_back({name, limit, value, ok});
  };
  const std::string na = "none measured";
  if (ex.min_sorted_fraction)
    check("min_sorted_fraction", true, fmt(*ex.min_sorted_fraction), fmt(s.sorted_fraction),
          s.sorted_fraction >= *ex.min_sorted_fraction - 1e-12);
  if (ex.max_mis_sorted)
    check("max_mis_sorted", true, std::to_string(*ex.max_mis_sorted), std::to_string(s.mis_sorted),
          s.mis_sorted <= *ex.max_mis_sorted);
  if (ex.max_dropped)
    check("max_dropped", true, std::to_string(*ex.max_dropped), std::to_string(s.dropped), s.dropped <= *ex.max_dropped);
  if (ex.max_left) check("max_left", true, std::to_string(*ex.max_left), std::to_string(s.left), s.left <= *ex.max_left);
  if (ex.min_sorted)
    check("min_sorted", true, std::to_string(*ex.min_sorted), std::to_string(s.sorted), s.sorted >= *ex.min_sorted);
  if (ex.min_first_try_rate)
    check("min_first_try_rate", true, fmt(*ex.min_first_try_rate), fmt(s.first_try_success_rate),
          s.first_try_success_rate >= *ex.min_first_try_rate - 1e-12);
  if (ex.max_mean_cycle_s)
    check("max_mean_cycle_s", true, fmt(*ex.max_mean_cycle_s), cycles.empty() ? na : fmt(s.cycle_mean_s),
          !cycles.empty() && s.cycle_mean_s <= *ex.max_mean_cycle_s);
  if (ex.max_centre_error_mm)
    check("max_centre_error_mm", true, fmt(*ex.max_centre_error_mm),
          centre_mm.empty() ? na : fmt(s.centre_error_median_mm),
          !centre_mm.empty() && s.centre_error_median_mm <= *ex.max_centre_error_mm);
  if (ex.max_wall_s)
    check("max_wall_s", true, fmt(*ex.max_wall_s, 1), fmt(s.wall_time_s, 1), s.wall_time_s <= *ex.max_wall_s);
  if (ex.stop_reason) check("stop_reason", true, *ex.stop_reason, cr.stop_reason, cr.stop_reason == *ex.stop_reason);
  out.passed = cr.stop_reason != "driver_fault" || (ex.stop_reason && *ex.stop_reason == "driver_fault");
  for (const auto& c : out.expect) out.passed = out.passed && c.passed;

  // ---- report.json ---------------------------------------------------------------------------
  json parcels = json::array();
  for (int i = 0; i < n; ++i) {
    const ParcelOutcome& o = po[i];
    parcels.push_back({{"id", truth1.parcels[i].id},
                       {"index", i},
                       {"true_bin", o.true_bin},
                       {"outcome", o.outcome},
                       {"final_place", o.place},
                       {"reason", o.reason},
                       {"attempts", o.attempts},
                       {"label", o.label.empty() ? json(nullptr) : json(o.label)},
                       {"chosen_bin", o.chosen_bin >= 0 ? json(o.chosen_bin) : json(nullptr)},
                       {"cycle_s", num_or_null(o.cycle)},
                       {"perception_s", o.cycle >= 0 ? json(o.perception) : json(nullptr)},
                       {"planning_s", o.cycle >= 0 ? json(o.planning) : json(nullptr)},
                       {"motion_s", o.cycle >= 0 ? json(o.motion) : json(nullptr)},
                       {"centre_error_mm", num_or_null(o.centre_error_mm)},
                       {"t_picked", num_or_null(o.t_picked)},
                       {"t_released", num_or_null(o.t_released)},
                       {"moves", [&] {
                          json moves = json::array();
                          for (const auto& m : eval.moves(i))
                            moves.push_back({{"t", m.t}, {"during", m.during}, {"pick", m.pick}, {"from", m.from}, {"to", m.to}});
                          return moves;
                        }()}});
  }
  json events = json::array();
  for (const auto& e : cr.events) {
    std::string who;
    for (std::size_t k = 0; k < cr.picks.size(); ++k)
      if (cr.picks[k].pick == e.pick && attributed[k] >= 0) who = truth1.parcels[attributed[k]].id;
    events.push_back({{"t", e.t}, {"duration", e.duration}, {"kind", e.kind}, {"parcel", who},
                      {"pick", e.pick}, {"detail", e.detail}});
  }
  json expect = json::array();
  for (const auto& c : out.expect)
    expect.push_back({{"name", c.name}, {"limit", c.limit}, {"value", c.value}, {"passed", c.passed}});
  json keyframes = json::array();
  for (const auto& k : eval.keyframes()) {
    keyframes.push_back({{"file", k.file}, {"t", k.t}, {"caption", k.caption}});
    out.files.push_back(k.file);
  }
  out.files.push_back("report.json");
  out.files.push_back("junit.xml");
  if (options.html) out.files.push_back("report.html");
  const json report = {
      {"schema", "twinpick.episode/1"},
      {"scenario",
       {{"name", scenario.name},
        {"seed", scenario.seed},
        {"file", scenario.source.file},
        {"fingerprint", hex64(fingerprint(scenario))},
        {"pipeline", scenario.perception.pipeline},
        {"robot", scenario.robot.model},
        {"tool", to_string(scenario.robot.tool)},
        {"calibration", sc.source}}},
      {"result", {{"passed", out.passed}, {"stop_reason", cr.stop_reason}, {"message", cr.message}}},
      {"summary",
       {{"parcels_total", s.parcels_total},
        {"parcels_off_table", s.off_table},
        {"sorted", s.sorted},
        {"mis_sorted", s.mis_sorted},
        {"dropped", s.dropped},
        {"left", s.left},
        {"sorted_fraction", s.sorted_fraction},
        {"picks_attempted", s.picks_attempted},
        {"picks_succeeded", s.picks_succeeded},
        {"first_try_success_rate", s.first_try_success_rate},
        {"pick_success_rate", s.pick_success_rate},
        {"cycle_mean_s", s.cycle_mean_s},
        {"cycle_p95_s", s.cycle_p95_s},
        {"cycle_perception_mean_s", s.cycle_perception_mean_s},
        {"cycle_planning_mean_s", s.cycle_planning_mean_s},
        {"cycle_motion_mean_s", s.cycle_motion_mean_s},
        {"picks_per_hour", s.picks_per_hour},
        {"sim_time_s", s.sim_time_s},
        {"wall_time_s", s.wall_time_s},
        {"real_time_factor", s.real_time_factor},
        {"perception_calls", s.perception_calls},
        {"perception_wall_ms_mean", s.perception_wall_ms_mean},
        {"planning_wall_ms_mean", s.planning_wall_ms_mean},
        {"centre_error_median_mm", num_or_null(s.centre_error_median_mm)},
        {"centre_error_p95_mm", num_or_null(s.centre_error_p95_mm)},
        {"labels_read", s.labels_read},
        {"labels_wrong", s.labels_wrong}}},
      {"settle", {{"converged", settle_report.converged}, {"sim_time", settle_report.sim_time},
                  {"from_cache", settle_report.from_cache}}},
      {"parcels", parcels},
      {"events", events},
      {"expect", expect},
      {"keyframes", keyframes},
      {"video", video ? "overview.mp4" : ""},
      {"files", out.files}};
  const std::string report_text = report.dump(2) + "\n";

  // ---- junit.xml: a testcase per parcel and per expectation -------------------------------
  std::ostringstream x;
  int failures = 0;
  int skipped = 0;
  for (int i = 0; i < n; ++i) {
    failures += po[i].outcome != "sorted" && po[i].outcome != "off_table";
    skipped += po[i].outcome == "off_table";
  }
  for (const auto& c : out.expect) failures += !c.passed;
  x << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  x << "<testsuites>\n<testsuite name=\"" << xml_escape("twinpick." + scenario.name) << "\" tests=\""
    << n + out.expect.size() << "\" failures=\"" << failures << "\" skipped=\"" << skipped << "\" time=\""
    << fmt(s.wall_time_s) << "\">\n";
  for (int i = 0; i < n; ++i) {
    const ParcelOutcome& o = po[i];
    x << "  <testcase classname=\"" << xml_escape(scenario.name + ".parcels") << "\" name=\""
      << xml_escape(truth1.parcels[i].id) << "\" time=\"" << fmt(std::max(0.0, o.cycle)) << "\">";
    if (o.outcome == "off_table") {
      x << "\n    <skipped message=\"" << xml_escape(o.reason) << "\"/>\n  ";
    } else if (o.outcome != "sorted") {
      x << "\n    <failure message=\"" << xml_escape(o.outcome + ": " + o.reason) << "\">"
        << xml_escape(truth1.parcels[i].id + " expected in bin " + std::to_string(o.true_bin) + ", is on/in " +
                      o.place + (o.reason.empty() ? "" : " (" + o.reason + ")"))
        << "</failure>\n  ";
    }
    x << "</testcase>\n";
  }
  for (const auto& c : out.expect) {
    x << "  <testcase classname=\"" << xml_escape(scenario.name + ".expect") << "\" name=\"" << xml_escape(c.name)
      << "\">";
    if (!c.passed) {
      x << "\n    <failure message=\"" << xml_escape(c.name + ": " + c.value + " against " + c.limit)
        << "\"/>\n  ";
    }
    x << "</testcase>\n";
  }
  x << "</testsuite>\n</testsuites>\n";
  write_file_atomic(path("junit.xml"), x.str());
  write_file_atomic(path("report.json"), report_text);
  if (options.html) write_report_html(options.out_dir);
  return out;
}

}  // namespace twinpick::sim
