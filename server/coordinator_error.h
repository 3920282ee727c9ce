// The one error type the coordinator's core throws at its gRPC front-ends: a
// status code and a message that names what failed. The front-ends turn it
// into the call's grpc::Status unchanged.
#pragma once

#include <grpcpp/support/status.h>

#include <stdexcept>
#include <string>

namespace toda::server {

class CoordinatorError : public std::runtime_error {
 public:
  CoordinatorError(grpc::StatusCode code, const std::string& message)
      : std::runtime_error(message), code_(code) {}
  grpc::StatusCode code() const { return code_; }

 private:
  grpc::StatusCode code_;
};

}  // namespace toda::server
