// `stereo_quad`: the first paper's binocular method. Gaussian smoothing, Harris corners, Canny
// edges, 8-neighbour chain-code contour following of the regions the edges close, quadrilaterals
// whose vertices are Harris corners (exposed faces), matching along rectified epipolar lines,
// triangulation of the four vertices (z = f b / d) and the grasp pose from A, B, C, D.
//
// Beyond the paper (each switchable, so the faithful method can be measured): sub-pixel vertices
// from lines fitted to the gradient maxima along each side, a 3-D plausibility check (planar
// quad, side lengths, tilt: a visible side face is not a top face), white labels painted over
// with their face's colour before the edges, the removal of quads nested in a face, a quad
// closed in one view found in the other by correlation (guided_match), a 5- or 6-cornered region
// reduced to the quad its pixels fill (corner_subsets), a region split where a gap in the
// edges joined two (neck_px), and every face checked against its own
// pixels in both views (min_plane_zncc, max_plane_offset_px) and its corners' depths taken from
// them (depth_from_pixels), and the two pieces of a face that packing tape cuts in two joined
// (join_across_tape).
#pragma once

#include <array>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "perception/pipeline.h"
#include "perception/stereo.h"
#include "perception/tape.h"

namespace twinpick::perception {

struct StereoQuadParams {
  std::string rig = "stereo";     // stereo pair in the calibration
  double blur_sigma = 1.6;        // px, Gaussian smoothing
  int harris_block = 5;           // px, Harris neighbourhood
  double harris_k = 0.04;         // Harris k
  double harris_quality = 0.005;  // a corner's response must exceed this fraction of the maximum
  double canny_low = 20.0;        // Canny hysteresis thresholds (8-bit gradient units). On the
  double canny_high = 50.0;       // default scene's seeds 1-20: 121 of 178 exposed faces found
                                  // at 20/50, 123 at 10/30, 122 at 8/30, for 2.4 and 3.4 ms
                                  // more per pair (BM_StereoQuadCanny, 53 ms at 20/50)
  double min_area_px = 900.0;         // smallest face region, px^2
  double max_area_fraction = 0.2;     // largest face region, fraction of the image
  double fill_ratio = 0.88;           // region area / quadrilateral area, at least
  double corner_radius_px = 7.0;      // a vertex is a corner if a Harris corner is this close
  int min_corner_vertices = 3;        // vertices that must be Harris corners (the paper: 4)
  double max_row_error_px = 2.5;      // left/right vertices must lie this close to one row
  double max_tilt_deg = 40.0;         // faces tilted more than this from horizontal are sides
  double min_side = 0.03;             // m, shortest plausible face side
  double max_side = 0.8;              // m, longest
  double max_nonplanarity = 0.006;    // m, corner distance from the corners' mean plane
  double min_height = 0.015;          // m, a top face lies at least this far above the table
  bool subpixel = true;               // line-fit vertex refinement (off: the paper's pixel corners)
  bool paint_labels = true;           // fill white labels with the face colour before the edges
  // a quad closed in one view only is looked for in the other: its pixels correlated (ZNCC at
  // least min_zncc) along the epipolar rows over the disparities of horizontal planes, then its
  // sides refined there (off: the paper's match of quads closed in both views)
  bool guided_match = true;
  double min_zncc = 0.7;
  // a region whose outline has 5 or 6 corners (a face joined through a gap in its edges to a
  // sliver of its neighbour) gives the quad of 4 of them that its pixels fill (off: 4 only)
  bool corner_subsets = true;
  // a region that is no face is opened with a disc of this radius (px): a face joined to its
  // neighbour through a gap in its edges narrower than twice that comes apart from it, and each
  // piece, grown back inside the region, is tried as a face (0: not split). On the default
  // scene's seeds 1-20: 115 of 178 exposed faces found without, 121 at 5 (3 px: 116, 8 px: 119)
  int neck_px = 5;
  // a face's pixels must lie on the plane of its corners: the ZNCC of the left view's pixels
  // inside it with the right view's at the plane's disparities, at least this (-1: not checked).
  // A quad whose corners span a top and a side face, or a face and what covers it, fails.
  double min_plane_zncc = 0.95;
  // and each of 4 x 4 cells of it is matched on its own (the disparity offset from the plane that
  // correlates best); the affine offset field fitted to the cells may reach at most this at the
  // corners (px; negative: not checked). A fold between faces tilts the field.
  double max_plane_offset_px = 0.75;
  // a face whose corners lie at most 2 px off that field takes its corners' depths from it (16
  // cells of pixels rather than 4 corner disparities: the right view places a corner a pixel off
  // more often than a face's texture lies) before the checks above (off: the corners' own)
  bool depth_from_pixels = true;
  // packing tape across a face closes a quad on each side of it (the glossy strip itself fails
  // the plane checks): two faces in one plane whose facing sides are as long as each other,
  // parallel, and 1 cm to max_tape_width m apart at both ends are joined into one (off: each
  // piece is a face)
  bool join_across_tape = true;
  double max_tape_width = 0.07;
  // a face that stops at packing tape across its end, the sliver beyond too small to close a
  // quad of its own, goes on across the tape to its end on the left image (perception/tape.h)
  TapeParams tape;
};

// A quadrilateral found in one rectified image (exposed for tests and overlays).
struct ImageQuad {
  std::array<cv::Point2d, 4> corners;  // px, clockwise in the image (y down), first = top-most
  double area = 0.0;                   // px^2
  double fill = 0.0;                   // region area / quad area
  int corner_support = 0;              // vertices with a Harris corner nearby
};

// Finds closed quadrilaterals in an image (CV_8UC3 BGR, or CV_8UC1) with the paper's operators,
// applied to each colour channel.
std::vector<ImageQuad> find_quads(const cv::Mat& gray, const StereoQuadParams& params);

class StereoQuadPipeline : public Pipeline {
 public:
  explicit StereoQuadPipeline(StereoQuadParams params = {}) : params_(std::move(params)) {}
  std::string name() const override { return "stereo_quad"; }
  std::vector<std::string> cameras() const override;
  PerceptionResult run(const PerceptionInput& input) const override;
  const StereoQuadParams& params() const { return params_; }

 private:
  StereoQuadParams params_;
  RectifiedStereoCache rectifications_;  // per calibration, reused across runs
};

}  // namespace twinpick::perception
