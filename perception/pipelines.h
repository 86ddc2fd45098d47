// The pipeline registry: every perception pipeline, looked up by its scenario name. This is the
// one place a pipeline is registered (name, one-line description, factory, and for the face
// pipelines the face sizes they accept).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "perception/depth_clusters.h"
#include "perception/mono_plane.h"
#include "perception/motion_stereo.h"
#include "perception/pipeline.h"
#include "perception/qr.h"
#include "perception/stereo_quad.h"

namespace twinpick::perception {

// The parameters of every pipeline (a scenario carries all of them; the chosen one is used;
// motion_stereo's parcels target also segments its faces with mono_plane's).
struct PipelineSettings {
  StereoQuadParams stereo_quad;
  MonoPlaneParams mono_plane;
  MotionStereoParams motion_stereo = MotionStereoParams::improved();
  QrParams qr;
  DepthClustersParams depth_clusters;
};

struct PipelineInfo {
  std::string name;
  std::string description;
};

// The sizes of face a pipeline that finds parcels by their faces accepts: its faces' long side
// must be at least `least` and no side longer than `most` (m). The keys name the parameters
// within the pipeline's settings block (scenario perception.<pipeline>.<key>).
struct FaceSides {
  double least = 0.0, most = 0.0;
  std::string least_key, most_key;
};

// Registered pipelines, in a stable order.
const std::vector<PipelineInfo>& pipelines();

// True if `name` is registered.
bool has_pipeline(const std::string& name);

// The face sizes pipeline `name` accepts with `settings`; nullopt for one that does not find
// parcels by a face's sides (qr, motion_stereo, an unknown name).
std::optional<FaceSides> face_sides(const std::string& name, const PipelineSettings& settings);

// The pipeline `name` with its parameters from `settings`. Throws std::invalid_argument naming
// the known pipelines if `name` is not one of them, or saying which parameter is invalid.
std::unique_ptr<Pipeline> make_pipeline(const std::string& name, const PipelineSettings& settings);

}  // namespace twinpick::perception
