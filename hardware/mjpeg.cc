#include "hardware/mjpeg.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <system_error>

namespace twinpick::hardware {
namespace {

using Clock = std::chrono::steady_clock;
using Seconds = std::chrono::duration<double>;

constexpr size_t kMaxRequest = 8192;                         // bytes of request line and headers
constexpr size_t kMaxPartHeaders = 16384;                    // bytes of one part's headers
constexpr size_t kMaxFrame = 64u << 20;                      // bytes of one JPEG
constexpr auto kPollSlice = std::chrono::milliseconds(100);  // how often blocked loops look up

std::string errno_text(int err) { return std::system_category().message(err); }

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\r\n") - b + 1);
}

std::string seconds_text(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g s", s);
  return buf;
}

bool valid_stream_name(const std::string& name) {
  if (name.empty() || name.size() > 64) return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-';
  });
}

void check_stream_name(const std::string& name) {
  if (!valid_stream_name(name)) {
    throw std::invalid_argument("MJPEG stream name '" + name +
                                "': use 1 to 64 characters of A-Z, a-z, 0-9, _ and -");
  }
}

// sends all n bytes; false when the peer is gone (never raises SIGPIPE)
bool send_all(int fd, const void* data, size_t n, int flags = 0) {
  const char* p = static_cast<const char*>(data);
  while (n > 0) {
    const ssize_t sent = ::send(fd, p, n, flags | MSG_NOSIGNAL);
    if (sent < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    p += sent;
    n -= static_cast<size_t>(sent);
  }
  return true;
}

bool send_text(int fd, const std::string& s, int flags = 0) {
  return send_all(fd, s.data(), s.size(), flags);
}

// a complete reply with a body
void send_reply(int fd, const std::string& status, const std::string& content_type,
                const std::string& body, const std::string& extra_headers = "") {
  const std::string head = "HTTP/1.0 " + status + "\r\nContent-Type: " + content_type +
                           "\r\nContent-Length: " + std::to_string(body.size()) +
                           "\r\nCache-Control: no-cache, no-store\r\n" + extra_headers +
                           "Connection: close\r\n\r\n";
  if (send_text(fd, head, MSG_MORE)) send_text(fd, body);
}

// true when the peer closed its end (or the socket failed); reads and drops whatever it sent
bool peer_closed(int fd) {
  pollfd p{fd, POLLIN, 0};
  if (::poll(&p, 1, 0) <= 0) return false;
  if (p.revents & (POLLERR | POLLNVAL)) return true;
  char buf[512];
  const ssize_t n = ::recv(fd, buf, sizeof buf, MSG_DONTWAIT);
  if (n == 0) return true;
  if (n < 0) return errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR;
  return false;
}

// position just past the first empty line at or after `from` ("\r\n\r\n" or "\n\n"), or npos
size_t end_of_headers(const std::string& buf, size_t from, size_t* headers_end) {
  size_t best = std::string::npos;
  for (const char* sep : {"\n\r\n", "\n\n"}) {
    const size_t at = buf.find(sep, from);
    if (at != std::string::npos && at < best) {
      best = at;
      *headers_end = at;
    }
  }
  if (best == std::string::npos) return best;
  return best + (buf.compare(best, 3, "\n\r\n") == 0 ? 3 : 2);
}

// the value of header `name` (lower case) in "Name: value" lines, or ""
std::string header_value(const std::string& headers, const std::string& name) {
  size_t start = 0;
  while (start < headers.size()) {
    size_t end = headers.find('\n', start);
    if (end == std::string::npos) end = headers.size();
    const std::string line = headers.substr(start, end - start);
    const size_t colon = line.find(':');
    if (colon != std::string::npos && lower(trim(line.substr(0, colon))) == name) {
      return trim(line.substr(colon + 1));
    }
    start = end + 1;
  }
  return "";
}

std::string host_for_url(const std::string& host) {
  return host.find(':') != std::string::npos ? "[" + host + "]" : host;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// MjpegServer

MjpegServer::MjpegServer(const MjpegServerOptions& options) : options_(options) {
  if (options_.jpeg_quality < 0 || options_.jpeg_quality > 100) {
    throw std::invalid_argument("MJPEG server: jpeg_quality " +
                                std::to_string(options_.jpeg_quality) + " is not in 0 ~ 100");
  }
  if (options_.port < 0 || options_.port > 65535) {
    throw std::invalid_argument("MJPEG server: port " + std::to_string(options_.port) +
                                " is not in 0 ~ 65535");
  }
  if (options_.boundary.empty() || options_.boundary.find_first_of("\r\n\"") != std::string::npos) {
    throw std::invalid_argument("MJPEG server: the boundary must be a non-empty token");
  }
  const std::string where = options_.address + ":" + std::to_string(options_.port);

  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* found = nullptr;
  const int gai = ::getaddrinfo(options_.address.c_str(), std::to_string(options_.port).c_str(),
                                &hints, &found);
  if (gai != 0) {
    throw std::runtime_error("MJPEG server: cannot resolve address '" + options_.address +
                             "': " + ::gai_strerror(gai));
  }
  int err = 0;
  for (addrinfo* a = found; a != nullptr && listen_fd_ < 0; a = a->ai_next) {
    const int fd = ::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) {
      err = errno;
      continue;
    }
    const int one = 1;
    ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (::bind(fd, a->ai_addr, a->ai_addrlen) != 0 || ::listen(fd, 16) != 0) {
      err = errno;
      ::close(fd);
      continue;
    }
    listen_fd_ = fd;
  }
  ::freeaddrinfo(found);
  if (listen_fd_ < 0) {
    std::string hint;
    if (err == EADDRINUSE) hint = ": is another server running? choose another port";
    if (err == EACCES) hint = ": ports below 1024 need root; choose another port";
    if (err == EADDRNOTAVAIL) hint = ": no interface of this machine has that address";
    throw std::runtime_error("MJPEG server: cannot bind " + where + ": " + errno_text(err) + hint);
  }

  sockaddr_storage bound{};
  socklen_t len = sizeof bound;
  ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&bound), &len);
  if (bound.ss_family == AF_INET6) {
    port_ = ntohs(reinterpret_cast<sockaddr_in6*>(&bound)->sin6_port);
  } else {
    port_ = ntohs(reinterpret_cast<sockaddr_in*>(&bound)->sin_port);
  }
  if (::pipe2(wake_pipe_, O_CLOEXEC | O_NONBLOCK) != 0) {
    err = errno;
    ::close(listen_fd_);
    throw std::runtime_error("MJPEG server: cannot create a pipe: " + errno_text(err));
  }
  accept_thread_ = std::thread(&MjpegServer::accept_loop, this);
}

