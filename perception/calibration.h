// Camera calibration (`twinpick calibrate`): calibration boards (drawing and detection),
// intrinsic, stereo, hand-eye (eye-in-hand) and fixed-camera extrinsic calibration, the
// calibration file (OpenCV FileStorage YAML), calibration error injection, and the session
// folder that a simulated or a physical rig records and calibrate_session turns into a
// RigCalibration. OpenCV and Eigen only.
//
// Board frame B (both board kinds; OpenCV 4.6's ChArUco object points use it too): origin at the
// outer corner of the squares that appears top-left in the board image, x along the image's
// columns (right), y along its rows (down), z = x cross y, i.e. into the board; the printed face
// is the plane z = 0 and faces -z. Square (0, 0) at the origin is black. Inner corner (i, j)
// (i = 0..squares_x-2, j = 0..squares_y-2) lies at ((i+1) square, (j+1) square, 0).
//
// ---- session folder ---------------------------------------------------------------------------
// <session>/session.yaml (OpenCV FileStorage YAML) and one folder of PNG (or any format
// cv::imread reads) images per camera, <session>/<camera>/<file>:
//
//   %YAML:1.0
//   ---
//   board: { kind: charuco, squares_x: 10, squares_y: 7, square: 0.035, marker: 0.026,
//            dictionary: DICT_5X5_100 }          # kind chessboard | charuco; metres
//   cameras:
//     - { name: stereo_left, kind: fixed }        # kind fixed | wrist
//     - { name: wrist, kind: wrist, parent: tool0, distortion: radial2 }
//   stereo:
//     - { name: stereo, left: stereo_left, right: stereo_right }
//   table_boards:                                 # board lying at a known pose (extrinsics)
//     - { image: table_000.png, X_WB: !!opencv-matrix 4x4 }
//   arm_poses:                                    # per wrist camera image (hand-eye)
//     - { camera: wrist, image: arm_000.png, X_BaseFlange: !!opencv-matrix 4x4 }
//
// Images and what they are used for:
//   <camera>/*.png          every image with a detected board calibrates the camera's intrinsics
//   <left>/X and <right>/X  an image name present in both folders of a stereo pair was taken at
//                           the same instant: the views with the board in both calibrate the pair
//   <fixed>/table_*.png     the board at the pose table_boards gives for that image name: the
//                           camera's extrinsics X_WC (solvePnP over every such image together)
//   <wrist>/<image>         the flange (the camera's parent link) at X_BaseFlange, read from the
//                           arm's joint encoders and FK: hand-eye X_LC
// `distortion` (per camera, optional): none | radial2 (k1 k2, the default) | radial3 (k1 k2 k3)
// | full5 (k1 k2 p1 p2 k3) | rational8. W is the robot base frame (the poses of table boards and
// the flange are both in it). A stereo pair's cameras are fixed cameras; the right camera's X_WC
// is set to X_WC(left) * X_LR so that the rig is consistent.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "perception/calibration_types.h"
#include "perception/camera.h"

