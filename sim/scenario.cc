// Scenario loading, validation and writing.
//
// Each struct has one field list, `visit(v, s)`, naming every YAML key with its member and its
// constraints (bounds, pattern, allowed values, when the key is allowed at all) and the checks
// that involve several fields. Reader (YAML -> struct, validating) and Writer (struct -> YAML)
// are the two visitors, so names, defaults and ranges are written once.
#include "sim/scenario.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <type_traits>
#include <utility>

namespace twinpick::sim {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// ---- formatting ----------------------------------------------------------------------------

// shortest text that reads back to the same double
std::string format_number(double x) {
  char buf[64];
  const auto result = std::to_chars(buf, buf + sizeof(buf), x);
  return std::string(buf, result.ptr);
}

template <std::size_t N>
std::string format_vector(const std::array<double, N>& v) {
  std::string out = "[";
  for (std::size_t i = 0; i < N; ++i) out += (i ? ", " : "") + format_number(v[i]);
  return out + "]";
}

std::string join(const std::vector<std::string>& parts, const std::string& separator) {
  std::string out;
  for (std::size_t i = 0; i < parts.size(); ++i) out += (i ? separator : "") + parts[i];
  return out;
}

// "a.b" + "c" -> "a.b.c", "a.b" + "[2]" -> "a.b[2]"
std::string join_path(const std::string& base, const std::string& rel) {
  if (base.empty()) return rel;
  if (rel.empty()) return base;
  return rel[0] == '[' ? base + rel : base + "." + rel;
}

std::string index_path(const std::string& base, std::size_t i) {
  return base + "[" + std::to_string(i) + "]";
}


// ---- enum names (the one table per enum, used by to_string, Reader and Writer) -------------

template <class E>
struct EnumName {
  E value;
  const char* name;
};

template <class E>
struct EnumNames;

template <>
struct EnumNames<CameraKind> {
  static constexpr EnumName<CameraKind> kNames[] = {{CameraKind::kFixed, "fixed"},
                                                    {CameraKind::kStereo, "stereo"},
                                                    {CameraKind::kWrist, "wrist"}};
};
template <>
struct EnumNames<ToolKind> {
  static constexpr EnumName<ToolKind> kNames[] = {{ToolKind::kSuction, "suction"},
                                                  {ToolKind::kJaw, "jaw"}};
};
template <>
struct EnumNames<RenderBackend> {
  static constexpr EnumName<RenderBackend> kNames[] = {{RenderBackend::kOsmesa, "osmesa"},
                                                       {RenderBackend::kEgl, "egl"},
                                                       {RenderBackend::kAuto, "auto"}};
};
template <>
struct EnumNames<LabelMode> {
  static constexpr EnumName<LabelMode> kNames[] = {{LabelMode::kQr, "qr"},
                                                   {LabelMode::kNone, "none"}};
};
template <>
struct EnumNames<Palette> {
  static constexpr EnumName<Palette> kNames[] = {{Palette::kCardboard, "cardboard"},
                                                 {Palette::kMixed, "mixed"}};
};

template <>
struct EnumNames<perception::Binarization> {
  static constexpr EnumName<perception::Binarization> kNames[] = {
      {perception::Binarization::kOtsu, "otsu"}, {perception::Binarization::kAdaptive, "adaptive"}};
};
template <>
struct EnumNames<perception::ForegroundChannel> {
  static constexpr EnumName<perception::ForegroundChannel> kNames[] = {
      {perception::ForegroundChannel::kGray, "gray"},
      {perception::ForegroundChannel::kTableContrast, "table_contrast"}};
};
template <>
struct EnumNames<perception::MotionStereoMode> {
  static constexpr EnumName<perception::MotionStereoMode> kNames[] = {
      {perception::MotionStereoMode::kMotionStereo, "motion_stereo"},
      {perception::MotionStereoMode::kMonocular, "monocular"}};
};
template <>
struct EnumNames<perception::MotionStereoTarget> {
  static constexpr EnumName<perception::MotionStereoTarget> kNames[] = {
      {perception::MotionStereoTarget::kRoundObject, "round_object"},
      {perception::MotionStereoTarget::kParcels, "parcels"}};
};
template <>
struct EnumNames<perception::DisparityMatcher> {
  static constexpr EnumName<perception::DisparityMatcher> kNames[] = {
      {perception::DisparityMatcher::kBlockMatching, "bm"},
      {perception::DisparityMatcher::kSemiGlobal, "sgbm"}};
};
template <>
struct EnumNames<control::TimeProfile> {
  static constexpr EnumName<control::TimeProfile> kNames[] = {
      {control::TimeProfile::kTimeOptimal, "time_optimal"}, {control::TimeProfile::kCycloidal, "cycloidal"}};
};
template <>
struct EnumNames<perception::ParallaxEstimator> {
  static constexpr EnumName<perception::ParallaxEstimator> kNames[] = {
      {perception::ParallaxEstimator::kDenseMedian, "dense_median"},
      {perception::ParallaxEstimator::kObjectPatch, "object_patch"}};
};
template <>
struct EnumNames<perception::PairSelection> {
  static constexpr EnumName<perception::PairSelection> kNames[] = {
      {perception::PairSelection::kConsecutive, "consecutive"},
      {perception::PairSelection::kAllPairs, "all_pairs"}};
};
template <>
struct EnumNames<perception::SizeEstimator> {
  static constexpr EnumName<perception::SizeEstimator> kNames[] = {
      {perception::SizeEstimator::kEnclosingCircle, "enclosing_circle"},
      {perception::SizeEstimator::kSubpixelEdges, "subpixel_edges"}};
};

template <class E>
const char* enum_name(E value) {
  for (const auto& entry : EnumNames<E>::kNames) {
    if (entry.value == value) return entry.name;
  }
  return "?";
}

// ---- constraints ---------------------------------------------------------------------------
// Each returns "" when the value is fine, else what is wrong.

// an interval; open ends exclude the bound, an infinite upper bound prints as ">= lo" / "> lo"
struct Bounds {
  double lo;
  double hi;
  bool lo_open;
  bool hi_open;
};
constexpr Bounds closed(double lo, double hi) { return {lo, hi, false, false}; }
constexpr Bounds open_closed(double lo, double hi) { return {lo, hi, true, false}; }
constexpr Bounds open(double lo, double hi) { return {lo, hi, true, true}; }
constexpr Bounds at_least(double lo) { return {lo, kInf, false, true}; }
constexpr Bounds above(double lo) { return {lo, kInf, true, true}; }

std::string violation(const Bounds& b, double x) {
  const bool ok = (b.lo_open ? x > b.lo : x >= b.lo) && (b.hi_open ? x < b.hi : x <= b.hi);
  if (ok) return {};
  if (b.hi == kInf) {
    return std::string("must be ") + (b.lo_open ? "> " : ">= ") + format_number(b.lo) + ", got " +
           format_number(x);
  }
  return std::string("must be in ") + (b.lo_open ? "(" : "[") + format_number(b.lo) + ", " +
         format_number(b.hi) + (b.hi_open ? ")" : "]") + ", got " + format_number(x);
}
std::string violation(const Bounds& b, long long x) { return violation(b, static_cast<double>(x)); }

// a string made of allowed characters, e.g. "[a-z0-9_]+"
struct Pattern {
  const char* text;
  bool (*allowed)(char);
  bool may_be_empty;
};
bool is_lower_name_char(char c) {
  return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
}
bool is_name_char(char c) {
  return is_lower_name_char(c) || (c >= 'A' && c <= 'Z') || c == '.' || c == '-';
}
constexpr Pattern kScenarioName{"[A-Za-z0-9_.-]+", is_name_char, false};
constexpr Pattern kLowerName{"[a-z0-9_]+", is_lower_name_char, false};
constexpr Pattern kOptionalLowerName{"[a-z0-9_]*", is_lower_name_char, true};
constexpr Pattern kLinkName{"[A-Za-z0-9_.-]*", is_name_char, true};

std::string violation(const Pattern& p, const std::string& s) {
  const bool ok = (p.may_be_empty || !s.empty()) && std::all_of(s.begin(), s.end(), p.allowed);
  if (ok) return {};
  return std::string("must match ") + p.text + ", got '" + s + "'";
}

// an integer from a short list
template <std::size_t N>
struct OneOf {
  std::array<int, N> values;
};
template <std::size_t N>
std::string violation(const OneOf<N>& o, long long x) {
  std::vector<std::string> names;
  for (const int v : o.values) {
    if (v == x) return {};
    names.push_back(std::to_string(v));
  }
  return "must be one of " + join(names, ", ") + "; got " + std::to_string(x);
}

// a string from a short list
template <std::size_t N>
struct Words {
  std::array<const char*, N> values;
};
template <std::size_t N>
std::string violation(const Words<N>& w, const std::string& s) {
  std::vector<std::string> names;
  for (const char* v : w.values) {
    if (s == v) return {};
    names.push_back(v);
  }
  return "must be one of " + join(names, ", ") + "; got '" + s + "'";
}

struct PowerOfTwo {};
std::string violation(const PowerOfTwo&, long long x) {
  if (x > 0 && (x & (x - 1)) == 0) return {};
  return "must be a power of two, got " + std::to_string(x);
}

// a template whose only placeholders are "{name}" for the given names
template <std::size_t N>
struct Placeholders {
  std::array<const char*, N> names;
};
template <std::size_t N>
std::string violation(const Placeholders<N>& p, const std::string& s) {
  std::vector<std::string> known;
  for (const char* name : p.names) known.push_back(std::string("{") + name + "}");
  for (std::size_t open_at = s.find('{'); open_at != std::string::npos;
       open_at = s.find('{', open_at + 1)) {
    const std::size_t close_at = s.find('}', open_at);
    if (close_at == std::string::npos) return "unclosed '{' in '" + s + "'";
    const std::string placeholder = s.substr(open_at, close_at - open_at + 1);
    if (std::find(known.begin(), known.end(), placeholder) == known.end()) {
      return "unknown placeholder '" + placeholder + "' (known: " + join(known, ", ") + ")";
    }
  }
  return {};
}

// The key is allowed only when `allowed` (e.g. baseline only for stereo cameras). The Reader
// rejects the key otherwise; the Writer leaves it out.
struct Only {
  bool allowed;
  std::string why;
};
template <class T>
std::string violation(const Only&, const T&) {
  return {};
}

constexpr Bounds kCoordinate = closed(-10.0, 10.0);  // any point of the cell, m
constexpr Placeholders<2> kPayloadPlaceholders{{"bin", "id"}};
constexpr OneOf<4> kAntialiasSamples{{0, 2, 4, 8}};

template <class T, class... Cs>
std::string first_violation(const T& value, const Cs&... cs) {
  std::string why;
  ((why.empty() ? (void)(why = violation(cs, value)) : (void)0), ...);
  return why;
}

// ---- the field lists -----------------------------------------------------------------------

double norm(const Vec3& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
std::string resolved_label(const Bin& bin) {
  return bin.label.empty() ? "BIN:" + std::to_string(bin.id) : bin.label;
}

template <class V>
void visit(V& v, Pose& p) {
  v.field("position", p.position, kCoordinate);
  v.field("rpy", p.rpy);
  v.field("look_at", p.look_at, kCoordinate);
  v.field("up", p.up, Only{p.look_at.has_value(), "only used together with look_at"});
  v.check([&](auto& c) {
    if (!p.look_at) return;
    const Vec3 d{(*p.look_at)[0] - p.position[0], (*p.look_at)[1] - p.position[1],
                 (*p.look_at)[2] - p.position[2]};
    const char* up_key = c.given("up") ? "up" : "look_at";
    if (norm(d) == 0.0) {
      c.fail("look_at", "look_at " + format_vector(*p.look_at) + " equals position");
    } else if (norm(p.up) == 0.0) {
      c.fail(up_key, "up must not be zero");
    } else if (norm(cross(p.up, d)) <= 1e-9 * norm(p.up) * norm(d)) {
      c.fail(up_key, "up " + format_vector(p.up) +
                         " is parallel to the viewing direction (look_at - position)");
    }
  });
}

template <class V>
void visit(V& v, Table& t) {
  v.field("size", t.size, open_closed(0.1, 5.0));
  v.field("center", t.center, kCoordinate);
  v.field("top_z", t.top_z, closed(-2.0, 2.0));
  v.field("height", t.height, closed(0.1, 2.0));
}

template <class V>
void visit(V& v, Bin& b) {
  v.field("id", b.id, closed(0, 999));
  v.field("label", b.label);
  v.field("position", b.position, kCoordinate);
  v.field("size", b.size, open_closed(0.0, 2.0));
  v.field("reject", b.reject);
}

template <class V>
void visit(V& v, Cell& cell) {
  v.field("table", cell.table);
  v.field("bins", cell.bins);
  v.check([&](auto& c) {
    const auto& bins = cell.bins;
    for (std::size_t i = 0; i < bins.size(); ++i) {
      for (std::size_t j = 0; j < i; ++j) {
        if (bins[i].id == bins[j].id) {
          c.fail(index_path("bins", i) + ".id", "duplicate bin id " + std::to_string(bins[i].id) +
                                                    " (also " + index_path("cell.bins", j) + ")");
          break;
        }
      }
      for (std::size_t j = 0; j < i; ++j) {
        if (bins[i].id != bins[j].id && resolved_label(bins[i]) == resolved_label(bins[j])) {
          const std::string item = index_path("bins", i);
          c.fail(item + (c.given(item + ".label") ? ".label" : ".id"),
                 "duplicate bin label '" + resolved_label(bins[i]) + "' (also " +
                     index_path("cell.bins", j) + ")");
          break;
        }
      }
    }
  });
}

template <class V>
void visit(V& v, ParcelSize& s) {
  v.field("x", s.x, open_closed(0.005, 1.0));
  v.field("y", s.y, open_closed(0.005, 1.0));
  v.field("z", s.z, open_closed(0.005, 1.0));
}

template <class V>
void visit(V& v, ShapeMix& s) {
  v.field("box", s.box, at_least(0.0));
  v.field("cylinder", s.cylinder, at_least(0.0));
  v.check([&](auto& c) {
    if (s.box == 0.0 && s.cylinder == 0.0) c.fail("", "box and cylinder weights are all zero");
  });
}

template <class V>
void visit(V& v, Labels& l) {
  v.field("mode", l.mode);
  v.field("payload", l.payload, kPayloadPlaceholders);
  v.field("size", l.size, closed(0.01, 0.3));
  v.field("unreadable_fraction", l.unreadable_fraction, closed(0.0, 1.0));
}

template <class V>
void visit(V& v, Appearance& a) {
  v.field("palette", a.palette);
  v.field("texture", a.texture);
  v.field("tape", a.tape);
}

template <class V>
void visit(V& v, DropRegion& r) {
  v.field("x", r.x, kCoordinate);
  v.field("y", r.y, kCoordinate);
}

template <class V>
void visit(V& v, Drop& d) {
  v.field("region", d.region);
  v.field("height", d.height, closed(0.0, 2.0));
  v.field("tilt_max_deg", d.tilt_max_deg, closed(0.0, 90.0));
  v.field("min_gap", d.min_gap, closed(0.0, 1.0));
}

template <class V>
void visit(V& v, Settle& s) {
  v.field("max_time", s.max_time, open_closed(0.0, 60.0));
  v.field("linear_tol", s.linear_tol, above(0.0));
  v.field("angular_tol", s.angular_tol, above(0.0));
  v.field("hold_time", s.hold_time, at_least(0.0));
  v.field("cache", s.cache);
  v.check([&](auto& c) {
    if (s.hold_time > s.max_time) {
      c.fail(
          c.given("hold_time") ? "hold_time" : "max_time",
          "hold_time " + format_number(s.hold_time) + " > max_time " + format_number(s.max_time));
    }
  });
}

template <class V>
void visit(V& v, Parcels& p) {
  v.field("count", p.count, closed(0, 200));
  v.field("size", p.size);
  v.field("mass", p.mass, closed(0.001, 50.0));
  v.field("density", p.density, closed(10.0, 5000.0),
          Only{!p.mass.has_value(), "cannot be given together with mass (mass replaces density)"});
  v.field("shapes", p.shapes);
  v.field("labels", p.labels);
  v.field("appearance", p.appearance);
  v.field("drop", p.drop);
  v.field("settle", p.settle);
}

template <class V>
void visit(V& v, Suction& s) {
  v.field("cup_diameter", s.cup_diameter, closed(0.005, 0.2));
  v.field("vacuum_kpa", s.vacuum_kpa, open_closed(0.0, 100.0));
}

template <class V>
void visit(V& v, Robot& r) {
  v.field("model", r.model, kLowerName);
  v.field("base", r.base);
  v.field("tool", r.tool);
  v.field("suction", r.suction);
  v.field("home", r.home);
  v.check([&](auto& c) {
    if (r.base.look_at) c.fail("base.look_at", "look_at is only for camera poses");
  });
}

template <class V>
void visit(V& v, Distortion& d) {
  v.field("k1", d.k1, closed(-1.0, 1.0));
  v.field("k2", d.k2, closed(-1.0, 1.0));
}

// a key that only cameras of kind `wanted` take
Only only_for(CameraKind wanted, CameraKind kind) {
  return {kind == wanted, std::string("only for ") + enum_name(wanted) + " cameras (kind is " +
                              enum_name(kind) + ")"};
}

template <class V>
void visit(V& v, Camera& cam) {
  v.field("name", cam.name, kLowerName);
  v.field("kind", cam.kind);
  v.field("pose", cam.pose);
  v.field("parent", cam.parent, kLinkName, only_for(CameraKind::kWrist, cam.kind));
  v.field("width", cam.width, closed(16, 4096));
  v.field("height", cam.height, closed(16, 4096));
  v.field("fovy", cam.fovy, open(0.0, 160.0));
  v.field("baseline", cam.baseline, open_closed(0.0, 2.0), only_for(CameraKind::kStereo, cam.kind));
  v.field("noise_sigma", cam.noise_sigma, closed(0.0, 100.0));
  v.field("distortion", cam.distortion);
}

template <class V>
void visit(V& v, Light& l) {
  v.field("position", l.position, kCoordinate);
  v.field("target", l.target, kCoordinate);
  v.field("directional", l.directional);
  v.field("intensity", l.intensity, closed(0.0, 1.0));
  v.field("cast_shadow", l.cast_shadow);
  v.check([&](auto& c) {
    if (l.target == l.position) {
      c.fail(c.given("target") ? "target" : "position",
             "target " + format_vector(l.target) + " equals position");
    }
  });
}

template <class V>
void visit(V& v, LightRandomization& r) {
  v.field("intensity", r.intensity, closed(0.0, 1.0));
  v.field("position", r.position, closed(0.0, 1.0));
}

template <class V>
void visit(V& v, Lighting& l) {
  v.field("lights", l.lights);
  v.field("ambient", l.ambient, closed(0.0, 1.0));
  v.field("randomize", l.randomize);
}

template <class V>
void visit(V& v, Render& r) {
  v.field("backend", r.backend);
  v.field("shadows", r.shadows);
  v.field("shadow_size", r.shadow_size, closed(256, 8192), PowerOfTwo{});
  v.field("antialias", r.antialias, kAntialiasSamples);
}

// names a camera puts into the scene: its own, and "<name>_left"/"<name>_right" for stereo
std::vector<std::string> scene_names(const Camera& cam) {
  if (cam.kind != CameraKind::kStereo) return {cam.name};
  return {cam.name, cam.name + "_left", cam.name + "_right"};
}

// the perception pipelines' parameters: field lists in their own namespace (found by ADL)
}  // namespace
}  // namespace twinpick::sim

