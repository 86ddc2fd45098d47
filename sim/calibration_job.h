// `twinpick calibrate` in simulation: render a calibration session of a scenario's cell (a board
// on a mocap body in front of the fixed cameras, lying on the table for extrinsics, and under the
// wrist camera while the arm moves), write it as a session folder exactly as a physical rig
// would (perception/calibration.h), calibrate it with perception::calibrate_session, and compare
// the result with the simulator's truth (only sim knows it).
//
// Outputs in out_dir: session/ (session.yaml + <camera>/*.png; absent when served from the
// cache), calibration.yaml (what the stack uses), calibration_report.json (per-step RMS, views
// used and rejected, the errors against truth and whether the targets are met).
// Cache: <settle_cache_dir()>/calibration/<fingerprint>/ holds calibration.yaml and the report,
// keyed by everything the renders depend on (cameras, robot, cell, lighting, render settings,
// the job's options, MuJoCo and OpenCV versions), not by the parcels or the seed.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "perception/calibration.h"
#include "sim/scenario.h"

namespace twinpick::sim {

struct CalibrationJobOptions {
  std::string out_dir = "out/calibration";
  perception::BoardKind board = perception::BoardKind::kCharuco;
  int board_poses = 18;  // free-hand board poses per fixed camera (per stereo rig: seen by both)
  int table_poses = 3;   // board lying on the table at known poses (extrinsics)
  int arm_poses = 16;    // arm poses per wrist camera, board on the table (hand-eye)
  bool use_cache = true;
  perception::CalibrateOptions calibrate;
};

// Errors of a calibrated camera against the simulator's truth.
struct CameraCalibrationError {
  std::string camera;
  bool wrist = false;
  double fx_rel = 0.0, fy_rel = 0.0, cx_rel = 0.0, cy_rel = 0.0;  // estimate / truth - 1
  double rms_px = 0.0;                                              // intrinsic reprojection RMS
  double translation_mm = 0.0;  // fixed: |X_WC| translation error; wrist: hand-eye X_LC, mm
  double rotation_deg = 0.0;    // same, rotation angle, deg
};

struct StereoCalibrationError {
  std::string pair;
  double baseline_mm = 0.0;     // |T| estimate - truth, mm
  double translation_mm = 0.0;  // |t_LR estimate - t_LR truth|, mm
  double rotation_deg = 0.0;    // R_LR angle error, deg
  double rms_px = 0.0;
};

// The targets: reprojection RMS <= 0.15 px; fx, fy, cx, cy within 0.3 %; stereo baseline
// within 0.3 mm; hand-eye translation <= 1.5 mm and rotation <= 0.15 deg.
struct CalibrationTargets {
  double rms_px = 0.15;
  double intrinsic_rel = 0.003;
  double baseline_mm = 0.3;
  double hand_eye_mm = 1.5;
  double hand_eye_deg = 0.15;
};

struct CalibrationJobReport {
  bool from_cache = false;
  std::string cache_dir;         // "" when caching is off or unavailable
  std::string calibration_file;  // out_dir/calibration.yaml
  std::string session_dir;       // out_dir/session ("" when served from the cache)
  std::uint64_t fingerprint = 0;
  int images = 0;           // rendered (0 from the cache)
  double render_s = 0.0;    // building the scene, posing and rendering
  double calibrate_s = 0.0; // calibrate_session
  double total_s = 0.0;
  std::vector<perception::CalibrationStep> steps;
  std::vector<CameraCalibrationError> cameras;
  std::vector<StereoCalibrationError> stereo;
  bool meets_targets = false;
  std::vector<std::string> target_failures;  // "wrist: hand-eye rotation 0.21 deg > 0.15"
};

// The cache key of a scenario's calibration with these options.
std::uint64_t calibration_fingerprint(const Scenario& scenario, const CalibrationJobOptions& options);

// Runs the job (see the file comment). Throws ScenarioError for scenario problems (no camera, an
// arm that cannot show the board to its wrist camera from enough poses) and std::runtime_error
// for rendering, calibration or I/O failures (the message names the camera or file).
CalibrationJobReport run_calibration_job(const Scenario& scenario,
                                         const CalibrationJobOptions& options);

// Errors of `calibration` against the truth of the scenario's cell, and the target check.
void compare_with_truth(const Scenario& scenario, const perception::RigCalibration& calibration,
                        const CalibrationTargets& targets, CalibrationJobReport* report);

}  // namespace twinpick::sim
