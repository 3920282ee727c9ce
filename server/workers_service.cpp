#include "server/workers_service.h"

#include "server/rpc_handler.h"

namespace toda::server {

grpc::Status WorkersService::RegisterWorker(grpc::ServerContext*, const v1::RegisterWorkerRequest* request,
                                            v1::RegisterWorkerResponse* response) {
  return handle_rpc(metrics_, "RegisterWorker", [&] { *response = coordinator_.register_worker(*request); });
}

grpc::Status WorkersService::Heartbeat(grpc::ServerContext*, const v1::HeartbeatRequest* request,
                                       v1::HeartbeatResponse* response) {
  return handle_rpc(metrics_, "Heartbeat", [&] { *response = coordinator_.heartbeat(*request); });
}

grpc::Status WorkersService::GetAssignment(grpc::ServerContext* context, const v1::GetAssignmentRequest* request,
                                           v1::GetAssignmentResponse* response) {
  return handle_rpc(metrics_, "GetAssignment", [&] {
    *response = coordinator_.get_assignment(*request, [&] { return context->IsCancelled(); });
  });
}

grpc::Status WorkersService::ReportProgress(grpc::ServerContext*, const v1::ReportProgressRequest* request,
                                            v1::ReportProgressResponse* response) {
  return handle_rpc(metrics_, "ReportProgress", [&] { *response = coordinator_.report_progress(*request); });
}

grpc::Status WorkersService::CompleteAssignment(grpc::ServerContext*, const v1::CompleteAssignmentRequest* request,
                                                v1::CompleteAssignmentResponse* response) {
  return handle_rpc(metrics_, "CompleteAssignment", [&] { *response = coordinator_.complete(*request); });
}

grpc::Status WorkersService::DeregisterWorker(grpc::ServerContext*, const v1::DeregisterWorkerRequest* request,
                                              v1::DeregisterWorkerResponse*) {
  return handle_rpc(metrics_, "DeregisterWorker", [&] { coordinator_.deregister(*request); });
}

grpc::Status WorkersService::ListWorkers(grpc::ServerContext*, const v1::ListWorkersRequest* request,
                                         v1::ListWorkersResponse* response) {
  return handle_rpc(metrics_, "ListWorkers", [&] { *response = coordinator_.list_workers(*request); });
}

}  // namespace toda::server