namespace twinpick::perception {

template <class V>
void visit(V& v, TapeParams& p) {
  using sim::closed;
  v.field("extend", p.extend);
  v.field("width_min", p.width_min, closed(0.0, 0.5));
  v.field("width_max", p.width_max, closed(0.0, 0.5));
  v.field("sliver", p.sliver, closed(0.0, 0.5));
  v.field("texture", p.texture, closed(0.0, 10.0));
  v.field("lighter", p.lighter, closed(-255.0, 255.0));
  v.field("face_tolerance", p.face_tolerance, closed(0.0, 255.0));
  v.check([&](auto& c) {
    if (p.width_min > p.width_max) c.fail("width_max", "must be at least width_min");
  });
}

template <class V>
void visit(V& v, StereoQuadParams& p) {
  using sim::closed;
  using sim::open_closed;
  v.field("rig", p.rig, sim::kLowerName);
  v.field("blur_sigma", p.blur_sigma, closed(0.0, 10.0));
  v.field("harris_block", p.harris_block, closed(2, 31));
  v.field("harris_k", p.harris_k, closed(0.01, 0.25));
  v.field("harris_quality", p.harris_quality, closed(0.0, 1.0));
  v.field("canny_low", p.canny_low, closed(0.0, 1000.0));
  v.field("canny_high", p.canny_high, closed(0.0, 1000.0));
  v.field("min_area_px", p.min_area_px, closed(1.0, 1e7));
  v.field("max_area_fraction", p.max_area_fraction, open_closed(0.0, 1.0));
  v.field("fill_ratio", p.fill_ratio, closed(0.0, 2.0));
  v.field("corner_radius_px", p.corner_radius_px, closed(0.0, 100.0));
  v.field("min_corner_vertices", p.min_corner_vertices, closed(0, 4));
  v.field("max_row_error_px", p.max_row_error_px, closed(0.0, 100.0));
  v.field("max_tilt_deg", p.max_tilt_deg, closed(0.0, 90.0));
  v.field("min_side", p.min_side, closed(0.0, 5.0));
  v.field("max_side", p.max_side, closed(0.0, 5.0));
  v.field("max_nonplanarity", p.max_nonplanarity, closed(0.0, 1.0));
  v.field("min_height", p.min_height, closed(0.0, 2.0));
  v.field("subpixel", p.subpixel);
  v.field("paint_labels", p.paint_labels);
  v.field("guided_match", p.guided_match);
  v.field("min_zncc", p.min_zncc, closed(-1.0, 1.0));
  v.field("corner_subsets", p.corner_subsets);
  v.field("neck_px", p.neck_px, closed(0, 100));
  v.field("min_plane_zncc", p.min_plane_zncc, closed(-1.0, 1.0));
  v.field("max_plane_offset_px", p.max_plane_offset_px, closed(-1.0, 100.0));
  v.field("depth_from_pixels", p.depth_from_pixels);
  v.field("join_across_tape", p.join_across_tape);
  v.field("max_tape_width", p.max_tape_width, closed(0.0, 0.5));
  v.field("tape", p.tape);
}

template <class V>
void visit(V& v, MonoPlaneParams& p) {
  using sim::closed;
  v.field("camera", p.camera, sim::kLowerName);
  v.field("top_height", p.top_height, closed(0.0, 2.0));
  v.field("roi_x_min", p.roi_x_min, sim::kCoordinate);
  v.field("roi_x_max", p.roi_x_max, sim::kCoordinate);
  v.field("roi_y_min", p.roi_y_min, sim::kCoordinate);
  v.field("roi_y_max", p.roi_y_max, sim::kCoordinate);
  v.field("roi_height", p.roi_height, closed(0.0, 2.0));
  v.field("gaussian_sigma", p.gaussian_sigma, closed(0.0, 20.0));
  v.field("channel", p.channel);
  v.field("binarization", p.binarization);
  v.field("min_contrast", p.min_contrast, closed(0.0, 255.0));
  v.field("adaptive_block", p.adaptive_block, closed(3, 2001));
  v.field("adaptive_offset", p.adaptive_offset, closed(-255.0, 255.0));
  v.field("shadow_weight", p.shadow_weight, closed(0.0, 1.0));
  v.field("open_px", p.open_px, closed(0, 101));
  v.field("close_px", p.close_px, closed(0, 101));
  v.field("min_side", p.min_side, closed(0.0, 5.0));
  v.field("max_side", p.max_side, closed(0.0, 5.0));
  v.field("min_rectangularity", p.min_rectangularity, closed(0.0, 1.0));
  v.field("refine_top_face", p.refine_top_face);
  v.field("split_touching", p.split_touching);
  v.field("edge_search_px", p.edge_search_px, closed(0.0, 50.0));
  v.field("underexposed_mean", p.underexposed_mean, closed(0.0, 255.0));
  v.field("overexposed_mean", p.overexposed_mean, closed(0.0, 255.0));
  v.field("saturated_fraction", p.saturated_fraction, closed(0.0, 1.0));
  v.check([&](auto& c) {
    if (p.adaptive_block % 2 == 0) c.fail("adaptive_block", "must be odd, got " + std::to_string(p.adaptive_block));
  });
}

template <class V>
void visit(V& v, MotionStereoParams& p) {
  using sim::closed;
  v.field("camera", p.camera, sim::kLowerName);
  v.field("mode", p.mode);
  v.field("target", p.target);
  v.field("min_frames", p.min_frames, closed(1, 1000));
  v.field("min_baseline", p.min_baseline, closed(0.0, 2.0));
  v.field("pairs", p.pairs);
  v.field("parallax", p.parallax);
  v.field("matcher", p.matcher);
  v.field("block_size", p.block_size, closed(5, 255));
  v.field("min_range", p.min_range, closed(0.0, 10.0));
  v.field("max_range", p.max_range, closed(0.0, 10.0));
  v.field("min_match_score", p.min_match_score, closed(-1.0, 1.0));
  v.field("size", p.size);
  v.field("known_size", p.known_size, closed(0.0, 5.0));
  v.field("min_area_px", p.min_area_px, closed(0.0, 1e7));
  v.check([&](auto& c) {
    if (p.block_size % 2 == 0) c.fail("block_size", "must be odd, got " + std::to_string(p.block_size));
    if (p.min_range >= p.max_range) c.fail("max_range", "must be greater than min_range");
  });
}

template <class V>
void visit(V& v, QrParams& p) {
  using sim::closed;
  v.field("cameras", p.cameras);
  v.field("label_size", p.label_size, closed(0.0, 2.0));
  v.field("quiet_zone_modules", p.quiet_zone_modules, closed(0, 20));
  v.field("payload_regex", p.payload_regex);
  v.field("min_module_px", p.min_module_px, closed(0.0, 100.0));
  v.field("edge_threshold", p.edge_threshold, closed(0.0, 255.0));
  v.field("max_candidates", p.max_candidates, closed(1, 1000));
  v.field("scale_ladder", p.scale_ladder, closed(0, 1000));
  v.field("finder_patterns", p.finder_patterns);
  v.field("finder_locate", p.finder_locate);
  v.field("rectify", p.rectify);
  v.field("unread_looks", p.unread_looks, closed(0, 100));
  v.field("min_structure", p.min_structure, closed(0.0, 1.0));
  v.field("max_reprojection_px", p.max_reprojection_px, closed(0.0, 100.0));
}

template <class V>
void visit(V& v, DepthClustersParams& p) {
  using sim::closed;
  v.field("rig", p.rig, sim::kLowerName);
  v.field("roi_x_min", p.roi_x_min, sim::kCoordinate);
  v.field("roi_x_max", p.roi_x_max, sim::kCoordinate);
  v.field("roi_y_min", p.roi_y_min, sim::kCoordinate);
  v.field("roi_y_max", p.roi_y_max, sim::kCoordinate);
  v.field("roi_margin", p.roi_margin, closed(0.0, 0.5));
  v.field("downscale", p.downscale, sim::OneOf<3>{{1, 2, 4}});
  v.field("faces_downscale", p.faces_downscale, sim::OneOf<3>{{1, 2, 4}});
  v.field("max_height", p.max_height, closed(0.0, 2.0));
  v.field("sgbm_block", p.sgbm_block, closed(1, 31));
  v.field("sgbm_p1", p.sgbm_p1, closed(0, 1000));
  v.field("sgbm_p2", p.sgbm_p2, closed(0, 10000));
  v.field("sgbm_uniqueness", p.sgbm_uniqueness, closed(0, 100));
  v.field("sgbm_speckle_window", p.sgbm_speckle_window, closed(0, 10000));
  v.field("sgbm_speckle_range", p.sgbm_speckle_range, closed(0, 100));
  v.field("sgbm_disp12_max_diff", p.sgbm_disp12_max_diff, closed(-1, 100));
  v.field("min_texture", p.min_texture, closed(0.0, 255.0));
  v.field("texture_radius", p.texture_radius, closed(0, 20));
  v.field("median", p.median, sim::OneOf<4>{{0, 3, 5, 7}});
  v.field("plane_threshold", p.plane_threshold, closed(0.0, 1.0));
  v.field("plane_iterations", p.plane_iterations, closed(1, 100000));
  v.field("plane_max_tilt_deg", p.plane_max_tilt_deg, closed(0.0, 90.0));
  v.field("plane_max_offset", p.plane_max_offset, closed(0.0, 2.0));
  v.field("plane_min_fraction", p.plane_min_fraction, closed(0.0, 1.0));
  v.field("max_below_fraction", p.max_below_fraction, closed(0.0, 1.0));
  v.field("min_height", p.min_height, closed(0.0, 2.0));
  v.field("edge_step", p.edge_step, closed(0.0, 1.0));
  v.field("crease_deg", p.crease_deg, closed(0.0, 90.0));
  v.field("colour_edge", p.colour_edge, closed(0.0, 1000.0));
  v.field("grow_tolerance", p.grow_tolerance, closed(0.0, 1.0));
  v.field("min_side", p.min_side, closed(0.0, 5.0));
  v.field("max_side", p.max_side, closed(0.0, 5.0));
  v.field("min_long_side", p.min_long_side, closed(0.0, 5.0));
  v.field("max_hidden_outline", p.max_hidden_outline, closed(0.0, 1.0));
  v.field("min_fill", p.min_fill, closed(0.0, 1.0));
  v.field("merge_fill", p.merge_fill, closed(0.0, 1.0));
  v.field("merge_gap", p.merge_gap, closed(0.0, 1.0));
  v.field("round_faces", p.round_faces);
  v.field("max_plane_rms", p.max_plane_rms, closed(0.0, 1.0));
  v.field("max_face_tilt_deg", p.max_face_tilt_deg, closed(0.0, 90.0));
  v.field("edge_search", p.edge_search, closed(0.0, 0.1));
  v.field("edge_search_inward", p.edge_search_inward, closed(0.0, 0.1));
  v.field("edge_quantile", p.edge_quantile, closed(0.0, 1.0));
  v.field("edge_min_contrast", p.edge_min_contrast, closed(0.0, 255.0));
  v.field("edge_face_grey", p.edge_face_grey, closed(0.0, 255.0));
  v.field("edge_face_colour", p.edge_face_colour, closed(0.0, 255.0));
  v.field("edge_face_texture", p.edge_face_texture, closed(0.0, 1000.0));
  v.field("tape", p.tape);
  v.field("min_mean_grey", p.min_mean_grey, closed(0.0, 255.0));
  v.field("max_saturated", p.max_saturated, closed(0.0, 1.0));
  v.field("min_valid_fraction", p.min_valid_fraction, closed(0.0, 1.0));
  v.check([&](auto& c) {
    if (p.sgbm_block % 2 == 0) c.fail("sgbm_block", "must be odd, got " + std::to_string(p.sgbm_block));
    if (p.roi_x_min >= p.roi_x_max) c.fail("roi_x_max", "must be greater than roi_x_min");
    if (p.roi_y_min >= p.roi_y_max) c.fail("roi_y_max", "must be greater than roi_y_min");
  });
}

template <class V>
void visit(V& v, CalibrationError& e) {
  using sim::closed;
  v.field("focal_scale", e.focal_scale, closed(0.0, 0.5));
  v.field("principal_point_px", e.principal_point_px, closed(0.0, 500.0));
  v.field("extrinsic_rotation_deg", e.extrinsic_rotation_deg, closed(0.0, 45.0));
  v.field("extrinsic_translation", e.extrinsic_translation_m, closed(0.0, 1.0));
  v.field("hand_eye_rotation_deg", e.hand_eye_rotation_deg, closed(0.0, 45.0));
  v.field("hand_eye_translation", e.hand_eye_translation_m, closed(0.0, 1.0));
  v.field("stereo_baseline", e.stereo_baseline_m, closed(0.0, 1.0));
}

}  // namespace twinpick::perception

