// `twinpick render`: build, settle and render a scenario, and write everything a user or a
// later stage needs into one directory (see README "Outputs").
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "sim/scenario.h"
#include "sim/settle.h"

namespace twinpick::sim {

struct RenderJobOptions {
  std::string out_dir = "out/render";
  bool use_cache = true;  // settle cache (also off if scenario parcels.settle.cache is false)
  bool previews = true;   // depth_preview.png, seg_preview.png per camera
  bool overview = true;   // overview.png: a perspective view of the whole cell
  int repeats = 1;        // --bench: render every camera this many times for timing
};

struct CameraTiming {
  std::string camera;
  int width = 0, height = 0;
  double color_ms = 0.0;  // median over repeats
  double truth_ms = 0.0;
};

struct RenderJobReport {
  SettleReport settle;
  std::string backend;
  double build_s = 0.0;    // scenario -> MJCF (labels, textures)
  double compile_s = 0.0;  // MuJoCo compile
  double context_s = 0.0;  // GL + MuJoCo render contexts
  double render_s = 0.0;   // all cameras, colour + truth
  double write_s = 0.0;    // files
  double total_s = 0.0;
  std::vector<CameraTiming> cameras;
  std::vector<std::string> files;  // written, relative to out_dir
};

// Runs the job. Throws ScenarioError for scenario problems, std::runtime_error for I/O or
// rendering failures (the message names the file or backend).
RenderJobReport run_render_job(const Scenario& scenario, const RenderJobOptions& options);

// Writes `bytes` to `path` atomically (temp file + rename). Throws std::runtime_error.
void write_file_atomic(const std::string& path, const std::string& bytes);
// cv::imwrite, atomically. Throws std::runtime_error.
void write_image_atomic(const std::string& path, const cv::Mat& image);

}  // namespace twinpick::sim
