#include "perception/line_fit.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace twinpick::perception {

cv::Vec4f fit_line_huber(const std::vector<cv::Point2f>& points, double c) {
  const std::size_t n = points.size();
  if (n < 2) throw std::invalid_argument("fit_line_huber: needs at least 2 points, got " + std::to_string(n));
  constexpr int kMaxIterations = 50;
  constexpr double kAngleTol = 1e-5;   // rad
  constexpr double kOffsetTol = 1e-4;  // px
  std::vector<double> w(n, 1.0);
  double vx = 1.0, vy = 0.0, x0 = 0.0, y0 = 0.0;
  for (int it = 0; it < kMaxIterations; ++it) {
    // weighted centroid and scatter; the direction is the scatter's major axis
    double sw = 0.0, sx = 0.0, sy = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      sw += w[i];
      sx += w[i] * points[i].x;
      sy += w[i] * points[i].y;
    }
    const double mx = sx / sw, my = sy / sw;
    double sxx = 0.0, sxy = 0.0, syy = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      const double dx = points[i].x - mx, dy = points[i].y - my;
      sxx += w[i] * dx * dx;
      sxy += w[i] * dx * dy;
      syy += w[i] * dy * dy;
    }
    const double angle = 0.5 * std::atan2(2.0 * sxy, sxx - syy);
    const double nvx = std::cos(angle), nvy = std::sin(angle);
    // change since the last iteration: the angle between the directions, and how far the new
    // centroid lies off the old line
    const double turn =
        it == 0 ? 1.0 : std::atan2(std::abs(nvx * vy - nvy * vx), std::abs(nvx * vx + nvy * vy));
    const double shift = it == 0 ? 1.0 : std::abs((mx - x0) * vy - (my - y0) * vx);
    vx = nvx, vy = nvy, x0 = mx, y0 = my;
    if (turn < kAngleTol && shift < kOffsetTol) break;
    // Huber weights of the perpendicular distances
    for (std::size_t i = 0; i < n; ++i) {
      const double r = std::abs((points[i].x - x0) * vy - (points[i].y - y0) * vx);
      w[i] = r <= c ? 1.0 : c / r;
    }
  }
  return {static_cast<float>(vx), static_cast<float>(vy), static_cast<float>(x0), static_cast<float>(y0)};
}

}  // namespace twinpick::perception
