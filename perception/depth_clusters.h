// depth_clusters: the 3-D baseline. Dense SGBM disparity on a calibrated stereo pair (at full
// resolution by default, disparity range derived from the rig and the table) -> organized point
// cloud in W -> table plane by RANSAC -> the cloud pooled 2 x 2 -> heights above the plane ->
// faces cut by height steps and colour edges -> a rectangle fitted to each face in its own plane
// -> its sides refined on the full-resolution image -> ParcelDetection with grasp.
//
// Stacked parcels separate by the height step between their tops; touching parcels of the same
// height by the colour edge between them, kept only where the pieces on either side are not one
// rectangle together (tape and labels are edges inside one face, so those pieces merge back).
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "perception/pipeline.h"
#include "perception/stereo.h"
#include "perception/tape.h"

namespace twinpick::perception {

struct DepthClustersParams {
  std::string rig = "stereo";  // stereo pair in the calibration (frames "<left>", "<right>")

  // work area on the table, W (m): points outside it are dropped from the cloud (the floor
  // beyond the table's edge, and what mismatches there, is no parcel and no table)
  double roi_x_min = 0.2, roi_x_max = 1.0;
  double roi_y_min = -0.6, roi_y_max = 0.6;
  // m: points up to this far outside the work area are kept where they stand min_height or more
  // above the cell's table height (a parcel hanging over the table's edge; the floor is lower)
  double roi_margin = 0.05;

  // disparity (SGBM on images shrunk by `downscale`; block, speckle sizes are at that scale).
  // At half resolution a face's disparity spreads over the depth steps around it by a block of
  // 10 full-resolution pixels: small pieces of faces then fit planes 10-20 deg off and the
  // outlines swell or shrink by millimetres. The face stage needs no more than half resolution:
  // it runs on the full-resolution cloud pooled by faces_downscale (4x fewer pixels).
  int downscale = 1;            // 1, 2 or 4
  int faces_downscale = 2;      // 1, 2 or 4: the cloud is pooled by this before the face stage
  double max_height = 0.40;     // m above the table the disparity range must reach
  int sgbm_block = 5;           // px, odd
  int sgbm_p1 = 8;              // smoothness penalties, per block pixel: P = p * block^2
  int sgbm_p2 = 48;
  int sgbm_uniqueness = 5;      // %
  int sgbm_speckle_window = 60; // px; 0 disables the speckle filter
  int sgbm_speckle_range = 2;   // px of disparity within one speckle
  int sgbm_disp12_max_diff = 1; // px, left-right consistency
  double min_texture = 1.0;     // grey levels at a local mean of 100 (scaled with the local mean,
                                // never below a quarter): pixels whose local std dev is lower
                                // get no point
  int texture_radius = 2;       // px, window (2r+1)^2 of that std dev
  int median = 5;               // px, median filter on the disparity (0 = off)

  // table plane (RANSAC over the point cloud)
  double plane_threshold = 0.006;  // m, inlier distance
  int plane_iterations = 150;
  double plane_max_tilt_deg = 8.0;  // the plane's normal vs W z, deg
  double plane_max_offset = 0.03;   // m, |plane height - table_z| (the plane is searched there)
  double plane_min_fraction = 0.005; // of the cloud's points: fewer inliers, the nominal table
                                     // z = table_z is used (a plain table has little texture)
  // points deeper than plane_max_offset under the table: more, "calibration_mismatch". A 30 %
  // long baseline puts 22 % of them there (the table itself falls out of the disparity range
  // derived from it); camera noise (sigma 4 on a sparse table: SGBM matches the noise on the
  // plain table) 10-15 %, which 0.10 flagged. Tests guard both sides
  double max_below_fraction = 0.18;

