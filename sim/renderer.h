// Off-screen rendering of the scene's cameras, with pixels that agree with the OpenCV camera
// model the renderer publishes (K with fx = fy = (H/2)/tan(fovy/2), cx = (W-1)/2,
// cy = (H-1)/2; dist = (k1, k2, 0, 0, 0)).
//
// Colour images are rendered with the scenario's anti-aliasing; depth and segmentation are
// rendered in a separate pass without multisampling (multisampled depth is biased and wrong at
// occlusion edges). Radial distortion is applied after rendering: the pinhole image is rendered
// on a larger canvas with the same focal length and resampled at the undistorted position of
// each output pixel. Pixel noise is added last, from a seed, so renders are deterministic.
#pragma once

#include <mujoco/mujoco.h>

#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "perception/camera.h"
#include "sim/gl_context.h"
#include "sim/world.h"

namespace twinpick::sim {

// Segmentation value of pixels that show no parcel.
constexpr int kSegBackground = 0;

struct RenderedView {
  std::string camera;
  perception::CameraModel model;
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
  cv::Mat bgr;    // CV_8UC3, distortion and noise applied
  cv::Mat depth;  // CV_32F metres along the optical axis, 0 = no return (truth pass only)
  cv::Mat seg;    // CV_32S: parcel index + 1 per pixel, kSegBackground elsewhere (truth pass only)
};

struct RenderTimings {
  double color_ms = 0.0;  // last colour pass (render + read + post-processing)
  double truth_ms = 0.0;  // last depth + segmentation pass
};

class Renderer {
 public:
  // Creates the GL context (render.backend) and MuJoCo render contexts for this world's model.
  // Throws GlContextError if the backend cannot start.
  Renderer(const World& world, const Render& options);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // The published model of a scene camera (what cameras.yaml says).
  static perception::CameraModel camera_model(const CameraSpec& camera);

  // Renders one camera at the world's current state. `truth` adds depth and segmentation.
  // `noise_seed` seeds the pixel noise (same seed, same image).
  RenderedView render(World& world, const CameraSpec& camera, bool truth, std::uint64_t noise_seed);

  // A perspective view from a free camera (for docs and reports), BGR.
  cv::Mat render_overview(World& world, const Eigen::Vector3d& lookat, double distance,
                          double azimuth_deg, double elevation_deg, int width, int height);

  std::string backend_description() const { return gl_->description(); }
  const RenderTimings& timings() const { return timings_; }

 private:
  struct Distortion {
    cv::Mat map_x, map_y;  // CV_32F, output size: canvas pixel sampled by each output pixel
  };
  const Distortion& distortion_for(const CameraSpec& camera);
  void draw(World& world, const mjvCamera& cam, mjrContext* con, int width, int height,
            bool segment);

  std::unique_ptr<GlContext> gl_;
  mjvScene scene_;
  mjvOption option_;
  mjrContext color_context_;
  mjrContext truth_context_;
  bool separate_truth_context_ = false;
  std::map<std::string, Distortion> distortion_;
  // read-back buffers, reused frame to frame (a 1280x720 frame is 2.8 MB of RGB + 3.7 MB depth)
  std::vector<unsigned char> rgb_buffer_;
  std::vector<float> depth_buffer_;
  RenderTimings timings_;
};

}  // namespace twinpick::sim
