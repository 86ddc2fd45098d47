// Robust straight-line fit to 2-D points (image edges), deterministic.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

namespace twinpick::perception {

// The line minimizing the Huber loss of the points' perpendicular distances (c in the points'
// unit, px; 1.345 is cv::fitLine's default for DIST_HUBER), by iteratively reweighted least
// squares from the least-squares line, until the direction moves less than 1e-5 rad and the line
// less than 1e-4 px. Returns (vx, vy, x0, y0) as cv::fitLine does: a unit direction and a point
// on the line (the weighted centroid). cv::fitLine's robust fit keeps the best of 20 restarts
// from random subsets of 10 points, by the sum of distances, each stopped at 0.01 rad and
// 0.01 px: its line lies near this one, with a Huber loss as low or higher on 200 random sides
// (tests/perception/line_fit_test.cc), and takes about 25 times as long (27 against 1.1 us for
// a side of 60 points, BM_FitLineOpenCV and BM_FitLineHuber).
// Throws std::invalid_argument for fewer than 2 points.
cv::Vec4f fit_line_huber(const std::vector<cv::Point2f>& points, double c = 1.345);

}  // namespace twinpick::perception
