// MJPEG over HTTP on the loopback interface: frames published by MjpegServer reach MjpegClients
// decoded and in order; latest_after() only accepts frames published after its time (also
// across a reconnection that replays the server's old frame); the routes (.jpg, index, 404,
// 405, 400, 503); two clients; clients that vanish; a server destroyed under its clients and
// one started again on the same port; a foreign stream without Content-Length.
#include "hardware/mjpeg.h"

#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <cstring>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <thread>

#include "tests/support/test_images.h"

namespace twinpick::hardware {
namespace {

using Catch::Matchers::Contains;
using Catch::Matchers::StartsWith;
using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

constexpr double kJpegTolerance = 6.0;  // per channel, flat colours at quality 90

// whether `got` is test_image(k) as far as JPEG allows
using testing::test_image;
bool looks_like(const cv::Mat& got, int k) { return testing::looks_like(got, k, kJpegTolerance); }

// polls `done` every millisecond until it holds or `ms` passed
bool eventually(const std::function<bool()>& done, int ms = 1000) {
  const auto deadline = Clock::now() + milliseconds(ms);
  while (!done()) {
    if (Clock::now() > deadline) return false;
    std::this_thread::sleep_for(milliseconds(1));
  }
  return true;
}

int connect_to(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0);
  return fd;
}

void send_text(int fd, const std::string& text) {
  REQUIRE(::send(fd, text.data(), text.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(text.size()));
}

// reads until the peer closes, `until` returns true on what came, or `ms` passed
std::string read_some(int fd, const std::function<bool(const std::string&)>& until, int ms = 1000) {
  std::string got;
  const auto deadline = Clock::now() + milliseconds(ms);
  while (!until(got) && Clock::now() < deadline) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 10) <= 0) continue;
    char buf[4096];
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    got.append(buf, static_cast<size_t>(n));
  }
  return got;
}

// one request, the whole reply (the server closes after replying)
std::string http(int port, const std::string& request) {
  const int fd = connect_to(port);
  send_text(fd, request);
  const std::string reply = read_some(fd, [](const std::string&) { return false; });
  ::close(fd);
  return reply;
}

std::string get(int port, const std::string& path) {
  return http(port, "GET " + path + " HTTP/1.1\r\nHost: localhost\r\n\r\n");
}

std::string body_of(const std::string& reply) {
  const size_t at = reply.find("\r\n\r\n");
  return at == std::string::npos ? "" : reply.substr(at + 4);
}

cv::Mat decode(const std::string& bytes) {
  return cv::imdecode(std::vector<uint8_t>(bytes.begin(), bytes.end()), cv::IMREAD_COLOR);
}

MjpegClientOptions fast_client(const std::string& name = "") {
  MjpegClientOptions o;
  o.name = name;
  o.connect_timeout = 0.5;
  o.reconnect_delay = 0.02;
  return o;
}

constexpr std::chrono::duration<double> kWait(1.0);

TEST_CASE("mjpeg: the server binds 127.0.0.1 on an ephemeral port", "[mjpeg]") {
  MjpegServer server;
  CHECK(server.port() > 0);
  CHECK(server.address() == "127.0.0.1");
  CHECK(server.url("top") == "http://127.0.0.1:" + std::to_string(server.port()) + "/top.mjpg");
  MjpegServer other;
  CHECK(other.port() != server.port());
  MjpegServerOptions same;
  same.port = server.port();
  CHECK_THROWS_WITH(MjpegServer(same),
                    Contains("cannot bind 127.0.0.1:" + std::to_string(server.port())) &&
                        Contains("Address already in use"));
}

