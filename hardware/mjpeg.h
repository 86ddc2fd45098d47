// Motion JPEG over HTTP, both ends: MjpegServer publishes named streams of JPEG frames (the
// emulator's rendered cameras, a debug view) the way IP cameras and mjpg-streamer do, and
// MjpegClient reads such a stream in a background thread, keeping the latest frame with the
// time it arrived. POSIX sockets, no HTTP library; IPv4 and IPv6.
//
// Routes of the server (GET only; other methods get 405, malformed requests 400):
//   /              text/html index of the streams, each with its two links
//   /<stream>.mjpg multipart/x-mixed-replace; boundary=<boundary>: the latest frame at once,
//                  then every new frame once (a slow client skips frames, it never queues
//                  them); each part has Content-Type: image/jpeg, Content-Length, X-Sequence
//                  (the frame's sequence number) and X-Frame-Age (s since it was captured:
//                  published, unless the publisher gave the capture time)
//   /<stream>.jpg  the latest frame as one image/jpeg, with the same X- headers (503 while a
//                  declared stream has none)
//   anything else  404 with a text/plain message listing the streams
// A query string (?...) is ignored. Replies are HTTP/1.0 with Connection: close.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <string>
#include <thread>
#include <vector>

namespace twinpick::hardware {

struct MjpegServerOptions {
  std::string address = "127.0.0.1";  // numeric address or host name; "0.0.0.0" or "::" for all
  int port = 0;                       // TCP port; 0 picks a free one (see MjpegServer::port())
  int jpeg_quality = 90;              // 0 ~ 100, for publish(stream, cv::Mat)
  int max_clients = 64;               // connections beyond it get 503
  std::string boundary = "twinpickframe";  // multipart boundary (without the leading "--")
};

// Thread safety: every public member may be called from any thread.
class MjpegServer {
 public:
  // Binds and listens, then serves in background threads until destroyed. Throws
  // std::runtime_error naming the address, the port and the errno text ("cannot bind
  // 127.0.0.1:8081: Address already in use: is another server running? choose another port").
  explicit MjpegServer(const MjpegServerOptions& options = {});
  // Stops accepting, ends every client's connection and joins all threads.
  ~MjpegServer();
  MjpegServer(const MjpegServer&) = delete;
  MjpegServer& operator=(const MjpegServer&) = delete;

  // The port actually bound (the ephemeral one when options.port was 0).
  int port() const { return port_; }
  const std::string& address() const { return options_.address; }
  // "http://<address>:<port>/<stream>.mjpg" (brackets around an IPv6 address).
  std::string url(const std::string& stream) const;

  // Makes a stream known before its first frame (its .mjpg clients wait instead of getting
  // 404). Names are 1 ~ 64 characters of [A-Za-z0-9_-]; others throw std::invalid_argument.
  void add_stream(const std::string& stream);
  // Sets the stream's latest frame (JPEG bytes, not checked) and wakes its .mjpg clients;
  // returns the frame's sequence number (1, 2, ... per stream). Adds the stream if new.
  // `captured`: when the scene it shows was captured (a render of a state copied then, an
  // exposure; default now): X-Frame-Age counts from then, so a client waiting for a frame newer
  // than t does not take one rendered after t from a scene older than t.
  uint64_t publish(const std::string& stream, std::vector<uint8_t> jpeg,
                   std::chrono::steady_clock::time_point captured = std::chrono::steady_clock::now());
  // Encodes a BGR (CV_8UC3) or grey (CV_8UC1) image at options.jpeg_quality, then publishes
  // it. Throws std::invalid_argument for an empty image or another type.
  uint64_t publish(const std::string& stream, const cv::Mat& image,
                   std::chrono::steady_clock::time_point captured = std::chrono::steady_clock::now());

  // Clients currently on /<stream>.mjpg (single-frame requests do not count): a publisher may
  // skip rendering while nobody watches.
  int subscribers(const std::string& stream) const;
  bool has_subscribers(const std::string& stream) const { return subscribers(stream) > 0; }
  // Known streams, sorted by name.
  std::vector<std::string> streams() const;

 private:
  struct Stream {
    std::shared_ptr<const std::vector<uint8_t>> jpeg;  // null until the first publish
    std::chrono::steady_clock::time_point published;  // or captured, when the publisher said
    uint64_t sequence = 0;
    int subscribers = 0;
  };
  struct Client {
    int fd = -1;  // closed (and set to -1) under mutex_ by the client's thread when it ends
    std::thread thread;
    bool done = false;  // guarded by mutex_
  };

