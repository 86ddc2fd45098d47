// Scenario: everything a run is determined by, as plain data with defaults.
//
// A scenario is loaded from YAML (load_scenario), every field validated, unknown
// keys rejected with "file:line: path.to.field: what is wrong". The fully resolved
// scenario (defaults filled in) is written next to every output (to_yaml) and loads
// back to an equal Scenario. The schema is documented in scenarios/README.md.
//
// Units: SI (m, kg, rad, s) except where a field name or comment says otherwise
// (fovy and tilt are in degrees, vacuum in kPa, pixel noise in 8-bit grey levels).
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "control/trajectory.h"
#include "perception/calibration.h"
#include "perception/pipelines.h"

namespace twinpick::sim {

using Vec2 = std::array<double, 2>;
using Vec3 = std::array<double, 3>;

// A closed interval [min, max]; YAML: [min, max]. min <= max is validated.
struct Range {
  double min = 0.0;
  double max = 0.0;
  bool operator==(const Range& o) const { return min == o.min && max == o.max; }
};

// A rigid pose in its parent frame (W unless said otherwise).
// YAML: {position: [x, y, z], rpy: [r, p, y]} or {position: [...], look_at: [...], up: [...]}.
// Orientation: R = Rz(yaw) * Ry(pitch) * Rx(roll) (rad). For cameras the rotated frame is the
// OpenCV camera frame (x right, y down, z forward); look_at, when given, points z at that point
// and puts the image's up direction (-y) as close to `up` as possible, and rpy is ignored.
struct Pose {
  Vec3 position{0.0, 0.0, 0.0};
  Vec3 rpy{0.0, 0.0, 0.0};
  std::optional<Vec3> look_at;
  Vec3 up{0.0, 0.0, 1.0};
  bool operator==(const Pose& o) const {
    return position == o.position && rpy == o.rpy && look_at == o.look_at && up == o.up;
  }
};

// ---- cell ----------------------------------------------------------------------------------

struct Table {
  Vec2 size{0.8, 1.2};    // x (depth, away from the robot) and y (width), m
  Vec2 center{0.6, 0.0};  // table centre in W (x, y), m
  double top_z = 0.0;     // height of the table top in W, m (W origin is the robot base)
  double height = 0.75;   // table top above the floor, m (the floor is at top_z - height)
  bool operator==(const Table& o) const {
    return size == o.size && center == o.center && top_z == o.top_z && height == o.height;
  }
};

// An open-topped bin (or stacking point) the arm sorts parcels into. Carries a QR label.
struct Bin {
  int id = 1;                    // the number parcel labels name ("BIN:<id>"); unique, >= 0
  std::string label;             // text of the bin's own QR label; empty -> "BIN:<id>"
  Vec3 position{0.0, 0.5, 0.0};  // centre of the bin's inner floor in W, m
  Vec3 size{0.40, 0.35, 0.15};   // outer size x, y, z (wall height), m
  bool reject = false;           // the bin for parcels whose label cannot be read
  bool operator==(const Bin& o) const {
    return id == o.id && label == o.label && position == o.position && size == o.size &&
           reject == o.reject;
  }
};

struct Cell {
  Table table;
  std::vector<Bin> bins;  // default: bins 1..3 and a reject bin 4 around the robot
  bool operator==(const Cell& o) const { return table == o.table && bins == o.bins; }
};

// ---- parcels -------------------------------------------------------------------------------

struct ParcelSize {  // full edge lengths, m; cylinders take their diameter from x, height from z
  Range x{0.08, 0.20};
  Range y{0.06, 0.15};
  Range z{0.04, 0.10};
  bool operator==(const ParcelSize& o) const { return x == o.x && y == o.y && z == o.z; }
};

struct ShapeMix {  // relative weights, >= 0, not all zero
  double box = 1.0;
  double cylinder = 0.0;
  bool operator==(const ShapeMix& o) const { return box == o.box && cylinder == o.cylinder; }
};

enum class LabelMode { kQr, kNone };

struct Labels {
  LabelMode mode = LabelMode::kQr;
  // payload template; {bin} -> destination bin id, {id} -> parcel id ("P0007")
  std::string payload = "BIN:{bin};ID:{id}";
  double size = 0.05;                // edge of the square label, m (shrunk to fit the top face)
  double unreadable_fraction = 0.0;  // fraction of parcels whose label is damaged (unreadable)
  bool operator==(const Labels& o) const {
    return mode == o.mode && payload == o.payload && size == o.size &&
           unreadable_fraction == o.unreadable_fraction;
  }
};

enum class Palette { kCardboard, kMixed };

struct Appearance {
  Palette palette =
      Palette::kCardboard;  // cardboard browns, or browns + white/grey/coloured mailers
  bool texture = true;      // speckled surface texture per parcel
  bool tape = true;         // a strip of packing tape across the top
  bool operator==(const Appearance& o) const {
    return palette == o.palette && texture == o.texture && tape == o.tape;
  }
};

struct DropRegion {  // in W, m
  Range x{0.32, 0.72};
  Range y{-0.32, 0.32};
  bool operator==(const DropRegion& o) const { return x == o.x && y == o.y; }
};

struct Drop {
  DropRegion region;
  Range height{0.02, 0.30};    // lowest point above the table top at release, m
  double tilt_max_deg = 20.0;  // max tilt of the parcel's z axis from vertical at release, deg
  // m between the parcels' outlines at release (0: anywhere, parcels released onto others
  // stack); release points are drawn again until they keep it, and a parcel that finds no such
  // place is a scenario error
  double min_gap = 0.0;
  bool operator==(const Drop& o) const {
    return region == o.region && height == o.height && tilt_max_deg == o.tilt_max_deg && min_gap == o.min_gap;
  }
};

// The parcels are simulated until every parcel's linear speed stays below linear_tol and
// angular speed below angular_tol for hold_time, or max_time (simulated) passes.
struct Settle {
  double max_time = 6.0;      // s (simulated)
  double linear_tol = 0.005;  // m/s
  double angular_tol = 0.05;  // rad/s
  double hold_time = 0.25;    // s
  bool cache = true;          // cache the settled state per resolved scenario
  bool operator==(const Settle& o) const {
    return max_time == o.max_time && linear_tol == o.linear_tol && angular_tol == o.angular_tol &&
           hold_time == o.hold_time && cache == o.cache;
  }
};

struct Parcels {
  int count = 20;  // 0..200
  ParcelSize size;
  std::optional<Range> mass;    // kg; when set, overrides density
  Range density{100.0, 400.0};  // kg/m^3
  ShapeMix shapes;
  Labels labels;
  Appearance appearance;
  Drop drop;
  Settle settle;
  bool operator==(const Parcels& o) const {
    return count == o.count && size == o.size && mass == o.mass && density == o.density &&
           shapes == o.shapes && labels == o.labels && appearance == o.appearance &&
           drop == o.drop && settle == o.settle;
  }
};

// ---- robot ---------------------------------------------------------------------------------

enum class ToolKind { kSuction, kJaw };

struct Suction {
  double cup_diameter = 0.04;  // m
  double vacuum_kpa = 60.0;    // kPa below ambient; holding force = vacuum * cup area
  bool operator==(const Suction& o) const {
    return cup_diameter == o.cup_diameter && vacuum_kpa == o.vacuum_kpa;
  }
};

struct Robot {
  std::string model = "ur5e";  // models/<model>/<model>.urdf: "ur5e" or "so101"
  Pose base;                   // pose of the robot's base link in W
  ToolKind tool = ToolKind::kSuction;
  Suction suction;
  std::vector<double> home;  // joint positions at start, rad; empty -> the model's default
  bool operator==(const Robot& o) const {
    return model == o.model && base == o.base && tool == o.tool && suction == o.suction &&
           home == o.home;
  }
};

// ---- cameras -------------------------------------------------------------------------------

enum class CameraKind { kFixed, kStereo, kWrist };

struct Distortion {  // radial, OpenCV convention; applied to the rendered image, published as is
  double k1 = 0.0;
  double k2 = 0.0;
  bool operator==(const Distortion& o) const { return k1 == o.k1 && k2 == o.k2; }
};

// A camera. kind stereo makes two cameras "<name>_left" and "<name>_right": pose is the left
// camera's, the right one sits `baseline` along the left camera's +x axis, same orientation.
// kind wrist mounts the camera on the robot link `parent`, pose relative to that link.
struct Camera {
  std::string name = "camera";  // [a-z0-9_]+, unique
  CameraKind kind = CameraKind::kFixed;
  Pose pose;
  std::string parent;        // wrist only: robot link name; default the arm's tool flange
  int width = 1280;          // px, 16..4096
  int height = 720;          // px, 16..4096
  double fovy = 45.0;        // vertical field of view, deg (0, 160)
  double baseline = 0.12;    // stereo only, m
  double noise_sigma = 0.0;  // Gaussian pixel noise, 8-bit grey levels
  Distortion distortion;
  bool operator==(const Camera& o) const {
    return name == o.name && kind == o.kind && pose == o.pose && parent == o.parent &&
           width == o.width && height == o.height && fovy == o.fovy && baseline == o.baseline &&
           noise_sigma == o.noise_sigma && distortion == o.distortion;
  }
};

// ---- lighting and rendering ----------------------------------------------------------------

struct Light {
  Vec3 position{0.6, 0.0, 2.0};  // W, m
  Vec3 target{0.6, 0.0, 0.0};    // the light points at this point (W, m)
  bool directional = false;
  double intensity = 0.6;  // diffuse, 0..1 per channel
  bool cast_shadow = true;
  bool operator==(const Light& o) const {
    return position == o.position && target == o.target && directional == o.directional &&
           intensity == o.intensity && cast_shadow == o.cast_shadow;
  }
};

struct LightRandomization {  // per light, drawn from the scenario seed
  double intensity = 0.0;    // relative: intensity *= 1 + U(-r, r)
  double position = 0.0;     // m: each coordinate += U(-r, r)
  bool operator==(const LightRandomization& o) const {
    return intensity == o.intensity && position == o.position;
  }
};

struct Lighting {
  std::vector<Light> lights;  // default: one shadow-casting key light and one fill light
  double ambient = 0.25;      // 0..1
  LightRandomization randomize;
  bool operator==(const Lighting& o) const {
    return lights == o.lights && ambient == o.ambient && randomize == o.randomize;
  }
};

enum class RenderBackend { kOsmesa, kEgl, kAuto };

struct Render {
  RenderBackend backend = RenderBackend::kOsmesa;  // auto: EGL if it initializes, else OSMesa
  bool shadows = true;
  int shadow_size = 2048;  // px, power of two, 256..8192
  int antialias = 4;       // multisamples for colour images (0 = off); depth/seg never use it
  bool operator==(const Render& o) const {
    return backend == o.backend && shadows == o.shadows && shadow_size == o.shadow_size &&
           antialias == o.antialias;
  }
};

// ---- perception ----------------------------------------------------------------------------

// How `motion_stereo` captures its sequence: the wrist camera moves `length` along its own x axis
// (image right) from the arm's home pose, taking `frames` images evenly spaced.
struct MotionCapture {
  double length = 0.10;  // m
  int frames = 4;        // >= 2 (the method needs >= 3 to average parallax)
  bool operator==(const MotionCapture& o) const {
    return length == o.length && frames == o.frames;
  }
};

// The perception stack of a run: which pipeline, its parameters, and which calibration it uses.
// The stack never sees the simulator's true camera parameters: `calibration` names a calibration
// file (relative paths are relative to the scenario file), and "" calibrates the rig in the
// simulator from rendered boards (cached). `calibration_error` is then injected (seeded by the
// scenario seed) to test robustness.
struct Perception {
  std::string pipeline = "stereo_quad";  // a registered pipeline (perception/pipelines.h)
  // run on the same frames when the pipeline finds nothing to pick ("" = none); `twinpick run`
  std::string fallback;
  std::string calibration;
  perception::CalibrationError calibration_error;
  MotionCapture motion;
  perception::PipelineSettings settings;  // YAML: one block per pipeline, e.g. stereo_quad: {...}
  // compares every field (through the scenario writer)
  bool operator==(const Perception& o) const;
};

// ---- the episode (`twinpick run`) ----------------------------------------------------------

// How the cell behaves: motion speeds, grasp and release timing, retry and time budgets, the
// latency the stack's computing is charged on the simulated clock, and what is recorded.
// The wrist camera's motion sequence for a pipeline that reads it (motion_stereo with target
// parcels): `frames` stops of the tool point from `from` to `to` (W, m), the tool pointing down.
struct Scan {
  int frames = 0;  // 0: no scan (one frame where the arm stands)
  Vec3 from{0.0, 0.0, 0.0};
  Vec3 to{0.0, 0.0, 0.0};
  double settle = 0.05;  // s still at each stop before its frame
  bool operator==(const Scan& o) const {
    return frames == o.frames && from == o.from && to == o.to && settle == o.settle;
  }
};

struct Episode {
  double velocity_scale = 1.0;      // of the URDF joint velocity limits, (0, 1]
  double acceleration_scale = 2.0;  // of URDF velocity / 0.5 s, (0, 4]
  // how joint moves and straight lines are timed within those limits: time_optimal (the
  // fastest under the limits at every point; bang-bang) or cycloidal (smooth ramps, sized from
  // the path's global bounds; slower)
  control::TimeProfile time_profile = control::TimeProfile::kTimeOptimal;
  double tool_speed = 1.5;          // m/s, straight-line approach and lift
  double tool_acceleration = 8.0;   // m/s^2
  double approach_distance = 0.15;  // m: pre-grasp distance out along the face normal
  double clearance = 0.30;          // m above the table top for transfers
  double transfer_radius = 0.0;     // m from the base: transfers turn no farther out (0 = off)
  double pile_fill = 0.35;          // transfers clear each bin's pile at this fill (0 = its rim only)
  double transfer_margin = 0.03;    // m a hanging parcel keeps above faces higher than its own
  double label_distance = 0.25;     // m from the wrist camera to the face whose label it reads
  double label_margin = 0.03;       // m outside the target's outline its label may lie
  double second_view_tilt_deg = 43.0;  // a face this tilted that read no label: a second view (90 = never)
  double second_view_paper = 0.1;      // ...where the scene's frames show this much of a label on its upper side (0: always)
  double scene_clearance = 0.01;    // m the arm keeps off the other parcels seen on its way (< 0: unchecked)
  double label_follow = 0.07;       // m a failed grasp's label follows its parcel (see CellConfig)
  bool split_merged_faces = true;   // a face holding two labels: the cup onto the one it sorts by
  bool defer_unread_labels = false;  // label paper seen on the target, no label read: it waits
  bool topple_narrow = true;        // a face too narrow for the cup: the parcel is pushed over
  double drop_height = 0.03;        // m: parcel bottom above the bin rim at release
  double seal_timeout = 0.4;        // s to wait for the tool's own hold signal
  double release_time = 0.2;        // s with the tool off over the bin
  double still_velocity = 0.1;      // rad/s: a frame from a camera on the arm waits for every joint below this (0: never)
  double still_timeout = 1.0;       // s the arm waits, at most, for it
  int max_attempts_per_parcel = 2;  // failed grasps at one place before it is skipped
  int max_picks = 0;                // grasp attempts in the episode; 0 = 2 x parcels.count + 5
  double time_budget = 600.0;       // s simulated
  double perception_latency = 0.2;   // s charged on the simulated clock per perception
  double planning_latency = 0.02;    // s charged per pick plan
  Scan scan;                         // the wrist camera's scan before each perception
  bool keyframes = true;             // annotated images in keyframes/
  bool video = false;                // overview.mp4 of video_camera
  std::string video_camera;          // a fixed camera of the scenario; "" = a view of the whole cell
  double video_fps = 10.0;           // frames per simulated second
  bool operator==(const Episode& o) const {
    return velocity_scale == o.velocity_scale && acceleration_scale == o.acceleration_scale &&
           time_profile == o.time_profile && tool_speed == o.tool_speed && tool_acceleration == o.tool_acceleration &&
           approach_distance == o.approach_distance && clearance == o.clearance &&
           transfer_radius == o.transfer_radius && pile_fill == o.pile_fill && transfer_margin == o.transfer_margin &&
           label_distance == o.label_distance && label_margin == o.label_margin &&
           second_view_tilt_deg == o.second_view_tilt_deg && second_view_paper == o.second_view_paper && scene_clearance == o.scene_clearance &&
           label_follow == o.label_follow && split_merged_faces == o.split_merged_faces &&
           defer_unread_labels == o.defer_unread_labels &&
           topple_narrow == o.topple_narrow &&
           drop_height == o.drop_height && seal_timeout == o.seal_timeout &&
           release_time == o.release_time && still_velocity == o.still_velocity &&
           still_timeout == o.still_timeout && max_attempts_per_parcel == o.max_attempts_per_parcel &&
           max_picks == o.max_picks && time_budget == o.time_budget &&
           perception_latency == o.perception_latency && planning_latency == o.planning_latency &&
           scan == o.scan && keyframes == o.keyframes && video == o.video && video_camera == o.video_camera &&
           video_fps == o.video_fps;
  }
};

// What the episode must achieve for `twinpick run` to exit 0: a scenario is a regression test.
// Each check applies only when set.
struct Expect {
  std::optional<double> min_sorted_fraction;    // sorted to the right bin / parcels, 0..1
  std::optional<int> max_mis_sorted;            // parcels in a wrong bin
  std::optional<int> max_dropped;               // parcels lost between table and bin
  std::optional<int> max_left;                  // parcels still on the table at the end
  std::optional<int> min_sorted;                // parcels sorted to the right bin
  std::optional<double> min_first_try_rate;     // picks that held at the first attempt, 0..1
  std::optional<double> max_mean_cycle_s;       // s simulated per sorted parcel
  std::optional<double> max_centre_error_mm;    // median centre error of the picked detections
  std::optional<double> max_wall_s;             // s wall for the whole episode
  std::optional<std::string> stop_reason;       // e.g. table_clear
  bool operator==(const Expect& o) const {
    return min_sorted_fraction == o.min_sorted_fraction && max_mis_sorted == o.max_mis_sorted &&
           max_dropped == o.max_dropped && max_left == o.max_left && min_sorted == o.min_sorted &&
           min_first_try_rate == o.min_first_try_rate && max_mean_cycle_s == o.max_mean_cycle_s &&
           max_centre_error_mm == o.max_centre_error_mm && max_wall_s == o.max_wall_s &&
           stop_reason == o.stop_reason;
  }
};

// ---- scenario ------------------------------------------------------------------------------

// Where each field came from, for messages raised after loading: "file:line".
struct SourceMap {
  std::string file;                    // "<default>" for the built-in scenario
  std::map<std::string, int> line_of;  // "cameras[2].fovy" -> 1-based line
  // "file:line: path: " (or "file: path: " when the path did not appear in the file)
  std::string where(const std::string& path) const;
};

struct Scenario {
  std::string name = "default";
  std::string description;
  std::uint64_t seed = 1;
  Cell cell;
  Parcels parcels;
  Robot robot;
  std::vector<Camera> cameras;  // default: stereo pair, top camera, wrist camera
  Lighting lighting;
  Render render;
  Perception perception;
  Episode episode;
  Expect expect;
  SourceMap source;  // not part of the scenario's value (ignored by ==)
  bool operator==(const Scenario& o) const {
    return name == o.name && description == o.description && seed == o.seed && cell == o.cell &&
           parcels == o.parcels && robot == o.robot && cameras == o.cameras &&
           lighting == o.lighting && render == o.render && perception == o.perception &&
           episode == o.episode && expect == o.expect;
  }
};

// All problems found in a scenario, one message per line: "file:line: path.to.field: what".
class ScenarioError : public std::runtime_error {
 public:
  explicit ScenarioError(std::vector<std::string> messages);
  const std::vector<std::string>& messages() const { return messages_; }