TEST_CASE("mjpeg: a client receives the published frames, decoded, in order", "[mjpeg]") {
  MjpegServer server;
  server.add_stream("top");  // else a client asking before the first frame gets 404
  MjpegClient client(server.url("top"), fast_client("top"));
  CHECK(client.url() == server.url("top"));
  for (int k = 0; k < 4; ++k) {
    const auto before = Clock::now();
    CHECK(server.publish("top", test_image(k)) == static_cast<uint64_t>(k + 1));
    const MjpegFrame f = client.latest_after(before, kWait);
    CHECK(looks_like(f.bgr, k));
    CHECK(f.index == static_cast<uint64_t>(k + 1));
    CHECK(f.arrived > before);
    CHECK(f.published > before);
    CHECK(f.published <= f.arrived);
  }
  CHECK(client.connected());
  CHECK(client.frames_received() == 4);
  CHECK(client.connections() == 1);
  CHECK(!looks_like(test_image(0), 1));  // the check can fail
}

TEST_CASE("mjpeg: latest_after waits for a frame published after its time", "[mjpeg]") {
  MjpegServer server;
  server.add_stream("top");
  MjpegClient client(server.url("top"), fast_client("top"));
  const auto start = Clock::now();
  server.publish("top", test_image(1));
  CHECK(looks_like(client.latest_after(start, kWait).bgr, 1));

  // nothing newer: a timeout that names the camera and the URL
  const auto stopped = Clock::now();
  CHECK_THROWS_WITH(
      client.latest_after(stopped, std::chrono::duration<double>(0.1)),
      StartsWith("camera 'top': " + server.url("top") + ": ") && Contains("no new frame"));
  // the frame held is older than `stopped`: it is not returned, the next one is
  std::thread publisher([&] {
    std::this_thread::sleep_for(milliseconds(50));
    server.publish("top", test_image(2));
  });
  const MjpegFrame f = client.latest_after(stopped, kWait);
  publisher.join();
  CHECK(looks_like(f.bgr, 2));
  CHECK(f.index == 2);
  // a time before the latest frame returns it at once
  const auto t0 = Clock::now();
  CHECK(looks_like(client.latest_after(stopped, kWait).bgr, 2));
  CHECK(Clock::now() - t0 < milliseconds(20));
}

TEST_CASE("mjpeg: the old frame a new connection gets is not fresh", "[mjpeg]") {
  MjpegServer server;
  server.publish("top", test_image(1));
  std::this_thread::sleep_for(milliseconds(60));
  const auto asked = Clock::now();
  MjpegClient client(server.url("top"), fast_client());
  // the server replays frame 1 at once (a browser shows it), but it was published before `asked`
  REQUIRE(eventually([&] { return client.frames_received() == 1; }));
  CHECK_THROWS_WITH(client.latest_after(asked, std::chrono::duration<double>(0.05)),
                    Contains("no new frame"));
  const auto before = Clock::now();
  server.publish("top", test_image(3));
  const MjpegFrame f = client.latest_after(asked, kWait);
  CHECK(looks_like(f.bgr, 3));
  CHECK(f.published > before);
}

TEST_CASE("mjpeg: a frame of a scene captured before t is not fresh, though published after it", "[mjpeg]") {
  MjpegServer server;
  server.add_stream("top");
  MjpegClient client(server.url("top"), fast_client());
  // the emulator copies the twin's state, renders (slowly), then publishes
  const auto captured = Clock::now();
  std::this_thread::sleep_for(milliseconds(60));
  const auto asked = Clock::now();
  server.publish("top", test_image(1), captured);
  REQUIRE(eventually([&] { return client.frames_received() == 1; }));
  CHECK_THROWS_WITH(client.latest_after(asked, std::chrono::duration<double>(0.05)),
                    Contains("no new frame"));
  server.publish("top", test_image(2), Clock::now());
  const MjpegFrame f = client.latest_after(asked, kWait);
  CHECK(looks_like(f.bgr, 2));
  CHECK(f.published > asked);
}

TEST_CASE("mjpeg: GET /<stream>.jpg is the latest frame", "[mjpeg]") {
  MjpegServer server;
  server.publish("top", test_image(1));
  server.publish("top", test_image(2));
  const std::string reply = get(server.port(), "/top.jpg?nocache=1");
  CHECK_THAT(reply, StartsWith("HTTP/1.0 200 OK\r\n"));
  CHECK_THAT(reply, Contains("Content-Type: image/jpeg\r\n"));
  CHECK_THAT(reply, Contains("X-Sequence: 2\r\n"));
  const std::string body = body_of(reply);
  CHECK_THAT(reply, Contains("Content-Length: " + std::to_string(body.size()) + "\r\n"));
  CHECK(looks_like(decode(body), 2));
  CHECK(server.subscribers("top") == 0);  // single frames do not subscribe
}

