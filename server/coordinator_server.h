// A running coordinator: the Coordinator core, its Experiments and Workers
// services on an RpcHost (with grpc.health.v1 and reflection), the /metrics
// endpoint, and the thread that expires worker leases. What `toda
// coordinator` runs, and what the tests start on loopback.
#pragma once

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "proto/transport_security.h"
#include "server/coordinator.h"

namespace toda::rpc {
class RpcHost;
}

namespace toda::server {

struct AccessPolicy;
class CoordinatorMetrics;
class ExperimentsService;
class WorkersService;

struct CoordinatorServerOptions {
  // gRPC address, "host:port"; port 0 picks a free one.
  std::string listen = "127.0.0.1:50051";
  CoordinatorOptions coordinator;
  // Port of the Prometheus /metrics endpoint: -1 serves none, 0 picks one.
  int metrics_port = -1;
  // Address it binds; empty means the host of `listen`.
  std::string metrics_host;
  // A file whose first line is the bearer token every scrape of /metrics
  // must send (metrics_endpoint.h); empty: none asked for.
  std::string metrics_token_file;
  // Largest gRPC message either way; larger ones fail with RESOURCE_EXHAUSTED.
  int max_message_bytes = 4 << 20;
  // TLS for the gRPC port (transport_security.h); the process default
  // unless set. Client certificates are verified when it has a CA.
  rpc::TransportSecurity security = rpc::process_security();
  // The principals file (principals.h). Without one every caller is the
  // admin "local", which is allowed only on a loopback address, or with
  // security.insecure.
  std::string principals_file;
  // Open WatchExperiment streams one caller may hold (0: no cap).
  int max_watches_per_caller = 16;
};

class CoordinatorServer {
 public:
  // Opens the store, recovers, and starts serving. Throws std::runtime_error
  // when the database, artifact root, gRPC address, TLS files, principals
  // file or metrics port is unusable, or when it would serve a non-loopback
  // address in plaintext or to anyone (no principals) without `insecure`.
  explicit CoordinatorServer(const CoordinatorServerOptions& options);
  ~CoordinatorServer();
  CoordinatorServer(const CoordinatorServer&) = delete;
  CoordinatorServer& operator=(const CoordinatorServer&) = delete;

  // "host:port" clients dial.
  std::string target() const;
  // The bound /metrics port; -1 when not served.
  int metrics_port() const { return metrics_port_; }
  Coordinator& coordinator() { return *coordinator_; }
  CoordinatorMetrics& metrics() { return *metrics_; }

  // Ends watches and long polls, stops serving and joins the lease thread.
  // Idempotent.
  void shutdown();

 private:
  void expire_loop();

  std::unique_ptr<CoordinatorMetrics> metrics_;
  std::unique_ptr<Coordinator> coordinator_;
  std::unique_ptr<AccessPolicy> access_;
  std::unique_ptr<ExperimentsService> experiments_;
  std::unique_ptr<WorkersService> workers_;
  std::unique_ptr<rpc::RpcHost> host_;
  int metrics_port_ = -1;
  std::mutex mu_;
  std::condition_variable stop_cv_;
  bool stopping_ = false;
  std::thread expirer_;
};

// Runs a coordinator until SIGINT or SIGTERM, then shuts it down cleanly.
// Prints "toda coordinator listening on HOST:PORT" (and the metrics port) to
// stdout once serving, so scripts can wait for it. Returns the exit code.
int run_coordinator_until_signalled(const CoordinatorServerOptions& options);

}  // namespace toda::server
