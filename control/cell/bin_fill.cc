#include "control/cell/bin_fill.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>
#include <tuple>

namespace twinpick::cell {

BinFill::BinFill(const Eigen::Vector3d& inner_center_W, const Eigen::Vector2d& inner_size, double wall_gap,
                 const Eigen::Vector2d& near_W, double cell)
    : lo_W_(inner_center_W.head<2>() - inner_size / 2),
      size_(inner_size),
      wall_gap_(std::max(0.0, wall_gap)),
      cell_(cell) {
  if (!(inner_size.x() > 0 && inner_size.y() > 0) || !(cell > 0)) {
    throw std::invalid_argument("BinFill: the inner floor (" + std::to_string(inner_size.x()) + " x " +
                                std::to_string(inner_size.y()) + " m) and the cell (" + std::to_string(cell) +
                                " m) must be positive");
  }
  nx_ = std::max(1, static_cast<int>(std::ceil(size_.x() / cell_ - 1e-9)));
  ny_ = std::max(1, static_cast<int>(std::ceil(size_.y() / cell_ - 1e-9)));
  h_.assign(static_cast<std::size_t>(nx_ * ny_), 0.0);
  // the floor's corner nearest near_W
  const Eigen::Vector2d hi = lo_W_ + size_;
  corner_W_ = Eigen::Vector2d(std::abs(near_W.x() - lo_W_.x()) <= std::abs(near_W.x() - hi.x()) ? lo_W_.x() : hi.x(),
                              std::abs(near_W.y() - lo_W_.y()) <= std::abs(near_W.y() - hi.y()) ? lo_W_.y() : hi.y());
}

Eigen::Vector2d BinFill::cell_center(int ix, int iy) const {
  return lo_W_ + cell_ * Eigen::Vector2d(ix + 0.5, iy + 0.5);
}

std::vector<BinFill::Place> BinFill::places(double length, double width, double prefer_yaw) const {
  // (band of resting height, yaw index) -> the best place there
  using Key = std::tuple<int, int>;
  using Rank = std::tuple<int, double, int, double>;
  std::map<Key, std::pair<Rank, Place>> best;
  // the yaw (0 or pi/2) nearer prefer_yaw, modulo pi
  const int preferred = std::abs(std::sin(prefer_yaw)) > std::abs(std::cos(prefer_yaw)) ? 1 : 0;
  for (int k = 0; k < 2; ++k) {
    const double ax = (k == 0 ? length : width) / 2, ay = (k == 0 ? width : length) / 2;
    // the footprint's centres that keep it wall_gap inside the floor: a cell's step apart,
    // and snug against both walls
    auto centres = [&](double lo, double extent, double a) {
      std::vector<double> c;
      const double from = lo + wall_gap_ + a, to = lo + extent - wall_gap_ - a;
      if (to < from - 1e-12) return c;
      for (double x = from; x < to; x += cell_) c.push_back(x);
      c.push_back(to);
      return c;
    };
    const std::vector<double> xs = centres(lo_W_.x(), size_.x(), ax), ys = centres(lo_W_.y(), size_.y(), ay);
    for (double x : xs) {
      for (double y : ys) {
        // the cells whose centres lie within the footprint
        auto span = [&](double c, double a, double lo, int n) {
          const int i0 = std::clamp(static_cast<int>(std::ceil((c - a - lo) / cell_ - 0.5 - 1e-9)), 0, n - 1);
          const int i1 = std::clamp(static_cast<int>(std::floor((c + a - lo) / cell_ - 0.5 + 1e-9)), i0, n - 1);
          return std::make_pair(i0, i1);
        };
        const auto [ix0, ix1] = span(x, ax, lo_W_.x(), nx_);
        const auto [iy0, iy1] = span(y, ay, lo_W_.y(), ny_);
        double base = 0.0;
        for (int iy = iy0; iy <= iy1; ++iy)
          for (int ix = ix0; ix <= ix1; ++ix) base = std::max(base, height_at(ix, iy));
        int held = 0;
        for (int iy = iy0; iy <= iy1; ++iy)
          for (int ix = ix0; ix <= ix1; ++ix) held += height_at(ix, iy) >= base - cell_ ? 1 : 0;
        Place p;
        p.p_W = Eigen::Vector2d(x, y);
        p.yaw = k == 0 ? 0.0 : M_PI / 2;
        p.base = base;
        p.support = static_cast<double>(held) / ((ix1 - ix0 + 1) * (iy1 - iy0 + 1));
        // the corner of the footprint toward the fill corner, and how far it is from it
        const Eigen::Vector2d toward((corner_W_.x() < x ? -ax : ax), (corner_W_.y() < y ? -ay : ay));
        const double dist = (p.p_W + toward - corner_W_).norm();
        const int band = static_cast<int>(std::floor(base / cell_ + 1e-9));
        // lowest band first, then the best held (in tenths), the preferred yaw, nearest the
        // fill corner
        const Rank rank(band, -std::round(p.support * 10), k == preferred ? 0 : 1, dist);
        const Key key(band, k);
        auto it = best.find(key);
        if (it == best.end() || rank < it->second.first) best[key] = {rank, p};
      }
    }
  }
  std::vector<std::pair<Rank, Place>> ranked;
  for (const auto& [key, v] : best) ranked.push_back(v);
  std::stable_sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<Place> out;
  for (const auto& r : ranked) out.push_back(r.second);
  return out;
}

template <typename F>
void BinFill::for_cells_under(const Eigen::Vector2d& p_W, double yaw, double length, double width, F f) const {
  const double c = std::cos(yaw), s = std::sin(yaw);
  const double ax = length / 2 + 1e-9, ay = width / 2 + 1e-9;
  for (int iy = 0; iy < ny_; ++iy) {
    for (int ix = 0; ix < nx_; ++ix) {
      const Eigen::Vector2d r = cell_center(ix, iy) - p_W;
      if (std::abs(c * r.x() + s * r.y()) <= ax && std::abs(-s * r.x() + c * r.y()) <= ay)
        f(static_cast<std::size_t>(iy * nx_ + ix));
    }
  }
}

void BinFill::add(const Place& place, double length, double width, double height) {
  for_cells_under(place.p_W, place.yaw, length, width,
                  [&](std::size_t i) { h_[i] = std::max(h_[i], place.base + height); });
}

double BinFill::rest_height(const Eigen::Vector2d& p_W, double yaw, double length, double width) const {
  double top = 0.0;
  for_cells_under(p_W, yaw, length, width, [&](std::size_t i) { top = std::max(top, h_[i]); });
  return top;
}

double BinFill::top() const { return h_.empty() ? 0.0 : *std::max_element(h_.begin(), h_.end()); }

}  // namespace twinpick::cell