 private:
  std::vector<std::string> messages_;
};

// The built-in default cell (the one `twinpick render` uses without a scenario file).
Scenario default_scenario();

// Loads and validates a scenario file. Throws ScenarioError listing every problem.
Scenario load_scenario(const std::string& path);

// Same, from YAML text; `filename` is only used in messages.
Scenario parse_scenario(const std::string& yaml_text, const std::string& filename);

// The fully resolved scenario as YAML (every field, defaults filled in). Numbers are written
// in shortest round-trip form, so parse_scenario(to_yaml(s)) == s.
std::string to_yaml(const Scenario& scenario);

// `s` as a YAML double-quoted scalar (escapes ", \\, control characters), as the writer quotes.
std::string yaml_quote(const std::string& s);

// A stable 64-bit fingerprint of the resolved scenario (FNV-1a of to_yaml), for caches.
std::uint64_t fingerprint(const Scenario& scenario);
// A fingerprint as text: 16 lowercase hex digits.
std::string hex64(std::uint64_t value);

// Names of enum values, as written in YAML.
const char* to_string(CameraKind kind);
const char* to_string(ToolKind kind);
const char* to_string(RenderBackend backend);
const char* to_string(LabelMode mode);
const char* to_string(Palette palette);

}  // namespace twinpick::sim
