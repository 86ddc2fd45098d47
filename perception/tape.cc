#include "perception/tape.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <vector>

#include "perception/edge_image.h"

namespace twinpick::perception {

namespace {

constexpr double kStep = 0.001;  // m between the offsets sampled outward of a side
constexpr int kNearSide = 6;     // offsets from the side to the tape, at most (the side may lie
                                 // a few millimetres short of it, and its edge is blurred)
constexpr int kEdgeBlur = 5;     // offsets of neither across the tape's far edge
constexpr int kEndShows = 3;     // offsets of something else where the face ends
constexpr int kProjectBatch = 8;  // offsets projected at once
constexpr double kSmoothing = 0.001;  // m beyond the last offset an image must reach (with the 4 px
                                      // EdgeImage::load adds round it, its values there are those
                                      // of the whole image: each is smoothed from pixels within 3 px)

// the median of the values in v (NaN when it holds fewer than half of `expected`)
float median_of(std::vector<float>* v, size_t expected) {
  if (v->empty() || v->size() * 2 < expected) return std::numeric_limits<float>::quiet_NaN();
  const auto mid = v->begin() + static_cast<long>(v->size() / 2);
  std::nth_element(v->begin(), mid, v->end());
  return *mid;
}

enum class Seen { kTape, kFace, kOther };

// the face's own look, which its tape is told against
struct FaceLook {
  float grey = 0.0f;     // the lower quartile (its label and tape are lighter)
  float colour = 0.0f;   // R - B, the upper quartile (they are neutral); unused without colour
  float texture = 0.0f;  // the median gradient (cardboard is grainy)
  bool has_colour = false;
};

// What the band outward of one side (from corner a to b, outward w in the face's plane) shows,
// 1 mm offset by 1 mm, each measured when first asked for: the medians of colour, texture and
// grey over the side's middle (its ends meet the neighbouring sides' edges). `tape_only`: only
// whether an offset is tape is asked (a face offset reads as other), and each median is taken
// only where the ones before it leave that undecided.
class SideBand {
 public:
  SideBand(const EdgeImage& image, const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& w,
           int offsets, const FaceLook& face, const TapeParams& params, bool tape_only)
      : image_(image), a_(a), b_(b), w_(w), offsets_(offsets), face_(face), params_(params), tape_only_(tape_only),
        n_along_(std::max(8, static_cast<int>(0.7 * (b - a).norm() / 0.002))),
        valid_(static_cast<size_t>(n_along_)) {}

  // whether offsets 0..j are measured (false: j lies off the image or past the band)
  bool at(int j) {
    while (!off_image_ && static_cast<int>(seen_.size()) <= j && static_cast<int>(seen_.size()) < offsets_)
      measure(static_cast<int>(seen_.size()));
    return j < static_cast<int>(seen_.size());
  }
  bool off_image() const { return off_image_; }
  Seen seen(int j) const { return seen_[static_cast<size_t>(j)]; }
  float grey(int j) const { return grey_[static_cast<size_t>(j)]; }
  float gradient(int j) const { return gradient_[static_cast<size_t>(j)]; }
  bool all_other(int from, int count) const {
    return std::all_of(seen_.begin() + from, seen_.begin() + from + count, [](Seen v) { return v == Seen::kOther; });
  }

 private:
  // a few offsets are projected at a time (a projection call costs more than its points), one
  // at a time where a point of them lies behind the camera
  bool project(int from, int count) {
    pts_.clear();
    for (int q = from; q < from + count; ++q)
      for (int k = 0; k < n_along_; ++k)
        pts_.push_back(a_ + (b_ - a_) * (0.15 + 0.7 * (k + 0.5) / n_along_) + w_ * ((q + 0.5) * kStep));
    px_from_ = from;
    px_offsets_ = count;
    return image_.project(pts_, &px_);
  }

