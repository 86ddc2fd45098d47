#include "hardware/video_camera.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio/registry.hpp>
#include <stdexcept>

namespace twinpick::hardware {
namespace {

namespace fs = std::filesystem;
using SteadyClock = std::chrono::steady_clock;

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

bool all_digits(const std::string& s) {
  return !s.empty() && s.size() < 6 && std::all_of(s.begin(), s.end(), [](char c) {
    return std::isdigit(static_cast<unsigned char>(c)) != 0;
  });
}

std::string size_text(const cv::Size& size) {
  return std::to_string(size.width) + "x" + std::to_string(size.height);
}

std::string seconds_text(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g s", s);
  return buf;
}

double steady_seconds(SteadyClock::time_point t) {
  return std::chrono::duration<double>(t.time_since_epoch()).count();
}

// a BGR CV_8UC3 view or copy of what a decoder gave; empty for a type that cannot be one
cv::Mat as_bgr(const cv::Mat& image) {
  if (image.depth() != CV_8U) return {};
  if (image.channels() == 3) return image;
  cv::Mat bgr;
  if (image.channels() == 1) cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  if (image.channels() == 4) cv::cvtColor(image, bgr, cv::COLOR_BGRA2BGR);
  return bgr;
}

// the size check both cameras make
void check_size(const cv::Mat& bgr, const perception::CameraModel& model, const std::string& prefix,
                const std::string& hint) {
  if (bgr.size() == model.size) return;
  throw std::runtime_error(prefix + "delivers " + size_text(bgr.size()) +
                           " frames, but its calibration is for " + size_text(model.size) + ": " +
                           hint);
}

// Opens a file or URL with the first backend of `apis` that is built in and takes it. Not
// CAP_ANY: that also asks GPhoto2, which scans the USB bus (and leaks) for every file.
bool open_with(cv::VideoCapture& capture, const std::string& source,
               std::initializer_list<cv::VideoCaptureAPIs> apis,
               const std::vector<int>& params = {}) {
  for (const cv::VideoCaptureAPIs api : apis) {
    if (cv::videoio_registry::hasBackend(api) && capture.open(source, api, params)) return true;
  }
  return false;
}

constexpr std::initializer_list<cv::VideoCaptureAPIs> kFileBackends = {
    cv::CAP_FFMPEG, cv::CAP_GSTREAMER, cv::CAP_IMAGES, cv::CAP_OPENCV_MJPEG};

}  // namespace

VideoSourceKind video_source_kind(const std::string& source) {
  if (all_digits(source) || source.rfind("/dev/", 0) == 0) return VideoSourceKind::kDevice;
  if (source.find(" ! ") != std::string::npos) return VideoSourceKind::kPipeline;
  const std::string l = lower(source);
  if (l.rfind("http://", 0) == 0) {
    const std::string path = l.substr(0, l.find_first_of("?#"));
    // mjpg-streamer serves its stream at /?action=stream
    if (ends_with(path, ".mjpg") || ends_with(path, ".mjpeg") ||
        l.find("action=stream") != std::string::npos) {
      return VideoSourceKind::kMjpegUrl;
    }
  }
  if (source.find("://") != std::string::npos) return VideoSourceKind::kUrl;
  return VideoSourceKind::kFile;
}

const char* to_string(VideoSourceKind kind) {
  switch (kind) {
    case VideoSourceKind::kDevice:
      return "V4L2 device";
    case VideoSourceKind::kMjpegUrl:
      return "MJPEG URL";
    case VideoSourceKind::kPipeline:
      return "GStreamer pipeline";
    case VideoSourceKind::kUrl:
      return "URL";
    case VideoSourceKind::kFile:
      return "video file";
  }
  return "?";
}

// ---------------------------------------------------------------------------------------------
// VideoCamera

VideoCamera::VideoCamera(const std::string& source, const perception::CameraInfo& info,
                         const VideoCameraOptions& options)
    : source_(source), info_(info), options_(options), kind_(video_source_kind(source)) {
  if (options_.timeout <= 0.0) {
    throw std::invalid_argument(prefix() + "timeout must be positive (s)");
  }
  live_ = kind_ == VideoSourceKind::kMjpegUrl ||
          options_.live.value_or(kind_ != VideoSourceKind::kFile);

  switch (kind_) {
    case VideoSourceKind::kMjpegUrl: {
      MjpegClientOptions client;
      client.name = info_.name;
      client.connect_timeout = std::min(2.0, options_.timeout);
      mjpeg_ = std::make_unique<MjpegClient>(source_, client);
      backend_ = "twinpick MJPEG";
      return;
    }
    case VideoSourceKind::kDevice: {
      const bool ok = all_digits(source_) ? capture_.open(std::stoi(source_), cv::CAP_V4L2)
                                          : capture_.open(source_, cv::CAP_V4L2);
      if (!ok) {
        const std::string path = all_digits(source_) ? "/dev/video" + source_ : source_;
        std::error_code ec;
        if (!fs::exists(path, ec)) {
          throw std::runtime_error(prefix() + "no such device " + path +
                                   ": is the camera plugged in? (ls /dev/video* /dev/v4l/by-id)");
        }
        throw std::runtime_error(prefix() + "cannot open " + path +
                                 " with V4L2: is another program using it? can you read it "
                                 "(add yourself to the video group)? is it a capture node "
                                 "(v4l2-ctl --list-devices)?");
      }
      // the pixel format first: it decides which sizes and rates are offered
      if (options_.fourcc.size() == 4) {
        const std::string& f = options_.fourcc;
        capture_.set(cv::CAP_PROP_FOURCC, cv::VideoWriter::fourcc(f[0], f[1], f[2], f[3]));
      } else if (!options_.fourcc.empty()) {
        throw std::invalid_argument(prefix() + "fourcc '" + options_.fourcc +
                                    "' is not four characters (e.g. MJPG, YUYV)");
      }
      if (options_.width > 0) capture_.set(cv::CAP_PROP_FRAME_WIDTH, options_.width);
      if (options_.height > 0) capture_.set(cv::CAP_PROP_FRAME_HEIGHT, options_.height);
      if (options_.fps > 0) capture_.set(cv::CAP_PROP_FPS, options_.fps);
      break;
    }
    case VideoSourceKind::kPipeline:
      if (!capture_.open(source_, cv::CAP_GSTREAMER)) {
        throw std::runtime_error(prefix() +
                                 "GStreamer cannot run this pipeline (does it end in appsink? "
                                 "are its plugins installed? try gst-launch-1.0 with it)");
      }
      break;
    case VideoSourceKind::kUrl: {
      const int ms = static_cast<int>(options_.timeout * 1000);
      if (!open_with(capture_, source_, {cv::CAP_FFMPEG},
                     {cv::CAP_PROP_OPEN_TIMEOUT_MSEC, ms, cv::CAP_PROP_READ_TIMEOUT_MSEC, ms}) &&
          !open_with(capture_, source_, {cv::CAP_GSTREAMER})) {
        throw std::runtime_error(prefix() +
                                 "cannot open this URL (is the server up? is the path right? "
                                 "for an MJPEG stream give a URL ending in .mjpg)");
      }
      break;
    }
    case VideoSourceKind::kFile: {
      std::error_code ec;
      if (source_.find('%') == std::string::npos && !fs::is_regular_file(source_, ec)) {
        throw std::runtime_error(prefix() +
                                 "no such file (a camera is a device number, "
                                 "/dev/videoN, a video file, an http://.../<name>.mjpg URL or "
                                 "a GStreamer pipeline)");
      }
      if (!open_with(capture_, source_, kFileBackends)) {
        throw std::runtime_error(prefix() +
                                 "cannot decode it (not a video, or a codec this "
                                 "OpenCV build lacks)");
      }
      break;
    }
  }
  backend_ = capture_.getBackendName();
  if (live_) grabber_ = std::thread(&VideoCamera::grab_loop, this);
}

VideoCamera::~VideoCamera() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  cv_.notify_all();
  if (grabber_.joinable()) grabber_.join();
}

