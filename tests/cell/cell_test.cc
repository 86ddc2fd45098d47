// The sorting cell's state machine on the ideal arm (no physics, no rendering): scripted
// detections in, the pick sequence, the bins it chooses, retries, skips and faults out. The
// same Cell drives sim::SimArm in `twinpick run` (tests/sim/episode_test.cc).
#include "control/cell/cell.h"

#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>
#include <algorithm>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "control/ideal_arm.h"
#include "control/robot_description.h"
#include "perception/camera.h"
#include "tests/support/temp_dir.h"

namespace twinpick::cell {
namespace {

using Catch::Matchers::Contains;
using Eigen::Vector3d;

const control::RobotDescription& ur5e() {
  static const control::RobotDescription robot =
      control::load_robot_description(testing::source_path("models/ur5e/ur5e.urdf"));
  return robot;
}

// a top face of a w x l box lying flat with its top at z, centred at (x, y)
perception::ParcelDetection face(double x, double y, double z, double l = 0.16, double w = 0.1) {
  perception::ParcelDetection d;
  d.X_WP.translation() = Vector3d(x, y, z);
  d.corners_W = {Vector3d(x - l / 2, y - w / 2, z), Vector3d(x + l / 2, y - w / 2, z),
                 Vector3d(x + l / 2, y + w / 2, z), Vector3d(x - l / 2, y + w / 2, z)};
  d.size = Vector3d(l, w, z);
  d.grasp.p_WO = Vector3d(x, y, z);
  d.grasp.p_WE = Vector3d(x, y - w / 2, z);
  d.grasp.p_WF = Vector3d(x, y + w / 2, z);
  d.grasp.normal_W = Vector3d::UnitZ();
  d.grasp.jaw_width = w;
  return d;
}

// returns what `script` says for the n-th call (0-based), nothing after its end
class ScriptedPipeline : public perception::Pipeline {
 public:
  explicit ScriptedPipeline(std::function<std::vector<perception::ParcelDetection>(int)> script)
      : script_(std::move(script)) {}
  std::string name() const override { return "scripted"; }
  std::vector<std::string> cameras() const override { return {"top"}; }
  perception::PerceptionResult run(const perception::PerceptionInput& input) const override {
    REQUIRE(input.frame("top"));
    perception::PerceptionResult r;
    r.pipeline = name();
    r.parcels = script_(calls_++);
    if (r.parcels.empty()) r.flags.push_back("empty_scene");
    return r;
  }
  int calls() const { return calls_; }

 private:
  std::function<std::vector<perception::ParcelDetection>(int)> script_;
  mutable int calls_ = 0;
};

class BlankRig : public CameraRig {
 public:
  cv::Mat capture(const std::string& camera) override {
    captured.push_back(camera);
    return cv::Mat(480, 640, CV_8UC3, cv::Scalar(128, 128, 128));
  }
  std::vector<std::string> captured;
};

perception::RigCalibration top_camera() {
  perception::RigCalibration cal;
  perception::CalibratedCamera cam;
  cam.name = "top";
  cam.model.size = {640, 480};
  cam.model.K = cv::Matx33d(500, 0, 319.5, 0, 500, 239.5, 0, 0, 1);
  cam.model.dist = cv::Mat::zeros(1, 5, CV_64F);
  // 1.2 m over the table centre, looking down, image up = +x
  cam.X_WC.linear() << 0, -1, 0, -1, 0, 0, 0, 0, -1;
  cam.X_WC.translation() = Vector3d(0.6, 0, 1.2);
  cal.cameras.push_back(cam);
  return cal;
}

CellConfig config() {
  CellConfig c;
  c.bins = {{1, Vector3d(-0.02, 0.55, 0), Vector3d(0.4, 0.35, 0.15), false},
            {2, Vector3d(-0.02, -0.55, 0), Vector3d(0.4, 0.35, 0.15), false},
            {4, Vector3d(-0.45, -0.4, 0), Vector3d(0.4, 0.35, 0.15), true}};
  c.q_home.resize(6);
  c.q_home << M_PI, -2.2, 1.6, -1.44, -M_PI / 2, 0.0;
  c.X_TE.translation() = Vector3d(0, 0, 0.1);
  c.label_camera = "";
  c.max_picks = 20;
  return c;
}

struct Run {
  CellResult result;
  int perceptions = 0;
  std::vector<std::string> kinds;
};

// an IdealArm that reports every command it is given
class TracingArm : public control::IdealArm {
 public:
  using control::IdealArm::IdealArm;
  std::function<void(const control::ArmCommand&)> on_command;

 protected:
  void on_write(const control::ArmCommand& command) override {
    if (on_command) on_command(command);
    control::IdealArm::on_write(command);
  }
};

// the cell on an IdealArm; on_event sees each event, on_command each command the arm is given
Run run_cell(const CellConfig& cfg, ScriptedPipeline& pipeline, control::IdealArm::Options options = {},
             const std::function<void(control::IdealArm&, const CellEvent&)>& on_event = {},
             const std::function<void(const control::ArmCommand&)>& on_command = {},
             const perception::Pipeline* fallback = nullptr) {
  const control::Chain chain(ur5e(), "tool0");
  control::ManualClock clock;
  TracingArm arm(chain, cfg.q_home, clock, options);
  arm.on_command = on_command;
  const perception::QrPipeline qr;
  const perception::RigCalibration cal = top_camera();
  BlankRig rig;
  Cell cell(cfg, ur5e(), "tool0", pipeline, qr, cal, arm, clock, rig);
  cell.set_fallback(fallback);
  struct Hook : CellObserver {
    std::function<void(const CellEvent&)> f;
    void on_event(const CellEvent& e) override {
      if (f) f(e);
    }
  } hook;
  hook.f = [&](const CellEvent& e) {
    if (on_event) on_event(arm, e);
  };
  cell.set_observer(&hook);
  Run r;
  r.result = cell.run();
  r.perceptions = pipeline.calls();
  for (const auto& e : r.result.events) r.kinds.push_back(e.kind);
  return r;
}

// the cell on an IdealArm, with `at` given the tool point (W) of every command between the end
// of the lift and the end of the transfer
Run run_cell_tracking_transfer(const CellConfig& cfg, ScriptedPipeline& pipeline,
                               const std::function<void(const Vector3d&)>& at) {
  const control::Chain chain(ur5e(), "tool0");
  control::ChainData kin(chain);
  bool in_transfer = false;
  return run_cell(
      cfg, pipeline, {},
      [&](control::IdealArm&, const CellEvent& e) {
        if (e.kind == "lift") in_transfer = true;
        if (e.kind == "transfer") in_transfer = false;
      },
      [&](const control::ArmCommand& c) {
        if (in_transfer) at((cfg.X_WB * control::tip_pose(chain, c.q, kin) * cfg.X_TE).translation());
      });
}

int count(const std::vector<std::string>& v, const std::string& s) {
  return static_cast<int>(std::count(v.begin(), v.end(), s));
}

// a jaw cell: the fixed pad 20 mm from E, fingertips 23 mm past it, a jaw opening linearly to
// 78 mm at 1.2 rad, faces of any width
CellConfig jaw_config() {
  CellConfig c = config();
  c.jaw_fixed_pad = 0.02;
  c.jaw_reach = 0.023;
  c.jaw_gap_table = {{0.0, 0.001}, {1.2, 0.078}};
  c.min_face = 0.0;  // a jaw takes faces narrower than a suction cup
  return c;
}

control::IdealArm::Options jaw_arm() {
  control::IdealArm::Options o;
  o.tool = control::ToolKind::kJaw;
  return o;
}

// a 6 x 4 cm target 12 cm high at (0.6, 0.1), with a neighbour 1 cm beyond each of its four
// sides, their tops at `neighbour_z`
std::vector<perception::ParcelDetection> hemmed_in(double neighbour_z) {
  std::vector<perception::ParcelDetection> v{face(0.6, 0.1, 0.12, 0.06, 0.04)};
  for (const auto& [dx, dy] : {std::make_pair(0.0, 0.05), std::make_pair(0.0, -0.05),
                               std::make_pair(0.07, 0.0), std::make_pair(-0.07, 0.0)})
    v.push_back(face(0.6 + dx, 0.1 + dy, neighbour_z, 0.06, 0.04));
  return v;
}

TEST_CASE("cell: sorts each perceived parcel, then stops on an empty table", "[cell]") {
  // three parcels seen, one fewer after every pick; labels read by the pipeline itself
  const std::vector<perception::ParcelDetection> all = [] {
    std::vector<perception::ParcelDetection> v = {face(0.45, -0.2, 0.08), face(0.6, 0.1, 0.06),
                                                  face(0.7, 0.25, 0.1)};
    v[0].label = "BIN:1;ID:P0001";
    v[1].label = "BIN:2;ID:P0002";
    // the third has none: the reject bin. Listed in the order the cell takes them (highest
    // first), so that each call returns those not picked yet
    return std::vector<perception::ParcelDetection>{v[2], v[0], v[1]};
  }();
  ScriptedPipeline pipeline([&](int call) {
    std::vector<perception::ParcelDetection> v;
    for (std::size_t i = static_cast<std::size_t>(call); i < all.size(); ++i) v.push_back(all[i]);
    return v;
  });
  CellConfig cfg = config();
  const Run r = run_cell(cfg, pipeline);
  INFO(r.result.message);
  CHECK(r.result.stop_reason == "table_clear");
  REQUIRE(r.result.picks.size() == 3);
  // the highest face first (parcel 3, 0.1 m), then 0.08, then 0.06
  CHECK(r.result.picks[0].p_W_target.z() == Approx(0.1));
  CHECK(r.result.picks[0].bin == 4);  // no label: reject
  CHECK(r.result.picks[1].bin == 1);
  CHECK(r.result.picks[2].bin == 2);
  for (const auto& p : r.result.picks) {
    CHECK(p.outcome == "sorted");
    CHECK(p.t_grasped > p.t_start);
    CHECK(p.t_released > p.t_grasped);
  }
  CHECK(count(r.kinds, "grasp") == 3);
  CHECK(count(r.kinds, "transfer") == 3);
  CHECK(count(r.kinds, "release") == 3);
  // three picks (the second and third seen ahead, over a bin), the empty look ahead and the
  // empty look from home that ends the episode
  CHECK(r.perceptions == 5);
  // perception latency and motion are charged on the clock
  CHECK(r.result.duration > 3 * (cfg.perception_latency + 1.0));
  // events are in time order
  for (std::size_t i = 1; i < r.result.events.size(); ++i)
    CHECK(r.result.events[i].t >= r.result.events[i - 1].t - 1e-9);
}

// A fixed label camera 1.08 m over a face at z 0.12 (f 2000 px: 1.85 px per mm) that sees
// 7 cm labels, straight, at (x, y) on the face
class LabelRig : public CameraRig {
 public:
  LabelRig(const perception::CalibratedCamera& cam, const std::string& payload, const Vector3d& p_W)
      : LabelRig(cam, {{payload, p_W}}) {}
  LabelRig(const perception::CalibratedCamera& cam, const std::vector<std::pair<std::string, Vector3d>>& labels)
      : cam_(cam) {
    img_ = cv::Mat(cam.model.size, CV_8UC3, cv::Scalar(70, 110, 150));
    for (const auto& [payload, p_W] : labels) {
      cv::QRCodeEncoder::Params qp;
      qp.correction_level = cv::QRCodeEncoder::CORRECT_LEVEL_M;
      cv::Mat code;
      cv::QRCodeEncoder::create(qp)->encode(payload, code);
      cv::Mat symbol = code(cv::boundingRect(cv::Mat(code < 128))).clone(), label;
      cv::copyMakeBorder(symbol, label, 2, 2, 2, 2, cv::BORDER_CONSTANT, cv::Scalar(255));
      const cv::Rect at = label_rect(p_W);
      cv::resize(label, label, at.size(), 0, 0, cv::INTER_NEAREST);
      cv::Mat bgr;
      cv::cvtColor(label, bgr, cv::COLOR_GRAY2BGR);
      bgr.copyTo(img_(at));
    }
  }
  // where the label at p_W lies in the label camera's image (7 cm at f 2000 px)
  cv::Rect label_rect(const Vector3d& p_W) const {
    cv::Point2d c;
    REQUIRE(perception::project(cam_.model, cam_.X_WC, p_W, &c));
    const int side = cvRound(0.07 * 2000.0 / (cam_.X_WC.translation().z() - p_W.z()));
    return cv::Rect(cvRound(c.x) - side / 2, cvRound(c.y) - side / 2, side, side);
  }
  const std::string& camera() const { return cam_.name; }
  cv::Mat capture(const std::string& camera) override {
    if (camera == cam_.name) return img_.clone();
    return cv::Mat(480, 640, CV_8UC3, cv::Scalar(128, 128, 128));
  }

 private:
  perception::CalibratedCamera cam_;
  cv::Mat img_;
};

// The cell on an IdealArm with the top camera and a fixed label camera "label" (1280 x 960,
// f 2000 px, where the top camera is) reading 7 cm labels, as LabelRig draws them
struct LabelCell {
  control::Chain chain{ur5e(), "tool0"};
  control::ManualClock clock;
  control::IdealArm arm;
  perception::RigCalibration cal = top_camera();
  explicit LabelCell(const CellConfig& cfg, control::IdealArm::Options options = {})
      : arm(chain, cfg.q_home, clock, options) {
    perception::CalibratedCamera cam = cal.cameras[0];
    cam.name = "label";
    cam.model.size = {1280, 960};
    cam.model.K = cv::Matx33d(2000, 0, 639.5, 0, 2000, 479.5, 0, 0, 1);
    cal.cameras.push_back(cam);
  }
  const perception::CalibratedCamera& label_camera() const { return cal.cameras.back(); }
  // cfg with the label camera "label"
  CellResult run(CellConfig cfg, ScriptedPipeline& pipeline, CameraRig& rig, CellObserver* observer = nullptr) {
    cfg.label_camera = "label";
    perception::QrParams qp;
    qp.cameras = {"label"};
    qp.label_size = 0.07;
    const perception::QrPipeline qr(qp);
    Cell cell(cfg, ur5e(), "tool0", pipeline, qr, cal, arm, clock, rig);
    if (observer) cell.set_observer(observer);
    return cell.run();
  }
};

TEST_CASE("cell: an empty look taken ahead over a bin does not end the episode", "[cell]") {
  // the look taken while the first parcel is released sees nothing (the arm's shadow, say);
  // the cell looks again from home, finds the second parcel and sorts it
  const perception::ParcelDetection a = face(0.45, -0.2, 0.08), b = face(0.6, 0.1, 0.06);
  ScriptedPipeline pipeline([&](int call) {
    if (call == 0) return std::vector<perception::ParcelDetection>{a, b};
    if (call == 2) return std::vector<perception::ParcelDetection>{b};
    return std::vector<perception::ParcelDetection>{};
  });
  const Run r = run_cell(config(), pipeline);
  INFO(r.result.message);
  CHECK(r.result.stop_reason == "table_clear");
  REQUIRE(r.result.picks.size() == 2);
  CHECK(r.result.picks[1].p_W_target.z() == Approx(0.06));
  CHECK(r.result.picks[1].outcome == "sorted");
  CHECK(r.perceptions == 5);  // a, ahead (empty), home (b), ahead (empty), home (empty)
}

TEST_CASE("cell: a label read at the pick decides the bin, and with a reject bin it decodes during the grasp", "[cell]") {
  const perception::ParcelDetection target = face(0.6, 0.1, 0.12);
  const auto run = [&](bool reject_bin) {
    ScriptedPipeline pipeline([&](int call) {
      return call == 0 ? std::vector<perception::ParcelDetection>{target} : std::vector<perception::ParcelDetection>{};
    });
    CellConfig cfg = config();
    if (!reject_bin) cfg.bins.pop_back();
    LabelCell cell(cfg);
    LabelRig rig(cell.label_camera(), "BIN:2;ID:P0002", Vector3d(0.6, 0.1, 0.12));
    return cell.run(cfg, pipeline, rig);
  };
  const CellResult overlapped = run(true), waited = run(false);
  for (const CellResult* r : {&overlapped, &waited}) {
    INFO(r->message);
    REQUIRE(r->picks.size() == 1);
    CHECK(r->picks[0].label == "BIN:2;ID:P0002");
    CHECK(r->picks[0].bin == 2);
    CHECK(r->picks[0].outcome == "sorted");
    for (std::size_t i = 1; i < r->events.size(); ++i) CHECK(r->events[i].t >= r->events[i - 1].t - 1e-9);
  }
  const auto event = [](const CellResult& r, const std::string& kind) {
    for (const auto& e : r.events)
      if (e.kind == kind) return e;
    FAIL("no " << kind << " event");
    return CellEvent{};
  };
  // with a reject bin the grasp starts as the label frame is taken, and the decode's latency
  // is hidden behind the grasp and the lift; without one the arm waits for it
  const double latency = config().perception_latency;
  CHECK(event(overlapped, "grasp").t == Approx(event(overlapped, "read_label").t).margin(1e-6));
  CHECK_THAT(event(overlapped, "read_label").detail, Contains("decoded while the arm went on"));
  CHECK(event(overlapped, "read_label").duration == Approx(latency));
  CHECK(event(waited, "grasp").t >= event(waited, "read_label").t + latency - 1e-6);
  // (both charge the pick's perceive; only the one that waits charges the label)
  CHECK(waited.picks[0].perception_s == Approx(overlapped.picks[0].perception_s + latency).margin(1e-6));
  CHECK(overlapped.picks[0].t_released <= waited.picks[0].t_released - latency + 0.01);
}

// the label camera's frame shows the label only for its first capture (the parcel then tips
// it away)
class OnceLabelRig : public LabelRig {
 public:
  using LabelRig::LabelRig;
  cv::Mat capture(const std::string& camera) override {
    if (camera == "label" && labelled_++ > 0) return cv::Mat(960, 1280, CV_8UC3, cv::Scalar(70, 110, 150));
    return LabelRig::capture(camera);
  }

