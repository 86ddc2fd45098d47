#include "perception/regions.h"

#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>

namespace twinpick::perception {
namespace {

// RunRegions against cv::connectedComponentsWithStats (4-neighbour): the same label image, so
// the same labels in the same order, and the same areas and boxes
void check_like_opencv(const cv::Mat& binary) {
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(binary, labels, stats, centroids, 4, CV_32S);
  const RunRegions regions(binary);
  REQUIRE(regions.count() == n);
  CHECK(cv::countNonZero(regions.label_image() != labels) == 0);
  for (int l = 1; l < n; ++l) {
    CHECK(regions.area(l) == stats.at<int>(l, cv::CC_STAT_AREA));
    const cv::Rect box(stats.at<int>(l, cv::CC_STAT_LEFT), stats.at<int>(l, cv::CC_STAT_TOP),
                       stats.at<int>(l, cv::CC_STAT_WIDTH), stats.at<int>(l, cv::CC_STAT_HEIGHT));
    CHECK(regions.box(l) == box);
  }
}

TEST_CASE("RunRegions labels like connectedComponentsWithStats", "[regions]") {
  SECTION("empty, full, single pixel and single row or column images") {
    check_like_opencv(cv::Mat::zeros(7, 9, CV_8UC1));
    check_like_opencv(cv::Mat(7, 9, CV_8UC1, cv::Scalar(255)));
    check_like_opencv(cv::Mat(1, 1, CV_8UC1, cv::Scalar(1)));
    cv::Mat row = (cv::Mat_<unsigned char>(1, 8) << 1, 1, 0, 1, 0, 0, 1, 1);
    check_like_opencv(row);
    check_like_opencv(row.t());
  }
  SECTION("diagonal neighbours are separate regions") {
    const cv::Mat d = (cv::Mat_<unsigned char>(3, 3) << 1, 0, 1, 0, 1, 0, 1, 0, 1);
    check_like_opencv(d);
    CHECK(RunRegions(d).count() == 6);
  }
  SECTION("random noise at several densities") {
    cv::RNG rng(7);
    for (const int percent : {10, 40, 60, 90}) {
      cv::Mat noise(97, 131, CV_8UC1);
      rng.fill(noise, cv::RNG::UNIFORM, 0, 100);
      check_like_opencv(noise < percent);
    }
  }
  SECTION("the free space between edges, as stereo_quad labels it") {
    cv::RNG rng(11);
    cv::Mat img(240, 320, CV_8UC1, cv::Scalar(120));
    for (int i = 0; i < 40; ++i) {
      const cv::Point a(rng.uniform(-20, 340), rng.uniform(-20, 260));
      const cv::Point b(rng.uniform(-20, 340), rng.uniform(-20, 260));
      cv::rectangle(img, a, b, cv::Scalar(rng.uniform(0, 255)), cv::FILLED);
      cv::circle(img, b, rng.uniform(3, 40), cv::Scalar(rng.uniform(0, 255)), cv::FILLED);
    }
    cv::Mat edges;
    cv::Canny(img, edges, 20, 50, 3, true);
    check_like_opencv(edges == 0);
    cv::dilate(edges, edges, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
    check_like_opencv(edges == 0);
  }
}

TEST_CASE("RunRegions masks a region inside a window", "[regions]") {
  const cv::Mat img = (cv::Mat_<unsigned char>(4, 6) << 1, 1, 0, 0, 1, 1,  //
                       0, 1, 0, 0, 0, 1,                                   //
                       0, 1, 1, 1, 0, 1,                                   //
                       0, 0, 0, 0, 0, 1);
  const RunRegions regions(img);
  REQUIRE(regions.count() == 3);
  CHECK(regions.area(1) == 6);
  CHECK(regions.box(1) == cv::Rect(0, 0, 4, 3));
  CHECK(regions.area(2) == 5);
  CHECK(regions.box(2) == cv::Rect(4, 0, 2, 4));
  const cv::Mat m = regions.mask(1, cv::Rect(1, 1, 3, 3));
  const cv::Mat expected = (cv::Mat_<unsigned char>(3, 3) << 255, 0, 0, 255, 255, 255, 0, 0, 0);
  CHECK(cv::countNonZero(m != expected) == 0);
}

}  // namespace
}  // namespace twinpick::perception
