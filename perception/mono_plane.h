// Monocular parcel localization on a known plane (third paper, section 3.2: Gaussian filter,
// binarization, morphology, Laplace edges, contours, minimum-area rectangle, back-projection
// through the calibrated camera), with two additions where the paper falls short on boxes:
// the top face is fitted at its known height (a box off the optical axis shows its side faces,
// which the paper's silhouette rectangle includes), and blobs of touching parcels are split.
#pragma once

#include <string>
#include <vector>

#include "perception/pipeline.h"

namespace twinpick::perception {

enum class Binarization { kOtsu, kAdaptive };

// What the binarization thresholds. kGray: grey level (the paper; parcels must differ from the
// table in brightness). kTableContrast: distance of each pixel's colour from the table's colour
// (estimated in the work area), chroma and brightening at full weight, darkening (shadows) at
// `shadow_weight`.
enum class ForegroundChannel { kGray, kTableContrast };

struct MonoPlaneParams {
  std::string camera = "top";  // the fixed camera looking at the table
  // height of the parcels' top faces above the table, m; 0 = flat objects on the table plane
  double top_height = 0.0;
  // work area on the table plane, W (m): pixels seeing the table outside it are ignored
  double roi_x_min = 0.2, roi_x_max = 1.0;
  double roi_y_min = -0.6, roi_y_max = 0.6;
  // m above the table at which the work area's outline is drawn into the image (0: on the
  // table). A camera close to tall parcels sees their top faces well outside the table-level
  // outline of where they stand: at the tallest parcel's height, every top face of a parcel
  // standing in the area lies inside it
  double roi_height = 0.0;

  // image processing (paper)
  double gaussian_sigma = 1.0;  // px; kernel 2*ceil(3 sigma)+1, 0 = no filter
  ForegroundChannel channel = ForegroundChannel::kTableContrast;
  Binarization binarization = Binarization::kOtsu;
  double min_contrast = 28.0;  // grey levels: Otsu's threshold is never set below this
  int adaptive_block = 151;    // px, odd: neighbourhood of the adaptive threshold
  double adaptive_offset = 20.0;  // grey levels above the local mean
  double shadow_weight = 0.35;    // kTableContrast: weight of "darker than the table"
  int open_px = 3;                // px, opening kernel (removes speckle), 0 = none
  int close_px = 5;               // px, closing kernel (fills label and tape gaps), 0 = none

  // accepted parcels: top-face sides in m, and how rectangular the blob must be
  double min_side = 0.03;
  double max_side = 0.45;
  double min_rectangularity = 0.80;  // blob area / its minimum-area rectangle's area

  // additions to the paper
  bool refine_top_face = true;  // false: the paper's rectangle centre, back-projected
  bool split_touching = true;   // split non-rectangular blobs (distance-transform watershed)
  double edge_search_px = 3.0;  // px, search either side of a predicted face edge

  // exposure checks on the work area (grey levels)
  double underexposed_mean = 35.0;   // mean grey below this: "underexposed"
  double overexposed_mean = 225.0;   // mean grey above this: "overexposed"
  double saturated_fraction = 0.40;  // fraction of pixels >= 250 above this: "overexposed"
};

// Parcels located by MonoPlanePipeline: top-face corners in W at z = table_z + top_height
// (detection_from_corners), outline_px (the face's corners in the image), range (depth of the
// face centre along the camera's optical axis, m), score (edge support of the fitted face, 0..1).
// Flags: "no_frame: <camera>", "underexposed", "overexposed", "empty_scene", and
// "clipped_by_work_area: ..." when blobs cross the edge of the work area or of the image: such a
// parcel is not reported (its face is only partly seen), and the table is not called empty.
class MonoPlanePipeline : public Pipeline {
 public:
  explicit MonoPlanePipeline(MonoPlaneParams params = {});
  std::string name() const override { return "mono_plane"; }
  std::vector<std::string> cameras() const override { return {params_.camera}; }
  PerceptionResult run(const PerceptionInput& input) const override;
  const MonoPlaneParams& params() const { return params_; }

 private:
  MonoPlaneParams params_;
};

}  // namespace twinpick::perception
