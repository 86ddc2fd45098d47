// QR labels: what the scene paints on parcels decodes to its payload; a damaged label does not.
#include "sim/labels.h"

#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/wechat_qrcode.hpp>

#include "sim/renderer.h"
#include "sim/scene.h"
#include "sim/settle.h"
#include "tests/support/sim_fixtures.h"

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

// ---- labels as the cameras see them -------------------------------------------------------------

namespace twinpick::sim {
namespace {

// one flat parcel under a close camera (about 4.5 px per module, what decoders need)
std::vector<std::string> read_rendered_label(bool damaged, std::string* payload) {
  Scenario s = testing::small_scenario(1, 9);
  s.parcels.size = {{0.12, 0.12}, {0.09, 0.09}, {0.06, 0.06}};
  s.parcels.drop.region = {{0.5, 0.5}, {0.0, 0.0}};
  s.parcels.drop.height = {0.0, 0.0};
  s.parcels.drop.tilt_max_deg = 0.0;
  s.parcels.appearance.tape = false;
  s.parcels.labels.unreadable_fraction = damaged ? 1.0 : 0.0;
  Camera close;
  close.name = "close";
  close.width = 640;
  close.height = 480;
  close.fovy = 45.0;
  close.pose.position = {0.5, 0.0, 0.06 + 0.25};
  close.pose.look_at = Vec3{0.5, 0.0, 0.0};
  close.pose.up = {1.0, 0.0, 0.0};
  s.cameras = {close};
  World world(build_scene(s));
  settle(world, s.parcels.settle, "");
  *payload = world.spec().parcels[0].payload;
  Renderer renderer(world, s.render);
  const RenderedView view = renderer.render(world, world.spec().cameras[0], false, 0);
  cv::wechat_qrcode::WeChatQRCode reader;
  return reader.detectAndDecode(view.bgr);
}

TEST_CASE("a parcel's label, rendered, decodes to its payload (the texture is not mirrored)",
          "[labels]") {
  std::string payload;
  const auto texts = read_rendered_label(false, &payload);
  REQUIRE(texts.size() == 1);
  CHECK(texts[0] == payload);
}

TEST_CASE("a damaged label, rendered, does not decode", "[labels]") {
  std::string payload;
  CHECK(read_rendered_label(true, &payload).empty());
}

}  // namespace
}  // namespace twinpick::sim