  void accept_loop();
  void serve_client(Client* client);
  void stream_to(int fd, const std::string& stream);
  void reap_clients(bool all);
  std::string stream_list_locked() const;

  MjpegServerOptions options_;
  int listen_fd_ = -1;
  int wake_pipe_[2] = {-1, -1};  // the destructor writes to [1] to wake accept_loop
  int port_ = 0;

  mutable std::mutex mutex_;
  std::condition_variable frame_cv_;  // a frame was published, or stopping_
  bool stopping_ = false;
  std::map<std::string, Stream> streams_;
  std::list<Client> clients_;
  std::thread accept_thread_;
};

// One frame as the client received it. Times are the client's steady clock.
struct MjpegFrame {
  cv::Mat bgr;                                    // CV_8UC3, decoded with cv::imdecode
  std::chrono::steady_clock::time_point arrived;  // when its last byte was read
  // arrived minus the X-Frame-Age the server sent (arrived itself where it sent none): a
  // server replays its latest frame to every new connection, however old that frame is
  std::chrono::steady_clock::time_point published;
  uint64_t index = 0;  // 1, 2, ...: frames received by this client, over all its connections
};

struct MjpegClientOptions {
  std::string name;               // for messages: "camera '<name>': <url>: ..." ("" omits it)
  double connect_timeout = 2.0;   // s, for one TCP connect and the reply's headers
  double reconnect_delay = 0.25;  // s, between attempts after a failure or a dropped stream
};

// Reads http://host[:port]/path (a multipart/x-mixed-replace stream of JPEGs) in a background
// thread from construction on, reconnecting whenever the connection fails or drops. Parts with
// or without Content-Length are accepted. Frames are decoded on demand, in latest_after().
// Thread safety: every public member may be called from any thread.
class MjpegClient {
 public:
  using Clock = std::chrono::steady_clock;

  // Throws std::invalid_argument for a URL that is not http://host[:port]/path. Does not wait
  // for the connection (a server that is not up yet is tried again until it is).
  explicit MjpegClient(const std::string& url, const MjpegClientOptions& options = {});
  ~MjpegClient();  // closes the connection and joins the thread
  MjpegClient(const MjpegClient&) = delete;
  MjpegClient& operator=(const MjpegClient&) = delete;

  // The latest frame, provided it was published after t (see MjpegFrame); else waits for one
  // up to `timeout`. This is how a camera flushes its buffer: latest_after(time the arm
  // stopped, ...) is a frame captured since. Throws std::runtime_error starting "camera '<name>':
  // <url>: " on timeout (saying what the connection did: "connection refused: is `twinpick emulate
  // --mjpeg` running?", "connected, but no frame arrived in 0.5 s", ...), at once when the server
  // answered with an HTTP error or something other than an MJPEG stream, and when the frame is not
  // a JPEG.
  MjpegFrame latest_after(Clock::time_point t, std::chrono::duration<double> timeout);

  const std::string& url() const { return url_; }
  bool connected() const;            // a stream is open now
  uint64_t frames_received() const;  // the latest frame's index (0: none yet)
  int connections() const;           // streams opened so far (1 + reconnections)
  // Why the last connection failed or ended ("" while connected or not yet tried).
  std::string last_error() const;

 private:
  struct Received {
    std::shared_ptr<const std::vector<uint8_t>> jpeg;  // null until the first frame
    Clock::time_point arrived;
    Clock::time_point published;
    uint64_t index = 0;
  };

  void run();
  // one connection: returns when it drops or on stop, after set_error()
  void stream_once();
  void deliver(std::vector<uint8_t> jpeg, double age);
  std::string prefix() const;
  void set_error(const std::string& error, bool fatal);

  std::string url_;
  MjpegClientOptions options_;
  std::string host_;
  std::string port_;
  std::string path_;

  std::atomic<bool> stopping_{false};  // set under mutex_ (cv_ waits on it too)
  mutable std::mutex mutex_;
  std::condition_variable cv_;  // a frame arrived, the error changed, or stopping_
  bool connected_ = false;
  int connections_ = 0;
  std::string last_error_;  // "" while fine
  bool fatal_ = false;      // last_error_ is an answer from the server, not a network failure
  Received latest_;
  int wake_fd_ = -1;  // an eventfd the destructor signals, so that blocked polls end at once
  std::thread thread_;
};

}  // namespace twinpick::hardware
