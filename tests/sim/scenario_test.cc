// Tests for sim/scenario.cc: defaults, loading, every error message, writing, the schema doc.
#include "sim/scenario.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "tests/support/temp_dir.h"

namespace twinpick::sim {
namespace {

using twinpick::testing::source_path;

std::string data_path(const std::string& name) {
  return source_path("tests/data/scenarios/" + name);
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// the messages of the ScenarioError `f` throws (empty when it does not throw)
template <class F>
std::vector<std::string> errors_of(F&& f) {
  try {
    f();
  } catch (const ScenarioError& e) {
    return e.messages();
  }
  return {};
}
std::vector<std::string> parse_errors(const std::string& text) {
  return errors_of([&] { parse_scenario(text, "t.yaml"); });
}

// Scenario has no printer: compare the YAML (readable on failure) and the values.
void check_same(const Scenario& a, const Scenario& b) {
  CHECK(to_yaml(a) == to_yaml(b));
  CHECK(a == b);
}

// Leaf values of a YAML tree by path, list indices written "[]" ("cameras[].pose.position").
// A list of scalars (or an empty list) is a leaf. Plain scalars are kept apart from quoted ones.
struct Leaves {
  std::map<std::string, std::set<std::string>> plain;  // path -> plain scalar values
  std::set<std::string> all;                           // every leaf path
  std::set<std::string> containers;                    // every mapping and list path
};
void collect(const YAML::Node& node, const std::string& path, Leaves& out) {
  if (node.IsMap()) {
    if (!path.empty()) out.containers.insert(path);
    for (const auto& kv : node) {
      const std::string key = kv.first.as<std::string>();
      collect(kv.second, path.empty() ? key : path + "." + key, out);
    }
  } else if (node.IsSequence() &&
             std::any_of(node.begin(), node.end(), [](const YAML::Node& n) { return n.IsMap(); })) {
    out.containers.insert(path);
    for (const auto& item : node) collect(item, path + "[]", out);
  } else {
    out.all.insert(path);
    if (node.IsScalar() && node.Tag() != "!") out.plain[path].insert(node.Scalar());
  }
}
Leaves leaves_of(const std::string& yaml) {
  Leaves out;
  collect(YAML::Load(yaml), "", out);
  return out;
}

bool is_number(const std::string& s) {
  char* end = nullptr;
  std::strtod(s.c_str(), &end);
  return !s.empty() && *end == '\0';
}

// ---- defaults ------------------------------------------------------------------------------

TEST_CASE("default_scenario holds the documented default cell", "[scenario_file]") {
  const Scenario s = default_scenario();
  CHECK(s.name == "default");
  CHECK(s.source.file == "<default>");
  REQUIRE(s.cell.bins.size() == 4);
  CHECK(s.cell.bins[0].position == Vec3{-0.02, 0.55, 0.0});
  CHECK(s.cell.bins[1].position == Vec3{-0.02, -0.55, 0.0});
  CHECK(s.cell.bins[2].position == Vec3{-0.45, 0.40, 0.0});
  CHECK(s.cell.bins[3].position == Vec3{-0.45, -0.40, 0.0});
  for (std::size_t i = 0; i < 4; ++i) {
    CHECK(s.cell.bins[i].id == static_cast<int>(i + 1));
    CHECK(s.cell.bins[i].label == "BIN:" + std::to_string(i + 1));  // resolved
    CHECK(s.cell.bins[i].size == Vec3{0.40, 0.35, 0.15});
    CHECK(s.cell.bins[i].reject == (i == 3));
  }
  REQUIRE(s.cameras.size() == 3);
  CHECK(s.cameras[0].name == "stereo");
  CHECK(s.cameras[0].kind == CameraKind::kStereo);
  CHECK(s.cameras[0].pose.position == Vec3{0.52, 0.06, 1.15});
  CHECK(s.cameras[0].pose.look_at == Vec3{0.52, 0.06, 0.0});
  CHECK(s.cameras[0].pose.up == Vec3{1.0, 0.0, 0.0});
  CHECK(s.cameras[0].baseline == 0.12);
  CHECK(s.cameras[1].name == "top");
  CHECK(s.cameras[1].kind == CameraKind::kFixed);
  CHECK(s.cameras[1].pose.position == Vec3{0.52, 0.0, 1.25});
  CHECK(s.cameras[1].pose.look_at == Vec3{0.52, 0.0, 0.0});
  CHECK(s.cameras[2].name == "wrist");
  CHECK(s.cameras[2].kind == CameraKind::kWrist);
  CHECK(s.cameras[2].parent.empty());
  CHECK(s.cameras[2].pose.position == Vec3{0.0, -0.075, 0.02});
  CHECK_FALSE(s.cameras[2].pose.look_at.has_value());
  CHECK(s.cameras[2].fovy == 60.0);
  for (const Camera& c : s.cameras) CHECK((c.width == 1280 && c.height == 720));
  REQUIRE(s.lighting.lights.size() == 2);
  CHECK(s.lighting.lights[0].position == Vec3{1.0, 0.6, 2.2});
  CHECK(s.lighting.lights[0].intensity == 0.55);
  CHECK(s.lighting.lights[0].cast_shadow);
  CHECK(s.lighting.lights[1].position == Vec3{0.1, -0.7, 1.8});
  CHECK(s.lighting.lights[1].intensity == 0.3);
  CHECK_FALSE(s.lighting.lights[1].cast_shadow);
  CHECK_FALSE(s.parcels.mass.has_value());
}

TEST_CASE("defaults.yaml loads equal to default_scenario()", "[scenario_file]") {
  const Scenario s = load_scenario(data_path("defaults.yaml"));
  check_same(s, default_scenario());
  CHECK(s.source.file == data_path("defaults.yaml"));
  // and it is every field: exactly what to_yaml writes, apart from the header comment
  const std::string text = read_text(data_path("defaults.yaml"));
  CHECK(text.substr(text.find("\nname:") + 1) == to_yaml(default_scenario()));
}

TEST_CASE("scenarios/default.yaml is the default cell", "[scenario_file]") {
  Scenario s = load_scenario(source_path("scenarios/default.yaml"));
  CHECK(s.name == "default");
  s.description = default_scenario().description;
  check_same(s, default_scenario());
}

TEST_CASE("an empty file is the default scenario", "[scenario_file]") {
  check_same(parse_scenario("", "t.yaml"), default_scenario());
  check_same(parse_scenario("# nothing here\n", "t.yaml"), default_scenario());
  CHECK(parse_scenario("", "t.yaml").source.file == "t.yaml");
}

// ---- loading -------------------------------------------------------------------------------

TEST_CASE("missing keys keep defaults, and lists replace the default list", "[scenario_file]") {
  SECTION("a scalar") {
    const Scenario s = parse_scenario("parcels:\n  count: 3\n", "t.yaml");
    Scenario expected = default_scenario();
    expected.parcels.count = 3;
    check_same(s, expected);
  }
  SECTION("list items start from the item struct's defaults") {
    const Scenario s = parse_scenario("cameras:\n  - name: a\n    fovy: 30\n", "t.yaml");
    Camera expected;
    expected.name = "a";
    expected.fovy = 30.0;
    REQUIRE(s.cameras.size() == 1);
    CHECK(s.cameras[0] == expected);
    CHECK(s.cell.bins == default_scenario().cell.bins);
  }
  SECTION("bin labels resolve to BIN:<id>") {
    const Scenario s =
        parse_scenario("cell:\n  bins:\n    - id: 7\n    - {id: 8, label: x}\n", "t.yaml");
    REQUIRE(s.cell.bins.size() == 2);
    CHECK(s.cell.bins[0].label == "BIN:7");
    CHECK(s.cell.bins[0].position == Bin{}.position);
    CHECK(s.cell.bins[1].label == "x");
  }
  SECTION("an empty list means none") {
    const Scenario s = parse_scenario("cameras: []\nlighting:\n  lights: []\n", "t.yaml");
    CHECK(s.cameras.empty());
    CHECK(s.lighting.lights.empty());
    check_same(parse_scenario(to_yaml(s), "x"), s);
  }
  SECTION("optional keys") {
    const Scenario s = parse_scenario("parcels:\n  mass: [1, 2]\n", "t.yaml");
    CHECK(s.parcels.mass == Range{1.0, 2.0});
    CHECK(s.parcels.density == Parcels{}.density);
    // mass replaces density, so the resolved file leaves density out
    CHECK(to_yaml(s).find("density:") == std::string::npos);
    CHECK(to_yaml(default_scenario()).find("mass:") == std::string::npos);
    const Scenario unset =
        parse_scenario("parcels:\n  mass: null\n  density: [50, 60]\n", "t.yaml");
    CHECK_FALSE(unset.parcels.mass.has_value());
    CHECK(unset.parcels.density == Range{50.0, 60.0});
  }
  SECTION("a seed over 2^63") {
    const Scenario s = parse_scenario("seed: 18446744073709551615\n", "t.yaml");
    CHECK(s.seed == 18446744073709551615ull);
  }
}

TEST_CASE("the line of every path read is recorded, list items included", "[scenario_file]") {
  const std::string text =
      "seed: 5\n"          // 1
      "cameras:\n"         // 2
      "  - name: a\n"      // 3
      "  - name: b\n"      // 4
      "    pose:\n"        // 5
      "      position:\n"  // 6
      "        - 0.6\n"    // 7
      "        - 0.0\n"    // 8
      "        - 1.0\n"    // 9
      "    fovy: 50\n";    // 10
  const Scenario s = parse_scenario(text, "t.yaml");
  const auto& line = s.source.line_of;
  CHECK(line.at("seed") == 1);
  CHECK(line.at("cameras") == 2);
  CHECK(line.at("cameras[0]") == 3);
  CHECK(line.at("cameras[0].name") == 3);
  CHECK(line.at("cameras[1]") == 4);
  CHECK(line.at("cameras[1].pose") == 5);
  CHECK(line.at("cameras[1].pose.position") == 6);
  CHECK(line.at("cameras[1].fovy") == 10);
  CHECK(line.count("cameras[1].width") == 0);  // not in the file

  // an error in a nested list element points at the element's own line
  std::string bad = text;
  bad.replace(bad.find("- 1.0"), 5, "- x");
  CHECK(parse_errors(bad) ==
        std::vector<std::string>{
            "t.yaml:9: cameras[1].pose.position[2]: expected a number, got 'x'"});

  // and in a larger file
  const Scenario oe = load_scenario(data_path("one_of_everything.yaml"));
  const std::string oe_text = read_text(data_path("one_of_everything.yaml"));
  const auto line_containing = [&](const std::string& needle) {
    const std::size_t at = oe_text.find(needle);
    REQUIRE(at != std::string::npos);
    return 1 + static_cast<int>(std::count(oe_text.begin(), oe_text.begin() + at, '\n'));
  };
  CHECK(oe.source.line_of.at("cameras[2].parent") == line_containing("parent: gripper_link"));
  CHECK(oe.source.line_of.at("cell.bins[2].size") == line_containing("size: [0.2, 0.2, 0.1]"));
  CHECK(oe.source.line_of.at("lighting.lights[0].directional") ==
        line_containing("directional: true"));
}

TEST_CASE("SourceMap::where", "[scenario_file]") {
  const Scenario s = parse_scenario("name: x\nrobot:\n  model: so101\n", "cell.yaml");
  CHECK(s.source.where("robot.model") == "cell.yaml:3: robot.model: ");
  CHECK(s.source.where("robot") == "cell.yaml:2: robot: ");
  CHECK(s.source.where("robot.tool") == "cell.yaml: robot.tool: ");
  CHECK(default_scenario().source.where("cameras[0].fovy") == "<default>: cameras[0].fovy: ");
}

// ---- errors --------------------------------------------------------------------------------

struct BadCase {
  const char* file;
  std::vector<std::string> messages;  // each "LINE: path: what", after "FILE:"
};

const std::vector<BadCase>& bad_cases() {
  static const std::vector<BadCase> cases = {
      {"unknown_key.yaml",
       {"7: cameras[2].fovy_deg: unknown key 'fovy_deg' (known: name, kind, pose, parent, width, "
        "height, fovy, baseline, noise_sigma, distortion)"}},
      {"not_a_number.yaml", {"3: cameras[0].fovy: expected a number, got 'abc'"}},
      {"quoted_number.yaml", {"4: cameras[0].fovy: expected a number, got the string \"45\""}},
      {"vector_length.yaml",
       {"4: cameras[0].pose.position: expected a list of 3 numbers, got a list of 2 items"}},
      {"not_a_mapping.yaml", {"2: parcels: expected a mapping, got '5'"}},
      {"not_a_list.yaml", {"1: cameras: expected a list, got a mapping"}},
      {"not_a_bool.yaml", {"5: cell.bins[1].reject: expected true or false, got 'yes'"}},
      {"not_an_integer.yaml", {"2: parcels.count: expected an integer, got '2.5'"}},
      {"out_of_range.yaml", {"3: cameras[0].width: must be in [16, 4096], got 5000"}},
      {"open_bound.yaml", {"3: cameras[0].fovy: must be in (0, 160), got 160"}},
      {"bad_enum.yaml", {"3: cameras[0].kind: must be one of fixed, stereo, wrist; got 'mono'"}},
      {"time_profile.yaml",
       {"3: episode.time_profile: must be one of time_optimal, cycloidal; got 'fastest'"}},
      {"scan.yaml",
       {"3: perception.motion_stereo.target: must be one of round_object, parcels; got 'all'",
        "8: episode.scan.to: the scan's stops must lie at least 5 mm apart horizontally (from [0.5, 0, "
        "0.4] to [0.5, 0.002, 0.3])"}},
      {"invalid_yaml.yaml", {"5: invalid YAML: end of sequence flow not found"}},
      {"top_level_list.yaml", {"1: expected a mapping, got a list of 2 items"}},
      {"range_min_max.yaml", {"3: parcels.size.x: min 0.3 > max 0.2"}},
      {"tape_widths.yaml", {"3: perception.depth_clusters.tape.width_max: must be at least width_min"}},
      {"duplicate_camera.yaml",
       {"4: cameras[1].name: duplicate camera name 'top' (also cameras[0])",
        "7: cameras[3].name: camera name 'cam_left' clashes with stereo pair cameras[2] 'cam' "
        "(cam_left, cam_right)",
        "9: cameras[5].name: stereo pair 'side' makes 'side_right', which clashes with "
        "cameras[4] 'side_right'"}},
      {"duplicate_bin.yaml",
       {"7: cell.bins[2].id: duplicate bin id 2 (also cell.bins[1])",
        "8: cell.bins[3].id: duplicate bin label 'BIN:3' (also cell.bins[0])"}},
      {"camera_kind_options.yaml",
       {"4: cameras[0].baseline: only for stereo cameras (kind is fixed)",
        "7: cameras[1].parent: only for wrist cameras (kind is stereo)"}},
      {"look_at.yaml",
       {"5: cameras[0].pose.look_at: look_at [0.6, 0, 1] equals position",
        "10: cameras[1].pose.up: up [0, 0, -2] is parallel to the viewing direction "
        "(look_at - position)",
        "14: cameras[2].pose.up: only used together with look_at",
        "17: robot.base.look_at: look_at is only for camera poses"}},
      {"mass_and_density.yaml",
       {"3: parcels.density: cannot be given together with mass (mass replaces density)"}},
      {"payload_placeholder.yaml",
       {"3: parcels.labels.payload: unknown placeholder '{parcel}' (known: {bin}, {id})"}},
      {"shapes_zero.yaml", {"2: parcels.shapes: box and cylinder weights are all zero"}},
      {"hold_time.yaml", {"4: parcels.settle.hold_time: hold_time 2.5 > max_time 2"}},
      {"no_sort_bin.yaml", {"5: cell.bins: no non-reject bin, but parcels.count is 4"}},
      {"render.yaml",
       {"2: render.shadow_size: must be a power of two, got 3000",
        "3: render.antialias: must be one of 0, 2, 4, 8; got 3",
        "4: render.backend: must be one of osmesa, egl, auto; got 'vulkan'"}},
      {"top_level.yaml",
       {"1: name: must match [A-Za-z0-9_.-]+, got 'my scenario'", "2: seed: must be >= 0, got -1",
        "3: seed: duplicate key 'seed' (first at line 2)",
        "5: robot.model: must match [a-z0-9_]+, got 'UR5e'",
        "7: robot.home[1]: expected a number, got 'x'"}},
      {"many_errors.yaml",
       {"2: rendr: unknown key 'rendr' (known: name, description, seed, cell, parcels, robot, "
        "cameras, lighting, render, perception, episode, expect)",
        "5: lighting.ambient: must be in [0, 1], got 1.5",
        "7: lighting.lights[0].intensity: must be in [0, 1], got -0.1",
        "9: lighting.lights[1].target: target [1, 1, 2] equals position",
        "12: cell.table.size[0]: must be in (0.1, 5], got 0.05",
        "13: cell.table.height: expected a number, got 'tall'"}},
  };
  return cases;
}

TEST_CASE("every bad scenario fails with its exact messages", "[scenario_file]") {
  for (const BadCase& c : bad_cases()) {
    const std::string path = data_path(std::string("bad/") + c.file);
    INFO(path);
    std::vector<std::string> expected;
    for (const std::string& m : c.messages) expected.push_back(path + ":" + m);
    std::string what;
    std::vector<std::string> got;
    try {
      load_scenario(path);
    } catch (const ScenarioError& e) {
      what = e.what();
      got = e.messages();
    }
    REQUIRE_FALSE(got.empty());
    CHECK(got.front() == expected.front());
    CHECK(got.size() == expected.size());
    CHECK(got == expected);
    std::string joined;
    for (const std::string& m : got) joined += (joined.empty() ? "" : "\n") + m;
    CHECK(what == joined);
  }
}

TEST_CASE("every file in tests/data/scenarios/bad is checked", "[scenario_file]") {
  std::set<std::string> files;
  for (const auto& entry : std::filesystem::directory_iterator(data_path("bad"))) {
    if (entry.path().extension() == ".yaml") files.insert(entry.path().filename().string());
  }
  std::set<std::string> tested;
  for (const BadCase& c : bad_cases()) tested.insert(c.file);
  CHECK(files == tested);
  CHECK(files.size() >= 12);
}

TEST_CASE("more messages, from YAML text", "[scenario_file]") {
  using Messages = std::vector<std::string>;
  CHECK(parse_errors("parcels:\n  size:\n    x: 0.5\n") ==
        Messages{"t.yaml:3: parcels.size.x: expected a list of 2 numbers [min, max], got '0.5'"});
  CHECK(parse_errors("name: [a, b]\n") ==
        Messages{"t.yaml:1: name: expected a string, got a list of 2 items"});
  CHECK(parse_errors("cameras:\n  - pose: {position: [0, 0, 1], look_at: [0, 0, 0], "
                     "up: [0, 0, 0]}\n") ==
        Messages{"t.yaml:2: cameras[0].pose.up: up must not be zero"});
  CHECK(parse_errors("parcels:\n  settle:\n    linear_tol: 0\n") ==
        Messages{"t.yaml:3: parcels.settle.linear_tol: must be > 0, got 0"});
  CHECK(parse_errors("parcels:\n  labels:\n    payload: \"BIN:{bin\"\n") ==
        Messages{"t.yaml:3: parcels.labels.payload: unclosed '{' in 'BIN:{bin'"});
  CHECK(parse_errors("cameras:\n  - fovy: inf\n") ==
        Messages{"t.yaml:2: cameras[0].fovy: expected a finite number, got 'inf'"});
  CHECK(parse_errors("cameras:\n  - width: 640.0\n") ==
        Messages{"t.yaml:2: cameras[0].width: expected an integer, got '640.0'"});
  CHECK(parse_errors("seed: 18446744073709551616\n") ==
        Messages{"t.yaml:1: seed: must be <= 18446744073709551615, got 18446744073709551616"});
  CHECK(parse_errors("render:\n  shadows: \"true\"\n") ==
        Messages{"t.yaml:2: render.shadows: expected true or false, got the string \"true\""});
  CHECK(parse_errors("cameras: [top]\n") ==
        Messages{"t.yaml:1: cameras[0]: expected a mapping, got 'top'"});
  CHECK(parse_errors("parcels:\n") ==
        Messages{"t.yaml:1: parcels: expected a mapping, got nothing"});
  // shapes all zero is reported at the line of shapes
  CHECK(parse_errors("parcels:\n  shapes: {box: 0, cylinder: 0}\n") ==
        Messages{"t.yaml:2: parcels.shapes: box and cylinder weights are all zero"});
  // hold_time left at its default (0.25) but max_time shorter: reported at max_time
  CHECK(parse_errors("parcels:\n  settle:\n    max_time: 0.1\n") ==
        Messages{"t.yaml:3: parcels.settle.max_time: hold_time 0.25 > max_time 0.1"});
  // parcels longer than the face pipeline accepts: reported where the user set either
  CHECK(parse_errors("parcels:\n  size:\n    x: [0.1, 0.3]\n") ==
        Messages{"t.yaml:3: parcels.size.x: the parcels' longest edge, 0.3 m (parcels.size.x), is longer "
                 "than perception.depth_clusters.max_side, 0.23 m: depth_clusters would drop their "
                 "faces; set perception.depth_clusters.max_side to at least 0.3"});
  CHECK(parse_errors("parcels:\n  size: {z: [0.05, 0.25]}\nperception:\n  pipeline: mono_plane\n"
                     "  mono_plane: {max_side: 0.2}\n") ==
        Messages{"t.yaml:5: perception.mono_plane.max_side: the parcels' longest edge, 0.25 m "
                 "(parcels.size.z), is longer than perception.mono_plane.max_side, 0.2 m: mono_plane "
                 "would drop their faces; set perception.mono_plane.max_side to at least 0.25"});
  CHECK(parse_errors("parcels:\n  size: {x: [0.1, 0.3]}\nperception:\n  depth_clusters: {max_side: 0.35}\n")
            .empty());
  CHECK(parse_errors("parcels:\n  size: {x: [0.1, 0.3]}\nperception:\n  pipeline: stereo_quad\n").empty());
  CHECK(parse_errors("parcels:\n  count: 0\n  size: {x: [0.1, 0.3]}\n").empty());
  // a fallback that is the pipeline itself: said once
  CHECK(parse_errors("parcels:\n  size: {x: [0.1, 0.9]}\nperception:\n  pipeline: stereo_quad\n"
                     "  fallback: stereo_quad\n")
            .size() == 1);
  // or shorter than its least face
  CHECK(parse_errors("parcels:\n  size: {x: [0.03, 0.05], y: [0.03, 0.04], z: [0.02, 0.03]}\n") ==
        Messages{"t.yaml:2: parcels.size.x: the parcels' longest edge, 0.05 m (parcels.size.x), is shorter "
                 "than perception.depth_clusters.min_long_side, 0.055 m: depth_clusters would take each "
                 "of their faces for a label or a sliver; set perception.depth_clusters.min_long_side "
                 "below 0.05"});
  CHECK(parse_errors("parcels:\n  size: {x: [0.03, 0.05], y: [0.03, 0.04], z: [0.02, 0.03]}\n"
                     "perception:\n  depth_clusters: {min_long_side: 0.04}\n")
            .empty());
  // no cross-field check runs on fields that already failed (no follow-on errors)
  CHECK(parse_errors("parcels:\n  settle:\n    max_time: 100\n    hold_time: 70\n").size() == 1);
}

TEST_CASE("a missing file", "[scenario_file]") {
  const std::string path = data_path("no_such_file.yaml");
  CHECK(errors_of([&] { load_scenario(path); }) ==
        std::vector<std::string>{path + ": cannot open scenario file"});
}

// ---- writing -------------------------------------------------------------------------------

TEST_CASE("one_of_everything uses every option and round-trips", "[scenario_file]") {
  const Scenario s = load_scenario(data_path("one_of_everything.yaml"));

  // every bool and enum differs from the struct defaults somewhere
  Scenario base = default_scenario();  // with one default-constructed item per list
  base.cell.bins = {Bin{}};
  base.cameras = {Camera{}};
  base.lighting.lights = {Light{}};
  const Leaves defaults = leaves_of(to_yaml(base));
  const Leaves used = leaves_of(to_yaml(s));
  int options = 0;
  for (const auto& [path, values] : defaults.plain) {
    if (values.size() != 1 || is_number(*values.begin()) || values.begin()->front() == '[') {
      continue;
    }
    INFO(path << " only uses its default " << *values.begin());
    ++options;
    const auto it = used.plain.find(path);
    REQUIRE(it != used.plain.end());
    CHECK(std::any_of(it->second.begin(), it->second.end(),
                      [&](const std::string& v) { return v != *values.begin(); }));
  }
  CHECK(options >= 12);
  std::set<CameraKind> kinds;
  for (const Camera& c : s.cameras) kinds.insert(c.kind);
  CHECK(kinds.size() == 3);
  CHECK(s.parcels.mass.has_value());
  CHECK(s.parcels.shapes.cylinder > 0.0);
  CHECK(std::any_of(s.cameras.begin(), s.cameras.end(), [](const Camera& c) {
    return c.pose.look_at && c.pose.rpy != Vec3{0, 0, 0};  // both: look_at wins
  }));
  CHECK(std::any_of(s.cameras.begin(), s.cameras.end(),
                    [](const Camera& c) { return !c.parent.empty(); }));
  CHECK(!s.robot.home.empty());
  CHECK(!s.description.empty());

  const Scenario again = parse_scenario(to_yaml(s), "resolved.yaml");
  check_same(again, s);
  CHECK(to_yaml(again) == to_yaml(s));
}

TEST_CASE("resolved output re-parses equal", "[scenario_file]") {
  for (const std::string& path : {data_path("defaults.yaml"), data_path("one_of_everything.yaml"),
                                  source_path("scenarios/default.yaml")}) {
    INFO(path);
    const Scenario s = load_scenario(path);
    const std::string resolved = to_yaml(s);
    const Scenario again = parse_scenario(resolved, "resolved.yaml");
    check_same(again, s);
    CHECK(fingerprint(again) == fingerprint(s));
    CHECK(to_yaml(again) == resolved);  // stable: the resolved file of a resolved file is itself
  }
  // through a file, as a run writes it
  twinpick::testing::TempDir dir("scenario_file");
  const std::string out = (dir.path() / "scenario.resolved.yaml").string();
  std::ofstream(out) << to_yaml(default_scenario());
  check_same(load_scenario(out), default_scenario());
}

TEST_CASE("numbers are written in shortest round-trip form", "[scenario_file]") {
  Scenario s = default_scenario();
  s.parcels.labels.unreadable_fraction = 0.1 + 0.2;  // 0.30000000000000004
  s.cell.table.top_z = -1e-300;
  s.lighting.ambient = 1.0 / 3.0;
  const std::string yaml = to_yaml(s);
  CHECK(yaml.find("unreadable_fraction: 0.30000000000000004\n") != std::string::npos);
  CHECK(yaml.find("top_z: -1e-300\n") != std::string::npos);
  CHECK(yaml.find("ambient: 0.3333333333333333\n") != std::string::npos);
  CHECK(yaml.find("fovy: 45\n") != std::string::npos);
  check_same(parse_scenario(yaml, "x"), s);
}

TEST_CASE("fingerprint", "[scenario_file]") {
  const Scenario a = default_scenario();
  Scenario b = default_scenario();
  CHECK(fingerprint(a) == fingerprint(b));
  b.source.file = "elsewhere.yaml";  // not part of the value
  CHECK(fingerprint(a) == fingerprint(b));
  b.seed = 2;
  CHECK(fingerprint(a) != fingerprint(b));
}

TEST_CASE("enum names", "[scenario_file]") {
  CHECK(std::string(to_string(CameraKind::kFixed)) == "fixed");
  CHECK(std::string(to_string(CameraKind::kStereo)) == "stereo");
  CHECK(std::string(to_string(CameraKind::kWrist)) == "wrist");
  CHECK(std::string(to_string(ToolKind::kSuction)) == "suction");
  CHECK(std::string(to_string(ToolKind::kJaw)) == "jaw");
  CHECK(std::string(to_string(RenderBackend::kOsmesa)) == "osmesa");
  CHECK(std::string(to_string(RenderBackend::kEgl)) == "egl");
  CHECK(std::string(to_string(RenderBackend::kAuto)) == "auto");
  CHECK(std::string(to_string(LabelMode::kQr)) == "qr");
  CHECK(std::string(to_string(LabelMode::kNone)) == "none");
  CHECK(std::string(to_string(Palette::kCardboard)) == "cardboard");
  CHECK(std::string(to_string(Palette::kMixed)) == "mixed");
}

// ---- the schema doc ------------------------------------------------------------------------

TEST_CASE("scenarios/README.md documents every field, and only real ones", "[scenario_file]") {
  const Leaves fields = leaves_of(to_yaml(default_scenario()));
  std::set<std::string> leaves = fields.all;
  leaves.insert("parcels.mass");  // optional, unset by default
  for (const char* key : {"min_sorted_fraction", "max_mis_sorted", "max_dropped", "max_left", "min_sorted",
                          "min_first_try_rate", "max_mean_cycle_s", "max_centre_error_mm", "max_wall_s",
                          "stop_reason"})
    leaves.insert(std::string("expect.") + key);  // every check is optional, unset by default

  // the first column of the "| key | ..." tables
  std::set<std::string> documented;
  std::istringstream doc(read_text(source_path("scenarios/README.md")));
  bool in_field_table = false;
  for (std::string line; std::getline(doc, line);) {
    if (line.rfind("| key |", 0) == 0) in_field_table = true;
    if (line.rfind("|", 0) != 0) in_field_table = false;
    if (!in_field_table || line.rfind("| `", 0) != 0) continue;
    const std::size_t end = line.find('`', 3);
    documented.insert(line.substr(3, end - 3));
  }
  for (const std::string& leaf : leaves) {
    INFO("scenarios/README.md does not document " << leaf);
    CHECK(documented.count(leaf) == 1);
  }
  for (const std::string& key : documented) {
    INFO("scenarios/README.md documents " << key << ", which is not a field");
    CHECK((leaves.count(key) == 1 || fields.containers.count(key) == 1));
  }
  CHECK(leaves.size() > 60);
}

}  // namespace
}  // namespace twinpick::sim