std::string VideoCamera::prefix() const { return "camera '" + info_.name + "': " + source_ + ": "; }

void VideoCamera::grab_loop() {
  // a live source may stall for a moment; it has failed once it stalls for the timeout
  std::optional<SteadyClock::time_point> failing_since;
  uint64_t index = 0;
  while (true) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (stopping_) return;
    }
    cv::Mat image;
    const bool ok = capture_.read(image) && !image.empty();
    const auto at = SteadyClock::now();
    if (!ok) {
      if (!failing_since) failing_since = at;
      if (kind_ != VideoSourceKind::kFile &&
          std::chrono::duration<double>(at - *failing_since).count() < options_.timeout) {
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
        continue;
      }
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (ok) {
        failing_since.reset();
        latest_ = {image, at, ++index};
      } else {
        grab_error_ = kind_ == VideoSourceKind::kFile
                          ? "the video ended after " + std::to_string(index) + " frames"
                          : "the source stopped delivering frames (after " + std::to_string(index) +
                                "): unplugged? stream over?";
      }
    }
    cv_.notify_all();
    if (!ok) return;
  }
}

perception::Frame VideoCamera::capture() {
  if (mjpeg_) {
    MjpegFrame f =
        mjpeg_->latest_after(SteadyClock::now(), std::chrono::duration<double>(options_.timeout));
    return make_frame(f.bgr, steady_seconds(f.published));
  }
  if (live_) {
    const auto called = SteadyClock::now();
    const auto deadline = called + std::chrono::duration_cast<SteadyClock::duration>(
                                       std::chrono::duration<double>(options_.timeout));
    std::unique_lock<std::mutex> lock(mutex_);
    const bool fresh = cv_.wait_until(lock, deadline, [&] {
      return (latest_.index > 0 && latest_.at > called) || !grab_error_.empty();
    });
    if (latest_.index > 0 && latest_.at > called) {
      const Grabbed got = latest_;
      lock.unlock();
      return make_frame(got.bgr, steady_seconds(got.at));
    }
    if (fresh) throw std::runtime_error(prefix() + grab_error_);
    throw std::runtime_error(prefix() + "no frame within " + seconds_text(options_.timeout) + " (" +
                             std::to_string(latest_.index) + " grabbed so far)");
  }

  // a file, frame by frame
  cv::Mat image;
  if (!capture_.read(image) || image.empty()) {
    if (!options_.loop || frames_read_ == 0) {
      throw std::runtime_error(prefix() + "the video ended after " + std::to_string(frames_read_) +
                               " frames" +
                               (frames_read_ > 0 ? " (VideoCameraOptions::loop replays it)" : ""));
    }
    // reopening (with the same backend) is the one way to rewind that every backend supports
    const auto api =
        static_cast<cv::VideoCaptureAPIs>(static_cast<int>(capture_.get(cv::CAP_PROP_BACKEND)));
    capture_.release();
    if (!open_with(capture_, source_, {api}) || !capture_.read(image) || image.empty()) {
      throw std::runtime_error(prefix() + "cannot rewind the video");
    }
  }
  double fps = capture_.get(cv::CAP_PROP_FPS);
  if (!(fps > 0.0 && fps < 1e4)) fps = 1.0;
  const double t = frames_read_ / fps;
  ++frames_read_;
  return make_frame(image, t);
}