namespace twinpick::sim {
namespace {

template <class V>
void visit(V& v, MotionCapture& m) {
  v.field("length", m.length, open_closed(0.0, 2.0));
  v.field("frames", m.frames, closed(2, 100));
}

template <class V>
void visit(V& v, Perception& p) {
  v.field("pipeline", p.pipeline, kLowerName);
  v.field("fallback", p.fallback, kOptionalLowerName);
  v.field("calibration", p.calibration);
  v.field("calibration_error", p.calibration_error);
  v.field("motion", p.motion);
  v.field("stereo_quad", p.settings.stereo_quad);
  v.field("mono_plane", p.settings.mono_plane);
  v.field("motion_stereo", p.settings.motion_stereo);
  v.field("qr", p.settings.qr);
  v.field("depth_clusters", p.settings.depth_clusters);
  v.check({"pipeline"}, [&](auto& c) {
    if (!perception::has_pipeline(p.pipeline)) {
      std::string known;
      for (const auto& info : perception::pipelines()) known += (known.empty() ? "" : ", ") + info.name;
      c.fail("pipeline", "unknown pipeline '" + p.pipeline + "' (known: " + known + ")");
    }
  });
  v.check({"fallback"}, [&](auto& c) {
    if (!p.fallback.empty() && (!perception::has_pipeline(p.fallback) || p.fallback == "qr")) {
      std::string known;
      for (const auto& info : perception::pipelines())
        if (info.name != "qr") known += (known.empty() ? "" : ", ") + info.name;
      c.fail("fallback", "unknown parcel pipeline '" + p.fallback + "' (known: " + known + ")");
    }
  });
}

template <class V>
void visit(V& v, Scan& s) {
  v.field("frames", s.frames, closed(0, 50));
  v.field("from", s.from, kCoordinate);
  v.field("to", s.to, kCoordinate);
  v.field("settle", s.settle, closed(0.0, 5.0));
  v.check([&](auto& c) {
    if (s.frames > 1 && std::hypot(s.to[0] - s.from[0], s.to[1] - s.from[1]) < 0.005)
      c.fail("to", "the scan's stops must lie at least 5 mm apart horizontally (from " + format_vector(s.from) +
                       " to " + format_vector(s.to) + ")");
  });
}

template <class V>
void visit(V& v, Episode& e) {
  v.field("velocity_scale", e.velocity_scale, open_closed(0.0, 1.0));
  v.field("acceleration_scale", e.acceleration_scale, open_closed(0.0, 4.0));
  v.field("time_profile", e.time_profile);
  v.field("tool_speed", e.tool_speed, open_closed(0.0, 3.0));
  v.field("tool_acceleration", e.tool_acceleration, open_closed(0.0, 20.0));
  v.field("approach_distance", e.approach_distance, closed(0.02, 0.5));
  v.field("clearance", e.clearance, closed(0.05, 1.5));
  v.field("transfer_radius", e.transfer_radius, closed(0.0, 3.0));
  v.field("pile_fill", e.pile_fill, closed(0.0, 1.0));
  v.field("transfer_margin", e.transfer_margin, closed(0.0, 0.5));
  v.field("label_distance", e.label_distance, closed(0.05, 1.0));
  v.field("label_margin", e.label_margin, closed(0.0, 0.2));
  v.field("second_view_tilt_deg", e.second_view_tilt_deg, closed(0.0, 90.0));
  v.field("second_view_paper", e.second_view_paper, closed(0.0, 1.5));
  v.field("scene_clearance", e.scene_clearance, closed(-1.0, 0.2));
  v.field("label_follow", e.label_follow, closed(0.0, 0.5));
  v.field("split_merged_faces", e.split_merged_faces);
  v.field("defer_unread_labels", e.defer_unread_labels);
  v.field("topple_narrow", e.topple_narrow);
  v.field("drop_height", e.drop_height, closed(0.0, 0.5));
  v.field("seal_timeout", e.seal_timeout, open_closed(0.0, 5.0));
  v.field("release_time", e.release_time, open_closed(0.0, 5.0));
  v.field("still_velocity", e.still_velocity, closed(0.0, 10.0));
  v.field("still_timeout", e.still_timeout, closed(0.0, 10.0));
  v.field("max_attempts_per_parcel", e.max_attempts_per_parcel, closed(1, 10));
  v.field("max_picks", e.max_picks, closed(0, 2000));
  v.field("time_budget", e.time_budget, open_closed(0.0, 36000.0));
  v.field("perception_latency", e.perception_latency, closed(0.0, 10.0));
  v.field("planning_latency", e.planning_latency, closed(0.0, 10.0));
  v.field("scan", e.scan);
  v.field("keyframes", e.keyframes);
  v.field("video", e.video);
  v.field("video_camera", e.video_camera, kOptionalLowerName);
  v.field("video_fps", e.video_fps, open_closed(0.0, 60.0));
}

template <class V>
void visit(V& v, Expect& e) {
  v.field("min_sorted_fraction", e.min_sorted_fraction, closed(0.0, 1.0));
  v.field("max_mis_sorted", e.max_mis_sorted, closed(0, 1000));
  v.field("max_dropped", e.max_dropped, closed(0, 1000));
  v.field("max_left", e.max_left, closed(0, 1000));
  v.field("min_sorted", e.min_sorted, closed(0, 1000));
  v.field("min_first_try_rate", e.min_first_try_rate, closed(0.0, 1.0));
  v.field("max_mean_cycle_s", e.max_mean_cycle_s, above(0.0));
  v.field("max_centre_error_mm", e.max_centre_error_mm, above(0.0));
  v.field("max_wall_s", e.max_wall_s, above(0.0));
  v.field("stop_reason", e.stop_reason, Words<6>{{"table_clear", "nothing_pickable", "perception_failed",
                                                   "attempt_budget", "time_budget", "driver_fault"}});
}

template <class V>
void visit(V& v, Scenario& s) {
  v.field("name", s.name, kScenarioName);
  v.field("description", s.description);
  v.field("seed", s.seed);
  v.field("cell", s.cell);
  v.field("parcels", s.parcels);
  v.field("robot", s.robot);
  v.field("cameras", s.cameras);
  v.field("lighting", s.lighting);
  v.field("render", s.render);
  v.field("perception", s.perception);
  v.field("episode", s.episode);
  v.field("expect", s.expect);
  v.check({"episode.video_camera", "episode.video"}, [&](auto& c) {
    if (!s.episode.video || s.episode.video_camera.empty()) return;
    const bool found = std::any_of(s.cameras.begin(), s.cameras.end(), [&](const Camera& cam) {
      return cam.kind == CameraKind::kFixed && cam.name == s.episode.video_camera;
    });
    if (!found) {
      c.fail(c.given("episode.video_camera") ? "episode.video_camera" : "episode.video",
             "no fixed camera '" + s.episode.video_camera + "' to record the video with");
    }
  });
  v.check({"cameras"}, [&](auto& c) {
    // camera names, including the names stereo pairs derive
    const auto& cams = s.cameras;
    for (std::size_t i = 0; i < cams.size(); ++i) {
      const std::string path = index_path("cameras", i) + ".name";
      bool reported = false;
      for (std::size_t j = 0; j < i && !reported; ++j) {
        const std::string other = index_path("cameras", j);
        const auto mine = scene_names(cams[i]);
        const auto theirs = scene_names(cams[j]);
        if (cams[i].name == cams[j].name) {
          c.fail(path, "duplicate camera name '" + cams[i].name + "' (also " + other + ")");
          reported = true;
        } else if (std::find(theirs.begin(), theirs.end(), cams[i].name) != theirs.end()) {
          c.fail(path, "camera name '" + cams[i].name + "' clashes with stereo pair " + other +
                           " '" + cams[j].name + "' (" + theirs[1] + ", " + theirs[2] + ")");
          reported = true;
        } else if (std::find(mine.begin(), mine.end(), cams[j].name) != mine.end()) {
          c.fail(path, "stereo pair '" + cams[i].name + "' makes '" + cams[j].name +
                           "', which clashes with " + other + " '" + cams[j].name + "'");
          reported = true;
        }
      }
    }
  });
  v.check({"perception", "parcels.count", "parcels.size", "parcels.shapes"}, [&](auto& c) {
    // a face pipeline drops faces longer than it accepts, and faces whose long side is shorter
    // (perception::face_sides): the cell's own parcels must fit between
    if (s.parcels.count == 0) return;
    const ParcelSize& size = s.parcels.size;
    std::string edge_key = "parcels.size.x";
    double edge = size.x.max;
    const auto longer = [&](const Range& r, const char* key) {
      if (r.max > edge) edge = r.max, edge_key = key;
    };
    if (s.parcels.shapes.box > 0.0) longer(size.y, "parcels.size.y");  // a cylinder's is x
    longer(size.z, "parcels.size.z");
    std::vector<std::string> names{s.perception.pipeline};
    if (s.perception.fallback != s.perception.pipeline) names.push_back(s.perception.fallback);
    for (const std::string& name : names) {
      const auto sides = perception::face_sides(name, s.perception.settings);
      if (!sides) continue;
      const std::string edge_text =
          "the parcels' longest edge, " + format_number(edge) + " m (" + edge_key + "), is ";
      const std::string most_key = "perception." + name + "." + sides->most_key;
      const std::string least_key = "perception." + name + "." + sides->least_key;
      if (sides->most > 0.0 && sides->most < edge) {
        c.fail(c.given(most_key) ? most_key : edge_key,
               edge_text + "longer than " + most_key + ", " + format_number(sides->most) +
                   " m: " + name + " would drop their faces; set " + most_key + " to at least " +
                   format_number(edge));
      }
      if (sides->least > edge) {
        c.fail(c.given(least_key) ? least_key : edge_key,
               edge_text + "shorter than " + least_key + ", " + format_number(sides->least) +
                   " m: " + name + " would take each of their faces for a label or a sliver; set " +
                   least_key + " below " + format_number(edge));
      }
    }
  });
  v.check({"cell.bins", "parcels.count"}, [&](auto& c) {
    // parcels need somewhere to go
    const bool has_sort_bin =
        std::any_of(s.cell.bins.begin(), s.cell.bins.end(), [](const Bin& b) { return !b.reject; });
    if (s.parcels.count > 0 && !has_sort_bin) {
      c.fail(c.given("cell.bins") ? "cell.bins" : "parcels.count",
             "no non-reject bin, but parcels.count is " + std::to_string(s.parcels.count));
    }
  });
}

// is `visit(v, T&)` defined, i.e. is T one of the structs above?
struct AnyVisitor {};
template <class T, class = void>
struct IsRecord : std::false_type {};
template <class T>
struct IsRecord<T, std::void_t<decltype(visit(std::declval<AnyVisitor&>(), std::declval<T&>()))>>
    : std::true_type {};

template <class T>
struct IsRecordList : std::false_type {};
template <class T>
struct IsRecordList<std::vector<T>> : IsRecord<T> {};
template <class T>
struct IsOptional : std::false_type {};
template <class T>
struct IsOptional<std::optional<T>> : std::true_type {};

// ---- Reader: YAML -> struct ----------------------------------------------------------------

struct Problem {
  int line;  // 1-based; 0 = unknown
  std::string path;
  std::string what;
};

int line_of(const YAML::Node& node, int fallback) {
  const YAML::Mark mark = node.Mark();
  return mark.is_null() ? fallback : mark.line + 1;
}

// how a node looks, for "expected X, got Y"
std::string describe(const YAML::Node& node) {
  if (!node.IsDefined() || node.IsNull()) return "nothing";
  if (node.IsSequence()) {
    return "a list of " + std::to_string(node.size()) + (node.size() == 1 ? " item" : " items");
  }
  if (node.IsMap()) return "a mapping";
  std::string text = node.Scalar();
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  return node.Tag() == "!" ? "the string \"" + text + "\"" : "'" + text + "'";
}

bool is_plain_scalar(const YAML::Node& node) { return node.IsScalar() && node.Tag() != "!"; }

class Reader {
 public:
  explicit Reader(SourceMap& source) : source_(source) {}

