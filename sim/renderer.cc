#include "sim/renderer.h"

#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace twinpick::sim {

namespace {

constexpr double kPi = 3.14159265358979323846;

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

double focal_length(const CameraSpec& c) {
  return (c.height / 2.0) / std::tan(c.fovy_deg * kPi / 360.0);
}

}  // namespace

perception::CameraModel Renderer::camera_model(const CameraSpec& c) {
  perception::CameraModel model;
  model.size = cv::Size(c.width, c.height);
  const double f = focal_length(c);
  model.K = cv::Matx33d(f, 0, (c.width - 1) / 2.0, 0, f, (c.height - 1) / 2.0, 0, 0, 1);
  model.dist = (cv::Mat_<double>(1, 5) << c.k1, c.k2, 0.0, 0.0, 0.0);
  return model;
}

Renderer::Renderer(const World& world, const Render& options) {
  const mjModel* m = world.model();
  // checked before anything is allocated (a throwing constructor runs no destructor)
  if (m->vis.global.offwidth < world.spec().offscreen_width ||
      m->vis.global.offheight < world.spec().offscreen_height) {
    throw GlContextError("render: the model's off-screen buffer " +
                         std::to_string(m->vis.global.offwidth) + "x" +
                         std::to_string(m->vis.global.offheight) + " is smaller than the " +
                         std::to_string(world.spec().offscreen_width) + "x" +
                         std::to_string(world.spec().offscreen_height) + " its cameras need");
  }
  gl_ = make_gl_context(options.backend);
  mjv_defaultScene(&scene_);
  mjv_makeScene(m, &scene_, 2 * m->ngeom + 200);
  mjv_defaultOption(&option_);
  mjr_defaultContext(&color_context_);
  mjr_defaultContext(&truth_context_);
  // colour context: the model's multisampling; truth context: none (exact depth and ids)
  mjr_makeContext(m, &color_context_, mjFONTSCALE_100);
  if (m->vis.quality.offsamples > 0) {
    mjModel* copy = mj_copyModel(nullptr, m);
    copy->vis.quality.offsamples = 0;
    mjr_makeContext(copy, &truth_context_, mjFONTSCALE_100);
    mj_deleteModel(copy);
    separate_truth_context_ = true;
  }
}

Renderer::~Renderer() {
  gl_->make_current();
  mjr_freeContext(&color_context_);
  if (separate_truth_context_) mjr_freeContext(&truth_context_);
  mjv_freeScene(&scene_);
}

void Renderer::draw(World& world, const mjvCamera& cam, mjrContext* con, int width, int height,
                    bool segment) {
  mjvCamera c = cam;
  mjv_updateScene(world.model(), world.data(), &option_, nullptr, &c, mjCAT_ALL, &scene_);
  scene_.flags[mjRND_SEGMENT] = segment ? 1 : 0;
  scene_.flags[mjRND_IDCOLOR] = segment ? 1 : 0;
  mjr_setBuffer(mjFB_OFFSCREEN, con);
  mjr_render(mjrRect{0, 0, width, height}, &scene_, con);
  scene_.flags[mjRND_SEGMENT] = 0;
  scene_.flags[mjRND_IDCOLOR] = 0;
}

const Renderer::Distortion& Renderer::distortion_for(const CameraSpec& c) {
  auto it = distortion_.find(c.name);
  if (it != distortion_.end()) return it->second;
  Distortion dist;
  dist.map_x.create(c.height, c.width, CV_32F);
  dist.map_y.create(c.height, c.width, CV_32F);
  const double f = focal_length(c);
  const double cx = (c.width - 1) / 2.0, cy = (c.height - 1) / 2.0;
  const double cx_canvas = (c.render_width - 1) / 2.0, cy_canvas = (c.render_height - 1) / 2.0;
  for (int v = 0; v < c.height; ++v) {
    for (int u = 0; u < c.width; ++u) {
      // invert r_d = r (1 + k1 r^2 + k2 r^4) by Newton on the radius
      const double xd = (u - cx) / f, yd = (v - cy) / f;
      const double rd = std::sqrt(xd * xd + yd * yd);
      double r = rd;
      for (int i = 0; i < 20 && rd > 0; ++i) {
        const double r2 = r * r;
        const double g = r * (1 + c.k1 * r2 + c.k2 * r2 * r2) - rd;
        const double dg = 1 + 3 * c.k1 * r2 + 5 * c.k2 * r2 * r2;
        const double step = g / dg;
        r -= step;
        if (std::abs(step) < 1e-15) break;
      }
      const double scale = rd > 0 ? r / rd : 1.0;
      dist.map_x.at<float>(v, u) = static_cast<float>(cx_canvas + f * xd * scale);
      dist.map_y.at<float>(v, u) = static_cast<float>(cy_canvas + f * yd * scale);
    }
  }
  return distortion_.emplace(c.name, std::move(dist)).first->second;
}

