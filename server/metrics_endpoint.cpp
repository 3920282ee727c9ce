#include "server/metrics_endpoint.h"

#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "server/process_metrics.h"

namespace toda::server {

namespace {

constexpr int kPollMs = 200;           // how often the accept loop checks for stop
constexpr int kRequestTimeoutMs = 2000;
constexpr std::size_t kMaxRequestBytes = 8192;

void send_all(int fd, const std::string& data) {
  std::size_t sent = 0;
  while (sent < data.size()) {
    const ssize_t n = ::send(fd, data.data() + sent, data.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) {
      if (n < 0 && errno == EINTR) continue;
      return;  // the scraper went away
    }
    sent += static_cast<std::size_t>(n);
  }
}

std::string response(const char* status, const std::string& content_type, const std::string& body,
                     const std::string& extra_headers = "") {
  return std::string("HTTP/1.1 ") + status + "\r\nContent-Type: " + content_type +
         "\r\nContent-Length: " + std::to_string(body.size()) + "\r\n" + extra_headers +
         "Connection: close\r\n\r\n" + body;
}

std::string trimmed(const std::string& s) {
  const auto begin = s.find_first_not_of(" \t\r\n");
  if (begin == std::string::npos) return "";
  return s.substr(begin, s.find_last_not_of(" \t\r\n") - begin + 1);
}

// The value of header `name` (case-insensitive), or nullopt.
std::optional<std::string> header_value(const std::string& request, const std::string& name) {
  std::size_t at = request.find("\r\n");
  while (at != std::string::npos && at + 2 < request.size()) {
    const std::size_t begin = at + 2;
    const std::size_t end = request.find("\r\n", begin);
    const std::string line = request.substr(begin, end == std::string::npos ? std::string::npos : end - begin);
    const std::size_t colon = line.find(':');
    if (colon == name.size() && std::equal(name.begin(), name.end(), line.begin(), [](char a, char b) {
          return std::tolower(static_cast<unsigned char>(a)) == std::tolower(static_cast<unsigned char>(b));
        }))
      return trimmed(line.substr(colon + 1));
    at = end;
  }
  return std::nullopt;
}

// Constant time in the length of `expected`.
bool same_secret(const std::string& given, const std::string& expected) {
  unsigned char diff = given.size() == expected.size() ? 0 : 1;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    diff |= static_cast<unsigned char>(expected[i] ^ (i < given.size() ? given[i] : 0));
  }
  return diff == 0;
}

bool is_loopback_host(const std::string& host) {
  return host == "localhost" || host == "::1" || host == "[::1]" || host.rfind("127.", 0) == 0;
}

}  // namespace

std::string read_metrics_token(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  if (!in || !std::getline(in, line)) throw std::runtime_error("metrics token file " + path + " cannot be read");
  const std::string token = trimmed(line);
  if (token.empty()) throw std::runtime_error("metrics token file " + path + " holds no token on its first line");
  return token;
}

MetricsEndpoint::MetricsEndpoint(const std::string& host, int port, std::shared_ptr<prometheus::Registry> registry,
                                 MetricsAccess access)
    : registry_(std::move(registry)), access_(std::move(access)) {
  const std::string address = host + ":" + std::to_string(port);
  if (port < 0 || port > 65535) throw std::runtime_error("metrics endpoint " + address + ": port out of range");
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* found = nullptr;
  const std::string bare = host.size() > 2 && host.front() == '[' && host.back() == ']' ? host.substr(1, host.size() - 2) : host;
  const int rc = ::getaddrinfo(bare.empty() ? nullptr : bare.c_str(), std::to_string(port).c_str(), &hints, &found);
  if (rc != 0) throw std::runtime_error("metrics endpoint " + address + ": " + ::gai_strerror(rc));
  std::string error = "no address";
  for (addrinfo* a = found; a && listen_fd_ < 0; a = a->ai_next) {
    const int fd = ::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) {
      error = std::strerror(errno);
      continue;
    }
    const int one = 1;
    ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
    if (::bind(fd, a->ai_addr, a->ai_addrlen) != 0 || ::listen(fd, 16) != 0) {
      error = std::strerror(errno);
      ::close(fd);
      continue;
    }
    sockaddr_storage bound{};
    socklen_t len = sizeof(bound);
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &len);
    port_ = bound.ss_family == AF_INET6 ? ntohs(reinterpret_cast<sockaddr_in6*>(&bound)->sin6_port)
                                        : ntohs(reinterpret_cast<sockaddr_in*>(&bound)->sin_port);
    listen_fd_ = fd;
  }
  ::freeaddrinfo(found);
  if (listen_fd_ < 0) throw std::runtime_error("metrics endpoint " + address + " cannot bind: " + error);
  if (access_.bearer_token.empty() && !is_loopback_host(host)) {
    spdlog::warn("metrics endpoint: /metrics on {} answers anyone who reaches it; give a --metrics-token-file or "
                 "bind a loopback or internal address",
                 address);
  }
  thread_ = std::thread([this] { serve(); });
}

MetricsEndpoint::~MetricsEndpoint() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  if (listen_fd_ >= 0) ::close(listen_fd_);
}

void MetricsEndpoint::serve() {
  while (!stop_) {
    pollfd p{listen_fd_, POLLIN, 0};
    const int ready = ::poll(&p, 1, kPollMs);
    if (ready <= 0) continue;
    const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
    if (fd < 0) continue;
    try {
      answer(fd);
    } catch (const std::exception& e) {
      spdlog::warn("metrics endpoint: {}", e.what());
    }
    ::close(fd);
  }
}

void MetricsEndpoint::answer(int fd) {
  std::string request;
  char buffer[1024];
  while (request.find("\r\n\r\n") == std::string::npos && request.size() < kMaxRequestBytes) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, kRequestTimeoutMs) <= 0) return;  // silent client: drop it
    const ssize_t n = ::recv(fd, buffer, sizeof(buffer), 0);
    if (n <= 0) return;
    request.append(buffer, static_cast<std::size_t>(n));
  }
  std::istringstream line(request.substr(0, request.find("\r\n")));
  std::string method, target;
  line >> method >> target;
  const std::string path = target.substr(0, target.find('?'));
  if (method != "GET" && method != "HEAD") {
    send_all(fd, response("405 Method Not Allowed", "text/plain", "only GET\n"));
    return;
  }
  if (path != "/metrics") {
    send_all(fd, response("404 Not Found", "text/plain", "metrics are at /metrics\n"));
    return;
  }
  if (!access_.bearer_token.empty()) {
    const auto authorization = header_value(request, "authorization");
    constexpr const char* kScheme = "Bearer ";
    if (!authorization || authorization->rfind(kScheme, 0) != 0) {
      send_all(fd, response("401 Unauthorized", "text/plain", "a bearer token is required\n",
                            "WWW-Authenticate: Bearer realm=\"toda metrics\"\r\n"));
      return;
    }
    if (!same_secret(trimmed(authorization->substr(7)), access_.bearer_token)) {
      send_all(fd, response("403 Forbidden", "text/plain", "wrong bearer token\n"));
      return;
    }
  }
  std::string out = response("200 OK", "text/plain; version=0.0.4; charset=utf-8", exposition_text(*registry_));
  if (method == "HEAD") out = out.substr(0, out.find("\r\n\r\n") + 4);
  send_all(fd, out);
}

}  // namespace toda::server
