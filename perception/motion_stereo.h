// Motion-stereo ranging with one moving camera (second paper, Song 2024, section III.C): the
// wrist camera takes K >= 3 frames along a straight line; each pair of frames is rectified from
// the poses the arm reports (FK + hand-eye) and treated as a stereo pair; the parallaxes of the
// object are averaged (d_m) and z = f*b/d_m; the object's size follows from its image size and z.
// Also the paper's monocular similar-triangles range (section III.A) for an object of known size.
//
// Two presets: MotionStereoParams::paper() is the method as published (consecutive pairs, dense
// block matching, median parallax over the object's mask, enclosing-circle size in the first
// frame); MotionStereoParams::improved() matches the object's top face as one template with a
// sub-pixel peak, fits all pairs by least squares (long baselines dominate) and measures the
// size from sub-pixel edges in the frame that looks most nearly straight at the object.
//
// Two targets: the paper's one round workpiece (the largest blob), or every parcel of a sorting
// cell's work area, for the cell's wrist-camera scan (MotionStereoTarget::kParcels, below).
#pragma once

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "perception/mono_plane.h"
#include "perception/pipeline.h"

namespace twinpick::perception {

enum class MotionStereoMode {
  kMotionStereo,  // range from the parallax between frames (K >= 3 frames)
  kMonocular,     // range from the image size of an object of known size (1 frame is enough)
};

enum class DisparityMatcher { kBlockMatching, kSemiGlobal };  // cv::StereoBM, cv::StereoSGBM

enum class ParallaxEstimator {
  kDenseMedian,  // paper: dense disparity map, median over the object's mask, per pair
  kObjectPatch,  // the object's top face as one template along the epipolar line, sub-pixel peak
};

enum class PairSelection {
  kConsecutive,  // paper: each frame with the one before it, b_n = |c_n - c_(n-1)|
  kAllPairs,     // every pair i < j (the longest baselines weigh most in the fit)
};

enum class SizeEstimator {
  kEnclosingCircle,  // paper: minimum enclosing circle of the binarised outline, first frame
  kSubpixelEdges,    // circle fit to sub-pixel edges, in the frame closest to straight above
};

// What is ranged.
// kRoundObject: the paper's workpiece, one round object (the largest blob of every frame).
// kParcels: every parcel top face in a work area (a sorting cell's scan: the parcels' heights
// unknown). The faces are found in the reference frame (the middle one of the sequence) by
// mono_plane's segmentation (`faces`, its rectangles at the nominal faces.top_height); each
// face's centre patch is matched along the epipolar line of every other frame (object patch,
// sub-pixel peak), the pairs are fitted together by least squares (d_n = f b_n / z), and the
// face is fitted again, with mono_plane's top-face refinement, at the height that gives. Its
// size follows from that depth (the paper's object size from depth). Motion stereo only (mode
// monocular is flagged); `pairs`, `parallax`, `matcher`, `block_size` and `size` are the round
// object's and not used.
enum class MotionStereoTarget { kRoundObject, kParcels };

struct MotionStereoParams {
  std::string camera = "wrist";  // the frames of this camera are the motion sequence
  MotionStereoMode mode = MotionStereoMode::kMotionStereo;
  MotionStereoTarget target = MotionStereoTarget::kRoundObject;
  // kParcels: the face segmentation and top-face fit (its camera is `camera`; top_height is the
  // nominal height the faces are first found at, then each face's measured height is used).
  // make_pipeline() fills it from the scenario's mono_plane settings.
  MonoPlaneParams faces;
  int min_frames = 3;           // motion stereo: fewer frames -> "too_few_frames"
  double min_baseline = 0.005;  // m, pairs closer than this are skipped; none left -> "no_motion"
  PairSelection pairs = PairSelection::kConsecutive;
  ParallaxEstimator parallax = ParallaxEstimator::kDenseMedian;
  DisparityMatcher matcher = DisparityMatcher::kBlockMatching;  // for kDenseMedian
  int block_size = 15;           // px, odd, >= 5: matcher window (kDenseMedian)
  double min_range = 0.05;       // m, nearest depth searched
  double max_range = 1.0;        // m, farthest depth searched (also bounded by the table plane)
  double min_match_score = 0.5;  // kObjectPatch: lowest normalised correlation accepted
  SizeEstimator size = SizeEstimator::kEnclosingCircle;
  double known_size = 0.0;     // m, the object's true diameter (kMonocular only)
  double min_area_px = 400.0;  // px^2, smaller blobs are not the object