TEST_CASE("mjpeg: the index, 404 for unknown streams, 405, 400 and 503", "[mjpeg]") {
  MjpegServer server;
  server.publish("top", test_image(0));
  server.add_stream("wrist");
  CHECK(server.streams() == std::vector<std::string>{"top", "wrist"});

  const std::string index = get(server.port(), "/");
  CHECK_THAT(index, StartsWith("HTTP/1.0 200 OK\r\n"));
  CHECK_THAT(index, Contains("Content-Type: text/html"));
  CHECK_THAT(index, Contains("href=\"/top.mjpg\"") && Contains("href=\"/wrist.jpg\""));

  const std::string unknown = get(server.port(), "/side.mjpg");
  CHECK_THAT(unknown, StartsWith("HTTP/1.0 404 Not Found\r\n"));
  CHECK_THAT(body_of(unknown), Contains("unknown stream 'side'") && Contains("top, wrist"));
  CHECK_THAT(get(server.port(), "/top.png"), StartsWith("HTTP/1.0 404"));
  CHECK_THAT(get(server.port(), "/a/b/top.mjpg"), StartsWith("HTTP/1.0 404"));

  const std::string post = http(server.port(), "POST /top.mjpg HTTP/1.1\r\nHost: x\r\n\r\n");
  CHECK_THAT(post, StartsWith("HTTP/1.0 405 Method Not Allowed\r\n") && Contains("Allow: GET"));
  CHECK_THAT(http(server.port(), "hello\r\n\r\n"), StartsWith("HTTP/1.0 400"));
  CHECK_THAT(get(server.port(), "/wrist.jpg"),
             StartsWith("HTTP/1.0 503") && Contains("'wrist' has no frame yet"));
}

TEST_CASE("mjpeg: the stream is multipart/x-mixed-replace with one JPEG per part", "[mjpeg]") {
  MjpegServer server;
  server.publish("top", test_image(1));
  const int fd = connect_to(server.port());
  send_text(fd, "GET /top.mjpg HTTP/1.0\r\n\r\n");
  REQUIRE(eventually([&] { return server.has_subscribers("top"); }));
  server.publish("top", test_image(2));
  // the third part's headers mean the second part is complete
  const std::string first = read_some(
      fd, [](const std::string& got) { return got.find("X-Sequence: 2\r\n") != got.npos; });
  server.publish("top", test_image(3));
  const std::string rest = read_some(
      fd, [](const std::string& got) { return got.find("X-Sequence: 3\r\n") != got.npos; });
  ::close(fd);
  const std::string reply = first + rest;
  CHECK_THAT(reply, StartsWith("HTTP/1.0 200 OK\r\n"));
  CHECK_THAT(reply,
             Contains("Content-Type: multipart/x-mixed-replace; boundary=twinpickframe\r\n"));
  // the second part, parsed by hand
  const size_t part = reply.find("--twinpickframe\r\nContent-Type: image/jpeg\r\nContent-Length: ",
                                 reply.find("X-Sequence: 1\r\n"));
  REQUIRE(part != std::string::npos);
  const size_t length_at = reply.find("Content-Length: ", part) + 16;
  const size_t length = std::stoul(reply.substr(length_at));
  const size_t start = reply.find("\r\n\r\n", part) + 4;
  REQUIRE(reply.size() >= start + length + 2);
  CHECK(reply.compare(start + length, 2, "\r\n") == 0);
  CHECK(looks_like(decode(reply.substr(start, length)), 2));
}

