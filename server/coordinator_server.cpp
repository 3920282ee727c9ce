#include "server/coordinator_server.h"

#include <signal.h>
#include <spdlog/spdlog.h>

#include <iostream>

#include "proto/rpc_host.h"
#include "server/access_control.h"
#include "server/coordinator_metrics.h"
#include "server/experiments_service.h"
#include "server/workers_service.h"

namespace toda::server {

namespace {
std::string host_of(const std::string& address) {
  const auto colon = address.rfind(':');
  return colon == std::string::npos ? address : address.substr(0, colon);
}

std::unique_ptr<AccessPolicy> access_policy(const CoordinatorServerOptions& options) {
  auto policy = std::make_unique<AccessPolicy>();
  if (!options.principals_file.empty()) policy->principals = PrincipalDirectory::load(options.principals_file);
  if (policy->open()) {
    if (!rpc::is_loopback_address(options.listen) && !options.security.insecure) {
      throw std::runtime_error("refusing to serve " + options.listen +
                               " without principals: anyone who reaches it could submit, cancel and register "
                               "workers; give --principals FILE, listen on a loopback address, or pass --insecure");
    }
    spdlog::warn("coordinator: no principals; every caller is the admin '{}'", kLocalPrincipal);
  }
  return policy;
}
}  // namespace

CoordinatorServer::CoordinatorServer(const CoordinatorServerOptions& options)
    : metrics_(std::make_unique<CoordinatorMetrics>()),
      coordinator_(std::make_unique<Coordinator>(options.coordinator, metrics_.get())),
      access_(access_policy(options)),
      experiments_(std::make_unique<ExperimentsService>(*coordinator_, metrics_.get(), *access_,
                                                        options.max_watches_per_caller)),
      workers_(std::make_unique<WorkersService>(*coordinator_, metrics_.get(), *access_)) {
  if (options.metrics_port >= 0) {
    const std::string host = options.metrics_host.empty() ? host_of(options.listen) : options.metrics_host;
    MetricsAccess access;
    if (!options.metrics_token_file.empty()) access.bearer_token = read_metrics_token(options.metrics_token_file);
    metrics_port_ = metrics_->expose(host, options.metrics_port, access);
  }
  rpc::RpcHostOptions rpc_options;
  rpc_options.address = options.listen;
  rpc_options.max_message_bytes = options.max_message_bytes;
  rpc_options.security = options.security;
  rpc_options.client_certificates = rpc::ClientCertificates::kOptional;
  rpc_options.on_malformed_request = [metrics = metrics_.get()](const std::string& method) {
    metrics->observe_rpc(method, grpc::StatusCode::INVALID_ARGUMENT, 0.0);
  };
  rpc_options.health_service_names = {toda::v1::Experiments::service_full_name(),
                                      toda::v1::Workers::service_full_name()};
  host_ = std::make_unique<rpc::RpcHost>(rpc_options, std::vector<grpc::Service*>{experiments_.get(), workers_.get()});
  expirer_ = std::thread([this] { expire_loop(); });
  spdlog::info("coordinator: serving on {}, metrics {}", host_->target(),
               metrics_port_ >= 0 ? "on port " + std::to_string(metrics_port_) : std::string("off"));
}

CoordinatorServer::~CoordinatorServer() { shutdown(); }

std::string CoordinatorServer::target() const { return host_->target(); }

void CoordinatorServer::expire_loop() {
  const auto period = std::max(std::chrono::milliseconds(5), coordinator_->options().heartbeat_interval / 2);
  std::unique_lock<std::mutex> lock(mu_);
  while (!stopping_) {
    stop_cv_.wait_for(lock, period, [&] { return stopping_; });
    if (stopping_) break;
    lock.unlock();
    try {
      coordinator_->expire_leases();
    } catch (const std::exception& e) {
      spdlog::error("coordinator: lease expiry failed: {}", e.what());
    }
    lock.lock();
  }
}

void CoordinatorServer::shutdown() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_) return;
    stopping_ = true;
  }
  stop_cv_.notify_all();
  coordinator_->shutdown();
  host_->shutdown(500);
  if (expirer_.joinable()) expirer_.join();
}

int run_coordinator_until_signalled(const CoordinatorServerOptions& options) {
  // Block the signals before any thread starts, so that only sigwait sees them.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  CoordinatorServer server(options);
  std::cout << "toda coordinator listening on " << server.target();
  if (server.metrics_port() >= 0) std::cout << ", metrics on port " << server.metrics_port();
  std::cout << std::endl;

  int signal_number = 0;
  sigwait(&signals, &signal_number);
  spdlog::info("coordinator: signal {}, shutting down", signal_number);
  server.shutdown();
  return 0;
}

}  // namespace toda::server
