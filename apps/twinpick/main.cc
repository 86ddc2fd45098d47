// twinpick: the command-line front end. Thin wiring of the libraries; no logic of its own.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <string>

#include "sim/gl_context.h"
#include "sim/render_job.h"
#include "sim/scenario.h"

namespace {

using twinpick::sim::Scenario;
using twinpick::sim::ScenarioError;

constexpr int kExitScenario = 2;  // the scenario (or a file it names) is wrong
constexpr int kExitRuntime = 1;   // something failed while running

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

int cmd_scenario(const std::string& scenario_path) {
  const Scenario scenario = load(scenario_path);
  std::cout << twinpick::sim::to_yaml(scenario);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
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

  CLI11_PARSE(app, argc, argv);
  try {
    if (*render) {
      render_options.use_cache = !no_cache;
      render_options.previews = !no_previews;
      if (bench) render_options.repeats = 5;
      return cmd_render(scenario_path, render_options, bench);
    }
    if (*scenario) return cmd_scenario(check_path);
  } catch (const ScenarioError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return kExitScenario;
  } catch (const twinpick::sim::GlContextError& e) {
    std::fprintf(stderr, "twinpick: %s\n", e.what());
    return kExitRuntime;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "twinpick: %s\n", e.what());
    return kExitRuntime;
  }
  return 0;
}
