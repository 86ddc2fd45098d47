// Camera model vs pixels: projection of known points, depth of known planes, segmentation ids.
#include "sim/renderer.h"

#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "sim/scene.h"
#include "tests/support/sim_fixtures.h"

namespace twinpick::sim {
namespace {

using testing::small_scenario;
using testing::with_world_xml;

// one fixed camera looking straight down from `height` above the table centre
Scenario top_camera_scenario(double height, double fovy, int w, int h, Distortion dist = {}) {
  Scenario s = small_scenario(0);
  s.cameras.clear();
  Camera c;
  c.name = "probe";
  c.kind = CameraKind::kFixed;
  c.width = w;
  c.height = h;
  c.fovy = fovy;
  c.distortion = dist;
  c.pose.position = {0.6, 0.0, height};
  c.pose.look_at = Vec3{0.6, 0.0, 0.0};
  c.pose.up = {1.0, 0.0, 0.0};
  s.cameras.push_back(c);
  s.render.antialias = 0;
  s.render.shadows = false;
  // no lights: emissive probes show their flat colour on a black table, whatever the shading
  s.lighting.lights.clear();
  s.lighting.ambient = 0.0;
  s.robot.home = {3.14159, -1.5708, 0.0, -1.5708, 0.0, 0.0};
  return s;
}

struct Sphere {
  Eigen::Vector3d p_W;
  int id;
};

// renders red spheres (unlit, emission) on the grey table and returns the centroid of each
// sphere's pixels, found by its segmentation-free colour blob nearest the projection
std::vector<std::pair<cv::Point2d, cv::Point2d>> sphere_centroids(
    const Scenario& s, const std::vector<Sphere>& spheres, double radius) {
  std::string xml;
  for (const auto& sp : spheres) {
    xml += "    <geom name=\"probe_" + std::to_string(sp.id) + "\" type=\"sphere\" size=\"" +
           std::to_string(radius) + "\" pos=\"" + std::to_string(sp.p_W.x()) + " " +
           std::to_string(sp.p_W.y()) + " " + std::to_string(sp.p_W.z()) +
           "\" material=\"probe_mat\" contype=\"0\" conaffinity=\"0\"/>\n";
  }
  // emissive red: uniform colour whatever the lighting, so the blob is the silhouette
  SceneSpec spec = with_world_xml(
      build_scene(s), xml,
      "    <material name=\"probe_mat\" rgba=\"1 0 0 1\" emission=\"1\" specular=\"0\" "
      "shininess=\"0\"/>\n");
  World world(std::move(spec));
  Renderer renderer(world, s.render);
  const RenderedView view = renderer.render(world, world.spec().cameras[0], true, 0);
  const cv::Mat& mask = view.bgr;
  // coverage-weighted centroid in a window around each projection (anti-aliased edge pixels
  // count by how red they are, i.e. by how much of them the sphere covers)
  std::vector<std::pair<cv::Point2d, cv::Point2d>> out;
  for (const auto& sp : spheres) {
    cv::Point2d expected;
    REQUIRE(perception::project(view.model, view.X_WC, sp.p_W, &expected));
    double sw = 0, sx = 0, sy = 0;
    const int r = 9;
    for (int y = static_cast<int>(expected.y) - r; y <= static_cast<int>(expected.y) + r; ++y)
      for (int x = static_cast<int>(expected.x) - r; x <= static_cast<int>(expected.x) + r; ++x) {
        if (x < 0 || y < 0 || x >= mask.cols || y >= mask.rows) continue;
        const cv::Vec3b c = view.bgr.at<cv::Vec3b>(y, x);
        // a pixel covered by fraction a: R - (G + B)/2 = 255 a on a grey background
        const double w = std::max(0.0, c[2] - 0.5 * (c[1] + c[0]) - 8.0);
        sw += w;
        sx += w * x;
        sy += w * y;
      }
    out.emplace_back(expected, sw > 0 ? cv::Point2d(sx / sw, sy / sw) : cv::Point2d(-1, -1));
  }
  return out;
}

std::vector<Sphere> sphere_grid(double z) {
  std::vector<Sphere> spheres;
  int id = 0;
  for (double x : {0.35, 0.6, 0.85})
    for (double y : {-0.45, -0.15, 0.15, 0.45}) spheres.push_back({Eigen::Vector3d(x, y, z), id++});
  return spheres;
}

TEST_CASE("rendered sphere centroids land on the published projection (pinhole)", "[renderer]") {
  Scenario s = top_camera_scenario(1.1, 50.0, 640, 480);
  s.render.antialias = 8;
  // sphere images are ellipses away from the centre; their centroid sits a little outward of
  // the projected centre (perspective), so the spheres are small: 4 mm at 1 m
  const auto results = sphere_centroids(s, sphere_grid(0.1), 0.010);
  for (const auto& [expected, found] : results) {
    INFO("expected " << expected << " found " << found);
    CHECK(cv::norm(expected - found) <= 0.1);
  }
}

TEST_CASE("rendered sphere centroids land on the published projection (radial distortion)",
          "[renderer]") {
  Scenario s = top_camera_scenario(1.1, 50.0, 640, 480, Distortion{-0.12, 0.03});
  s.render.antialias = 8;
  const auto results = sphere_centroids(s, sphere_grid(0.1), 0.010);
  for (const auto& [expected, found] : results) {
    INFO("expected " << expected << " found " << found);
    CHECK(cv::norm(expected - found) <= 0.1);
  }
}

TEST_CASE("depth of the table plane is exact at 1 m", "[renderer]") {
  const Scenario s = top_camera_scenario(1.0, 45.0, 640, 480);
  World world(build_scene(s));
  Renderer renderer(world, s.render);
  const RenderedView view = renderer.render(world, world.spec().cameras[0], true, 0);
  REQUIRE(view.depth.type() == CV_32F);
  // the camera looks straight down: every table pixel is 1.0 m along the optical axis
  double max_err = 0.0;
  int n = 0;
  for (int y = 40; y < view.depth.rows - 40; y += 7)
    for (int x = 40; x < view.depth.cols - 40; x += 7) {
      max_err = std::max(max_err, std::abs(view.depth.at<float>(y, x) - 1.0));
      ++n;
    }
  INFO("max |z - 1 m| over " << n << " pixels: " << max_err);
  CHECK(max_err <= 0.0005);
}

TEST_CASE("depth of a tilted view matches the ray-plane intersection", "[renderer]") {
  Scenario s = top_camera_scenario(1.0, 45.0, 640, 480);
  s.cameras[0].pose.position = {0.1, 0.0, 0.8};
  s.cameras[0].pose.look_at = Vec3{0.7, 0.0, 0.0};
  s.cameras[0].pose.up = {0.0, 0.0, 1.0};
  World world(build_scene(s));
  Renderer renderer(world, s.render);
  const RenderedView view = renderer.render(world, world.spec().cameras[0], true, 0);
  const cv::Matx33d Kinv = view.model.K.inv();
  double max_err = 0.0;
  for (int y = 200; y < view.depth.rows; y += 11)
    for (int x = 20; x < view.depth.cols - 20; x += 11) {
      const cv::Vec3d ray_C = Kinv * cv::Vec3d(x, y, 1.0);  // z = 1
      const Eigen::Vector3d dir_W = view.X_WC.linear() * Eigen::Vector3d(ray_C[0], ray_C[1], 1.0);
      const Eigen::Vector3d o_W = view.X_WC.translation();
      if (dir_W.z() >= -1e-6) continue;
      const double t = -o_W.z() / dir_W.z();  // table top at z = 0 in W
      const Eigen::Vector3d hit = o_W + t * dir_W;
      if (std::abs(hit.x() - 0.6) > 0.38 || std::abs(hit.y()) > 0.58) continue;  // on the table
      max_err = std::max(max_err, std::abs(view.depth.at<float>(y, x) - t) / t);
    }
  INFO("max relative depth error: " << max_err);
  CHECK(max_err <= 0.0005);
}

TEST_CASE("segmentation gives each parcel its id and nothing else", "[renderer]") {
  Scenario s = small_scenario(6, 3, 640, 360);
  s.render.antialias = 0;
  World world(build_scene(s));
  // parcels at their release poses are all above the table, in view of the top camera
  Renderer renderer(world, s.render);
  const CameraSpec* top = nullptr;
  for (const auto& c : world.spec().cameras)
    if (c.name == "top") top = &c;
  REQUIRE(top != nullptr);
  const RenderedView view = renderer.render(world, *top, true, 0);
  REQUIRE(view.seg.type() == CV_32S);
  std::set<int> ids;
  for (int y = 0; y < view.seg.rows; ++y)
    for (int x = 0; x < view.seg.cols; ++x) ids.insert(view.seg.at<int>(y, x));
  CHECK(ids.count(kSegBackground) == 1);
  for (int id : ids) CHECK((id >= 0 && id <= 6));
  // every parcel's centre pixel carries its id unless another parcel hides it
  for (int i = 0; i < 6; ++i) {
    cv::Point2d uv;
    REQUIRE(perception::project(view.model, view.X_WC, world.X_WP(i).translation(), &uv));
    const int v =
        view.seg.at<int>(static_cast<int>(std::round(uv.y)), static_cast<int>(std::round(uv.x)));
    CHECK(v > 0);
  }
  CHECK(ids.size() >= 5);
}

TEST_CASE("published intrinsics follow the fovy convention", "[renderer]") {
  CameraSpec c;
  c.width = 1280;
  c.height = 720;
  c.fovy_deg = 45.0;
  const perception::CameraModel m = Renderer::camera_model(c);
  const double f = 360.0 / std::tan(22.5 * M_PI / 180.0);
  CHECK(m.K(0, 0) == Approx(f));
  CHECK(m.K(1, 1) == Approx(f));
  CHECK(m.K(0, 2) == Approx(639.5));
  CHECK(m.K(1, 2) == Approx(359.5));
}

}  // namespace
}  // namespace twinpick::sim

