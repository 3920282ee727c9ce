// Who is calling the coordinator, and what that caller may do.
//
// authenticate() names the caller of one RPC: the principal of its bearer
// token ("authorization: Bearer <token>" metadata) when it sends one (an
// unknown token is refused, never ignored), else that of its client
// certificate (verified by the TLS handshake against the cluster CA), else,
// only when the coordinator has no principals at all (a loopback
// coordinator for one person), the principal "local" with role admin.
//
// The rules the services apply with the helpers below:
//   admin   everything
//   user    SubmitExperiment; Get/Watch/Cancel/Resume/GetResults of experiments it
//           owns; ListExperiments shows only those; ListWorkers
//   worker  the Workers service only
// A refusal is PERMISSION_DENIED naming the caller and the action; a caller
// without credentials is UNAUTHENTICATED.
#pragma once

#include <grpcpp/server_context.h>

#include <initializer_list>
#include <string>

#include "server/principals.h"
#include "toda/v1/experiments.pb.h"

namespace toda::server {

struct AccessPolicy {
  PrincipalDirectory principals;
  bool open() const { return principals.empty(); }
};

// The principal of an open policy's callers.
constexpr const char* kLocalPrincipal = "local";

// Throws CoordinatorError UNAUTHENTICATED.
Principal authenticate(const grpc::ServerContext& context, const AccessPolicy& policy);

// "alice (user)", for audit lines and errors.
std::string describe(const Principal& principal);

// Throws CoordinatorError PERMISSION_DENIED unless the principal is an admin
// or has one of `roles`.
void require_role(const Principal& principal, std::initializer_list<Role> roles, const std::string& action);

// Admins, and users that own the experiment.
bool may_access(const Principal& principal, const v1::Experiment& experiment);
// Throws CoordinatorError PERMISSION_DENIED unless may_access.
void require_access(const Principal& principal, const v1::Experiment& experiment, const std::string& action);

}  // namespace toda::server
