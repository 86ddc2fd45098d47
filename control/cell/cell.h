// The sorting cell: the one place where perception meets motion. One episode is
//   perceive (overview cameras) -> choose the next parcel (on the table, fully exposed, highest
//   first) -> plan its pick (pre-grasp above the face, straight approach along the face normal,
//   vertical lift) -> move to the pre-grasp -> read its label (wrist camera, from the pre-grasp:
//   its frame is decoded while the arm goes on, where a reject bin takes what reads nothing)
//   -> approach -> tool on, wait for the tool's own signal (vacuum switch / jaw stopped on the
//   object) -> lift -> transfer to the bin the label names (unreadable: the reject bin) ->
//   release -> perceive again, until the cameras see nothing left, the pick budget is spent, or
//   the driver faults.
// Failures: a grasp that does not seal is retried from a fresh perception (at most
// max_attempts_per_parcel at one place, then that place is skipped until the next parcel is
// sorted or nothing else is left to pick: one more round, 2 x max_attempts_per_parcel failures
// in all); a parcel whose pick cannot
// be planned (IK, joint limits, reach) is skipped with the planner's reason; one lifted whose
// bin the arm cannot reach (over the bin's own rim and pile either, where the transfer height
// is too high there) is released where it is and counts as a failed grasp at its place; a
// driver fault or
// e-stop stops the episode at once with the arm holding (the loop writes nothing more).
//
// The cell sees only what a real cell sees: images (CameraRig), the calibration, the driver's
// encoders and the tool's switches, and its installation data (CellConfig). It runs unchanged
// on sim::SimArm with a rendering rig and on a servo bus with real cameras; time is the
// driver's Clock (in simulation, sleeping advances physics).
//
// Frames: W the world (z up), B the robot base (X_WB), T the chain's tip link, E the tool point
// (X_TE: the suction cup's face centre or the jaw's grasp centre, z along the approach).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "control/arm_driver.h"
#include "control/chain.h"
#include "control/collision.h"
#include "control/robot_description.h"
#include "control/trajectory.h"
#include "perception/calibration_types.h"
#include "perception/detection.h"
#include "perception/pipeline.h"
#include "perception/qr.h"

namespace twinpick::cell {

// A bin as installed: the centre of its inner floor in W, its outer size (z: wall height).
struct BinPlace {
  int id = 0;
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d size = Eigen::Vector3d::Zero();  // outer
  bool reject = false;
  double wall = 0.008;  // m, its walls' thickness (drops keep a parcel inside them)
};

struct CellConfig {
  // installation
  std::vector<BinPlace> bins;  // at least one non-reject bin; parcels without a readable
                               // label go to the (first) reject bin, or are left if there is none
  double table_z = 0.0;                                   // m, table top in W
  Eigen::Vector2d table_center = Eigen::Vector2d(0.6, 0);  // m, W x y
  Eigen::Vector2d table_size = Eigen::Vector2d(0.8, 1.2);  // m
  Eigen::Isometry3d X_WB = Eigen::Isometry3d::Identity();  // robot base in W
  Eigen::VectorXd q_home;                                  // rad (n)
  Eigen::Isometry3d X_TE = Eigen::Isometry3d::Identity();  // tool point in the chain tip
  bool full_pose_ik = true;  // false for 5-DOF arms: position + approach axis, yaw left free
  double jaw_max_width = 0.0;  // m, jaw tools: widest object the jaw can close on
  // jaw tools, in E (z the approach, y the closing direction from the fixed jaw toward the
  // moving one): the fixed jaw's pad face lies jaw_fixed_pad along -y, the fingertips reach
  // jaw_reach past E along z. A jaw grasp puts the fixed pad jaw_side_gap beside the face's
  // side and E halfway down the parcel, the fingertips at least jaw_tip_clearance above the
  // table; there is no guarded touch (the jaw closes where it stops).
  double jaw_fixed_pad = 0.0;
  double jaw_reach = 0.0;
  double jaw_side_gap = 0.004;
  double jaw_tip_clearance = 0.003;
  // the jaw's opening (m, between the pads) at its positions (rad), opening increasing; the
  // approach opens it to the parcel's width + 2 x jaw_open_margin only (a fully open jaw lands
  // on the neighbours). Empty: fully open.
  std::vector<std::pair<double, double>> jaw_gap_table;  // (q rad, gap m)
  double jaw_open_margin = 0.008;
  // the fingers' footprint (m): width along E's x, thickness along y (pad and finger); a jaw
  // placement whose fingers would come down on a neighbouring face is not taken (the cell
  // tries the other side, then across the long side, then another parcel)
  double jaw_finger_width = 0.024;
  double jaw_finger_thickness = 0.012;
  // s the jaw must report a grip without a break before the grasp counts (a jaw springs back
  // off the parcel when it first meets it: the first instant it stands still is no grip)
  double jaw_grip_confirm = 0.1;

