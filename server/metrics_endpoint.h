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
// Guarantees: GET /metrics answers 200 with the registry's current samples;
// any other path 404, any other method 405; a client that sends nothing is
// dropped after a short timeout, so it cannot stall later scrapes. The
// destructor stops the thread and closes the socket.
#pragma once

#include <prometheus/registry.h>

#include <atomic>
#include <memory>
#include <string>
#include <thread>

namespace toda::server {

class MetricsEndpoint {
 public:
  // Binds host:port (port 0 picks a free one) and starts serving. Throws
  // std::runtime_error naming the address when it cannot bind.
  MetricsEndpoint(const std::string& host, int port, std::shared_ptr<prometheus::Registry> registry);
  ~MetricsEndpoint();
  MetricsEndpoint(const MetricsEndpoint&) = delete;
  MetricsEndpoint& operator=(const MetricsEndpoint&) = delete;

  // The bound port.
  int port() const { return port_; }

 private:
  void serve();
  void answer(int fd);

  std::shared_ptr<prometheus::Registry> registry_;
  int listen_fd_ = -1;
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace toda::server