  // faces
  double min_height = 0.02;    // m above the plane: lower points are table
  double edge_step = 0.010;    // m, height range in a 3x3 window that cuts faces
  double crease_deg = 15.0;    // deg, normal turn (over 4 px) that cuts faces
  double colour_edge = 40.0;   // Canny high threshold on the rectified grey image (low = 1/2)
  double grow_tolerance = 0.006;  // m, edge pixels join a face within this distance to its plane
  double min_side = 0.035;     // m, shortest accepted rectangle side
  double max_side = 0.23;      // m, longest accepted rectangle side (also of two pieces merged):
                               // the default cell's longest parcel edge, 0.2 m, and 15 %. Two
                               // parcels at one height side by side are then not one face longer
                               // than any parcel (0.40 found one face less on seeds 1-20). A
                               // scenario whose parcels are longer must raise it (it says so)
  double min_long_side = 0.055;  // m, shortest accepted long side: no face of the cell's parcels
                                 // is shorter (the default cell's: 60 mm at least) while labels
                                 // (50 mm squares) and slivers of faces are
  double max_hidden_outline = 0.25;  // fraction of a face's outer outline where a surface just
                                     // outside rises above its plane (a parcel lying or leaning
                                     // on it, or standing in front of it): more, the face is
                                     // only partly seen
  double min_fill = 0.80;      // face area / rectangle area to accept a face
  double merge_fill = 0.90;    // two pieces merge when their union fills its rectangle this well
  double merge_gap = 0.06;     // m, widest gap without points (or on their plane) between two
                               // pieces that merge (a strip of tape is textureless: no points
                               // across its 48 mm on the default parcels)
  bool round_faces = true;     // a face about as wide as long is tried as a disc (a cylinder's
                               // cap) on the image: refine_disc
  double max_plane_rms = 0.006;  // m, residual of the face's plane fit
  double max_face_tilt_deg = 50.0;  // face normal vs W z

  // sides refined on the full-resolution left image: each side of a face's rectangle moves, in
  // the face's plane, to the nearest straight intensity edge within its search band whose inner
  // side looks like the face. The cloud's outline is 5-10 mm off either way: disparity spreads
  // over depth steps, a face's edge band is regrown only where its points lie on its plane, and a
  // face may grow onto a strip of a neighbour at its height.
  double edge_search = 0.02;          // m outward of the cloud's side; 0 = no refinement
  double edge_search_inward = 0.03;   // m inward
  double edge_quantile = 0.5;     // of the samples along a side: the edge must run this far along it
  double edge_min_contrast = 3.0; // grey levels per px at that quantile: a weaker edge, the side stays
  double edge_face_grey = 20.0;   // grey levels: the image just inside an edge is within this of
                                  // the face's own grey (the lower quartile over the face: its
                                  // label and tape are lighter); a label's edge is not
  double edge_face_colour = 20.0;  // colour levels (R - B), on a colour image: nor is its colour
                                   // further than this from the face's (the upper quartile: label
                                   // and tape are neutral); a neighbour's face of the face's grey
                                   // and another colour is not the face
  double edge_face_texture = 25.0; // grey levels: nor does the grey vary, over the 5 mm from
                                   // 1.5 mm inside the edge, by more than this beyond its net
                                   // change (one edge there, a label's near the side, is no
                                   // texture; a QR code's modules, blurred to about the face's
                                   // grey, are: seeds 1-20 of the default scene find the same
                                   // faces from 10 to 40)
  // packing tape across a face's end, and the face beyond it (perception/tape.h): after the
  // sides are refined, one side moves past them
  TapeParams tape;

