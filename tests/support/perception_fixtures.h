// Rendered scenes for perception tests (header-only: the support library stays free of sim).
// The calibration built here is the simulator's truth: fine for testing a pipeline in isolation,
// never what the product uses (twinpick perceive calibrates from rendered boards).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "perception/calibration_types.h"
#include "perception/pipeline.h"
#include "sim/ground_truth.h"
#include "sim/renderer.h"
#include "sim/scenario.h"
#include "sim/scene.h"
#include "sim/settle.h"
#include "sim/world.h"

namespace twinpick::testing {

// The true calibration of the world's cameras: intrinsics as published, fixed cameras' X_WC,
// wrist cameras' pose in their link, and stereo pairs "<rig>" from "<rig>_left"/"<rig>_right".
inline perception::RigCalibration truth_calibration(const sim::World& world) {
  perception::RigCalibration cal;
  cal.source = "simulator truth (tests only)";
  for (const auto& spec : world.spec().cameras) {
    perception::CalibratedCamera cam;
    cam.name = spec.name;
    cam.parent = spec.parent_link;
    cam.model = sim::Renderer::camera_model(spec);
    const Eigen::Isometry3d X_WC = world.X_WC(world.camera_id(spec.name));
    cam.X_WC = X_WC;
    if (!spec.parent_link.empty()) {
      const int body = mj_name2id(world.model(), mjOBJ_BODY, spec.parent_link.c_str());
      cam.X_LC = world.X_WB(body).inverse() * X_WC;
    }
    cal.cameras.push_back(cam);
  }
  for (const auto& spec : world.spec().cameras) {
    const std::string& n = spec.name;
    if (n.size() > 5 && n.compare(n.size() - 5, 5, "_left") == 0) {
      const std::string rig = n.substr(0, n.size() - 5);
      const auto* left = cal.camera(rig + "_left");
      const auto* right = cal.camera(rig + "_right");
      if (!left || !right) continue;
      perception::StereoPair pair;
      pair.name = rig;
      pair.left = left->name;
      pair.right = right->name;
      pair.X_LR = left->X_WC.inverse() * right->X_WC;
      cal.stereo.push_back(pair);
    }
  }
  return cal;
}

// A built, settled and rendered scene with its ground truth. The renderer stays alive so that a
// test can move the arm (world->data()->qpos, mj_forward) and render again.
struct RenderedScene {
  sim::Scenario scenario;
  std::unique_ptr<sim::World> world;
  std::unique_ptr<sim::Renderer> renderer;
  sim::GroundTruth truth;
  std::vector<sim::RenderedView> views;  // every scene camera, truth pass included
  perception::RigCalibration calibration;  // simulator truth

  const sim::RenderedView& view(const std::string& camera) const {
    for (const auto& v : views)
      if (v.camera == camera) return v;
    throw std::runtime_error("no rendered view '" + camera + "'");
  }
  const sim::CameraSpec& camera_spec(const std::string& camera) const {
    for (const auto& c : world->spec().cameras)
      if (c.name == camera) return c;
    throw std::runtime_error("no camera '" + camera + "'");
  }
  // renders one camera at the world's current state (colour + truth)
  sim::RenderedView render(const std::string& camera, std::uint64_t noise_seed = 1) {
    return renderer->render(*world, camera_spec(camera), true, noise_seed);
  }
  // a frame as a camera delivers it: colour only, model and pose from `calibration`
  static perception::Frame frame_of(const sim::RenderedView& v, const perception::RigCalibration& cal) {
    perception::Frame f;
    f.camera = v.camera;
    f.bgr = v.bgr;
    const auto* cam = cal.camera(v.camera);
    f.model = cam ? cam->model : v.model;
    f.X_WC = v.X_WC;  // wrist cameras: callers compose FK * X_LC when they test hand-eye use
    if (cam && cam->parent.empty()) f.X_WC = cam->X_WC;
    return f;
  }
  // every rendered view as frames, with the truth calibration
  perception::PerceptionInput input() const {
    perception::PerceptionInput in;
    for (const auto& v : views) in.frames.push_back(frame_of(v, calibration));
    in.calibration = &calibration;
    in.table_z = scenario.cell.table.top_z;
    return in;
  }
};

// Builds, settles (cached in $TWINPICK_CACHE_DIR when set) and renders every camera.
inline RenderedScene render_scene(const sim::Scenario& scenario) {
  RenderedScene rs;
  rs.scenario = scenario;
  rs.world = std::make_unique<sim::World>(sim::build_scene(scenario));
  sim::settle(*rs.world, scenario.parcels.settle, sim::settle_cache_dir());
  rs.renderer = std::make_unique<sim::Renderer>(*rs.world, scenario.render);
  rs.truth = sim::compute_ground_truth(*rs.world, scenario);
  std::uint64_t seed = scenario.seed * 7919ull;
  for (const auto& cam : rs.world->spec().cameras) {
    rs.views.push_back(rs.renderer->render(*rs.world, cam, true, seed++));
    sim::add_visibility(&rs.truth, rs.views.back());
  }
  rs.calibration = truth_calibration(*rs.world);
  return rs;
}

}  // namespace twinpick::testing