TEST_CASE("mjpeg: two clients both get every frame and are counted", "[mjpeg]") {
  MjpegServer server;
  CHECK(!server.has_subscribers("top"));
  server.add_stream("top");
  auto a = std::make_unique<MjpegClient>(server.url("top"), fast_client());
  MjpegClient b(server.url("top"), fast_client());
  REQUIRE(eventually([&] { return server.subscribers("top") == 2; }));
  for (int k = 0; k < 3; ++k) {
    const auto before = Clock::now();
    server.publish("top", test_image(k));
    CHECK(looks_like(a->latest_after(before, kWait).bgr, k));
    CHECK(looks_like(b.latest_after(before, kWait).bgr, k));
  }
  CHECK(a->frames_received() == 3);
  CHECK(b.frames_received() == 3);
  a.reset();
  CHECK(eventually([&] { return server.subscribers("top") == 1; }));
  CHECK(server.subscribers("side") == 0);
}

TEST_CASE("mjpeg: clients that vanish do not stop the server", "[mjpeg]") {
  MjpegServer server;
  server.publish("top", test_image(0));
  MjpegClient client(server.url("top"), fast_client());
  // one that resets the connection mid-stream, one that hangs up while frames are queued for
  // it, one that connects and never asks
  const int reset = connect_to(server.port());
  send_text(reset, "GET /top.mjpg HTTP/1.0\r\n\r\n");
  const int quiet = connect_to(server.port());
  send_text(quiet, "GET /top.mjpg HTTP/1.0\r\n\r\n");
  const int silent = connect_to(server.port());
  REQUIRE(eventually([&] { return server.subscribers("top") == 3; }));
  read_some(reset, [](const std::string& got) { return got.size() > 100; });
  const linger hard{1, 0};
  ::setsockopt(reset, SOL_SOCKET, SO_LINGER, &hard, sizeof hard);
  ::close(reset);
  ::close(quiet);
  for (int k = 1; k < 5; ++k) {
    const auto before = Clock::now();
    server.publish("top", test_image(k));
    CHECK(looks_like(client.latest_after(before, kWait).bgr, k));
  }
  CHECK(eventually([&] { return server.subscribers("top") == 1; }));
  CHECK(client.connections() == 1);
  ::close(silent);
}

TEST_CASE("mjpeg: a server destroyed under its clients, and the client reconnects", "[mjpeg]") {
  auto server = std::make_unique<MjpegServer>();
  server->add_stream("top");
  const int port = server->port();
  const std::string url = server->url("top");
  MjpegClient client(url, fast_client("top"));
  const int silent = connect_to(port);  // never sends its request
  const auto start = Clock::now();
  server->publish("top", test_image(1));
  CHECK(looks_like(client.latest_after(start, kWait).bgr, 1));

  const auto t0 = Clock::now();
  server.reset();
  CHECK(Clock::now() - t0 < milliseconds(500));
  CHECK(eventually([&] { return !client.connected(); }));
  CHECK(eventually([&] { return client.last_error().find("refused") != std::string::npos; }));
  CHECK_THROWS_WITH(client.latest_after(Clock::now(), std::chrono::duration<double>(0.1)),
                    StartsWith("camera 'top': " + url) && Contains("connection refused"));
  ::close(silent);

  MjpegServerOptions same;
  same.port = port;
  MjpegServer again(same);
  again.add_stream("top");
  const auto before = Clock::now();
  again.publish("top", test_image(2));
  const MjpegFrame f = client.latest_after(before, kWait);
  CHECK(looks_like(f.bgr, 2));
  CHECK(f.index == 2);
  CHECK(client.connections() == 2);
}

TEST_CASE("mjpeg: connection refused names the camera, the URL and the fix", "[mjpeg]") {
  const int port = MjpegServer().port();  // free again once that server is gone
  const std::string url = "http://127.0.0.1:" + std::to_string(port) + "/top.mjpg";
  MjpegClient client(url, fast_client("top"));
  CHECK_THROWS_WITH(client.latest_after(Clock::now(), std::chrono::duration<double>(0.2)),
                    StartsWith("camera 'top': " + url +
                               ": connection refused: is `twinpick emulate --mjpeg` running?"));
  CHECK(!client.connected());
}

