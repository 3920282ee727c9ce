#include "worker/data_plane_access.h"

#include <spdlog/spdlog.h>

#include "server/coordinator_error.h"

namespace toda::worker {

grpc::Status check_data_plane_caller(const grpc::ServerContext& context,
                                     const std::shared_ptr<const server::AccessPolicy>& policy) {
  if (!policy || policy->open()) return grpc::Status::OK;
  try {
    const server::Principal caller = server::authenticate(context, *policy);
    server::require_role(caller, {server::Role::kWorker}, "stream training batches");
    return grpc::Status::OK;
  } catch (const server::CoordinatorError& e) {
    spdlog::warn("audit: data plane stream from {} refused: {}", context.peer(), e.what());
    return {e.code(), e.what()};
  }
}

}  // namespace toda::worker
