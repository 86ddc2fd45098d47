// `twinpick emulate` and `twinpick calibrate-servos`: thin wiring of hardware/servo_emulator.h,
// hardware/servo_bus_arm.h, hardware/servo_bench.h and hardware/calibrate_servos.h, with the
// simulated cell (sim/) behind the emulator. apps/ is the one place where sim and hardware meet.
#include "apps/twinpick/exit_codes.h"
#include "apps/twinpick/emulate_cli.h"

#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "control/chain.h"
#include "control/control_loop.h"
#include "control/ideal_arm.h"
#include "control/robot_description.h"
#include "hardware/calibrate_servos.h"
#include "hardware/serial_port.h"
#include "hardware/servo_bench.h"
#include "hardware/servo_bus.h"
#include "hardware/servo_bus_arm.h"
#include "hardware/servo_calibration.h"
#include "hardware/servo_emulator.h"
#include "hardware/mjpeg.h"
#include "sim/renderer.h"
#include "sim/scenario.h"
#include "sim/scene.h"
#include "sim/settle.h"
#include "sim/sim_arm.h"
#include "sim/world.h"

namespace twinpick::apps {
namespace {


std::atomic<bool> g_stop{false};
extern "C" void on_stop_signal(int) { g_stop = true; }

struct EmulateArgs {
  std::string scenario;
  std::string protocol = "feetech";
  std::string arm = "so101";
  std::string calibration_out;
  std::string link;
  uint64_t seed = 1;
  double time_scale = 1.0;
  double duration = 0.0;
  double drop = 0.0, corrupt = 0.0, delay = 0.0, delay_ms = 0.0;
  std::vector<int> fault_ids, stuck, overload, overheat, voltage;
  bool hand = false;
  bool no_settle = false;
  bool bench = false;
  bool ideal = false;
  long bench_ticks = 2000;
  double bench_rate = 100.0;
  int mjpeg = -1;  // TCP port of the camera streams (0: any free one; -1: none)
  double mjpeg_fps = 10.0;
};

struct CalibrateArgs {
  std::string port;
  std::string scenario;
  std::string protocol = "feetech";
  std::string arm = "so101";
  std::string out;
  int baud = 1000000;
  bool yes = false;
  double step_time = 3.0;
};

hardware::Protocol protocol_of(const std::string& name) {
  const auto p = hardware::protocol_from_name(name);
  if (!p) throw std::invalid_argument("--protocol: unknown protocol '" + name + "'");
  return *p;
}

// the scenario, with the arm asked for (an SO-101 carries its jaw)
sim::Scenario make_scenario(const std::string& path, const std::string& arm) {
  sim::Scenario s = path.empty() ? sim::default_scenario() : sim::load_scenario(path);
  if (!arm.empty() && arm != s.robot.model) {
    s.robot.model = arm;
    s.robot.home.clear();
    if (arm == "so101") s.robot.tool = sim::ToolKind::kJaw;
  }
  return s;
}

// the servos as the arm's model lays them out: ids 1.. in joint order, the jaw last
hardware::ServoCalibration nominal_for(const sim::RobotSpec& r, hardware::Protocol protocol) {
  const control::RobotDescription robot = control::load_robot_description(r.urdf_path);
  std::vector<double> lower, upper;
  for (const auto& name : r.joints) {
    const auto* j = robot.joint(name);
    lower.push_back(j->limits.lower);
    upper.push_back(j->limits.upper);
  }
  std::optional<hardware::GripperModel> gripper;
  if (!r.gripper_joint.empty()) {
    const auto* j = robot.joint(r.gripper_joint);
    gripper = hardware::GripperModel{r.gripper_joint, j->limits.lower, j->limits.upper,
                                     r.gripper_open, r.gripper_closed};
  }
  return hardware::nominal_calibration(protocol, r.joints, lower, upper, gripper);
}

// how this emulated arm's servo horns sit: up to 300 ticks off centre, seeded, every range
// still inside the servo's ticks
hardware::ServoCalibration mounted(hardware::ServoCalibration c, uint64_t seed) {
  std::mt19937_64 rng(seed);
  const hardware::TickRange range = hardware::position_tick_range(c.protocol);
  auto mount = [&](hardware::JointCalibration& j) {
    const int a = j.to_ticks(j.min), b = j.to_ticks(j.max);
    const int down = std::min(300, std::min(a, b) - range.min);
    const int up = std::min(300, range.max - std::max(a, b));
    j.homing_offset += static_cast<int>(rng() % static_cast<uint64_t>(down + up + 1)) - down;
  };
  for (auto& j : c.joints) mount(j);
  if (c.gripper) mount(*c.gripper);
  hardware::validate(c, "emulated mounting");
  return c;
}

std::string id_list(const hardware::ServoCalibration& c) {
  std::string s;
  for (const auto& j : c.joints) s += (s.empty() ? "" : ", ") + std::to_string(j.id) + " " + j.name;
  if (c.gripper) s += ", " + std::to_string(c.gripper->id) + " " + c.gripper->name + " (jaw)";
  return s;
}

// "<joint> <rad>" from stdin: a hand moving a joint whose torque is off
void hand_line(hardware::ServoEmulator& emulator, const std::string& line) {
  std::istringstream in(line);
  std::string joint;
  double q = 0.0;
  if (!(in >> joint >> q)) {
    std::printf("hand: expected \"<joint> <rad>\", got \"%s\"\n", line.c_str());
    return;
  }
  const hardware::ServoCalibration& m = emulator.mounting();
  int id = -1;
  for (const auto& j : m.joints)
    if (j.name == joint) id = j.id;
  if (m.gripper && m.gripper->name == joint) id = m.gripper->id;
  if (id < 0) {
    std::printf("hand: no joint %s\n", joint.c_str());
  } else if (!emulator.move_by_hand(static_cast<uint8_t>(id), q)) {
    std::printf("hand: %s has its torque on; it does not move by hand\n", joint.c_str());
  } else {
    std::printf("hand: %s -> %.3f rad\n", joint.c_str(), q);
  }
  std::fflush(stdout);
}

int cmd_emulate(const EmulateArgs& a) {
  const hardware::Protocol protocol = protocol_of(a.protocol);
  const sim::Scenario scenario = make_scenario(a.scenario, a.arm);
  sim::World world(sim::build_scene(scenario));
  if (!a.no_settle) sim::settle(world, scenario.parcels.settle, sim::settle_cache_dir());
  sim::SimClock sim_clock(world);
  sim::SimArm sim_arm(world, sim_clock);

  // --ideal: the bus alone, with an arm that is where it is told (no physics)
  std::optional<control::RobotDescription> description;
  std::optional<control::Chain> chain;
  control::ManualClock ideal_clock;
  std::optional<control::IdealArm> ideal;
  control::ArmDriver* driver = &sim_arm;
  control::Clock* clock = &sim_clock;
  const sim::RobotSpec& robot = world.spec().robot;
  if (a.ideal) {
    description = control::load_robot_description(robot.urdf_path);
    chain.emplace(*description, robot.flange_link);
    control::IdealArm::Options o;
    o.tool = sim_arm.tool_kind();
    o.jaw_open = robot.gripper_open;
    o.jaw_closed = robot.gripper_closed;
    o.object_at_tool = false;
    const Eigen::VectorXd home = Eigen::Map<const Eigen::VectorXd>(
        robot.home.data(), static_cast<Eigen::Index>(robot.home.size()));
    ideal.emplace(*chain, home, ideal_clock, o);
    driver = &*ideal;
    clock = &ideal_clock;
  }

  const hardware::ServoCalibration mounting = mounted(nominal_for(robot, protocol), a.seed);
  if (!a.calibration_out.empty()) hardware::save_servo_calibration(mounting, a.calibration_out);

  hardware::EmulatorOptions eo;
  eo.seed = a.seed;
  eo.time_scale = a.time_scale;
  hardware::ServoEmulator emulator(*driver, *clock, mounting, eo);
  hardware::ReplyFaults faults;
  for (int id : a.fault_ids) faults.ids.push_back(static_cast<uint8_t>(id));
  faults.drop = a.drop;
  faults.corrupt = a.corrupt;
  faults.delay = a.delay;
  faults.delay_s = a.delay_ms / 1000.0;
  emulator.set_reply_faults(faults);
  for (int id : a.stuck) emulator.set_stuck(static_cast<uint8_t>(id), true);
  for (int id : a.overload)
    emulator.set_error(static_cast<uint8_t>(id), hardware::ServoError::kOverload, true);
  for (int id : a.overheat)
    emulator.set_error(static_cast<uint8_t>(id), hardware::ServoError::kOverheat, true);
  for (int id : a.voltage)
    emulator.set_error(static_cast<uint8_t>(id), hardware::ServoError::kVoltage, true);

  const std::string pty = emulator.open_pty();
  if (!a.link.empty()) {
    std::error_code ec;
    if (std::filesystem::is_symlink(a.link, ec)) std::filesystem::remove(a.link, ec);
    std::filesystem::create_symlink(pty, a.link);
  }
  emulator.start();
  std::printf("twinpick emulate: %s (%s with %s), %zu servos as %s on %s%s\n",
              scenario.name.c_str(), robot.model.c_str(),
              a.ideal ? "an ideal arm" : "the simulated cell", mounting.ids().size(),
              hardware::protocol_file_name(protocol), pty.c_str(),
              a.link.empty() ? "" : (" (" + a.link + ")").c_str());
  std::printf("  servos: %s\n", id_list(mounting).c_str());
  if (!a.calibration_out.empty()) {
    std::printf("  calibration for ServoBusArm: %s\n", a.calibration_out.c_str());
  }
  std::fflush(stdout);

  // the cameras, rendered from a copy of the cell's state (taken under the emulator's lock; the
  // rendering itself stays off the bus) and served as MJPEG streams
  std::unique_ptr<sim::World> view_world;
  std::unique_ptr<sim::Renderer> renderer;
  std::unique_ptr<hardware::MjpegServer> streams;
  if (a.mjpeg >= 0) {
    view_world = std::make_unique<sim::World>(sim::SceneSpec(world.spec()));
    renderer = std::make_unique<sim::Renderer>(*view_world, scenario.render);
    hardware::MjpegServerOptions so;
    so.port = a.mjpeg;
    streams = std::make_unique<hardware::MjpegServer>(so);
    for (const sim::CameraSpec& c : view_world->spec().cameras) {
      streams->add_stream(c.name);
      std::printf("  camera %s: %s\n", c.name.c_str(), streams->url(c.name).c_str());
    }
    std::fflush(stdout);
  }
  std::uint64_t frames = 0;
  auto next_frame = std::chrono::steady_clock::now();
  auto publish_frames = [&] {
    if (!streams || std::chrono::steady_clock::now() < next_frame) return;
    next_frame += std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(1.0 / a.mjpeg_fps));
    const mjModel* m = world.model();
    // the frames show the twin as it is now: their age counts from this copy, not from when
    // their (slow) rendering ends
    std::chrono::steady_clock::time_point copied;
    emulator.with_driver([&](control::ArmDriver&) {
      const mjData* from = world.data();
      mjData* to = view_world->data();
      std::copy(from->qpos, from->qpos + m->nq, to->qpos);
      std::copy(from->mocap_pos, from->mocap_pos + 3 * m->nmocap, to->mocap_pos);
      std::copy(from->mocap_quat, from->mocap_quat + 4 * m->nmocap, to->mocap_quat);
      to->time = from->time;
      copied = std::chrono::steady_clock::now();
    });
    mj_forward(view_world->model(), view_world->data());
    ++frames;
    for (const sim::CameraSpec& c : view_world->spec().cameras) {
      if (!streams->has_subscribers(c.name)) continue;
      streams->publish(c.name, renderer->render(*view_world, c, false, a.seed * 7919ull + 100003ull * frames).bgr,
                       copied);
    }
  };

