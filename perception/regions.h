// Connected regions of a binary image, kept as horizontal runs of pixels. For images whose
// foreground is most of the picture (the free space between edges), labelling runs instead of
// pixels costs a small fraction of a label image's time and memory.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

namespace twinpick::perception {

// One run: pixels [x0, x1) of row y.
struct PixelRun {
  int y = 0, x0 = 0, x1 = 0;
};

// The 4-neighbour connected regions of an image's nonzero pixels. Labels 1..count()-1, their
// areas, boxes and order (the raster order of each region's first pixel) are those that
// cv::connectedComponentsWithStats(image, labels, stats, centroids, 4, CV_32S) gives; label 0,
// the background, has no statistics here.
class RunRegions {
 public:
  // `binary`: CV_8UC1, nonzero = foreground.
  explicit RunRegions(const cv::Mat& binary);

  int count() const { return static_cast<int>(areas_.size()); }   // labels, background included
  int area(int label) const { return areas_[label]; }             // px
  const cv::Rect& box(int label) const { return boxes_[label]; }  // px, bounding box
  // CV_8UC1 of roi's size: 255 where the region `label` is, 0 elsewhere.
  cv::Mat mask(int label, const cv::Rect& roi) const;
  // CV_32SC1 of the image's size, as cv::connectedComponents writes it (for tests).
  cv::Mat label_image() const;

 private:
  cv::Size size_;
  std::vector<PixelRun> runs_;   // raster order
  std::vector<int> order_;       // run indices grouped by label, raster order within a label
  std::vector<int> first_;       // order_[first_[l] .. first_[l + 1]) are label l's runs
  std::vector<int> areas_;       // per label
  std::vector<cv::Rect> boxes_;  // per label
};

}  // namespace twinpick::perception
