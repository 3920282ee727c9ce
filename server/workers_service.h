// toda.v1.Workers over gRPC: thin handlers over the Coordinator through
// handle_rpc (see workers.proto for the worker protocol and its codes).
// Every call but ListWorkers needs the `worker` role (or admin); a worker id
// belongs to the principal that registered it first, so one worker cannot
// heartbeat, poll or complete for another principal's worker
// (PERMISSION_DENIED). Registrations, refused ones too, leave an audit line.
#pragma once

#include <map>
#include <mutex>
#include <string>

#include "server/access_control.h"
#include "server/coordinator.h"
#include "toda/v1/workers.grpc.pb.h"

namespace toda::server {

class WorkersService final : public v1::Workers::Service {
 public:
  // `coordinator` and `access` must outlive the service; `metrics` may be null.
  WorkersService(Coordinator& coordinator, CoordinatorMetrics* metrics, const AccessPolicy& access)
      : coordinator_(coordinator), metrics_(metrics), access_(access) {}

  grpc::Status RegisterWorker(grpc::ServerContext* context, const v1::RegisterWorkerRequest* request,
                              v1::RegisterWorkerResponse* response) override;
  grpc::Status Heartbeat(grpc::ServerContext* context, const v1::HeartbeatRequest* request,
                         v1::HeartbeatResponse* response) override;
  grpc::Status GetAssignment(grpc::ServerContext* context, const v1::GetAssignmentRequest* request,
                             v1::GetAssignmentResponse* response) override;
  grpc::Status ReportProgress(grpc::ServerContext* context, const v1::ReportProgressRequest* request,
                              v1::ReportProgressResponse* response) override;
  grpc::Status CompleteAssignment(grpc::ServerContext* context, const v1::CompleteAssignmentRequest* request,
                                  v1::CompleteAssignmentResponse* response) override;
  grpc::Status DeregisterWorker(grpc::ServerContext* context, const v1::DeregisterWorkerRequest* request,
                                v1::DeregisterWorkerResponse* response) override;
  grpc::Status ListWorkers(grpc::ServerContext* context, const v1::ListWorkersRequest* request,
                           v1::ListWorkersResponse* response) override;
  grpc::Status SendLogs(grpc::ServerContext* context, const v1::SendLogsRequest* request,
                        v1::SendLogsResponse* response) override;

 private:
  // The caller, who must be a worker (or an admin) and, for a known
  // `worker_id`, the principal that registered it.
  Principal worker_caller(const grpc::ServerContext& context, const std::string& worker_id);
  void bind_worker(const std::string& worker_id, const Principal& caller);

  Coordinator& coordinator_;
  CoordinatorMetrics* metrics_;
  const AccessPolicy& access_;
  std::mutex mu_;
  std::map<std::string, std::string> worker_principal_;  // worker id -> principal name
};

}  // namespace toda::server