MjpegServer::~MjpegServer() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
    // wakes clients blocked in recv or send; their fds are closed only after the join
    for (Client& c : clients_) {
      if (c.fd >= 0) ::shutdown(c.fd, SHUT_RDWR);
    }
  }
  frame_cv_.notify_all();
  const char byte = 0;
  while (::write(wake_pipe_[1], &byte, 1) < 0 && errno == EINTR) {
  }
  accept_thread_.join();
  reap_clients(true);
  ::close(listen_fd_);
  ::close(wake_pipe_[0]);
  ::close(wake_pipe_[1]);
}

std::string MjpegServer::url(const std::string& stream) const {
  return "http://" + host_for_url(options_.address) + ":" + std::to_string(port_) + "/" + stream +
         ".mjpg";
}

void MjpegServer::add_stream(const std::string& stream) {
  check_stream_name(stream);
  std::lock_guard<std::mutex> lock(mutex_);
  streams_[stream];
}

uint64_t MjpegServer::publish(const std::string& stream, std::vector<uint8_t> jpeg, Clock::time_point captured) {
  check_stream_name(stream);
  auto frame = std::make_shared<const std::vector<uint8_t>>(std::move(jpeg));
  uint64_t sequence = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    Stream& s = streams_[stream];
    s.jpeg = std::move(frame);
    s.published = std::min(captured, Clock::now());
    sequence = ++s.sequence;
  }
  frame_cv_.notify_all();
  return sequence;
}