  // motion
  double velocity_scale = 0.8;      // of the URDF joint velocity limits
  double acceleration_scale = 0.8;  // of URDF velocity / 0.5 s
  // how every motion but the approach's last line and the guarded touch (always cycloidal) is
  // timed; a scenario's episode.time_profile sets it (time_optimal by default there)
  control::TimeProfile time_profile = control::TimeProfile::kCycloidal;
  double tool_speed = 1.0;          // m/s, straight lines
  double tool_acceleration = 4.0;   // m/s^2
  double approach_distance = 0.15;  // m: the pre-grasp is this far out along the face normal
  double standoff = 0.006;          // m short of the perceived face where the guarded move starts
  double press_depth = 0.01;        // m past the face the guarded move may go (perception error)
  double touch_speed = 0.08;        // m/s of the guarded move
  double touch_force = 20.0;        // N: the guarded move also ends when the arm pushes this hard
  double clearance = 0.30;          // m above the table top for transfers (at least: a transfer
                                    // also keeps the parcel's hang above every bin rim, and
                                    // above every face seen higher than its own)
  double transfer_margin = 0.03;    // m a hanging parcel keeps above higher faces
  // m from the base (xy): > 0, a transfer from farther out first comes in to this radius, turns
  // there and goes out to the bin (for a ring of bins around a small arm: the parcel does not
  // pass over the bins, or what is sorted in them, at a transfer height that clears only the
  // rims). 0: straight round at the pick's radius
  double transfer_radius = 0.0;
  // the fill at which the parcels in a bin pile up (no camera sees the bins: the cell counts
  // what it dropped there, and where: control/cell/bin_fill.h); transfers clear that pile, or
  // only the rims at 0
  double pile_fill = 0.35;
  // m: parcel bottom above the bin rim at release (the release is at the transfer height, or,
  // where the arm cannot reach that high over the bin, this much over its own rim and pile)
  double drop_height = 0.03;
  double seal_timeout = 0.4;        // s to wait for the tool's signal
  double release_time = 0.2;        // s with the tool off above the bin
  // A frame from a camera on the arm (the label views, a scan's stops, a pipeline's frame of
  // it) is taken with the arm still: the arm holds its last goal until no joint moves faster
  // than still_velocity (rad/s), for at most still_timeout s (then the frame is taken anyway, and the event says so). A servo
  // ends its move behind the plan, and the camera's pose is computed from the joints as read
  // (the mean of the readings before and after the frame), so a frame taken on the move is
  // placed where it was not. 0: never waits
  double still_velocity = 0.1;
  double still_timeout = 1.0;
  double settle_time = 0.05;        // s holding still once the tool holds, before lifting
  // the arm's own capsules (control::arm_capsules): every pick's motions are checked against
  // the arm itself before they run (a forearm folded onto the shoulder to reach a face tilted
  // toward the base stalls the arm: its servos' effort reads as a push); empty: not checked
  std::vector<control::LinkCapsule> self_capsules;
  int self_adjacent = 1;  // capsule pairs this close along the chain are not checked
  // each pick's motions are also checked against the other parcels seen (each face's outline
  // seen from above, from the table up to its highest corner), with the tool (flange to E,
  // tool_radius wide): a joint move to the pick that comes nearer than this goes by a via
  // point, another yaw is tried, or the pick waits for its neighbours (and where every pick
  // left waits, the next goes unchecked); m, negative: not checked (needs self_capsules)
  double scene_clearance = 0.01;