 private:
  int labelled_ = 0;
};

TEST_CASE("cell: a label read by a grasp that did not hold follows its parcel when the touch pushed it", "[cell]") {
  // the first grasp reads the label and does not seal; the parcel is then seen 6 cm away (2 cm lower),
  // its label facing away
  const auto run = [&](const std::function<std::vector<perception::ParcelDetection>(int)>& script, double follow) {
    ScriptedPipeline pipeline(script);
    CellConfig cfg = config();
    cfg.label_follow = follow;
    control::IdealArm::Options opt;
    opt.object_at_tool = false;
    LabelCell cell(cfg, opt);
    OnceLabelRig rig(cell.label_camera(), "BIN:2;ID:P0002", Vector3d(0.6, 0.1, 0.12));
    // (the grasps after the first one seal)
    struct Seal : CellObserver {
      control::IdealArm* arm = nullptr;
      void on_event(const CellEvent& e) override {
        if (e.kind == "retry") arm->set_object_at_tool(true);
      }
    } seal;
    seal.arm = &cell.arm;
    return cell.run(cfg, pipeline, rig, &seal);
  };
  SECTION("the parcel has left its place: the one nearby takes its label") {
    const auto moved = [](int call) {
      if (call == 0) return std::vector<perception::ParcelDetection>{face(0.6, 0.1, 0.12)};
      if (call == 1) return std::vector<perception::ParcelDetection>{face(0.64, 0.14, 0.1)};
      return std::vector<perception::ParcelDetection>{};
    };
    for (const double follow : {0.1, 0.0}) {
      const CellResult r = run(moved, follow);
      INFO("label_follow " << follow << ": " << r.message);
      REQUIRE(r.picks.size() == 2);
      CHECK(r.picks[0].outcome == "grasp_failed");
      CHECK(r.picks[0].label == "BIN:2;ID:P0002");
      CHECK(r.picks[1].outcome == "sorted");
      if (follow > 0) {
        CHECK(r.picks[1].label == "BIN:2;ID:P0002");
        CHECK(r.picks[1].bin == 2);
        bool remembered = false;
        for (const auto& e : r.events)
          remembered = remembered || (e.kind == "read_label" && e.detail.find("failed grasp 60 mm away, whose parcel has left") != std::string::npos);
        CHECK(remembered);
      } else {
        CHECK_FALSE(r.picks[1].label);
        CHECK(r.picks[1].bin == 4);
      }
    }
  }
  SECTION("the parcel moved, and another one lies nearer its old place: that one is not taken for it") {
    const auto two = [](int call) {
      // (the failed parcel 4 cm off its place, and a larger one 9 cm off, picked first)
      if (call == 1) return std::vector<perception::ParcelDetection>{face(0.6, 0.14, 0.12), face(0.6, 0.01, 0.12, 0.18, 0.12)};
      if (call == 0) return std::vector<perception::ParcelDetection>{face(0.6, 0.1, 0.12)};
      if (call == 2) return std::vector<perception::ParcelDetection>{face(0.6, 0.14, 0.12)};
      return std::vector<perception::ParcelDetection>{};
    };
    const CellResult r = run(two, 0.1);
    INFO(r.message);
    REQUIRE(r.picks.size() == 3);
    CHECK(r.picks[1].p_W_target.y() == Approx(0.01));
    CHECK_FALSE(r.picks[1].label);
    CHECK(r.picks[2].p_W_target.y() == Approx(0.14));
    CHECK(r.picks[2].label == "BIN:2;ID:P0002");
  }
  SECTION("the parcel is still where it was: a neighbour does not take its label") {
    const auto stayed = [](int call) {
      // a larger neighbour 8 cm away (picked first), and the parcel itself at its place
      if (call == 1) return std::vector<perception::ParcelDetection>{face(0.6, 0.1, 0.12), face(0.6, -0.01, 0.12, 0.18, 0.12)};
      if (call == 0) return std::vector<perception::ParcelDetection>{face(0.6, 0.1, 0.12)};
      if (call == 2) return std::vector<perception::ParcelDetection>{face(0.6, 0.1, 0.12)};
      return std::vector<perception::ParcelDetection>{};
    };
    const CellResult r = run(stayed, 0.1);
    INFO(r.message);
    REQUIRE(r.picks.size() == 3);
    CHECK(r.picks[1].p_W_target.y() == Approx(-0.01));
    CHECK_FALSE(r.picks[1].label);
    CHECK(r.picks[1].bin == 4);
    CHECK(r.picks[2].label == "BIN:2;ID:P0002");
    CHECK(r.picks[2].bin == 2);
  }
}

TEST_CASE("cell: a face that holds two labels is two parcels: the cup goes onto the label it sorts by", "[cell]") {
  // a 26 x 10 cm "face" at (0.6, 0.1), 12 cm up: two parcels side by side, their labels 4 cm
  // and 8 cm from its centre along its length
  const perception::ParcelDetection merged = face(0.6, 0.1, 0.12, 0.26, 0.1);
  const Vector3d near_label(0.56, 0.1, 0.12), far_label(0.68, 0.1, 0.12);
  const auto run = [&](bool split, Vector3d* p_W_cup) {
    ScriptedPipeline pipeline([&](int call) {
      return call == 0 ? std::vector<perception::ParcelDetection>{merged} : std::vector<perception::ParcelDetection>{};
    });
    CellConfig cfg = config();
    cfg.split_merged_faces = split;
    LabelCell cell(cfg);
    // the label camera's frame: one label on each of the two parcels
    LabelRig rig(cell.label_camera(), {{"BIN:2;ID:P0002", near_label}, {"BIN:1;ID:P0003", far_label}});
    // where the cup is when the tool reports its hold
    struct Cup : CellObserver {
      LabelCell* cell = nullptr;
      Eigen::Isometry3d X_TE = Eigen::Isometry3d::Identity();
      Vector3d* at = nullptr;
      void on_grasped(const PickRecord&) override {
        control::ChainData data(cell->chain);
        *at = (control::tip_pose(cell->chain, cell->arm.read().q, data) * X_TE).translation();
      }
    } cup;
    cup.cell = &cell;
    cup.X_TE = cfg.X_TE;
    cup.at = p_W_cup;
    return cell.run(cfg, pipeline, rig, &cup);
  };
  Vector3d cup_split = Vector3d::Zero(), cup_centre = Vector3d::Zero();
  const CellResult on = run(true, &cup_split), off = run(false, &cup_centre);
  for (const CellResult* r : {&on, &off}) {
    INFO(r->message);
    REQUIRE(r->picks.size() == 1);
    CHECK(r->picks[0].outcome == "sorted");
    // the label nearer the face's centre, either way
    CHECK(r->picks[0].label == "BIN:2;ID:P0002");
    for (std::size_t i = 1; i < r->events.size(); ++i) CHECK(r->events[i].t >= r->events[i - 1].t - 1e-9);
  }
  // split: the cup on that label (to the label's placement from its pose, a few mm); not: on
  // the face's centre, between the two parcels
  INFO("cup " << cup_split.transpose() << " / " << cup_centre.transpose());
  CHECK((cup_split - near_label).head<2>().norm() < 0.008);
  CHECK((cup_centre - merged.grasp.p_WO).head<2>().norm() < 0.003);
  bool planned = false;
  for (const auto& e : on.events)
    planned = planned || (e.kind == "plan" && e.detail.find("2 labels on the target") != std::string::npos &&
                          e.detail.find("onto BIN:2;ID:P0002's") != std::string::npos);
  CHECK(planned);
}

TEST_CASE("cell: a grasp that never holds is retried, its place skipped, and retried once more", "[cell]") {
  ScriptedPipeline pipeline([](int) { return std::vector<perception::ParcelDetection>{face(0.55, 0.0, 0.07)}; });
  control::IdealArm::Options opt;
  opt.object_at_tool = false;
  CellConfig cfg = config();
  cfg.max_attempts_per_parcel = 2;
  const Run r = run_cell(cfg, pipeline, opt);
  CHECK(r.result.stop_reason == "nothing_pickable");
  // two attempts, the place skipped; nothing else to pick, so a second round of two; then the
  // cap (2 x max_attempts_per_parcel) holds
  REQUIRE(r.result.picks.size() == 4);
  for (const auto& p : r.result.picks) {
    CHECK(p.outcome == "grasp_failed");
    CHECK_THAT(p.reason, Contains("no hold"));
  }
  for (int i = 0; i < 4; ++i) CHECK(r.result.picks[i].attempt == i + 1);
  CHECK(count(r.kinds, "retry") == 4);
  CHECK(count(r.kinds, "transfer") == 0);
}

TEST_CASE("cell: an unreachable parcel is skipped with the planner's reason", "[cell]") {
  // on a long table, 1.6 m from the base: beyond the UR5e's reach
  ScriptedPipeline pipeline([](int) { return std::vector<perception::ParcelDetection>{face(1.6, 0.0, 0.05)}; });
  CellConfig cfg = config();
  cfg.table_size = Eigen::Vector2d(3.0, 1.2);
  cfg.table_center = Eigen::Vector2d(1.0, 0.0);
  const Run r = run_cell(cfg, pipeline);
  CHECK(r.result.stop_reason == "nothing_pickable");
  REQUIRE(r.result.picks.size() == 1);
  CHECK(r.result.picks[0].outcome == "unreachable");
  CHECK_THAT(r.result.picks[0].reason, Contains("unreachable"));
  CHECK(count(r.kinds, "approach") == 0);  // nothing moved toward it
}

TEST_CASE("cell: a parcel whose bin is out of reach is retried as a failed grasp is, not without end", "[cell]") {
  // bin 3 stands 1.6 m behind the base, beyond the UR5e's reach; A names it, B names bin 1
  perception::ParcelDetection a = face(0.6, 0.1, 0.1), b = face(0.45, -0.2, 0.06);
  a.label = "BIN:3;ID:P0001";
  b.label = "BIN:1;ID:P0002";
  // A falls back where it lay each time; B is gone once released over bin 1
  bool b_sorted = false;
  ScriptedPipeline pipeline([&](int) {
    return b_sorted ? std::vector<perception::ParcelDetection>{a} : std::vector<perception::ParcelDetection>{a, b};
  });
  CellConfig cfg = config();
  cfg.bins.push_back({3, Vector3d(-1.6, 0.0, 0), Vector3d(0.4, 0.35, 0.15), false});
  const Run r = run_cell(cfg, pipeline, {}, [&](control::IdealArm&, const CellEvent& e) {
    if (e.kind == "release" && e.detail == "over bin 1") b_sorted = true;
  });
  INFO(r.result.message);
  // A: max_attempts_per_parcel at its place, B sorted, one more round of as many, then nothing
  // is left to pick (before, A was lifted, dropped back and picked again until the time budget:
  // a grasp whose bin cannot be reached counted as no attempt)
  int at_a = 0;
  for (const PickRecord& p : r.result.picks) {
    if (p.p_W_target.z() != Approx(0.1)) continue;
    ++at_a;
    CHECK(p.outcome == "unreachable");
    CHECK(p.bin == 3);
    CHECK(p.t_grasped >= 0);
    CHECK_THAT(p.reason, Contains("bin 3 unreachable"));
  }
  CHECK(at_a == 2 * cfg.max_attempts_per_parcel);
  CHECK(r.result.picks.size() == static_cast<std::size_t>(at_a + 1));
  CHECK(b_sorted);
  CHECK(r.result.stop_reason == "nothing_pickable");
  CHECK(count(r.kinds, "transfer") == 1);  // B's alone: A's bin has no drop to go to
}

TEST_CASE("cell: a bin out of reach at the transfer height takes the parcel from over its own rim", "[cell]") {
  // bin 1's rim, 0.5 m high, raises every transfer to about 0.59 m; bin 3 stands low, 0.6 m
  // or 0.75 m out, where the arm cannot hold the tool that high
  const double out = GENERATE(0.6, 0.75);
  perception::ParcelDetection a = face(0.45, -0.2, 0.06);
  a.label = "BIN:3;ID:P0001";
  ScriptedPipeline pipeline([&](int call) {
    return call < 1 ? std::vector<perception::ParcelDetection>{a} : std::vector<perception::ParcelDetection>{};
  });
  CellConfig cfg = config();
  cfg.bins[0].size.z() = 0.5;
  cfg.bins.push_back({3, Vector3d(-0.1, -out, 0), Vector3d(0.3, 0.3, 0.15), false});
  const control::Chain chain(ur5e(), "tool0");
  control::ChainData kin(chain);
  double z_release = -1.0;
  const Run r = run_cell(cfg, pipeline, {}, [&](control::IdealArm& arm, const CellEvent& e) {
    if (e.kind == "release")
      z_release = (cfg.X_WB * control::tip_pose(chain, arm.read().q, kin) * cfg.X_TE).translation().z();
  });
  INFO("bin 3 " << out << " m out, released at z " << z_release);
  REQUIRE(r.result.picks.size() == 1);
  CHECK(r.result.picks[0].outcome == "sorted");
  CHECK(r.result.picks[0].bin == 3);
  if (out < 0.7) {
    CHECK(z_release > 0.55);  // the transfer height
  } else {
    // over bin 3's rim (0.15 m) by the parcel's hang and the drop height
    CHECK(z_release < 0.35);
    CHECK(z_release > 0.15 + 0.06);
  }
}

TEST_CASE("cell: a parcel at the edge of the reach is picked from a nearer pre-grasp and lifted in toward the base",
          "[cell]") {
  // 0.85 m out the UR5e, tool down, cannot rise straight up from the face to the transfer
  // height; 0.9 m out it cannot hold the tool approach_distance (0.15 m) above the face either
  const double x = GENERATE(0.85, 0.9);
  ScriptedPipeline pipeline([&](int call) {
    return call == 0 ? std::vector<perception::ParcelDetection>{face(x, 0.1, 0.04)}
                     : std::vector<perception::ParcelDetection>{};
  });
  CellConfig cfg = config();
  cfg.table_size = Eigen::Vector2d(2.0, 1.2);
  cfg.table_center = Eigen::Vector2d(0.6, 0.0);
  const Run r = run_cell(cfg, pipeline);
  INFO("x " << x << ": " << r.result.message);
  REQUIRE(r.result.picks.size() == 1);
  INFO(r.result.picks[0].reason);
  CHECK(r.result.picks[0].outcome == "sorted");
}

TEST_CASE("cell: a face whose centre lies out of reach is picked off its centre, toward the base", "[cell]") {
  // 0.96 m out, 20 x 10 cm, its long side pointing at the base: the cup lands up to 7.5 cm
  // nearer (its rim 5 mm inside the outline); a 10 cm square there gives it 2.5 cm: too little
  const auto run = [](double length) {
    ScriptedPipeline pipeline([&](int call) {
      return call == 0 ? std::vector<perception::ParcelDetection>{face(0.96, 0.1, 0.04, length, 0.1)}
                       : std::vector<perception::ParcelDetection>{};
    });
    CellConfig cfg = config();
    cfg.table_size = Eigen::Vector2d(2.2, 1.2);
    cfg.table_center = Eigen::Vector2d(0.6, 0.0);
    return run_cell(cfg, pipeline);
  };
  const Run off = run(0.2);
  INFO(off.result.message);
  REQUIRE(off.result.picks.size() == 1);
  INFO(off.result.picks[0].reason);
  CHECK(off.result.picks[0].outcome == "sorted");
  bool said = false;
  for (const auto& e : off.result.events) said = said || (e.kind == "plan" && e.detail.find("off the face's centre") != std::string::npos);
  CHECK(said);
  // where the face leaves the cup no room to move, the parcel is left with the reason
  const Run square = run(0.1);
  REQUIRE(square.result.picks.size() == 1);
  CHECK(square.result.picks[0].outcome == "unreachable");
  CHECK_THAT(square.result.picks[0].reason, Contains("pre-grasp unreachable"));
}

TEST_CASE("cell: a driver fault stops the episode at once", "[cell]") {
  ScriptedPipeline pipeline([](int) { return std::vector<perception::ParcelDetection>{face(0.55, 0.0, 0.07)}; });
  const Run r = run_cell(config(), pipeline, {}, [](control::IdealArm& arm, const CellEvent& e) {
    if (e.kind == "grasp") arm.inject_fault("servo 3: overload");
  });
  CHECK(r.result.stop_reason == "driver_fault");
  CHECK_THAT(r.result.message, Contains("servo 3: overload"));
  CHECK(count(r.kinds, "lift") == 0);
  CHECK(r.result.picks.empty());
}

TEST_CASE("cell: the attempt budget ends an episode that cannot finish", "[cell]") {
  // a parcel that is always there again (the pipeline keeps seeing one) and always holds
  ScriptedPipeline pipeline([](int) { return std::vector<perception::ParcelDetection>{face(0.55, 0.0, 0.07)}; });
  CellConfig cfg = config();
  cfg.max_picks = 3;
  const Run r = run_cell(cfg, pipeline);
  CHECK(r.result.stop_reason == "attempt_budget");
  CHECK(r.result.picks.size() == 3);
}

TEST_CASE("cell: the fallback pipeline picks what the pipeline cannot, and keeps what it saw", "[cell]") {
  CellConfig cfg = config();
  // the pipeline sees one parcel off the table (nothing to pick); the fallback, on its first
  // call, a pickable one; then neither finds anything to pick
  ScriptedPipeline primary([](int) { return std::vector<perception::ParcelDetection>{face(1.5, 0.0, 0.05)}; });
  ScriptedPipeline fallback([](int call) {
    return call == 0 ? std::vector<perception::ParcelDetection>{face(0.6, 0.1, 0.06)}
                     : std::vector<perception::ParcelDetection>{};
  });
  const Run r = run_cell(cfg, primary, {}, {}, {}, &fallback);
  INFO(r.result.message);
  REQUIRE(r.result.picks.size() == 1);
  CHECK(r.result.picks[0].p_W_target.x() == Approx(0.6));
  CHECK(r.result.picks[0].outcome == "sorted");
  CHECK(fallback.calls() == 3);  // the pick, the look ahead over the bin, the look from home
  // the last look: the fallback found nothing, so the pipeline's parcel stands as what the
  // cameras saw (not "no parcel")
  CHECK(r.result.stop_reason == "table_clear");
  CHECK_THAT(r.result.message, Contains("no pickable parcel"));
  bool kept = false;
  for (const auto& e : r.result.events) kept = kept || (e.kind == "perceive" && e.detail.find("kept scripted's") != std::string::npos);
  CHECK(kept);
}

// label paper as `frame` sees it (find_unread_labels' blob, named for `camera`): a square of
// `edge` m about c_W with sides along e1 and e2
perception::UnreadLabel paper_seen(const perception::Frame& frame, const Vector3d& c_W, const Vector3d& e1,
                                   const Vector3d& e2, double edge, const std::string& camera) {
  perception::UnreadLabel u;
  u.camera = camera;
  for (const auto& d : {Eigen::Vector2d(-1, -1), Eigen::Vector2d(1, -1), Eigen::Vector2d(1, 1), Eigen::Vector2d(-1, 1)}) {
    cv::Point2d uv;
    REQUIRE(perception::project(frame.model, frame.X_WC, c_W + (d.x() * e1 + d.y() * e2) * edge / 2, &uv));
    u.outline_px.emplace_back(static_cast<float>(uv.x), static_cast<float>(uv.y));
  }
  cv::Point2d uv;
  REQUIRE(perception::project(frame.model, frame.X_WC, c_W, &uv));
  u.center_px = cv::Point2f(static_cast<float>(uv.x), static_cast<float>(uv.y));
  u.area_px = cv::contourArea(u.outline_px);
  return u;
}

TEST_CASE("cell: unread label paper counts for the face it lies on, by its area on that face", "[cell]") {
  // the top camera (500 px per m at 1 m) over a 16 x 10 cm face 12 cm up: a blob of paper
  // 3 x 3 cm around a point of the table, drawn where the camera sees it
  const perception::ParcelDetection target = face(0.6, 0.1, 0.12);
  perception::Frame frame;
  frame.camera = "top";
  frame.model = top_camera().cameras[0].model;
  frame.X_WC = top_camera().cameras[0].X_WC;
  const auto blob = [&](const Vector3d& c_W, double side, const std::string& camera = "top") {
    return paper_seen(frame, c_W, Vector3d::UnitX(), Vector3d::UnitY(), side, camera);
  };
  const double max_area = 1.5 * 0.05 * 0.05;
  // on the face: its area there (9 cm^2)
  CHECK(unread_label_on_face(target, {blob(Vector3d(0.63, 0.09, 0.12), 0.03)}, frame, max_area) ==
        Approx(9e-4).epsilon(0.01));
  // the largest of two on it
  CHECK(unread_label_on_face(target, {blob(Vector3d(0.57, 0.1, 0.12), 0.02), blob(Vector3d(0.64, 0.1, 0.12), 0.04)},
                             frame, max_area) == Approx(16e-4).epsilon(0.01));
  // beside it (a neighbour's label), from another camera, or larger than a label: none
  CHECK(unread_label_on_face(target, {blob(Vector3d(0.6, 0.17, 0.12), 0.03)}, frame, max_area) == 0.0);
  CHECK(unread_label_on_face(target, {blob(Vector3d(0.6, 0.1, 0.12), 0.03, "wrist")}, frame, max_area) == 0.0);
  CHECK(unread_label_on_face(target, {blob(Vector3d(0.6, 0.1, 0.12), 0.09)}, frame, max_area) == 0.0);
  CHECK(unread_label_on_face(target, {}, frame, max_area) == 0.0);
  SECTION("through a lens that distorts") {
    // the camera_noise scenario's distortion (k1 -0.05, k2 0.01), a face out toward the
    // image's corner, where the lens moves a point ~4 px: the blob is seen along the rays the
    // lens bent, and its area on the face comes out as drawn
    frame.model.dist = (cv::Mat_<double>(1, 5) << -0.05, 0.01, 0, 0, 0);
    const perception::ParcelDetection far = face(0.85, 0.45, 0.12);
    CHECK(unread_label_on_face(far, {blob(Vector3d(0.88, 0.44, 0.12), 0.03)}, frame, max_area) ==
          Approx(9e-4).epsilon(0.01));
    // and paper 4 mm beyond the face's far edge is not on it (the pinhole's rays, without the
    // lens, put it 8 mm nearer the image's centre: on the face)
    CHECK(unread_label_on_face(far, {blob(Vector3d(0.934, 0.44, 0.12), 0.008)}, frame, max_area) == 0.0);
    CHECK(unread_label_on_face(far, {blob(Vector3d(0.926, 0.44, 0.12), 0.008)}, frame, max_area) > 0.0);
  }
}

// LabelRig whose first `covered` captures of the label camera show the label at `p_W` with
// all but its left quarter under a neighbour's cardboard
class CoveredLabelRig : public LabelRig {
 public:
  CoveredLabelRig(const perception::CalibratedCamera& cam, const std::vector<std::pair<std::string, Vector3d>>& labels,
                  const Vector3d& p_W, int covered)
      : LabelRig(cam, labels), p_W_(p_W), covered_(covered) {}
  cv::Mat capture(const std::string& camera) override {
    cv::Mat img = LabelRig::capture(camera);
    if (camera != this->camera() || covered_ <= 0) return img;
    --covered_;
    const cv::Rect label = label_rect(p_W_);
    const int side = label.width;
    cv::rectangle(img, cv::Rect(label.x + side / 4, label.y - side / 2, 2 * side, 2 * side), cv::Scalar(60, 95, 130),
                  cv::FILLED);
    return img;
  }

