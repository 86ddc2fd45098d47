// QR label reading: candidate regions found by local contrast (several scales), each decoded
// with cv::wechat_qrcode on the region scaled to ~2-8 px per module (without its CNN model files
// WeChat neither localizes nor reads more than one code per call, and it fails slowly on large
// cluttered regions), retried on the label's bright paper alone when clutter defeats it. The
// symbol's corners come from cv::QRCodeDetector on the region or, when it fails, from the paper
// quadrilateral or, when that fails too, from the symbol's own finder patterns (three, or two
// where a neighbour covers the third); each is accepted only if the symbol's own structure
// (finder and timing patterns at the payload's module count) shows where the corners say. Label
// paper left unread after the candidates (a shadow's edge or a neighbour cut the label's
// contrast blob, and no candidate stood for the whole label) gets one more look at a window
// round it (QrParams::unread_looks). Labels of a known printed size are placed in W with
// cv::solvePnP (SOLVEPNP_IPPE_SQUARE).
#pragma once

#include <array>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "perception/pipeline.h"

namespace twinpick::perception {

struct QrParams {
  std::vector<std::string> cameras = {"wrist"};  // every frame of these cameras is read
  // printed label edge including its quiet zone, m; 0 = unknown (no X_WL)
  double label_size = 0.05;
  int quiet_zone_modules = 2;  // modules of white margin on each side within label_size
  std::string payload_regex;   // ECMAScript, must match the whole payload; empty = any
  double min_module_px = 1.5;  // px: decodes whose modules look smaller are rejected
  double edge_threshold = 50.0;  // grey levels: local contrast that marks a candidate region
  int max_candidates = 40;       // per frame, largest first
  // candidates per frame (largest first, modules under 6 px) that do not read at their own
  // scale and are tried again at 1.5x, 2x and 3x; 0 = none (faster where no small label is)
  int scale_ladder = 4;
  // also locate symbols by their three finder patterns, or two where the third is lost (where
  // the contrast blobs merge with a shadow's edge or a neighbour's and no candidate stands for
  // the label)
  bool finder_patterns = true;
  // locate a decoded symbol by its own finder patterns where neither the corner locator nor
  // the label's paper places it (a neighbour covering a corner of the paper, the paper in
  // shade beside lit cardboard)
  bool finder_locate = true;
  // also decode each candidate's paper warped face-on (where the decoder's detector misses a
  // symbol that a slant or a turn skews)
  bool rectify = true;
  // label paper seen but not read (find_unread_labels) after the candidates: the largest this
  // many of at least 2000 px^2, inside the image, get one more look, at a window twice their
  // longest side (where a shadow's edge or a neighbour cuts a label's paper, no candidate
  // stands for the whole label); 0 = none
  int unread_looks = 3;
  double min_structure = 0.8;    // fraction of finder/timing samples that must agree
  double max_reprojection_px = 3.0;  // pose rejected (reading kept) above this
};

// Reads the labels of QrParams::cameras. Each LabelReading: payload, camera, corners_px
// (symbol corners top-left, top-right, bottom-right, bottom-left of the symbol, px), center_px,
// module_px, X_WL (origin at the symbol centre, x toward the symbol's right, z along its normal
// toward the camera) when label_size > 0 and the pose is consistent, and X_WL_mirror, IPPE's
// other solution, where it fits the corners as well (a small label's planar ambiguity). A
// payload is reported only if it matches payload_regex and the symbol's structure validates at
// the decoded size.
// Label paper seen but not read (find_unread_labels) is in unread_labels.
// Flags: "no_frame: <camera>" for a camera without frames, "no_labels" when nothing was read.
class QrPipeline : public Pipeline {
 public:
  explicit QrPipeline(QrParams params = {});
  std::string name() const override { return "qr"; }
  std::vector<std::string> cameras() const override { return params_.cameras; }
  PerceptionResult run(const PerceptionInput& input) const override;
  const QrParams& params() const { return params_; }

 private:
  QrParams params_;
};

// The labels on one frame (what QrPipeline::run does per frame). Never throws for bad images.
// `timings_ms`, when given, accumulates "candidates" and "decode" (ms) and the counts
// "candidate_count", "decode_tries", "unread_looks" and "unread_reads" (the looks at label
// paper not read, and the labels they read).
std::vector<LabelReading> read_labels(const Frame& frame, const QrParams& params,
                                      std::map<std::string, double>* timings_ms = nullptr);

// The corners (TL, TR, BR, BL, px) of a `modules`-module symbol in `gray` (CV_8UC1), nudged
// to where the symbol's fixed structure (finder and timing patterns) shows best: the whole
// quad, then TL, TR and BL, moved by half a module, a quarter and an eighth while that raises
// the fraction of the structure that agrees. No finder pins BR: it follows the other three,
// keeping the given quad's departure from a parallelogram (its perspective). read_labels uses
// it when the corners it found (from the label's paper, which a shadow or a neighbouring box
// can cut into) almost validate. Returns that fraction (0 for an empty or non-8-bit image or
// fewer than 21 modules).
double refine_symbol_corners(const cv::Mat& gray, std::array<cv::Point2f, 4>& corners, int modules);

// Label paper in `gray` (CV_8UC1) that no reading of `read` covers: a blob of paper-white
// pixels (closed over ink up to about 8 px across) of at least `min_area_px` px^2 whose convex hull the
// blob fills to half or more, is paper for 30 % or more and ink (under half the paper's grey)
// for 8 % or more, and whose centroid lies outside every read symbol's paper (its quiet zone
// and one module more). Largest first. What is left of a label a neighbour covers in part, or
// a shadow or a slant keeps from reading; the reader cannot tell whose it is (the cell tests
// whether it lies on the face it is about to pick). A scene lit so that paper stays under
// grey 190 shows none. Empty for an empty or non-8-bit image.
std::vector<UnreadLabel> find_unread_labels(const cv::Mat& gray, const std::vector<LabelReading>& read,
                                            int quiet_zone_modules = 2, double min_area_px = 400.0);
// The same on a frame's image (8-bit BGR or grey) where nothing was read: all the label paper
// it shows, each blob naming the frame's camera, with paper from grey `paper_grey` up and, in a
// colour image, unsaturated (HSV saturation 12 of 255 or less). A fixed camera sees labels on
// faces tilted away from the light dimmer than the reader's paper (grey 190): 150-195 on the
// default cell's 45 deg faces, whose table is as bright (110-160) but bluish (saturation 18-24).
std::vector<UnreadLabel> find_unread_labels(const Frame& frame, int paper_grey = 140);

// Destination bin named by a payload "BIN:<id>;..." (fields separated by ';', the BIN field
// anywhere, id a non-negative integer). nullopt when there is no valid BIN field.
std::optional<int> destination_bin(const std::string& payload);

// The bin for a parcel: the payload's bin if it names one of `bins`, else `reject_bin`.
int choose_bin(const std::optional<std::string>& payload, const std::vector<int>& bins,
               int reject_bin);

}  // namespace twinpick::perception