perception::Frame VideoCamera::make_frame(cv::Mat image, double t) const {
  perception::Frame frame;
  frame.bgr = as_bgr(image);
  if (frame.bgr.empty()) {
    throw std::runtime_error(prefix() + "delivers images of type " +
                             cv::typeToString(image.type()) + ", not 8-bit BGR");
  }
  check_size(frame.bgr, info_.model, prefix(),
             kind_ == VideoSourceKind::kDevice
                 ? "request " + size_text(info_.model.size) +
                       " (VideoCameraOptions width/height) or calibrate at this size"
                 : "use the calibration made at this size, or calibrate again");
  frame.camera = info_.name;
  frame.t = t;
  frame.model = info_.model;
  frame.X_WC = info_.X_WC;
  return frame;
}

// ---------------------------------------------------------------------------------------------
// ReplayCamera

namespace {

constexpr const char* kLayout =
    "(layout: <folder>/cameras.yaml and <folder>/<camera>/*.png or *.jpg in file-name order)";

std::vector<perception::CameraInfo> read_replay_yaml(const std::string& folder) {
  std::error_code ec;
  if (!fs::exists(folder, ec)) {
    throw std::runtime_error("replay folder '" + folder + "' does not exist: check the path " +
                             kLayout);
  }
  if (!fs::is_directory(folder, ec)) {
    throw std::runtime_error("replay folder '" + folder + "' is not a folder " + kLayout);
  }
  const std::string yaml = (fs::path(folder) / "cameras.yaml").string();
  if (!fs::exists(yaml, ec)) {
    throw std::runtime_error("replay folder '" + folder +
                             "' has no cameras.yaml: copy the "
                             "calibration the frames were recorded with there " +
                             kLayout);
  }
  return perception::read_cameras_yaml(yaml);
}

bool is_image(const fs::path& p) {
  const std::string ext = lower(p.extension().string());
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg";
}

}  // namespace

