// extend_across_tape on images drawn for a downward camera: a cardboard face on a table with a
// strip of packing tape across one end.
#include "perception/tape.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "tests/support/down_camera.h"

namespace twinpick::perception {
namespace {

const Eigen::Vector3d kViewer(0.5, 0.0, 1.15);

// the face: x in [x0, x1], y in [y0, y1] at height h; a strip at x in [tape0, tape1] (tape0 =
// tape1: none); beyond x1 on the face's plane, up to `beyond` further, more cardboard (another
// parcel's face at the same height, 0: none)
struct Scene {
  double x0 = 0.40, x1 = 0.58, y0 = -0.05, y1 = 0.05, h = 0.08;
  double tape0 = 0.0, tape1 = 0.0;
  cv::Vec3b strip{90, 135, 175};  // BGR: tape, lighter than the cardboard and of its hue
  double beyond = 0.0;
  cv::Vec3b table{95, 90, 85};  // BGR: neutral, darker than the cardboard
};

constexpr unsigned kGrain = 11;  // the cardboard's grain: +-5 grey levels per pixel

cv::Mat draw(const Scene& s) {
  const testing::DownCamera cam = testing::down_camera(kViewer);
  cv::Mat img(cam.model.size, CV_8UC3);
  const cv::Vec3b cardboard(70, 110, 150), table = s.table;
  for (int v = 0; v < img.rows; ++v) {
    for (int u = 0; u < img.cols; ++u) {
      const Eigen::Vector3d p = cam.on_plane(u, v, s.h);
      const int grain = static_cast<int>((u * 7919u + v * 104729u) % kGrain) - 5;
      cv::Vec3b c = table;
      int g = 0;
      const bool across = p.y() > s.y0 && p.y() < s.y1;
      if (across && p.x() > s.x0 && p.x() < s.x1 + s.beyond) {
        c = cardboard;
        g = grain;
        if (p.x() > s.tape0 && p.x() < s.tape1) {
          c = s.strip;
          g = 0;
        }
      }
      for (int k = 0; k < 3; ++k) img.at<cv::Vec3b>(v, u)[k] = cv::saturate_cast<uchar>(c[k] + g);
    }
  }
  cv::GaussianBlur(img, img, cv::Size(3, 3), 0.7);  // the lens's blur
  return img;
}

// the rectangle x in [x0, x1] of the face's width, at its height, in order round it
std::array<Eigen::Vector3d, 4> rect(const Scene& s, double x0, double x1) {
  return {Eigen::Vector3d(x0, s.y0, s.h), Eigen::Vector3d(x1, s.y0, s.h), Eigen::Vector3d(x1, s.y1, s.h),
          Eigen::Vector3d(x0, s.y1, s.h)};
}

double worst_corner_error(const std::array<Eigen::Vector3d, 4>& a, const std::array<Eigen::Vector3d, 4>& b) {
  double e = 0;
  for (int i = 0; i < 4; ++i) e = std::max(e, (a[i] - b[i]).norm());
  return e;
}

}  // namespace

TEST_CASE("tape: a face cut at its tape goes on to its end", "[tape]") {
  const testing::DownCamera down = testing::down_camera(kViewer);
  const CameraModel& cam = down.model;
  const Eigen::Isometry3d& X_WC = down.X_WC;
  const TapeParams params;
  Scene s;

  SECTION("a sliver of face beyond the tape") {
    s.tape0 = s.x1 - 0.018 - 0.048;
    s.tape1 = s.x1 - 0.018;
    const cv::Mat img = draw(s);
    auto c = rect(s, s.x0, s.tape0);
    REQUIRE(extend_across_tape(img, cam, X_WC, params, &c));
    CHECK(worst_corner_error(c, rect(s, s.x0, s.x1)) < 0.0015);
    // in grey, without the colour test, the same
    cv::Mat grey;
    cv::cvtColor(img, grey, cv::COLOR_BGR2GRAY);
    c = rect(s, s.x0, s.tape0);
    REQUIRE(extend_across_tape(grey, cam, X_WC, params, &c));
    CHECK(worst_corner_error(c, rect(s, s.x0, s.x1)) < 0.0015);
  }
  SECTION("in grey, a smooth table as light as the tape joins the strip: too wide, no move") {
    s.tape0 = s.x1 - 0.045;
    s.tape1 = s.x1 + 0.01;
    s.table = cv::Vec3b(128, 126, 122);
    cv::Mat grey;
    cv::cvtColor(draw(s), grey, cv::COLOR_BGR2GRAY);
    auto c = rect(s, s.x0, s.tape0);
    CHECK_FALSE(extend_across_tape(grey, cam, X_WC, params, &c));
    // in colour the table is no tape: it is neutral
    c = rect(s, s.x0, s.tape0);
    REQUIRE(extend_across_tape(draw(s), cam, X_WC, params, &c));
    CHECK(worst_corner_error(c, rect(s, s.x0, s.x1)) < 0.0015);
  }
  SECTION("the tape over the face's end") {
    s.tape0 = s.x1 - 0.045;
    s.tape1 = s.x1 + 0.01;  // (wraps over the edge: the table is seen beyond x1)
    auto c = rect(s, s.x0, s.tape0);
    REQUIRE(extend_across_tape(draw(s), cam, X_WC, params, &c));
    CHECK(worst_corner_error(c, rect(s, s.x0, s.x1)) < 0.0015);
  }
  SECTION("the side a few millimetres short of the tape, or on its blurred edge") {
    s.tape0 = s.x1 - 0.018 - 0.048;
    s.tape1 = s.x1 - 0.018;
    const cv::Mat img = draw(s);
    for (const double off : {-0.002, 0.0, 0.0015}) {
      INFO("side at " << off << " m from the tape");
      auto c = rect(s, s.x0, s.tape0 + off);
      REQUIRE(extend_across_tape(img, cam, X_WC, params, &c));
      CHECK(worst_corner_error(c, rect(s, s.x0, s.x1)) < 0.0015);
    }
  }
  SECTION("only the side with the tape moves") {
    s.tape0 = s.x1 - 0.018 - 0.048;
    s.tape1 = s.x1 - 0.018;
    auto c = rect(s, s.x0, s.tape0);
    REQUIRE(extend_across_tape(draw(s), cam, X_WC, params, &c));
    CHECK((c[0] - Eigen::Vector3d(s.x0, s.y0, s.h)).norm() == 0.0);
    CHECK((c[3] - Eigen::Vector3d(s.x0, s.y1, s.h)).norm() == 0.0);
  }
}

TEST_CASE("tape: what is not tape leaves the face as it is", "[tape]") {
  const testing::DownCamera down = testing::down_camera(kViewer);
  const CameraModel& cam = down.model;
  const Eigen::Isometry3d& X_WC = down.X_WC;
  const TapeParams params;
  Scene s;
  s.tape0 = s.x1 - 0.018 - 0.048;
  s.tape1 = s.x1 - 0.018;
  const auto check_stays = [&](const cv::Mat& img, const TapeParams& p, double side_x) {
    auto c = rect(s, s.x0, side_x);
    const auto before = c;
    CHECK_FALSE(extend_across_tape(img, cam, X_WC, p, &c));
    CHECK(worst_corner_error(c, before) == 0.0);
  };

  SECTION("a whole face: the table beyond it") { check_stays(draw(Scene{}), params, Scene{}.x1); }
  SECTION("a smooth strip in the face's shade, not lighter (a neighbour's side)") {
    s.strip = cv::Vec3b(70, 110, 150);
    check_stays(draw(s), params, s.tape0);
    // it is the grey test that tells it from tape
    TapeParams any = params;
    any.lighter = -10;
    auto c = rect(s, s.x0, s.tape0);
    CHECK(extend_across_tape(draw(s), cam, X_WC, any, &c));
  }
  SECTION("a smooth strip of another colour (a grey label's margin, the table)") {
    s.strip = cv::Vec3b(175, 170, 165);
    check_stays(draw(s), params, s.tape0);
  }
  SECTION("more cardboard beyond the sliver than a sliver: another face") {
    s.beyond = 0.05;
    check_stays(draw(s), params, s.tape0);
  }
  SECTION("a strip narrower or wider than tape") {
    Scene narrow = s;
    narrow.tape0 = narrow.tape1 - 0.025;
    check_stays(draw(narrow), params, narrow.tape0);
    Scene wide = s;
    wide.tape0 = wide.tape1 - 0.075;
    check_stays(draw(wide), params, wide.tape0);
  }
  SECTION("turned off, or no image") {
    TapeParams off = params;
    off.extend = false;
    check_stays(draw(s), off, s.tape0);
    check_stays(cv::Mat(), params, s.tape0);
  }
}

}  // namespace twinpick::perception
