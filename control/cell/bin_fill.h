// What the cell has put into a bin, and where the next parcel goes in it.
//
// No camera sees the bins, so the cell keeps a height map of its own drops: the bin's inner
// floor in square cells, each holding the height (m above the floor) of what was dropped over
// it. A parcel goes where it comes to rest lowest, its long side along one of the bin's sides
// (so parcels lie side by side instead of on each other, and a full floor is a layer the next
// ones lie flat on), against the walls and the corner nearest the robot first. The bin's sides
// are W's x and y (bins are installed square to the world, see BinPlace).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <vector>

namespace twinpick::cell {

class BinFill {
 public:
  // inner_center_W: the centre of the inner floor (W); inner_size: its x, y extent (m, inside
  // the walls); wall_gap: m a footprint keeps from the walls; near_W: the corner to fill from
  // is the one nearest this point (xy). Throws std::invalid_argument on a non-positive size or
  // cell.
  BinFill(const Eigen::Vector3d& inner_center_W, const Eigen::Vector2d& inner_size, double wall_gap,
          const Eigen::Vector2d& near_W, double cell = 0.01);

  // a place for a parcel: its footprint's centre (W xy), the W yaw of its long side (0 or
  // pi/2) and the height (m above the floor) it comes to rest at
  struct Place {
    Eigen::Vector2d p_W = Eigen::Vector2d::Zero();
    double yaw = 0.0;
    double base = 0.0;
    double support = 1.0;  // of the footprint's cells that hold it (within one cell's height)
  };

  // the places for a footprint length x width (m, with margin: its cells must be free) at
  // both yaws, best first: lowest, best supported, at the yaw nearer prefer_yaw (rad, W; the
  // way the parcel comes: turning it costs time), nearest the fill corner; at most one per yaw
  // and resting height band. Empty when the footprint is larger than the floor at both yaws.
  std::vector<Place> places(double length, double width, double prefer_yaw = 0.0) const;

  // records a parcel length x width x height (m) lying at place.p_W, its long side at
  // place.yaw (any angle: the cells whose centres its outline covers rise to place.base + height)
  void add(const Place& place, double length, double width, double height);

  // m above the floor: the highest cell under an outline length x width (m) centred at p_W
  // (W xy), its long side at W yaw
  double rest_height(const Eigen::Vector2d& p_W, double yaw, double length, double width) const;

  // m above the floor: the highest cell
  double top() const;

 private:
  double height_at(int ix, int iy) const { return h_[static_cast<std::size_t>(iy * nx_ + ix)]; }
  Eigen::Vector2d cell_center(int ix, int iy) const;
  // calls f(index into h_) for every cell whose centre lies within the outline
  template <typename F>
  void for_cells_under(const Eigen::Vector2d& p_W, double yaw, double length, double width, F f) const;

  Eigen::Vector2d lo_W_;  // the floor's corner (W xy) at the smallest x and y
  Eigen::Vector2d size_;
  double wall_gap_;
  double cell_;
  Eigen::Vector2d corner_W_;  // the fill corner
  int nx_ = 0, ny_ = 0;
  std::vector<double> h_;  // m, (ny x nx), row-major in y
};

}  // namespace twinpick::cell
