#include "perception/pipelines.h"

#include <functional>
#include <stdexcept>

namespace twinpick::perception {
namespace {

struct Entry {
  PipelineInfo info;
  std::function<std::unique_ptr<Pipeline>(const PipelineSettings&)> make;
};

const std::vector<Entry>& registry() {
  static const std::vector<Entry> entries = {
      {{"stereo_quad",
        "first paper: Harris + Canny + chain-code quadrilaterals, stereo triangulation"},
       [](const PipelineSettings& s) { return std::make_unique<StereoQuadPipeline>(s.stereo_quad); }},
      {{"mono_plane", "third paper: binarization + min-area rectangles on the known table plane"},
       [](const PipelineSettings& s) { return std::make_unique<MonoPlanePipeline>(s.mono_plane); }},
      {{"motion_stereo", "second paper: wrist camera moved along a line, parallax ranging"},
       [](const PipelineSettings& s) {
         // the parcels target finds its faces with mono_plane's settings
         MotionStereoParams p = s.motion_stereo;
         p.faces = s.mono_plane;
         p.faces.camera = p.camera;
         return std::make_unique<MotionStereoPipeline>(p);
       }},
      {{"qr", "QR labels (WeChat decoder): payload and label pose"},
       [](const PipelineSettings& s) { return std::make_unique<QrPipeline>(s.qr); }},
      {{"depth_clusters",
        "3-D baseline: SGBM point cloud, table RANSAC, clustering, top-face box fit"},
       [](const PipelineSettings& s) {
         return std::make_unique<DepthClustersPipeline>(s.depth_clusters);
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

std::unique_ptr<Pipeline> make_pipeline(const std::string& name, const PipelineSettings& settings) {
  for (const auto& e : registry())
    if (e.info.name == name) return e.make(settings);
  std::string known;
  for (const auto& e : registry()) known += (known.empty() ? "" : ", ") + e.info.name;
  throw std::invalid_argument("unknown pipeline '" + name + "' (known: " + known + ")");
}

}  // namespace twinpick::perception