  void measure(int j) {
    if ((j < px_from_ || j >= px_from_ + px_offsets_) && !project(j, std::min(kProjectBatch, offsets_ - j)) &&
        !project(j, 1)) {
      off_image_ = true;
      return;
    }
    const cv::Point2d* row = px_.data() + static_cast<size_t>((j - px_from_) * n_along_);
    const size_t want = static_cast<size_t>(n_along_);
    grey_samples_.clear();
    for (int k = 0; k < n_along_; ++k) {
      const float v = image_.value(0, row[k]);
      if (std::isnan(v)) continue;
      valid_[grey_samples_.size()] = k;
      grey_samples_.push_back(v);
    }
    if (grey_samples_.empty() || grey_samples_.size() * 2 < want) {
      off_image_ = true;
      return;
    }
    const size_t n_valid = grey_samples_.size();
    const auto median_over_valid = [&](auto value) {
      samples_.clear();
      for (size_t q = 0; q < n_valid; ++q) samples_.push_back(value(row[valid_[q]]));
      return median_of(&samples_, want);
    };
    float colour = face_.colour, texture = 0.0f, grey = 0.0f;
    if (face_.has_colour) colour = median_over_valid([&](const cv::Point2d& uv) { return image_.value(1, uv); });
    const double tol = params_.face_tolerance;
    const bool face_hue = std::abs(colour - face_.colour) <= tol;
    if (face_hue || !tape_only_)
      texture = median_over_valid([&](const cv::Point2d& uv) { return image_.gradient(0, uv); });
    const bool smooth = face_hue && texture < params_.texture * face_.texture;
    if (smooth || !tape_only_) grey = median_of(&grey_samples_, want);
    Seen v = Seen::kOther;
    if (smooth && grey >= face_.grey - 0.25 * tol && grey <= face_.grey + 3.0 * tol)
      v = Seen::kTape;
    else if (face_hue && !tape_only_ && std::abs(grey - face_.grey) <= tol)
      v = Seen::kFace;
    seen_.push_back(v);
    grey_.push_back(grey);
    gradient_.push_back(texture);
  }

