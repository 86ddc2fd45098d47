// Cameras for the hardware path, as perception::FrameSources: VideoCamera reads a live device,
// a network stream or a video file; ReplayCamera reads a recorded folder of images. Both carry
// their calibration (perception::CameraInfo) and reject frames whose size differs from it.
//
// Frame.X_WC is the calibrated pose as given; for a camera on a link (CameraInfo::parent not
// empty) the caller overwrites it with the link's pose at capture time. Frame.depth is empty.
// Neither class is thread-safe: one thread calls capture().
#pragma once

#include <condition_variable>
#include <memory>
#include <mutex>
#include <opencv2/videoio.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "hardware/mjpeg.h"
#include "perception/camera.h"

namespace twinpick::hardware {

// How VideoCamera reads a source string, decided by its shape alone:
//   kDevice     "0", "2" (V4L2 index) or "/dev/video2", "/dev/v4l/by-id/..."  (V4L2, live)
//   kMjpegUrl   "http://host:port/<path>.mjpg" (MjpegClient, live; a query string is allowed)
//   kPipeline   a GStreamer pipeline: anything containing " ! "        (GStreamer, live)
//   kUrl        any other "scheme://..." (rtsp://, other http://)       (cv::VideoCapture, live)
//   kFile       anything else: a video file, or an image sequence such as "img_%04d.png"
enum class VideoSourceKind { kDevice, kMjpegUrl, kPipeline, kUrl, kFile };

VideoSourceKind video_source_kind(const std::string& source);
const char* to_string(VideoSourceKind kind);

struct VideoCameraOptions {
  double timeout = 2.0;  // s: how long capture() waits for a fresh frame (and open() on a URL)
  // requests for V4L2 devices (0 / "": the device's default); the calibration's size is checked
  // against what the device delivers, not against these
  int width = 0;       // px
  int height = 0;      // px
  double fps = 0.0;    // Hz
  std::string fourcc;  // pixel format, e.g. "MJPG" (most USB cameras need it for 30 Hz at 720p)
  // unset: live for devices, URLs and pipelines, frame by frame for files. A live source is
  // drained by a background thread, so capture() returns a frame grabbed after it was called
  std::optional<bool> live;
  bool loop = false;  // a file (not live) starts again at its end instead of failing
};

class VideoCamera : public perception::FrameSource {
 public:
  // Opens `source` (see VideoSourceKind) for the camera `info` (name, model, X_WC, parent).
  // Throws std::runtime_error starting "camera '<name>': <source>: " when it cannot be
  // opened, with the likely fix (a missing file, a device that does not exist or is busy, no
  // backend for a pipeline); an MJPEG URL only fails at the first capture (see MjpegClient).
  VideoCamera(const std::string& source, const perception::CameraInfo& info,
              const VideoCameraOptions& options = {});
  ~VideoCamera() override;  // stops the grabbing thread, closes the source
  VideoCamera(const VideoCamera&) = delete;
  VideoCamera& operator=(const VideoCamera&) = delete;

  // The next frame: for a live source the first one grabbed (or, for an MJPEG URL, published)
  // after this call, waiting up to options.timeout; for a file the next one in it. Frame.t is
  // the steady clock in s (time since its epoch) when the frame was grabbed / published for
  // live sources, the frame's position in the video (s) for files. Throws
  // std::runtime_error naming the camera and source on timeout, at the end of a file (unless
  // options.loop), when the stream failed, and when the frame's size is not the calibration's
  // ("delivers 640x480 frames, but its calibration is for 1280x720").
  perception::Frame capture() override;

  const perception::CameraInfo& info() const { return info_; }
  const std::string& source() const { return source_; }
  VideoSourceKind kind() const { return kind_; }
  bool live() const { return live_; }
  // The cv::VideoCapture backend in use ("V4L2", "FFMPEG", ...; "twinpick MJPEG" for URLs).
  const std::string& backend() const { return backend_; }

 private:
  struct Grabbed {
    cv::Mat bgr;
    std::chrono::steady_clock::time_point at;
    uint64_t index = 0;  // 1, 2, ...
  };

  void grab_loop();
  perception::Frame make_frame(cv::Mat image, double t) const;
  std::string prefix() const;

  std::string source_;
  perception::CameraInfo info_;
  VideoCameraOptions options_;
  VideoSourceKind kind_;
  bool live_ = false;
  std::string backend_;
  std::unique_ptr<MjpegClient> mjpeg_;
  cv::VideoCapture capture_;
  int frames_read_ = 0;  // files: frames returned so far in this pass

  // live cv::VideoCapture sources: grab_loop() owns capture_ while it runs
  std::mutex mutex_;
  std::condition_variable cv_;
  bool stopping_ = false;
  Grabbed latest_;
  std::string grab_error_;  // why grab_loop() stopped ("" while it runs)
  std::thread grabber_;
};

// A recorded camera, replayed frame by frame. Folder layout:
//   <folder>/cameras.yaml                      perception::write_cameras_yaml format
//   <folder>/<camera>/*.png|*.jpg|*.jpeg       the frames, in file-name order (zero-pad them)
//   <folder>/<camera>/timestamps.txt           optional: one t (s) per frame, same order
// Frame.t (s) comes from timestamps.txt, or else is index / options.fps (index 0, 1, ... of the
// frame in the folder). When looping, t keeps increasing: each pass adds the recording's length
// (n frames at the mean frame period).
struct ReplayCameraOptions {
  bool loop = false;  // start again at the first frame instead of failing after the last
  double fps = 30.0;  // Hz, for Frame.t without timestamps.txt
};

class ReplayCamera : public perception::FrameSource {
 public:
  // Reads <folder>/cameras.yaml and lists <folder>/<camera>/'s images. Throws
  // std::runtime_error naming the path and what to do when the folder, the yaml, the camera
  // in it, its image folder or any image in it is missing, or timestamps.txt does not have
  // one number per image.
  ReplayCamera(const std::string& folder, const std::string& camera,
               const ReplayCameraOptions& options = {});

  // The next recorded frame (read from disk now). Throws std::runtime_error naming the folder
  // and camera after the last one (unless options.loop), for an unreadable image, and for an
  // image whose size is not the calibration's.
  perception::Frame capture() override;

  const perception::CameraInfo& info() const { return info_; }
  const std::vector<std::string>& files() const { return files_; }  // the frames, in order
  size_t captured() const { return captured_; }  // capture() calls that returned a frame

  // The cameras of <folder>/cameras.yaml that have an image folder, in the yaml's order.
  static std::vector<std::string> cameras_in(const std::string& folder);

 private:
  std::string folder_;
  ReplayCameraOptions options_;
  perception::CameraInfo info_;
  std::vector<std::string> files_;
  std::vector<double> timestamps_;  // s, one per file; empty without timestamps.txt
  size_t captured_ = 0;
};

}  // namespace twinpick::hardware
