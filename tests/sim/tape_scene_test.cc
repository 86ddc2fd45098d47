// Packing tape across a face's end, on rendered scenes: both face pipelines find the whole face
// (perception/tape.h), where without the tape test they stop at the tape.
#include <catch2/catch.hpp>

#include "perception/depth_clusters.h"
#include "perception/stereo_quad.h"
#include "sim/evaluate.h"
#include "tests/support/perception_fixtures.h"
#include "tests/support/sim_fixtures.h"

namespace twinpick {
namespace {

// parcels of the default cell's lengths, flat and apart: the tape, centred a quarter of the
// length from one end, leaves 11-21 mm of face beyond it
testing::RenderedScene tape_scene(std::uint64_t seed) {
  return testing::render_scene(testing::flat_parcels(5, seed, {{0.14, 0.18}, {0.08, 0.11}, {0.05, 0.08}}, 0.03));
}

// expected faces found within 3 mm of their centre, and the expected faces
template <typename Pipeline, typename Params>
std::pair<int, int> whole_faces(const testing::RenderedScene& rs, const Params& params) {
  Pipeline pipe(params);
  const auto result = pipe.run(rs.input());
  sim::EvalOptions opt;
  opt.cameras = pipe.cameras();
  opt.exposed_only = true;
  const auto score = sim::score_perception(result, rs.truth, rs.views, opt);
  int n = 0;
  for (const auto& p : score.parcels) n += p.expected && p.detection >= 0 && p.center_error <= 0.003;
  return {n, score.expected};
}

}  // namespace

TEST_CASE("a face that stops at its tape goes on to its end in both face pipelines", "[tape][slow]") {
  perception::StereoQuadParams quad, quad_stopped;
  perception::DepthClustersParams clusters, clusters_stopped;
  quad_stopped.tape.extend = false;
  clusters_stopped.tape.extend = false;
  int expected = 0, quad_found = 0, quad_without = 0, clusters_found = 0, clusters_without = 0;
  for (std::uint64_t seed : {1, 6}) {
    const auto rs = tape_scene(seed);
    const auto [n, e] = whole_faces<perception::StereoQuadPipeline>(rs, quad);
    quad_found += n;
    expected += e;
    quad_without += whole_faces<perception::StereoQuadPipeline>(rs, quad_stopped).first;
    clusters_found += whole_faces<perception::DepthClustersPipeline>(rs, clusters).first;
    clusters_without += whole_faces<perception::DepthClustersPipeline>(rs, clusters_stopped).first;
  }
  INFO("of " << expected << " exposed faces within 3 mm: stereo_quad " << quad_found << " ("
             << quad_without << " without the tape test), depth_clusters " << clusters_found << " ("
             << clusters_without << ")");
  // measured: stereo_quad 9 of 10 (6 without), depth_clusters 10 of 10 (8 without)
  CHECK(expected == 10);
  CHECK(quad_found >= quad_without + 2);
  CHECK(quad_found >= 8);
  CHECK(clusters_found >= clusters_without + 1);
  CHECK(clusters_found >= 9);
}

}  // namespace twinpick
