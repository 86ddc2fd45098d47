#include "sim/motion_stereo_experiment.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <stdexcept>

#include "sim/renderer.h"
#include "sim/rng.h"
#include "sim/scene.h"
#include "sim/world.h"

namespace twinpick::sim {
namespace {

constexpr char kCamera[] = "motion";
constexpr double kPi = 3.14159265358979323846;

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// The bench: the default cell with one textured cylinder (no label, no tape) at the table centre
// and one downward-looking fixed camera whose position is rewritten between renders.
Scenario bench_scenario(const MotionStereoExperimentOptions& o) {
  Scenario s = default_scenario();
  s.name = "motion_stereo_bench";
  s.description = "Song 2024, Table 2: motion-stereo ranging of a cylinder";
  s.seed = o.seed;
  Parcels& p = s.parcels;
  p.count = 1;
  p.size.x = {o.diameter, o.diameter};
  p.size.y = {o.diameter, o.diameter};
  p.size.z = {o.height, o.height};
  p.shapes.box = 0.0;
  p.shapes.cylinder = 1.0;
  p.labels.mode = LabelMode::kNone;
  p.appearance.tape = false;
  p.settle.cache = false;
  const double cx = s.cell.table.center[0], cy = s.cell.table.center[1];
  p.drop.region.x = {cx, cx};
  p.drop.region.y = {cy, cy};
  p.drop.tilt_max_deg = 0.0;
  Camera cam;
  cam.name = kCamera;
  cam.kind = CameraKind::kFixed;
  cam.pose.position = {cx, cy, s.cell.table.top_z + o.height + 0.15};
  cam.pose.rpy = {kPi, 0.0, 0.0};  // z_C = -z_W (looking down), x_C = x_W: moves along image x
  cam.width = o.width;
  cam.height = o.height_px;
  cam.fovy = o.fovy_deg;
  cam.noise_sigma = o.noise_sigma;
  s.cameras = {cam};
  s.render = o.render;
  return s;
}

MotionStereoMethodRow score(const perception::MotionStereoMeasurement& m, double distance,
                            double diameter, double ms) {
  MotionStereoMethodRow r;
  r.ok = m.ok;
  r.flags = m.flags;
  r.ms = ms;
  for (const auto& pp : m.pairs)
    if (pp.disparity > 0.0) ++r.pairs;
  if (!m.ok) return r;
  r.distance_mm = m.range * 1e3;
  r.distance_error_pct = std::abs(m.range - distance) / distance * 100.0;
  r.diameter_mm = m.diameter * 1e3;
  r.diameter_error_pct = std::abs(m.diameter - diameter) / diameter * 100.0;
  r.d_m_px = m.d_m;
  return r;
}

}  // namespace

const std::vector<PaperMotionStereoRow>& paper_motion_stereo_table() {
  // Song 2024, Table 2 "Measurement results under different ZCs", as printed
  static const std::vector<PaperMotionStereoRow> table = {
      {100, 90.55, 9.45, 60, 58.65, 2.25},  {110, 98.48, 10.45, 60, 57.49, 4.21},
      {120, 113.66, 5.28, 60, 58.48, 2.56}, {130, 122.55, 5.52, 60, 57.85, 3.56},
      {140, 122.84, 5.52, 60, 59.23, 1.52}, {150, 153.22, 1.66, 60, 60.58, 1.85},
      {160, 163.89, 2.45, 60, 57.86, 4.23}, {170, 187.52, 5.21, 60, 58.25, 2.89},
      {180, 188.31, 5.12, 60, 58.21, 2.99}, {190, 198.45, 4.85, 60, 59.87, 0.45},
  };
  return table;
}

double MotionStereoReport::max_distance_error_pct(int method) const {
  double worst = 0.0;
  for (const auto& r : rows) {
    const auto& m = r.methods.at(method);
    if (!m.ok) return std::numeric_limits<double>::infinity();
    worst = std::max(worst, m.distance_error_pct);
  }
  return worst;
}

double MotionStereoReport::max_diameter_error_pct(int method) const {
  double worst = 0.0;
  for (const auto& r : rows) {
    const auto& m = r.methods.at(method);
    if (!m.ok) return std::numeric_limits<double>::infinity();
    worst = std::max(worst, m.diameter_error_pct);
  }
  return worst;
}

MotionStereoReport run_motion_stereo_experiment(const MotionStereoExperimentOptions& options) {
  MotionStereoReport report;
  report.options = options;
  MotionStereoExperimentOptions& o = report.options;
  if (o.distances.empty())
    for (int k = 0; k < 10; ++k) o.distances.push_back(0.10 + 0.01 * k);
  if (o.frames < 2) throw std::invalid_argument("motion-stereo experiment: frames must be >= 2");
  if (!(o.travel > 0.0))
    throw std::invalid_argument("motion-stereo experiment: travel must be > 0");
  if (o.width < 16 || o.height_px < 16 || !(o.fovy_deg > 0.0 && o.fovy_deg < 160.0))
    throw std::invalid_argument("motion-stereo experiment: bad image size or fovy");
  for (double d : o.distances)
    if (!(d > 0.0)) throw std::invalid_argument("motion-stereo experiment: distances must be > 0");

  const Scenario scenario = bench_scenario(o);
  SceneSpec scene = build_scene(scenario);
  // a round workpiece: MuJoCo draws cylinders as prisms (28 sides by default, whose flats lie
  // 0.6 % inside the circle); 256 sides bring that to 0.008 %
  const std::size_t quality = scene.mjcf.find("<quality ");
  if (quality == std::string::npos) throw std::logic_error("scene without <quality>");
  scene.mjcf.insert(quality + 9, "numslices=\"256\" ");
  World world(std::move(scene));
  mjModel* m = world.model();
  mjData* d = world.data();
  // the workpiece at rest on the table, axis vertical (no settling needed)
  const int q = world.parcel_qpos(0);
  const double top_z = scenario.cell.table.top_z;
  d->qpos[q + 0] = scenario.cell.table.center[0];
  d->qpos[q + 1] = scenario.cell.table.center[1];
  d->qpos[q + 2] = top_z + o.height / 2;
  d->qpos[q + 3] = 1.0;
  d->qpos[q + 4] = d->qpos[q + 5] = d->qpos[q + 6] = 0.0;
  mj_forward(m, d);
  const Eigen::Vector3d p_W_top = world.X_WP(0) * Eigen::Vector3d(0, 0, o.height / 2);

  Renderer renderer(world, scenario.render);
  report.backend = renderer.backend_description();
  const CameraSpec& spec = world.spec().cameras.at(0);
  report.camera = Renderer::camera_model(spec);
  const int cam = world.camera_id(kCamera);

  report.methods = {"faithful (BM)"};
  std::vector<perception::MotionStereoPipeline> pipelines = {
      perception::MotionStereoPipeline(o.faithful)};
  if (o.faithful_sgbm) {
    perception::MotionStereoParams sgbm = o.faithful;
    sgbm.matcher = perception::DisparityMatcher::kSemiGlobal;
    report.methods.push_back("faithful (SGBM)");
    pipelines.emplace_back(sgbm);
  }
  report.methods.push_back("improved");
  pipelines.emplace_back(o.improved);
  if (!o.image_dir.empty()) std::filesystem::create_directories(o.image_dir);

  Rng pose_rng = Rng(o.seed).fork(17);
  std::uint64_t noise_seed = o.seed * 1000003ull;
  for (double distance : o.distances) {
    MotionStereoRow row;
    row.distance_mm = distance * 1e3;
    row.diameter_mm = o.diameter * 1e3;
    for (const auto& pr : paper_motion_stereo_table()) {
      if (std::abs(pr.distance_mm - row.distance_mm) < 1e-6) {
        row.has_paper = true;
        row.paper = pr;
      }
    }
    perception::PerceptionInput input;
    input.table_z = top_z;
    for (int k = 0; k < o.frames; ++k) {
      // evenly spaced along x, centred over the workpiece
      const double s = -o.travel / 2 + o.travel * k / (o.frames - 1);
      const Eigen::Vector3d p_WC = p_W_top + Eigen::Vector3d(s, 0.0, distance);
      for (int i = 0; i < 3; ++i) m->cam_pos[3 * cam + i] = p_WC[i];  // parent is the world body
      mj_forward(m, d);
      const auto t0 = std::chrono::steady_clock::now();
      const RenderedView view = renderer.render(world, spec, false, noise_seed++);
      report.render_ms += ms_since(t0);
      perception::Frame f;
      f.camera = perception::MotionStereoParams().camera;
      f.t = k;
      f.bgr = view.bgr;
      f.model = view.model;
      f.X_WC = view.X_WC;
      // the pose the arm would report (FK + hand-eye), with an optional position error
      if (o.pose_noise > 0.0)
        f.X_WC.translation() +=
            o.pose_noise * Eigen::Vector3d(pose_rng.normal(), pose_rng.normal(), pose_rng.normal());
      if (!o.image_dir.empty()) {
        std::ostringstream name;
        name << o.image_dir << "/d" << std::lround(distance * 1e3) << "_k" << k << ".png";
        cv::imwrite(name.str(), view.bgr);
      }
      input.frames.push_back(std::move(f));
    }
    for (std::size_t i = 0; i < pipelines.size(); ++i) {
      perception::MotionStereoParams params = pipelines[i].params();
      params.camera = input.frames.front().camera;
      const perception::MotionStereoPipeline pipeline(params);
      const auto t0 = std::chrono::steady_clock::now();
      const auto meas = pipeline.measure(input);
      row.methods.push_back(score(meas, distance, o.diameter, ms_since(t0)));
    }
    report.rows.push_back(std::move(row));
  }
  return report;
}

std::string motion_stereo_table_markdown(const MotionStereoReport& r) {
  const auto& o = r.options;
  std::ostringstream s;
  s << std::fixed;
  s << "### Motion-stereo ranging (Song 2024, Table 2)\n\n";
  s << "Workpiece: cylinder " << std::setprecision(0) << o.diameter * 1e3 << " mm x "
    << o.height * 1e3 << " mm. Camera: " << o.width << "x" << o.height_px << ", fovy "
    << std::setprecision(1) << o.fovy_deg << " deg (fx = " << r.camera.K(0, 0)
    << " px), looking straight down, moved " << std::setprecision(0) << o.travel * 1e3
    << " mm along a straight line centred over the workpiece, " << o.frames
    << " frames, pixel noise sigma " << std::setprecision(1) << o.noise_sigma << ", pose noise "
    << std::setprecision(2) << o.pose_noise * 1e3 << " mm, seed " << o.seed
    << ". Distance: camera centre to the top face. Each cell: measured value (relative error "
       "%).\n\n";
  s << "| distance mm | paper z | paper D |";
  for (const auto& name : r.methods) s << " " << name << " z | " << name << " D |";
  s << "\n|---:|---:|---:|";
  for (std::size_t i = 0; i < r.methods.size(); ++i) s << "---:|---:|";
  s << "\n";
  bool paper_inconsistent = false;
  for (const auto& row : r.rows) {
    s << "| " << std::setprecision(0) << row.distance_mm << " | ";
    if (row.has_paper) {
      const auto& p = row.paper;
      const double z_err = std::abs(p.calc_distance_mm - p.distance_mm) / p.distance_mm * 100;
      const double d_err = std::abs(p.calc_diameter_mm - p.diameter_mm) / p.diameter_mm * 100;
      const bool bad_z = std::abs(z_err - p.distance_error_pct) > 0.1;
      const bool bad_d = std::abs(d_err - p.diameter_error_pct) > 0.1;
      paper_inconsistent = paper_inconsistent || bad_z || bad_d;
      s << std::setprecision(2) << p.calc_distance_mm << " (" << p.distance_error_pct
        << (bad_z ? "*" : "") << ") | " << p.calc_diameter_mm << " (" << p.diameter_error_pct
        << (bad_d ? "*" : "") << ") |";
    } else {
      s << "– | – |";
    }
    for (const auto& m : row.methods) {
      if (!m.ok) {
        std::string why;
        for (const auto& f : m.flags) why += (why.empty() ? "" : ", ") + f;
        s << " failed: " << why << " | – |";
        continue;
      }
      s << std::setprecision(2) << " " << m.distance_mm << " (" << m.distance_error_pct << ") | "
        << m.diameter_mm << " (" << m.diameter_error_pct << ") |";
    }
    s << "\n";
  }
  s << "| **max error %** | ";
  {
    double z = 0, dd = 0;
    for (const auto& row : r.rows)
      if (row.has_paper) {
        z = std::max(z, row.paper.distance_error_pct);
        dd = std::max(dd, row.paper.diameter_error_pct);
      }
    s << std::setprecision(2) << z << " | " << dd << " |";
  }
  for (std::size_t i = 0; i < r.methods.size(); ++i) {
    s << std::setprecision(2) << " " << r.max_distance_error_pct(static_cast<int>(i)) << " | "
      << r.max_diameter_error_pct(static_cast<int>(i)) << " |";
  }
  s << "\n\n";
  s << "Faithful: consecutive pairs (b = " << std::setprecision(1)
    << o.travel * 1e3 / (o.frames - 1)
    << " mm), each rectified from the known poses, dense disparity over a crop around the "
       "workpiece, median over its binarised mask, parallaxes averaged (d_m), z = f*b/d_m; "
       "diameter = enclosing-circle diameter in the first frame * z / f. Improved: every pair "
       "(baselines up to "
    << std::setprecision(0) << o.travel * 1e3
    << " mm), the top face as one template correlated along the epipolar line with a sub-pixel "
       "peak, a least-squares fit of d = f*b/z over the pairs; diameter from a circle fitted to "
       "sub-pixel edges in the frame most nearly above the workpiece, away from the side wall.\n";
  if (paper_inconsistent) {
    s << "\n\\* the paper's printed relative error does not match its own measured value "
         "(|calc - actual| / actual differs by more than 0.1 %).\n";
  }
  s << "\nRendering: " << r.backend << ", " << std::setprecision(0) << r.render_ms << " ms for "
    << r.rows.size() * o.frames << " frames.\n";
  return s.str();
}

}  // namespace twinpick::sim
