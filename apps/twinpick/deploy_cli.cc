#include "apps/twinpick/deploy_cli.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>

#include "apps/twinpick/exit_codes.h"
#include "control/cell/cell.h"
#include "control/chain.h"
#include "control/control_loop.h"
#include "control/robot_description.h"
#include "hardware/servo_bus_arm.h"
#include "hardware/servo_calibration.h"
#include "hardware/video_camera.h"
#include "perception/calibration.h"
#include "perception/pipelines.h"
#include "perception/qr.h"
#include "sim/episode.h"
#include "sim/render_job.h"
#include "sim/scenario.h"
#include "sim/scene.h"
#include "sim/world.h"

namespace twinpick::apps {
namespace {

namespace fs = std::filesystem;

struct DeployArgs {
  std::string config;
  std::string out;
  bool quiet = false;
};

// the deploy file, resolved (paths relative to the file)
struct DeployConfig {
  std::string scenario;
  std::string calibration;
  std::string servo_calibration;
  std::string port;
  int baud = 1000000;
  double period = 0.01;                        // s, control period on the bus
  // rad/s, the driver's goal step limit; 0: just above the fastest joint speed the cell plans
  // (a lower limit slows the cell's plans to it, so that the arm keeps up with them)
  double max_velocity = 0.0;
  std::map<std::string, std::string> cameras;  // name -> source
  double camera_timeout = 2.0;
  std::string out = "out/deploy";
  double time_budget = 0.0;  // s; 0 = the scenario's episode.time_budget
};

[[noreturn]] void bad(const std::string& file, const std::string& key, const std::string& what) {
  throw std::invalid_argument(file + ": " + key + ": " + what);
}

DeployConfig load_deploy(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw std::invalid_argument(path + ": cannot read the deploy file (missing or unreadable)");
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(path + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  if (!root.IsMap())
    bad(path, "(top)", "expected a mapping of scenario, calibration, servos, cameras");
  const fs::path dir = fs::path(path).parent_path();
  auto rel = [&](const std::string& p) {
    return fs::path(p).is_absolute() || p.empty() ? p : (dir / p).string();
  };
  auto str = [&](const YAML::Node& n, const std::string& key) {
    if (!n.IsScalar()) bad(path, key, "expected a string");
    return n.as<std::string>();
  };
  auto num = [&](const YAML::Node& n, const std::string& key) {
    try {
      return n.as<double>();
    } catch (const YAML::Exception&) {
      bad(path, key, "expected a number");
    }
  };
  DeployConfig c;
  const std::set<std::string> top = {"scenario", "calibration", "servos",        "cameras",
                                     "out",      "time_budget", "camera_timeout"};
  for (const auto& kv : root) {
    const std::string key = kv.first.as<std::string>();
    if (!top.count(key))
      bad(path, key,
          "unknown key (expected one of scenario, calibration, servos, cameras, out, time_budget, "
          "camera_timeout)");
  }
  if (!root["scenario"]) bad(path, "scenario", "missing: the scenario whose cell is deployed");
  c.scenario = rel(str(root["scenario"], "scenario"));
  if (!root["calibration"])
    bad(path, "calibration", "missing: the rig calibration (twinpick calibrate)");
  c.calibration = rel(str(root["calibration"], "calibration"));
  if (root["out"]) c.out = rel(str(root["out"], "out"));
  if (root["time_budget"]) c.time_budget = num(root["time_budget"], "time_budget");
  if (root["camera_timeout"]) c.camera_timeout = num(root["camera_timeout"], "camera_timeout");
  const YAML::Node s = root["servos"];
  if (!s || !s.IsMap()) bad(path, "servos", "missing: {calibration, port, baud, period}");
  const std::set<std::string> skeys = {"calibration", "port", "baud", "period", "max_velocity"};
  for (const auto& kv : s) {
    const std::string key = kv.first.as<std::string>();
    if (!skeys.count(key))
      bad(path, "servos." + key,
          "unknown key (expected calibration, port, baud, period, max_velocity)");
  }
  if (!s["calibration"])
    bad(path, "servos.calibration", "missing: the servo calibration (twinpick calibrate-servos)");
  c.servo_calibration = rel(str(s["calibration"], "servos.calibration"));
  if (!s["port"]) bad(path, "servos.port", "missing: the serial device (e.g. /dev/ttyACM0)");
  c.port = str(s["port"], "servos.port");
  if (s["baud"]) c.baud = static_cast<int>(num(s["baud"], "servos.baud"));
  if (s["period"]) c.period = num(s["period"], "servos.period");
  if (s["max_velocity"]) c.max_velocity = num(s["max_velocity"], "servos.max_velocity");
  if (c.period <= 0 || c.period > 0.1) bad(path, "servos.period", "must be in (0, 0.1] s");
  const YAML::Node cams = root["cameras"];
  if (!cams || !cams.IsMap() || cams.size() == 0)
    bad(path, "cameras",
        "missing: camera name -> source (a V4L2 index or device, a video file, an "
        "http://.../NAME.mjpg URL)");
  for (const auto& kv : cams) {
    const std::string name = kv.first.as<std::string>();
    c.cameras[name] = str(kv.second, "cameras." + name);
  }
  return c;
}

// the scenario's cameras, grabbed from their sources
class DeployRig : public cell::CameraRig {
 public:
  cv::Mat capture(const std::string& camera) override {
    const auto it = cameras.find(camera);
    if (it == cameras.end())
      throw std::runtime_error("camera '" + camera +
                               "' has no source in the deploy file's cameras:");
    return it->second->capture().bgr;
  }
  std::map<std::string, std::unique_ptr<hardware::VideoCamera>> cameras;
};

class Log : public cell::CellObserver {
 public:
  explicit Log(bool quiet) : quiet_(quiet) {}
  void on_event(const cell::CellEvent& e) override {
    if (quiet_) return;
    std::printf("  %s\n", cell::to_string(e).c_str());
    std::fflush(stdout);
  }

 private:
  bool quiet_;
};

nlohmann::json report_of(const cell::CellResult& r, const DeployConfig& c) {
  using nlohmann::json;
  json j;
  j["stop_reason"] = r.stop_reason;
  j["message"] = r.message;
  j["duration_s"] = r.duration;
  j["perception_calls"] = r.perception_calls;
  j["scenario"] = c.scenario;
  j["port"] = c.port;
  int sorted = 0;
  j["picks"] = json::array();
  for (const auto& p : r.picks) {
    if (p.outcome == "sorted") ++sorted;
    j["picks"].push_back({{"pick", p.pick},
                          {"outcome", p.outcome},
                          {"reason", p.reason},
                          {"label", p.label ? *p.label : ""},
                          {"bin", p.bin},
                          {"attempt", p.attempt},
                          {"target_W", {p.p_W_target.x(), p.p_W_target.y(), p.p_W_target.z()}},
                          {"t_start", p.t_start},
                          {"t_end", p.t_end}});
  }
  j["sorted"] = sorted;
  j["events"] = json::array();
  for (const auto& e : r.events)
    j["events"].push_back({{"t", e.t},
                           {"duration", e.duration},
                           {"kind", e.kind},
                           {"pick", e.pick},
                           {"detail", e.detail}});
  return j;
}

int cmd_deploy(const DeployArgs& a) {
  DeployConfig c = load_deploy(a.config);
  if (!a.out.empty()) c.out = a.out;
  sim::Scenario scenario = sim::load_scenario(c.scenario);
  if (c.time_budget > 0) scenario.episode.time_budget = c.time_budget;
  // the installation's geometry (base, tool point) from the scenario's scene; no parcels, no
  // physics: the parcels are the real ones
  sim::Scenario installation = scenario;
  installation.parcels.count = 0;
  const sim::World world(sim::build_scene(installation));
  const sim::RobotSpec& rs = world.spec().robot;
  const control::RobotDescription robot = control::load_robot_description(rs.urdf_path);
  perception::RigCalibration calibration;
  try {
    calibration = perception::read_calibration(c.calibration);
  } catch (const std::exception& e) {
    throw std::invalid_argument(a.config + ": calibration: " + e.what());
  }
  const hardware::ServoCalibration servos = hardware::load_servo_calibration(c.servo_calibration);

  // the stack, as `twinpick run` builds it
  const auto pipeline =
      perception::make_pipeline(scenario.perception.pipeline, scenario.perception.settings);
  std::unique_ptr<perception::Pipeline> fallback;
  if (!scenario.perception.fallback.empty())
    fallback =
        perception::make_pipeline(scenario.perception.fallback, scenario.perception.settings);
  std::string label_camera;
  for (const sim::Camera& cam : scenario.cameras)
    if (cam.kind == sim::CameraKind::kWrist && label_camera.empty()) label_camera = cam.name;
  const perception::QrPipeline qr(sim::label_reader(scenario, label_camera));
  cell::CellConfig cc = sim::cell_config(scenario, world);
  cc.label_camera =
      calibration.camera(label_camera) && c.cameras.count(label_camera) ? label_camera : "";
  // real time has passed already for a real perception; the loop runs at the bus's rate
  cc.perception_latency = 0.0;
  cc.planning_latency = 0.0;
  cc.control_period = c.period;

  // cameras: every camera the pipelines and the label reader read needs a source
  DeployRig rig;
  std::set<std::string> needed;
  for (const std::string& name : pipeline->cameras()) needed.insert(name);
  if (fallback)
    for (const std::string& name : fallback->cameras()) needed.insert(name);
  if (!cc.label_camera.empty()) needed.insert(cc.label_camera);
  hardware::VideoCameraOptions vo;
  vo.timeout = c.camera_timeout;
  for (const std::string& name : needed) {
    const auto src = c.cameras.find(name);
    if (src == c.cameras.end())
      throw std::invalid_argument(a.config + ": cameras: no source for camera '" + name +
                                  "', which the pipeline reads");
    const perception::CalibratedCamera* cal = calibration.camera(name);
    if (!cal)
      throw std::invalid_argument(c.calibration + ": no camera '" + name +
                                  "' (calibrate it: twinpick calibrate)");
    perception::CameraInfo info;
    info.name = name;
    info.model = cal->model;
    info.X_WC = cal->X_WC;
    info.parent = cal->parent;
    rig.cameras[name] = std::make_unique<hardware::VideoCamera>(src->second, info, vo);
  }

  control::WallClock clock;
  hardware::ServoBusArmOptions so;
  so.period = c.period;
  // the cell plans joint moves at velocity_scale x the URDF limits; a driver that clamps goals
  // below that would leave the arm behind its plan (the jaw would close before it arrives)
  const control::Chain chain(robot, rs.flange_link);
  const double v_urdf = chain.velocity_limits().maxCoeff();
  const double v_plan = cc.velocity_scale * v_urdf;
  if (c.max_velocity > 0 && c.max_velocity < v_plan) {
    cc.velocity_scale = c.max_velocity / v_urdf;
    cc.tool_speed = std::min(cc.tool_speed, cc.tool_speed * c.max_velocity / v_plan);
  }
  so.max_velocity = c.max_velocity > 0 ? c.max_velocity : 1.1 * v_plan;
  hardware::ServoBusArm arm(servos, hardware::SerialConfig{c.port, c.baud}, clock, so);
  cell::Cell cell(cc, robot, rs.flange_link, *pipeline, qr, calibration, arm, clock, rig);
  if (fallback) cell.set_fallback(fallback.get());
  Log log(a.quiet);
  cell.set_observer(&log);
  std::printf("twinpick deploy: %s (%s) on %s, cameras %zu, pipeline %s\n", scenario.name.c_str(),
              rs.model.c_str(), c.port.c_str(), rig.cameras.size(), pipeline->name().c_str());
  std::fflush(stdout);
  const cell::CellResult r = cell.run();
  if (arm.status().state == control::DriverState::kEnabled) arm.disable();
  arm.close();

  fs::create_directories(c.out);
  const nlohmann::json j = report_of(r, c);
  sim::write_file_atomic((fs::path(c.out) / "deploy.json").string(), j.dump(2) + "\n");
  std::printf("twinpick deploy: stopped: %s%s; %d sorted of %zu attempts in %.1f s; report %s\n",
              r.stop_reason.c_str(), r.message.empty() ? "" : (" (" + r.message + ")").c_str(),
              j["sorted"].get<int>(), r.picks.size(), r.duration,
              (fs::path(c.out) / "deploy.json").string().c_str());
  return r.stop_reason == "driver_fault" ? kExitRuntime : 0;
}

}  // namespace

void add_deploy_command(CLI::App& app) {
  auto a = std::make_shared<DeployArgs>();
  auto* d = app.add_subcommand(
      "deploy",
      "Run the scenario's cell on a real servo bus (or an emulator's pty) with real or streamed "
      "cameras: the same perception, IK and cell logic as `twinpick run`; writes deploy.json");
  d->add_option("config", a->config, "Deploy YAML (docs/deploy.md)")->required();
  d->add_option("--out", a->out, "Output directory (overrides the file's out:)");
  d->add_flag("-q,--quiet", a->quiet, "Only the first and last lines");
  d->callback([a] {
    finish<hardware::CalibrationError, std::invalid_argument>([&] { return cmd_deploy(*a); });
  });
}

}  // namespace twinpick::apps