  int code = 0;
  if (a.bench) {
    control::WallClock wall;
    hardware::ServoBusArmOptions o;
    o.period = 1.0 / a.bench_rate;
    hardware::ServoBusArm arm(mounting, hardware::SerialConfig{pty, 1000000}, wall, o);
    arm.open();
    const hardware::BusBenchReport r = hardware::run_bus_bench(arm, wall, a.bench_ticks, o.period);
    if (arm.status().state == control::DriverState::kEnabled) arm.disable();
    arm.close();
    std::printf("%s", hardware::format(r).c_str());
    if (r.ticks < a.bench_ticks) code = kExitRuntime;
  } else {
    std::printf("  serving until Ctrl-C%s%s\n", a.duration > 0 ? " or --duration" : "",
                a.hand ? "; type \"<joint> <rad>\" to move a joint whose torque is off" : "");
    std::fflush(stdout);
    g_stop = false;
    struct sigaction sa {};
    sa.sa_handler = on_stop_signal;
    sigemptyset(&sa.sa_mask);
    ::sigaction(SIGINT, &sa, nullptr);
    ::sigaction(SIGTERM, &sa, nullptr);
    const auto t0 = std::chrono::steady_clock::now();
    std::string pending;
    bool input = a.hand;
    while (!g_stop) {
      if (a.duration > 0 &&
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() >=
              a.duration) {
        break;
      }
      publish_frames();
      if (!input) {
        ::usleep(streams ? 5000 : 50000);
        continue;
      }
      pollfd p{STDIN_FILENO, POLLIN, 0};
      if (::poll(&p, 1, streams ? 5 : 50) <= 0) continue;
      char buf[256];
      const ssize_t n = ::read(STDIN_FILENO, buf, sizeof buf);
      if (n <= 0) {
        input = false;  // end of input: keep serving
        continue;
      }
      pending.append(buf, static_cast<size_t>(n));
      for (auto nl = pending.find('\n'); nl != std::string::npos; nl = pending.find('\n')) {
        hand_line(emulator, pending.substr(0, nl));
        pending.erase(0, nl + 1);
      }
    }
  }
  emulator.stop();
  const hardware::EmulatorStats s = emulator.stats();
  std::printf(
      "twinpick emulate: stopped; %ld reads from the port, %ld replies (%ld dropped, %ld "
      "corrupted, "
      "%ld delayed), %ld goals written (%ld outside the calibrated range)%s\n",
      s.chunks, s.replies, s.dropped, s.corrupted, s.delayed, s.goal_writes, s.goals_beyond_limits,
      emulator.last_error().empty() ? "" : ("; port error: " + emulator.last_error()).c_str());
  if (!a.link.empty()) {
    std::error_code ec;
    std::filesystem::remove(a.link, ec);
  }
  return code;
}

int cmd_calibrate_servos(const CalibrateArgs& a) {
  const hardware::Protocol protocol = protocol_of(a.protocol);
  const sim::Scenario scenario = make_scenario(a.scenario, a.arm);
  const sim::SceneSpec spec = sim::build_scene(scenario);
  const hardware::ServoCalibration nominal = nominal_for(spec.robot, protocol);
  hardware::ServoBus bus(
      std::make_unique<hardware::SerialPort>(hardware::SerialConfig{a.port, a.baud}), protocol);
  std::printf("twinpick calibrate-servos: %s, %zu servos as %s on %s\n", spec.robot.model.c_str(),
              nominal.ids().size(), hardware::protocol_file_name(protocol), a.port.c_str());
  std::printf("  servos: %s\n", id_list(nominal).c_str());
  std::fflush(stdout);
  hardware::TerminalOperator op(STDIN_FILENO, stdout, a.yes ? a.step_time : -1.0);
  const hardware::ServoCalibration c = hardware::calibrate_servos(bus, nominal, op);
  hardware::save_servo_calibration(c, a.out);
  std::printf("twinpick calibrate-servos: wrote %s\n", a.out.c_str());
  return 0;
}


}  // namespace

