// toda.v1.Workers over gRPC: thin handlers over the Coordinator through
// handle_rpc (see workers.proto for the worker protocol and its codes).
#pragma once

#include "server/coordinator.h"
#include "toda/v1/workers.grpc.pb.h"

namespace toda::server {

class WorkersService final : public v1::Workers::Service {
 public:
  // `coordinator` must outlive the service; `metrics` may be null.
  WorkersService(Coordinator& coordinator, CoordinatorMetrics* metrics)
      : coordinator_(coordinator), metrics_(metrics) {}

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

 private:
  Coordinator& coordinator_;
  CoordinatorMetrics* metrics_;
};

}  // namespace toda::server