 private:
  Vector3d p_W_;
  int covered_ = 0;
};

// What is left on the table, for a ScriptedPipeline: each parcel until the tool holds the one
// whose place a pick aimed at
struct TableLeft : CellObserver {
  std::vector<perception::ParcelDetection> left;
  explicit TableLeft(std::vector<perception::ParcelDetection> parcels) : left(std::move(parcels)) {}
  void on_grasped(const PickRecord& r) override {
    left.erase(std::remove_if(left.begin(), left.end(),
                              [&](const perception::ParcelDetection& d) {
                                return (d.grasp.p_WO - r.p_W_target).norm() < 1e-6;
                              }),
               left.end());
  }
};

TEST_CASE("cell: a target whose label paper shows but reads nothing waits for the rest, then is read", "[cell]") {
  // A (12 cm up, picked first) has its label under a neighbour for the first two label views;
  // B lies beside it. With the deferral A waits untouched, B goes, and A's label then reads;
  // without it A goes to the reject bin
  const perception::ParcelDetection a = face(0.6, 0.1, 0.12), b = face(0.55, -0.15, 0.06);
  const auto run = [&](bool defer, bool reject_bin) {
    TableLeft table({a, b});
    ScriptedPipeline pipeline([&](int) { return table.left; });
    CellConfig cfg = config();
    cfg.defer_unread_labels = defer;
    if (!reject_bin) cfg.bins.pop_back();
    LabelCell cell(cfg);
    CoveredLabelRig rig(cell.label_camera(), {{"BIN:2;ID:P0002", Vector3d(0.6, 0.1, 0.12)}, {"BIN:1;ID:P0003", Vector3d(0.55, -0.15, 0.06)}},
                        Vector3d(0.6, 0.1, 0.12), 2);
    return cell.run(cfg, pipeline, rig, &table);
  };
  for (const bool reject_bin : {true, false}) {
    INFO((reject_bin ? "with" : "without") << " a reject bin");
    const CellResult r = run(true, reject_bin);
    INFO(r.message);
    REQUIRE(r.picks.size() == 3);
    CHECK(r.picks[0].outcome == "deferred");
    CHECK(r.picks[0].p_W_target.y() == Approx(0.1));
    CHECK_THAT(r.picks[0].reason, Contains("label paper on it") && Contains("no label read"));
    CHECK(r.picks[0].t_grasped < 0);
    CHECK(r.picks[1].p_W_target.y() == Approx(-0.15));
    CHECK(r.picks[1].label == "BIN:1;ID:P0003");
    CHECK(r.picks[2].p_W_target.y() == Approx(0.1));
    CHECK(r.picks[2].label == "BIN:2;ID:P0002");
    CHECK(r.picks[2].bin == 2);
    CHECK(r.picks[2].outcome == "sorted");
    bool said = false;
    for (const auto& e : r.events)
      said = said || (e.kind == "read_label" && e.detail.find("label paper on it, not read") != std::string::npos);
    CHECK(said);
    for (std::size_t i = 1; i < r.events.size(); ++i) CHECK(r.events[i].t >= r.events[i - 1].t - 1e-9);
  }
  // without the deferral: A first, unread, to the reject bin; without one either, it is left
  const CellResult off = run(false, true);
  REQUIRE(off.picks.size() == 2);
  CHECK(off.picks[0].p_W_target.y() == Approx(0.1));
  CHECK_FALSE(off.picks[0].label);
  CHECK(off.picks[0].bin == 4);
  const CellResult left = run(false, false);
  REQUIRE_FALSE(left.picks.empty());
  CHECK(left.picks[0].outcome == "unreachable");
  CHECK_THAT(left.picks[0].reason, Contains("label unreadable"));
}

// LabelRig whose label at `p_W` is damaged: seen whole, its symbol's middle third scrambled
// (ink and paper swapped) and its top left finder gone
class DamagedLabelRig : public LabelRig {
 public:
  DamagedLabelRig(const perception::CalibratedCamera& cam, const std::string& payload, const Vector3d& p_W)
      : LabelRig(cam, payload, p_W), p_W_(p_W) {}
  cv::Mat capture(const std::string& camera) override {
    cv::Mat img = LabelRig::capture(camera);
    if (camera != this->camera()) return img;
    const cv::Rect label = label_rect(p_W_);
    const int side = label.width;
    cv::Mat middle = img(cv::Rect(label.x + side / 3, label.y + side / 8, side / 3, 3 * side / 4));
    cv::bitwise_not(middle, middle);
    img(cv::Rect(label.x + side / 10, label.y + side / 10, side / 4, side / 4)).setTo(cv::Scalar(255, 255, 255));
    return img;
  }