uint64_t MjpegServer::publish(const std::string& stream, const cv::Mat& image, Clock::time_point captured) {
  if (image.empty() || (image.type() != CV_8UC3 && image.type() != CV_8UC1)) {
    throw std::invalid_argument("MJPEG stream '" + stream +
                                "': publish needs a non-empty CV_8UC3 (BGR) or CV_8UC1 image");
  }
  std::vector<uint8_t> jpeg;
  cv::imencode(".jpg", image, jpeg, {cv::IMWRITE_JPEG_QUALITY, options_.jpeg_quality});
  return publish(stream, std::move(jpeg), captured);
}

int MjpegServer::subscribers(const std::string& stream) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = streams_.find(stream);
  return it == streams_.end() ? 0 : it->second.subscribers;
}

std::vector<std::string> MjpegServer::streams() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<std::string> names;
  for (const auto& [name, s] : streams_) names.push_back(name);
  return names;
}

std::string MjpegServer::stream_list_locked() const {
  if (streams_.empty()) return "none yet";
  std::string list;
  for (const auto& [name, s] : streams_) list += (list.empty() ? "" : ", ") + name;
  return list;
}

void MjpegServer::accept_loop() {
  pollfd fds[2] = {{listen_fd_, POLLIN, 0}, {wake_pipe_[0], POLLIN, 0}};
  while (true) {
    const int ready = ::poll(fds, 2, 500);
    if (ready < 0 && errno != EINTR) break;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (stopping_) break;
    }
    reap_clients(false);
    if (ready <= 0 || !(fds[0].revents & POLLIN)) continue;
    const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
    if (fd < 0) {
      // out of descriptors: let the clients finish before trying again
      if (errno == EMFILE || errno == ENFILE) std::this_thread::sleep_for(kPollSlice);
      continue;
    }
    std::unique_lock<std::mutex> lock(mutex_);
    if (stopping_) {
      lock.unlock();
      ::close(fd);
      break;
    }
    if (static_cast<int>(clients_.size()) >= options_.max_clients) {
      lock.unlock();
      send_reply(fd, "503 Service Unavailable", "text/plain",
                 "too many clients (" + std::to_string(options_.max_clients) + ")\n");
      ::close(fd);
      continue;
    }
    Client& client = clients_.emplace_back();
    client.fd = fd;
    client.thread = std::thread(&MjpegServer::serve_client, this, &client);
  }
}

void MjpegServer::reap_clients(bool all) {
  std::list<Client> finished;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (auto it = clients_.begin(); it != clients_.end();) {
      const auto next = std::next(it);
      if (all || it->done) finished.splice(finished.end(), clients_, it);
      it = next;
    }
  }
  for (Client& c : finished) c.thread.join();  // each closed its own fd
}

