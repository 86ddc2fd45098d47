// Packing tape across a face's end. The tape is a smooth strip of the cardboard's colour, a
// little lighter than the face: the disparity finds no texture on it, and a quadrilateral closes
// on either side of it, so both face pipelines stop a face at the tape and lose the sliver of
// face beyond it (too small to be a face of its own, or to join). On the default cell's parcels
// (tape 48 mm wide, centred a quarter of the length from one end) that cuts 40-75 mm off a face.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <opencv2/core.hpp>

#include "perception/camera.h"

namespace twinpick::perception {

struct TapeParams {
  bool extend = true;         // false: faces stop where their pipeline put them
  double width_min = 0.035;   // m, the narrowest strip that is tape (the default cell's: 48 mm)
  double width_max = 0.065;   // m, the widest
  double sliver = 0.03;       // m of face beyond the tape, at most
  double texture = 0.5;       // of the face's median gradient: a smoother strip may be tape
  double lighter = 3.0;       // grey levels the strip's mean lies above the face's grey, at least
  double face_tolerance = 20; // grey levels (and R - B levels) within which a surface has the
                              // face's grey (and colour)
};

// Moves one side of a face's rectangle (corners in W, in one plane, in order round it) outward,
// in the face's plane, past a strip of tape just outside it and the face beyond that, to the
// face's end. Measured in `image` (the camera's raw image: CV_8UC3 BGR, or CV_8UC1 without the
// colour test; `model` with its distortion) along each side's middle, 1 mm offsets outward:
//  - an offset is tape where the image has the face's colour (R - B within face_tolerance of
//    the face's upper quartile), is smoother than `texture` of the face's median gradient, and
//    lies between a quarter of face_tolerance under the face's grey (its lower quartile) and
//    3 face_tolerance over it;
//  - it is face where it has the face's colour and grey;
//  - the tape must start within 6 mm of the side and end width_min to width_max from it, and
//    lie on average `lighter` above the face's grey;
//  - beyond it, face (or tape: its edge is not straight on the image) may follow across gaps of
//    up to 5 offsets (the tape's far edge, blurred), for at most `sliver`, and then 3 offsets
//    of something else must show where the face ends.
// The side moves to the strongest gradient about that end. Of several sides that qualify, the
// one with the widest strip moves. In grey (no colour test) a smooth table as light as the tape
// makes the strip too wide, and nothing moves. Returns whether a side
// moved; corners_W are unchanged when none did (and always when `extend` is false).
bool extend_across_tape(const cv::Mat& image, const CameraModel& model, const Eigen::Isometry3d& X_WC,
                        const TapeParams& params, std::array<Eigen::Vector3d, 4>* corners_W);

}  // namespace twinpick::perception