  // the method as published
  static MotionStereoParams paper();
  // object-patch parallax, all pairs, sub-pixel edges
  static MotionStereoParams improved();
};

// Monocular range by similar triangles (paper eq. 1, f/d = L'/L): the depth (m) of an object of
// true size `size_m` (m) that spans `size_px` pixels in an image of focal length `f_px` (px).
// Returns 0 when size_px <= 0.
double monocular_range(double size_px, double size_m, double f_px);

// The object's parallax in one rectified pair of frames.
struct PairParallax {
  int first = 0, second = 0;  // frame indices (in the camera's frame order)
  double baseline = 0.0;      // m
  double f = 0.0;             // px, rectified focal length
  double disparity = 0.0;     // px (0 = no valid parallax)
  double score = 0.0;         // kObjectPatch: correlation peak; kDenseMedian: valid fraction
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();  // m, object centre triangulated from this pair
};

// Everything one run measured (the pipeline's detection is built from it).
struct MotionStereoMeasurement {
  bool ok = false;
  std::vector<std::string> flags;  // as PerceptionResult::flags
  std::vector<PairParallax> pairs;
  double d_m = 0.0;       // px, the combined parallax (f*b/z at the combined baseline)
  double range = 0.0;     // m, depth of the object's top face in the reference frame
  double diameter = 0.0;  // m
  double size_px = 0.0;   // px, the diameter in the reference frame's image
  int reference = 0;      // frame the size (and range) is measured in
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();  // m, centre of the top face in W
  std::vector<cv::Point2f> outline_px;            // px, in the reference frame
  std::vector<int> frames_without_object;         // frame indices
};

// The motion-stereo (or monocular) range pipeline. kRoundObject: one round object on a table,
// e.g. the paper's cylindrical workpiece. Output: one ParcelDetection with size = (diameter, diameter,
// height above the table), X_WP at the top face's centre, range = depth along the reference
// frame's optical axis. Flags (then no detection): "no_frame: <camera>", "too_few_frames: <n> <
// <k>", "image_size_mismatch", "object_not_found" (in fewer than 2 frames, 1 for monocular),
// "no_motion" (no pair apart by min_baseline), "no_sideways_motion" (every move mostly along the
// optical axis or the image's y axis), "no_disparity" (no pair matched), "unknown_size"
// (monocular without known_size), "opencv_error: ..." (OpenCV rejected the input).
// kParcels: one ParcelDetection per face ranged (size z = its height above the table, score =
// the mean correlation of its matches); flags as above ("no_frame", "too_few_frames",
// "image_size_mismatch", "no_motion", "no_sideways_motion", "opencv_error"), mono_plane's flags
// on the reference frame ("empty_scene", "clipped_by_work_area: ...", "underexposed", ...), and
// "not_ranged: <n> face(s) ..." for faces that no pair matched (those are not reported), and
// "parcels_need_motion_stereo" with mode monocular.
class MotionStereoPipeline : public Pipeline {
 public:
  explicit MotionStereoPipeline(MotionStereoParams params = MotionStereoParams::improved());

  std::string name() const override { return "motion_stereo"; }
  std::vector<std::string> cameras() const override { return {params_.camera}; }
  // Frames' models and poses are used as given; `calibration` is not needed. Never throws for
  // bad images or poses.
  PerceptionResult run(const PerceptionInput& input) const override;

  // The measurement behind run() (per-pair parallaxes included), for experiments and reports.
  MotionStereoMeasurement measure(const PerceptionInput& input) const;

  const MotionStereoParams& params() const { return params_; }

 private:
  MotionStereoParams params_;
};

}  // namespace twinpick::perception
