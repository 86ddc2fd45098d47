// The pipeline seam: a named, parameterized method that turns calibrated frames into parcel
// detections. Pipelines are const objects (model), so one instance may run on several threads;
// scratch state lives inside run(). They are looked up by name in one registry
// (perception/pipelines.h).
#pragma once

#include <string>
#include <vector>

#include "perception/calibration_types.h"
#include "perception/camera.h"
#include "perception/detection.h"

namespace twinpick::perception {

// Everything a pipeline may use. The frames' models and poses come from the calibration
// (never the simulator's truth). `table_z` is the cell's known table height in W.
struct PerceptionInput {
  std::vector<Frame> frames;  // any cameras; a motion sequence is several frames of one camera
  const RigCalibration* calibration = nullptr;  // intrinsics, stereo pairs, hand-eye
  double table_z = 0.0;                         // m, height of the table plane in W (z up)

  // the first frame of `camera`, or nullptr
  const Frame* frame(const std::string& camera) const;
  // every frame of `camera`, in order
  std::vector<const Frame*> frames_of(const std::string& camera) const;
};

class Pipeline {
 public:
  virtual ~Pipeline() = default;
  virtual std::string name() const = 0;
  // The cameras this pipeline reads (frames it needs in PerceptionInput).
  virtual std::vector<std::string> cameras() const = 0;
  // Never throws for bad images (dark, empty, noisy): returns an empty or flagged result.
  // Throws std::invalid_argument only for a programming error (no calibration given).
  virtual PerceptionResult run(const PerceptionInput& input) const = 0;
};

}  // namespace twinpick::perception
