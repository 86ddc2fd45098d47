#include "perception/tape.h"

#include <algorithm>
#include <cmath>
#include <limits>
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
  const bool colour = img.channels() > 1;

  // the face's own grey (the lower quartile: its label and tape are lighter), colour (the upper
  // quartile: they are neutral) and texture (the median gradient: cardboard is grainy), over its
  // inner part
  std::vector<Eigen::Vector3d> grid;
  for (int i = 0; i < 11; ++i)
    for (int j = 0; j < 11; ++j) {
      const double u = 0.08 + 0.84 * i / 10.0, v = 0.08 + 0.84 * j / 10.0;
      grid.push_back(c[0] + u * (c[1] - c[0]) + v * (c[3] - c[0]));
    }
  const float face_grey = img.face_level(0, grid, false);
  const float face_colour = colour ? img.face_level(1, grid, true) : 0.0f;
  std::vector<cv::Point2d> grid_px;
  if (std::isnan(face_grey) || std::isnan(face_colour) || !img.project(grid, &grid_px)) return false;
  std::vector<float> grain;
  for (const auto& uv : grid_px) {
    const float g = img.gradient(0, uv);
    if (!std::isnan(g)) grain.push_back(g);
  }
  const float face_texture = median_of(&grain, grid_px.size());
  if (std::isnan(face_texture) || face_texture <= 0.0f) return false;
  const double tol = params.face_tolerance;

  int best_side = -1;
  double best_reach = 0.0, best_width = 0.0;
  for (int s = 0; s < 4; ++s) {
    const Eigen::Vector3d a = c[s], b = c[(s + 1) % 4];
    const double len = (b - a).norm();
    if (len < 0.02) continue;
    const Eigen::Vector3d w = outward(s);
    // the side's middle (its ends meet the neighbouring sides' edges), offset by offset outward
    // as far as the tests below need (most sides end at a few millimetres: no tape there)
    const int n_along = std::max(8, static_cast<int>(0.7 * len / 0.002));
    std::vector<Eigen::Vector3d> pts;
    std::vector<cv::Point2d> px;  // offsets px_from.. projected, n_along points each
    int px_from = 0, px_offsets = 0;
    std::vector<Seen> seen;
    std::vector<float> grey_at, grad_at, g, t, col;
    std::vector<int> valid(static_cast<size_t>(n_along));  // the samples on the image
    g.reserve(static_cast<size_t>(n_along));
    t.reserve(static_cast<size_t>(n_along));
    col.reserve(static_cast<size_t>(n_along));
    bool off_image = false;
    const EdgeImage* im = &img;
    // whether offset j is measured (false: it lies off the image or past the band)
    const auto at = [&](int j) {
      while (!off_image && static_cast<int>(seen.size()) <= j && static_cast<int>(seen.size()) < n_off) {
        const int jj = static_cast<int>(seen.size());
        if (jj < px_from || jj >= px_from + px_offsets) {
          // a few offsets at a time (a projection call costs more than its points), one at a
          // time where a point of them lies behind the camera
          const auto project = [&](int count) {
            pts.clear();
            for (int q = jj; q < jj + count; ++q)
              for (int k = 0; k < n_along; ++k)
                pts.push_back(a + (b - a) * (0.15 + 0.7 * (k + 0.5) / n_along) + w * ((q + 0.5) * kStep));
            px_from = jj;
            px_offsets = count;
            return im->project(pts, &px);
          };
          if (!project(std::min(kProjectBatch, n_off - jj)) && !project(1)) {
            off_image = true;
            break;
          }
        }
        const cv::Point2d* row = px.data() + static_cast<size_t>((jj - px_from) * n_along);
        // the medians of colour, texture and grey over the side, each only where the ones
        // before it leave the offset undecided: the first look asks only whether it is tape
        const bool tape_only = im == &near;
        const size_t want = static_cast<size_t>(n_along);
        g.clear();
        for (int k = 0; k < n_along; ++k) {
          const float vg = im->value(0, row[k]);
          if (std::isnan(vg)) continue;
          g.push_back(vg);
          valid[static_cast<size_t>(g.size() - 1)] = k;
        }
        if (g.size() * 2 < want || g.empty()) {  // off the image
          off_image = true;
          break;
        }
        const size_t n_valid = g.size();
        float mc = face_colour, mt = 0.0f, mg = 0.0f;
        if (colour) {
          col.clear();
          for (size_t q = 0; q < n_valid; ++q) col.push_back(im->value(1, row[valid[q]]));
          mc = median_of(&col, want);
        }
        const bool face_hue = std::abs(mc - face_colour) <= tol;
        if (face_hue || !tape_only) {
          t.clear();
          for (size_t q = 0; q < n_valid; ++q) t.push_back(im->gradient(0, row[valid[q]]));
          mt = median_of(&t, want);
        }
        const bool smooth = face_hue && mt < params.texture * face_texture;
        if (smooth || !tape_only) mg = median_of(&g, want);
        Seen v = Seen::kOther;
        if (smooth && mg >= face_grey - 0.25 * tol && mg <= face_grey + 3.0 * tol)
          v = Seen::kTape;
        else if (face_hue && !tape_only && std::abs(mg - face_grey) <= tol)
          v = Seen::kFace;
        seen.push_back(v);
        grey_at.push_back(mg);
        grad_at.push_back(mt);
      }
      return j < static_cast<int>(seen.size());
    };
    // the strip of tape from the side out
    int first = 0;
    while (first <= kNearSide && at(first) && seen[static_cast<size_t>(first)] != Seen::kTape) ++first;
    EdgeImage band(model, X_WC);
    if (im == &near && (first <= kNearSide || off_image)) {
      // tape may start here: the side's whole band, measured again from the side
      const Eigen::Vector3d along = (b - a) / len * kSmoothing, out = w * kSmoothing;
      const double reach = n_off * kStep + kSmoothing;
      if (!band.load(image, {a - along - out, b + along - out, b + along + w * reach, a - along + w * reach}, false))
        continue;
      im = &band;
      seen.clear();
      grey_at.clear();
      grad_at.clear();
      off_image = false;
      first = 0;
      while (first <= kNearSide && at(first) && seen[static_cast<size_t>(first)] != Seen::kTape) ++first;
    }
    if (first > kNearSide || !at(first)) continue;
    const int widest = static_cast<int>(std::lround(params.width_max / kStep));
    int tape_end = first, gaps = 0;
    for (int j = first; j <= widest + 2 && gaps <= 2 && at(j); ++j) {
      if (seen[static_cast<size_t>(j)] == Seen::kTape) {
        tape_end = j + 1;
        gaps = 0;
      } else {
        ++gaps;
      }
    }
    const double width = tape_end * kStep;  // from the side, which may lie on the tape's blurred edge
    if (width < params.width_min || width > params.width_max) continue;
    // tape is lighter than the face (a smooth side of a neighbour in the face's shade is not)
    double strip_grey = 0.0;
    for (int j = first; j < tape_end; ++j) strip_grey += grey_at[static_cast<size_t>(j)];
    if (strip_grey / (tape_end - first) < face_grey + params.lighter) continue;
    // the face beyond, to where neither face nor tape shows for more than kEdgeBlur offsets
    const int sliver_end = tape_end + static_cast<int>(std::lround(params.sliver / kStep));
    int end = tape_end;
    for (int j = tape_end; j < sliver_end && at(j); ++j) {
      if (seen[static_cast<size_t>(j)] != Seen::kOther)
        end = j + 1;
      else if (j + 1 - end > kEdgeBlur)
        break;
    }
    // the face's end must show within `sliver` (a longer face beyond is another surface)
    if (!at(end + kEndShows - 1) ||
        std::any_of(seen.begin() + end, seen.begin() + end + kEndShows, [](Seen v) { return v != Seen::kOther; }))
      continue;
    // the end itself: the strongest gradient about where face (or tape) stops showing (it stops
    // a few offsets short of the edge, whose blur is no longer smooth or of its grey)
    int edge = end;
    for (int j = std::max(tape_end, end - 2); j < end + kEdgeBlur && at(j); ++j)
      if (grad_at[static_cast<size_t>(j)] > grad_at[static_cast<size_t>(edge)]) edge = j;
    if (best_side < 0 || width > best_width) {
      best_side = s;
      best_reach = (edge + 0.5) * kStep;
      best_width = width;
    }
  }
  if (best_side < 0) return false;
  const Eigen::Vector3d w = outward(best_side);
  c[best_side] += w * best_reach;
  c[(best_side + 1) % 4] += w * best_reach;
  return true;
}

}  // namespace twinpick::perception
