// A minimal HTTP endpoint that serves a prometheus-cpp registry at /metrics
// in the Prometheus text format (0.0.4).
//
// Why not prometheus::Exposer: its embedded civetweb starts its threads with
// a fixed 100 KiB stack, and in a process that also loads LibTorch's CUDA
// libraries (the `toda` executable) the static TLS alone is larger than that,
// so pthread_create fails and the Exposer cannot start. This endpoint uses
// one std::thread with the default stack and handles scrapes one at a time,
// which is all a Prometheus server needs.
//
// Guarantees: GET /metrics answers 200 with the registry's current samples
// and the process metrics (process_metrics.h);
// any other path 404, any other method 405; a client that sends nothing is
// dropped after a short timeout, so it cannot stall later scrapes. With a
// bearer token (MetricsAccess), a scrape without an "Authorization: Bearer"
// header gets 401 (with WWW-Authenticate) and one with another token 403,
// the token compared in constant time; Prometheus sends it with its scrape
// config's `authorization: {credentials_file: ...}`. The destructor stops
// the thread and closes the socket.
#pragma once

#include <prometheus/registry.h>

#include <atomic>
#include <memory>
#include <string>
#include <thread>

namespace toda::server {

// Who may scrape: everyone that reaches the address, or only the holders of
// a bearer token.
struct MetricsAccess {
  std::string bearer_token;  // empty: no token asked for
};

// The token of a --metrics-token-file: the file's first line without
// surrounding whitespace. Throws std::runtime_error naming the file when it
// cannot be read or holds no token.
std::string read_metrics_token(const std::string& path);

class MetricsEndpoint {
 public:
  // Binds host:port (port 0 picks a free one) and starts serving. Throws
  // std::runtime_error naming the address when it cannot bind. Logs a
  // warning when it serves a non-loopback address without a token.
  MetricsEndpoint(const std::string& host, int port, std::shared_ptr<prometheus::Registry> registry,
                  MetricsAccess access = {});
  ~MetricsEndpoint();
  MetricsEndpoint(const MetricsEndpoint&) = delete;
  MetricsEndpoint& operator=(const MetricsEndpoint&) = delete;

  // The bound port.
  int port() const { return port_; }

 private:
  void serve();
  void answer(int fd);

  std::shared_ptr<prometheus::Registry> registry_;
  MetricsAccess access_;
  int listen_fd_ = -1;
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace toda::server