 private:
  Vector3d p_W_;
};

TEST_CASE("cell: a damaged label seen whole does not make its parcel wait", "[cell]") {
  const perception::ParcelDetection a = face(0.6, 0.1, 0.12);
  TableLeft table({a});
  ScriptedPipeline pipeline([&](int) { return table.left; });
  CellConfig cfg = config();
  cfg.defer_unread_labels = true;
  LabelCell cell(cfg);
  DamagedLabelRig rig(cell.label_camera(), "BIN:2;ID:P0002", Vector3d(0.6, 0.1, 0.12));
  const CellResult r = cell.run(cfg, pipeline, rig, &table);
  INFO(r.message);
  REQUIRE(r.picks.size() == 1);
  CHECK(r.picks[0].outcome == "sorted");
  CHECK_FALSE(r.picks[0].label);
  CHECK(r.picks[0].bin == 4);
  // (its paper was seen, whole)
  bool seen_whole = false;
  for (const auto& e : r.events)
    seen_whole = seen_whole || (e.kind == "read_label" && e.detail.find("label paper on it, not read") != std::string::npos);
  CHECK(seen_whole);
}

TEST_CASE("cell: a target whose label stays hidden waits once, then goes to the reject bin", "[cell]") {
  // the label is covered at every view and nothing else is on the table: one wait (which
  // gives the pick straight back), then the grasp
  const perception::ParcelDetection a = face(0.6, 0.1, 0.12);
  TableLeft table({a});
  ScriptedPipeline pipeline([&](int) { return table.left; });
  CellConfig cfg = config();
  cfg.defer_unread_labels = true;
  LabelCell cell(cfg);
  CoveredLabelRig rig(cell.label_camera(), {{"BIN:2;ID:P0002", Vector3d(0.6, 0.1, 0.12)}}, Vector3d(0.6, 0.1, 0.12), 100);
  const CellResult r = cell.run(cfg, pipeline, rig, &table);
  INFO(r.message);
  REQUIRE(r.picks.size() == 2);
  CHECK(r.picks[0].outcome == "deferred");
  CHECK(r.picks[1].outcome == "sorted");
  CHECK(r.picks[1].bin == 4);
  CHECK(r.stop_reason == "table_clear");
}

// the label the cell sorts a face by: the first of labels_on_face
std::optional<std::string> label_on_face(const perception::ParcelDetection& face,
                                         const std::vector<perception::LabelReading>& labels,
                                         const perception::Frame& frame, double label_margin = 0.01,
                                         const std::vector<perception::ParcelDetection>& others = {}) {
  const std::vector<LabelOnFace> on = labels_on_face(face, labels, frame, label_margin, others);
  if (on.empty()) return std::nullopt;
  return on.front().payload;
}

TEST_CASE("cell: a label counts for the face it lies on, never for a neighbour's", "[cell]") {
  // a 16 x 10 cm face at (0.6, 0.1), its top 12 cm up, seen by the top camera
  const perception::ParcelDetection target = face(0.6, 0.1, 0.12);
  perception::Frame frame;
  frame.camera = "top";
  frame.model = top_camera().cameras[0].model;
  frame.X_WC = top_camera().cameras[0].X_WC;
  const auto placed = [](const std::string& payload, const Vector3d& p_W, double tilt_rad = 0.0) {
    perception::LabelReading l;
    l.payload = payload;
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.linear() = Eigen::AngleAxisd(tilt_rad, Vector3d::UnitX()).toRotationMatrix();
    X.translation() = p_W;
    l.X_WL = X;
    return l;
  };
  // a symbol the reader could not place in W (its corners fit no square of the label's size):
  // its centre and corners as the frame sees a square of `side` m lying flat at p_W
  const auto unplaced = [&](const std::string& payload, const Vector3d& p_W, double side) {
    perception::LabelReading l;
    l.payload = payload;
    const auto px = [&](const Vector3d& q) {
      cv::Point2d uv;
      REQUIRE(perception::project(frame.model, frame.X_WC, q, &uv));
      return cv::Point2f(static_cast<float>(uv.x), static_cast<float>(uv.y));
    };
    l.center_px = px(p_W);
    const double sx[4] = {-1, 1, 1, -1}, sy[4] = {1, 1, -1, -1};
    for (int i = 0; i < 4; ++i) l.corners_px[i] = px(p_W + Vector3d(sx[i], sy[i], 0.0) * side / 2);
    return l;
  };
  SECTION("on the face, placed in W or not") {
    CHECK(label_on_face(target, {placed("A", Vector3d(0.64, 0.1, 0.121))}, frame) == "A");
    CHECK(label_on_face(target, {unplaced("B", Vector3d(0.57, 0.11, 0.12), 0.04)}, frame) == "B");
    // two on it (a misread face holding two parcels' labels): the one nearer its centre
    CHECK(label_on_face(target, {placed("far", Vector3d(0.67, 0.1, 0.12)), placed("near", Vector3d(0.61, 0.1, 0.12))},
                        frame) == "near");
  }
  SECTION("beside the face, below it, or tilted off its plane: not its label") {
    // 3 cm past its +y side, within 10 cm of its centre (a neighbour whose label shows while
    // the target's own faces down)
    CHECK_FALSE(label_on_face(target, {placed("beside", Vector3d(0.6, 0.18, 0.12))}, frame));
    // inside its outline but 4 cm below it
    CHECK_FALSE(label_on_face(target, {placed("below", Vector3d(0.6, 0.1, 0.08))}, frame));
    // on it but on a side face
    CHECK_FALSE(label_on_face(target, {placed("side", Vector3d(0.6, 0.1, 0.12), 1.2)}, frame));
    CHECK_FALSE(label_on_face(target, {}, frame));
  }
  SECTION("a symbol not placed in W counts only where all of it lies on the face") {
    // its centre 1.5 cm inside the +y side, but a 6 cm symbol reaches 1.5 cm past it: a lower
    // neighbour's label half under the target's edge (the default cell, seed 45, pick 1)
    CHECK_FALSE(label_on_face(target, {unplaced("half under", Vector3d(0.6, 0.135, 0.12), 0.06)}, frame));
    // the same symbol whole on the face, and one whose corners reach within the 1 cm margin
    CHECK(label_on_face(target, {unplaced("whole", Vector3d(0.6, 0.11, 0.12), 0.06)}, frame) == "whole");
    CHECK(label_on_face(target, {unplaced("edge", Vector3d(0.6, 0.125, 0.12), 0.06)}, frame) == "edge");
  }
  SECTION("a label on the face whose pose came out tilted, its mirror solution flat, is its label") {
    // the default cell, seed 17, pick 4: P0006's label 33 deg off its flat face, on its plane;
    // IPPE's other solution lies flat on the face
    perception::LabelReading mirrored = placed("mirror", Vector3d(0.56, 0.1, 0.118), 0.58);
    mirrored.X_WL_mirror = placed("", Vector3d(0.56, 0.1, 0.119), -0.03).X_WL;
    CHECK(label_on_face(target, {mirrored}, frame) == "mirror");
    // tilted with no mirror solution that fits, or a mirror tilted as well: not on the face
    CHECK_FALSE(label_on_face(target, {placed("tilted", Vector3d(0.56, 0.1, 0.118), 0.58)}, frame));
    perception::LabelReading steep = placed("steep", Vector3d(0.56, 0.1, 0.118), 0.9);
    steep.X_WL_mirror = placed("", Vector3d(0.56, 0.1, 0.118), -0.6).X_WL;
    CHECK_FALSE(label_on_face(target, {steep}, frame));
    // flat in its mirror pose, but outside the outline
    perception::LabelReading edge = placed("edge", Vector3d(0.6, 0.19, 0.12), 0.58);
    edge.X_WL_mirror = placed("", Vector3d(0.6, 0.19, 0.12)).X_WL;
    CHECK_FALSE(label_on_face(target, {edge}, frame));
  }
  SECTION("a wider margin takes a label the outline fell short of, unless it lies on another face") {
    // 3 cm past the +y side: within a 4 cm margin
    const perception::LabelReading beside = placed("beside", Vector3d(0.6, 0.18, 0.12));
    CHECK(label_on_face(target, {beside}, frame, 0.04) == "beside");
    // the neighbour it lies on was seen: its label, not the target's
    const perception::ParcelDetection neighbour = face(0.6, 0.225, 0.12);
    CHECK_FALSE(label_on_face(target, {beside}, frame, 0.04, {target, neighbour}));
    // a neighbour elsewhere does not matter, nor does the target itself among those seen
    CHECK(label_on_face(target, {beside}, frame, 0.04, {target, face(0.3, -0.2, 0.05)}) == "beside");
    // within the outline's own 1 cm, another face's overlap does not take it away
    const perception::LabelReading edge = placed("edge", Vector3d(0.6, 0.155, 0.12));
    CHECK(label_on_face(target, {edge}, frame, 0.04, {target, face(0.6, 0.21, 0.12)}) == "edge");
  }
}

// a face of l x w m centred at O, its frame turned by R (x along l, z its normal)
perception::ParcelDetection turned_face(const Vector3d& O, const Eigen::Matrix3d& R, double l, double w) {
  perception::ParcelDetection d;
  d.X_WP.linear() = R;
  d.X_WP.translation() = O;
  const double sx[4] = {-1, 1, 1, -1}, sy[4] = {-1, -1, 1, 1};
  for (int i = 0; i < 4; ++i) d.corners_W[i] = O + R * Vector3d(sx[i] * l / 2, sy[i] * w / 2, 0.0);
  d.size = Vector3d(l, w, 0.0);
  d.grasp.p_WO = O;
  d.grasp.normal_W = R.col(2);
  return d;
}

// a 16 x 10 cm face 12 cm up, leaning 45 deg about its long side (x): its -y edge is the
// upper one, and the side through that edge faces up as much as the face
perception::ParcelDetection leaning_face() {
  return turned_face(Vector3d(0.6, 0.1, 0.12), Eigen::AngleAxisd(-M_PI / 4, Vector3d::UnitX()).toRotationMatrix(),
                     0.16, 0.1);
}

TEST_CASE("cell: a tilted face's label may be on its parcel's upper side, never on a neighbour's face", "[cell]") {
  const perception::ParcelDetection target = leaning_face();
  const Eigen::Matrix3d R = target.X_WP.linear();
  const Vector3d O = target.X_WP.translation();
  const Vector3d n = R.col(2), a = -R.col(1);
  const UpperSide side = upper_side(target);
  CHECK(side.axis.isApprox(a, 1e-9));
  CHECK(side.half == Approx(0.05));
  CHECK(side.half_along == Approx(0.08));
  CHECK(side.edge_W.isApprox(O + 0.05 * a, 1e-9));
  // a label 4 cm from the edge on that side, its normal the side's
  const auto placed = [&](const std::string& payload, const Vector3d& p_W, const Vector3d& normal) {
    perception::LabelReading l;
    l.payload = payload;
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.linear() = Eigen::Quaterniond::FromTwoVectors(Vector3d::UnitZ(), normal).toRotationMatrix();
    X.translation() = p_W;
    l.X_WL = X;
    return l;
  };
  const Vector3d on_side = side.edge_W - 0.04 * n;
  const auto first = [](const std::vector<LabelOnFace>& on) {
    return on.empty() ? std::optional<std::string>() : std::optional<std::string>(on.front().payload);
  };
  SECTION("on the upper side, in its pose or its mirror pose") {
    CHECK(first(labels_on_upper_side(target, {placed("side", on_side, a)})) == "side");
    perception::LabelReading mirrored = placed("mirror", on_side, n);
    mirrored.X_WL_mirror = placed("", on_side, a).X_WL;
    CHECK(first(labels_on_upper_side(target, {mirrored})) == "mirror");
    // 2 cm short of the side's plane (the outline stopped short of the edge), 6 cm along it
    CHECK(first(labels_on_upper_side(target, {placed("short", on_side - 0.02 * a + 0.06 * Vector3d::UnitX(), a)})) ==
          "short");
  }
  SECTION("off the side: on the face's plane, in front of it, beyond the side's plane or past its ends") {
    CHECK(labels_on_upper_side(target, {placed("face", O, n)}).empty());
    CHECK(labels_on_upper_side(target, {placed("front", side.edge_W + 0.04 * n, a)}).empty());
    CHECK(labels_on_upper_side(target, {placed("beyond", on_side + 0.06 * a, a)}).empty());
    CHECK(labels_on_upper_side(target, {placed("past", on_side + 0.12 * Vector3d::UnitX(), a)}).empty());
    CHECK(labels_on_upper_side(target, {placed("deep", side.edge_W - 0.3 * n, a)}).empty());
    perception::LabelReading unplaced;
    unplaced.payload = "unplaced";
    CHECK(labels_on_upper_side(target, {unplaced}).empty());
  }
  SECTION("on another face seen: a neighbour's, unless that face is the upper side itself") {
    const perception::LabelReading l = placed("side", on_side, a);
    // a neighbour's level face through the label's place
    const perception::ParcelDetection neighbour = turned_face(on_side, Eigen::Matrix3d::Identity(), 0.1, 0.1);
    CHECK(labels_on_upper_side(target, {l}, {target, neighbour}).empty());
    // the side itself, seen as a face of its own
    Eigen::Matrix3d R_side;
    R_side.col(0) = Vector3d::UnitX();
    R_side.col(2) = a;
    R_side.col(1) = a.cross(Vector3d::UnitX());
    const perception::ParcelDetection upper = turned_face(side.edge_W - 0.05 * n, R_side, 0.16, 0.1);
    CHECK(first(labels_on_upper_side(target, {l}, {target, upper})) == "side");
  }
  SECTION("a round face has no upper side") {
    perception::ParcelDetection disc = target;
    disc.round = true;
    CHECK(labels_on_upper_side(disc, {placed("side", on_side, a)}).empty());
  }
}

TEST_CASE("cell: label paper a fixed camera sees on a tilted face's upper side counts by its area there", "[cell]") {
  // the leaning face, seen by the top camera (500 px per m at 1 m) from above its upper side;
  // blobs of paper drawn where the camera sees squares on a plane
  const perception::ParcelDetection target = leaning_face();
  const Eigen::Matrix3d R = target.X_WP.linear();
  const Vector3d O = target.X_WP.translation();
  const Vector3d n = R.col(2), a = -R.col(1);
  const UpperSide side = upper_side(target);
  perception::Frame frame;
  frame.camera = "top";
  frame.model = top_camera().cameras[0].model;
  frame.X_WC = top_camera().cameras[0].X_WC;
  const auto blob = [&](const Vector3d& c_W, const Vector3d& e1, const Vector3d& e2, double edge,
                        const std::string& camera = "top") { return paper_seen(frame, c_W, e1, e2, edge, camera); };
  const Vector3d along = Vector3d::UnitX(), on_side = side.edge_W - 0.04 * n;
  const double max_area = 1.5 * 0.05 * 0.05;
  // 3 x 3 cm of paper on the side, 4 cm in from the edge: its area on the side's plane
  CHECK(unread_label_on_upper_side(target, {blob(on_side, n, along, 0.03)}, frame, max_area) ==
        Approx(9e-4).epsilon(0.01));
  // the largest of two, one of them 6 cm along the edge
  CHECK(unread_label_on_upper_side(
            target, {blob(on_side, n, along, 0.02), blob(on_side + 0.06 * along, n, along, 0.04)}, frame, max_area) ==
        Approx(16e-4).epsilon(0.01));
  // on the face itself (the face's own label), past the side's end along the edge, deeper than
  // a parcel, from another camera, larger than a label: none
  CHECK(unread_label_on_upper_side(target, {blob(O, R.col(0), R.col(1), 0.03)}, frame, max_area) == 0.0);
  CHECK(unread_label_on_upper_side(target, {blob(on_side + 0.12 * along, n, along, 0.03)}, frame, max_area) == 0.0);
  CHECK(unread_label_on_upper_side(target, {blob(side.edge_W - 0.3 * n, n, along, 0.03)}, frame, max_area) == 0.0);
  CHECK(unread_label_on_upper_side(target, {blob(on_side, n, along, 0.03, "wrist")}, frame, max_area) == 0.0);
  CHECK(unread_label_on_upper_side(target, {blob(on_side, n, along, 0.09)}, frame, max_area) == 0.0);
  CHECK(unread_label_on_upper_side(target, {}, frame, max_area) == 0.0);
  // a neighbour's level face between the camera and the side: the paper is the neighbour's
  const Vector3d above = on_side + 0.1 * Vector3d::UnitZ();
  const perception::ParcelDetection neighbour = turned_face(above, Eigen::Matrix3d::Identity(), 0.1, 0.1);
  const perception::UnreadLabel on_neighbour = blob(above, Vector3d::UnitX(), Vector3d::UnitY(), 0.03);
  CHECK(unread_label_on_upper_side(target, {on_neighbour}, frame, max_area, {target, neighbour}) == 0.0);
  // the side itself, seen as a face of its own 2 cm off the side's plane through the face's
  // edge (the two are measured apart), does not hide it
  Eigen::Matrix3d R_side;
  R_side.col(0) = along;
  R_side.col(2) = a;
  R_side.col(1) = a.cross(along);
  const perception::ParcelDetection upper = turned_face(side.edge_W - 0.05 * n + 0.02 * a, R_side, 0.16, 0.1);
  CHECK(unread_label_on_upper_side(target, {blob(on_side, n, along, 0.03)}, frame, max_area, {target, upper}) ==
        Approx(9e-4).epsilon(0.01));
  // a camera on the far side of the side's plane sees none of it; nor has a round face a side
  perception::Frame behind = frame;
  behind.X_WC.translation() = Vector3d(0.6, 0.6, 0.3);
  behind.X_WC.linear() = Eigen::Quaterniond::FromTwoVectors(Vector3d::UnitZ(), (on_side - Vector3d(0.6, 0.6, 0.3)).normalized())
                             .toRotationMatrix();
  perception::UnreadLabel seen_behind = blob(on_side, n, along, 0.03);
  {
    cv::Point2d uv;
    REQUIRE(perception::project(behind.model, behind.X_WC, on_side, &uv));
    seen_behind.center_px = cv::Point2f(static_cast<float>(uv.x), static_cast<float>(uv.y));
  }
  CHECK((Vector3d(0.6, 0.6, 0.3) - side.edge_W).dot(a) < 0);
  CHECK(unread_label_on_upper_side(target, {seen_behind}, behind, max_area) == 0.0);
  perception::ParcelDetection disc = target;
  disc.round = true;
  CHECK(unread_label_on_upper_side(disc, {blob(on_side, n, along, 0.03)}, frame, max_area) == 0.0);
}

TEST_CASE("cell: pick order and the detections it refuses", "[cell]") {
  CellConfig cfg = config();
  perception::PerceptionResult r;
  r.parcels = {face(0.5, 0.0, 0.05),                // 0: low
               face(0.6, 0.1, 0.12),                // 1: highest
               face(0.7, -0.2, 0.05, 0.2, 0.15),    // 2: low but larger than 0
               face(0.5, 0.2, 0.10),                // 3: covered
               face(1.5, 0.0, 0.05),                // 4: off the table
               face(0.6, -0.3, 0.7),                // 5: far above any parcel (the arm?)
               face(0.4, -0.1, 0.06, 0.06, 0.03)};  // 6: too narrow for the cup
  r.parcels[3].fully_exposed = false;
  const std::vector<int> order = pick_order(r, cfg);
  CHECK(order == std::vector<int>{1, 2, 0, 3});
}

TEST_CASE("cell: the tool pose follows the face normal, and the jaw closes across the face", "[cell]") {
  perception::ParcelDetection d = face(0.5, 0.0, 0.05);
  const Vector3d n = Vector3d(0.2, 0.0, 1.0).normalized();
  d.grasp.normal_W = n;
  const Eigen::Isometry3d X = grasp_tool_pose(d, false, Vector3d::UnitX());
  CHECK((X.linear().col(2) + n).norm() < 1e-12);  // approach into the face
  CHECK(X.linear().col(0).dot(n) == Approx(0.0).margin(1e-12));
  CHECK(X.linear().col(0).x() > 0.9);  // as close to the hint as the face allows
  CHECK((X.linear().transpose() * X.linear() - Eigen::Matrix3d::Identity()).norm() < 1e-12);
  CHECK(X.linear().determinant() == Approx(1.0));
  // the normal given pointing down is taken toward the camera
  d.grasp.normal_W = -n;
  CHECK((grasp_tool_pose(d, false, Vector3d::UnitX()).linear().col(2) + n).norm() < 1e-12);
  // jaw: y from E to F (across the short side)
  d.grasp.normal_W = Vector3d::UnitZ();
  const Eigen::Isometry3d J = grasp_tool_pose(d, true, Vector3d::UnitX());
  CHECK(std::abs(J.linear().col(1).dot(Vector3d::UnitY())) == Approx(1.0));
  CHECK(J.translation().isApprox(d.grasp.p_WO));
}

TEST_CASE("cell: a jaw grasp straddles the parcel's side, opened only as wide as it needs", "[cell]") {
  const CellConfig cfg = jaw_config();
  ScriptedPipeline pipeline([](int call) {
    return call == 0 ? std::vector<perception::ParcelDetection>{face(0.6, 0.1, 0.1, 0.08, 0.04)}
                     : std::vector<perception::ParcelDetection>{};
  });
  const control::IdealArm::Options opt = jaw_arm();
  const control::Chain chain(ur5e(), "tool0");
  control::ChainData kin(chain);
  Eigen::Isometry3d X_WE_grasp = Eigen::Isometry3d::Identity();
  double jaw_on_approach = -1.0;
  const Run r = run_cell(cfg, pipeline, opt, [&](control::IdealArm& arm, const CellEvent& e) {
    if (e.kind == "approach") jaw_on_approach = arm.tool_state().jaw_position;
    if (e.kind == "grasp") X_WE_grasp = cfg.X_WB * control::tip_pose(chain, arm.read().q, kin) * cfg.X_TE;
  });
  REQUIRE(r.result.picks.size() == 1);
  CHECK(r.result.picks[0].outcome == "sorted");
  // no guarded touch: the jaw closes where the straight approach ends, halfway down the 10 cm
  // parcel, the fixed pad (0.02 along -y) 4 mm beside the face's side at y = 0.08 or 0.12
  CHECK(X_WE_grasp.translation().x() == Approx(0.6).margin(1e-3));
  CHECK(X_WE_grasp.translation().z() == Approx(0.05).margin(1e-3));
  const Vector3d y = X_WE_grasp.linear().col(1);
  CHECK(std::abs(y.y()) == Approx(1.0).margin(1e-3));
  const double fixed_pad_y = X_WE_grasp.translation().y() - 0.02 * y.y();
  CHECK(std::abs(fixed_pad_y - 0.1) == Approx(0.024).margin(1e-3));
  CHECK((fixed_pad_y - 0.1) * y.y() < 0);  // on the -y side of the parcel
  // opened to 40 + 2 x 8 mm = 56 mm of the 78 mm it has: 0.857 rad on the linear table
  CHECK(jaw_on_approach == Approx(1.2 * (0.056 - 0.001) / 0.077).margin(1e-3));
}

TEST_CASE("cell: parcels go into a bin side by side, square to its walls, from the corner nearest the robot", "[cell]") {
  const control::Chain chain(ur5e(), "tool0");
  control::ChainData kin(chain);
  struct Release {
    Vector3d p_W;       // the face's centre under the tool
    double yaw = 0.0;   // rad, W: the parcel's long side (along W x on the table)
    std::string to;     // the transfer's detail
  };
  // off: where along its long side the cup holds the first parcel (m from the face's centre)
  auto releases = [&](const CellConfig& cfg, double off = 0.0) {
    // two 16 x 10 cm parcels, 10 and 8 cm tall (labels unread: both to the reject bin 4)
    ScriptedPipeline pipeline([off](int call) {
      perception::ParcelDetection first = face(0.6, 0.1, 0.1);
      first.grasp.p_WO.x() += off;
      if (call == 0) return std::vector<perception::ParcelDetection>{first, face(0.6, -0.15, 0.08)};
      if (call == 1) return std::vector<perception::ParcelDetection>{face(0.6, -0.15, 0.08)};
      return std::vector<perception::ParcelDetection>{};
    });
    std::vector<Release> at;
    double yaw_grasp = 0.0;
    Vector3d p_EP = Vector3d::Zero();  // the face's centre in E, as held
    std::string to;
    run_cell(cfg, pipeline, {}, [&](control::IdealArm& arm, const CellEvent& e) {
      const Eigen::Isometry3d X_WE = cfg.X_WB * control::tip_pose(chain, arm.read().q, kin) * cfg.X_TE;
      const double yaw = std::atan2(X_WE.linear()(1, 0), X_WE.linear()(0, 0));
      if (e.kind == "grasp") {
        yaw_grasp = yaw;
        const Vector3d centre = at.empty() ? Vector3d(0.6, 0.1, 0.1) : Vector3d(0.6, -0.15, 0.08);
        p_EP = X_WE.inverse() * centre;
        p_EP.z() = 0;
      }
      if (e.kind == "transfer") to = e.detail;
      // the tool turned the parcel (long side along x at the grasp) by as much as it turned
      if (e.kind == "release") at.push_back({X_WE * p_EP, yaw - yaw_grasp, to});
    });
    return at;
  };
  // the reject bin: 40 x 35 cm at (-0.45, -0.4), walls 8 mm: inner x [-0.642, -0.258], y [-0.567, -0.233]
  CellConfig cfg = config();
  const std::vector<Release> two = releases(cfg);
  REQUIRE(two.size() == 2);
  // each footprint (with its 1 cm margin) 7 mm inside the walls, long side along x or y
  std::vector<Eigen::Vector2d> half;
  for (const Release& r : two) {
    INFO("released at " << r.p_W.transpose() << ", parcel yaw " << r.yaw);
    const double along = std::abs(std::cos(r.yaw)), across = std::abs(std::sin(r.yaw));
    CHECK(std::min(along, across) < 1e-3);
    half.push_back(along > across ? Eigen::Vector2d(0.09, 0.06) : Eigen::Vector2d(0.06, 0.09));
    CHECK(r.p_W.x() - half.back().x() >= -0.642 + 0.007 - 1e-3);
    CHECK(r.p_W.x() + half.back().x() <= -0.258 - 0.007 + 1e-3);
    CHECK(r.p_W.y() - half.back().y() >= -0.567 + 0.007 - 1e-3);
    CHECK(r.p_W.y() + half.back().y() <= -0.233 - 0.007 + 1e-3);
    CHECK_THAT(r.to, !Contains("full"));
  }
  // the first snug in the corner nearest the robot (-0.258, -0.233); the second beside it
  CHECK(two[0].p_W.x() + half[0].x() == Approx(-0.258 - 0.007).margin(1e-3));
  CHECK(two[0].p_W.y() + half[0].y() == Approx(-0.233 - 0.007).margin(1e-3));
  const Eigen::Vector2d apart = (two[0].p_W - two[1].p_W).head<2>().cwiseAbs();
  CHECK((apart.x() >= half[0].x() + half[1].x() - 0.02 - 1e-3 || apart.y() >= half[0].y() + half[1].y() - 0.02 - 1e-3));
  // held 3 cm off its centre, the first still lies snug in the corner
  const std::vector<Release> held_off = releases(cfg, 0.03);
  REQUIRE(held_off.size() == 2);
  {
    const double along = std::abs(std::cos(held_off[0].yaw)), across = std::abs(std::sin(held_off[0].yaw));
    const Eigen::Vector2d h = along > across ? Eigen::Vector2d(0.09, 0.06) : Eigen::Vector2d(0.06, 0.09);
    CHECK(held_off[0].p_W.x() + h.x() == Approx(-0.258 - 0.007).margin(1e-3));
    CHECK(held_off[0].p_W.y() + h.y() == Approx(-0.233 - 0.007).margin(1e-3));
  }
  // a 22 x 22 cm bin holds one on its floor: the second goes on it, and the transfer says the
  // bin is full (10 + 8 cm over 15 cm walls)
  cfg.bins[2].size = Vector3d(0.22, 0.22, 0.15);
  const std::vector<Release> small = releases(cfg);
  REQUIRE(small.size() == 2);
  CHECK_THAT(small[0].to, !Contains("full"));
  CHECK_THAT(small[1].to, Contains("bin 4 is full: the parcel may stand up to 30 mm above its rim"));
}

TEST_CASE("cell: episode transfer_radius turns the transfer inside the ring of bins", "[cell]") {
  // the closest the tool comes to the base between the lift and the bin (a parcel 61 cm out)
  auto closest_in_transfer = [](double transfer_radius) {
    CellConfig cfg = config();
    cfg.transfer_radius = transfer_radius;
    // the reject bin moved out so that its corner nearest the robot, where the parcel goes, is
    // 60 cm out too
    cfg.bins[2].p_W = Vector3d(-0.6, -0.45, 0);
    ScriptedPipeline pipeline([](int call) {
      return call == 0 ? std::vector<perception::ParcelDetection>{face(0.6, 0.1, 0.1)}
                       : std::vector<perception::ParcelDetection>{};
    });
    double closest = 1e9;
    const Run r = run_cell_tracking_transfer(cfg, pipeline, [&](const Vector3d& p) {
      closest = std::min(closest, p.head<2>().norm());
    });
    REQUIRE(r.result.picks.size() == 1);
    CHECK(r.result.picks[0].outcome == "sorted");
    return closest;
  };
  // round at about the pick's radius (the joint-space spline cuts in a little), or in to 45 cm
  // first (and, between the joint-space knots, somewhat farther in)
  CHECK(closest_in_transfer(0.0) > 0.48);
  CHECK(closest_in_transfer(0.45) < 0.45 + 0.005);
}

TEST_CASE("cell: a transfer keeps the hanging parcel above the bins' rims", "[cell]") {
  // a parcel 20 cm tall hangs 20 cm under the cup: at the 30 cm clearance alone it would pass
  // 5 cm into the 15 cm walls of the bins on its way to the reject bin behind the robot
  CellConfig cfg = config();
  ScriptedPipeline pipeline([](int call) {
    return call == 0 ? std::vector<perception::ParcelDetection>{face(0.5, 0.3, 0.2, 0.12, 0.1)}
                     : std::vector<perception::ParcelDetection>{};
  });
  double lowest_over_a_bin = 1e9;  // the parcel's bottom, over any bin's footprint
  const Run r = run_cell_tracking_transfer(cfg, pipeline, [&](const Vector3d& p) {
    for (const BinPlace& b : cfg.bins) {
      const Vector3d d = (p - b.p_W).cwiseAbs();
      if (d.x() < b.size.x() / 2 + 0.08 && d.y() < b.size.y() / 2 + 0.08)
        lowest_over_a_bin = std::min(lowest_over_a_bin, p.z() - 0.2);
    }
  });
  REQUIRE(r.result.picks.size() == 1);
  CHECK(r.result.picks[0].outcome == "sorted");
  CHECK(r.result.picks[0].bin == 4);
  INFO("the parcel's bottom came within " << lowest_over_a_bin - 0.15 << " m of the rims");
  CHECK(lowest_over_a_bin < 1e9);  // it passed over a bin (its own, at least)
  CHECK(lowest_over_a_bin > 0.15 + 0.01);
}

TEST_CASE("cell: a parcel on its side, too narrow for the cup, is pushed over and then picked", "[cell]") {
  // A: 16 x 4 cm face, 9 cm over the table (on its side), at y = 0.1; its short side along y
  const perception::ParcelDetection a = face(0.6, 0.1, 0.09, 0.16, 0.04);
  const control::Chain chain(ur5e(), "tool0");
  control::ChainData kin(chain);
  struct Seen {
    std::vector<std::string> topples, skips;
    double lowest = 1e9;                   // m, the tool point's lowest z before the first pick
    std::vector<Vector3d> low;             // the tool point while it was below A's face
    Run run;
  };
  auto run = [&](const CellConfig& cfg, std::vector<perception::ParcelDetection> first,
                 std::vector<perception::ParcelDetection> then, std::vector<perception::ParcelDetection> third = {}) {
    // (the scene stays as `third` shows it from the third look on)
    ScriptedPipeline pipeline([=](int call) {
      if (call == 0) return first;
      if (call == 1) return then;
      return third;
    });
    Seen seen;
    bool picking = false;
    seen.run = run_cell(
        cfg, pipeline, {},
        [&](control::IdealArm&, const CellEvent& e) {
          if (e.kind == "topple") seen.topples.push_back(e.detail);
          if (e.kind == "skip") seen.skips.push_back(e.detail);
          if (e.kind == "plan") picking = true;
        },
        [&](const control::ArmCommand& c) {
          if (picking) return;
          const Vector3d p = (cfg.X_WB * control::tip_pose(chain, c.q, kin) * cfg.X_TE).translation();
          seen.lowest = std::min(seen.lowest, p.z());
          if (p.z() < 0.09) seen.low.push_back(p);
        });
    return seen;
  };

  SECTION("toward the robot, where it has room: down beside it, pushed at 3/4 of its height") {
    // after the push it lies on its 16 x 9 cm side, 4 cm high, nearer the robot
    const Seen s = run(config(), {a}, {face(0.6, 0.04, 0.04, 0.16, 0.09)});
    REQUIRE(s.topples.size() == 1);
    CHECK_THAT(s.topples[0], Contains("40 mm wide, too narrow for the cup") && Contains("pushed over toward the robot"));
    CHECK(s.lowest == Approx(0.0675).margin(1e-3));
    REQUIRE_FALSE(s.low.empty());
    // it comes down on the far side of the face from the robot: 2 cm + the tool's 2.5 cm +
    // 1.5 cm out from the face's centre, and never over the face; then it pushes toward y = 0
    // (the push: the tool at its lowest)
    double first_y = 1e9, last_y = 1e9;
    bool pushed = false;
    for (const Vector3d& p : s.low) {
      CHECK(std::abs(p.x() - 0.6) < 1e-3);
      const bool at_push = p.z() < 0.0675 + 1e-3;
      if (at_push && !pushed) first_y = p.y();
      if (at_push) last_y = p.y();
      pushed = pushed || at_push;
      if (!pushed) CHECK(p.y() >= 0.1 + 0.02 + 0.025 - 1e-3);
    }
    CHECK(first_y == Approx(0.1 + 0.06).margin(1e-3));
    // the centre of mass passes the far edge when the pushed point has moved 31 mm: it goes
    // 1.5 cm + 1.5 x that + 1 cm
    CHECK(first_y - last_y == Approx(0.015 + 1.5 * 0.0309 + 0.01).margin(1e-3));
    // then the face it shows is picked
    REQUIRE(s.run.result.picks.size() == 1);
    CHECK(s.run.result.picks[0].outcome == "sorted");
    CHECK(s.run.result.stop_reason == "table_clear");
  }

  SECTION("away from the robot where it would fall onto another parcel; one too flat to show a wider side is left") {
    // B: 16 x 4 cm, only 3 cm high (on its side it would be no wider), between A and the robot
    const perception::ParcelDetection b = face(0.6, -0.03, 0.03, 0.16, 0.04);
    const Seen s = run(config(), {a, b}, {b}, {b});
    REQUIRE(s.skips.size() == 1);
    CHECK_THAT(s.skips[0], Contains("(600, -30, 30) mm") && Contains("cannot be pushed over") &&
                               Contains("on its side it would show no face the cup fits"));
    REQUIRE(s.topples.size() == 1);
    CHECK_THAT(s.topples[0], Contains("(600, 100, 90) mm") && Contains("pushed over away from the robot"));
    REQUIRE_FALSE(s.low.empty());
    CHECK(s.low.front().y() == Approx(0.1 - 0.06).margin(1e-3));
    CHECK(s.low.back().y() > s.low.front().y());
    // B, which cannot be pushed over, is not tried again: nothing more to do, and the table is
    // not clear
    CHECK(s.run.result.picks.empty());
    CHECK(s.run.result.stop_reason == "nothing_pickable");
    CHECK_THAT(s.run.result.message, Contains("1 face(s) on the table too narrow") && Contains("pushed over twice"));
  }

  SECTION("one that slid instead of turning over is pushed once more where it went, higher, and then left") {
    // the push (7.1 cm toward the robot, 1.5 cm of it before the tool meets the parcel) slid it
    // 5.6 cm along -y, still on its side; the second, 1 cm below its top edge (7.9 cm), 6.4 cm more
    const Seen s = run(config(), {a}, {face(0.6, 0.1 - 0.056, 0.09, 0.16, 0.04)},
                       {face(0.6, 0.1 - 0.056 - 0.064, 0.09, 0.16, 0.04)});
    REQUIRE(s.topples.size() == 2);
    CHECK_THAT(s.topples[0], Contains("(71 mm)") && !Contains("second push"));
    CHECK_THAT(s.topples[1], Contains("(600, 44, 90) mm") && Contains("(79 mm); its second push, 1 cm below its top edge"));
    // (the fourth look sees it again where the third did, before the cell stops for it)
    CHECK(s.run.perceptions == 4);
    CHECK(s.run.result.stop_reason == "nothing_pickable");
  }

  SECTION("off: such a parcel is left on the table") {
    CellConfig cfg = config();
    cfg.topple_narrow = false;
    const Seen s = run(cfg, {a}, {a}, {a});
    CHECK(s.topples.empty());
    CHECK(s.run.perceptions == 2);  // the second sees it again
    CHECK(s.lowest > 0.09);
    CHECK(s.run.result.stop_reason == "nothing_pickable");
    CHECK_THAT(s.run.result.message, Contains("too narrow for the tool") && Contains("topple_narrow"));
  }
}

TEST_CASE("cell: a face left on the table in one look only is no reason to stop for it", "[cell]") {
  // camera_noise's last look: the table empty but for a small face that the tool cannot take,
  // a blob of SGBM mismatches in the noise. The cell stops for faces left only when a second
  // look sees them again within 2 cm.
  CellConfig cfg = config();
  cfg.topple_narrow = false;
  const perception::ParcelDetection blob = face(0.9, -0.08, 0.04, 0.056, 0.038);
  const auto looks = [&](std::vector<perception::ParcelDetection> second) {
    ScriptedPipeline pipeline([=](int call) {
      return call == 0 ? std::vector<perception::ParcelDetection>{blob} : second;
    });
    return run_cell(cfg, pipeline);
  };
  SECTION("gone in the second look: the table is clear") {
    const Run r = looks({});
    CHECK(r.perceptions == 2);
    CHECK(r.result.stop_reason == "table_clear");
    CHECK_THAT(r.result.message, Contains("(900, -80, 40) mm was in one of two looks only"));
  }
  SECTION("somewhere else in the second: neither is a parcel") {
    const Run r = looks({face(0.7, 0.1, 0.04, 0.05, 0.03)});
    CHECK(r.perceptions == 2);
    CHECK(r.result.stop_reason == "table_clear");
    CHECK_THAT(r.result.message, Contains("(700, 100, 40) mm was in one of two looks only"));
  }
  SECTION("a push between the two looks: the look after it is the first") {
    // the first look sees A, which cannot be pushed over (too flat to show a wider side); the
    // second C too, which is pushed, and the push knocks A 6 cm along; the looks after see A
    // there. The look before the push confirms nothing: A is left where the last two saw it
    CellConfig pushing = config();
    const perception::ParcelDetection a = face(0.6, -0.03, 0.03, 0.16, 0.04), c = face(0.6, 0.1, 0.09, 0.16, 0.04);
    const perception::ParcelDetection knocked = face(0.6, -0.09, 0.03, 0.16, 0.04);
    ScriptedPipeline pipeline([=](int call) {
      if (call == 0) return std::vector<perception::ParcelDetection>{a};
      if (call == 1) return std::vector<perception::ParcelDetection>{a, c};
      return std::vector<perception::ParcelDetection>{knocked};
    });
    std::vector<std::string> topples;
    const Run r = run_cell(pushing, pipeline, {}, [&](control::IdealArm&, const CellEvent& e) {
      if (e.kind == "topple") topples.push_back(e.detail);
    });
    CHECK(topples.size() == 1);
    CHECK(r.perceptions == 4);
    CHECK(r.result.stop_reason == "nothing_pickable");
  }
  SECTION("seen again, a centimetre off: it is left on the table") {
    const Run r = looks({face(0.9, -0.07, 0.04, 0.056, 0.038)});
    CHECK(r.perceptions == 2);
    CHECK(r.result.stop_reason == "nothing_pickable");
    CHECK_THAT(r.result.message, Contains("1 face(s) on the table too narrow"));
  }
}

TEST_CASE("cell: transfers rise over a bin as its pile may rise over the rim", "[cell]") {
  // six parcels 16 x 10 x 12 cm, all to bin 1 (15 cm walls, 0.13 m^2 of floor): from the
  // fifth on, their volume at a third's fill piles higher than the rim
  CellConfig cfg = config();
  ScriptedPipeline pipeline([](int call) {
    std::vector<perception::ParcelDetection> v;
    if (call < 6) {
      v.push_back(face(0.5, 0.1, 0.12));
      v.back().label = "BIN:1";
    }
    return v;
  });
  std::vector<double> top;  // the highest tool point of each transfer
  const control::Chain chain(ur5e(), "tool0");
  control::ChainData kin(chain);
  bool in_transfer = false;
  const Run r = run_cell(
      cfg, pipeline, {},
      [&](control::IdealArm&, const CellEvent& e) {
        if (e.kind == "lift") {
          in_transfer = true;
          top.push_back(-1e9);
        }
        if (e.kind == "transfer") in_transfer = false;
      },
      [&](const control::ArmCommand& c) {
        if (in_transfer)
          top.back() = std::max(top.back(), (cfg.X_WB * control::tip_pose(chain, c.q, kin) * cfg.X_TE).translation().z());
      });
  REQUIRE(r.result.picks.size() == 6);
  for (const auto& pick : r.result.picks) CHECK(pick.bin == 1);
  REQUIRE(top.size() == 6);
  // the first four clear the rim as the first does; then each rises by the pile's growth
  for (int k = 1; k < 4; ++k) CHECK(top[k] == Approx(top[0]).margin(0.005));
  CHECK(top[4] > top[0] + 0.01);
  CHECK(top[5] > top[4] + 0.02);
}

// Two labelled parcels, 0.6 m out on either side of the base (the first sorted to bin 1, the
// second to bin 2), and a third, 10 x 10 cm and `post_z` tall at (x, y), seen as covered (so
// taken last). Returns the episode, and how many arm commands put a link or the tool inside
// that third parcel while the arm went to the second one and took it (from the second plan to
// the end of its lift).
struct PostRun {
  Run run;
  int hits = 0;
};
PostRun run_past_post(double x, double y, double post_z, double clearance) {
  const control::Chain chain(ur5e(), "tool0");
  perception::ParcelDetection first = face(0.6, 0.35, 0.1), second = face(0.6, -0.35, 0.1);
  first.label = "BIN:1;ID:P0001";
  second.label = "BIN:2;ID:P0002";
  perception::ParcelDetection post = face(x, y, post_z, 0.1, 0.1);
  post.fully_exposed = false;
  CellConfig cfg = config();
  cfg.self_capsules = control::arm_capsules(chain, "ur5e");
  cfg.scene_clearance = clearance;
  // what is still on the table (each parcel gone once lifted)
  bool first_gone = false, second_gone = false, post_gone = false;
  ScriptedPipeline pipeline([&](int) {
    std::vector<perception::ParcelDetection> v;
    if (!first_gone) v.push_back(first);
    if (!second_gone) v.push_back(second);
    if (!post_gone) v.push_back(post);
    return v;
  });
  std::vector<control::LinkCapsule> capsules = cfg.self_capsules;
  capsules.push_back({"tool", chain.dof() - 1, chain.X_LT().translation(), chain.X_LT() * cfg.X_TE.translation(), 0.02});
  control::Box box;
  box.X_BO.translation() = Vector3d(x, y, post_z / 2);
  box.half_size = Vector3d(0.05, 0.05, post_z / 2);
  control::CollisionChecker check(chain, capsules, {box});
  control::CollisionOptions outside;
  outside.self_collision = false;
  PostRun out;
  int plans = 0, lifts = 0;
  std::string last_plan;
  out.run = run_cell(
      cfg, pipeline, {},
      [&](control::IdealArm&, const CellEvent& e) {
        if (e.kind == "plan") {
          ++plans;
          last_plan = e.detail;
        }
        if (e.kind == "lift") {
          ++lifts;
          // (the next look may come before the release: the parcel is off the table now)
          bool& gone = last_plan.find("(600, 350,") != std::string::npos    ? first_gone
                       : last_plan.find("(600, -350,") != std::string::npos ? second_gone
                                                                            : post_gone;
          gone = true;
        }
      },
      [&](const control::ArmCommand& c) {
        if (plans == 2 && lifts < 2 && check.check(c.q, outside).colliding) ++out.hits;
      });
  return out;
}

TEST_CASE("cell: the move to a pick goes round the other parcels seen, by a via point where a joint move would not",
          "[cell]") {
  // the post 30 cm tall at (0.65, -0.1): on its way from bin 1 to the second parcel, the arm
  // passes through it (the direct joint move to the pre-grasp)
  const PostRun unchecked = run_past_post(0.65, -0.1, 0.3, -1.0);
  CHECK(unchecked.hits > 0);
  const PostRun checked = run_past_post(0.65, -0.1, 0.3, 0.01);
  CHECK(checked.hits == 0);
  INFO(checked.run.result.message);
  REQUIRE(checked.run.result.picks.size() >= 2);
  CHECK(checked.run.result.picks[1].outcome == "sorted");
  bool via = false;
  for (const auto& e : checked.run.result.events)
    via = via || (e.kind == "approach" && e.detail.find("by a via point over the pick (a joint move would sweep the arm "
                                                        "through the parcel at (650, -100, 300) mm)") != std::string::npos);
  CHECK(via);
}

TEST_CASE("cell: a pick whose every move would sweep the arm through a parcel seen waits until it is gone", "[cell]") {
  // the post 25 cm tall beside the base, at (0.25, 0): every move to the second parcel sweeps
  // the upper arm through it, by a via point too; the post is taken, then the second parcel
  const PostRun unchecked = run_past_post(0.25, 0.0, 0.25, -1.0);
  CHECK(unchecked.hits > 0);
  const PostRun checked = run_past_post(0.25, 0.0, 0.25, 0.01);
  const auto& picks = checked.run.result.picks;
  INFO(checked.run.result.message);
  REQUIRE(picks.size() == 4);
  CHECK(picks[1].outcome == "unreachable");
  CHECK_THAT(picks[1].reason, Contains("the move to the pick would sweep the arm through the parcel at (250, 0, 250) mm") &&
                                  Contains("upper_arm_link"));
  CHECK(std::abs(picks[2].p_W_target.x() - 0.25) < 1e-6);  // the post
  CHECK(std::abs(picks[3].p_W_target.y() + 0.35) < 1e-6);  // then the second parcel
  CHECK(picks[3].outcome == "sorted");
  CHECK(checked.run.result.stop_reason == "table_clear");
  // a post 60 cm tall is never taken (no parcel is that tall): once nothing else is left, the
  // second parcel is taken without the check, rather than left
  const PostRun waived = run_past_post(0.25, 0.0, 0.6, 0.01);
  int sorted = 0;
  for (const auto& p : waived.run.result.picks) sorted += p.outcome == "sorted";
  CHECK(sorted == 2);
  bool said = false;
  for (const auto& e : waived.run.result.events)
    said = said || (e.kind == "plan" && e.detail.find("not checked against the other parcels") != std::string::npos);
  CHECK(said);
}

TEST_CASE("cell: an approach that would bring the arm down through a neighbour is not taken", "[cell]") {
  // the target 10 cm tall, two parcels 30 cm tall (seen as covered: taken later) 3 cm off
  // either end of it in x: coming down to it, whichever way the tool turns, the forearm passes
  // through the one nearer the base
  const control::Chain chain(ur5e(), "tool0");
  auto run = [&](double clearance) {
    std::vector<perception::ParcelDetection> v{face(0.6, 0.1, 0.1)};
    for (const double dx : {-0.16, 0.16}) {
      v.push_back(face(0.6 + dx, 0.1, 0.3, 0.1, 0.2));
      v.back().fully_exposed = false;
    }
    ScriptedPipeline pipeline([&](int call) { return call == 0 ? v : std::vector<perception::ParcelDetection>{}; });
    CellConfig cfg = config();
    cfg.self_capsules = control::arm_capsules(chain, "ur5e");
    cfg.scene_clearance = clearance;
    return run_cell(cfg, pipeline);
  };
  const Run unchecked = run(-1.0);
  REQUIRE_FALSE(unchecked.result.picks.empty());
  CHECK(unchecked.result.picks[0].outcome == "sorted");
  const Run checked = run(0.01);
  REQUIRE_FALSE(checked.result.picks.empty());
  INFO(checked.result.picks[0].reason);
  CHECK(checked.result.picks[0].outcome == "unreachable");
  CHECK_THAT(checked.result.picks[0].reason,
             Contains("the approach would sweep the arm through the parcel at (440, 100, 300) mm (forearm_link)"));
}

TEST_CASE("cell: a pick that would fold the arm onto itself is skipped, naming the links, or taken off the centre",
          "[cell]") {
  // a face 35 cm from the base, tilted 34 deg toward it: the cup comes from the base's side and
  // the forearm folds back onto the shoulder (in MuJoCo the arm stalls there, and its servos'
  // effort reads as a push on the face)
  const auto tilted = [](double length) {
    perception::ParcelDetection d = face(0.35, -0.022, 0.15, length, 0.12);
    d.grasp.normal_W = Vector3d(-std::sin(0.6), 0, std::cos(0.6));
    return d;
  };
  auto first_pick = [&](const perception::ParcelDetection& d, bool self_check, std::string* plan_detail = nullptr) {
    CellConfig cfg = config();
    if (self_check) cfg.self_capsules = control::arm_capsules(control::Chain(ur5e(), "tool0"), "ur5e");
    ScriptedPipeline pipeline([&](int call) {
      return call == 0 ? std::vector<perception::ParcelDetection>{d} : std::vector<perception::ParcelDetection>{};
    });
    const Run r = run_cell(cfg, pipeline);
    REQUIRE_FALSE(r.result.picks.empty());
    for (const auto& e : r.result.events)
      if (plan_detail && e.kind == "plan" && plan_detail->empty()) *plan_detail = e.detail;
    return r.result.picks.front();
  };
  SECTION("6 cm along the base's direction: no room for the cup off its centre") {
    const PickRecord checked = first_pick(tilted(0.06), true);
    INFO(checked.reason);
    CHECK(checked.outcome == "unreachable");
    CHECK(checked.reason.find("into itself") != std::string::npos);
    CHECK(checked.reason.find("forearm_link") != std::string::npos);
    // without the capsules the same pick is planned and run (the ideal arm passes through itself)
    CHECK(first_pick(tilted(0.06), false).outcome == "sorted");
  }
  SECTION("8 cm: the cup goes off the centre, away from the base, where the arm clears itself") {
    std::string plan_detail;
    const PickRecord moved = first_pick(tilted(0.08), true, &plan_detail);
    INFO(moved.reason << " / " << plan_detail);
    CHECK(moved.outcome == "sorted");
    // (halfway to where the cup's rim meets the outline, 4 cm - 2.5 cm out, or all the way)
    CHECK_THAT(plan_detail, Contains("off the face's centre, away from the base"));
    CHECK_THAT(plan_detail, Contains("the cup 8 mm") || Contains("the cup 15 mm"));
  }
}

TEST_CASE("cell: a jaw that springs back off the parcel still counts as a grip once it holds", "[cell]") {
  // the jaw reads "gripping" at first contact, then not for 40 reads (it bounces back), then
  // for good: the grasp waits for a grip that lasts jaw_grip_confirm
  ScriptedPipeline pipeline([](int call) {
    return call == 0 ? std::vector<perception::ParcelDetection>{face(0.6, 0.1, 0.1, 0.08, 0.04)}
                     : std::vector<perception::ParcelDetection>{};
  });
  control::IdealArm::Options opt = jaw_arm();
  opt.grip_bounce_reads = 40;
  CellConfig cfg = jaw_config();
  REQUIRE(cfg.settle_time < 40 * cfg.control_period);  // the bounce outlasts the settle
  SECTION("confirmed") {
    const Run r = run_cell(cfg, pipeline, opt);
    REQUIRE(r.result.picks.size() == 1);
    CHECK(r.result.picks[0].outcome == "sorted");
    CHECK(r.result.picks[0].attempt == 1);
  }
  SECTION("taken at the first contact (no confirmation): the bounce reads as no grip") {
    cfg.jaw_grip_confirm = 0.0;
    const Run r = run_cell(cfg, pipeline, opt);
    REQUIRE(!r.result.picks.empty());
    CHECK(r.result.picks[0].outcome != "sorted");
  }
}

TEST_CASE("cell: a jaw does not come down on a neighbour: another side, or another parcel", "[cell]") {
  const CellConfig cfg = jaw_config();
  const control::IdealArm::Options opt = jaw_arm();
  const control::Chain chain(ur5e(), "tool0");
  control::ChainData kin(chain);
  SECTION("neighbours beside both long sides: it closes across the long side") {
    // the target 6 x 4 cm; neighbours 1 cm beside its long sides (y), where fingers closing
    // across the short side would land; nothing beyond its short sides (x)
    ScriptedPipeline pipeline([](int call) {
      if (call > 0) return std::vector<perception::ParcelDetection>{};
      // (the target 2 cm higher than its neighbours, so that it is the one picked first)
      return std::vector<perception::ParcelDetection>{face(0.6, 0.1, 0.12, 0.06, 0.04),
                                                      face(0.6, 0.1 + 0.05, 0.1, 0.06, 0.04),
                                                      face(0.6, 0.1 - 0.05, 0.1, 0.06, 0.04)};
    });
    Eigen::Isometry3d X_WE = Eigen::Isometry3d::Identity();
    bool seen = false;
    const Run r = run_cell(cfg, pipeline, opt, [&](control::IdealArm& arm, const CellEvent& e) {
      if (e.kind == "grasp" && !seen) {
        X_WE = cfg.X_WB * control::tip_pose(chain, arm.read().q, kin) * cfg.X_TE;
        seen = true;
      }
    });
    REQUIRE(seen);
    CHECK(std::abs(X_WE.linear().col(1).x()) == Approx(1.0).margin(1e-3));  // closing along x
    CHECK(std::abs(X_WE.translation().y() - 0.1) < 1e-3);
  }
  SECTION("hemmed in on every side: skipped with the reason, for now") {
    ScriptedPipeline pipeline([](int call) {
      if (call > 0) return std::vector<perception::ParcelDetection>{};
      return hemmed_in(0.1);
    });
    const Run r = run_cell(cfg, pipeline, opt);
    bool skipped = false;
    // (and the place hemmed in does not come back round after round: see the next case)
    for (const auto& p : r.result.picks)
      if (std::abs(p.p_W_target.x() - 0.6) < 1e-6 && std::abs(p.p_W_target.y() - 0.1) < 1e-6 &&
          p.reason.find("fingers would land") != std::string::npos)
        skipped = true;
    CHECK(skipped);
  }
}

TEST_CASE("cell: a parcel hemmed in for good ends the episode, not an endless round of retries", "[cell]") {
  const CellConfig cfg = jaw_config();
  const control::IdealArm::Options opt = jaw_arm();
  // the target, walled in by four faces too high to be parcels (never picked, always in the way)
  ScriptedPipeline pipeline([](int) {
    return hemmed_in(0.6);
  });
  const Run r = run_cell(cfg, pipeline, opt);
  CHECK(r.result.stop_reason == "nothing_pickable");
  CHECK(r.perceptions <= 3);
}

TEST_CASE("cell: a configuration that cannot work is refused, naming the field", "[cell]") {
  const control::Chain chain(ur5e(), "tool0");
  control::ManualClock clock;
  CellConfig cfg = config();
  control::IdealArm arm(chain, cfg.q_home, clock, {});
  ScriptedPipeline pipeline([](int) { return std::vector<perception::ParcelDetection>{}; });
  const perception::QrPipeline qr;
  const perception::RigCalibration cal = top_camera();
  BlankRig rig;
  CellConfig no_bins = cfg;
  for (auto& b : no_bins.bins) b.reject = true;
  CHECK_THROWS_WITH(Cell(no_bins, ur5e(), "tool0", pipeline, qr, cal, arm, clock, rig),
                    Contains("no bin to sort into"));
  CellConfig short_home = cfg;
  short_home.q_home.resize(5);
  CHECK_THROWS_WITH(Cell(short_home, ur5e(), "tool0", pipeline, qr, cal, arm, clock, rig),
                    Contains("q_home has 5 joints"));
  CellConfig wrist = cfg;
  wrist.label_camera = "wrist";
  CHECK_THROWS_WITH(Cell(wrist, ur5e(), "tool0", pipeline, qr, cal, arm, clock, rig),
                    Contains("label_camera 'wrist'"));
}

// a pipeline of the wrist camera: records where each frame of each call was taken, and sees
// one parcel until it has been picked
class WristPipeline : public perception::Pipeline {
 public:
  std::string name() const override { return "wrist_scripted"; }
  std::vector<std::string> cameras() const override { return {"wrist"}; }
  perception::PerceptionResult run(const perception::PerceptionInput& input) const override {
    std::vector<Eigen::Isometry3d> poses;
    for (const perception::Frame* f : input.frames_of("wrist")) poses.push_back(f->X_WC);
    calls.push_back(poses);
    perception::PerceptionResult r;
    r.pipeline = name();
    if (calls.size() == 1) r.parcels.push_back(face(0.55, 0.0, 0.06, 0.12, 0.08));
    else r.flags.push_back("empty_scene");
    return r;
  }
  mutable std::vector<std::vector<Eigen::Isometry3d>> calls;
};

// the top camera and a wrist camera 7.5 cm beside the tool point's axis, looking along it,
// its image x along tool0's y (X_TC, in tool0), mounted on `parent`: tool0 itself or
// wrist_3_link, which carries it
perception::RigCalibration with_wrist_camera(Eigen::Isometry3d* X_TC, const std::string& parent = "tool0") {
  perception::RigCalibration cal = top_camera();
  perception::CalibratedCamera w = cal.cameras.front();
  w.name = "wrist";
  w.parent = parent;
  *X_TC = Eigen::Isometry3d::Identity();
  X_TC->linear() = Eigen::AngleAxisd(M_PI / 2, Vector3d::UnitZ()).toRotationMatrix();
  X_TC->translation() = Vector3d(0, -0.075, 0.02);
  w.X_LC = parent == "tool0" ? *X_TC : control::Chain(ur5e(), "tool0").X_LT() * *X_TC;
  w.X_WC = Eigen::Isometry3d::Identity();
  cal.cameras.push_back(w);
  return cal;
}

// the cell with a scan of three stops 12 cm apart along y, 40 cm up
CellConfig scan_config() {
  CellConfig cfg = config();
  cfg.scan_frames = 3;
  cfg.scan_from = Vector3d(0.5, -0.06, 0.4);
  cfg.scan_to = Vector3d(0.5, 0.06, 0.4);
  return cfg;
}

TEST_CASE("cell: a wrist-camera pipeline gets its frames from a scan along a line", "[cell]") {
  const control::Chain chain(ur5e(), "tool0");
  control::ManualClock clock;
  const CellConfig cfg = scan_config();
  control::IdealArm arm(chain, cfg.q_home, clock, {});
  WristPipeline pipeline;
  const perception::QrPipeline qr;
  Eigen::Isometry3d X_LC;  // (the camera in tool0)
  const std::string parent = GENERATE(std::string("tool0"), std::string("wrist_3_link"));
  INFO("camera on " << parent);
  const perception::RigCalibration cal = with_wrist_camera(&X_LC, parent);
  BlankRig rig;
  Cell cell(cfg, ur5e(), "tool0", pipeline, qr, cal, arm, clock, rig);
  const CellResult r = cell.run();
  INFO(r.message);
  CHECK(r.stop_reason == "table_clear");
  REQUIRE(r.picks.size() == 1);
  CHECK(r.picks[0].outcome == "sorted");
  // one scan per perception (nothing is perceived during the release: the camera is over a bin)
  REQUIRE(pipeline.calls.size() == 2);
  for (const auto& poses : pipeline.calls) {
    REQUIRE(poses.size() == 3);
    std::vector<double> ys;
    for (const Eigen::Isometry3d& X_WC : poses) {
      // the tool point at a stop of the line, pointing down; the image x along the line
      const Eigen::Isometry3d X_WE = X_WC * X_LC.inverse() * cfg.X_TE;
      CHECK(X_WE.translation().x() == Approx(0.5).margin(1e-3));
      CHECK(X_WE.translation().z() == Approx(0.4).margin(1e-3));
      CHECK(X_WE.linear().col(2).z() == Approx(-1.0).margin(1e-3));
      CHECK(X_WC.linear().col(0).y() > 0.999);
      ys.push_back(X_WE.translation().y());
    }
    std::sort(ys.begin(), ys.end());
    CHECK(ys[0] == Approx(-0.06).margin(1e-3));
    CHECK(ys[1] == Approx(0.0).margin(1e-3));
    CHECK(ys[2] == Approx(0.06).margin(1e-3));
  }
  // the scan's motion is part of the perception's time
  for (const CellEvent& e : r.events)
    if (e.kind == "perceive") CHECK(e.duration > cfg.perception_latency + 3 * cfg.scan_settle);
}

// The wrist camera's frame wherever the arm stands, and fixed cameras' frames: the labels
// (payload, centre, normal; 7 cm edges with their quiet zone) each faces within 60 deg, drawn
// flat on the cardboard
class WristLabelRig : public CameraRig {
 public:
  struct Label {
    std::string payload;
    Vector3d p_W, normal_W;
  };
  // the wrist camera `cam` on the arm; the fixed cameras of `fixed` where they are seen from
  WristLabelRig(control::IdealArm& arm, const perception::CalibratedCamera& cam, std::vector<Label> labels,
                std::vector<perception::CalibratedCamera> fixed = {})
      : arm_(arm), cam_(cam), labels_(std::move(labels)), fixed_(std::move(fixed)) {}
  // a live camera's frame: the stream's next one, `s` s after the call, drawn as the arm then stands
  void delay_frames(control::ManualClock& clock, double s) {
    clock_ = &clock;
    delay_ = s;
  }
  cv::Mat capture(const std::string& camera) override {
    if (camera == cam_.name) {
      if (clock_) clock_->advance(delay_);
      control::ChainData kin(chain_);
      drawn_at_ = control::tip_pose(chain_, arm_.read().q, kin) * cam_.X_LC;
      return draw(cam_.model, drawn_at_);
    }
    for (const auto& f : fixed_)
      if (f.name == camera) return draw(f.model, f.X_WC);
    return cv::Mat(480, 640, CV_8UC3, cv::Scalar(128, 128, 128));
  }