  const std::vector<Problem>& problems() const { return problems_; }
  // records a problem; returns false, for `return error(...)` in readers
  bool error(int line, const std::string& path, std::string what) {
    problems_.push_back({line, path, std::move(what)});
    return false;
  }

  // reads a mapping into `record` via its field list; unknown and duplicate keys are errors
  template <class T>
  void read_record(const YAML::Node& node, const std::string& path, int line, T& record) {
    if (!node.IsMap()) {
      error(line, path, "expected a mapping, got " + describe(node));
      return;
    }
    Scope scope{path, {}, {}};
    for (auto it = node.begin(); it != node.end(); ++it) {
      const int key_line = line_of(it->first, line);
      if (!it->first.IsScalar()) {
        error(key_line, path, "expected a key, got " + describe(it->first));
        continue;
      }
      const std::string key = it->first.Scalar();
      const Entry* first = scope.find(key);
      if (first) {
        error(key_line, join_path(path, key),
              "duplicate key '" + key + "' (first at line " + std::to_string(first->line) + ")");
        continue;
      }
      scope.entries.push_back({key, it->second, key_line});
    }
    Scope* outer = scope_;
    scope_ = &scope;
    visit(*this, record);
    scope_ = outer;
    for (const Entry& e : scope.entries) {
      if (std::find(scope.known.begin(), scope.known.end(), e.key) == scope.known.end()) {
        error(e.line, join_path(path, e.key),
              "unknown key '" + e.key + "' (known: " + join(scope.known, ", ") + ")");
      }
    }
  }

