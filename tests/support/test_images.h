// Small synthetic frames for the camera and stream tests: two flat regions whose colours come
// from k, so that a frame, its order and a flip can be told apart after lossy coding.
#pragma once

#include <cmath>
#include <opencv2/core.hpp>

namespace twinpick::testing {

// colours from k (0..8): the top-left quadrant differs from the rest
inline cv::Mat test_image(int k, cv::Size size = {64, 48}) {
  cv::Mat image(size, CV_8UC3, cv::Scalar(20 + 25 * k, 200 - 25 * k, 60));
  image(cv::Rect(0, 0, size.width / 2, size.height / 2)).setTo(cv::Scalar(240, 30, 30 + 25 * k));
  return image;
}

// whether `got` (64x48) is test_image(k): the mean colours of the two regions, away from the
// quadrant's edges where JPEG rings, within `tolerance` per channel (0 for lossless PNG)
inline bool looks_like(const cv::Mat& got, int k, double tolerance) {
  if (got.size() != cv::Size(64, 48) || got.type() != CV_8UC3) return false;
  const cv::Mat want = test_image(k);
  for (const cv::Rect r : {cv::Rect(4, 4, 24, 16), cv::Rect(40, 28, 20, 16)}) {
    const cv::Scalar a = cv::mean(got(r));
    const cv::Scalar b = cv::mean(want(r));
    for (int c = 0; c < 3; ++c) {
      if (std::abs(a[c] - b[c]) > tolerance) return false;
    }
  }
  return true;
}

}  // namespace twinpick::testing