 private:
  // cardboard, with each label that faces the camera drawn where it lies
  cv::Mat draw(const perception::CameraModel& model, const Eigen::Isometry3d& X_WC) const {
    cv::Mat img(model.size, CV_8UC3, cv::Scalar(70, 110, 150));
    for (const Label& l : labels_) {
      if (l.normal_W.dot((X_WC.translation() - l.p_W).normalized()) < 0.5) continue;
      cv::QRCodeEncoder::Params qp;
      qp.correction_level = cv::QRCodeEncoder::CORRECT_LEVEL_M;
      cv::Mat code;
      cv::QRCodeEncoder::create(qp)->encode(l.payload, code);
      cv::Mat symbol = code(cv::boundingRect(cv::Mat(code < 128))).clone(), label, bgr;
      cv::copyMakeBorder(symbol, label, 2, 2, 2, 2, cv::BORDER_CONSTANT, cv::Scalar(255));
      cv::resize(label, label, cv::Size(400, 400), 0, 0, cv::INTER_NEAREST);
      cv::cvtColor(label, bgr, cv::COLOR_GRAY2BGR);
      // its image x along u, its image y against w (read from the front, not mirrored)
      const Vector3d u = (Vector3d::UnitX() - l.normal_W * l.normal_W.x()).normalized();
      const Vector3d w = l.normal_W.cross(u);
      std::vector<cv::Point2f> from, to;
      for (const auto& [x, y] : {std::make_pair(0, 0), std::make_pair(1, 0), std::make_pair(1, 1), std::make_pair(0, 1)}) {
        from.emplace_back(400.0f * x, 400.0f * y);
        cv::Point2d uv;
        REQUIRE(perception::project(model, X_WC, l.p_W + 0.07 * ((x - 0.5) * u - (y - 0.5) * w), &uv));
        to.emplace_back(static_cast<float>(uv.x), static_cast<float>(uv.y));
      }
      cv::Mat mask(400, 400, CV_8U, cv::Scalar(255)), mask_img;
      const cv::Mat H = cv::getPerspectiveTransform(from, to);
      cv::Mat warped;
      cv::warpPerspective(bgr, warped, H, img.size(), cv::INTER_LINEAR);
      cv::warpPerspective(mask, mask_img, H, img.size(), cv::INTER_NEAREST);
      warped.copyTo(img, mask_img);
    }
    return img;
  }

