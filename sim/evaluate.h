// Scores a perception result against the simulator's ground truth. Only evaluation code reads
// the truth; the stack never does.
//
// Matching: a detection matches the nearest unmatched truth parcel whose top-face centre lies
// within `match_radius` of the detection's face centre (greedy, nearest pairs first) and whose
// top face has its size: the detection's long and short sides each within `size_tolerance` of
// the face's (a fraction, at least 10 mm), when the detection reports a size. A face found at
// the right place with the wrong size (two parcels merged, a label or tape strip taken for the
// face) is no match: a false positive, counted in `wrong_size`, and its parcel missed. Expected
// parcels (the recall denominator) are those whose top face is at least `top_visible_min`
// visible in every camera the pipeline reads (from the truth segmentation) and, when
// `exposed_only`, on which nothing rests. Precision counts every detection: one that matches no
// truth parcel (expected or not) is a false positive.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "perception/detection.h"
#include "sim/ground_truth.h"
#include "sim/renderer.h"

namespace twinpick::sim {

struct EvalOptions {
  double match_radius = 0.04;             // m
  double size_tolerance = 0.3;            // of each side of the top face; 0 = centre only
  double top_visible_min = 0.9;           // fraction of the top face visible
  bool exposed_only = false;              // expected parcels must be fully exposed
  std::vector<std::string> cameras;       // the pipeline's cameras (visibility is checked in each)
  std::vector<std::string> bin_labels;    // payloads of the bins' own labels (not parcel labels)
  bool score_parcels = true;              // false: a label-only pipeline, no parcel is expected
};

struct ParcelScore {
  int index = 0;
  std::string id;
  bool expected = false;
  double top_visible = 0.0;  // min over the cameras
  int detection = -1;        // index into PerceptionResult::parcels, -1 = missed
  double center_error = 0.0;  // m
  bool round = false;         // the top face is a disc (a cylinder's cap)
  double corner_error = 0.0;  // m, mean over the four corners (best correspondence); a disc:
                              // mean distance of the detection's outline from the true rim
  double yaw_error = 0.0;     // rad (long side, folded); a disc has none (0, not in yaw_deg)
  double normal_error = 0.0;  // rad
  double depth_error = 0.0;   // relative, |range - true range| / true range
  std::optional<std::string> label;  // what the stack read for this parcel
  bool label_correct = false;
};

struct Stats {  // over matched parcels
  int n = 0;
  double median = 0.0, p95 = 0.0, max = 0.0, mean = 0.0;
};

struct PerceptionScore {
  std::string pipeline;
  int detections = 0, expected = 0, true_positives = 0, false_positives = 0, missed = 0;
  int wrong_size = 0;  // false positives within match_radius of a parcel, but not its size
  double precision = 0.0, recall = 0.0;  // 1 when the denominator is 0
  Stats center_mm, corner_mm, yaw_deg, normal_deg, depth_pct;
  // labels: readable labels facing a camera vs readings
  int labels_expected = 0, labels_read = 0, labels_wrong = 0;
  double label_rate = 0.0;
  std::vector<ParcelScore> parcels;
  std::vector<int> false_positive_detections;
  std::vector<std::string> flags;  // copied from the result
};

// `views`: truth renders (segmentation) of at least the cameras in options.cameras.
PerceptionScore score_perception(const perception::PerceptionResult& result,
                                 const GroundTruth& truth, const std::vector<RenderedView>& views,
                                 const EvalOptions& options);

// The view of `camera` among `views`, or nullptr.
const RenderedView* find_view(const std::vector<RenderedView>& views, const std::string& camera);

// Fraction of a truth parcel's top face visible in a view (truth segmentation), 0..1.
double top_face_visible(const ParcelTruth& parcel, const RenderedView& view);

// Summary statistics (median, p95 by nearest rank, max, mean) of values.
Stats summarize(std::vector<double> values);

// Where each parcel of an episode lies ("table", "floor", "bin <id>") at the end of each cell
// event, and its changes of place while the tool did not carry it: what knocked it off the
// table, or bounced it out of its bin. The parcel carried (from its grasp to the end of its
// release, or its retry) is not followed; where it lies then is its place from there on (a
// move from "tool" when that is not a bin: it bounced out as it was let go, or fell short).
class PlaceLog {
 public:
  struct Move {
    double t = 0.0;      // s, the end of the event it was seen at
    std::string during;  // that event's kind (approach, grasp, lift, transfer, ...)
    int pick = -1;       // that event's pick
    std::string from, to;
  };

  explicit PlaceLog(std::vector<std::string> initial) : places_(std::move(initial)) {}
  // the places at the end of an event (one per parcel, as the initial ones)
  void observe(double t, const std::string& during, int pick, const std::vector<std::string>& places);
  void start_carrying(int parcel, int pick);
  // the tool let go of the carried parcel at t (during `during`): it lies in `places` now (the
  // others are left to observe()); landed anywhere but in a bin, that is a move from "tool"
  void end_carrying(double t, const std::string& during, const std::vector<std::string>& places);
  int carrying_pick() const { return carrying_pick_; }
  const std::vector<Move>& moves(int parcel) const;

 private:
  std::vector<std::string> places_;
  std::map<int, std::vector<Move>> moves_;
  int carrying_ = -1, carrying_pick_ = -1;
};

}  // namespace twinpick::sim
