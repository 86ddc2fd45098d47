// `twinpick run`: one sorting episode in the simulator, end to end. The scenario's scene is
// built and settled, the rig calibrated (or its calibration file read), and the real stack
// (perception pipeline, QR reading, IK, trajectories, the cell state machine in control/cell)
// drives sim::SimArm through the ArmDriver seam, seeing only rendered images. Afterwards the
// evaluator, the only code here that reads ground truth, finds where every parcel ended up and
// writes report.json (docs/episode_report.md), junit.xml, keyframes, the resolved scenario and
// report.html into one directory, and checks the scenario's expect: block.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "control/cell/cell.h"
#include "perception/qr.h"
#include "sim/ground_truth.h"
#include "sim/scenario.h"
#include "sim/world.h"

namespace twinpick::sim {

struct EpisodeOptions {
  std::string out_dir = "out/run";
  bool use_cache = true;  // settle and calibration caches
  bool html = true;       // report.html
  std::optional<bool> video;  // overrides scenario.episode.video
  // progress: called after every parcel released and at the end (done, expected total)
  std::function<void(int done, int total, double sim_time)> progress;
  std::function<void(const std::string&)> log;  // one line per cell event, when set
};

struct ExpectCheck {
  std::string name;
  std::string limit;  // as written in the scenario
  std::string value;  // measured
  bool passed = false;
};

struct EpisodeSummary {
  // parcels_total: those on the table when the episode began; off_table: those the scene's
  // settle left off it (outcome "off_table", not counted in parcels_total or sorted_fraction)
  int parcels_total = 0, sorted = 0, mis_sorted = 0, dropped = 0, left = 0, off_table = 0;
  double sorted_fraction = 0.0;
  int picks_attempted = 0, picks_succeeded = 0;
  double first_try_success_rate = 0.0, pick_success_rate = 0.0;
  double cycle_mean_s = 0.0, cycle_p95_s = 0.0;
  double cycle_perception_mean_s = 0.0, cycle_planning_mean_s = 0.0, cycle_motion_mean_s = 0.0;
  double picks_per_hour = 0.0;
  double sim_time_s = 0.0, wall_time_s = 0.0, real_time_factor = 0.0;
  int perception_calls = 0;
  double perception_wall_ms_mean = 0.0, planning_wall_ms_mean = 0.0;
  double centre_error_median_mm = -1.0, centre_error_p95_mm = -1.0;  // -1: none measured
  int labels_read = 0, labels_wrong = 0;
};

struct EpisodeResult {
  bool passed = false;  // every expect check passed and the driver did not fault
  std::string stop_reason;
  std::string message;
  EpisodeSummary summary;
  std::vector<ExpectCheck> expect;
  std::vector<std::string> left_reasons;  // "P0003: not detected", one per parcel left
  std::vector<std::string> files;         // written, relative to out_dir
};

// The cell as the scenario installs it (bins, table, base, home, tool point, jaw geometry, motion
// and budget settings; the label camera left to the caller): what `twinpick run` and `twinpick
// deploy` both drive. `world` is the scenario's scene (its robot base and tool point are read).
cell::CellConfig cell_config(const Scenario& scenario, const World& world);

// The bin a parcel belongs in: its label's bin if the label can be read (not damaged, and on
// the top face as the parcel lay when it was last picked: the episode passes that state in
// `as_picked`; or read correctly by the stack wherever it faced), else the (first) reject bin.
// A parcel rejected with its label on a side may land label up in the reject bin: no mis-sort.
int expected_bin(const ParcelTruth& as_picked, const Scenario& scenario, bool read_correctly);

// The label reader's settings for the cell: the scenario's qr settings on `camera`, at the
// printed label size.
perception::QrParams label_reader(const Scenario& scenario, const std::string& camera);

// Runs the episode. Throws ScenarioError for scenario problems (e.g. a calibration file that is
// missing), std::runtime_error for I/O or rendering failures; what the world does (a failed
// grasp, an unreachable parcel, a fault) is in the result, never an exception. The report is
// written even when checks fail.
EpisodeResult run_episode(const Scenario& scenario, const EpisodeOptions& options);

}  // namespace twinpick::sim