void add_emulate_commands(CLI::App& app) {
  const std::vector<std::string> protocols = {"feetech", "dynamixel"};

  auto e = std::make_shared<EmulateArgs>();
  auto* emulate = app.add_subcommand(
      "emulate",
      "Serve the simulated arm as a bus of servos (Feetech STS or Dynamixel 2.0) on a "
      "pseudo-terminal, for ServoBusArm and `calibrate-servos`; until SIGINT/SIGTERM");
  emulate->add_option("scenario", e->scenario,
                      "Scenario YAML (default: the built-in default cell)");
  emulate->add_option("--protocol", e->protocol, "Servo protocol")
      ->check(CLI::IsMember(protocols))
      ->capture_default_str();
  emulate->add_option("--arm", e->arm, "Arm model (its joints become servos 1..n, the jaw last)")
      ->capture_default_str();
  emulate->add_option("--calibration-out", e->calibration_out,
                      "Write the servo calibration of the emulated arm (for ServoBusArm / deploy)");
  emulate->add_option("--link", e->link, "Also make a symlink to the pty here (e.g. /tmp/ttyTWIN)");
  emulate->add_option("--seed", e->seed, "Seed of the servo mounting and the fault draws")
      ->capture_default_str();
  emulate
      ->add_option("--time-scale", e->time_scale,
                   "Simulated seconds per wall second (1: real time)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  emulate->add_option("--duration", e->duration, "Stop after this many seconds (0: never)")
      ->check(CLI::NonNegativeNumber);
  emulate->add_option("--drop", e->drop, "Probability that a status packet is lost")
      ->check(CLI::Range(0.0, 1.0));
  emulate->add_option("--corrupt", e->corrupt, "Probability that a status packet is corrupted")
      ->check(CLI::Range(0.0, 1.0));
  emulate->add_option("--delay", e->delay, "Probability that a status packet is late")
      ->check(CLI::Range(0.0, 1.0));
  emulate->add_option("--delay-ms", e->delay_ms, "How late, ms")->check(CLI::NonNegativeNumber);
  emulate
      ->add_option("--fault-ids", e->fault_ids,
                   "Servos whose packets --drop/--corrupt/--delay hit (default: all)")
      ->delimiter(',');
  emulate->add_option("--stuck", e->stuck, "Servo ids that stop following their goals")
      ->delimiter(',');
  emulate->add_option("--overload", e->overload, "Servo ids in overload")->delimiter(',');
  emulate->add_option("--overheat", e->overheat, "Servo ids overheated")->delimiter(',');
  emulate->add_option("--voltage-error", e->voltage, "Servo ids with an input voltage error")
      ->delimiter(',');
  emulate->add_flag("--hand", e->hand,
                    "Read \"<joint> <rad>\" lines on stdin: a hand moving a joint whose torque is "
                    "off (for calibrate-servos)");
  emulate->add_flag("--no-settle", e->no_settle, "Do not settle the parcels first");
  emulate->add_option("--mjpeg", e->mjpeg,
                      "Serve the scenario's cameras, rendered from the emulated cell, as MJPEG over "
                      "HTTP on 127.0.0.1:PORT (0: a free port; the URLs are printed): "
                      "http://127.0.0.1:PORT/<camera>.mjpg, for `twinpick deploy`")
      ->check(CLI::Range(0, 65535));
  emulate->add_option("--mjpeg-fps", e->mjpeg_fps, "Frames per second of the camera streams")
      ->check(CLI::Range(0.5, 60.0))
      ->capture_default_str();
  emulate->add_flag("--bench", e->bench,
                    "Benchmark instead of serving: a ServoBusArm in this process runs a control "
                    "loop over the pty and reports bus round trip and period jitter");
  emulate->add_flag("--ideal", e->ideal,
                    "An ideal arm behind the servos instead of the physics (the bus alone)");
  emulate->add_option("--bench-ticks", e->bench_ticks, "Control ticks of the benchmark")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  emulate->add_option("--bench-rate", e->bench_rate, "Control rate of the benchmark, Hz")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  emulate->callback([e] { finish<hardware::CalibrationError, std::invalid_argument>([&] { return cmd_emulate(*e); }); });

  auto c = std::make_shared<CalibrateArgs>();
  auto* calibrate = app.add_subcommand(
      "calibrate-servos",
      "Homing and range of motion, joint by joint, with the torque off: prompts on stdout, Enter "
      "on stdin; writes the servo calibration for ServoBusArm");
  calibrate->add_option("--port", c->port, "Serial device (or an emulator's pty)")->required();
  calibrate->add_option("--out", c->out, "Calibration file to write")->required();
  calibrate->add_option("--protocol", c->protocol, "Servo protocol")
      ->check(CLI::IsMember(protocols))
      ->capture_default_str();
  calibrate->add_option("--arm", c->arm, "Arm model (joints, limits and jaw)")
      ->capture_default_str();
  calibrate->add_option("--scenario", c->scenario, "Take the arm from this scenario instead");
  calibrate->add_option("--baud", c->baud, "Bit/s")->capture_default_str();
  calibrate->add_flag("--yes", c->yes,
                      "Non-interactive: each step ends after --step-time s without Enter "
                      "(positions are read meanwhile; for scripts)");
  calibrate->add_option("--step-time", c->step_time, "Seconds a step lasts with --yes")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  calibrate->callback([c] { finish<hardware::CalibrationError, std::invalid_argument>([&] { return cmd_calibrate_servos(*c); }); });
}

}  // namespace twinpick::apps