  template <class T, class... Cs>
  void field(const char* key, T& value, const Cs&... cs) {
    scope_->known.push_back(key);
    const Entry* e = scope_->find(key);
    if (!e) return;  // keeps the default
    const std::string path = join_path(scope_->path, key);
    source_.line_of[path] = e->line;
    std::string why;
    ((why.empty() ? (void)(why = refusal(cs)) : (void)0), ...);
    if (!why.empty()) {
      error(e->line, path, why);
      return;
    }
    read(e->value, path, e->line, value, cs...);
  }

  // Cross-field checks run right after the fields of the current record are read, unless
  // something they need (paths relative to the record; default: the whole record) is invalid.
  template <class F>
  void check(F&& f) {
    if (valid("")) f(*this);
  }
  template <class F>
  void check(std::initializer_list<const char*> needs, F&& f) {
    for (const char* rel : needs) {
      if (!valid(rel)) return;
    }
    f(*this);
  }
  // no problem was found at or below the path
  bool valid(const std::string& rel) const {
    const std::string path = join_path(scope_->path, rel);
    for (const Problem& p : problems_) {
      if (path.empty() || p.path == path ||
          (p.path.compare(0, path.size(), path) == 0 &&
           (p.path[path.size()] == '.' || p.path[path.size()] == '['))) {
        return false;
      }
    }
    return true;
  }
  bool given(const std::string& rel) const {
    return source_.line_of.count(join_path(scope_->path, rel)) > 0;
  }
  void fail(const std::string& rel, std::string what) {
    const std::string path = join_path(scope_->path, rel);
    error(nearest_line(path), path, std::move(what));
  }

