// Who may open a DataPlane stream: batches are training data, so when an
// augmenter has principals (`toda worker augmenter --principals FILE`, the
// coordinator's file) only a principal with the `worker` role (or an admin)
// is served, named by its bearer token or its verified client certificate
// exactly as the coordinator names its callers (server/access_control.h).
// Anyone else gets PERMISSION_DENIED, a caller without credentials or with an
// unknown one UNAUTHENTICATED. Without principals (a null or empty policy)
// every caller that completed the transport's checks is served, as before.
#pragma once

#include <grpcpp/server_context.h>
#include <grpcpp/support/status.h>

#include <memory>

#include "server/access_control.h"

namespace toda::worker {

// OK, or the refusal to return before anything is read or built (logged
// with the caller's address).
grpc::Status check_data_plane_caller(const grpc::ServerContext& context,
                                     const std::shared_ptr<const server::AccessPolicy>& policy);

}  // namespace toda::worker