namespace twinpick::perception {

// ---- boards -----------------------------------------------------------------------------------

enum class BoardKind { kChessboard, kCharuco };

struct BoardSpec {
  BoardKind kind = BoardKind::kCharuco;
  int squares_x = 10;  // squares along B x; a chessboard needs squares_x + squares_y odd
  int squares_y = 7;   // squares along B y
  double square = 0.035;                 // edge of a square, m
  double marker = 0.026;                 // ChArUco marker edge, m (< square)
  std::string dictionary = "DICT_5X5_100";  // ChArUco: an OpenCV predefined dictionary name
};

// Throws std::invalid_argument saying which field is wrong (sizes, a chessboard with
// squares_x + squares_y even, whose orientation would be ambiguous, an unknown dictionary or one
// with too few markers).
void validate(const BoardSpec& board);

// Object points of every inner corner in B (m), in corner-id order (i fastest).
std::vector<cv::Point3f> board_corners_B(const BoardSpec& board);

// A board drawn for printing or as a simulator texture: white margin around the squares.
struct BoardImage {
  cv::Mat image;              // CV_8UC1, white (kWhite) margin, black (kBlack) squares
  double px_per_m = 0.0;      // image pixels per metre on the board
  double width_m = 0.0;       // physical size of the whole image, margin included, m
  double height_m = 0.0;
  // position of B's origin measured from the image's top-left edge (not pixel centre), m;
  // B's x runs along the image columns and y along the rows, so a point (x, y, 0) in B is at
  // pixel centre (u, v) = ((x + origin_m.x) px_per_m - 0.5, (y + origin_m.y) px_per_m - 0.5)
  cv::Point2d origin_m;
};
inline constexpr int kBoardBlack = 0;
inline constexpr int kBoardWhite = 235;

// Draws the board at `px_per_square` pixels per square with `margin_squares` squares of white
// margin. Throws std::invalid_argument for an invalid board.
BoardImage draw_board(const BoardSpec& board, int px_per_square = 80, double margin_squares = 0.75);

// Corners found in one image: ids index board_corners_B.
struct BoardDetection {
  bool found = false;
  std::vector<int> ids;                    // corner ids, ascending
  std::vector<cv::Point2f> image_points;   // px, sub-pixel, per id
  std::vector<cv::Point3f> object_points;  // B, m, per id
  std::string failure;                     // why not found ("no chessboard", "4 corners", ...)
};

// Detects the board in a BGR or grey image. Chessboard: every inner corner, or nothing;
// ChArUco: at least 6 non-collinear interpolated corners. The corners are refined to sub-pixel
// and ordered by id in B (a chessboard's 180 degree ambiguity is settled by the colour of
// square (0, 0)). Never throws for a bad image; found = false says why.
BoardDetection detect_board(const cv::Mat& image, const BoardSpec& board);

// ---- calibration steps --------------------------------------------------------------------------

// Which distortion coefficients calibrateCamera estimates (the others are held at 0).
enum class DistortionModel {
  kNone,       // pinhole
  kRadial2,    // k1 k2: what the simulator renders
  kRadial3,    // k1 k2 k3
  kFull5,      // k1 k2 p1 p2 k3: typical real lenses
  kRational8,  // k1 k2 p1 p2 k3 k4 k5 k6: wide-angle lenses (dist is 1x8)
};
// "none", "radial2", ... and back; from_string throws std::invalid_argument listing the names.
const char* to_string(DistortionModel model);
DistortionModel distortion_model_from_string(const std::string& name);

// One image's detection, named for reports.
struct BoardView {
  std::string image;  // file name or any label
  BoardDetection detection;
};

struct IntrinsicResult {
  CameraModel model;
  double rms_px = 0.0;                     // over the views used
  std::vector<std::string> used;           // view names
  std::vector<std::string> rejected;       // "name: why"
  std::vector<Eigen::Isometry3d> X_CB;     // board pose per used view
  std::vector<double> view_rms_px;         // per used view
};

// calibrateCamera over the views whose board was found, with the principal point and both
// focal lengths free. Views whose reprojection RMS exceeds max(3 x median, 0.5 px) are dropped
// once and the calibration repeated. Throws std::runtime_error naming `camera` if fewer than
// `min_views` views have a board.
IntrinsicResult calibrate_intrinsics(const std::string& camera, const std::vector<BoardView>& views,
                                     cv::Size image_size, DistortionModel distortion,
                                     int min_views = 8);

struct StereoResult {
  StereoPair pair;                 // X_LR, rms_px
  std::vector<std::string> used;   // view names seen by both cameras
  cv::Mat R1, R2, P1, P2, Q;       // stereoRectify (CV_64F), zero disparity, alpha 0
  double rectified_f = 0.0;        // px
};

// stereoCalibrate with both cameras' intrinsics fixed, from pairs of views of the same board
// pose (left[k] with right[k]; only corners found in both count), then stereoRectify. Throws
// std::runtime_error naming the pair if fewer than `min_views` pairs have >= 6 shared corners.
StereoResult calibrate_stereo(const std::string& name, const CalibratedCamera& left,
                              const CalibratedCamera& right, const std::vector<BoardView>& left_views,
                              const std::vector<BoardView>& right_views, int min_views = 5);

// The hand-eye solver calibrateHandEye runs first (OpenCV's methods).
enum class HandEyeMethod { kTsai, kPark, kHoraud, kAndreff, kDaniilidis };

struct HandEyeResult {
  Eigen::Isometry3d X_FC = Eigen::Isometry3d::Identity();  // camera in the flange (link) frame
  Eigen::Isometry3d X_WB = Eigen::Isometry3d::Identity();  // the (static) board in the base W
  double rms_px = 0.0;    // reprojection RMS of all views through X_WF X_FC, X_WB
  double closed_form_rms_px = 0.0;  // the same for calibrateHandEye's answer before refinement
  std::vector<std::string> used;
};

// Eye-in-hand calibration from flange poses X_WF[k] (W = robot base) and board views taken by the
// camera riding on the flange at those poses, with the board static. calibrateHandEye gives the
// first estimate; with `refine`, X_FC and X_WB are then refined together (Levenberg-Marquardt)
// by minimizing the reprojection error of every corner in every view. Throws std::runtime_error
// if fewer than `min_views` views have a board or the motions do not span two rotation axes.
HandEyeResult calibrate_hand_eye(const std::string& camera, const CameraModel& model,
                                 const std::vector<Eigen::Isometry3d>& X_WF,
                                 const std::vector<BoardView>& views,
                                 HandEyeMethod method = HandEyeMethod::kPark, bool refine = true,
                                 int min_views = 5);

struct ExtrinsicResult {
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
  double rms_px = 0.0;
  std::vector<std::string> used;
};

// A fixed camera's pose from views of the board lying at known poses X_WB[k]: solvePnP over the
// corners of every view mapped into W, refined by Levenberg-Marquardt. Throws std::runtime_error
// naming the camera if no view has a board.
ExtrinsicResult calibrate_extrinsics(const std::string& camera, const CameraModel& model,
                                     const std::vector<Eigen::Isometry3d>& X_WB,
                                     const std::vector<BoardView>& views);

// Board pose in the camera from one detection (solvePnP IPPE + LM refinement). Returns false if
// the detection has fewer than 4 corners.
bool board_pose(const CameraModel& model, const BoardDetection& detection, Eigen::Isometry3d* X_CB,
                double* rms_px = nullptr);

// ---- calibration file -----------------------------------------------------------------------------

// Writes the calibration as OpenCV FileStorage YAML (cameras: name, parent, image size, K, dist,
// X_WC, X_LC, rms_px; stereo: name, left, right, X_LR, rms_px; source), atomically (temp file +
// rename). Throws std::runtime_error naming the path if it cannot be written.
void write_calibration(const std::string& path, const RigCalibration& calibration);

// Reads a file written by write_calibration (or by hand in the same layout). Poses must be rigid
// 4x4 (rotation orthonormal to 1e-6). Throws std::runtime_error "path: cameras[i].field: what"
// for a missing or malformed field and "path: ..." for a missing or unparsable file.
RigCalibration read_calibration(const std::string& path);

// ---- error injection ---------------------------------------------------------------------------

// Calibration errors to inject: each is the exact size of the perturbation applied, its
// direction (sign, axis) drawn from the seed. Zero leaves that part untouched.
struct CalibrationError {
  double focal_scale = 0.0;             // relative: fx, fy *= 1 +- focal_scale (same sign)
  double principal_point_px = 0.0;      // (cx, cy) moved this far, px
  double extrinsic_rotation_deg = 0.0;  // fixed cameras: X_WC turned by this angle, deg
  double extrinsic_translation_m = 0.0; // fixed cameras: X_WC moved this far, m
  double hand_eye_rotation_deg = 0.0;   // cameras on a link: X_LC turned by this angle, deg
  double hand_eye_translation_m = 0.0;  // cameras on a link: X_LC moved this far, m
  double stereo_baseline_m = 0.0;       // |X_LR translation| changed by +- this, m
  bool any() const;
};

// A copy of `calibration` with `error` applied, every camera and pair drawing its own direction
// from `seed` (same seed, same result). Stereo pairs: X_LR is perturbed after the cameras and the
// right camera's X_WC becomes X_WC(left) * X_LR again. `source` gains "+ injected error".
RigCalibration inject_calibration_error(const RigCalibration& calibration,
                                        const CalibrationError& error, std::uint64_t seed);

// ---- sessions ----------------------------------------------------------------------------------

struct SessionCamera {
  std::string name;
  bool wrist = false;
  std::string parent;  // wrist: link the camera rides on (the flange of arm_poses)
  DistortionModel distortion = DistortionModel::kRadial2;
};

struct SessionStereo {
  std::string name, left, right;
};

struct SessionTableBoard {
  std::string image;  // file name in each fixed camera's folder
  Eigen::Isometry3d X_WB = Eigen::Isometry3d::Identity();
};

struct SessionArmPose {
  std::string camera;  // the wrist camera
  std::string image;   // file name in its folder
  Eigen::Isometry3d X_BaseFlange = Eigen::Isometry3d::Identity();
};

// The contents of session.yaml.
struct Session {
  BoardSpec board;
  std::vector<SessionCamera> cameras;
  std::vector<SessionStereo> stereo;
  std::vector<SessionTableBoard> table_boards;
  std::vector<SessionArmPose> arm_poses;
};

// Writes <folder>/session.yaml (the folder is created). Throws std::runtime_error naming the path.
void write_session(const std::string& folder, const Session& session);
// Reads <folder>/session.yaml. Throws std::runtime_error "path: field: what" (a missing folder or
// file says how to record one).
Session read_session(const std::string& folder);

struct CalibrateOptions {
  HandEyeMethod hand_eye_method = HandEyeMethod::kPark;
  bool refine_hand_eye = true;
  int min_intrinsic_views = 8;
  int min_stereo_views = 5;
  int min_hand_eye_views = 5;
};

// What one calibration step did.
struct CalibrationStep {
  std::string step;    // "intrinsics", "stereo", "extrinsics", "hand_eye"
  std::string target;  // camera or pair name
  double rms_px = 0.0;
  int views_used = 0;
  std::vector<std::string> rejected;  // "image: why"
};

struct SessionResult {
  RigCalibration calibration;
  std::vector<CalibrationStep> steps;
};

// Calibrates every camera of a session folder: intrinsics per camera, then each stereo pair, the
// fixed cameras' extrinsics (from table_boards) and the wrist cameras' hand-eye (from arm_poses).
// A fixed camera without a table-board view keeps X_WC = identity and the step says so in
// `rejected`. Throws std::runtime_error naming the path and what to do for a missing folder,
// an unreadable image, or too few views with a detected board.
SessionResult calibrate_session(const std::string& folder, const CalibrateOptions& options = {});

}  // namespace twinpick::perception
