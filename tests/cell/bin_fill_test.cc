// The bin's fill: where the cell drops the next parcel into a bin no camera sees.
#include "control/cell/bin_fill.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace twinpick::cell {
namespace {

using Catch::Matchers::Contains;
using Eigen::Vector2d;
using Eigen::Vector3d;

// the default cell's reject bin: inner floor 0.384 x 0.334 m centred at (-0.45, -0.4); the robot
// at the origin, so the fill corner is the floor's (-0.258, -0.233)
BinFill reject_bin() { return BinFill(Vector3d(-0.45, -0.4, 0), Vector2d(0.384, 0.334), 0.007, Vector2d(0, 0)); }

// two outlines (centre, yaw 0 or pi/2, length x width) overlap
bool overlap(const BinFill::Place& a, Vector2d sa, const BinFill::Place& b, Vector2d sb) {
  if (std::abs(std::sin(a.yaw)) > 0.5) sa = sa.reverse().eval();
  if (std::abs(std::sin(b.yaw)) > 0.5) sb = sb.reverse().eval();
  const Vector2d d = (a.p_W - b.p_W).cwiseAbs();
  return d.x() < (sa.x() + sb.x()) / 2 - 1e-9 && d.y() < (sa.y() + sb.y()) / 2 - 1e-9;
}

TEST_CASE("bin fill: the first parcel goes into the corner nearest the robot, snug against both walls", "[unit]") {
  const BinFill fill = reject_bin();
  const std::vector<BinFill::Place> places = fill.places(0.17, 0.12);
  REQUIRE(places.size() == 2);  // one per yaw, both on the floor
  for (const auto& p : places) {
    CHECK(p.base == 0.0);
    CHECK(p.support == 1.0);
  }
  const BinFill::Place& best = places.front();
  const Vector2d half = std::abs(std::sin(best.yaw)) > 0.5 ? Vector2d(0.06, 0.085) : Vector2d(0.085, 0.06);
  // the floor's corner nearest the origin is (-0.258, -0.233): the outline keeps 7 mm from it
  CHECK(best.p_W.x() == Approx(-0.258 - 0.007 - half.x()).margin(1e-9));
  CHECK(best.p_W.y() == Approx(-0.233 - 0.007 - half.y()).margin(1e-9));
  // both rest on the floor: the first is the one at the yaw the parcel comes at (mod pi)
  CHECK(best.yaw == 0.0);
  CHECK(fill.places(0.17, 0.12, 2.0).front().yaw == Approx(M_PI / 2));
  CHECK(fill.places(0.17, 0.12, -2.8).front().yaw == 0.0);
}

TEST_CASE("bin fill: parcels lie side by side on the floor before any lies on another", "[unit]") {
  BinFill fill = reject_bin();
  const Vector2d footprint(0.12, 0.09);  // with margin
  std::vector<BinFill::Place> placed;
  // 0.384 x 0.334 holds 3 x 3 of 0.12 x 0.09 at either yaw (and 9 is what fits at one)
  for (int i = 0; i < 9; ++i) {
    const std::vector<BinFill::Place> places = fill.places(footprint.x(), footprint.y());
    REQUIRE_FALSE(places.empty());
    const BinFill::Place p = places.front();
    INFO("parcel " << i << " at (" << p.p_W.transpose() << "), yaw " << p.yaw);
    CHECK(p.base == 0.0);
    for (const auto& q : placed) CHECK_FALSE(overlap(p, footprint, q, footprint));
    // inside the walls
    const Vector2d half = (std::abs(std::sin(p.yaw)) > 0.5 ? Vector2d(footprint.reverse()) : footprint) / 2;
    CHECK(p.p_W.x() - half.x() >= -0.45 - 0.192 + 0.007 - 1e-9);
    CHECK(p.p_W.x() + half.x() <= -0.45 + 0.192 - 0.007 + 1e-9);
    CHECK(p.p_W.y() - half.y() >= -0.4 - 0.167 + 0.007 - 1e-9);
    CHECK(p.p_W.y() + half.y() <= -0.4 + 0.167 - 0.007 + 1e-9);
    fill.add(p, footprint.x(), footprint.y(), 0.05);
    placed.push_back(p);
  }
  CHECK(fill.top() == Approx(0.05));
  // the floor is full: the tenth lies on the first layer, wholly held
  const std::vector<BinFill::Place> next = fill.places(footprint.x(), footprint.y());
  REQUIRE_FALSE(next.empty());
  CHECK(next.front().base == Approx(0.05));
  CHECK(next.front().support == Approx(1.0));
}

TEST_CASE("bin fill: a long parcel lies along the side it fits, and one larger than the floor has no place", "[unit]") {
  const BinFill fill = reject_bin();
  // 0.36 m long fits along x (0.384 - 2 x 0.007 = 0.37) only
  const std::vector<BinFill::Place> places = fill.places(0.36, 0.05);
  REQUIRE(places.size() == 1);
  CHECK(places.front().yaw == 0.0);
  CHECK(fill.places(0.40, 0.05).empty());
  CHECK(fill.places(0.36, 0.33).empty());
}

TEST_CASE("bin fill: a parcel dropped askew raises the cells its outline covers", "[unit]") {
  BinFill fill = reject_bin();
  BinFill::Place p;
  p.p_W = Vector2d(-0.45, -0.4);
  p.yaw = M_PI / 4;
  p.base = 0.0;
  fill.add(p, 0.2, 0.04, 0.06);
  // along its diagonal: covered; across it, 5 cm out: not
  CHECK(fill.rest_height(Vector2d(-0.45 + 0.06, -0.4 + 0.06), 0, 0.012, 0.012) == Approx(0.06));
  CHECK(fill.rest_height(Vector2d(-0.45 + 0.05, -0.4 - 0.05), 0, 0.012, 0.012) == 0.0);
  // what lies over it rests on it, partly held
  const std::vector<BinFill::Place> places = fill.places(0.36, 0.3);
  REQUIRE_FALSE(places.empty());
  CHECK(places.front().base == Approx(0.06));
  CHECK(places.front().support < 0.5);
}

TEST_CASE("bin fill: a floor or cell that is not positive is refused with its size", "[unit]") {
  CHECK_THROWS_WITH(BinFill(Vector3d::Zero(), Vector2d(0.0, 0.3), 0.007, Vector2d::Zero()),
                    Contains("inner floor") && Contains("must be positive"));
  CHECK_THROWS_AS(BinFill(Vector3d::Zero(), Vector2d(0.3, 0.3), 0.007, Vector2d::Zero(), 0.0),
                  std::invalid_argument);
}

}  // namespace
}  // namespace twinpick::cell