void MjpegServer::serve_client(Client* client) {
  const int fd = client->fd;
  try {
    // a client that stops reading is dropped rather than holding its thread for ever
    const timeval send_timeout{10, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &send_timeout, sizeof send_timeout);

    // the request line and headers
    std::string request;
    const auto deadline = Clock::now() + std::chrono::seconds(5);
    size_t headers_end = 0;
    while (end_of_headers(request, 0, &headers_end) == std::string::npos) {
      if (request.size() > kMaxRequest || Clock::now() > deadline) {
        send_reply(fd, "400 Bad Request", "text/plain", "request too long or too slow\n");
        request.clear();
        break;
      }
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(kPollSlice.count())) <= 0) continue;
      char buf[2048];
      const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
      if (n <= 0) {
        request.clear();
        break;
      }
      request.append(buf, static_cast<size_t>(n));
    }
    if (!request.empty()) {
      const std::string line = trim(request.substr(0, request.find('\n')));
      const size_t s1 = line.find(' ');
      const size_t s2 = s1 == std::string::npos ? s1 : line.find(' ', s1 + 1);
      if (s2 == std::string::npos || line.compare(s2 + 1, 5, "HTTP/") != 0) {
        send_reply(fd, "400 Bad Request", "text/plain", "malformed request line\n");
      } else if (line.substr(0, s1) != "GET") {
        send_reply(fd, "405 Method Not Allowed", "text/plain",
                   "only GET is served (asked for " + line.substr(0, s1) + ")\n", "Allow: GET\r\n");
      } else {
        std::string target = line.substr(s1 + 1, s2 - s1 - 1);
        target = target.substr(0, target.find_first_of("?#"));
        // absolute form (a proxy's request): http://host:port/path
        if (lower(target.substr(0, 7)) == "http://") {
          target =
              target.find('/', 7) == std::string::npos ? "/" : target.substr(target.find('/', 7));
        }
        const size_t dot = target.rfind('.');
        const std::string name =
            dot == std::string::npos || target.empty() ? "" : target.substr(1, dot - 1);
        const std::string ext = dot == std::string::npos ? "" : target.substr(dot + 1);
        std::unique_lock<std::mutex> lock(mutex_);
        const auto it = streams_.find(name);
        if (target == "/" || target == "/index.html") {
          std::string html =
              "<!DOCTYPE html>\n<html><head><title>twinpick cameras</title></head><body>\n"
              "<h1>twinpick cameras</h1>\n<ul>\n";
          for (const auto& [stream, s] : streams_) {
            html += "<li>" + stream + ": <a href=\"/" + stream + ".mjpg\">" + stream +
                    ".mjpg</a> (stream), <a href=\"/" + stream + ".jpg\">" + stream +
                    ".jpg</a> (latest frame)<br><img src=\"/" + stream + ".mjpg\" alt=\"" + stream +
                    "\"></li>\n";
          }
          if (streams_.empty()) html += "<li>no streams yet</li>\n";
          html += "</ul>\n</body></html>\n";
          lock.unlock();
          send_reply(fd, "200 OK", "text/html; charset=utf-8", html);
        } else if ((ext != "mjpg" && ext != "jpg") || it == streams_.end()) {
          const std::string body = (ext == "mjpg" || ext == "jpg" ? "unknown stream '" + name + "'"
                                                                  : "no page " + target) +
                                   "; streams: " + stream_list_locked() +
                                   " (GET /<stream>.mjpg or /<stream>.jpg)\n";
          lock.unlock();
          send_reply(fd, "404 Not Found", "text/plain", body);
        } else if (ext == "jpg") {
          const auto jpeg = it->second.jpeg;
          const double age = Seconds(Clock::now() - it->second.published).count();
          const uint64_t sequence = it->second.sequence;
          lock.unlock();
          if (!jpeg) {
            send_reply(fd, "503 Service Unavailable", "text/plain",
                       "stream '" + name + "' has no frame yet\n");
          } else {
            char headers[96];
            std::snprintf(headers, sizeof headers, "X-Sequence: %llu\r\nX-Frame-Age: %.6f\r\n",
                          static_cast<unsigned long long>(sequence), age);
            send_reply(fd, "200 OK", "image/jpeg", std::string(jpeg->begin(), jpeg->end()),
                       headers);
          }
        } else {
          lock.unlock();
          stream_to(fd, name);
        }
      }
    }
  } catch (const std::exception&) {
    // a failed client (out of memory, ...) ends its own connection only
  }
  // closed here, so that the peer sees the end of the reply now, not when reaped
  std::lock_guard<std::mutex> lock(mutex_);
  ::close(fd);
  client->fd = -1;
  client->done = true;
}