RenderedView Renderer::render(World& world, const CameraSpec& c, bool truth,
                              std::uint64_t noise_seed) {
  gl_->make_current();
  RenderedView view;
  view.camera = c.name;
  view.model = camera_model(c);
  const int cam_id = world.camera_id(c.name);
  view.X_WC = world.X_WC(cam_id);
  mjvCamera cam;
  mjv_defaultCamera(&cam);
  cam.type = mjCAMERA_FIXED;
  cam.fixedcamid = cam_id;
  const int w = c.render_width, h = c.render_height;
  const bool distorted = w != c.width || h != c.height || c.k1 != 0.0 || c.k2 != 0.0;

  auto t0 = std::chrono::steady_clock::now();
  std::vector<unsigned char>& rgb = rgb_buffer_;
  rgb.resize(static_cast<std::size_t>(w) * h * 3);
  draw(world, cam, &color_context_, w, h, false);
  mjr_readPixels(rgb.data(), nullptr, mjrRect{0, 0, w, h}, &color_context_);
  cv::Mat canvas(h, w, CV_8UC3, rgb.data());
  cv::Mat bgr;
  cv::cvtColor(canvas, bgr, cv::COLOR_RGB2BGR);
  cv::flip(bgr, bgr, 0);  // OpenGL rows are bottom-up: flipped here and nowhere else
  if (distorted) {
    const Distortion& d = distortion_for(c);
    cv::Mat out;
    cv::remap(bgr, out, d.map_x, d.map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    bgr = out;
  }
  if (c.noise_sigma > 0) {
    cv::RNG rng(noise_seed ^ 0x5DEECE66Dull);
    cv::Mat noise(bgr.size(), CV_32FC3);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, c.noise_sigma);
    cv::Mat f;
    bgr.convertTo(f, CV_32FC3);
    f += noise;
    f.convertTo(bgr, CV_8UC3);  // rounds and saturates
  }
  view.bgr = bgr;
  timings_.color_ms = ms_since(t0);

  if (truth) {
    t0 = std::chrono::steady_clock::now();
    mjrContext* con = separate_truth_context_ ? &truth_context_ : &color_context_;
    std::vector<unsigned char>& ids = rgb_buffer_;  // the colour pass is done with it
    std::vector<float>& depth_buffer = depth_buffer_;
    ids.resize(static_cast<std::size_t>(w) * h * 3);
    depth_buffer.resize(static_cast<std::size_t>(w) * h);
    draw(world, cam, con, w, h, true);
    mjr_readPixels(ids.data(), depth_buffer.data(), mjrRect{0, 0, w, h}, con);
    const mjModel* m = world.model();
    const double zn = m->vis.map.znear * m->stat.extent;
    const double zf = m->vis.map.zfar * m->stat.extent;
    cv::Mat depth(h, w, CV_32F), seg(h, w, CV_32S);
    for (int y = 0; y < h; ++y) {
      const int src_row = h - 1 - y;  // bottom-up
      for (int x = 0; x < w; ++x) {
        const std::size_t i = static_cast<std::size_t>(src_row) * w + x;
        const double dv = depth_buffer[i];
        depth.at<float>(y, x) =
            dv >= 1.0 ? 0.0f : static_cast<float>(zn * zf / (zf - dv * (zf - zn)));
        const int id = ids[3 * i] + ids[3 * i + 1] * 256 + ids[3 * i + 2] * 65536 - 1;
        int value = kSegBackground;
        if (id >= 0 && id < scene_.ngeom) {
          const mjvGeom& g = scene_.geoms[id];
          if (g.objtype == mjOBJ_GEOM && g.objid >= 0 && g.objid < m->ngeom) {
            const int parcel = world.parcel_of_body(m->geom_bodyid[g.objid]);
            if (parcel >= 0) value = parcel + 1;
          }
        }
        seg.at<int>(y, x) = value;
      }
    }
    if (distorted) {
      const Distortion& d = distortion_for(c);
      cv::Mat depth_out, seg_out;
      cv::remap(depth, depth_out, d.map_x, d.map_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT);
      cv::remap(seg, seg_out, d.map_x, d.map_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT);
      depth = depth_out;
      seg = seg_out;
    }
    view.depth = depth;
    view.seg = seg;
    timings_.truth_ms = ms_since(t0);
  }
  return view;
}

cv::Mat Renderer::render_overview(World& world, const Eigen::Vector3d& lookat, double distance,
                                  double azimuth_deg, double elevation_deg, int width, int height) {
  gl_->make_current();
  width = std::min(width, color_context_.offWidth);
  height = std::min(height, color_context_.offHeight);
  mjvCamera cam;
  mjv_defaultCamera(&cam);
  cam.type = mjCAMERA_FREE;
  for (int k = 0; k < 3; ++k) cam.lookat[k] = lookat[k];
  cam.distance = distance;
  cam.azimuth = azimuth_deg;
  cam.elevation = elevation_deg;
  draw(world, cam, &color_context_, width, height, false);
  rgb_buffer_.resize(static_cast<std::size_t>(width) * height * 3);
  mjr_readPixels(rgb_buffer_.data(), nullptr, mjrRect{0, 0, width, height}, &color_context_);
  cv::Mat bgr;
  cv::cvtColor(cv::Mat(height, width, CV_8UC3, rgb_buffer_.data()), bgr, cv::COLOR_RGB2BGR);
  cv::flip(bgr, bgr, 0);
  return bgr;
}

}  // namespace twinpick::sim
