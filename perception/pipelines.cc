#include "perception/pipelines.h"

#include <functional>
#include <stdexcept>

namespace twinpick::perception {
namespace {

struct Entry {
  PipelineInfo info;
  std::function<std::unique_ptr<Pipeline>(const PipelineSettings&)> make;
  std::function<FaceSides(const PipelineSettings&)> sides;  // empty: no face sizes
};

const std::vector<Entry>& registry() {
  static const std::vector<Entry> entries = {
      {{"stereo_quad",
        "first paper: Harris + Canny + chain-code quadrilaterals, stereo triangulation"},
       [](const PipelineSettings& s) {
         return std::make_unique<StereoQuadPipeline>(s.stereo_quad);
       },
       [](const PipelineSettings& s) {
         return FaceSides{s.stereo_quad.min_side, s.stereo_quad.max_side, "min_side", "max_side"};
       }},
      {{"mono_plane", "third paper: binarization + min-area rectangles on the known table plane"},
       [](const PipelineSettings& s) { return std::make_unique<MonoPlanePipeline>(s.mono_plane); },
       [](const PipelineSettings& s) {
         return FaceSides{s.mono_plane.min_side, s.mono_plane.max_side, "min_side", "max_side"};
       }},
      {{"motion_stereo", "second paper: wrist camera moved along a line, parallax ranging"},
       [](const PipelineSettings& s) {
         // the parcels target finds its faces with mono_plane's settings
         MotionStereoParams p = s.motion_stereo;
         p.faces = s.mono_plane;
         p.faces.camera = p.camera;
         return std::make_unique<MotionStereoPipeline>(p);
       },
       nullptr},
      {{"qr", "QR labels (WeChat decoder): payload and label pose"},
       [](const PipelineSettings& s) { return std::make_unique<QrPipeline>(s.qr); },
       nullptr},
      {{"depth_clusters",
        "3-D baseline: SGBM point cloud, table RANSAC, clustering, top-face box fit"},
       [](const PipelineSettings& s) {
         return std::make_unique<DepthClustersPipeline>(s.depth_clusters);
       },
       [](const PipelineSettings& s) {
         // (a face's long side below min_long_side is a label or a sliver)
         return FaceSides{s.depth_clusters.min_long_side, s.depth_clusters.max_side,
                          "min_long_side", "max_side"};
       }},
  };
  return entries;
}

}  // namespace

const std::vector<PipelineInfo>& pipelines() {
  static const std::vector<PipelineInfo> infos = [] {
    std::vector<PipelineInfo> out;
    for (const auto& e : registry()) out.push_back(e.info);
    return out;
  }();
  return infos;
}

bool has_pipeline(const std::string& name) {
  for (const auto& e : registry())
    if (e.info.name == name) return true;
  return false;
}

std::optional<FaceSides> face_sides(const std::string& name, const PipelineSettings& settings) {
  for (const auto& e : registry())
    if (e.info.name == name && e.sides) return e.sides(settings);
  return std::nullopt;
}

std::unique_ptr<Pipeline> make_pipeline(const std::string& name, const PipelineSettings& settings) {
  for (const auto& e : registry())
    if (e.info.name == name) return e.make(settings);
  std::string known;
  for (const auto& e : registry()) known += (known.empty() ? "" : ", ") + e.info.name;
  throw std::invalid_argument("unknown pipeline '" + name + "' (known: " + known + ")");
}

}  // namespace twinpick::perception