ReplayCamera::ReplayCamera(const std::string& folder, const std::string& camera,
                           const ReplayCameraOptions& options)
    : folder_(folder), options_(options) {
  const std::string where = "replay folder '" + folder + "', camera '" + camera + "': ";
  if (!(options_.fps > 0.0)) throw std::invalid_argument(where + "fps must be positive (Hz)");
  const std::vector<perception::CameraInfo> cameras = read_replay_yaml(folder);
  const auto it = std::find_if(cameras.begin(), cameras.end(),
                               [&](const perception::CameraInfo& c) { return c.name == camera; });
  if (it == cameras.end()) {
    std::string names;
    for (const auto& c : cameras) names += (names.empty() ? "" : ", ") + c.name;
    throw std::runtime_error(where + "cameras.yaml has no such camera (it has: " +
                             (names.empty() ? "none" : names) + ")");
  }
  info_ = *it;

  const fs::path dir = fs::path(folder) / camera;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw std::runtime_error(where + "no folder " + dir.string() +
                             ": put the camera's frames there (000000.png, 000001.png, ...)");
  }
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_regular_file() && is_image(entry.path())) files_.push_back(entry.path().string());
  }
  std::sort(files_.begin(), files_.end());
  if (files_.empty())
    throw std::runtime_error(where + dir.string() + " has no .png or .jpg frames");

  const fs::path stamps = dir / "timestamps.txt";
  if (fs::exists(stamps, ec)) {
    std::ifstream in(stamps);
    double t = 0.0;
    while (in >> t) timestamps_.push_back(t);
    if (!in.eof() || timestamps_.size() != files_.size()) {
      throw std::runtime_error(where + stamps.string() + " must hold one time (s) per frame: " +
                               (in.eof() ? std::to_string(timestamps_.size()) + " times for " +
                                               std::to_string(files_.size()) + " frames"
                                         : "it has text that is not a number"));
    }
  }
}

perception::Frame ReplayCamera::capture() {
  const std::string where = "replay folder '" + folder_ + "', camera '" + info_.name + "': ";
  const size_t n = files_.size();
  const size_t pass = captured_ / n;
  const size_t i = captured_ % n;
  if (pass > 0 && !options_.loop) {
    throw std::runtime_error(where + "all " + std::to_string(n) +
                             " frames replayed (ReplayCameraOptions::loop starts again)");
  }
  const cv::Mat image = cv::imread(files_[i], cv::IMREAD_COLOR);
  if (image.empty()) throw std::runtime_error(where + "cannot read image " + files_[i]);
  check_size(image, info_.model, where + files_[i] + ": ",
             "the recording does not match its cameras.yaml");

  double t = 0.0;
  double length = 0.0;  // s, one pass
  if (timestamps_.empty()) {
    t = static_cast<double>(i) / options_.fps;
    length = static_cast<double>(n) / options_.fps;
  } else {
    t = timestamps_[i];
    length = n > 1 ? (timestamps_.back() - timestamps_.front()) * static_cast<double>(n) /
                         static_cast<double>(n - 1)
                   : 1.0 / options_.fps;
  }
  ++captured_;

  perception::Frame frame;
  frame.camera = info_.name;
  frame.t = t + static_cast<double>(pass) * length;
  frame.bgr = image;
  frame.model = info_.model;
  frame.X_WC = info_.X_WC;
  return frame;
}

std::vector<std::string> ReplayCamera::cameras_in(const std::string& folder) {
  std::vector<std::string> names;
  for (const auto& c : read_replay_yaml(folder)) {
    std::error_code ec;
    if (fs::is_directory(fs::path(folder) / c.name, ec)) names.push_back(c.name);
  }
  return names;
}

}  // namespace twinpick::hardware
