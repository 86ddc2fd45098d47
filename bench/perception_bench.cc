// Perception benchmarks (Google Benchmark): each pipeline on the default scene at 1280x720,
// rendered once at start-up, with the simulator's true calibration (timing does not depend on
// calibration accuracy). Run pinned to one core for the README figures:
//   taskset -c 0 <build>/bench/twinpick_perception_bench
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <random>
#include <opencv2/imgproc.hpp>

#include "perception/line_fit.h"
#include "perception/pipelines.h"
#include "perception/qr.h"
#include "sim/allocator.h"
#include "sim/ground_truth.h"
#include "sim/renderer.h"
#include "sim/scenario.h"
#include "sim/scene.h"
#include "sim/settle.h"
#include "sim/world.h"

namespace {

using namespace twinpick;

struct Fixture {
  perception::RigCalibration calibration;
  perception::PerceptionInput input;
};

const Fixture& fixture() {
  static const std::unique_ptr<Fixture> f = [] {
    auto fx = std::make_unique<Fixture>();
    const sim::Scenario s = sim::default_scenario();
    sim::World world(sim::build_scene(s));
    sim::settle(world, s.parcels.settle, sim::settle_cache_dir());
    sim::Renderer renderer(world, s.render);
    for (const auto& spec : world.spec().cameras) {
      const sim::RenderedView v = renderer.render(world, spec, false, 1);
      perception::CalibratedCamera cam;
      cam.name = spec.name;
      cam.parent = spec.parent_link;
      cam.model = v.model;
      cam.X_WC = v.X_WC;
      fx->calibration.cameras.push_back(cam);
      perception::Frame frame;
      frame.camera = spec.name;
      frame.bgr = v.bgr;
      frame.model = v.model;
      frame.X_WC = v.X_WC;
      fx->input.frames.push_back(frame);
    }
    perception::StereoPair pair;
    pair.name = "stereo";
    pair.left = "stereo_left";
    pair.right = "stereo_right";
    pair.X_LR = fx->calibration.camera("stereo_left")->X_WC.inverse() *
                fx->calibration.camera("stereo_right")->X_WC;
    fx->calibration.stereo.push_back(pair);
    fx->input.calibration = &fx->calibration;
    fx->input.table_z = s.cell.table.top_z;
    return fx;
  }();
  return *f;
}

void run_pipeline(benchmark::State& state, const std::string& name, perception::PipelineSettings settings) {
  const Fixture& f = fixture();
  const auto pipeline = perception::make_pipeline(name, settings);
  std::size_t parcels = 0;
  for (auto _ : state) {
    const auto result = pipeline->run(f.input);
    parcels = result.parcels.size() + result.labels.size();
    benchmark::DoNotOptimize(parcels);
  }
  state.counters["found"] = static_cast<double>(parcels);
}

void BM_StereoQuad(benchmark::State& state) { run_pipeline(state, "stereo_quad", {}); }
void BM_MonoPlane(benchmark::State& state) { run_pipeline(state, "mono_plane", {}); }
void BM_DepthClusters(benchmark::State& state) { run_pipeline(state, "depth_clusters", {}); }
// the same two with faces stopped at their tape (perception/tape.h): the tape test's share
void BM_StereoQuadNoTape(benchmark::State& state) {
  perception::PipelineSettings s;
  s.stereo_quad.tape.extend = false;
  run_pipeline(state, "stereo_quad", s);
}
// stereo_quad at lower Canny thresholds (low, high) than its default 20/50, which close more
// faces (perception/stereo_quad.h): their cost against BM_StereoQuad
void BM_StereoQuadCanny(benchmark::State& state) {
  perception::PipelineSettings s;
  s.stereo_quad.canny_low = static_cast<double>(state.range(0));
  s.stereo_quad.canny_high = static_cast<double>(state.range(1));
  run_pipeline(state, "stereo_quad", s);
}
void BM_DepthClustersNoTape(benchmark::State& state) {
  perception::PipelineSettings s;
  s.depth_clusters.tape.extend = false;
  run_pipeline(state, "depth_clusters", s);
}
void BM_QrTop(benchmark::State& state) {
  perception::PipelineSettings s;
  s.qr.cameras = {"top"};
  run_pipeline(state, "qr", s);
}

// the label paper the QR reader saw but did not read (QrPipeline's unread_labels), on the top
// camera's frame with what read_labels read there: its share of the QR pipeline's time
void BM_UnreadLabels(benchmark::State& state) {
  const Fixture& f = fixture();
  const perception::Frame* top = f.input.frame("top");
  cv::Mat grey;
  cv::cvtColor(top->bgr, grey, cv::COLOR_BGR2GRAY);
  const auto read = perception::read_labels(*top, perception::QrParams{});
  std::size_t found = 0;
  for (auto _ : state) {
    found = perception::find_unread_labels(grey, read).size();
    benchmark::DoNotOptimize(found);
  }
  state.counters["found"] = static_cast<double>(found);
}

// all the label paper the left stereo frame shows, by grey and colour (find_unread_labels on a
// frame): what the cell looks for on a leaning face's upper side before its second label view
void BM_LabelPaper(benchmark::State& state) {
  const perception::Frame* left = fixture().input.frame("stereo_left");
  std::size_t found = 0;
  for (auto _ : state) {
    found = perception::find_unread_labels(*left).size();
    benchmark::DoNotOptimize(found);
  }
  state.counters["found"] = static_cast<double>(found);
}

// the robust line fit of a face's side (60 edge points, 0.4 px of noise, 4 pulled 3 px off):
// stereo_quad's own fit against cv::fitLine's
std::vector<cv::Point2f> side_points() {
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.4);
  std::vector<cv::Point2f> pts;
  for (int i = 0; i < 60; ++i) {
    const double across = noise(rng) + (i % 15 == 7 ? 3.0 : 0.0);
    pts.emplace_back(static_cast<float>(400.0 + i * 0.96 - across * 0.28),
                     static_cast<float>(300.0 + i * 0.28 + across * 0.96));
  }
  return pts;
}

void BM_FitLineHuber(benchmark::State& state) {
  const auto pts = side_points();
  for (auto _ : state) benchmark::DoNotOptimize(perception::fit_line_huber(pts));
}

void BM_FitLineOpenCV(benchmark::State& state) {
  const auto pts = side_points();
  cv::Vec4f line;
  for (auto _ : state) {
    cv::fitLine(pts, line, cv::DIST_HUBER, 0, 0.01, 0.01);
    benchmark::DoNotOptimize(line);
  }
}

BENCHMARK(BM_StereoQuad)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_MonoPlane)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_DepthClusters)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_StereoQuadNoTape)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_StereoQuadCanny)->Args({8, 30})->Args({10, 30})->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_DepthClustersNoTape)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_QrTop)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_UnreadLabels)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_FitLineHuber)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_FitLineOpenCV)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_LabelPaper)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

// the heap settings of the twinpick binary, so that the figures are the ones its jobs see
int main(int argc, char** argv) {
  twinpick::sim::keep_freed_frames_mapped();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
