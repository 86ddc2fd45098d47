// The hardware path's cameras without hardware: VideoCamera on the MJPEG stream of a local
// MjpegServer, on an MJPG .avi written with cv::VideoWriter (frame by frame, looped, and drained
// as a live source), its source strings and errors; ReplayCamera on a recorded folder.
#include "hardware/video_camera.h"

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <thread>

#include "tests/support/temp_dir.h"
#include "tests/support/test_images.h"

namespace twinpick::hardware {
namespace {

using Catch::Matchers::Contains;
using Catch::Matchers::StartsWith;
using std::chrono::milliseconds;
using testing::TempDir;

using testing::looks_like;
using testing::test_image;

perception::CameraInfo camera_info(const std::string& name, cv::Size size = {64, 48}) {
  perception::CameraInfo info;
  info.name = name;
  info.model.size = size;
  info.model.K =
      cv::Matx33d(50, 0, (size.width - 1) / 2.0, 0, 50, (size.height - 1) / 2.0, 0, 0, 1);
  info.X_WC =
      Eigen::Translation3d(0.5, -0.1, 1.2) * Eigen::AngleAxisd(3.0, Eigen::Vector3d::UnitX());
  return info;
}

double steady_now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// an MJPG .avi of `n` test images at 10 Hz
std::string write_video(const TempDir& dir, int n, cv::Size size = {64, 48}) {
  const std::string path = (dir.path() / "clip.avi").string();
  cv::VideoWriter writer(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, size);
  REQUIRE(writer.isOpened());
  for (int k = 0; k < n; ++k) writer.write(test_image(k % 8, size));
  return path;
}

VideoCameraOptions quick(double timeout = 1.0) {
  VideoCameraOptions o;
  o.timeout = timeout;
  return o;
}

TEST_CASE("VideoCamera: the source string picks how it is read", "[camera]") {
  CHECK(video_source_kind("0") == VideoSourceKind::kDevice);
  CHECK(video_source_kind("12") == VideoSourceKind::kDevice);
  CHECK(video_source_kind("/dev/video2") == VideoSourceKind::kDevice);
  CHECK(video_source_kind("/dev/v4l/by-id/usb-cam-video-index0") == VideoSourceKind::kDevice);
  CHECK(video_source_kind("http://127.0.0.1:8081/top.mjpg") == VideoSourceKind::kMjpegUrl);
  CHECK(video_source_kind("HTTP://cam.local/top.MJPG?x=1") == VideoSourceKind::kMjpegUrl);
  CHECK(video_source_kind("http://pi:8080/?action=stream") == VideoSourceKind::kMjpegUrl);
  CHECK(video_source_kind("http://cam.local/video.mp4") == VideoSourceKind::kUrl);
  CHECK(video_source_kind("rtsp://cam.local/stream1") == VideoSourceKind::kUrl);
  CHECK(video_source_kind("v4l2src ! videoconvert ! appsink") == VideoSourceKind::kPipeline);
  CHECK(video_source_kind("recording/top.avi") == VideoSourceKind::kFile);
  CHECK(video_source_kind("frames/img_%04d.png") == VideoSourceKind::kFile);
  CHECK(video_source_kind("12a") == VideoSourceKind::kFile);
  CHECK(std::string(to_string(VideoSourceKind::kMjpegUrl)) == "MJPEG URL");
}

TEST_CASE("VideoCamera: an http .mjpg URL of a local MjpegServer", "[camera][mjpeg]") {
  MjpegServer server;
  server.publish("top", test_image(1));
  const perception::CameraInfo info = camera_info("top");
  VideoCamera camera(server.url("top"), info, quick());
  CHECK(camera.kind() == VideoSourceKind::kMjpegUrl);
  CHECK(camera.live());
  CHECK(camera.backend() == "twinpick MJPEG");
  std::this_thread::sleep_for(milliseconds(30));  // frame 1 is old by the time we capture

  double last_t = 0.0;
  for (int k = 2; k < 5; ++k) {
    std::thread publisher([&] {
      std::this_thread::sleep_for(milliseconds(20));
      server.publish("top", test_image(k));
    });
    const double called = steady_now();
    const perception::Frame frame = camera.capture();
    publisher.join();
    CHECK(looks_like(frame.bgr, k, 6.0));  // the frame published after the call, not before
    CHECK(frame.camera == "top");
    CHECK(frame.t > called);
    CHECK(frame.t < steady_now());
    CHECK(frame.t > last_t);
    last_t = frame.t;
    CHECK(frame.depth.empty());
    CHECK(frame.model.size == info.model.size);
    CHECK(cv::norm(cv::Mat(frame.model.K), cv::Mat(info.model.K)) == 0.0);
    CHECK(frame.X_WC.isApprox(info.X_WC));
  }
}

TEST_CASE("VideoCamera: an MJPEG URL nobody serves fails at capture", "[camera][mjpeg]") {
  const int port = MjpegServer().port();
  const std::string url = "http://127.0.0.1:" + std::to_string(port) + "/top.mjpg";
  VideoCamera camera(url, camera_info("top"), quick(0.2));
  CHECK_THROWS_WITH(camera.capture(), StartsWith("camera 'top': " + url + ": connection refused"));
}

TEST_CASE("VideoCamera: a frame size unlike the calibration's is an error", "[camera]") {
  MjpegServer server;
  server.add_stream("top");
  VideoCamera camera(server.url("top"), camera_info("top", {640, 480}), quick());
  std::thread publisher([&] {
    std::this_thread::sleep_for(milliseconds(20));
    server.publish("top", test_image(0));
  });
  CHECK_THROWS_WITH(camera.capture(), StartsWith("camera 'top': " + server.url("top")) &&
                                          Contains("delivers 64x48 frames, but its "
                                                   "calibration is for 640x480"));
  publisher.join();

  TempDir dir("video_camera_size");
  VideoCamera file(write_video(dir, 2), camera_info("side", {48, 64}));
  CHECK_THROWS_WITH(file.capture(), StartsWith("camera 'side': ") && Contains("for 48x64"));
}

TEST_CASE("VideoCamera: a video file, frame by frame, then its end", "[camera]") {
  TempDir dir("video_camera_file");
  const std::string path = write_video(dir, 5);
  VideoCamera camera(path, camera_info("top"));
  CHECK(camera.kind() == VideoSourceKind::kFile);
  CHECK(!camera.live());
  INFO("backend " << camera.backend());
  for (int k = 0; k < 5; ++k) {
    const perception::Frame frame = camera.capture();
    CHECK(looks_like(frame.bgr, k, 8.0));
    CHECK(frame.t == Approx(k / 10.0));
    CHECK(frame.camera == "top");
  }
  CHECK_THROWS_WITH(camera.capture(), StartsWith("camera 'top': " + path + ": ") &&
                                          Contains("the video ended after 5 frames") &&
                                          Contains("loop"));
}

TEST_CASE("VideoCamera: loop starts a file again", "[camera]") {
  TempDir dir("video_camera_loop");
  VideoCameraOptions options;
  options.loop = true;
  VideoCamera camera(write_video(dir, 3), camera_info("top"), options);
  for (int k = 0; k < 7; ++k) {
    const perception::Frame frame = camera.capture();
    CHECK(looks_like(frame.bgr, k % 3, 8.0));
    CHECK(frame.t == Approx(k / 10.0));  // t keeps increasing
  }
}

TEST_CASE("VideoCamera: a file read as a live source is drained in the background", "[camera]") {
  TempDir dir("video_camera_live");
  VideoCameraOptions options = quick();
  options.live = true;
  VideoCamera camera(write_video(dir, 20), camera_info("top"), options);
  CHECK(camera.live());
  // the grabber races through the file: each capture is a newer frame, until it ended
  int captured = 0;
  std::string error;
  for (int i = 0; i < 21 && error.empty(); ++i) {
    try {
      const double called = steady_now();
      const perception::Frame frame = camera.capture();
      CHECK(frame.t > called);
      CHECK(frame.bgr.size() == cv::Size(64, 48));
      ++captured;
    } catch (const std::runtime_error& e) {
      error = e.what();
    }
  }
  CHECK(captured <= 20);
  CHECK_THAT(error, Contains("camera 'top'") && Contains("the video ended after 20 frames"));
}

TEST_CASE("VideoCamera: sources that cannot be opened say why", "[camera]") {
  TempDir dir("video_camera_errors");
  const perception::CameraInfo info = camera_info("top");
  const std::string missing = (dir.path() / "nope.avi").string();
  CHECK_THROWS_WITH(VideoCamera(missing, info),
                    StartsWith("camera 'top': " + missing + ": no such file"));
  CHECK_THROWS_WITH(VideoCamera("/dev/video99", info),
                    StartsWith("camera 'top': /dev/video99: no such device /dev/video99"));
  CHECK_THROWS_WITH(VideoCamera("97", info), Contains("no such device /dev/video97"));
  const std::string text = testing::write_file(dir, "notes.avi", "not a video\n");
  CHECK_THROWS_WITH(VideoCamera(text, info), Contains("cannot decode it"));
  CHECK_THROWS_AS(VideoCamera(text, info, quick(0.0)), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------

// a recorded folder: cameras.yaml with "top" (and "wrist", without frames) and top/ frames
struct Recording {
  explicit Recording(int frames, const std::string& tag = "replay") : dir(tag) {
    perception::CameraInfo wrist = camera_info("wrist", {32, 24});
    wrist.parent = "tool0";
    perception::write_cameras_yaml((dir.path() / "cameras.yaml").string(),
                                   {camera_info("top"), wrist});
    std::filesystem::create_directories(dir.path() / "top");
    // written out of order: file names decide
    for (int k = frames - 1; k >= 0; --k) {
      char name[32];
      std::snprintf(name, sizeof name, "%06d.png", k);
      REQUIRE(cv::imwrite((dir.path() / "top" / name).string(), test_image(k)));
    }
    testing::write_file(dir, "top/notes.txt", "not a frame\n");
  }
  std::string folder() const { return dir.str(); }
  TempDir dir;
};

TEST_CASE("ReplayCamera: frames in file-name order, with the calibration", "[camera][replay]") {
  Recording rec(3);
  ReplayCameraOptions options;
  options.fps = 10.0;
  ReplayCamera camera(rec.folder(), "top", options);
  REQUIRE(camera.files().size() == 3);
  CHECK_THAT(camera.files()[0], Contains("000000.png"));
  CHECK(camera.info().name == "top");
  CHECK(camera.info().X_WC.isApprox(camera_info("top").X_WC, 1e-12));
  for (int k = 0; k < 3; ++k) {
    const perception::Frame frame = camera.capture();
    CHECK(looks_like(frame.bgr, k, 0.0));
    CHECK(frame.t == Approx(k / 10.0));
    CHECK(frame.camera == "top");
    CHECK(frame.model.size == cv::Size(64, 48));
    CHECK(frame.model.K(0, 2) == Approx(31.5));
    CHECK(frame.X_WC.isApprox(camera_info("top").X_WC, 1e-12));
  }
  CHECK(camera.captured() == 3);
  CHECK(ReplayCamera::cameras_in(rec.folder()) == std::vector<std::string>{"top"});
}

TEST_CASE("ReplayCamera: after the last frame, an error or a loop", "[camera][replay]") {
  Recording rec(2);
  ReplayCamera once(rec.folder(), "top");
  once.capture();
  once.capture();
  CHECK_THROWS_WITH(once.capture(), StartsWith("replay folder '" + rec.folder() +
                                               "', camera 'top': all 2 frames replayed") &&
                                        Contains("loop"));

  testing::write_file(rec.dir, "top/timestamps.txt", "10.0\n10.5\n");
  ReplayCameraOptions options;
  options.loop = true;
  ReplayCamera looped(rec.folder(), "top", options);
  const double want_t[] = {10.0, 10.5, 11.0, 11.5, 12.0};
  for (int i = 0; i < 5; ++i) {
    const perception::Frame frame = looped.capture();
    CHECK(looks_like(frame.bgr, i % 2, 0.0));
    CHECK(frame.t == Approx(want_t[i]));
  }
}

TEST_CASE("ReplayCamera: missing pieces are errors naming the path", "[camera][replay]") {
  Recording rec(1, "replay_errors");
  const std::string f = rec.folder();
  CHECK_THROWS_WITH(ReplayCamera(f + "/nope", "top"),
                    StartsWith("replay folder '" + f + "/nope' does not exist") &&
                        Contains("<folder>/cameras.yaml"));
  CHECK_THROWS_WITH(ReplayCamera(f, "side"),
                    StartsWith("replay folder '" + f + "', camera 'side': ") &&
                        Contains("no such camera (it has: top, wrist)"));
  CHECK_THROWS_WITH(ReplayCamera(f, "wrist"),
                    Contains("no folder " + f + "/wrist") && Contains("000000.png"));
  std::filesystem::create_directories(rec.dir.path() / "wrist");
  CHECK_THROWS_WITH(ReplayCamera(f, "wrist"), Contains("has no .png or .jpg frames"));
  REQUIRE(cv::imwrite(f + "/wrist/000000.png", test_image(0)));  // 64x48, calibrated 32x24
  ReplayCamera wrist(f, "wrist");
  CHECK(wrist.info().parent == "tool0");
  CHECK_THROWS_WITH(wrist.capture(),
                    Contains("delivers 64x48 frames, but its calibration is for 32x24"));
  testing::write_file(rec.dir, "top/timestamps.txt", "0.0\n0.1\n");
  CHECK_THROWS_WITH(ReplayCamera(f, "top"), Contains("2 times for 1 frames"));
  testing::write_file(rec.dir, "top/timestamps.txt", "zero\n");
  CHECK_THROWS_WITH(ReplayCamera(f, "top"), Contains("not a number"));
  std::filesystem::remove(rec.dir.path() / "cameras.yaml");
  CHECK_THROWS_WITH(ReplayCamera(f, "top"),
                    StartsWith("replay folder '" + f + "' has no cameras.yaml"));
}

}  // namespace
}  // namespace twinpick::hardware
