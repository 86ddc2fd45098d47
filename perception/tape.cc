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
  EdgeImage img(model, X_WC);
  {
    std::vector<Eigen::Vector3d> ends;
    const double reach = n_off * kStep;
    for (int i = 0; i < 4; ++i) ends.push_back(c[i] + (c[i] - o).normalized() * (1.5 * reach));
    if (!img.load(image, ends)) return false;
  }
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
    Eigen::Vector3d w = n.cross(b - a).normalized();
    if (w.dot(0.5 * (a + b) - o) < 0) w = -w;
    // the side's middle (its ends meet the neighbouring sides' edges), offset by offset outward
    // as far as the tests below need (most sides end at a few millimetres: no tape there)
    const int n_along = std::max(8, static_cast<int>(0.7 * len / 0.002));
    std::vector<Eigen::Vector3d> pts(static_cast<size_t>(n_along));
    std::vector<cv::Point2d> px;
    std::vector<Seen> seen;
    std::vector<float> grey_at, grad_at, g, t, col;
    bool off_image = false;
    // whether offset j is measured (false: it lies off the image or past the band)
    const auto at = [&](int j) {
      while (!off_image && static_cast<int>(seen.size()) <= j && static_cast<int>(seen.size()) < n_off) {
        const int jj = static_cast<int>(seen.size());
        for (int k = 0; k < n_along; ++k)
          pts[static_cast<size_t>(k)] = a + (b - a) * (0.15 + 0.7 * (k + 0.5) / n_along) + w * ((jj + 0.5) * kStep);
        if (!img.project(pts, &px)) {
          off_image = true;
          break;
        }
        g.clear();
        t.clear();
        col.clear();
        for (const auto& uv : px) {
          const float vg = img.value(0, uv), vt = img.gradient(0, uv);
          if (std::isnan(vg) || std::isnan(vt)) continue;
          g.push_back(vg);
          t.push_back(vt);
          if (colour) col.push_back(img.value(1, uv));
        }
        const size_t want = static_cast<size_t>(n_along);
        const float mg = median_of(&g, want), mt = median_of(&t, want);
        const float mc = colour ? median_of(&col, want) : face_colour;
        if (std::isnan(mg) || std::isnan(mt) || std::isnan(mc)) {
          off_image = true;
          break;
        }
        Seen v = Seen::kOther;
        if (std::abs(mc - face_colour) <= tol) {
          if (mt < params.texture * face_texture && mg >= face_grey - 0.25 * tol && mg <= face_grey + 3.0 * tol)
            v = Seen::kTape;
          else if (std::abs(mg - face_grey) <= tol)
            v = Seen::kFace;
        }
        seen.push_back(v);
        grey_at.push_back(mg);
        grad_at.push_back(mt);
      }
      return j < static_cast<int>(seen.size());
    };
    // the strip of tape from the side out
    int first = 0;
    while (first <= kNearSide && at(first) && seen[static_cast<size_t>(first)] != Seen::kTape) ++first;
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
  const Eigen::Vector3d a = c[best_side], b = c[(best_side + 1) % 4];
  Eigen::Vector3d w = n.cross(b - a).normalized();
  if (w.dot(0.5 * (a + b) - o) < 0) w = -w;
  c[best_side] += w * best_reach;
  c[(best_side + 1) % 4] += w * best_reach;
  return true;
}

}  // namespace twinpick::perception
