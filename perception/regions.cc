#include "perception/regions.h"

#include <algorithm>
#include <cstring>

namespace twinpick::perception {
namespace {

// union-find over run indices; a set's root is its smallest index
int find_root(std::vector<int>* parent, int i) {
  std::vector<int>& p = *parent;
  while (p[i] != i) {
    p[i] = p[p[i]];
    i = p[i];
  }
  return i;
}

void unite(std::vector<int>* parent, int a, int b) {
  a = find_root(parent, a);
  b = find_root(parent, b);
  if (a < b) {
    (*parent)[b] = a;
  } else if (b < a) {
    (*parent)[a] = b;
  }
}

}  // namespace

RunRegions::RunRegions(const cv::Mat& binary) : size_(binary.size()) {
  CV_Assert(binary.type() == CV_8UC1);
  // the runs of each row, and their unions with the overlapping runs of the row above
  std::vector<int> parent;
  int prev_begin = 0, prev_end = 0;
  for (int y = 0; y < binary.rows; ++y) {
    const unsigned char* row = binary.ptr<unsigned char>(y);
    const int begin = static_cast<int>(runs_.size());
    int x = 0;
    while (x < binary.cols) {
      while (x < binary.cols && row[x] == 0) ++x;
      if (x == binary.cols) break;
      const int x0 = x;
      while (x < binary.cols && row[x] != 0) ++x;
      runs_.push_back({y, x0, x});
      parent.push_back(static_cast<int>(parent.size()));
    }
    const int end = static_cast<int>(runs_.size());
    // 4-neighbours: a run touches a run above if their column ranges overlap
    for (int i = prev_begin, j = begin; i < prev_end && j < end;) {
      const PixelRun& up = runs_[i];
      const PixelRun& cur = runs_[j];
      if (up.x0 < cur.x1 && cur.x0 < up.x1) unite(&parent, i, j);
      if (up.x1 < cur.x1) {
        ++i;
      } else {
        ++j;
      }
    }
    prev_begin = begin;
    prev_end = end;
  }
  // labels in the order of each set's first run (its root); statistics per label
  const int n_runs = static_cast<int>(runs_.size());
  std::vector<int> label(n_runs);
  areas_.assign(1, 0);
  boxes_.assign(1, cv::Rect());
  std::vector<int> x_max(1, 0), y_max(1, 0);
  for (int k = 0; k < n_runs; ++k) {
    const int root = find_root(&parent, k);
    const PixelRun& r = runs_[k];
    if (root == k) {
      label[k] = static_cast<int>(areas_.size());
      areas_.push_back(0);
      boxes_.emplace_back(r.x0, r.y, 0, 0);
      x_max.push_back(r.x1 - 1);
      y_max.push_back(r.y);
    } else {
      label[k] = label[root];
    }
    const int l = label[k];
    areas_[l] += r.x1 - r.x0;
    cv::Rect& b = boxes_[l];
    b.x = std::min(b.x, r.x0);
    x_max[l] = std::max(x_max[l], r.x1 - 1);
    y_max[l] = std::max(y_max[l], r.y);
  }
  for (std::size_t l = 1; l < boxes_.size(); ++l) {
    boxes_[l].width = x_max[l] - boxes_[l].x + 1;
    boxes_[l].height = y_max[l] - boxes_[l].y + 1;
  }
  // runs grouped by label (a counting sort keeps the raster order within each label)
  first_.assign(areas_.size() + 1, 0);
  for (int k = 0; k < n_runs; ++k) ++first_[label[k] + 1];
  for (std::size_t l = 1; l < first_.size(); ++l) first_[l] += first_[l - 1];
  order_.resize(n_runs);
  std::vector<int> next(first_.begin(), first_.end() - 1);
  for (int k = 0; k < n_runs; ++k) order_[next[label[k]]++] = k;
}

cv::Mat RunRegions::mask(int label, const cv::Rect& roi) const {
  cv::Mat out = cv::Mat::zeros(roi.size(), CV_8UC1);
  for (int k = first_[label]; k < first_[label + 1]; ++k) {
    const PixelRun& r = runs_[order_[k]];
    if (r.y < roi.y || r.y >= roi.y + roi.height) continue;
    const int x0 = std::max(r.x0, roi.x), x1 = std::min(r.x1, roi.x + roi.width);
    if (x1 > x0) std::memset(out.ptr<unsigned char>(r.y - roi.y) + (x0 - roi.x), 255, x1 - x0);
  }
  return out;
}

cv::Mat RunRegions::label_image() const {
  cv::Mat out = cv::Mat::zeros(size_, CV_32SC1);
  for (int l = 1; l < count(); ++l) {
    for (int k = first_[l]; k < first_[l + 1]; ++k) {
      const PixelRun& r = runs_[order_[k]];
      int* row = out.ptr<int>(r.y);
      std::fill(row + r.x0, row + r.x1, l);
    }
  }
  return out;
}

}  // namespace twinpick::perception