void MjpegServer::stream_to(int fd, const std::string& stream) {
  const std::string head =
      "HTTP/1.0 200 OK\r\nContent-Type: multipart/x-mixed-replace; boundary=" + options_.boundary +
      "\r\nCache-Control: no-cache, no-store, must-revalidate\r\nPragma: no-cache\r\n"
      "Connection: close\r\n\r\n";
  if (!send_text(fd, head)) return;

  std::unique_lock<std::mutex> lock(mutex_);
  Stream& s = streams_.at(stream);  // streams are never removed
  ++s.subscribers;
  uint64_t sent = 0;
  while (!stopping_) {
    frame_cv_.wait_for(lock, kPollSlice, [&] { return stopping_ || s.sequence > sent; });
    if (stopping_) break;
    if (s.sequence <= sent) {
      // idle: notice a client that went away, so subscribers() stays true
      lock.unlock();
      const bool closed = peer_closed(fd);
      lock.lock();
      if (closed) break;
      continue;
    }
    const auto jpeg = s.jpeg;
    const uint64_t sequence = s.sequence;
    const double age = Seconds(Clock::now() - s.published).count();
    lock.unlock();
    char part[256];
    std::snprintf(part, sizeof part,
                  "--%s\r\nContent-Type: image/jpeg\r\nContent-Length: %zu\r\n"
                  "X-Sequence: %llu\r\nX-Frame-Age: %.6f\r\n\r\n",
                  options_.boundary.c_str(), jpeg->size(),
                  static_cast<unsigned long long>(sequence), age);
    const bool ok = send_text(fd, part, MSG_MORE) &&
                    send_all(fd, jpeg->data(), jpeg->size(), MSG_MORE) && send_text(fd, "\r\n");
    lock.lock();
    if (!ok) break;
    sent = sequence;
  }
  --s.subscribers;
}

// ---------------------------------------------------------------------------------------------
// MjpegClient

MjpegClient::MjpegClient(const std::string& url, const MjpegClientOptions& options)
    : url_(url), options_(options) {
  const auto bad = [&](const std::string& why) {
    return std::invalid_argument(
        (options_.name.empty() ? "" : "camera '" + options_.name + "': ") + "MJPEG URL '" + url +
        "': " + why + " (expected http://host[:port]/path, e.g. http://127.0.0.1:8081/top.mjpg)");
  };
  if (lower(url.substr(0, 7)) != "http://") throw bad("not an http:// URL");
  const std::string rest = url.substr(7);
  const size_t slash = rest.find('/');
  const std::string authority = rest.substr(0, slash);
  path_ = slash == std::string::npos ? "/" : rest.substr(slash);
  if (authority.find('@') != std::string::npos) throw bad("user names are not supported");
  std::string port;
  if (!authority.empty() && authority[0] == '[') {
    const size_t close = authority.find(']');
    if (close == std::string::npos) throw bad("unclosed [ in the host");
    host_ = authority.substr(1, close - 1);
    if (close + 1 < authority.size()) {
      if (authority[close + 1] != ':') throw bad("junk after the host");
      port = authority.substr(close + 2);
    }
  } else {
    const size_t colon = authority.find(':');
    host_ = authority.substr(0, colon);
    if (colon != std::string::npos) port = authority.substr(colon + 1);
  }
  if (host_.empty()) throw bad("no host");
  if (port.empty() && authority.back() != ':') port = "80";
  const auto digit = [](char c) { return std::isdigit(static_cast<unsigned char>(c)) != 0; };
  if (port.empty() || port.size() > 5 || !std::all_of(port.begin(), port.end(), digit) ||
      std::stoi(port) < 1 || std::stoi(port) > 65535) {
    throw bad("port '" + port + "' is not a number in 1 ~ 65535");
  }
  port_ = port;
  wake_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (wake_fd_ < 0) {
    throw std::runtime_error(prefix() + "cannot create an eventfd: " + errno_text(errno));
  }
  thread_ = std::thread(&MjpegClient::run, this);
}

MjpegClient::~MjpegClient() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  cv_.notify_all();
  const uint64_t one = 1;
  while (::write(wake_fd_, &one, sizeof one) < 0 && errno == EINTR) {
  }
  thread_.join();
  ::close(wake_fd_);
}

bool MjpegClient::connected() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return connected_;
}

uint64_t MjpegClient::frames_received() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return latest_.index;
}

int MjpegClient::connections() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return connections_;
}

std::string MjpegClient::last_error() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return last_error_;
}