namespace twinpick::sim {
namespace {

// EGL must give the same pixels' geometry as OSMesa. ctest runs every test case in its own
// process, so this one starts EGL fresh (on a machine without a GPU, Mesa's software device).
// Run inside a process that already rendered with OSMesa, it cannot switch and says so.
TEST_CASE("EGL renders with the same camera model (depth and projection)", "[renderer][egl]") {
  Scenario s = top_camera_scenario(1.0, 45.0, 640, 480);
  s.render.backend = RenderBackend::kEgl;
  World world(build_scene(s));
  std::unique_ptr<Renderer> renderer;
  try {
    renderer = std::make_unique<Renderer>(world, s.render);
  } catch (const GlContextError& e) {
    if (std::string(e.what()).find("already renders with") != std::string::npos) {
      WARN("skipped in a shared process: " << e.what());
      return;
    }
    FAIL("EGL did not start: " << e.what());
  }
  INFO(renderer->backend_description());
  CHECK(renderer->backend_description().rfind("EGL", 0) == 0);
  const RenderedView view = renderer->render(world, world.spec().cameras[0], true, 0);
  double max_err = 0.0;
  for (int y = 40; y < view.depth.rows - 40; y += 7)
    for (int x = 40; x < view.depth.cols - 40; x += 7)
      max_err = std::max(max_err, std::abs(view.depth.at<float>(y, x) - 1.0));
  CHECK(max_err <= 0.0005);
  renderer.reset();
  Scenario probes = top_camera_scenario(1.1, 50.0, 640, 480);
  probes.render.backend = RenderBackend::kEgl;
  probes.render.antialias = 8;
  for (const auto& [expected, found] : sphere_centroids(probes, sphere_grid(0.1), 0.010)) {
    INFO("expected " << expected << " found " << found);
    CHECK(cv::norm(expected - found) <= 0.1);
  }
}

}  // namespace
}  // namespace twinpick::sim