  // budgets
  int max_attempts_per_parcel = 2;  // failed grasps at one place before it is skipped
  int max_picks = 50;               // grasp attempts in the episode
  double time_budget = 600.0;       // s on the Clock
  double same_place = 0.03;         // m: detections this close are the same parcel
  // m: a label read by a grasp that did not hold stays with its parcel this far away, once
  // nothing is seen at the grasp's place any more (the touch pushed or tipped it), for the
  // detection nearest that place if it reads no label of its own; 0 = the same place only
  double label_follow = 0.07;
  double min_face = 0.05;           // m: a face's short side must be this long for the tool
                                    // (suction: the cup diameter and a margin)
  // a face narrower than min_face (a parcel on its side or end, taller than that face is
  // wide) is pushed over across its short side once nothing else is pickable: the tool, off,
  // comes down beside it and pushes at three quarters of its height, toward the robot where it
  // has room to fall (on the table, onto no other face seen), else away. A parcel that slid or
  // stood instead gets one more push, 1 cm below its top edge; then it is left
  bool topple_narrow = true;
  double tool_radius = 0.025;       // m: the tool's footprint around its axis (pushes)
  double max_face_height = 0.45;    // m above the table: anything higher is not a parcel
  double self_filter = 0.08;        // m: detections this close to the arm's links are the arm

  // perception
  // a motion sequence, for a pipeline that reads a camera riding on the arm (motion stereo):
  // scan_frames > 0 frames, taken with the arm still at evenly spaced stops of the tool point
  // E from scan_from to scan_to (W), E pointing straight down and turned so that the camera's
  // image x runs along the line, or against it where only that is reached (the pairs' baselines
  // lie along the image rows; the scan runs from the end nearer the arm). 0: one frame of each
  // camera where the arm stands. With a scan, nothing is perceived during a release, and there
  // is no self-filter (the camera must be mounted so that the tool stays out of its view).
  int scan_frames = 0;
  Eigen::Vector3d scan_from = Eigen::Vector3d::Zero();
  Eigen::Vector3d scan_to = Eigen::Vector3d::Zero();
  double scan_settle = 0.05;  // s held still at each stop before its frame
  std::string label_camera = "wrist";  // reads labels on the way to the grasp ("" = never)
  double label_distance = 0.25;        // m from the label camera to the face it reads
  // rad: a target face tilted this far or more from level (a parcel leaning on another),
  // whose label view read no label on it, gets a second view: the camera turned from the
  // face's normal halfway toward its upper side's (the side through its upper edge, which
  // faces the sky about as much and may carry the parcel's label: labels_on_upper_side), aimed
  // at that edge. The arm waits for the first view's decode on such faces where a second view
  // is reachable (and second_view_paper asks). pi/2 = never; 43 deg by default: over seeds 1-40
  // of the default cell 9 views read 5 labels and mend 2 mis-sorts (README, Measured, session 20)
  double second_view_tilt = 43.0 * M_PI / 180.0;
  // and only where the scene's frames (the fixed cameras' that found the parcels) show label
  // paper on that upper side, this fraction of a label's area or more
  // (unread_label_on_upper_side); 0 = without looking (every such face's view waits)
  double second_view_paper = 0.1;
  // a target whose label view saw label paper on it but read no label (a neighbour lying across
  // the label, a shadow's edge through it: QR pipeline's unread_labels, from a tenth of a label
  // on the face to under 85 % of one: more is a whole label that does not read, damaged, which
  // no wait mends) waits, untouched, until nothing else is left to pick, once per place;
  // then it goes as it reads (with a reject bin, the label is decoded during the approach: the
  // arm backs up from the standoff). Off by default: over seeds 1-40 of the default cell its 4
  // waits read no label (README, Measured, session 18)
  bool defer_unread_labels = false;
  // a suction target whose label view reads two labels inside its outline is two parcels seen
  // as one: the cup goes onto the label it sorts by instead of the face's centre (with a reject
  // bin, where the label is decoded during the approach)
  bool split_merged_faces = true;
  // m outside the target's outline a label's centre may lie and count for it (beyond 1 cm, only
  // where it lies on no other face seen): a face the cloud cut short of its label
  double label_margin = 0.03;
  double perception_latency = 0.25;    // s the arm waits per perception (simulation: charged on
                                       // the Clock; hardware: the real time has passed already)
  double planning_latency = 0.02;      // s the arm waits per pick plan (charged the same way)
  double control_period = 0.002;       // s
};

struct CellEvent {
  double t = 0.0;         // s on the Clock, from the episode start
  double duration = 0.0;  // s
  // perceive | plan | approach | read_label | grasp | lift | transfer | release | retry | skip
  // | topple | fault | home (a perceive with a scan includes its motion)
  std::string kind;
  int pick = -1;  // the pick it belongs to (-1: none)
  std::string detail;
};

// One grasp attempt, as the cell saw it.
struct PickRecord {
  int pick = 0;
  Eigen::Vector3d p_W_target = Eigen::Vector3d::Zero();  // the perceived grasp point
  perception::ParcelDetection detection;
  std::optional<std::string> label;  // payload read
  int bin = -1;                      // destination chosen (-1: none yet)
  // sorted (released over its bin while the tool still held it) | grasp_failed (no seal) |
  // dropped (lost during the transfer) | unreachable (not planned, nothing moved; or lifted,
  // and its bin cannot be reached: released where it is, t_grasped set, a failure at its place)
  // | deferred
  // (its label view saw label paper but read none: it waits, untouched; defer_unread_labels)
  // | fault
  std::string outcome;
  std::string reason;  // in words, for anything but sorted
  int attempt = 1;     // at this place
  double t_start = 0.0, t_end = 0.0;  // s
  double perception_s = 0.0, planning_s = 0.0, motion_s = 0.0;  // s on the Clock
  double t_grasped = -1.0, t_released = -1.0;
};

struct CellResult {
  // table_clear (the cameras see no parcel left on the table) | nothing_pickable (every parcel
  // seen was skipped, or the faces left on the table, seen again by a second look within 2 cm,
  // are too narrow for the tool) | perception_failed (twice a flagged result with nothing in it: the flag is in
  // message) | attempt_budget | time_budget | driver_fault
  std::string stop_reason;
  std::string message;
  std::vector<CellEvent> events;
  std::vector<PickRecord> picks;  // every attempt, including skipped and failed ones
  int perception_calls = 0;
  double perception_wall_ms = 0.0;  // total, wall (the computer's real cost)
  double planning_wall_ms = 0.0;
  double duration = 0.0;  // s on the Clock
};

// One line for a log: "[12.34 s] grasp #3: detail" (the pick and the detail when there are).
std::string to_string(const CellEvent& e);

// Where images come from: the simulator renders, hardware grabs. capture() returns the image
// taken now (the arm still), BGR CV_8UC3. Throws std::runtime_error naming the camera.
class CameraRig {
 public:
  virtual ~CameraRig() = default;
  virtual cv::Mat capture(const std::string& camera) = 0;
};

// Watches an episode (reports, keyframes, progress). Never changes what the cell does.
class CellObserver {
 public:
  virtual ~CellObserver() = default;
  virtual void on_event(const CellEvent&) {}
  // after every perception: its input frames, the result, the detection chosen (-1: none)
  virtual void on_perception(const perception::PerceptionInput&, const perception::PerceptionResult&,
                             int /*chosen*/) {}
  // a label read: the label camera's frame and what the QR pipeline found on it
  virtual void on_label(const perception::Frame&, const perception::PerceptionResult&, int /*pick*/) {}
  // the tool reported hold (t on the Clock) for a pick
  virtual void on_grasped(const PickRecord&) {}
  // the tool let go over a bin
  virtual void on_released(const PickRecord&) {}
};

class Cell {
 public:
  // All references must outlive the Cell. The arm is `robot` from its root to `tip_link` (the
  // tool's link; wrist cameras may ride on any link of that chain). Throws
  // std::invalid_argument for a config that cannot work (no sort bin, q_home of the wrong size,
  // a label camera the calibration lacks, a scan without a camera on the arm or out of its
  // reach), naming the field.
  Cell(CellConfig config, const control::RobotDescription& robot, const std::string& tip_link,
       const perception::Pipeline& pipeline,
       const perception::QrPipeline& labels, const perception::RigCalibration& calibration,
       control::ArmDriver& arm, control::Clock& clock, CameraRig& cameras);
  ~Cell();
  Cell(const Cell&) = delete;
  Cell& operator=(const Cell&) = delete;