  const EdgeImage& image_;
  const Eigen::Vector3d a_, b_, w_;
  const int offsets_;
  const FaceLook& face_;
  const TapeParams& params_;
  const bool tape_only_;
  const int n_along_;
  std::vector<int> valid_;  // the samples of the offset being measured that lie on the image
  std::vector<float> grey_samples_, samples_;
  std::vector<Eigen::Vector3d> pts_;
  std::vector<cv::Point2d> px_;  // offsets px_from_.. projected, n_along_ points each
  int px_from_ = 0, px_offsets_ = 0;
  bool off_image_ = false;
  std::vector<Seen> seen_;
  std::vector<float> grey_, gradient_;
};

// The first offset within kNearSide of the side that is tape (past kNearSide: none)
int first_tape(SideBand* band) {
  int first = 0;
  while (first <= kNearSide && band->at(first) && band->seen(first) != Seen::kTape) ++first;
  return first;
}

struct Crossing {
  double width = 0.0;  // m from the side to the tape's far edge
  double reach = 0.0;  // m from the side to the face's end
};

// The tape from offset `first` out and the face beyond it, if they are there
std::optional<Crossing> across_tape(SideBand* band, int first, double face_grey, const TapeParams& params) {
  if (first > kNearSide || !band->at(first)) return std::nullopt;
  const int widest = static_cast<int>(std::lround(params.width_max / kStep));
  int tape_end = first, gaps = 0;
  for (int j = first; j <= widest + 2 && gaps <= 2 && band->at(j); ++j) {
    if (band->seen(j) == Seen::kTape) {
      tape_end = j + 1;
      gaps = 0;
    } else {
      ++gaps;
    }
  }
  const double width = tape_end * kStep;  // from the side, which may lie on the tape's blurred edge
  if (width < params.width_min || width > params.width_max) return std::nullopt;
  // tape is lighter than the face (a smooth side of a neighbour in the face's shade is not)
  double strip_grey = 0.0;
  for (int j = first; j < tape_end; ++j) strip_grey += band->grey(j);
  if (strip_grey / (tape_end - first) < face_grey + params.lighter) return std::nullopt;
  // the face beyond, to where neither face nor tape shows for more than kEdgeBlur offsets
  const int sliver_end = tape_end + static_cast<int>(std::lround(params.sliver / kStep));
  int end = tape_end;
  for (int j = tape_end; j < sliver_end && band->at(j); ++j) {
    if (band->seen(j) != Seen::kOther)
      end = j + 1;
    else if (j + 1 - end > kEdgeBlur)
      break;
  }
  // the face's end must show within `sliver` (a longer face beyond is another surface)
  if (!band->at(end + kEndShows - 1) || !band->all_other(end, kEndShows)) return std::nullopt;
  // the end itself: the strongest gradient about where face (or tape) stops showing (it stops
  // a few offsets short of the edge, whose blur is no longer smooth or of its grey)
  int edge = end;
  for (int j = std::max(tape_end, end - 2); j < end + kEdgeBlur && band->at(j); ++j)
    if (band->gradient(j) > band->gradient(edge)) edge = j;
  return Crossing{width, (edge + 0.5) * kStep};
}

}  // namespace

bool extend_across_tape(const cv::Mat& image, const CameraModel& model, const Eigen::Isometry3d& X_WC,
                        const TapeParams& params, std::array<Eigen::Vector3d, 4>* corners_W) {
  if (!params.extend || image.empty() || (image.type() != CV_8UC1 && image.type() != CV_8UC3)) return false;
  std::array<Eigen::Vector3d, 4>& c = *corners_W;
  const Eigen::Vector3d o = (c[0] + c[1] + c[2] + c[3]) / 4.0;
  Eigen::Vector3d n = (c[1] - c[0]).cross(c[2] - c[0]) + (c[2] - c[0]).cross(c[3] - c[0]);
  if (n.norm() < 1e-12) return false;
  n.normalize();
  const int n_off = static_cast<int>(std::lround((params.width_max + params.sliver) / kStep)) + kEndShows;
  // the outward normal of side s (from corner s to s + 1), in the face's plane
  const auto outward = [&](int s) {
    const Eigen::Vector3d a = c[s], b = c[(s + 1) % 4];
    Eigen::Vector3d w = n.cross(b - a).normalized();
    return w.dot(0.5 * (a + b) - o) < 0 ? Eigen::Vector3d(-w) : w;
  };
  // the image of the face grown by `reach` on every side (corner i lies on sides i - 1 and i)
  const auto load = [&](EdgeImage* img, double reach) {
    std::vector<Eigen::Vector3d> ends;
    for (int i = 0; i < 4; ++i) ends.push_back(c[i] + reach * (outward((i + 3) % 4) + outward(i)));
    return img->load(image, ends, false);
  };
  // Most sides show no tape next to them: a first look at the face and the few offsets next to
  // each side needs only the image just round the face, and the band outward of a side that may
  // have tape is loaded for that side alone. (The values are the same in both: each is smoothed
  // from pixels within 3 px, and both images reach kSmoothing past what they serve.)
  EdgeImage near(model, X_WC), whole(model, X_WC);
  const bool near_loaded = load(&near, (kNearSide + 1) * kStep + kSmoothing);
  if (!near_loaded && !load(&whole, n_off * kStep + kSmoothing)) return false;
  const EdgeImage& img = near_loaded ? near : whole;

  // the face's own look, over its inner part
  const std::vector<Eigen::Vector3d> grid = inner_grid(c);
  FaceLook face;
  face.has_colour = img.channels() > 1;
  face.grey = img.face_level(0, grid, false);
  face.colour = face.has_colour ? img.face_level(1, grid, true) : 0.0f;
  std::vector<cv::Point2d> grid_px;
  if (std::isnan(face.grey) || std::isnan(face.colour) || !img.project(grid, &grid_px)) return false;
  std::vector<float> grain;
  for (const auto& uv : grid_px) {
    const float g = img.gradient(0, uv);
    if (!std::isnan(g)) grain.push_back(g);
  }
  face.texture = median_of(&grain, grid_px.size());
  if (std::isnan(face.texture) || face.texture <= 0.0f) return false;

  int best_side = -1;
  Crossing best;
  for (int s = 0; s < 4; ++s) {
    const Eigen::Vector3d a = c[s], b = c[(s + 1) % 4];
    const double len = (b - a).norm();
    if (len < 0.02) continue;
    const Eigen::Vector3d w = outward(s);
    SideBand first_look(img, a, b, w, n_off, face, params, near_loaded);
    SideBand* band = &first_look;
    int first = first_tape(band);
    // tape may start here: the side's whole band, measured again from the side
    EdgeImage band_image(model, X_WC);
    std::optional<SideBand> whole_band;
    if (near_loaded && (first <= kNearSide || first_look.off_image())) {
      const Eigen::Vector3d along = (b - a) / len * kSmoothing, out = w * kSmoothing;
      const double reach = n_off * kStep + kSmoothing;
      if (!band_image.load(image, {a - along - out, b + along - out, b + along + w * reach, a - along + w * reach},
                           false))
        continue;
      band = &whole_band.emplace(band_image, a, b, w, n_off, face, params, false);
      first = first_tape(band);
    }
    const std::optional<Crossing> crossing = across_tape(band, first, face.grey, params);
    if (crossing && (best_side < 0 || crossing->width > best.width)) {
      best_side = s;
      best = *crossing;
    }
  }
  if (best_side < 0) return false;
  const Eigen::Vector3d w = outward(best_side);
  c[best_side] += w * best.reach;
  c[(best_side + 1) % 4] += w * best.reach;
  return true;
}

}  // namespace twinpick::perception
