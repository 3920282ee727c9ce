// A blocking client of the coordinator for the `toda` control commands. It
// connects with a short deadline first, so an unreachable coordinator is one
// clear error (CoordinatorUnreachable) instead of a hung command, and turns
// every failed call into a CoordinatorCallError carrying the gRPC status.
#pragma once

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>

#include "toda/v1/experiments.grpc.pb.h"
#include "toda/v1/workers.grpc.pb.h"

namespace toda::client {

// The coordinator did not answer within the connect timeout (or went away).
class CoordinatorUnreachable : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The coordinator answered a call with an error status.
class CoordinatorCallError : public std::runtime_error {
 public:
  CoordinatorCallError(grpc::StatusCode code, const std::string& message);
  grpc::StatusCode code() const { return code_; }

 private:
  grpc::StatusCode code_;
};


// $TODA_COORDINATOR when set and non-empty, else "127.0.0.1:50051".
std::string default_coordinator_address();

struct CoordinatorClientOptions {
  std::string target = "127.0.0.1:50051";
  std::chrono::milliseconds connect_timeout{3000};
  // Deadline of each unary call.
  std::chrono::milliseconds call_timeout{30000};
};

class CoordinatorClient {
 public:
  // Connects; throws CoordinatorUnreachable when the coordinator does not
  // answer within options.connect_timeout.
  explicit CoordinatorClient(const CoordinatorClientOptions& options);

  const std::string& target() const { return options_.target; }

  v1::SubmitExperimentResponse submit(const v1::SubmitExperimentRequest& request);
  v1::Experiment get(const std::string& id);
  v1::ListExperimentsResponse list(const v1::ListExperimentsRequest& request);
  v1::Experiment cancel(const std::string& id, const std::string& reason);
  v1::Experiment resume(const std::string& id, const std::string& reason);
  v1::GetResultsResponse results(const std::string& id);
  v1::ListWorkersResponse workers(bool include_lost);
  // Calls `on_event` for every event of the watch stream until it ends
  // (after the experiment's final state change). No deadline.
  void watch(const std::string& id, const std::function<void(const v1::ExperimentEvent&)>& on_event);
  v1::Experiment retry(const std::string& id, const std::string& reason);
  v1::SubmitExperimentResponse resubmit(const v1::ResubmitExperimentRequest& request);
  v1::DeleteExperimentResponse remove(const std::string& id);
  v1::ListArtifactsResponse artifacts(const std::string& id);
  // Calls `on_chunk` for every chunk of one artifact file, in order. An
  // exception from `on_chunk` cancels the stream and propagates.
  void download(const std::string& id, const std::string& path,
                const std::function<void(const v1::ArtifactChunk&)>& on_chunk);
  // Calls `on_batch` for every batch of log lines until the stream ends
  // (with request.follow: once the experiment is final and settled). No
  // deadline.
  void logs(const v1::StreamLogsRequest& request, const std::function<void(const v1::LogBatch&)>& on_batch);

 private:
  void check(const grpc::Status& status) const;
  std::unique_ptr<grpc::ClientContext> context() const;

  CoordinatorClientOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Experiments::Stub> experiments_;
  std::unique_ptr<v1::Workers::Stub> workers_;
};

}  // namespace toda::client
