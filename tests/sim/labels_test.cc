// QR labels: what the scene paints on parcels decodes to its payload; a damaged label does not.
#include "sim/labels.h"

#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/wechat_qrcode.hpp>

namespace twinpick::sim {
namespace {

std::vector<std::string> decode(const cv::Mat& bgr) {
  cv::wechat_qrcode::WeChatQRCode reader;
  // decoders want a white margin around the symbol, as on a parcel
  cv::Mat padded;
  cv::copyMakeBorder(bgr, padded, 40, 40, 40, 40, cv::BORDER_CONSTANT, cv::Scalar(235, 238, 240));
  return reader.detectAndDecode(padded);
}

TEST_CASE("a label decodes to its payload", "[labels]") {
  for (const std::string payload : {"BIN:2;ID:P0007", "BIN:13;ID:P0123", "BIN:R"}) {
    const cv::Mat label = make_qr_label(payload, 232);
    REQUIRE(label.type() == CV_8UC3);
    REQUIRE(label.rows == 232);
    const auto texts = decode(label);
    REQUIRE(texts.size() == 1);
    CHECK(texts[0] == payload);
  }
}

TEST_CASE("short payloads use the smallest QR version", "[labels]") {
  CHECK(qr_modules("BIN:2;ID:P0007") == 21);
}

TEST_CASE("a damaged label cannot be decoded, for many damage patterns", "[labels]") {
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    const cv::Mat label = make_qr_label("BIN:2;ID:P0007", 232, true, seed);
    INFO("seed " << seed);
    CHECK(decode(label).empty());
  }
}

TEST_CASE("labels are deterministic", "[labels]") {
  const cv::Mat a = make_qr_label("BIN:1;ID:P0001", 200, true, 5);
  const cv::Mat b = make_qr_label("BIN:1;ID:P0001", 200, true, 5);
  CHECK(cv::countNonZero(a.reshape(1) != b.reshape(1)) == 0);
}

}  // namespace
}  // namespace twinpick::sim