TEST_CASE("mjpeg: an HTTP error fails at once with the server's message", "[mjpeg]") {
  MjpegServer server;
  server.publish("top", test_image(0));
  MjpegClient client("http://localhost:" + std::to_string(server.port()) + "/side.mjpg",
                     fast_client("side"));
  const auto t0 = Clock::now();
  CHECK_THROWS_WITH(client.latest_after(t0, std::chrono::duration<double>(5.0)),
                    Contains("camera 'side'") && Contains("HTTP 404 Not Found") &&
                        Contains("unknown stream 'side'; streams: top"));
  CHECK(Clock::now() - t0 < milliseconds(1000));
  MjpegClient single(server.url("top").replace(server.url("top").size() - 4, 4, "jpg"),
                     fast_client());
  CHECK_THROWS_WITH(single.latest_after(t0, std::chrono::duration<double>(5.0)),
                    Contains("not an MJPEG stream") && Contains("use the .mjpg URL"));
}

TEST_CASE("mjpeg: the client reads parts without Content-Length, dashed boundary", "[mjpeg]") {
  // a foreign server: quoted boundary that includes the "--", no Content-Length, a preamble
  const int listener = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(::bind(listener, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0);
  REQUIRE(::listen(listener, 1) == 0);
  socklen_t len = sizeof addr;
  ::getsockname(listener, reinterpret_cast<sockaddr*>(&addr), &len);
  const int port = ntohs(addr.sin_port);

  std::vector<uint8_t> jpeg[2];
  cv::imencode(".jpg", test_image(1), jpeg[0]);
  cv::imencode(".jpg", test_image(2), jpeg[1]);
  std::atomic<bool> done{false};
  std::string request;
  std::thread fake([&] {
    const int fd = ::accept(listener, nullptr, nullptr);
    request = read_some(
        fd, [](const std::string& got) { return got.find("\r\n\r\n") != std::string::npos; });
    std::string out =
        "HTTP/1.1 200 OK\r\nContent-Type: multipart/x-mixed-replace;boundary=\"--myboundary\""
        "\r\n\r\nthis is a preamble\r\n";
    for (const auto& j : jpeg) {
      out += "--myboundary\r\nContent-Type: image/jpeg\r\n\r\n";
      out.append(j.begin(), j.end());
      out += "\r\n";
    }
    out += "--myboundary\r\n";
    ::send(fd, out.data(), out.size(), MSG_NOSIGNAL);
    eventually([&] { return done.load(); });
    ::close(fd);
  });
  MjpegClient client("http://127.0.0.1:" + std::to_string(port) + "/?action=stream", fast_client());
  REQUIRE(eventually([&] { return client.frames_received() == 2; }));
  const MjpegFrame f = client.latest_after(Clock::time_point{}, kWait);
  done = true;
  fake.join();
  ::close(listener);
  CHECK(looks_like(f.bgr, 2));
  CHECK_THAT(request, StartsWith("GET /?action=stream HTTP/1.0\r\n") &&
                          Contains("Host: 127.0.0.1:" + std::to_string(port) + "\r\n"));
}

TEST_CASE("mjpeg: stream names, images and URLs are checked", "[mjpeg]") {
  MjpegServer server;
  CHECK_THROWS_AS(server.publish("a/b", test_image(0)), std::invalid_argument);
  CHECK_THROWS_AS(server.add_stream(""), std::invalid_argument);
  CHECK_THROWS_AS(server.publish("top", cv::Mat()), std::invalid_argument);
  CHECK_THROWS_AS(server.publish("top", cv::Mat(4, 4, CV_32F)), std::invalid_argument);
  CHECK(server.publish("grey_1-b", cv::Mat(8, 8, CV_8UC1, cv::Scalar(7))) == 1);
  for (const std::string url :
       {"rtsp://h/top.mjpg", "http://", "http://h:99999/x", "http://h:abc/x", "http://[::1/x"}) {
    CHECK_THROWS_WITH(MjpegClient(url), Contains("MJPEG URL '" + url + "'"));
  }
}

}  // namespace
}  // namespace twinpick::hardware
