#include "server/workers_service.h"

#include <spdlog/spdlog.h>

#include "server/rpc_handler.h"

namespace toda::server {

Principal WorkersService::worker_caller(const grpc::ServerContext& context, const std::string& worker_id) {
  Principal caller = authenticate(context, access_);
  require_role(caller, {Role::kWorker}, "call the Workers service");
  if (!worker_id.empty() && !caller.has(Role::kAdmin)) {
    std::lock_guard<std::mutex> lock(mu_);
    // After a coordinator restart the map is empty: the first principal
    // that speaks for a worker id (its own worker, re-registering) gets it.
    const auto [it, inserted] = worker_principal_.emplace(worker_id, caller.name);
    if (!inserted && it->second != caller.name) {
      throw CoordinatorError(grpc::StatusCode::PERMISSION_DENIED, describe(caller) + " may not act for worker " +
                                                                      worker_id + ", registered by " + it->second);
    }
  }
  return caller;
}

void WorkersService::bind_worker(const std::string& worker_id, const Principal& caller) {
  std::lock_guard<std::mutex> lock(mu_);
  worker_principal_.emplace(worker_id, caller.name);
}

grpc::Status WorkersService::RegisterWorker(grpc::ServerContext* context, const v1::RegisterWorkerRequest* request,
                                            v1::RegisterWorkerResponse* response) {
  return handle_rpc(metrics_, "RegisterWorker", [&] {
    const std::string role = v1::WorkerRole_Name(request->role());
    try {
      const Principal caller = worker_caller(*context, request->worker_id());
      *response = coordinator_.register_worker(*request);
      bind_worker(response->worker_id(), caller);
      spdlog::info("audit: worker registration by {} from {}: {} {} on {} (generation {})", describe(caller),
                   context->peer(), role, response->worker_id(), request->host(), response->generation());
    } catch (const std::exception& e) {
      spdlog::warn("audit: worker registration from {} ({} on {}) refused: {}", context->peer(), role,
                   request->host(), e.what());
      throw;
    }
  });
}

grpc::Status WorkersService::Heartbeat(grpc::ServerContext* context, const v1::HeartbeatRequest* request,
                                       v1::HeartbeatResponse* response) {
  return handle_rpc(metrics_, "Heartbeat", [&] {
    worker_caller(*context, request->worker_id());
    *response = coordinator_.heartbeat(*request);
  });
}

grpc::Status WorkersService::GetAssignment(grpc::ServerContext* context, const v1::GetAssignmentRequest* request,
                                           v1::GetAssignmentResponse* response) {
  return handle_rpc(metrics_, "GetAssignment", [&] {
    worker_caller(*context, request->worker_id());
    *response = coordinator_.get_assignment(*request, [&] { return context->IsCancelled(); });
  });
}

grpc::Status WorkersService::ReportProgress(grpc::ServerContext* context, const v1::ReportProgressRequest* request,
                                            v1::ReportProgressResponse* response) {
  return handle_rpc(metrics_, "ReportProgress", [&] {
    worker_caller(*context, request->worker_id());
    *response = coordinator_.report_progress(*request);
  });
}

grpc::Status WorkersService::CompleteAssignment(grpc::ServerContext* context,
                                                const v1::CompleteAssignmentRequest* request,
                                                v1::CompleteAssignmentResponse* response) {
  return handle_rpc(metrics_, "CompleteAssignment", [&] {
    worker_caller(*context, request->worker_id());
    *response = coordinator_.complete(*request);
  });
}

grpc::Status WorkersService::SendLogs(grpc::ServerContext* context, const v1::SendLogsRequest* request,
                                      v1::SendLogsResponse* response) {
  return handle_rpc(metrics_, "SendLogs", [&] {
    worker_caller(*context, request->worker_id());
    *response = coordinator_.send_logs(*request);
  });
}

grpc::Status WorkersService::DeregisterWorker(grpc::ServerContext* context,
                                              const v1::DeregisterWorkerRequest* request,
                                              v1::DeregisterWorkerResponse*) {
  return handle_rpc(metrics_, "DeregisterWorker", [&] {
    worker_caller(*context, request->worker_id());
    coordinator_.deregister(*request);
  });
}

grpc::Status WorkersService::ListWorkers(grpc::ServerContext* context, const v1::ListWorkersRequest* request,
                                         v1::ListWorkersResponse* response) {
  return handle_rpc(metrics_, "ListWorkers", [&] {
    require_role(authenticate(*context, access_), {Role::kUser, Role::kWorker}, "list workers");
    *response = coordinator_.list_workers(*request);
  });
}

}  // namespace toda::server