 private:
  struct Entry {
    std::string key;
    YAML::Node value;
    int line;
  };
  struct Scope {
    std::string path;
    std::vector<Entry> entries;      // in document order
    std::vector<std::string> known;  // keys of the field list, in struct order
    const Entry* find(const std::string& key) const {
      for (const Entry& e : entries) {
        if (e.key == key) return &e;
      }
      return nullptr;
    }
  };

  static std::string refusal(const Only& only) { return only.allowed ? "" : only.why; }
  template <class C>
  static std::string refusal(const C&) {
    return {};
  }

  // line of the path, else of its nearest ancestor in the file, else 0
  int nearest_line(std::string path) const {
    while (!path.empty()) {
      const auto it = source_.line_of.find(path);
      if (it != source_.line_of.end()) return it->second;
      const std::size_t cut = path.find_last_of(".[");
      path = cut == std::string::npos ? "" : path.substr(0, cut);
    }
    return 0;
  }

  template <class... Cs>
  bool read(const YAML::Node& node, const std::string& path, int line, double& out,
            const Cs&... cs) {
    const std::string what = "expected a number, got " + describe(node);
    if (!is_plain_scalar(node)) return error(line, path, what);
    std::string text = node.Scalar();
    if (!text.empty() && text[0] == '+') text.erase(0, 1);
    double x = 0.0;
    const auto result = std::from_chars(text.data(), text.data() + text.size(), x);
    if (text.empty() || result.ptr != text.data() + text.size()) {
      return error(line, path, what);
    }
    if (result.ec != std::errc() || !std::isfinite(x)) {
      return error(line, path, "expected a finite number, got " + describe(node));
    }
    if (const std::string why = first_violation(x, cs...); !why.empty()) {
      return error(line, path, why);
    }
    out = x;
    return true;
  }

