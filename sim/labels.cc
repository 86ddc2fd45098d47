#include "sim/labels.h"

#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>
#include <stdexcept>

#include "sim/rng.h"

namespace twinpick::sim {

namespace {

cv::Mat encode(const std::string& payload) {
  cv::QRCodeEncoder::Params params;
  params.correction_level = cv::QRCodeEncoder::CORRECT_LEVEL_M;
  params.mode = cv::QRCodeEncoder::MODE_AUTO;
  auto encoder = cv::QRCodeEncoder::create(params);
  cv::Mat code;  // CV_8UC1, one pixel per module, with a quiet zone of the encoder's choosing
  encoder->encode(payload, code);
  if (code.empty()) throw std::invalid_argument("QR payload cannot be encoded: '" + payload + "'");
  // the symbol alone: the bounding box of the dark modules (finder patterns sit in 3 corners)
  cv::Mat dark = code < 128;
  const cv::Rect box = cv::boundingRect(dark);
  if (box.width != box.height || box.width < 21) {
    throw std::logic_error("QR encoder returned an unexpected symbol for '" + payload + "'");
  }
  return code(box).clone();
}

}  // namespace

int qr_modules(const std::string& payload) { return encode(payload).rows; }

cv::Mat make_qr_label(const std::string& payload, int pixels, bool damaged, std::uint64_t seed) {
  const cv::Mat symbol = encode(payload);
  const int modules = symbol.rows;
  // a 2-module quiet zone (a real label's margin), then scale up
  cv::Mat cropped;
  cv::copyMakeBorder(symbol, cropped, 2, 2, 2, 2, cv::BORDER_CONSTANT, cv::Scalar(255));
  if (damaged) {
    // scratch out two of the three finder patterns and a band of data: unreadable by design
    Rng rng(seed ^ 0xDA3A6EDull);
    const int q = 2;  // quiet zone
    const int f = 7;  // finder pattern size
    const int pick = rng.index(3);
    const cv::Rect finders[3] = {
        {q, q, f, f}, {q + modules - f, q, f, f}, {q, q + modules - f, f, f}};
    for (int i = 0; i < 3; ++i) {
      if (i == pick) continue;
      cropped(finders[i]).setTo(rng.uniform() < 0.5 ? 0 : 255);
    }
    const int band_y = q + f + 1 + rng.index(std::max(1, modules - 2 * f - 2));
    cropped(cv::Rect(q, band_y, modules, std::max(2, modules / 5))).setTo(128);
  }
  cv::Mat scaled;
  cv::resize(cropped, scaled, cv::Size(pixels, pixels), 0, 0, cv::INTER_NEAREST);
  cv::Mat bgr;
  cv::cvtColor(scaled, bgr, cv::COLOR_GRAY2BGR);
  // paper is not perfectly white, ink not perfectly black
  bgr.setTo(cv::Scalar(235, 238, 240), scaled > 127);
  bgr.setTo(cv::Scalar(25, 25, 25), scaled <= 127);
  return bgr;
}

}  // namespace twinpick::sim
