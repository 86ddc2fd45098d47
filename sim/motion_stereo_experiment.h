// The second paper's motion-ranging experiment (Song 2024, "Research on Intelligent Logistics
// Sorting Robot Control Based on Machine Vision", Archs Sci. 74(3), section IV.C and Table 2),
// reproduced in simulation: a cylindrical workpiece (diameter 60 mm, height 10 mm) lies on the
// table; a downward-looking camera at a distance of 100..190 mm above its top face moves 100 mm
// along a straight horizontal line, taking K frames; the motion-stereo pipeline measures the
// distance and the diameter. Each row puts the paper's figures beside the paper-faithful and the
// improved method's, measured on the same frames.
//
// Camera (the paper does not state its camera): 1280x720, fovy 60 deg (fx = fy = 623.5 px,
// horizontal field of view 91.5 deg). The move is centred over the workpiece (-50..+50 mm), so at
// the nearest distance (100 mm) the workpiece's far edge lies 80 mm off-axis in the end frames:
// tan(45.7 deg) = 1.03 > 0.8, it stays in view in every frame with ~100 px to spare.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "perception/camera.h"
#include "perception/motion_stereo.h"
#include "sim/scenario.h"

namespace twinpick::sim {

// One row of the paper's Table 2, as published (mm and %).
struct PaperMotionStereoRow {
  double distance_mm = 0.0;         // actual distance
  double calc_distance_mm = 0.0;    // calculated distance
  double distance_error_pct = 0.0;  // relative error as printed
  double diameter_mm = 0.0;         // measurement (true) diameter
  double calc_diameter_mm = 0.0;    // calculated diameter
  double diameter_error_pct = 0.0;  // relative error as printed
};

// Table 2 of the paper, distances 100..190 mm, copied as data.
const std::vector<PaperMotionStereoRow>& paper_motion_stereo_table();

struct MotionStereoExperimentOptions {
  std::vector<double> distances;  // m, camera centre to the workpiece's top face; empty -> the
                                  // paper's 0.10..0.19 in steps of 0.01
  double travel = 0.100;          // m, the camera's total straight move (paper: 100 mm)
  int frames = 4;                 // K, evenly spaced along the move (paper's Fig. 6: four points)
  double diameter = 0.060;        // m, workpiece
  double height = 0.010;          // m, workpiece
  int width = 1280;               // px
  int height_px = 720;            // px
  double fovy_deg = 60.0;         // vertical field of view, deg
  double noise_sigma = 2.0;       // pixel noise, 8-bit grey levels
  double pose_noise = 0.0;        // m, std of the error added to each reported camera position
  std::uint64_t seed = 1;         // scene (texture), pixel noise and pose noise
  Render render;                  // backend, shadows, anti-aliasing
  perception::MotionStereoParams faithful = perception::MotionStereoParams::paper();
  perception::MotionStereoParams improved = perception::MotionStereoParams::improved();
  bool faithful_sgbm = true;  // also run the faithful method with StereoSGBM
  std::string image_dir;      // when set, each distance's frames are written there as PNG
};

// One method's answer at one distance.
struct MotionStereoMethodRow {
  bool ok = false;
  std::vector<std::string> flags;
  double distance_mm = 0.0;         // measured
  double distance_error_pct = 0.0;  // |measured - true| / true * 100
  double diameter_mm = 0.0;
  double diameter_error_pct = 0.0;
  double d_m_px = 0.0;  // combined parallax
  int pairs = 0;        // pairs with a valid parallax
  double ms = 0.0;      // pipeline time
};

struct MotionStereoRow {
  double distance_mm = 0.0;  // true, camera centre to the top face
  double diameter_mm = 0.0;  // true
  bool has_paper = false;    // the paper has a row at this distance
  PaperMotionStereoRow paper;
  std::vector<MotionStereoMethodRow> methods;  // in MotionStereoReport::methods order
};

struct MotionStereoReport {
  MotionStereoExperimentOptions options;  // resolved (distances filled in)
  perception::CameraModel camera;         // the bench camera's intrinsics
  std::vector<std::string> methods;       // "faithful (BM)", ["faithful (SGBM)",] "improved"
  std::vector<MotionStereoRow> rows;
  std::string backend;     // GL backend description
  double render_ms = 0.0;  // total rendering time
  // largest errors of a method over all rows, %; +inf if any row failed
  double max_distance_error_pct(int method) const;
  double max_diameter_error_pct(int method) const;
};

// Builds the bench (one cylinder on the table, a free camera written through cam_pos), renders
// each distance's K frames and runs every method. Throws GlContextError if no GL backend starts,
// std::invalid_argument for options out of range (frames < 2, travel <= 0, empty image).
MotionStereoReport run_motion_stereo_experiment(const MotionStereoExperimentOptions& options);

// The report as a Markdown section: setup, the table (paper beside each method, distance and
// diameter with their relative errors), maxima and notes on the paper's own numbers.
std::string motion_stereo_table_markdown(const MotionStereoReport& report);

}  // namespace twinpick::sim