  // an integer as written (no fraction, no exponent); false after reporting
  bool parse_integer(const YAML::Node& node, const std::string& path, int line, long long& out) {
    const std::string what = "expected an integer, got " + describe(node);
    if (!is_plain_scalar(node)) return error(line, path, what);
    std::string text = node.Scalar();
    if (!text.empty() && text[0] == '+') text.erase(0, 1);
    const auto result = std::from_chars(text.data(), text.data() + text.size(), out);
    if (text.empty() || result.ptr != text.data() + text.size()) {
      return error(line, path, what);
    }
    if (result.ec != std::errc()) return error(line, path, "out of range, got " + text);
    return true;
  }

  template <class... Cs>
  bool read(const YAML::Node& node, const std::string& path, int line, int& out, const Cs&... cs) {
    long long x = 0;
    if (!parse_integer(node, path, line, x)) return false;
    if (const std::string why = first_violation(x, cs...); !why.empty()) {
      return error(line, path, why);
    }
    out = static_cast<int>(x);  // every int field has bounds inside int's range
    return true;
  }

  template <class... Cs>
  bool read(const YAML::Node& node, const std::string& path, int line, std::uint64_t& out,
            const Cs&...) {
    const std::string what = "expected an integer, got " + describe(node);
    if (!is_plain_scalar(node)) return error(line, path, what);
    std::string text = node.Scalar();
    if (!text.empty() && text[0] == '+') text.erase(0, 1);
    const bool negative = !text.empty() && text[0] == '-';
    const char* begin = text.data() + (negative ? 1 : 0);
    std::uint64_t x = 0;
    const auto result = std::from_chars(begin, text.data() + text.size(), x);
    if (begin == text.data() + text.size() || result.ptr != text.data() + text.size()) {
      return error(line, path, what);
    }
    if (negative && x != 0) return error(line, path, "must be >= 0, got " + text);
    if (result.ec != std::errc()) {
      return error(line, path, "must be <= 18446744073709551615, got " + text);
    }
    out = x;
    return true;
  }

  template <class... Cs>
  bool read(const YAML::Node& node, const std::string& path, int line, bool& out, const Cs&...) {
    const std::string text = node.IsScalar() ? node.Scalar() : "";
    if (is_plain_scalar(node) && (text == "true" || text == "True" || text == "TRUE")) {
      out = true;
      return true;
    }
    if (is_plain_scalar(node) && (text == "false" || text == "False" || text == "FALSE")) {
      out = false;
      return true;
    }
    return error(line, path, "expected true or false, got " + describe(node));
  }

  template <class... Cs>
  bool read(const YAML::Node& node, const std::string& path, int line, std::string& out,
            const Cs&... cs) {
    if (!node.IsScalar()) return error(line, path, "expected a string, got " + describe(node));
    if (const std::string why = first_violation(node.Scalar(), cs...); !why.empty()) {
      return error(line, path, why);
    }
    out = node.Scalar();
    return true;
  }

  template <std::size_t N, class... Cs>
  bool read(const YAML::Node& node, const std::string& path, int line, std::array<double, N>& out,
            const Cs&... cs) {
    if (!node.IsSequence() || node.size() != N) {
      return error(line, path,
                   "expected a list of " + std::to_string(N) + " numbers, got " + describe(node));
    }
    std::array<double, N> v = out;
    bool ok = true;
    for (std::size_t i = 0; i < N; ++i) {
      ok = read(node[i], index_path(path, i), line_of(node[i], line), v[i], cs...) && ok;
    }
    if (ok) out = v;
    return ok;
  }

  template <class... Cs>
  bool read(const YAML::Node& node, const std::string& path, int line, Range& out,
            const Cs&... cs) {
    if (!node.IsSequence() || node.size() != 2) {
      return error(line, path, "expected a list of 2 numbers [min, max], got " + describe(node));
    }
    Range r;
    bool ok = read(node[0], index_path(path, 0), line_of(node[0], line), r.min, cs...);
    ok = read(node[1], index_path(path, 1), line_of(node[1], line), r.max, cs...) && ok;
    if (ok && r.min > r.max) {
      return error(line, path, "min " + format_number(r.min) + " > max " + format_number(r.max));
    }
    if (ok) out = r;
    return ok;
  }

  template <class T, class... Cs>
  bool read(const YAML::Node& node, const std::string& path, int line, std::optional<T>& out,
            const Cs&... cs) {
    if (node.IsNull()) {  // explicit null: unset
      out.reset();
      return true;
    }
    T value{};
    if (!read(node, path, line, value, cs...)) return false;
    out = value;
    return true;
  }

  // a list: of numbers, or of records (each item starts from the item struct's defaults)
  template <class T, class... Cs>
  bool read(const YAML::Node& node, const std::string& path, int line, std::vector<T>& out,
            const Cs&... cs) {
    if (!node.IsSequence()) {
      const char* what =
          IsRecord<T>::value ? "expected a list, got " : "expected a list of numbers, got ";
      return error(line, path, what + describe(node));
    }
    std::vector<T> items(node.size());
    const std::size_t before = problems_.size();
    for (std::size_t i = 0; i < node.size(); ++i) {
      const std::string item_path = index_path(path, i);
      const int item_line = line_of(node[i], line);
      if constexpr (IsRecord<T>::value) {
        source_.line_of[item_path] = item_line;
        read_record(node[i], item_path, item_line, items[i]);
      } else {
        read(node[i], item_path, item_line, items[i], cs...);
      }
    }
    out = std::move(items);
    return problems_.size() == before;
  }

  // enums and records
  template <class T, class... Cs>
  bool read(const YAML::Node& node, const std::string& path, int line, T& out, const Cs&...) {
    if constexpr (std::is_enum_v<T>) {
      std::vector<std::string> names;
      for (const auto& entry : EnumNames<T>::kNames) {
        if (node.IsScalar() && node.Scalar() == entry.name) {
          out = entry.value;
          return true;
        }
        names.push_back(entry.name);
      }
      return error(line, path, "must be one of " + join(names, ", ") + "; got " + describe(node));
    } else {
      static_assert(IsRecord<T>::value, "no Reader for this field type");
      const std::size_t before = problems_.size();
      read_record(node, path, line, out);
      return problems_.size() == before;
    }
  }

  SourceMap& source_;
  std::vector<Problem> problems_;
  Scope* scope_ = nullptr;
};

// ---- Writer: struct -> YAML ----------------------------------------------------------------

class Writer {
 public:
  std::string text() const { return out_; }

  template <class T, class... Cs>
  void field(const char* key, T& value, const Cs&... cs) {
    if (!(enabled(cs) && ...)) return;
    write(key, value);
  }
  template <class F>
  void check(F&&) {}
  template <class F>
  void check(std::initializer_list<const char*>, F&&) {}

 private:
  static bool enabled(const Only& only) { return only.allowed; }
  template <class C>
  static bool enabled(const C&) {
    return true;
  }

  // the start of a line: indentation, or "- " for the first line of a list item
  std::string prefix() {
    if (item_start_) {
      item_start_ = false;
      return std::string(indent_ - 2, ' ') + "- ";
    }
    return std::string(indent_, ' ');
  }
  void line(const char* key, const std::string& value) {
    out_ += prefix() + key + ": " + value + "\n";
  }