 public:
  const Eigen::Isometry3d& drawn_at() const { return drawn_at_; }  // the wrist camera's pose (W) in its last frame

 private:
  control::IdealArm& arm_;
  Eigen::Isometry3d drawn_at_ = Eigen::Isometry3d::Identity();
  control::ManualClock* clock_ = nullptr;
  double delay_ = 0.0;
  control::Chain chain_{ur5e(), "tool0"};
  perception::CalibratedCamera cam_;
  std::vector<Label> labels_;
  std::vector<perception::CalibratedCamera> fixed_;
};

// the cell (cfg, its label camera the wrist camera of with_wrist_camera) on an IdealArm (`arm_options`),
// seeing `target` once, its wrist frames (and the top camera's) drawn by WristLabelRig with `label` (7
// cm labels), each `frame_delay` s after the call
CellResult run_wrist_cell(CellConfig cfg, const perception::ParcelDetection& target, const WristLabelRig::Label& label,
                          const control::IdealArm::Options& arm_options = {}, double frame_delay = 0.0) {
  const control::Chain chain(ur5e(), "tool0");
  control::ManualClock clock;
  cfg.label_camera = "wrist";
  control::IdealArm arm(chain, cfg.q_home, clock, arm_options);
  ScriptedPipeline pipeline([&](int call) {
    return call == 0 ? std::vector<perception::ParcelDetection>{target} : std::vector<perception::ParcelDetection>{};
  });
  perception::QrParams qp;
  qp.label_size = 0.07;
  const perception::QrPipeline qr(qp);
  Eigen::Isometry3d X_LC;
  const perception::RigCalibration cal = with_wrist_camera(&X_LC);
  WristLabelRig rig(arm, cal.cameras.back(), {label}, {cal.cameras.front()});
  if (frame_delay > 0) rig.delay_frames(clock, frame_delay);
  Cell cell(cfg, ur5e(), "tool0", pipeline, qr, cal, arm, clock, rig);
  return cell.run();
}

// how many of the episode's events say `text`
int events(const CellResult& r, const std::string& text) {
  int n = 0;
  for (const auto& e : r.events) n += e.detail.find(text) != std::string::npos;
  return n;
}

TEST_CASE("cell: a tilted face that shows no label gets a second view, which reads it on the parcel's upper side",
          "[cell]") {
  // the leaning face; its parcel's label is on the side through its upper edge, 4 cm in from
  // it: edge-on to a view along the face's normal
  const perception::ParcelDetection target = leaning_face();
  const UpperSide side = upper_side(target);
  const WristLabelRig::Label on_side{"BIN:2;ID:P0002", side.edge_W - 0.04 * target.grasp.normal_W, side.axis};
  const auto run = [&](double second_view_tilt, const WristLabelRig::Label& label) {
    CellConfig cfg = config();
    cfg.second_view_tilt = second_view_tilt;
    return run_wrist_cell(cfg, target, label);
  };
  const CellResult second = run(35.0 * M_PI / 180.0, on_side);
  INFO(second.message);
  REQUIRE(second.picks.size() == 1);
  CHECK(second.picks[0].label == on_side.payload);
  CHECK(second.picks[0].bin == 2);
  CHECK(second.picks[0].outcome == "sorted");
  CHECK(events(second, "to a second label view") == 1);
  CHECK(events(second, "second view: " + on_side.payload + " (on the parcel's upper side)") == 1);
  // with no second view the first reads nothing: the reject bin
  const CellResult first_only = run(M_PI / 2, on_side);
  REQUIRE(first_only.picks.size() == 1);
  CHECK_FALSE(first_only.picks[0].label);
  CHECK(first_only.picks[0].bin == 4);
  CHECK(events(first_only, "second label view") == 0);
  // a face tilted less than second_view_tilt gets none either
  const CellResult less = run(50.0 * M_PI / 180.0, on_side);
  REQUIRE(less.picks.size() == 1);
  CHECK(less.picks[0].bin == 4);
  CHECK(events(less, "second label view") == 0);
  // nor one whose first view read its label
  const CellResult read = run(35.0 * M_PI / 180.0, {"BIN:1;ID:P0001", target.grasp.p_WO, target.grasp.normal_W});
  REQUIRE(read.picks.size() == 1);
  CHECK(read.picks[0].label == "BIN:1;ID:P0001");
  CHECK(events(read, "second label view") == 0);
}

TEST_CASE("cell: the second view is taken only where the scene's frames show label paper on the upper side",
          "[cell]") {
  // the leaning face; the top camera, which found it, sees the parcel's label on its upper
  // side (as paper) and never the label on its lower side, facing the table
  const perception::ParcelDetection target = leaning_face();
  const UpperSide side = upper_side(target);
  const Vector3d n = target.grasp.normal_W;
  const WristLabelRig::Label on_side{"BIN:2;ID:P0002", side.edge_W - 0.04 * n, side.axis};
  const WristLabelRig::Label below{"BIN:3;ID:P0003", side.edge_W - 0.1 * side.axis - 0.04 * n, -side.axis};
  const auto run = [&](double second_view_paper, const WristLabelRig::Label& label) {
    CellConfig cfg = config();
    cfg.second_view_tilt = 35.0 * M_PI / 180.0;
    cfg.second_view_paper = second_view_paper;
    return run_wrist_cell(cfg, target, label);
  };
  // paper on the side: the second view, which reads it
  const CellResult seen = run(0.1, on_side);
  REQUIRE(seen.picks.size() == 1);
  CHECK(seen.picks[0].label == on_side.payload);
  CHECK(events(seen, "to a second label view, over the face's upper edge (the scene's frames show label paper "
                     "there: ") == 1);
  // more paper asked for than a label shows: none
  const CellResult too_little = run(1.5, on_side);
  REQUIRE(too_little.picks.size() == 1);
  CHECK(too_little.picks[0].bin == 4);
  CHECK(events(too_little, "second label view") == 0);
  // no paper on the side: no second view, and the arm does not wait for the first decode
  const CellResult none = run(0.1, below);
  REQUIRE(none.picks.size() == 1);
  CHECK(none.picks[0].bin == 4);
  CHECK(events(none, "second label view") == 0);
  CHECK(events(none, "decoded while the arm went on") == 1);
  // without looking (0), every such face gets its second view, reading nothing here
  const CellResult blind = run(0.0, below);
  REQUIRE(blind.picks.size() == 1);
  CHECK(blind.picks[0].bin == 4);
  CHECK(events(blind, "to a second label view, over the face's upper edge") == 1);
  CHECK(events(blind, "label paper there") == 0);
}

TEST_CASE("cell: a suction label view out of reach along the grasp's yaw is taken turned about the face's normal",
          "[cell]") {
  // a 14 x 10 cm face 0.7 m out, tilted 15 deg away from the base, its label at its centre:
  // the wrist camera cannot look down its normal with the tool in the grasp's yaw, but can
  // with the tool turned about it; the approach then starts from the pre-grasp
  const Eigen::Matrix3d R = Eigen::AngleAxisd(15.0 * M_PI / 180.0, Vector3d::UnitY()).toRotationMatrix();
  const perception::ParcelDetection target = turned_face(Vector3d(0.7, 0.3, 0.15), R, 0.14, 0.1);
  const CellResult r = run_wrist_cell(config(), target, {"BIN:2;ID:P0002", target.grasp.p_WO, target.grasp.normal_W});
  INFO(r.message);
  REQUIRE(r.picks.size() == 1);
  CHECK(r.picks[0].label == "BIN:2;ID:P0002");
  CHECK(r.picks[0].outcome == "sorted");
  std::vector<std::string> approach;
  for (const auto& e : r.events)
    if (e.kind == "approach") approach.push_back(e.detail);
  CHECK(approach == std::vector<std::string>{"to the label view", "to the pre-grasp"});
}

TEST_CASE("cell: a wrist frame waits for the arm to stand still, as servos end their moves behind the plan",
          "[cell]") {
  // servos that trail the plan by 0.3 s, and a camera whose frame is the stream's next, 0.2 s
  // after the call: a frame taken as the plan ends is taken on the move, and placed where the
  // joints were read
  const perception::ParcelDetection target = face(0.55, 0.2, 0.1, 0.16, 0.12);
  const WristLabelRig::Label label{"BIN:2;ID:P0002", target.grasp.p_WO, target.grasp.normal_W};
  control::IdealArm::Options servo;
  servo.lag = 0.3;
  const auto read_at = [](const CellResult& r) {
    for (const auto& e : r.events)
      if (e.kind == "read_label") return e.t;
    return -1.0;
  };
  const CellResult still = run_wrist_cell(config(), target, label, servo, 0.2);
  INFO(still.message);
  REQUIRE(still.picks.size() == 1);
  CHECK(still.picks[0].label == label.payload);
  CHECK(still.picks[0].bin == 2);
  CHECK(events(still, "taken with the arm moving") == 0);
  // the wait: within still_timeout of where an arm that keeps up with its plan takes it
  const CellResult ideal = run_wrist_cell(config(), target, label, {}, 0.2);
  REQUIRE(ideal.picks.size() == 1);
  CHECK(ideal.picks[0].bin == 2);
  CHECK(read_at(still) > read_at(ideal) + 0.1);
  CHECK(read_at(still) < read_at(ideal) + config().still_timeout);
  // not waiting, the frame is placed where it was not: the label read falls off the face
  CellConfig no_wait = config();
  no_wait.still_velocity = 0.0;
  const CellResult moving = run_wrist_cell(no_wait, target, label, servo, 0.2);
  REQUIRE(moving.picks.size() == 1);
  CHECK_FALSE(moving.picks[0].label);
  CHECK(moving.picks[0].bin == 4);
  CHECK(events(moving, "no label read on the target (1 seen)") == 1);
  // a wait cut short by still_timeout: the frame is taken anyway, and the event says so
  CellConfig short_wait = config();
  short_wait.still_timeout = 0.01;
  const CellResult hurried = run_wrist_cell(short_wait, target, label, servo, 0.2);
  REQUIRE(hurried.picks.size() == 1);
  CHECK(events(hurried, "taken with the arm moving: ") == 1);
  CHECK(events(hurried, "rad/s after 0.01 s still (episode.still_velocity, still_timeout)") == 1);
}

TEST_CASE("cell: a pipeline's own frame of a camera on the arm waits for the arm to stand still too", "[cell]") {
  // a pipeline reading the wrist camera where the arm stands (no scan), on servos that trail
  // the plan by 1 s, the camera's frame the stream's next, 0.2 s after the call: each frame is
  // placed where the camera took it (the perception during the release waits for the arm)
  struct WristPipeline : perception::Pipeline {
    std::function<void(const perception::Frame&)> saw;
    perception::ParcelDetection target;
    mutable int calls = 0;
    std::string name() const override { return "wrist"; }
    std::vector<std::string> cameras() const override { return {"top", "wrist"}; }
    perception::PerceptionResult run(const perception::PerceptionInput& input) const override {
      REQUIRE(input.frame("wrist"));
      saw(*input.frame("wrist"));
      perception::PerceptionResult r;
      r.pipeline = name();
      if (calls++ == 0) r.parcels = {target};
      return r;
    }
  };
  const auto off_mm = [](const CellConfig& cfg) {
    const control::Chain chain(ur5e(), "tool0");
    control::ManualClock clock;
    control::IdealArm::Options servo;
    servo.lag = 1.0;
    control::IdealArm arm(chain, cfg.q_home, clock, servo);
    Eigen::Isometry3d X_LC;
    const perception::RigCalibration cal = with_wrist_camera(&X_LC);
    WristLabelRig rig(arm, cal.cameras.back(), {}, {cal.cameras.front()});
    rig.delay_frames(clock, 0.2);
    WristPipeline pipeline;
    pipeline.target = face(0.55, 0.2, 0.1, 0.16, 0.12);
    pipeline.target.label = "BIN:2";
    std::vector<double> off;  // mm, the frame's camera position from where it was drawn
    pipeline.saw = [&](const perception::Frame& f) {
      off.push_back(1e3 * (f.X_WC.translation() - rig.drawn_at().translation()).norm());
    };
    const perception::QrPipeline qr;
    Cell cell(cfg, ur5e(), "tool0", pipeline, qr, cal, arm, clock, rig);
    const CellResult r = cell.run();
    CHECK(r.picks.size() == 1);
    return off;
  };
  CellConfig wait = config();
  wait.still_timeout = 5.0;  // (servos this slow take more than the default 1 s)
  const std::vector<double> still = off_mm(wait);
  REQUIRE(still.size() >= 2);
  // (within what joints below still_velocity move over the frame's 0.2 s: 5 mm here)
  for (const double mm : still) CHECK(mm < 8.0);
  // not waiting, the perception during the release places its frame centimetres off (36 mm)
  CellConfig no_wait = config();
  no_wait.still_velocity = 0.0;
  const std::vector<double> moving = off_mm(no_wait);
  REQUIRE(moving.size() >= 2);
  CHECK(*std::max_element(moving.begin(), moving.end()) > 30.0);
}

TEST_CASE("cell: a scan that cannot work is refused, naming the field", "[cell]") {
  const control::Chain chain(ur5e(), "tool0");
  control::ManualClock clock;
  const CellConfig cfg = scan_config();
  control::IdealArm arm(chain, cfg.q_home, clock, {});
  const perception::QrPipeline qr;
  Eigen::Isometry3d X_LC;
  const perception::RigCalibration cal = with_wrist_camera(&X_LC);
  BlankRig rig;
  ScriptedPipeline top_only([](int) { return std::vector<perception::ParcelDetection>{}; });
  CHECK_THROWS_WITH(Cell(cfg, ur5e(), "tool0", top_only, qr, cal, arm, clock, rig),
                    Contains("reads no camera on the arm"));
  WristPipeline wrist;
  CellConfig far = cfg;
  far.scan_to = Vector3d(2.5, 0.06, 0.4);
  CHECK_THROWS_WITH(Cell(far, ur5e(), "tool0", wrist, qr, cal, arm, clock, rig),
                    Contains("stop 2 at (1500, 0, 400) mm (tool pointing down) is out of the arm's reach"));
  CellConfig in_place = cfg;
  in_place.scan_to = Vector3d(0.5, -0.06, 0.3);
  CHECK_THROWS_WITH(Cell(in_place, ur5e(), "tool0", wrist, qr, cal, arm, clock, rig),
                    Contains("must lie apart horizontally"));
}

}  // namespace
}  // namespace twinpick::cell
