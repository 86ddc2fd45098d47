#include "perception/pipeline.h"

namespace twinpick::perception {

const Frame* PerceptionInput::frame(const std::string& camera) const {
  for (const auto& f : frames) {
    if (f.camera == camera) return &f;
  }
  return nullptr;
}

std::vector<const Frame*> PerceptionInput::frames_of(const std::string& camera) const {
  std::vector<const Frame*> out;
  for (const auto& f : frames) {
    if (f.camera == camera) out.push_back(&f);
  }
  return out;
}

const CalibratedCamera* RigCalibration::camera(const std::string& name) const {
  for (const auto& c : cameras) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

const StereoPair* RigCalibration::pair(const std::string& name) const {
  for (const auto& p : stereo) {
    if (p.name == name) return &p;
  }
  return nullptr;
}

}  // namespace twinpick::perception