  template <class T>
  void write(const char* key, T& value) {
    if constexpr (std::is_same_v<T, double>) {
      line(key, format_number(value));
    } else if constexpr (std::is_same_v<T, int> || std::is_same_v<T, std::uint64_t>) {
      line(key, std::to_string(value));
    } else if constexpr (std::is_same_v<T, bool>) {
      line(key, value ? "true" : "false");
    } else if constexpr (std::is_same_v<T, std::string>) {
      line(key, yaml_quote(value));
    } else if constexpr (std::is_same_v<T, Vec2> || std::is_same_v<T, Vec3>) {
      line(key, format_vector(value));
    } else if constexpr (std::is_same_v<T, Range>) {
      line(key, format_vector(Vec2{value.min, value.max}));
    } else if constexpr (std::is_enum_v<T>) {
      line(key, enum_name(value));
    } else if constexpr (IsOptional<T>::value) {
      if (value) write(key, *value);  // unset: left out
    } else if constexpr (IsRecordList<T>::value) {
      if (value.empty()) return line(key, "[]");
      out_ += prefix() + key + ":\n";
      indent_ += 4;
      for (auto& item : value) {
        item_start_ = true;
        visit(*this, item);
      }
      indent_ -= 4;
    } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
      std::string list = "[";
      for (std::size_t i = 0; i < value.size(); ++i) list += (i ? ", " : "") + yaml_quote(value[i]);
      line(key, list + "]");
    } else if constexpr (std::is_same_v<T, std::vector<double>>) {
      std::string list = "[";
      for (std::size_t i = 0; i < value.size(); ++i) {
        list += (i ? ", " : "") + format_number(value[i]);
      }
      line(key, list + "]");
    } else {
      static_assert(IsRecord<T>::value, "no Writer for this field type");
      const std::string head = prefix() + key + ":";
      const std::size_t mark = out_.size();
      out_ += head + "\n";
      indent_ += 2;
      visit(*this, value);
      indent_ -= 2;
      // a record with every field unset (e.g. an empty expect:) is an empty mapping
      if (out_.size() == mark + head.size() + 1) out_ = out_.substr(0, mark) + head + " {}\n";
    }
  }

  std::string out_;
  int indent_ = 0;
  bool item_start_ = false;
};

// "" labels name their bin
void resolve(Scenario& s) {
  for (Bin& bin : s.cell.bins) bin.label = resolved_label(bin);
}

std::string format_problem(const std::string& file, const Problem& p) {
  std::string out = file + (p.line > 0 ? ":" + std::to_string(p.line) : "") + ": ";
  if (!p.path.empty()) out += p.path + ": ";
  return out + p.what;
}

}  // namespace

// ---- public API ----------------------------------------------------------------------------

std::string yaml_quote(const std::string& s) {
  std::string out = "\"";
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += ch;
    } else if (c == '\n') {
      out += "\\n";
    } else if (c == '\t') {
      out += "\\t";
    } else if (c < 0x20 || c == 0x7f) {
      static const char kHex[] = "0123456789abcdef";
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 15];
    } else {
      out += ch;
    }
  }
  return out + "\"";
}

std::string SourceMap::where(const std::string& path) const {
  const auto it = line_of.find(path);
  if (it == line_of.end()) return file + ": " + path + ": ";
  return file + ":" + std::to_string(it->second) + ": " + path + ": ";
}

ScenarioError::ScenarioError(std::vector<std::string> messages)
    : std::runtime_error(join(messages, "\n")), messages_(std::move(messages)) {}

Scenario default_scenario() {
  Scenario s;
  s.source.file = "<default>";

  const auto bin = [](int id, double x, double y, bool reject) {
    Bin b;
    b.id = id;
    b.position = {x, y, 0.0};
    b.size = {0.40, 0.35, 0.15};
    b.reject = reject;
    return b;
  };
  // large enough for a fifth of the default parcels each (up to 0.2 x 0.15 x 0.1 m)
  s.cell.bins = {bin(1, -0.02, 0.55, false), bin(2, -0.02, -0.55, false), bin(3, -0.45, 0.40, false),
                 bin(4, -0.45, -0.40, true)};

  Camera stereo;
  stereo.name = "stereo";
  stereo.kind = CameraKind::kStereo;
  stereo.pose.position = {0.52, 0.06, 1.15};
  stereo.pose.look_at = Vec3{0.52, 0.06, 0.0};
  stereo.pose.up = {1.0, 0.0, 0.0};
  stereo.fovy = 45.0;
  stereo.baseline = 0.12;

  Camera top;
  top.name = "top";
  top.kind = CameraKind::kFixed;
  top.pose.position = {0.52, 0.0, 1.25};
  top.pose.look_at = Vec3{0.52, 0.0, 0.0};
  top.pose.up = {1.0, 0.0, 0.0};
  top.fovy = 45.0;

  // on the arm's tool flange (parent "" until the scene builder resolves it), looking along
  // the flange z axis
  Camera wrist;
  wrist.name = "wrist";
  wrist.kind = CameraKind::kWrist;
  wrist.pose.position = {0.0, -0.075, 0.02};
  wrist.pose.rpy = {0.0, 0.0, 0.0};
  wrist.fovy = 60.0;
  s.cameras = {stereo, top, wrist};

  Light key;
  key.position = {1.0, 0.6, 2.2};
  key.target = {0.52, 0.0, 0.0};
  key.intensity = 0.55;
  key.cast_shadow = true;
  Light fill;
  fill.position = {0.1, -0.7, 1.8};
  fill.target = {0.52, 0.0, 0.0};
  fill.intensity = 0.3;
  fill.cast_shadow = false;
  s.lighting.lights = {key, fill};

  resolve(s);
  // the closed loop picks from the 3-D baseline (recall 0.8-0.94 on this clutter); the first
  // paper's stereo_quad (precise, but it closes few quadrilaterals here) looks when it finds nothing
  s.perception.pipeline = "depth_clusters";
  s.perception.fallback = "stereo_quad";
  return s;
}

Scenario load_scenario(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ScenarioError({path + ": cannot open scenario file"});
  std::ostringstream text;
  text << in.rdbuf();
  return parse_scenario(text.str(), path);
}

Scenario parse_scenario(const std::string& yaml_text, const std::string& filename) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    const std::string line = e.mark.is_null() ? "" : ":" + std::to_string(e.mark.line + 1);
    throw ScenarioError({filename + line + ": invalid YAML: " + e.msg});
  }

  // missing keys keep the defaults; an empty document is the default scenario
  Scenario s = default_scenario();
  s.source = SourceMap{filename, {}};
  Reader reader(s.source);
  if (!root.IsNull()) reader.read_record(root, "", 1, s);

  std::vector<Problem> problems = reader.problems();
  if (!problems.empty()) {
    // document order; problems without a line last
    std::stable_sort(problems.begin(), problems.end(), [](const Problem& a, const Problem& b) {
      const int la = a.line > 0 ? a.line : std::numeric_limits<int>::max();
      const int lb = b.line > 0 ? b.line : std::numeric_limits<int>::max();
      return la < lb;
    });
    std::vector<std::string> messages;
    for (const Problem& p : problems) messages.push_back(format_problem(filename, p));
    throw ScenarioError(std::move(messages));
  }
  resolve(s);
  return s;
}

std::string to_yaml(const Scenario& scenario) {
  Scenario copy = scenario;  // the field lists take mutable references
  Writer writer;
  visit(writer, copy);
  return writer.text();
}

bool Perception::operator==(const Perception& o) const {
  Perception a = *this, b = o;  // the field lists take mutable references
  Writer wa, wb;
  visit(wa, a);
  visit(wb, b);
  return wa.text() == wb.text();
}

std::string hex64(std::uint64_t value) {
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(value));
  return buf;
}

std::uint64_t fingerprint(const Scenario& scenario) {
  std::uint64_t hash = 14695981039346656037ull;  // FNV-1a 64
  for (const char c : to_yaml(scenario)) {
    hash ^= static_cast<unsigned char>(c);
    hash *= 1099511628211ull;
  }
  return hash;
}

const char* to_string(CameraKind kind) { return enum_name(kind); }
const char* to_string(ToolKind kind) { return enum_name(kind); }
const char* to_string(RenderBackend backend) { return enum_name(backend); }
const char* to_string(LabelMode mode) { return enum_name(mode); }
const char* to_string(Palette palette) { return enum_name(palette); }

}  // namespace twinpick::sim
