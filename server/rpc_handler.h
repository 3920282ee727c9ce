// The one pattern every coordinator RPC handler follows: run the core call,
// turn a CoordinatorError into its status (any other exception becomes
// INVALID_ARGUMENT for std::invalid_argument, else INTERNAL, logged), and
// record the call's duration and outcome in the metrics (and count it as in
// flight, and a server stream as open, while it runs). Adding an RPC is one
// handle_rpc call around one Coordinator method.
#pragma once

#include <grpcpp/support/status.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <exception>
#include <stdexcept>
#include <utility>

#include "server/coordinator_error.h"
#include "server/coordinator_metrics.h"

namespace toda::server {

template <typename Body>
grpc::Status handle_rpc(CoordinatorMetrics* metrics, const char* method, Body&& body) {
  const auto start = std::chrono::steady_clock::now();
  const CoordinatorMetrics::OpenRpc open(metrics, method);
  grpc::Status status;
  try {
    std::forward<Body>(body)();
  } catch (const CoordinatorError& e) {
    status = grpc::Status(e.code(), e.what());
  } catch (const std::invalid_argument& e) {
    status = grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, e.what());
  } catch (const std::exception& e) {
    spdlog::error("coordinator: {} failed: {}", method, e.what());
    status = grpc::Status(grpc::StatusCode::INTERNAL, std::string(method) + ": " + e.what());
  }
  if (metrics) {
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    metrics->observe_rpc(method, status.error_code(), seconds);
  }
  return status;
}

}  // namespace toda::server
