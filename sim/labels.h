// QR labels made at run time with cv::QRCodeEncoder, as texture images for MuJoCo.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>

namespace twinpick::sim {

// A square label image (CV_8UC3 BGR, white paper, black modules, a quiet zone of 2 modules),
// `pixels` on a side (nearest-neighbour scaled, so modules stay sharp). A damaged label has its
// finder patterns and part of its data scratched out so that no decoder can read it; the
// damage pattern is drawn from `seed`. Throws std::invalid_argument if the payload does not fit.
cv::Mat make_qr_label(const std::string& payload, int pixels, bool damaged = false,
                      std::uint64_t seed = 0);

// Number of modules on a side of the QR symbol for this payload (21 for version 1, ...).
int qr_modules(const std::string& payload);

}  // namespace twinpick::sim
