#include "perception/qr.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>
#include <opencv2/wechat_qrcode.hpp>
#include <optional>
#include <regex>
#include <stdexcept>

namespace twinpick::perception {

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// Modules on a side of the symbol the encoder makes for `payload` at each error-correction
// level (distinct values, most common level first); empty if it cannot be encoded.
std::vector<int> candidate_modules(const std::string& payload) {
  std::vector<int> out;
  const cv::QRCodeEncoder::CorrectionLevel levels[] = {
      cv::QRCodeEncoder::CORRECT_LEVEL_M, cv::QRCodeEncoder::CORRECT_LEVEL_L,
      cv::QRCodeEncoder::CORRECT_LEVEL_Q, cv::QRCodeEncoder::CORRECT_LEVEL_H};
  for (const auto level : levels) {
    cv::QRCodeEncoder::Params p;
    p.correction_level = level;
    cv::Mat code;
    try {
      cv::QRCodeEncoder::create(p)->encode(payload, code);
    } catch (const cv::Exception&) {
      continue;
    }
    if (code.empty()) continue;
    const cv::Rect box = cv::boundingRect(cv::Mat(code < 128));
    if (box.width != box.height || box.width < 21) continue;
    if (std::find(out.begin(), out.end(), box.width) == out.end()) out.push_back(box.width);
  }
  return out;
}

// Grey level at module-grid point (x, y) of a symbol whose corners map through H.
double grid_sample(const cv::Mat& gray, const cv::Matx33d& H, double x, double y) {
  const cv::Vec3d q = H * cv::Vec3d(x, y, 1.0);
  if (std::abs(q[2]) < 1e-12) return -1.0;
  const double u = q[0] / q[2], v = q[1] / q[2];
  const int u0 = static_cast<int>(std::floor(u)), v0 = static_cast<int>(std::floor(v));
  if (u0 < 0 || v0 < 0 || u0 + 1 >= gray.cols || v0 + 1 >= gray.rows) return -1.0;
  const double fu = u - u0, fv = v - v0;
  const auto at = [&](int yy, int xx) { return static_cast<double>(gray.at<std::uint8_t>(yy, xx)); };
  return (at(v0, u0) * (1 - fu) + at(v0, u0 + 1) * fu) * (1 - fv) +
         (at(v0 + 1, u0) * (1 - fu) + at(v0 + 1, u0 + 1) * fu) * fv;
}

// Fraction of the symbol's fixed structure (three finder patterns, two timing patterns) that the
// image shows where an n-module symbol with these corners (TL, TR, BR, BL) would have it.
double structure_score(const cv::Mat& gray, const std::array<cv::Point2f, 4>& corners, int n) {
  const std::vector<cv::Point2f> grid = {{0.f, 0.f},
                                         {static_cast<float>(n), 0.f},
                                         {static_cast<float>(n), static_cast<float>(n)},
                                         {0.f, static_cast<float>(n)}};
  const cv::Mat Hm = cv::getPerspectiveTransform(grid, std::vector<cv::Point2f>(corners.begin(), corners.end()));
  const cv::Matx33d H(Hm);
  // expected dark (true) / light (false) at module centres
  std::vector<std::pair<cv::Point2d, bool>> probes;
  const double finders[3][2] = {{0, 0}, {n - 7.0, 0}, {0, n - 7.0}};
  for (const auto& f : finders) {
    for (int i = 0; i < 7; ++i) {
      for (int j = 0; j < 7; ++j) {
        const int ring = std::max(std::abs(i - 3), std::abs(j - 3));
        probes.push_back({{f[0] + i + 0.5, f[1] + j + 0.5}, ring != 2});
      }
    }
  }
  for (int k = 8; k < n - 8; ++k) {
    probes.push_back({{k + 0.5, 6.5}, k % 2 == 0});
    probes.push_back({{6.5, k + 0.5}, k % 2 == 0});
  }
  // ink and paper levels from the finder centres and the finder's light ring
  std::vector<double> values(probes.size());
  double dark = 0.0, light = 0.0;
  int nd = 0, nl = 0;
  for (std::size_t i = 0; i < probes.size(); ++i) {
    values[i] = grid_sample(gray, H, probes[i].first.x, probes[i].first.y);
    if (values[i] < 0.0) return 0.0;
    if (i < 3 * 49) {
      if (probes[i].second) {
        dark += values[i];
        ++nd;
      } else {
        light += values[i];
        ++nl;
      }
    }
  }
  dark /= std::max(1, nd);
  light /= std::max(1, nl);
  if (light - dark < 20.0) return 0.0;
  const double mid = 0.5 * (dark + light);
  int agree = 0;
  for (std::size_t i = 0; i < probes.size(); ++i) agree += ((values[i] < mid) == probes[i].second);
  return static_cast<double>(agree) / static_cast<double>(probes.size());
}

// refine_symbol_corners from a known score
double refine_corners(const cv::Mat& gray, std::array<cv::Point2f, 4>& corners, int n, double score) {
  double perimeter = 0.0;
  for (int i = 0; i < 4; ++i) {
    const cv::Point2f d = corners[(i + 1) % 4] - corners[i];
    perimeter += std::hypot(d.x, d.y);
  }
  const double module = perimeter / 4.0 / n;
  // BR (index 2) as TR + BL - TL plus the quad's own departure from a parallelogram (its
  // perspective): no finder pattern pins BR
  const cv::Point2f departure = corners[2] - (corners[1] + corners[3] - corners[0]);
  const auto with_br = [&departure](std::array<cv::Point2f, 4> c) {
    c[2] = c[1] + c[3] - c[0] + departure;
    return c;
  };
  const cv::Point2f moves[4] = {{1.f, 0.f}, {-1.f, 0.f}, {0.f, 1.f}, {0.f, -1.f}};
  for (const double fraction : {0.5, 0.25, 0.125}) {
    const float step = static_cast<float>(fraction * module);
    for (int round = 0; round < 16; ++round) {
      bool improved = false;
      for (const int which : {-1, 0, 1, 3}) {  // -1: the whole quad; then TL, TR, BL
        for (const cv::Point2f& m : moves) {
          std::array<cv::Point2f, 4> trial = corners;
          for (int i = 0; i < 4; ++i) {
            if (which < 0 || which == i) trial[i] += step * m;
          }
          trial = with_br(trial);
          const double sc = structure_score(gray, trial, n);
          if (sc > score) {
            score = sc;
            corners = trial;
            improved = true;
          }
        }
      }
      if (!improved) break;
    }
  }
  return score;
}

// grey level above which a pixel may be label paper (white, under the cells' lighting)
constexpr int kPaperGrey = 190;
// the most saturated label paper is (HSV saturation, 0-255): white or grey under the cells'
// white lights, 2-9 in the default cell's stereo frames, where its grey table is 18-24 and
// cardboard 140
constexpr int kPaperSaturation = 12;
// px^2: the least label paper seen but not read that gets another look (over 119 of the
// default cell's wrist views the looks that read a label were at 2700-6000 px^2; the smaller
// ones cost a decode each and read nothing)
constexpr double kLookMinAreaPx = 2000.0;
// structure score from which the corners are refined (a grid placed at random agrees with
// about half of the probes)
constexpr double kRefineFrom = 0.6;

// A finder pattern: its centre square's centroid and its outer ring's edge (7 modules), px.
struct Finder {
  cv::Point2f c;
  double side;
};

// The finder patterns in `gray`, in its own pixels plus `offset`: in an image binarized
// against the local mean over `block` px (about a finder's width), a dark square ring around
// a dark square (a contour, its hole, the hole's island: areas about 49 : 25 : 9 modules),
// at least `min_side` px across.
std::vector<Finder> find_finders(const cv::Mat& gray, int block, double min_side, cv::Point2f offset = {}) {
  std::vector<Finder> finders;
  cv::Mat bin;
  cv::adaptiveThreshold(gray, bin, 255, cv::ADAPTIVE_THRESH_MEAN_C, cv::THRESH_BINARY_INV, block | 1, 12);
  std::vector<std::vector<cv::Point>> contours;
  std::vector<cv::Vec4i> tree;  // next, previous, first child, parent
  cv::findContours(bin, contours, tree, cv::RETR_TREE, cv::CHAIN_APPROX_SIMPLE);
  const auto squareish = [](const std::vector<cv::Point>& c, double* area) {
    *area = cv::contourArea(c);
    const cv::RotatedRect r = cv::minAreaRect(c);
    const double w = r.size.width, h = r.size.height;
    return w > 0 && h > 0 && std::max(w, h) < 1.6 * std::min(w, h) && *area > 0.75 * w * h;
  };
  for (std::size_t i = 0; i < contours.size(); ++i) {
    const int hole = tree[i][2];
    if (hole < 0) continue;
    double a_outer = 0.0, a_hole = 0.0, a_core = 0.0;
    if (contours[i].size() < 4 || !squareish(contours[i], &a_outer)) continue;
    if (a_outer < min_side * min_side) continue;
    // the hole's island: its first child contour (the centre square)
    const int core = tree[static_cast<std::size_t>(hole)][2];
    if (core < 0 || !squareish(contours[static_cast<std::size_t>(hole)], &a_hole) ||
        !squareish(contours[static_cast<std::size_t>(core)], &a_core))
      continue;
    const double r_hole = a_hole / a_outer, r_core = a_core / a_outer;
    if (r_hole < 0.3 || r_hole > 0.75 || r_core < 0.08 || r_core > 0.35) continue;
    const cv::Moments m = cv::moments(contours[static_cast<std::size_t>(core)]);
    if (m.m00 <= 0) continue;
    finders.push_back({cv::Point2f(static_cast<float>(m.m10 / m.m00), static_cast<float>(m.m01 / m.m00)) + offset,
                       std::sqrt(a_outer)});
  }
  return finders;
}

// A triple (corner finder, and the two beside it) ordered so that TL, TR, BR, BL run
// clockwise on screen (y down: TL -> TR -> BL turns clockwise, a positive cross product).
std::array<Finder, 3> clockwise(std::array<Finder, 3> t) {
  const cv::Point2f ab = t[1].c - t[0].c, ac = t[2].c - t[0].c;
  if (ab.x * ac.y - ab.y * ac.x < 0) std::swap(t[1], t[2]);
  return t;
}

// Triples of finders that may be one symbol's: the corner finder A (the symbol's top left)
// with B (top right) and C (bottom left), about equally far (the symbol seen up to ~50 deg off
// axis), 14 modules apart or more, nearly perpendicular, and B and C ordered so that TL, TR,
// BR, BL run clockwise on screen.
std::vector<std::array<Finder, 3>> finder_triples(const std::vector<Finder>& finders) {
  std::vector<std::array<Finder, 3>> out;
  if (finders.size() < 3 || finders.size() > 60) return out;
  for (std::size_t a = 0; a < finders.size(); ++a) {
    for (std::size_t b = 0; b < finders.size(); ++b) {
      for (std::size_t c = b + 1; c < finders.size(); ++c) {
        if (a == b || a == c) continue;
        const Finder &fa = finders[a], &fb = finders[b], &fc = finders[c];
        const double s_lo = std::min({fa.side, fb.side, fc.side}), s_hi = std::max({fa.side, fb.side, fc.side});
        if (s_hi > 1.6 * s_lo) continue;
        const cv::Point2f ab = fb.c - fa.c, ac = fc.c - fa.c;
        const double lab = std::hypot(ab.x, ab.y), lac = std::hypot(ac.x, ac.y);
        const double s = (fa.side + fb.side + fc.side) / 3.0;
        if (std::min(lab, lac) < 1.8 * s || std::max(lab, lac) > 1.8 * std::min(lab, lac)) continue;
        if (std::max(lab, lac) > 25.0 * s) continue;
        const double cosang = (ab.x * ac.x + ab.y * ac.y) / (lab * lac);
        if (std::abs(cosang) > 0.5) continue;
        out.push_back(clockwise({fa, fb, fc}));
      }
    }
  }
  return out;
}

// The corners (TL, TR, BR, BL) of an n-module symbol whose finder centres (at modules 3.5 from
// its corners) are t[0] (TL), t[1] (TR), t[2] (BL), taken as an affine map of the module grid.
std::array<cv::Point2f, 4> symbol_from_finders(const std::array<Finder, 3>& t, int n) {
  const cv::Point2f u = (t[1].c - t[0].c) * (1.0f / static_cast<float>(n - 7));
  const cv::Point2f v = (t[2].c - t[0].c) * (1.0f / static_cast<float>(n - 7));
  const cv::Point2f tl = t[0].c - 3.5f * (u + v);
  const float fn = static_cast<float>(n);
  return {tl, tl + fn * u, tl + fn * (u + v), tl + fn * v};
}

// The region of a symbol whose four finder-pattern-centre corners (a parallelogram, the fourth
// where no finder is) are `centres`: their quad grown by 0.75 of a finder's side `s` each way.
cv::RotatedRect finder_square(const std::array<cv::Point2f, 4>& centres, double s) {
  const cv::Point2f centre = (centres[0] + centres[1] + centres[2] + centres[3]) * 0.25f;
  std::vector<cv::Point2f> pts;
  for (const cv::Point2f& q : centres) {
    cv::Point2f v = q - centre;
    const double lv = std::hypot(v.x, v.y);
    if (lv > 0) v *= static_cast<float>((lv + 0.75 * s) / lv);
    pts.push_back(centre + v);
  }
  return cv::minAreaRect(pts);
}

// Symbols located by their finder patterns (find_finders): the triples' first (finder_triples),
// then two finders of no triple, the third lost in a shadow's edge or under a neighbour (the
// symbol on either side of the line through them, a side of it, or on it, its diagonal); the
// tightest first, 8 at most. Found where the symbol's surroundings defeat the contrast blobs:
// a shadow edge across the label, a label in shadow on a textured face, a neighbour's edge
// touching the paper.
std::vector<cv::RotatedRect> finder_candidates(const cv::Mat& gray, const QrParams& p) {
  const auto tightest_first = [](std::vector<cv::RotatedRect>* v) {
    std::sort(v->begin(), v->end(), [](const cv::RotatedRect& a, const cv::RotatedRect& b) {
      return a.size.area() < b.size.area();
    });
  };
  std::vector<cv::RotatedRect> out;
  const std::vector<Finder> finders = find_finders(gray, 31, 7.0 * p.min_module_px);
  const std::vector<std::array<Finder, 3>> triples = finder_triples(finders);
  for (const auto& t : triples)
    out.push_back(finder_square({t[0].c, t[1].c, t[1].c + t[2].c - t[0].c, t[2].c},
                                (t[0].side + t[1].side + t[2].side) / 3.0));
  // (clutter can pair stray squares, and squares of two labels: the tightest few)
  tightest_first(&out);
  if (out.size() > 8) out.resize(8);
  if (out.size() == 8 || finders.size() > 30) return out;
  const auto in_triple = [&triples](const Finder& f) {
    for (const auto& t : triples)
      for (const Finder& g : t)
        if (g.c == f.c) return true;
    return false;
  };
  std::vector<cv::RotatedRect> pairs;
  for (std::size_t a = 0; a < finders.size(); ++a) {
    for (std::size_t b = a + 1; b < finders.size(); ++b) {
      const Finder &fa = finders[a], &fb = finders[b];
      if (in_triple(fa) || in_triple(fb)) continue;
      const double s = 0.5 * (fa.side + fb.side);
      if (std::max(fa.side, fb.side) > 1.6 * std::min(fa.side, fb.side)) continue;
      const cv::Point2f ab = fb.c - fa.c;
      const double d = std::hypot(ab.x, ab.y);
      // centres (n - 7) modules apart on a side, sqrt(2) x that across, for 21-41 modules
      if (d < 1.8 * s || d > 5.0 * s * std::sqrt(2.0)) continue;
      const cv::Point2f perp(-ab.y, ab.x);
      if (d <= 5.0 * s) {
        for (const float side : {1.0f, -1.0f})
          pairs.push_back(finder_square({fa.c, fb.c, fb.c + side * perp, fa.c + side * perp}, s));
      }
      if (d >= 1.8 * s * std::sqrt(2.0)) {
        const cv::Point2f mid = (fa.c + fb.c) * 0.5f;
        pairs.push_back(finder_square({fa.c, mid + 0.5f * perp, fb.c, mid - 0.5f * perp}, s));
      }
    }
  }
  tightest_first(&pairs);
  for (std::size_t i = 0; i < pairs.size() && out.size() < 8; ++i) out.push_back(pairs[i]);
  return out;
}

// Whether a contour is about a quadrilateral (its convex hull simplified to 4 corners) whose
// longest side is at most 1.8 times its shortest.
bool square_outline(const std::vector<cv::Point>& contour) {
  std::vector<cv::Point> hull, quad;
  cv::convexHull(contour, hull);
  cv::approxPolyDP(hull, quad, 0.04 * cv::arcLength(hull, true), true);
  if (quad.size() != 4) return false;
  double lo = 1e18, hi = 0.0;
  for (int i = 0; i < 4; ++i) {
    const double len = cv::norm(quad[static_cast<size_t>(i)] - quad[static_cast<size_t>((i + 1) % 4)]);
    lo = std::min(lo, len);
    hi = std::max(hi, len);
  }
  return lo > 0 && hi <= 1.8 * lo;
}

// Candidate label regions in full-resolution pixels, largest first.
std::vector<cv::RotatedRect> find_candidates(const cv::Mat& gray, const QrParams& p) {
  std::vector<cv::RotatedRect> out;
  const double min_side = 21.0 * p.min_module_px * 0.8;
  for (double scale = 1.0; scale >= 0.24; scale *= 0.5) {
    cv::Mat g;
    if (scale == 1.0) {
      g = gray;
    } else {
      cv::resize(gray, g, cv::Size(), scale, scale, cv::INTER_AREA);
    }
    if (g.cols < 32 || g.rows < 32) break;
    cv::Mat grad;
    cv::morphologyEx(g, grad, cv::MORPH_GRADIENT, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
    cv::Mat bin = grad > p.edge_threshold;
    cv::morphologyEx(bin, bin, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(bin, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
    // and the label's paper: bright blobs (the edge map merges a label that nearly fills a
    // small, textured face with that face's edges; its paper stands out on its own)
    if (scale == 1.0) {
      cv::Mat paper = g >= kPaperGrey;
      std::vector<std::vector<cv::Point>> sheets;
      cv::findContours(paper, sheets, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
      for (auto& c : sheets) contours.push_back(std::move(c));
    }
    for (const auto& c : contours) {
      if (c.size() < 4) continue;
      cv::RotatedRect r = cv::minAreaRect(c);
      const double w = r.size.width / scale, h = r.size.height / scale;
      if (std::min(w, h) < min_side || std::min(w, h) < 8.0 / scale) continue;
      // a label seen up to ~55 deg off: the sides of the quadrilateral its outline makes within
      // 1.8 of each other (seen slanted and turned it is a skewed quadrilateral, whose
      // bounding rectangle is longer: the default cell, seed 1, pick 8: 97 x 193 px around a
      // label of four sides 114-122 px), else those of its rectangle
      if (std::max(w, h) > 1.8 * std::min(w, h) && !square_outline(c)) continue;
      const double fill = cv::contourArea(c) / std::max(1.0, static_cast<double>(r.size.area()));
      if (fill < 0.45) continue;
      r.center = cv::Point2f(static_cast<float>((r.center.x + 0.5) / scale - 0.5),
                             static_cast<float>((r.center.y + 0.5) / scale - 0.5));
      r.size = cv::Size2f(static_cast<float>(w), static_cast<float>(h));
      out.push_back(r);
    }
  }
  const auto by_area = [](std::vector<cv::RotatedRect>* v) {
    std::sort(v->begin(), v->end(), [](const cv::RotatedRect& a, const cv::RotatedRect& b) {
      return a.size.area() > b.size.area();
    });
  };
  // drop near-duplicates (same centre, similar size) found at several scales
  std::vector<cv::RotatedRect> unique;
  const auto add_unique = [&unique](const std::vector<cv::RotatedRect>& v) {
    for (const auto& r : v) {
      bool dup = false;
      for (const auto& u : unique) {
        const double d = std::hypot(r.center.x - u.center.x, r.center.y - u.center.y);
        if (d < 0.25 * std::min(u.size.width, u.size.height) && r.size.area() > 0.5 * u.size.area()) {
          dup = true;
          break;
        }
      }
      if (!dup) unique.push_back(r);
    }
  };
  by_area(&out);
  add_unique(out);
  // symbols located by their finder patterns come after: they stand for labels the blobs missed
  if (p.finder_patterns) {
    std::vector<cv::RotatedRect> found = finder_candidates(gray, p);
    by_area(&found);
    add_unique(found);
  }
  return unique;
}

// The label's paper (the bright quadrilateral holding the symbol) around `center` in `gray`:
// four corners in clockwise image order, or false. The symbol's own corners follow from the
// quiet zone once the module count is known.
bool paper_quad(const cv::Mat& gray, const cv::Rect& roi, const cv::Point2f& center, double module_px,
                std::array<cv::Point2f, 4>* quad) {
  const cv::Mat g = gray(roi);
  std::vector<std::uint8_t> values(g.begin<std::uint8_t>(), g.end<std::uint8_t>());
  if (values.size() < 64) return false;
  std::nth_element(values.begin(), values.begin() + values.size() * 95 / 100, values.end());
  const double paper = values[values.size() * 95 / 100];
  // the region's rim is mostly what the label lies on: split halfway between it and the paper
  // where it is nearly as light (a label in half shade on light cardboard)
  std::vector<std::uint8_t> rim;
  for (int x = 0; x < g.cols; ++x) rim.push_back(g.at<std::uint8_t>(0, x)), rim.push_back(g.at<std::uint8_t>(g.rows - 1, x));
  for (int y = 1; y + 1 < g.rows; ++y) rim.push_back(g.at<std::uint8_t>(y, 0)), rim.push_back(g.at<std::uint8_t>(y, g.cols - 1));
  std::nth_element(rim.begin(), rim.begin() + rim.size() / 2, rim.end());
  const double around = rim[rim.size() / 2];
  cv::Mat bright = g > std::max(paper - 40.0, 0.5 * (paper + around));
  // fill the ink: close over ~3 modules
  const int k = std::max(3, static_cast<int>(std::lround(3.0 * module_px)) | 1);
  cv::morphologyEx(bright, bright, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_RECT, {k, k}));
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(bright, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE, roi.tl());
  for (const auto& c : contours) {
    if (cv::pointPolygonTest(c, center, false) < 0) continue;
    std::vector<cv::Point> hull, poly;
    cv::convexHull(c, hull);
    cv::approxPolyDP(hull, poly, 0.04 * cv::arcLength(hull, true), true);
    if (poly.size() != 4 || !cv::isContourConvex(poly)) return false;
    // clockwise on screen (y down): positive signed area in image coordinates
    if (cv::contourArea(poly, true) < 0) std::reverse(poly.begin(), poly.end());
    for (int i = 0; i < 4; ++i) (*quad)[i] = cv::Point2f(poly[i]);
    return true;
  }
  return false;
}

// The square [lo, hi]^2 of a grid whose square [0, size]^2 the quad `q` (TL, TR, BR, BL)
// shows, in the image: its corners in the same order.
std::array<cv::Point2f, 4> grid_square(const std::array<cv::Point2f, 4>& q, float size, float lo, float hi) {
  const std::vector<cv::Point2f> grid = {{0.f, 0.f}, {size, 0.f}, {size, size}, {0.f, size}};
  const cv::Matx33d H(cv::getPerspectiveTransform(grid, std::vector<cv::Point2f>(q.begin(), q.end())));
  std::array<cv::Point2f, 4> out;
  const cv::Point2f at[4] = {{lo, lo}, {hi, lo}, {hi, hi}, {lo, hi}};
  for (int i = 0; i < 4; ++i) {
    const cv::Vec3d v = H * cv::Vec3d(at[i].x, at[i].y, 1.0);
    out[i] = cv::Point2f(static_cast<float>(v[0] / v[2]), static_cast<float>(v[1] / v[2]));
  }
  return out;
}

// Symbol corners inside a label's paper quad (label grid 0..n+2q, symbol q..n+q).
std::array<cv::Point2f, 4> symbol_in_paper(const std::array<cv::Point2f, 4>& paper, int n, int q) {
  return grid_square(paper, static_cast<float>(n + 2 * q), static_cast<float>(q), static_cast<float>(n + q));
}

// The label's paper around a symbol's corners: the symbol grid 0..n grown by q modules each way.
std::array<cv::Point2f, 4> paper_around_symbol(const std::array<cv::Point2f, 4>& symbol, int n, int q) {
  return grid_square(symbol, static_cast<float>(n), static_cast<float>(-q), static_cast<float>(n + q));
}

// The label's paper warped face-on: a square of `side` px inside a margin of paper grey, the
// corner paper[0] at the top left. The decoder's own detector (without its CNN models) misses
// symbols that a slant or a turn skews, even crisp ones of 5-7 px per module, and reads them
// at once seen square.
cv::Mat rectified_paper(const cv::Mat& gray, const std::array<cv::Point2f, 4>& paper, int side) {
  const int margin = side / 8;
  const float a = static_cast<float>(margin), b = static_cast<float>(margin + side);
  const std::vector<cv::Point2f> square = {{a, a}, {b, a}, {b, b}, {a, b}};
  const cv::Mat H = cv::getPerspectiveTransform(std::vector<cv::Point2f>(paper.begin(), paper.end()), square);
  // the paper's grey (the margin continues it, so the quiet zone stays unbroken)
  std::vector<cv::Point> poly;
  for (const auto& c : paper) poly.emplace_back(cvRound(c.x), cvRound(c.y));
  const cv::Rect box = cv::boundingRect(poly) & cv::Rect(0, 0, gray.cols, gray.rows);
  double paper_grey = 255.0;
  if (box.area() > 0) {
    const cv::Mat region = gray(box);
    std::vector<std::uint8_t> v(region.begin<std::uint8_t>(), region.end<std::uint8_t>());
    std::nth_element(v.begin(), v.begin() + v.size() * 9 / 10, v.end());
    paper_grey = v[v.size() * 9 / 10];
  }
  cv::Mat out;
  cv::warpPerspective(gray, out, H, cv::Size(side + 2 * margin, side + 2 * margin), cv::INTER_AREA,
                      cv::BORDER_CONSTANT, cv::Scalar(paper_grey));
  // the warp samples outside the paper too: whatever lies around it becomes paper
  cv::Mat outside(out.size(), CV_8UC1, cv::Scalar(255));
  cv::rectangle(outside, cv::Rect(margin, margin, side, side), cv::Scalar(0), cv::FILLED);
  out.setTo(cv::Scalar(paper_grey), outside);
  return out;
}

bool inside(const std::array<cv::Point2f, 4>& quad, const cv::Point2f& q) {
  return cv::pointPolygonTest(std::vector<cv::Point2f>(quad.begin(), quad.end()), q, false) >= 0;
}

struct SymbolQuad {
  std::array<cv::Point2f, 4> corners;
  int modules = 0;
  double score = 0.0;
};

cv::Point2f quad_centre(const std::array<cv::Point2f, 4>& q) { return 0.25f * (q[0] + q[1] + q[2] + q[3]); }

// A decoded symbol located in `roi` by its finder patterns (where neither the corner locator
// nor the label's paper place it): each triple of finders, or, where one is covered (by a
// neighbour, a shadow's edge), each pair with the third on either side of the line through
// them (the pair a side's ends, either one the corner, or the diagonal's), at each module
// count, scored by structure_score (refined from kRefineFrom). Of the symbols that validate,
// the one holding `center` (the candidate the decode came from) or, if the region shows but
// one, that one; else none (two symbols: which one was read is not known).
std::optional<SymbolQuad> locate_by_finders(const cv::Mat& gray, const cv::Rect& roi, double module_guess,
                                            const std::vector<int>& module_counts, const QrParams& p,
                                            const cv::Point2f& center) {
  // binarized over about a finder's width at the guessed module size
  const int block = std::max(15, static_cast<int>(std::lround(8.0 * module_guess)));
  const std::vector<Finder> finders = find_finders(gray(roi), block, 7.0 * p.min_module_px,
                                                   cv::Point2f(static_cast<float>(roi.x), static_cast<float>(roi.y)));
  std::vector<SymbolQuad> symbols;  // distinct, each at its best score
  const auto consider = [&](const std::array<Finder, 3>& guess) {
    const std::array<Finder, 3> t = clockwise(guess);
    SymbolQuad best;
    for (int n : module_counts) {
      std::array<cv::Point2f, 4> c = symbol_from_finders(t, n);
      double sc = structure_score(gray, c, n);
      if (sc >= kRefineFrom && sc < p.min_structure) sc = refine_corners(gray, c, n, sc);
      if (sc > best.score) best = {c, n, sc};
    }
    if (best.score < p.min_structure) return;
    for (auto& s : symbols) {
      if (inside(s.corners, quad_centre(best.corners)) || inside(best.corners, quad_centre(s.corners))) {
        if (best.score > s.score) s = best;
        return;
      }
    }
    symbols.push_back(best);
  };
  for (const auto& t : finder_triples(finders)) consider(t);
  if (symbols.empty()) {
    for (std::size_t i = 0; i < finders.size(); ++i) {
      for (std::size_t j = i + 1; j < finders.size(); ++j) {
        const Finder &f = finders[i], &g = finders[j];
        if (std::max(f.side, g.side) > 1.6 * std::min(f.side, g.side)) continue;
        const cv::Point2f d = g.c - f.c;
        const double len = std::hypot(d.x, d.y), side = 0.5 * (f.side + g.side);
        // (as finder_triples spaces them, along a side or the diagonal)
        if (len < 1.8 * side || len > 25.0 * std::sqrt(2.0) * side) continue;
        const cv::Point2f perp(-d.y, d.x);
        for (const float sign : {1.0f, -1.0f}) {
          consider({f, g, Finder{f.c + sign * perp, side}});
          consider({g, f, Finder{g.c + sign * perp, side}});
          consider({Finder{0.5f * (f.c + g.c) + 0.5f * sign * perp, side}, f, g});
        }
      }
    }
  }
  if (symbols.size() == 1) return symbols.front();
  for (const auto& s : symbols)
    if (inside(s.corners, center)) return s;
  return std::nullopt;
}

}  // namespace

double refine_symbol_corners(const cv::Mat& gray, std::array<cv::Point2f, 4>& corners, int modules) {
  if (gray.empty() || gray.type() != CV_8UC1 || modules < 21) return 0.0;
  return refine_corners(gray, corners, modules, structure_score(gray, corners, modules));
}

namespace {

// The frame's image as 8-bit grey (BGR converted, grey as it is); empty for an empty image or
// any other type.
cv::Mat grey_of(const cv::Mat& bgr) {
  cv::Mat gray;
  if (bgr.empty() || bgr.depth() != CV_8U) return gray;
  if (bgr.channels() == 3) {
    cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  } else if (bgr.channels() == 1) {
    gray = bgr;
  }
  return gray;
}

// read_labels on the frame's image already made grey (grey_of)
std::vector<LabelReading> read_grey(const cv::Mat& gray, const Frame& frame, const QrParams& p,
                                    std::map<std::string, double>* timings_ms,
                                    std::vector<UnreadLabel>* unread = nullptr) {
  std::vector<LabelReading> out;
  if (gray.empty()) return out;
  const std::regex pattern(p.payload_regex.empty() ? std::string(".+") : p.payload_regex);
  cv::wechat_qrcode::WeChatQRCode decoder;
  cv::QRCodeDetector locator;
  const cv::Rect image(0, 0, gray.cols, gray.rows);

  auto t0 = Clock::now();
  const std::vector<cv::RotatedRect> candidates = find_candidates(gray, p);
  if (timings_ms) {
    (*timings_ms)["candidates"] += ms_since(t0);
    (*timings_ms)["candidate_count"] += static_cast<double>(candidates.size());
  }
  t0 = Clock::now();
  int tried = 0, ladders = 0;
  // a point on a symbol already read
  const auto on_a_reading = [&out](const cv::Point2f& q) {
    return std::any_of(out.begin(), out.end(), [&](const LabelReading& r) { return inside(r.corners_px, q); });
  };
  // decodes the region of one candidate and, where its symbol is placed and validated, adds
  // the reading to `out`
  const auto try_candidate = [&](const cv::RotatedRect& cand) {
    // region with a margin for the quiet zone, scaled up so that modules have >= 4 px
    cv::Rect roi = cand.boundingRect();
    const int margin = static_cast<int>(0.25 * std::max(roi.width, roi.height)) + 6;
    roi = cv::Rect(roi.x - margin, roi.y - margin, roi.width + 2 * margin, roi.height + 2 * margin) & image;
    if (roi.width < 16 || roi.height < 16) return;
    const double module_guess = std::min(cand.size.width, cand.size.height) / 25.0;
    // small modules scaled up; large regions scaled down to ~4 px per module (the decoder's
    // time grows with the region, and fails slowly on clutter)
    const double up = module_guess < 2.5 ? 2.0 : (module_guess > 8.0 ? 4.0 / module_guess : 1.0);
    // a region of the image at scale s
    const auto scaled = [&gray](const cv::Rect& r, double s) {
      if (s == 1.0) return gray(r).clone();
      cv::Mat out;
      cv::resize(gray(r), out, cv::Size(), s, s, s > 1.0 ? cv::INTER_CUBIC : cv::INTER_AREA);
      return out;
    };
    const cv::Mat crop = scaled(roi, up);
    const auto decode = [&decoder](const cv::Mat& img) {
      try {
        return decoder.detectAndDecode(img);
      } catch (const cv::Exception&) {
        return std::vector<std::string>{};
      }
    };
    // the label's paper, seen square first: a crisp symbol reads at once that way, where the
    // region as seen can cost the decoder 100s of ms to fail on
    cv::Rect tight;
    std::array<cv::Point2f, 4> paper;
    const bool have_paper = paper_quad(gray, roi, cand.center, module_guess, &paper);
    std::vector<std::string> texts;
    if (have_paper && p.rectify) texts = decode(rectified_paper(gray, paper, 125));
    const bool read_on_paper = !texts.empty();  // (the payload is the paper's own symbol's)
    if (texts.empty()) texts = decode(crop);
    // clutter around the label (box edges, shadows) can defeat the decoder's binarizer: retry
    // on the label's paper alone
    if (texts.empty() && have_paper) {
      tight = cv::boundingRect(std::vector<cv::Point2f>(paper.begin(), paper.end()));
      const int m = static_cast<int>(std::ceil(2.0 * module_guess)) + 2;
      tight = cv::Rect(tight.x - m, tight.y - m, tight.width + 2 * m, tight.height + 2 * m) & image;
      if (tight.width < 16 || tight.height < 16) tight = cv::Rect();
    }
    const auto decode_at = [&](const cv::Rect& r, double s) { return decode(scaled(r, s)); };
    if (texts.empty() && tight.area() > 0) texts = decode_at(tight, up);
    // WeChat's detector (without its CNN models) misses small symbols at one scale and reads
    // them at another, not monotonically: rendered labels of 3-4 px per module failed at 1x
    // and 2x and read at 1.5x or 3x. A ladder of scales for the largest candidates
    if (texts.empty() && module_guess < 6.0 && ladders < p.scale_ladder) {
      ++ladders;
      for (const double s : {1.5, 2.0, 3.0}) {
        if (std::abs(s - up) < 1e-9) continue;
        for (const cv::Rect& r : {roi, tight}) {
          if (r.area() == 0 || s * std::max(r.width, r.height) > 1000.0) continue;
          texts = decode_at(r, s);
          if (!texts.empty()) break;
        }
        if (!texts.empty()) break;
      }
    }
    if (texts.size() != 1 || texts[0].empty()) return;  // none, or ambiguous
    const std::string& payload = texts[0];
    if (!std::regex_match(payload, pattern)) return;
    // the symbol's corners in the region (TL, TR, BR, BL)
    std::vector<cv::Point2f> quad;
    bool located = false;
    double scale = up;
    // the locator wants larger modules than the decoder: retry on the region scaled up
    for (int attempt = 0; attempt < 2 && !located; ++attempt) {
      cv::Mat region = crop;
      if (attempt == 1) {
        scale = 2.0 * up;
        cv::resize(gray(roi), region, cv::Size(), scale, scale, cv::INTER_CUBIC);
      }
      try {
        located = locator.detect(region, quad) && quad.size() == 4;
      } catch (const cv::Exception&) {
        located = false;
      }
    }
    LabelReading reading;
    reading.payload = payload;
    reading.camera = frame.camera;
    const std::vector<int> module_counts = candidate_modules(payload);
    int modules = 0;
    double best = 0.0;
    bool placed_on_paper = false;  // the corners from the paper quad
    if (located) {
      for (int i = 0; i < 4; ++i) {
        reading.corners_px[i] = cv::Point2f(static_cast<float>((quad[i].x + 0.5) / scale - 0.5 + roi.x),
                                            static_cast<float>((quad[i].y + 0.5) / scale - 0.5 + roi.y));
      }
      for (int n : module_counts) {
        const double sc = structure_score(gray, reading.corners_px, n);
        if (sc > best) {
          best = sc;
          modules = n;
        }
      }
    }
    if (best < p.min_structure && have_paper) {
      // the locator failed or disagrees with the symbol: the label's paper quad, in each of its
      // four rotations, at each module count
      for (int n : module_counts) {
        const auto sym = symbol_in_paper(paper, n, p.quiet_zone_modules);
        for (int rot = 0; rot < 4; ++rot) {
          std::array<cv::Point2f, 4> c;
          for (int i = 0; i < 4; ++i) c[i] = sym[(i + rot) % 4];
          const double sc = structure_score(gray, c, n);
          if (sc > best) {
            best = sc;
            modules = n;
            reading.corners_px = c;
            placed_on_paper = true;
          }
        }
      }
    }
    // (a symbol that the structure almost confirms: its corners are a little off)
    if (modules > 0 && best < p.min_structure && best >= kRefineFrom) {
      best = refine_corners(gray, reading.corners_px, modules, best);
    }
    if (best < p.min_structure && p.finder_locate) {
      // neither: a neighbour covering a corner of the paper, or the paper in shade beside lit
      // cardboard. The symbol from its own three finder patterns in the region
      if (const auto symbol = locate_by_finders(gray, roi, module_guess, module_counts, p, cand.center)) {
        best = symbol->score;
        reading.corners_px = symbol->corners;
        modules = symbol->modules;
        placed_on_paper = false;
      }
    }
    if (modules == 0 || best < p.min_structure) return;
    // plausible geometry: convex, sides within 1:3 of each other, modules large enough
    std::vector<cv::Point2f> poly(reading.corners_px.begin(), reading.corners_px.end());
    if (!cv::isContourConvex(poly)) return;
    double side_min = 1e9, side_max = 0.0, side_sum = 0.0;
    for (int i = 0; i < 4; ++i) {
      const cv::Point2f d = reading.corners_px[(i + 1) % 4] - reading.corners_px[i];
      const double len = std::hypot(d.x, d.y);
      side_min = std::min(side_min, len);
      side_max = std::max(side_max, len);
      side_sum += len;
    }
    if (side_max > 3.0 * side_min) return;
    reading.module_px = side_sum / 4.0 / modules;
    if (reading.module_px < p.min_module_px) return;
    // the symbol placed is the one read? A region holding two labels can decode one and place
    // the other (the default cell, seed 9: a neighbour's payload placed on the target's
    // symbol). The placed symbol, seen square, decoded again: another payload is that
    // symbol's own (the first one's symbol is met again by its own candidate). Not where the
    // payload came from the paper seen square and the corners from that paper: that decode was
    // this one
    if (!(read_on_paper && placed_on_paper)) {
      const auto again =
          decode(rectified_paper(gray, paper_around_symbol(reading.corners_px, modules, p.quiet_zone_modules), 125));
      if (again.size() == 1 && !again[0].empty() && again[0] != reading.payload) {
        const std::vector<int> counts = candidate_modules(again[0]);
        if (!std::regex_match(again[0], pattern) || std::find(counts.begin(), counts.end(), modules) == counts.end())
          return;
        reading.payload = again[0];
      }
    }
    reading.center_px = quad_centre(reading.corners_px);
    // (a symbol already read, placed again from another candidate)
    if (on_a_reading(reading.center_px)) return;
    // pose of the symbol (x toward TR, y toward TL from BL, z toward the camera)
    if (p.label_size > 0.0) {
      const double s = p.label_size * modules / (modules + 2.0 * p.quiet_zone_modules);
      const std::vector<cv::Point3d> object = {
          {-s / 2, s / 2, 0}, {s / 2, s / 2, 0}, {s / 2, -s / 2, 0}, {-s / 2, -s / 2, 0}};
      std::vector<cv::Point2d> img;
      for (const auto& c : reading.corners_px) img.emplace_back(c.x, c.y);
      std::vector<cv::Mat> rvecs, tvecs;
      int solutions = 0;
      try {
        solutions = cv::solvePnPGeneric(object, img, cv::Mat(frame.model.K), frame.model.dist, rvecs, tvecs,
                                        false, cv::SOLVEPNP_IPPE_SQUARE);
      } catch (const cv::Exception&) {
        solutions = 0;
      }
      // the poses (best first) that fit the corners within max_reprojection_px and face the
      // camera: the first is the label's pose, a second its mirror
      std::vector<Eigen::Isometry3d> fits;
      for (int k = 0; k < solutions && k < 2; ++k) {
        const cv::Vec3d rvec(rvecs[k].ptr<double>()), tvec(tvecs[k].ptr<double>());
        if (tvec[2] <= 0.0) continue;
        std::vector<cv::Point2d> back;
        cv::projectPoints(object, rvec, tvec, cv::Mat(frame.model.K), frame.model.dist, back);
        double err = 0.0;
        for (int i = 0; i < 4; ++i) err = std::max(err, std::hypot(back[i].x - img[i].x, back[i].y - img[i].y));
        cv::Matx33d R;
        cv::Rodrigues(rvec, R);
        Eigen::Isometry3d X_CL = Eigen::Isometry3d::Identity();
        for (int r = 0; r < 3; ++r) {
          for (int c = 0; c < 3; ++c) X_CL.linear()(r, c) = R(r, c);
          X_CL.translation()(r) = tvec[r];
        }
        // the normal must face the camera
        const bool facing = X_CL.linear().col(2).dot(X_CL.translation()) < 0.0;
        if (err <= p.max_reprojection_px && facing) fits.push_back(frame.X_WC * X_CL);
      }
      if (!fits.empty()) reading.X_WL = fits[0];
      if (fits.size() > 1) reading.X_WL_mirror = fits[1];
    }
    out.push_back(std::move(reading));
  };
  for (const auto& cand : candidates) {
    if (tried >= p.max_candidates) break;
    // already read: a candidate inside a decoded symbol
    if (on_a_reading(cand.center)) continue;
    ++tried;
    try_candidate(cand);
  }
  // label paper seen but not read: where a shadow's edge or a neighbour cuts the paper, no
  // candidate stands for the whole label (the blobs of contrast split at the cut, the one over
  // the lit part is not square). One more look at each of the largest such papers, at a window
  // round it as wide as twice its longest side: the label may go on under the cut on any side
  if (unread) unread->clear();
  std::vector<UnreadLabel> blobs;
  if (unread || p.unread_looks > 0) blobs = find_unread_labels(gray, out, p.quiet_zone_modules);
  const std::size_t read_before = out.size();
  int looks = 0;
  for (const UnreadLabel& u : blobs) {
    if (looks >= p.unread_looks) break;
    if (on_a_reading(u.center_px)) continue;  // read by an earlier look
    // too little paper to read, or paper that the image's border cuts (it goes on out of view)
    const cv::Rect box = cv::boundingRect(u.outline_px);
    if (u.area_px < kLookMinAreaPx || box.x <= 1 || box.y <= 1 || box.br().x >= gray.cols - 1 ||
        box.br().y >= gray.rows - 1)
      continue;
    const cv::RotatedRect r = cv::minAreaRect(u.outline_px);
    const float side = 2.0f * std::max(r.size.width, r.size.height);
    ++looks;
    try_candidate(cv::RotatedRect(u.center_px, cv::Size2f(side, side), 0.0f));
  }
  if (timings_ms) {
    (*timings_ms)["unread_looks"] += looks;
    (*timings_ms)["unread_reads"] += static_cast<double>(out.size() - read_before);
  }
  if (unread) *unread = out.size() == read_before ? std::move(blobs) : find_unread_labels(gray, out, p.quiet_zone_modules);
  if (timings_ms) {
    (*timings_ms)["decode"] += ms_since(t0);
    (*timings_ms)["decode_tries"] += tried;
  }
  return out;
}

}  // namespace

std::vector<LabelReading> read_labels(const Frame& frame, const QrParams& p,
                                      std::map<std::string, double>* timings_ms) {
  return read_grey(grey_of(frame.bgr), frame, p, timings_ms);
}

QrPipeline::QrPipeline(QrParams params) : params_(std::move(params)) {
  if (params_.cameras.empty()) throw std::invalid_argument("qr: no cameras named");
  if (params_.label_size < 0.0 || params_.quiet_zone_modules < 0 || params_.min_module_px <= 0.0 ||
      params_.max_candidates < 1 || params_.min_structure < 0.0 || params_.min_structure > 1.0)
    throw std::invalid_argument("qr: parameter out of range");
  try {
    std::regex check(params_.payload_regex);
  } catch (const std::regex_error& e) {
    throw std::invalid_argument("qr: payload_regex: " + std::string(e.what()));
  }
}

namespace {

// find_unread_labels with the paper's pixels given (`paper`, CV_8UC1 0/255, gray's size)
std::vector<UnreadLabel> unread_paper(const cv::Mat& gray, const cv::Mat& paper, const std::vector<LabelReading>& read,
                                      int quiet_zone_modules, double min_area_px) {
  std::vector<UnreadLabel> out;
  cv::Mat sheet;
  cv::morphologyEx(paper, sheet, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_ELLIPSE, {9, 9}));
  std::vector<std::vector<cv::Point>> blobs;
  cv::findContours(sheet, blobs, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  // the papers of the symbols read: their quiet zone and one module more
  std::vector<std::array<cv::Point2f, 4>> read_papers;
  for (const LabelReading& r : read) {
    const auto& q = r.corners_px;
    const double side = 0.25 * (cv::norm(q[1] - q[0]) + cv::norm(q[2] - q[1]) + cv::norm(q[3] - q[2]) +
                                cv::norm(q[0] - q[3]));
    // (module_px is the mean side over the module count)
    const int modules = r.module_px > 0 ? static_cast<int>(std::lround(side / r.module_px)) : 21;
    read_papers.push_back(paper_around_symbol(q, modules, quiet_zone_modules + 1));
  }
  for (const auto& blob : blobs) {
    std::vector<cv::Point> hull;
    cv::convexHull(blob, hull);
    const double hull_area = cv::contourArea(hull);
    if (hull_area < min_area_px || cv::contourArea(blob) < 0.5 * hull_area) continue;
    const cv::Rect box = cv::boundingRect(hull) & cv::Rect(0, 0, gray.cols, gray.rows);
    if (box.area() == 0) continue;
    cv::Mat in_hull = cv::Mat::zeros(box.size(), CV_8UC1);
    std::vector<cv::Point> local;
    for (const cv::Point& v : hull) local.push_back(v - box.tl());
    cv::fillConvexPoly(in_hull, local, cv::Scalar(255));
    const double n = cv::countNonZero(in_hull);
    if (n < 1) continue;
    const cv::Mat g = gray(box);
    const cv::Mat paper_in_hull = paper(box) & in_hull;
    if (cv::countNonZero(paper_in_hull) < 0.3 * n) continue;
    const double paper_grey = cv::mean(g, paper_in_hull)[0];
    const double ink_n = cv::countNonZero((g < 0.5 * paper_grey) & in_hull);
    if (ink_n < 0.08 * n) continue;
    const cv::Moments m = cv::moments(hull);
    if (m.m00 <= 0) continue;
    const cv::Point2f centre(static_cast<float>(m.m10 / m.m00), static_cast<float>(m.m01 / m.m00));
    if (std::any_of(read_papers.begin(), read_papers.end(),
                    [&](const std::array<cv::Point2f, 4>& q) { return inside(q, centre); }))
      continue;
    UnreadLabel u;
    for (const cv::Point& v : hull) u.outline_px.emplace_back(static_cast<float>(v.x), static_cast<float>(v.y));
    u.center_px = centre;
    u.area_px = hull_area;
    out.push_back(std::move(u));
  }
  std::sort(out.begin(), out.end(), [](const UnreadLabel& a, const UnreadLabel& b) { return a.area_px > b.area_px; });
  return out;
}

}  // namespace

std::vector<UnreadLabel> find_unread_labels(const cv::Mat& gray, const std::vector<LabelReading>& read,
                                            int quiet_zone_modules, double min_area_px) {
  if (gray.empty() || gray.type() != CV_8UC1) return {};
  return unread_paper(gray, gray >= kPaperGrey, read, quiet_zone_modules, min_area_px);
}

std::vector<UnreadLabel> find_unread_labels(const Frame& frame, int paper_grey) {
  const cv::Mat gray = grey_of(frame.bgr);
  if (gray.empty()) return {};
  cv::Mat paper = gray >= paper_grey;
  if (frame.bgr.channels() == 3) {
    cv::Mat hsv, channels[3];
    cv::cvtColor(frame.bgr, hsv, cv::COLOR_BGR2HSV);
    cv::split(hsv, channels);
    paper &= channels[1] <= kPaperSaturation;
  }
  std::vector<UnreadLabel> out = unread_paper(gray, paper, {}, 2, 400.0);
  for (UnreadLabel& u : out) u.camera = frame.camera;
  return out;
}

PerceptionResult QrPipeline::run(const PerceptionInput& input) const {
  if (!input.calibration) throw std::invalid_argument("qr: no calibration given");
  const auto t0 = Clock::now();
  PerceptionResult result;
  result.pipeline = name();
  for (const auto& camera : params_.cameras) {
    const auto frames = input.frames_of(camera);
    if (frames.empty()) result.flags.push_back("no_frame: " + camera);
    for (const Frame* f : frames) {
      const cv::Mat gray = grey_of(f->bgr);
      std::vector<UnreadLabel> unread;
      auto labels = read_grey(gray, *f, params_, &result.timings_ms, &unread);
      for (UnreadLabel& u : unread) {
        u.camera = f->camera;
        result.unread_labels.push_back(std::move(u));
      }
      for (auto& l : labels) result.labels.push_back(std::move(l));
    }
  }
  if (result.labels.empty()) result.flags.push_back("no_labels");
  result.timings_ms["total"] = ms_since(t0);
  return result;
}

std::optional<int> destination_bin(const std::string& payload) {
  std::size_t start = 0;
  while (start <= payload.size()) {
    std::size_t end = payload.find(';', start);
    if (end == std::string::npos) end = payload.size();
    const std::string field = payload.substr(start, end - start);
    if (field.rfind("BIN:", 0) == 0) {
      const std::string id = field.substr(4);
      if (id.empty() || id.size() > 9 ||
          !std::all_of(id.begin(), id.end(), [](char c) { return c >= '0' && c <= '9'; }))
        return std::nullopt;
      return std::stoi(id);
    }
    start = end + 1;
  }
  return std::nullopt;
}

int choose_bin(const std::optional<std::string>& payload, const std::vector<int>& bins,
               int reject_bin) {
  if (!payload) return reject_bin;
  const auto id = destination_bin(*payload);
  if (!id || std::find(bins.begin(), bins.end(), *id) == bins.end()) return reject_bin;
  return *id;
}

}  // namespace twinpick::perception
