// twinpick: the command-line front end. Thin wiring of the libraries; no logic of its own.
#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>
#include <unistd.h>

#include "apps/twinpick/emulate_cli.h"
#include "apps/twinpick/deploy_cli.h"
#include "apps/twinpick/exit_codes.h"
#include "apps/twinpick/sweep_cli.h"
#include "perception/calibration.h"
#include "perception/pipelines.h"
#include "sim/allocator.h"
#include "sim/calibration_job.h"
#include "sim/episode.h"
#include "sim/gl_context.h"
#include "sim/motion_stereo_experiment.h"
#include "sim/perceive_job.h"
#include "sim/render_job.h"
#include "sim/scenario.h"

namespace {

using twinpick::sim::Scenario;
using twinpick::sim::ScenarioError;

using twinpick::apps::kExitExpect;
using twinpick::apps::kExitInput;
using twinpick::apps::kExitRuntime;

Scenario load(const std::string& path) {
  return path.empty() ? twinpick::sim::default_scenario() : twinpick::sim::load_scenario(path);
}

int cmd_render(const std::string& scenario_path, const twinpick::sim::RenderJobOptions& options,
               bool bench) {
  const Scenario scenario = load(scenario_path);
  const auto report = twinpick::sim::run_render_job(scenario, options);
  std::printf("twinpick render: %s (seed %llu), %d parcels\n", scenario.name.c_str(),
              static_cast<unsigned long long>(scenario.seed), scenario.parcels.count);
  std::printf("  settle: %s, %.2f s simulated, %.2f s wall%s\n",
              report.settle.converged ? "converged" : "time limit reached", report.settle.sim_time,
              report.settle.wall_time, report.settle.from_cache ? " (from cache)" : "");
  std::printf("  renderer: %s\n", report.backend.c_str());
  if (bench) {
    std::printf(
        "  timing (s): build %.3f, compile %.3f, context %.3f, render %.3f, write %.3f, total "
        "%.3f\n",
        report.build_s, report.compile_s, report.context_s, report.render_s, report.write_s,
        report.total_s);
    std::printf("  %-16s %10s %12s %12s\n", "camera", "size", "colour ms", "depth+seg ms");
    for (const auto& c : report.cameras) {
      std::printf("  %-16s %4dx%-5d %12.1f %12.1f\n", c.camera.c_str(), c.width, c.height,
                  c.color_ms, c.truth_ms);
    }
  }
  std::printf("  outputs in %s/: ", options.out_dir.c_str());
  std::printf(
      "<camera>/{rgb.png, depth.tiff, seg.png}, cameras.yaml, ground_truth.json, "
      "scenario.resolved.yaml, overview.png (%zu files)\n",
      report.files.size());
  std::printf("  done in %.2f s\n", report.total_s);
  return 0;
}

void print_steps(const std::vector<twinpick::perception::CalibrationStep>& steps) {
  for (const auto& s : steps) {
    std::printf("  %-11s %-14s rms %.3f px, %d views", s.step.c_str(), s.target.c_str(), s.rms_px,
                s.views_used);
    if (!s.rejected.empty()) std::printf(", %zu rejected (first: %s)", s.rejected.size(), s.rejected[0].c_str());
    std::printf("\n");
  }
}

int cmd_calibrate(const std::string& scenario_path, const std::string& session,
                  const twinpick::sim::CalibrationJobOptions& options) {
  if (!session.empty()) {
    // a recorded session (a physical rig, or one the simulator wrote): the same code path
    const auto result = twinpick::perception::calibrate_session(session);
    std::filesystem::create_directories(options.out_dir);
    const std::string file = options.out_dir + "/calibration.yaml";
    twinpick::perception::write_calibration(file, result.calibration);
    std::printf("twinpick calibrate: session %s\n", session.c_str());
    print_steps(result.steps);
    std::printf("  calibration: %s\n", file.c_str());
    return 0;
  }
  const Scenario scenario = load(scenario_path);
  const auto r = twinpick::sim::run_calibration_job(scenario, options);
  std::printf("twinpick calibrate: %s, %d images rendered%s, %.1f s\n", scenario.name.c_str(),
              r.images, r.from_cache ? " (from cache)" : "", r.total_s);
  print_steps(r.steps);
  std::printf("  against the simulator's truth:\n");
  for (const auto& c : r.cameras) {
    std::printf("  %-14s fx %+.3f%% fy %+.3f%% cx %+.3f%% cy %+.3f%%  rms %.3f px  %s %.2f mm %.3f deg\n",
                c.camera.c_str(), 100 * c.fx_rel, 100 * c.fy_rel, 100 * c.cx_rel, 100 * c.cy_rel,
                c.rms_px, c.wrist ? "hand-eye" : "extrinsic", c.translation_mm, c.rotation_deg);
  }
  for (const auto& s : r.stereo) {
    std::printf("  %-14s baseline %+.3f mm, rotation %.3f deg, rms %.3f px\n", s.pair.c_str(),
                s.baseline_mm, s.rotation_deg, s.rms_px);
  }
  std::printf("  targets: %s\n", r.meets_targets ? "met" : "NOT met");
  for (const auto& f : r.target_failures) std::printf("    %s\n", f.c_str());
  std::printf("  calibration: %s\n", r.calibration_file.c_str());
  return 0;
}

int cmd_perceive(const std::string& scenario_path, const twinpick::sim::PerceiveJobOptions& options) {
  const Scenario scenario = load(scenario_path);
  const auto r = twinpick::sim::run_perceive_job(scenario, options);
  const auto& s = r.score;
  std::printf("twinpick perceive: %s (seed %llu), pipeline %s\n", scenario.name.c_str(),
              static_cast<unsigned long long>(scenario.seed), r.pipeline.c_str());
  std::printf("  calibration: %s%s\n", r.calibration_source.c_str(),
              r.calibration_error_injected ? " + injected error" : "");
  for (const auto& f : r.result.flags) std::printf("  flag: %s\n", f.c_str());
  std::printf("  detections %d, expected %d: precision %.3f, recall %.3f (%d false, %d of them the wrong size; %d missed)\n",
              s.detections, s.expected, s.precision, s.recall, s.false_positives, s.wrong_size, s.missed);
  std::printf("  centre error mm: median %.2f, p95 %.2f, max %.2f\n", s.center_mm.median,
              s.center_mm.p95, s.center_mm.max);
  std::printf("  corner error mm: median %.2f; yaw deg: median %.2f, p95 %.2f; normal deg: median %.2f, p95 %.2f\n",
              s.corner_mm.median, s.yaw_deg.median, s.yaw_deg.p95, s.normal_deg.median, s.normal_deg.p95);
  std::printf("  relative depth error: median %.3f %%\n", s.depth_pct.median);
  if (r.depth_resolution_mm > 0) {
    std::printf("  rig depth resolution at %.2f m: %.2f mm per 0.1 px of disparity\n",
                r.median_range_m, r.depth_resolution_mm);
  }
  if (r.pipeline == "qr" || !r.result.labels.empty()) {
    std::printf("  labels: %d read of %d visible, %d wrong (decode rate %.3f)\n", s.labels_read,
                s.labels_expected, s.labels_wrong, s.label_rate);
  }
  std::printf("  time: %.1f ms per frame set (median of %d)\n", r.perceive_ms, std::max(1, options.repeats));
  std::printf("  outputs in %s/: perception.json, <camera>_overlay.png, ground_truth.json, calibration.used.yaml\n",
              options.out_dir.c_str());
  return 0;
}

int cmd_experiment_motion_stereo(const std::string& out) {
  twinpick::sim::MotionStereoExperimentOptions options;
  const auto report = twinpick::sim::run_motion_stereo_experiment(options);
  const std::string table = twinpick::sim::motion_stereo_table_markdown(report);
  std::printf("%s", table.c_str());
  if (!out.empty()) twinpick::sim::write_file_atomic(out, table);
  return 0;
}

int cmd_run(const std::string& scenario_path, twinpick::sim::EpisodeOptions options, bool quiet,
            bool verbose) {
  const Scenario scenario = load(scenario_path);
  const bool tty = !quiet && isatty(fileno(stdout));
  if (!quiet) {
    std::printf("twinpick run: %s (seed %llu), %d parcels, %s with %s, pipeline %s\n", scenario.name.c_str(),
                static_cast<unsigned long long>(scenario.seed), scenario.parcels.count,
                scenario.robot.model.c_str(), twinpick::sim::to_string(scenario.robot.tool),
                scenario.perception.pipeline.c_str());
    std::fflush(stdout);
  }
  const auto wall0 = std::chrono::steady_clock::now();
  if (!quiet) {
    options.progress = [tty, wall0](int done, int total, double sim_t) {
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
      const double eta = done > 0 && total > done ? wall / done * (total - done) : 0.0;
      if (tty) {
        const int width = 30, filled = total > 0 ? std::min(width, width * done / total) : width;
        std::printf("\r  [%s%s] %d/%d parcels  sim %.1f s  wall %.1f s  ETA %.0f s ",
                    std::string(filled, '#').c_str(), std::string(width - filled, '.').c_str(), done, total,
                    sim_t, wall, eta);
      } else {
        std::printf("  parcel %d/%d released at sim %.1f s (wall %.1f s)\n", done, total, sim_t, wall);
      }
      std::fflush(stdout);
    };
  }
  if (verbose) options.log = [](const std::string& line) { std::printf("  %s\n", line.c_str()); };
  const auto r = twinpick::sim::run_episode(scenario, options);
  if (tty) std::printf("\n");
  if (!quiet) {
    const auto& s = r.summary;
    std::printf("  stopped: %s%s%s\n", r.stop_reason.c_str(), r.message.empty() ? "" : ": ", r.message.c_str());
    std::printf("  parcels %d: sorted %d, mis-sorted %d, dropped %d, left %d (%.1f %% sorted)\n",
                s.parcels_total, s.sorted, s.mis_sorted, s.dropped, s.left, 100 * s.sorted_fraction);
    if (s.off_table > 0)
      std::printf("    and %d off the table when the episode began (the scene's settle), not counted\n", s.off_table);
    for (const auto& l : r.left_reasons) std::printf("    left %s\n", l.c_str());
    std::printf("  picks: %d attempted, %d held; first-try %.1f %%, overall %.1f %%\n", s.picks_attempted,
                s.picks_succeeded, 100 * s.first_try_success_rate, 100 * s.pick_success_rate);
    std::printf("  cycle per parcel (simulated): mean %.2f s, p95 %.2f s = perception %.2f + planning %.2f + motion %.2f; %.0f picks/h\n",
                s.cycle_mean_s, s.cycle_p95_s, s.cycle_perception_mean_s, s.cycle_planning_mean_s,
                s.cycle_motion_mean_s, s.picks_per_hour);
    if (s.centre_error_median_mm >= 0)
      std::printf("  perception: centre error of picked parcels median %.1f mm, p95 %.1f mm; labels %d read, %d wrong\n",
                  s.centre_error_median_mm, s.centre_error_p95_mm, s.labels_read, s.labels_wrong);
    std::printf("  compute (wall): perception %.0f ms per call (%d calls), planning %.1f ms per pick\n",
                s.perception_wall_ms_mean, s.perception_calls, s.planning_wall_ms_mean);
    std::printf("  time: %.1f s simulated in %.1f s wall (real-time factor %.2f)\n", s.sim_time_s, s.wall_time_s,
                s.real_time_factor);
    for (const auto& c : r.expect)
      std::printf("  expect %-22s %-8s limit %-8s measured %s\n", c.name.c_str(), c.passed ? "ok" : "FAILED",
                  c.limit.c_str(), c.value.c_str());
    // without an expect: block nothing was checked: say so rather than "PASSED"
    const char* verdict = !r.passed ? "FAILED" : r.expect.empty() ? "done (no expect: checks in the scenario)" : "PASSED";
    std::printf("  %s; outputs in %s/: report.json, junit.xml%s, keyframes/\n", verdict,
                options.out_dir.c_str(), options.html ? ", report.html" : "");
  }
  return r.passed ? 0 : kExitExpect;
}

int cmd_scenario(const std::string& scenario_path) {
  const Scenario scenario = load(scenario_path);
  std::cout << twinpick::sim::to_yaml(scenario);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  twinpick::sim::keep_freed_frames_mapped();
  CLI::App app{"twinpick: a digital-twin testbed for vision-guided robotic parcel sorting"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "twinpick 0.1.0");

  std::string scenario_path;
  twinpick::sim::RenderJobOptions render_options;
  bool no_cache = false, no_previews = false, bench = false;
  auto* render = app.add_subcommand(
      "render",
      "Build, settle and render a scenario: images, depth, segmentation, cameras.yaml, "
      "ground truth");
  render->add_option("scenario", scenario_path,
                     "Scenario YAML (default: the built-in default cell)");
  render->add_option("--out", render_options.out_dir, "Output directory")->capture_default_str();
  render->add_flag("--no-cache", no_cache,
                   "Settle from scratch (ignore and do not write the cache)");
  render->add_flag("--no-previews", no_previews, "Skip depth_preview.png and seg_preview.png");
  render->add_flag("--bench", bench, "Print a timing report (render each camera 5 times)");

  std::string check_path;
  auto* scenario = app.add_subcommand(
      "scenario", "Validate a scenario and print it fully resolved (every default filled in)");
  scenario->add_option("scenario", check_path, "Scenario YAML (default: the built-in default)");

  twinpick::sim::CalibrationJobOptions calibrate_options;
  std::string calibrate_session_dir, board = "charuco";
  auto* calibrate = app.add_subcommand(
      "calibrate",
      "Calibrate the rig: render a board session in the simulator (or read a recorded session "
      "folder) and write calibration.yaml");
  calibrate->add_option("scenario", scenario_path, "Scenario YAML (default: the built-in default cell)");
  calibrate->add_option("--session", calibrate_session_dir,
                        "Calibrate a recorded session folder (session.yaml + <camera>/*.png) instead");
  calibrate->add_option("--out", calibrate_options.out_dir, "Output directory")->capture_default_str();
  calibrate->add_option("--board", board, "Board for the simulated session")
      ->check(CLI::IsMember({"charuco", "chessboard"}))
      ->capture_default_str();
  bool calibrate_no_cache = false;
  calibrate->add_flag("--no-cache", calibrate_no_cache, "Render and calibrate from scratch");

  twinpick::sim::PerceiveJobOptions perceive_options;
  bool perceive_no_cache = false, perceive_bench = false;
  auto* perceive = app.add_subcommand(
      "perceive", "Run a perception pipeline on a rendered scenario and score it against ground truth");
  perceive->add_option("scenario", scenario_path, "Scenario YAML (default: the built-in default cell)");
  std::string pipeline_help = "Pipeline (default: the scenario's perception.pipeline):";
  for (const auto& p : twinpick::perception::pipelines()) pipeline_help += "\n  " + p.name + ": " + p.description;
  perceive->add_option("--pipeline", perceive_options.pipeline, pipeline_help);
  perceive->add_option("--calibration", perceive_options.calibration,
                       "Calibration YAML (default: the scenario's, else calibrate in the simulator)");
  perceive->add_option("--out", perceive_options.out_dir, "Output directory")->capture_default_str();
  perceive->add_flag("--no-cache", perceive_no_cache, "Settle and calibrate from scratch");
  perceive->add_flag("--bench", perceive_bench, "Run the pipeline 5 times and report the median time");

  twinpick::sim::EpisodeOptions run_options;
  run_options.out_dir = "out/run";
  bool run_no_cache = false, run_quiet = false, run_verbose = false, run_video = false, run_no_html = false;
  auto* run = app.add_subcommand(
      "run",
      "Run one sorting episode: perception, IK and the cell drive the simulated arm; writes "
      "report.json, junit.xml, report.html and keyframes; exits 3 when the scenario's expect: "
      "checks fail");
  run->add_option("scenario", scenario_path, "Scenario YAML (default: the built-in default cell)");
  run->add_option("--out", run_options.out_dir, "Output directory")->capture_default_str();
  run->add_flag("--no-cache", run_no_cache, "Settle and calibrate from scratch");
  run->add_flag("--video", run_video, "Also write overview.mp4 (episode.video_camera)");
  run->add_flag("--no-html", run_no_html, "Skip report.html");
  run->add_flag("--quiet,-q", run_quiet, "Print nothing (the exit code and the report say it all)");
  run->add_flag("--verbose,-v", run_verbose, "Print every cell event");

  std::string experiment_out;
  auto* experiment = app.add_subcommand("experiment", "Reproduce a source paper's experiment");
  experiment->require_subcommand(1);
  auto* motion_stereo = experiment->add_subcommand(
      "motion-stereo",
      "Second paper: cylinder 60 x 10 mm, camera moved 100 mm, distances 100-190 mm; prints the "
      "paper's table beside the simulated faithful and improved methods");
  motion_stereo->add_option("--out", experiment_out, "Also write the Markdown table to this file");

  twinpick::apps::add_sweep_commands(app);
  twinpick::apps::add_emulate_commands(app);
  twinpick::apps::add_deploy_command(app);

  CLI11_PARSE(app, argc, argv);
  try {
    if (*render) {
      render_options.use_cache = !no_cache;
      render_options.previews = !no_previews;
      if (bench) render_options.repeats = 5;
      return cmd_render(scenario_path, render_options, bench);
    }
    if (*scenario) return cmd_scenario(check_path);
    if (*calibrate) {
      calibrate_options.use_cache = !calibrate_no_cache;
      calibrate_options.board = board == "chessboard" ? twinpick::perception::BoardKind::kChessboard
                                                      : twinpick::perception::BoardKind::kCharuco;
      return cmd_calibrate(scenario_path, calibrate_session_dir, calibrate_options);
    }
    if (*perceive) {
      perceive_options.use_cache = !perceive_no_cache;
      if (perceive_bench) perceive_options.repeats = 5;
      return cmd_perceive(scenario_path, perceive_options);
    }
    if (*motion_stereo) return cmd_experiment_motion_stereo(experiment_out);
    if (*run) {
      run_options.use_cache = !run_no_cache;
      run_options.html = !run_no_html;
      if (run_video) run_options.video = true;
      return cmd_run(scenario_path, run_options, run_quiet, run_verbose);
    }
  } catch (const ScenarioError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return kExitInput;
  } catch (const twinpick::sim::GlContextError& e) {
    std::fprintf(stderr, "twinpick: %s\n", e.what());
    return kExitRuntime;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "twinpick: %s\n", e.what());
    return kExitRuntime;
  }
  return 0;
}