  // light
  double min_mean_grey = 18.0;      // below: "underexposed" (empty result)
  double max_saturated = 0.40;      // fraction of pixels >= 250: "overexposed" (empty result)
  double min_valid_fraction = 0.2;  // of the textured pixels with a disparity: below, "no_disparity"
};

// A table plane n . p_W + d = 0 in W, n pointing up.
struct TablePlane {
  Eigen::Vector3d n_W = Eigen::Vector3d::UnitZ();
  double d = 0.0;         // m
  double rms = 0.0;       // m, inlier residual
  int inliers = 0;
  bool found = false;
  double height(const Eigen::Vector3d& p_W) const { return n_W.dot(p_W) + d; }
  // W z of the plane at W (x, y)
  double z_at(double x, double y) const { return -(d + n_W.x() * x + n_W.y() * y) / n_W.z(); }
};

// Fits the table plane in an organized cloud (CV_32FC3, metres in W, NaN = no point): RANSAC
// (fixed seed) over near-horizontal planes within plane_max_offset of z = table_z, then least
// squares on the inliers. found = false when fewer than 100 valid points or no such plane gathers
// plane_min_fraction of them. Nothing real lies under the table: where at least that many points
// lie more than 2 plane_threshold under the plane found, the search runs again among them (up to
// 3 times); when they hold no plane, the plane found stands if they are fewer than a quarter of
// its inliers (stray mismatches), else found = false (a table too plain to give a plane, under
// a layer of parcels that gives one).
TablePlane fit_table_plane(const cv::Mat& points_W, double table_z,
                           const DepthClustersParams& params);

// Moves each side of a face's rectangle (corners in W, one plane) in that plane to the intensity
// edge parallel to it nearest to where it is, between edge_search_inward inside and edge_search
// outside, measured along the side's middle in `image` (the camera's raw image, CV_8UC1 grey or
// CV_8UC3 BGR; `model` includes its distortion). On a BGR image an edge is in grey or in colour
// (R - B), the stronger. An edge counts where it runs along edge_quantile of the side with
// edge_min_contrast and the image just inside it has the face's grey (edge_face_grey), on a BGR
// image its colour (edge_face_colour), and no more texture than edge_face_texture. Sides
// without one stay. Returns the number of sides moved.
int refine_sides(const cv::Mat& image, const CameraModel& model, const Eigen::Isometry3d& X_WC,
                 const DepthClustersParams& params, std::array<Eigen::Vector3d, 4>* corners_W);

// The same for a face that may be round (corners_W about the square round a disc): its rim is
// the strongest edge along each of 48 rays from its centre, within the same search band (inward
// at most half the radius), whose inner side has the face's level (in colour R - B on a BGR
// image: a label and a grey table are neutral; else in grey); a trimmed circle is fitted to
// those points in the face's plane, and fitted again from that circle where the first lies
// within 3 mm rms of its points (the better of the two stands). The face is round where 3 in 4
// rays found the rim, the circle fits it to 1 mm rms, and it moved no more than edge_search:
// corners_W become the square round it (its axes kept). Returns the number of rim points the
// circle was fitted to; 0: not a disc, corners_W unchanged.
int refine_disc(const cv::Mat& image, const CameraModel& model, const Eigen::Isometry3d& X_WC,
                const DepthClustersParams& params, std::array<Eigen::Vector3d, 4>* corners_W);

// The clustering and box-fit stage on its own: an organized cloud in W (CV_32FC3, NaN = none) and
// the grey image it was measured in (CV_8U, same size, may be empty: no colour edges), the table
// plane, and the viewer's position in W (for the faces' orientation). Detections carry no camera
// or outline; `result` gets flags and timings. Invalid faces are dropped silently.
std::vector<ParcelDetection> detect_faces(const cv::Mat& points_W, const cv::Mat& grey,
                                          const TablePlane& table, const Eigen::Vector3d& p_W_viewer,
                                          const DepthClustersParams& params);

class DepthClustersPipeline : public Pipeline {
 public:
  explicit DepthClustersPipeline(DepthClustersParams params = {});
  std::string name() const override { return "depth_clusters"; }
  // "<rig>_left", "<rig>_right" (the pair's cameras when the calibration names others)
  std::vector<std::string> cameras() const override;
  // Flags: "calibration_mismatch: ..." (no such pair, sizes, table plane elsewhere),
  // "no_frame: <camera>", "underexposed", "overexposed", "no_disparity: ...", "empty_scene".
  // Detections: camera = the left camera, outline_px in its raw image, range = face depth.
  PerceptionResult run(const PerceptionInput& input) const override;

  const DepthClustersParams& params() const { return params_; }

  struct Rig;  // rectification at the working scale (cached per calibration)

 private:
  std::shared_ptr<const Rig> rig_for(const CalibratedCamera& left, const CalibratedCamera& right,
                                     const StereoPair& pair) const;

  DepthClustersParams params_;
  mutable std::mutex cache_mutex_;
  mutable std::vector<double> cache_key_;
  mutable std::shared_ptr<const Rig> cache_rig_;
};

}  // namespace twinpick::perception
