// perception::fit_line_huber: the robust line stereo_quad fits to a face's side.
#include <catch2/catch.hpp>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>
#include <stdexcept>
#include <vector>

#include "perception/line_fit.h"

namespace twinpick::perception {
namespace {

constexpr double kPi = 3.14159265358979323846;

// perpendicular distance of p from the line (vx, vy, x0, y0)
double distance(const cv::Vec4f& line, const cv::Point2d& p) {
  return std::abs((p.x - line[2]) * line[1] - (p.y - line[3]) * line[0]);
}

// angle between the line's direction and (cos a, sin a), folded into [0, pi/2]
double angle_off(const cv::Vec4f& line, double a) {
  const double c = std::cos(a), s = std::sin(a);
  return std::atan2(std::abs(line[0] * s - line[1] * c), std::abs(line[0] * c + line[1] * s));
}

// the Huber loss of the points' distances from the line
double huber_loss(const cv::Vec4f& line, const std::vector<cv::Point2f>& pts, double c = 1.345) {
  double sum = 0.0;
  for (const auto& p : pts) {
    const double r = distance(line, p);
    sum += r <= c ? 0.5 * r * r : c * (r - 0.5 * c);
  }
  return sum;
}

// n points along a side from p0 at angle a, 1 px apart, with Gaussian noise across it
std::vector<cv::Point2f> side(cv::Point2d p0, double a, int n, double sigma, std::mt19937* rng) {
  std::normal_distribution<double> noise(0.0, sigma);
  std::vector<cv::Point2f> pts;
  for (int i = 0; i < n; ++i) {
    const double across = sigma > 0 ? noise(*rng) : 0.0;
    pts.emplace_back(static_cast<float>(p0.x + i * std::cos(a) - across * std::sin(a)),
                     static_cast<float>(p0.y + i * std::sin(a) + across * std::cos(a)));
  }
  return pts;
}

TEST_CASE("fit_line_huber: points on a line give that line, at any angle") {
  std::mt19937 rng(1);
  for (double deg : {0.0, 17.0, 45.0, 89.0, 90.0, 133.0, 179.5}) {
    const double a = deg * kPi / 180.0;
    const cv::Point2d p0(300.5, 200.25);
    const cv::Vec4f line = fit_line_huber(side(p0, a, 40, 0.0, &rng));
    INFO(deg << " deg");
    CHECK(std::hypot(line[0], line[1]) == Approx(1.0).margin(1e-6));
    CHECK(angle_off(line, a) < 1e-5);
    CHECK(distance(line, p0) < 1e-3);
    CHECK(distance(line, p0 + 39.0 * cv::Point2d(std::cos(a), std::sin(a))) < 1e-3);
  }
}

TEST_CASE("fit_line_huber: edge points a neighbour's edge pulled off barely move it") {
  // a side 60 px long with 0.3 px of noise, and 8 of its points (13 %) taken by a stronger edge
  // 3-4 px away: least squares tilts toward them, the Huber fit stays on the side
  std::mt19937 rng(7);
  const double a = 0.3;
  const cv::Point2d p0(100.0, 50.0);
  std::vector<cv::Point2f> pts = side(p0, a, 60, 0.3, &rng);
  const cv::Point2d n(-std::sin(a), std::cos(a));
  for (int i = 40; i < 48; ++i) pts[i] += cv::Point2f(static_cast<float>(3.5 * n.x), static_cast<float>(3.5 * n.y));
  const cv::Vec4f huber = fit_line_huber(pts);
  cv::Vec4f l2;
  cv::fitLine(pts, l2, cv::DIST_L2, 0, 0.01, 0.01);
  const cv::Point2d end = p0 + 59.0 * cv::Point2d(std::cos(a), std::sin(a));
  // (the two ends of the side: where the corners are intersected)
  const double huber_off = std::max(distance(huber, p0), distance(huber, end));
  const double l2_off = std::max(distance(l2, p0), distance(l2, end));
  INFO("huber " << huber_off << " px, least squares " << l2_off << " px");
  CHECK(huber_off < 0.6 * l2_off);
}

TEST_CASE("fit_line_huber: a Huber loss no higher than cv::fitLine's, and often lower") {
  // cv::fitLine keeps the best of 20 random restarts by the sum of distances, each stopped at
  // 0.01 rad and 0.01 px: near the Huber minimum, not at it
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> angle(0.0, kPi);
  std::uniform_int_distribution<int> outliers(0, 6);
  int lower = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const double a = angle(rng);
    const cv::Point2d p0(640.0, 360.0);
    std::vector<cv::Point2f> pts = side(p0, a, 30 + trial % 50, 0.4, &rng);
    const int k = outliers(rng);
    for (int i = 0; i < k; ++i) pts[static_cast<std::size_t>(3 * i + 1)].y += 2.5f + static_cast<float>(i);
    const cv::Vec4f mine = fit_line_huber(pts);
    cv::Vec4f theirs;
    cv::fitLine(pts, theirs, cv::DIST_HUBER, 0, 0.01, 0.01);
    INFO("trial " << trial);
    const double l_mine = huber_loss(mine, pts), l_theirs = huber_loss(theirs, pts);
    CHECK(l_mine <= l_theirs * (1.0 + 1e-6) + 1e-9);
    // and the same line, near enough: within 0.05 rad and 0.5 px of it
    CHECK(angle_off(mine, std::atan2(theirs[1], theirs[0])) < 0.05);
    CHECK(distance(mine, cv::Point2d(theirs[2], theirs[3])) < 0.5);
    if (l_mine < 0.99 * l_theirs) ++lower;
  }
  INFO(lower << " of 200 lower by more than 1 %");
  CHECK(lower > 20);
}

TEST_CASE("fit_line_huber: fewer than two points is an error, not a line") {
  CHECK_THROWS_AS(fit_line_huber({}), std::invalid_argument);
  CHECK_THROWS_AS(fit_line_huber({cv::Point2f(1.0f, 2.0f)}), std::invalid_argument);
  const cv::Vec4f two = fit_line_huber({cv::Point2f(0.0f, 0.0f), cv::Point2f(0.0f, 5.0f)});
  CHECK(std::abs(two[1]) == Approx(1.0));
}

}  // namespace
}  // namespace twinpick::perception