std::string MjpegClient::prefix() const {
  return (options_.name.empty() ? "" : "camera '" + options_.name + "': ") + url_ + ": ";
}

void MjpegClient::set_error(const std::string& error, bool fatal) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    connected_ = false;
    last_error_ = error;
    fatal_ = fatal;
  }
  cv_.notify_all();
}

void MjpegClient::deliver(std::vector<uint8_t> jpeg, double age) {
  const auto arrived = Clock::now();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    latest_.jpeg = std::make_shared<const std::vector<uint8_t>>(std::move(jpeg));
    latest_.arrived = arrived;
    latest_.published =
        arrived - std::chrono::duration_cast<Clock::duration>(Seconds(std::max(0.0, age)));
    ++latest_.index;
  }
  cv_.notify_all();
}

void MjpegClient::run() {
  while (!stopping_) {
    stream_once();
    // also after an HTTP error: a restarting server answers 404 until its streams are added
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait_for(lock, Seconds(options_.reconnect_delay), [&] { return stopping_.load(); });
  }
}

void MjpegClient::stream_once() {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_NUMERICSERV;
  addrinfo* found = nullptr;
  const int gai = ::getaddrinfo(host_.c_str(), port_.c_str(), &hints, &found);
  if (gai != 0) {
    set_error("cannot resolve host '" + host_ + "': " + ::gai_strerror(gai), false);
    return;
  }

  // connect, without blocking past connect_timeout or stop
  int fd = -1;
  std::string error;
  for (addrinfo* a = found; a != nullptr && fd < 0 && !stopping_; a = a->ai_next) {
    const int s =
        ::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK, a->ai_protocol);
    if (s < 0) {
      error = errno_text(errno);
      continue;
    }
    int err = 0;
    if (::connect(s, a->ai_addr, a->ai_addrlen) != 0) {
      err = errno;
      if (err == EINPROGRESS) {
        err = ETIMEDOUT;
        const auto deadline = Clock::now() + Seconds(options_.connect_timeout);
        while (!stopping_ && Clock::now() < deadline) {
          pollfd p[2] = {{s, POLLOUT, 0}, {wake_fd_, POLLIN, 0}};
          if (::poll(p, 2, static_cast<int>(kPollSlice.count())) > 0 && p[0].revents) {
            socklen_t len = sizeof err;
            ::getsockopt(s, SOL_SOCKET, SO_ERROR, &err, &len);
            break;
          }
        }
      }
    }
    if (err == 0) {
      fd = s;
      break;
    }
    ::close(s);
    if (err == ECONNREFUSED) {
      error = "connection refused: is `twinpick emulate --mjpeg` running?";
    } else if (err == ETIMEDOUT) {
      error = "no answer to connect within " + seconds_text(options_.connect_timeout) +
              " (wrong host? firewall?)";
    } else {
      error = "cannot connect: " + errno_text(err);
    }
  }
  ::freeaddrinfo(found);
  if (fd < 0) {
    if (!stopping_) set_error(error.empty() ? "cannot connect" : error, false);
    return;
  }

  // what to do when this connection ends
  std::string buf;
  size_t pos = 0;  // bytes of buf consumed
  enum class Read { kData, kClosed, kFailed, kStopped, kIdle };
  std::string read_error;
  const auto read_more = [&]() {
    pollfd p[2] = {{fd, POLLIN, 0}, {wake_fd_, POLLIN, 0}};
    const int ready = ::poll(p, 2, static_cast<int>(kPollSlice.count()));
    if (stopping_) return Read::kStopped;
    if (ready <= 0 || !p[0].revents) return Read::kIdle;
    char chunk[65536];
    const ssize_t n = ::recv(fd, chunk, sizeof chunk, 0);
    if (n == 0) return Read::kClosed;
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return Read::kIdle;
      read_error = errno_text(errno);
      return Read::kFailed;
    }
    buf.append(chunk, static_cast<size_t>(n));
    return Read::kData;
  };
  const auto finish = [&](const std::string& why, bool fatal) {
    ::close(fd);
    if (!stopping_) set_error(why, fatal);
  };
  const auto ended = [&](Read r) {
    if (r == Read::kClosed) finish("the server closed the stream", false);
    if (r == Read::kFailed) finish("stream failed: " + read_error, false);
    if (r == Read::kStopped) finish("", false);
  };

  const std::string request = "GET " + path_ + " HTTP/1.0\r\nHost: " + host_for_url(host_) + ":" +
                              port_ +
                              "\r\nUser-Agent: twinpick\r\nAccept: multipart/x-mixed-replace, "
                              "image/jpeg\r\nConnection: close\r\n\r\n";
  if (!send_text(fd, request)) {
    finish("cannot send the request: " + errno_text(errno), false);
    return;
  }

  // the reply's status line and headers
  size_t headers_end = 0;
  size_t body = std::string::npos;
  const auto deadline = Clock::now() + Seconds(options_.connect_timeout);
  while ((body = end_of_headers(buf, 0, &headers_end)) == std::string::npos) {
    if (buf.size() > kMaxRequest) return finish("the reply's headers are too long", true);
    if (Clock::now() > deadline) {
      return finish("connected, but no reply within " + seconds_text(options_.connect_timeout),
                    false);
    }
    const Read r = read_more();
    if (r == Read::kClosed && !buf.empty()) return finish("the reply ended in its headers", true);
    if (r != Read::kData && r != Read::kIdle) return ended(r);
  }
  const std::string headers = buf.substr(0, headers_end);
  const std::string status = trim(headers.substr(0, headers.find('\n')));
  if (status.compare(0, 5, "HTTP/") != 0) return finish("not an HTTP reply: " + status, true);
  const std::string code = status.substr(status.find(' ') + 1, 3);
  if (code != "200") {
    // the server's message, as far as it came at once
    for (int i = 0; i < 3 && buf.size() < body + 512; ++i) {
      const Read r = read_more();
      if (r != Read::kData && r != Read::kIdle) break;
    }
    std::string message = trim(buf.substr(std::min(body, buf.size()), 512));
    message = message.substr(0, message.find('\n'));
    return finish(
        "HTTP " + status.substr(status.find(' ') + 1) + (message.empty() ? "" : ": " + message),
        true);
  }
  const std::string type = header_value(headers, "content-type");
  if (lower(type).rfind("multipart/x-mixed-replace", 0) != 0) {
    return finish("serves '" + type + "', not an MJPEG stream (multipart/x-mixed-replace)" +
                      (lower(type).rfind("image/jpeg", 0) == 0 ? ": use the .mjpg URL" : ""),
                  true);
  }
  std::string boundary;
  const size_t b = lower(type).find("boundary=");
  if (b != std::string::npos) {
    boundary = trim(type.substr(b + 9));
    boundary = boundary.substr(0, boundary.find(';'));
    if (boundary.size() >= 2 && boundary.front() == '"') {
      boundary = boundary.substr(1, boundary.find('"', 1) - 1);
    }
  }
  // servers differ in whether the declared boundary includes the delimiter's "--": look for
  // the token without them
  const size_t dashes = boundary.find_first_not_of('-');
  if (dashes != std::string::npos) boundary = boundary.substr(dashes);
  if (boundary.empty()) return finish("the stream declares no multipart boundary", true);

  {
    std::lock_guard<std::mutex> lock(mutex_);
    connected_ = true;
    ++connections_;
    last_error_.clear();
    fatal_ = false;
  }
  cv_.notify_all();

  // the parts: boundary line, headers, JPEG (Content-Length bytes, or up to the next boundary)
  pos = body;
  while (true) {
    // boundary line
    size_t at = buf.find(boundary, pos);
    size_t eol = at == std::string::npos ? at : buf.find('\n', at + boundary.size());
    while (eol == std::string::npos) {
      if (at == std::string::npos && buf.size() - pos > boundary.size()) {
        pos = buf.size() - boundary.size();  // preamble or junk: drop it
        buf.erase(0, pos);
        pos = 0;
      }
      const Read r = read_more();
      if (r != Read::kData && r != Read::kIdle) return ended(r);
      at = buf.find(boundary, pos);
      eol = at == std::string::npos ? at : buf.find('\n', at + boundary.size());
    }
    if (buf.compare(at + boundary.size(), 2, "--") == 0) {
      return finish("the server ended the stream", false);
    }
    pos = eol;  // the '\n' that ends the boundary line starts the header search

    // part headers
    size_t part_headers_end = 0;
    size_t start = std::string::npos;
    while ((start = end_of_headers(buf, pos, &part_headers_end)) == std::string::npos) {
      if (buf.size() - pos > kMaxPartHeaders) {
        return finish("a part's headers are too long (not an MJPEG stream?)", false);
      }
      const Read r = read_more();
      if (r != Read::kData && r != Read::kIdle) return ended(r);
    }
    const std::string part = buf.substr(pos, part_headers_end - pos);
    const std::string length_text = header_value(part, "content-length");
    const std::string age_text = header_value(part, "x-frame-age");
    const double age = age_text.empty() ? 0.0 : std::atof(age_text.c_str());

    // the JPEG
    size_t end = std::string::npos;
    if (!length_text.empty()) {
      const unsigned long long length = std::strtoull(length_text.c_str(), nullptr, 10);
      if (length > kMaxFrame) return finish("a frame of " + length_text + " bytes", false);
      while (buf.size() - start < length) {
        const Read r = read_more();
        if (r != Read::kData && r != Read::kIdle) return ended(r);
      }
      end = start + length;
      pos = end;
    } else {
      while ((end = buf.find(boundary, start)) == std::string::npos) {
        if (buf.size() - start > kMaxFrame) return finish("a frame without end", false);
        const Read r = read_more();
        if (r != Read::kData && r != Read::kIdle) return ended(r);
      }
      pos = end;
      // a JPEG ends in FF D9: what precedes the boundary token is delimiter
      while (end > start && (buf[end - 1] == '-' || buf[end - 1] == '\r' || buf[end - 1] == '\n'))
        --end;
    }
    deliver(std::vector<uint8_t>(buf.begin() + static_cast<std::ptrdiff_t>(start),
                                 buf.begin() + static_cast<std::ptrdiff_t>(end)),
            age);
    // drop what was consumed
    buf.erase(0, pos);
    pos = 0;
  }
}