  void set_observer(CellObserver* observer);
  // A second pipeline, run on the same frames when the first finds nothing it can pick (it
  // must read a subset of the first's cameras, or its own are captured too). nullptr: none.
  void set_fallback(const perception::Pipeline* fallback);

  // Runs one episode: opens and enables the driver if needed, sorts, returns home, leaves the
  // driver enabled (or in its fault state). Never throws for what the world does (a parcel
  // that is not there, an unreachable pose, a fault): that is in the result.
  CellResult run();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Detections the cell may pick: centre over the table (inside its outline, above its top, below
// max_face_height), a face whose short side is at least min_face (when the pipeline measured
// it), in the order the cell tries them: fully exposed first, then the highest face first (2 cm
// bands), then the larger face. Indices into result.parcels.
std::vector<int> pick_order(const perception::PerceptionResult& result, const CellConfig& config);

// A label read on a detection's face: its payload, its centre on the face's plane (W), and
// whether it lies within the outline's own 1 cm (not only within label_margin).
struct LabelOnFace {
  std::string payload;
  Eigen::Vector3d p_W;
  bool inside = false;
};
// The labels read on a detection's face from one frame, nearest the face's centre first (the
// first is the one the cell sorts by): among `labels` read in `frame`, those whose centre lies
// on the face (within label_margin m outside its outline, and beyond 1 cm of it only where it
// lies on none of the `others` seen (1 cm margin); and within 20 mm of its plane; a label the
// reader could not place in W is placed where its centre's ray meets the face's plane, and
// counts only where each of its corners' rays meets that plane within label_margin of the
// outline: a symbol whose corners fit no square is partly hidden, perhaps by the target lying
// across a lower neighbour's label), and
// whose normal, when placed, is within 25 deg of the face's in its pose or in its mirror pose
// (LabelReading::X_WL_mirror: a small label's pose can come out as the wrong one of its two
// solutions). A label beside the face is a
// neighbour's, even when the face's own label is not in view (it may face down): none then. Two
// inside it: the face is two parcels seen as one.
std::vector<LabelOnFace> labels_on_face(const perception::ParcelDetection& face,
                                        const std::vector<perception::LabelReading>& labels,
                                        const perception::Frame& frame, double label_margin = 0.01,
                                        const std::vector<perception::ParcelDetection>& others = {});

// Label paper seen on a detection's face but not read (a neighbour lying across the label, a
// shadow's edge through it): of the QR pipeline's `unread` blobs of `frame`, those whose
// centroid's ray (through the frame's lens model, its distortion removed) meets the face's
// plane inside its outline, each outline back-projected onto that plane. The largest one's area
// there (m^2) that is at most `max_area` (larger: not a label), 0 for none.
double unread_label_on_face(const perception::ParcelDetection& face,
                            const std::vector<perception::UnreadLabel>& unread, const perception::Frame& frame,
                            double max_area);

// A face tilted far toward the side (a parcel leaning on another) shares its upper edge with
// a side of its parcel that faces the sky about as much: the face's in-plane axis (+-x or +-y
// of X_WP) that points most up, the face's half extents across and along that edge, and the
// edge's middle (W).
struct UpperSide {
  Eigen::Vector3d axis = Eigen::Vector3d(0, 0, -2);
  double half = 0.0, half_along = 0.0;  // m
  Eigen::Vector3d edge_W = Eigen::Vector3d::Zero();
};
UpperSide upper_side(const perception::ParcelDetection& face);
// The labels read on that side (a parcel leaning at about 45 deg has two sides about as high
// as each other, and either may be the one its label is on). A label counts when it is placed in W, its
// normal (pose or mirror pose) is within 25 deg of the side's, and its centre lies 5 mm to
// 25 cm behind the face's plane, within 3 cm of the side's plane through the edge, no farther
// along the edge than the face's outline (1 cm margin), and on none of the `others` seen.
// Nearest the edge's middle first. None for a round face.
std::vector<LabelOnFace> labels_on_upper_side(const perception::ParcelDetection& face,
                                              const std::vector<perception::LabelReading>& labels,
                                              const std::vector<perception::ParcelDetection>& others = {});
// Label paper on that side in a frame of another camera (a fixed one, which sees the side from
// above): of the `unread` blobs of `frame` (find_unread_labels with nothing read), those whose
// centroid's ray meets the side's plane through the edge 5 mm to 25 cm behind the face's plane
// (the face's own label meets it in front), no farther along the edge than the face's outline
// (1 cm margin), and passes through none of the `others` on its way there (a neighbour's label;
// the side itself, seen as a face, does not count), each outline back-projected onto the side's
// plane. The largest one's area there (m^2) that is at
// most `max_area`, 0 for none (a round face, a side the camera sees from behind).
double unread_label_on_upper_side(const perception::ParcelDetection& face,
                                  const std::vector<perception::UnreadLabel>& unread, const perception::Frame& frame,
                                  double max_area, const std::vector<perception::ParcelDetection>& others = {});

// The tool pose E at a detection's grasp point, origin at O: z along the approach (into the
// face). Suction: x as close as possible to `x_hint_W` (projected onto the face). Jaw: y along
// the line E-F the jaw closes on, x along the face's long side (the sign of x closer to the
// hint; y follows, the jaw being symmetric).
Eigen::Isometry3d grasp_tool_pose(const perception::ParcelDetection& detection, bool jaw,
                                  const Eigen::Vector3d& x_hint_W);

}  // namespace twinpick::cell