MjpegFrame MjpegClient::latest_after(Clock::time_point t, std::chrono::duration<double> timeout) {
  const auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(timeout);
  Received got;
  {
    std::unique_lock<std::mutex> lock(mutex_);
    while (!(latest_.jpeg && latest_.published > t)) {
      if (fatal_) throw std::runtime_error(prefix() + last_error_);
      if (cv_.wait_until(lock, deadline) == std::cv_status::timeout &&
          !(latest_.jpeg && latest_.published > t)) {
        const std::string waited = seconds_text(timeout.count());
        if (fatal_ || (!connected_ && !last_error_.empty())) {
          throw std::runtime_error(prefix() + last_error_ + " (waited " + waited + ")");
        }
        if (!connected_) throw std::runtime_error(prefix() + "not connected within " + waited);
        throw std::runtime_error(prefix() + "connected, but no new frame arrived within " + waited +
                                 " (" + std::to_string(latest_.index) +
                                 " received so far): is anything publishing?");
      }
    }
    got = latest_;
  }
  MjpegFrame frame;
  frame.bgr = cv::imdecode(
      cv::Mat(1, static_cast<int>(got.jpeg->size()), CV_8U, const_cast<uint8_t*>(got.jpeg->data())),
      cv::IMREAD_COLOR);
  if (frame.bgr.empty()) {
    throw std::runtime_error(prefix() + "frame " + std::to_string(got.index) + " (" +
                             std::to_string(got.jpeg->size()) + " bytes) is not a JPEG");
  }
  frame.arrived = got.arrived;
  frame.published = got.published;
  frame.index = got.index;
  return frame;
}

}  // namespace twinpick::hardware
